//! Rendering one object of the dataset: its views path-traced in its environment map, stored
//! as crops ([`CROPS_FILE`], channels [`CROP_CHANNELS`]) or as whole-frame multi-layer EXRs,
//! then its layer file and its `done.json`. Kept apart from the dataset's spec and its workers
//! (`dataset.rs`) because this is the work one worker does for one object.

use super::layer_file::write_layers;
use super::window::crop_window;
use super::{view_file, DatasetSpec, ObjectSpec};
use crate::atomic::write_atomically;
use crate::camera::Camera;
use crate::encode::still::planes_of;
use crate::envmap;
use crate::synth::families::family_mesh;
use crate::trace::bvh::MeshShape;
use crate::trace::path::TraceParams;
use crate::trace::view::{render_window, Window};
use anyhow::{Context, Result};
use serde_json::json;
use std::path::Path;
use std::time::Instant;

/// The crop file of an object: `[view][channel][row][column]` little-endian f16, channels
/// [`CROP_CHANNELS`], views in the manifest's order, C×C each.
pub const CROPS_FILE: &str = "crops.f16";

/// The channels of a crop, in file order (`R G B` linear with the exposure applied; normals in
/// each view's camera space, zero off the object; coverage).
pub const CROP_CHANNELS: [&str; 10] = [
    "R", "G", "B", "N1.X", "N1.Y", "N1.Z", "N2.X", "N2.Y", "N2.Z", "mask.Y",
];

pub(super) fn render_object(
    spec: &DatasetSpec,
    o: &ObjectSpec,
    dir: &Path,
    threads: usize,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let shape = MeshShape::new(family_mesh(o.family, o.shape_seed)?);
    let (env, _) = envmap::load(&spec.envs[o.env])?;
    let env = env.with_yaw(o.yaw_deg)?;
    let t0 = Instant::now();
    let cams: Vec<Camera> = spec
        .views
        .iter()
        .map(|&theta| Camera::orbit(theta, spec.width, spec.height, spec.fov))
        .collect::<crate::Result<_>>()?;
    let windows: Vec<Window> = match spec.crop {
        Some(c) => vec![crop_window(&shape, &cams, c); cams.len()],
        None => cams.iter().map(Window::full).collect(),
    };
    let (mut tir_pixels, mut object_pixels, mut rays) = (0usize, 0usize, 0u64);
    let mut crops: Vec<u8> = Vec::new();
    for ((&theta, cam), win) in spec.views.iter().zip(&cams).zip(&windows) {
        // The mip level follows the traced pixel's footprint, so a crop reads a coarser level.
        let level = env.level_for_footprint(cam.pixel_footprint_rad() * win.scale);
        let p = TraceParams {
            ior: spec.ior,
            max_depth: spec.depth,
            min_weight: spec.min_weight,
            level,
            faint: crate::trace::path::Faint::Drop,
        };
        let mut v = render_window(
            &shape,
            cam,
            win,
            &env,
            &p,
            spec.spp,
            threads,
            spec.aa_everywhere,
        );
        for x in v.rgb.iter_mut().chain(v.twobounce.iter_mut()) {
            *x *= o.exposure;
        }
        tir_pixels += v.tir.iter().filter(|&&t| t != 0.0).count();
        object_pixels += v.normals.mask.iter().filter(|&&m| m > 0.0).count();
        rays += v.rays;
        let [r, g, b] = planes_of(&v.rgb);
        if spec.crop.is_some() {
            let n = v.normals.planes();
            for plane in [
                &r[..],
                &g[..],
                &b[..],
                n[0],
                n[1],
                n[2],
                n[3],
                n[4],
                n[5],
                n[6],
            ] {
                crops.extend(
                    plane
                        .iter()
                        .flat_map(|&x| half::f16::from_f32(x).to_le_bytes()),
                );
            }
            continue;
        }
        let [tr, tg, tb] = planes_of(&v.twobounce);
        let mut ch: Vec<(&str, &[f32])> = crate::normals::CHANNELS
            .iter()
            .copied()
            .zip(v.normals.planes())
            .collect();
        ch.extend([
            ("R", &r[..]),
            ("G", &g[..]),
            ("B", &b[..]),
            ("twobounce.R", &tr[..]),
            ("twobounce.G", &tg[..]),
            ("twobounce.B", &tb[..]),
            ("tir.Y", &v.tir[..]),
        ]);
        let path = dir.join(view_file(theta));
        write_atomically(&path, |tmp| {
            crate::exrio::write_as(
                tmp,
                win.width,
                win.height,
                &ch,
                exr::prelude::Compression::ZIP16,
                true,
            )
        })?;
    }
    if spec.crop.is_some() {
        write_atomically(&dir.join(CROPS_FILE), |tmp| {
            Ok(std::fs::write(tmp, &crops)?)
        })?;
        write_layers(spec, &shape, &cams, &windows[0], dir)?;
    }
    let w = windows[0];
    let stats = json!({
        "seconds": t0.elapsed().as_secs_f64(),
        "rays": rays,
        "triangles": shape.triangle_count(),
        "tir_fraction_of_object_pixels": tir_pixels as f64 / object_pixels.max(1) as f64,
        // Frame pixels: the crop covers [x0, x0 + side) × [y0, y0 + side) of every view.
        "crop": spec.crop.map(|c| json!({ "x0": w.x0, "y0": w.y0, "side": w.scale * c as f32, "size": c })),
    });
    let text = serde_json::to_string_pretty(&stats)?;
    write_atomically(&dir.join("done.json"), |tmp| {
        Ok(std::fs::write(tmp, &text)?)
    })
}
