//! Reading a clip's inputs: the photo and its mask ([`load_scene`], from a file or standard
//! input, the photo's size checked against [`PHOTO_PIXEL_BUDGET`] before it is decoded) and
//! the environment maps ([`load_envs`], read only at the mip levels the clip reads).

use anyhow::{bail, ensure, Context, Result};
use std::io::Read;
use std::path::{Path, PathBuf};
use tnvs::camera::Elevation;
use tnvs::crop::CropWindow;
use tnvs::envmap::{self, EnvMap};
use tnvs::scene::Scene;

/// Size of the embedded default environment (the procedural sky of `envmap::procedural`:
/// made by the program, so nothing downloaded is embedded).
pub const DEFAULT_ENV_SIZE: (usize, usize) = (512, 256);

/// The most bytes read from standard input.
const STDIN_LIMIT: u64 = 1 << 30;

/// Reads standard input whole (at most [`STDIN_LIMIT`] bytes); `what` names it in errors.
fn read_stdin(what: &str) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    std::io::stdin()
        .take(STDIN_LIMIT)
        .read_to_end(&mut bytes)
        .with_context(|| format!("{what}: cannot read standard input"))?;
    ensure!(
        !bytes.is_empty(),
        "{what}: standard input is empty; expected a PNG, JPEG, WebP or OpenEXR image"
    );
    Ok(bytes)
}

/// A coverage value in [0, 1]; NaN (which `f32::clamp` would keep) is 0.
fn unit(v: f32) -> f32 {
    if v >= 0.0 {
        v.min(1.0)
    } else {
        0.0
    }
}

/// The most photo pixels read for an output with fewer (`--size` smaller than the photo):
/// 48 Mpx, an 8000×6000 camera photo. A photo is held at about 20 bytes a pixel while it is
/// read (its linear RGB, the mask, and one decoded copy at its own bits a sample), so this
/// keeps a run near 1 GB however small the output; a larger output may read a photo as large
/// as itself. Checked against the size the file declares, before any pixel is decoded.
pub const PHOTO_PIXEL_BUDGET: usize = 48_000_000;

/// Refuses, before decoding, a photo with more pixels than [`PHOTO_PIXEL_BUDGET`] or the
/// output's own pixel count (`size`, the photo's size when `None`), whichever is larger.
pub fn check_photo_size(
    what: &str,
    (w, h): (usize, usize),
    size: Option<(usize, usize)>,
) -> Result<()> {
    let pixels = w.saturating_mul(h);
    let out = size.map_or(pixels, |(a, b)| a.saturating_mul(b));
    let limit = PHOTO_PIXEL_BUDGET.max(out);
    if pixels <= limit {
        return Ok(());
    }
    let s = (limit as f64 / pixels as f64).sqrt();
    let (sw, sh) = (
        ((w as f64 * s).floor() as usize).max(1),
        ((h as f64 * s).floor() as usize).max(1),
    );
    let size = size.map_or_else(String::new, |(a, b)| format!(" at --size {a}x{b}"));
    bail!(
        "{what}: the photo is {w}×{h} ({:.1} Mpx), more than this output needs{size}; tnvs reads photos of up to {:.1} Mpx ({PHOTO_PIXEL_BUDGET} pixels, or the output's own count when larger), so that memory follows the output; scale the photo and its mask down (e.g. to {sw}×{sh}) or ask for a larger --size",
        pixels as f64 / 1e6,
        limit as f64 / 1e6
    )
}

/// The photo and its mask as a [`Scene`]. `input` is a path or `-` (standard input); the mask
/// is `mask`'s first channel (undoing the sRGB decoding of 8/16-bit files: a mask is data) or,
/// without one, the photo's alpha. `--mask -` reads the mask from standard input, which works
/// only when the photo comes from a file. Non-finite or negative photo values (an EXR can hold
/// them) are replaced where they are read and reported on stderr unless `quiet`, so nothing
/// later (the crop, the exposure) computes with them. `size` is the output's size when it is
/// not the photo's: a photo far larger is refused before it is decoded ([`check_photo_size`]),
/// and so is a mask file that declares another size than the photo.
pub fn load_scene(
    input: &str,
    mask: Option<&Path>,
    quiet: bool,
    size: Option<(usize, usize)>,
) -> Result<Scene> {
    use tnvs::decode::{declared_size, declared_size_bytes, decode_linear_rows, Input};
    tnvs::fault::check(tnvs::fault::Stage::Decode, 0)
        .with_context(|| format!("{input}: cannot decode"))?;
    let stdin_photo = if input == "-" {
        Some(read_stdin("-")?)
    } else {
        None
    };
    let photo_input = match &stdin_photo {
        Some(bytes) => Input::Bytes(bytes, "standard input"),
        None => Input::File(Path::new(input)),
    };
    let declared = match photo_input {
        Input::Bytes(bytes, _) => declared_size_bytes(bytes),
        Input::File(path) => declared_size(path)?,
    };
    if let Some(d) = declared {
        check_photo_size(input, d, size)?;
    }
    let mask_from_stdin = mask.is_some_and(|m| m.as_os_str() == "-");
    ensure!(
        !(mask_from_stdin && input == "-"),
        "--mask -: standard input already carries the photo (IN is -); expected a mask file, or no --mask to use the photo's alpha"
    );
    // The photo's linear RGB, and its alpha only when it is the mask.
    let (mut rgb, mut alpha) = (Vec::new(), Vec::new());
    let (w, h, has_alpha) = decode_linear_rows(photo_input, &mut |r, a| {
        rgb.extend_from_slice(r);
        if mask.is_none() {
            alpha.extend_from_slice(a);
        }
    })?;
    drop(stdin_photo);
    let what = mask.map_or_else(
        || format!("{input} (alpha)"),
        |p| {
            if mask_from_stdin {
                "--mask - (standard input)".to_string()
            } else {
                p.display().to_string()
            }
        },
    );
    let replaced = tnvs::scene::sanitise_photo(&mut rgb);
    if replaced > 0 && !quiet {
        crate::say!("tnvs: warning: {input}: replaced {replaced} NaN, infinite or negative pixel value(s) (NaN and negative with 0, +Inf with the channel's largest finite value)");
    }
    let mismatch = |(mw, mh): (usize, usize)| {
        format!("{what}: the mask is {mw}×{mh} but {input} is {w}×{h}; expected the same size")
    };
    let mask = match mask {
        Some(path) => {
            let stdin_mask = if mask_from_stdin {
                Some(read_stdin("--mask -")?)
            } else {
                None
            };
            let (m_input, exr) = match &stdin_mask {
                Some(bytes) => (
                    Input::Bytes(bytes, &what),
                    tnvs::decode::is_exr_bytes(bytes),
                ),
                None => (Input::File(path), tnvs::decode::is_exr(path)?),
            };
            let declared = match m_input {
                Input::Bytes(bytes, _) => declared_size_bytes(bytes),
                Input::File(path) => declared_size(path)?,
            };
            if let Some(d) = declared.filter(|&d| d != (w, h)) {
                bail!("{}", mismatch(d));
            }
            let mut m = Vec::new();
            let (mw, mh, _) = decode_linear_rows(m_input, &mut |r, _| {
                m.extend(r.chunks_exact(3).map(|p| {
                    if exr {
                        unit(p[0])
                    } else {
                        tnvs::colour::linear_to_srgb(unit(p[0]))
                    }
                }));
            })?;
            ensure!((mw, mh) == (w, h), "{}", mismatch((mw, mh)));
            m
        }
        None => {
            ensure!(
                has_alpha,
                "{input}: no --mask given and the image has no alpha channel; expected a mask (--mask m.png) or an image with the object in its alpha"
            );
            alpha.iter().map(|&a| unit(a)).collect::<Vec<f32>>()
        }
    };
    let window = CropWindow::from_mask(&mask, w, h, &what)?;
    Ok(Scene {
        width: w,
        height: h,
        rgb,
        mask,
        window,
        elevation: Elevation::LEVEL,
    })
}

/// The environment maps (the embedded procedural sky when none is given), without the mip
/// levels finer than `footprint_rad` (see [`Scene::finest_footprint`]), which nothing reads;
/// sanitised texels are reported on stderr unless `quiet`.
pub fn load_envs(paths: &[PathBuf], quiet: bool, footprint_rad: f32) -> Result<Vec<EnvMap>> {
    if paths.is_empty() {
        let (w, h) = DEFAULT_ENV_SIZE;
        return Ok(vec![envmap::procedural::test_sky(w, h)]);
    }
    paths
        .iter()
        .map(|p| {
            let (env, sanitized) = envmap::load_for_footprint(p, footprint_rad)?;
            if let Some(msg) = sanitized.warning(&p.display().to_string()) {
                if !quiet {
                    crate::say!("tnvs: {msg}");
                }
            }
            Ok(env)
        })
        .collect()
}
