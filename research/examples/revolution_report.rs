//! The revolution model measured on the test split (issue "Glassware exactly", item 7): each
//! object's photo (the source view traced with every bounce, as the dataset traces it) is
//! fitted (`tnvs::revolution::fit`: outline, profile, inside by render-and-compare in the
//! photo's map), its exits traced once, and its views at ±3°, ±6°, ±9° looked up — in the
//! photo's map and relit in another — as the clip does by default (`--spp` rays in each
//! silhouette pixel, `--inside-spp` in the others, `--keep` exits) — against the traced truth (`--truth-spp` samples in every
//! pixel: a photo is not aliased, so the truth should not be); beside copy (the photo's object
//! pixels over the view's background). Masked PSNR and SSIM here; with `--dump DIR` the
//! tone-mapped images and masks are written for `benches/flip_report.py` (masked FLIP).
//!
//!     cargo run --release -p tnvs-research --example revolution_report -- --envs assets/envmaps
//!         [--per-family 3] [--count 1200] [--seed 1] [--size 256x192] [--spp 4] [--inside-spp 1] [--truth-spp 16] [--keep 8]
//!         [--meshes assets/meshes] [--dump DIR] [--sweep]
//!
//! Per object: the mirror IoU, the fit's PSNR against the photo and whether the model holds
//! (recognition), the inside chosen, the first-surface normal's mean angle to the truth at the
//! source view, the wall's thickness against the truth's (a level ray at 60 % of the height),
//! and the views' figures. `--sweep` adds the cost table: samples per silhouette pixel and
//! exits kept against dB and milliseconds per frame. `REV_DIAGNOSE=1` adds, per object, where
//! the source view's error comes from: the true mesh through the exit table, the fitted solid
//! traced as the truth is, and the true outer profile with the fitted inside, and the fitted
//! profile's radius and slope against the true one (`REV_PROFILE=1`: each height on stderr).
//! `REV_DUMP_RAW=1` with `--dump` adds, per view, the fit's frame before the photo's correction
//! (`_raw`), the photo (`_src`) and the fit's own source view (`_fit0`), for
//! `research/scripts/revolution/`.

use anyhow::{ensure, Context, Result};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;
use tnvs::camera::{Camera, Elevation, DEFAULT_FOV_DEG};
use tnvs::crop::CropWindow;
use tnvs::envmap::EnvMap;
use tnvs::infer::Networks;
use tnvs::metrics::{psnr, ssim, tone_map};
use tnvs::normals::NormalMaps;
use tnvs::quantity::{Exposure, Ior};
use tnvs::render::{render, Frame, RenderInputs};
use tnvs::render::{ShadeParams, DEFAULT_IOR};
use tnvs::revolution::lookup::{ExitTable, Samples};
use tnvs::revolution::{Inside, Photo};
use tnvs::scene::{crop_background, crop_copy, output_geometry, transfer, Scene};
use tnvs::synth::dataset::{DATASET_DEPTH, DATASET_MIN_WEIGHT, MIX};
use tnvs::trace::path::{Faint, TraceParams};
use tnvs::trace::shape::Shape;
use tnvs::trace::view::{render_view_sampled, ViewLayers};
use tnvs_research::objects::{test_objects, Object, Sample};

const ANGLES: [f32; 6] = [-9.0, -6.0, -3.0, 3.0, 6.0, 9.0];

struct Opts {
    envs: PathBuf,
    per_family: usize,
    count: usize,
    seed: u64,
    size: (usize, usize),
    spp: usize,
    inside_spp: usize,
    truth_spp: usize,
    keep: usize,
    meshes: Option<PathBuf>,
    dump: Option<PathBuf>,
    sweep: bool,
}

fn opts() -> Result<Opts> {
    let mut o = Opts {
        envs: PathBuf::new(),
        per_family: 3,
        count: 1200,
        seed: 1,
        size: (256, 192),
        spp: 4,
        inside_spp: 1,
        truth_spp: 16,
        keep: tnvs_cli::clip::REVOLUTION_EXITS,
        meshes: None,
        dump: None,
        sweep: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut v = || it.next().with_context(|| format!("{a}: expected a value"));
        match a.as_str() {
            "--envs" => o.envs = v()?.into(),
            "--per-family" => o.per_family = v()?.parse()?,
            "--count" => o.count = v()?.parse()?,
            "--seed" => o.seed = v()?.parse()?,
            "--size" => o.size = tnvs_cli::args::parse_size("--size", &v()?)?,
            "--spp" => o.spp = v()?.parse()?,
            "--truth-spp" => o.truth_spp = v()?.parse()?,
            "--inside-spp" => o.inside_spp = v()?.parse()?,
            "--keep" => o.keep = v()?.parse()?,
            "--meshes" => o.meshes = Some(v()?.into()),
            "--dump" => o.dump = Some(v()?.into()),
            "--sweep" => o.sweep = true,
            _ => anyhow::bail!(
                "unknown argument {a}; see the header of research/examples/revolution_report.rs"
            ),
        }
    }
    ensure!(!o.envs.as_os_str().is_empty(), "--envs DIR is required");
    Ok(o)
}

/// The ground truth of one view: the dataset's tracing, `spp` samples in every pixel.
fn truth(shape: &dyn Shape, cam: &Camera, env: &EnvMap, spp: usize, exposure: f32) -> ViewLayers {
    let p = TraceParams {
        ior: DEFAULT_IOR,
        max_depth: DATASET_DEPTH,
        min_weight: DATASET_MIN_WEIGHT,
        level: env.level_for_footprint(cam.pixel_footprint_rad()),
        faint: Faint::Drop,
    };
    let mut v = render_view_sampled(shape, cam, env, &p, spp, 0, true);
    for x in &mut v.rgb {
        *x *= exposure;
    }
    v
}

fn background(cam: &Camera, env: &EnvMap, exposure: f32) -> Vec<f32> {
    let level = env.level_for_footprint(cam.pixel_footprint_rad());
    (0..cam.width * cam.height)
        .flat_map(|p| {
            env.lookup(
                level,
                cam.to_world(cam.ray_cam(p % cam.width, p / cam.width)),
            )
            .map(|c| c * exposure)
        })
        .collect()
}

/// `tnvs --model photo` (`--bounces all`) at `theta`, as the clip's stages make it: the view's
/// background from the rendering layer, the photo's pixels moved over it with the appearance
/// network's residual, about the pivot the clip turns on (the crop's centre ray).
fn photo_mode(
    scene: &Scene,
    nets: &Networks,
    env: &EnvMap,
    exposure: f32,
    theta: f32,
) -> Result<Vec<f32>> {
    let (w, h) = (scene.width, scene.height);
    let pivot = scene.pivot(DEFAULT_FOV_DEG)?;
    let camera = Camera::orbit_about(pivot, theta, Elevation::LEVEL, w, h, DEFAULT_FOV_DEG)?;
    let mut frame = Frame::new(w, h);
    let params = ShadeParams::new(Ior::DEFAULT, Exposure::new(exposure).unwrap());
    render(
        &RenderInputs::new(&NormalMaps::background(w, h), &camera, env, params),
        &mut frame,
        0,
    )?;
    let (window, mask, photo) = output_geometry(scene, w, h, true);
    let residual = if theta == 0.0 {
        None
    } else {
        let (crop_image, crop_mask) = scene.crop();
        let bg = crop_background(scene, pivot, theta, DEFAULT_FOV_DEG, env, exposure)?;
        let copy = crop_copy(&crop_image, &crop_mask, &bg);
        Some(nets.appearance(&copy, &bg, &crop_mask, theta)?)
    };
    transfer(&mut frame, &photo, &mask, residual.as_deref(), &window);
    Ok(frame.rgb)
}

fn objects(o: &Opts) -> Result<Vec<Object>> {
    test_objects(&Sample {
        envs: &o.envs,
        count: o.count,
        seed: o.seed,
        size: o.size,
        spp: o.spp,
        per_family: o.per_family,
        meshes: o.meshes.as_deref(),
    })
}

#[derive(Default)]
struct Sums {
    n: BTreeMap<&'static str, usize>,
    v: BTreeMap<&'static str, f64>,
}

impl Sums {
    fn add(&mut self, k: &'static str, x: f64) {
        if x.is_finite() {
            *self.n.entry(k).or_default() += 1;
            *self.v.entry(k).or_default() += x;
        }
    }
    fn mean(&self, k: &str) -> String {
        match (self.v.get(k), self.n.get(k)) {
            (Some(v), Some(&n)) if n > 0 => {
                let m = v / n as f64;
                if k.starts_with("SSIM") || k.ends_with("IoU") {
                    format!("{m:.3}")
                } else {
                    format!("{m:.2}")
                }
            }
            _ => "–".into(),
        }
    }
}

/// Writes `rgb` tone-mapped (8-bit sRGB) as a PNG, and `mask` (coverage) as 8-bit grey.
fn dump(dir: &std::path::Path, name: &str, w: usize, h: usize, rgb: &[f32]) -> Result<()> {
    let bytes: Vec<u8> = rgb
        .iter()
        .map(|&x| (tone_map(x) * 255.0 + 0.5) as u8)
        .collect();
    image::save_buffer(
        dir.join(name),
        &bytes,
        w as u32,
        h as u32,
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(())
}

fn dump_mask(dir: &std::path::Path, name: &str, w: usize, h: usize, m: &[f32]) -> Result<()> {
    let bytes: Vec<u8> = m
        .iter()
        .map(|&x| (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
        .collect();
    image::save_buffer(
        dir.join(name),
        &bytes,
        w as u32,
        h as u32,
        image::ExtendedColorType::L8,
    )?;
    Ok(())
}

fn angle_deg(a: glam::Vec3, b: glam::Vec3) -> f64 {
    (a.normalize().dot(b.normalize()).clamp(-1.0, 1.0) as f64)
        .acos()
        .to_degrees()
}

fn main() -> Result<()> {
    let o = opts()?;
    let obs = objects(&o)?;
    let (w, h) = o.size;
    let cam0 = Camera::orbit(0.0, w, h, DEFAULT_FOV_DEG)?;
    if let Some(d) = &o.dump {
        std::fs::create_dir_all(d)?;
    }
    let mut by_family: BTreeMap<String, Sums> = BTreeMap::new();
    let mut sweep: BTreeMap<((usize, usize), usize), Sums> = BTreeMap::new();
    let nets = Networks::embedded().context("the embedded networks")?;
    let t0 = Instant::now();
    println!("object | IoU | sil IoU | fit dB | holds | inside | wall true/fit | N1 ° | outline px | fit s | rev dB | copy dB | relit dB");
    for (k, ob) in obs.iter().enumerate() {
        let photo = truth(&ob.shape, &cam0, &ob.env, o.truth_spp, ob.exposure);
        let mask = &photo.normals.mask;
        if let Some(d) = &o.dump {
            dump(
                d,
                &format!("{k:03}_{}_photo.png", ob.family),
                w,
                h,
                &photo.rgb,
            )?;
            dump_mask(
                d,
                &format!("{k:03}_{}_photomask.png", ob.family),
                w,
                h,
                mask,
            )?;
        }
        let t = Instant::now();
        let fitted = tnvs::revolution::fit(
            &Photo {
                rgb: &photo.rgb,
                mask,
                camera: &cam0,
            },
            Some((&ob.env, Exposure::new(ob.exposure)?)),
            Ior::DEFAULT,
            0,
        );
        let fit_s = t.elapsed().as_secs_f64();
        let sums = by_family.entry(ob.family.clone()).or_default();
        sums.add("objects", 1.0);
        let f = match fitted {
            Ok(f) => f,
            Err(why) => {
                sums.add("recognised %", 0.0);
                sums.add("auto takes %", 0.0);
                println!("{} | refused: {why}", ob.name);
                continue;
            }
        };
        let params = ShadeParams::new(Ior::DEFAULT, Exposure::new(ob.exposure).unwrap());
        let holds = f.holds().is_ok();
        let scene = Scene {
            width: w,
            height: h,
            rgb: photo.rgb.clone(),
            mask: mask.clone(),
            window: CropWindow::from_mask(mask, w, h, &ob.name)?,
            elevation: tnvs::camera::Elevation::LEVEL,
        };
        sums.add(
            "recognised %",
            if f.recognised().is_ok() { 100.0 } else { 0.0 },
        );
        sums.add("auto takes %", if holds { 100.0 } else { 0.0 });
        sums.add("IoU", f.silhouette.mirror_iou);
        sums.add("fit dB", f.psnr_db().unwrap_or(f64::NAN));
        sums.add("fit s", fit_s);
        sums.add("outline px", f.outline_error_px);
        sums.add("sil IoU", f.silhouette_iou);
        let shape = f.solid.shape();
        // First-surface normals at the source view, where both the truth and the fit are hit.
        let (mut e1, mut n1) = (0.0, 0usize);
        for (p, _) in mask.iter().enumerate().filter(|(_, &m)| m >= 0.99) {
            let d = cam0.to_world(cam0.ray_cam(p % w, p / w));
            if let Some(hit) = shape.intersect(cam0.eye, d, 1e-4) {
                let tn = glam::Vec3::new(
                    photo.normals.n1[0][p],
                    photo.normals.n1[1][p],
                    photo.normals.n1[2][p],
                );
                if tn.length_squared() > 0.5 {
                    e1 += angle_deg(hit.normal, tn);
                    n1 += 1;
                }
            }
        }
        let n1_err = e1 / n1.max(1) as f64;
        sums.add("N1 °", n1_err);
        let p = &f.solid.profile;
        let y_wall = p.y[0] + 0.6 * p.height();
        let wall_true = tnvs::revolution::inside::wall_along(&ob.shape, glam::Vec2::ZERO, y_wall);
        let wall_fit = tnvs::revolution::inside::wall_along(&shape, p.axis, y_wall);
        if let (Some(a), Some(b), Inside::Hollow { .. }) = (wall_true, wall_fit, f.solid.inside) {
            if ob.family != "li" && ob.family != "box" && ob.family != "torus" {
                sums.add("wall err %", 100.0 * ((b - a) / a).abs() as f64);
            }
        }
        let inside = tnvs_cli::model::inside_text(&f.solid.inside);
        // The views: exits traced once about the fitted axis, looked up per view.
        let pivot = glam::Vec3::new(p.axis.x, 0.0, p.axis.y);
        let source = Camera::orbit_about(pivot, 0.0, Elevation::LEVEL, w, h, DEFAULT_FOV_DEG)?;
        let t = Instant::now();
        let table = ExitTable::trace(
            &shape,
            &source,
            DEFAULT_IOR,
            Samples {
                edge: o.spp,
                inside: o.inside_spp,
            },
            o.keep,
            0,
        );
        sums.add("table s", t.elapsed().as_secs_f64());
        if std::env::var_os("REV_DIAGNOSE").is_some() {
            // Where the source view's error comes from: the true mesh through the table, and
            // the fitted solid traced as the truth is.
            // The true mesh about its own axis, at the source view (`cam0`).
            let cam_src = &cam0;
            let tt = ExitTable::trace(
                &ob.shape,
                cam_src,
                DEFAULT_IOR,
                Samples::everywhere(o.spp),
                o.keep,
                0,
            );
            let a = tt.frame(None, cam_src, cam_src, &ob.env, params, 0)?.rgb;
            let b = truth(&shape, cam_src, &ob.env, o.truth_spp, ob.exposure).rgb;
            let c = table.frame(None, &source, &source, &ob.env, params, 0)?.rgb;
            // The fitted outer profile against the true one (a level ray from outside).
            let radius = |sh: &dyn Shape, y: f32| {
                sh.intersect(
                    glam::Vec3::new(p.axis.x + 5.0, y, p.axis.y),
                    glam::Vec3::NEG_X,
                    1e-4,
                )
                .map(|hit| 5.0 - hit.t)
            };
            let px_size = 3.0 * cam_src.pixel_footprint_rad();
            let (mut dr, mut ds, mut nr) = (0.0f64, 0.0f64, 0usize);
            for k in 1..p.y.len() - 1 {
                let (y0, y1) = (p.y[k - 1], p.y[k + 1]);
                if let (Some(a), Some(b), Some(c)) = (
                    radius(&ob.shape, p.y[k]),
                    radius(&ob.shape, y0),
                    radius(&ob.shape, y1),
                ) {
                    dr += ((p.r[k] - a).abs() / px_size) as f64;
                    let slope_true = ((c - b) / (y1 - y0)).atan();
                    let slope_fit = ((p.r[k + 1] - p.r[k - 1]) / (y1 - y0)).atan();
                    ds += ((slope_true - slope_fit).abs() as f64).to_degrees();
                    if std::env::var_os("REV_PROFILE").is_some() {
                        eprintln!(
                            "{} {:.4} {:.4} {:.4} {:.2} {:.2}",
                            ob.family,
                            p.y[k],
                            a,
                            p.r[k],
                            slope_true.to_degrees(),
                            slope_fit.to_degrees()
                        );
                    }
                    nr += 1;
                }
            }
            // The true outer profile with the fitted inside: what the outline costs.
            let true_r: Vec<f32> =
                p.y.iter()
                    .zip(&p.r)
                    .map(|(&y, &r)| radius(&ob.shape, y).unwrap_or(r))
                    .collect();
            let true_outer = tnvs::revolution::Solid {
                profile: tnvs::revolution::Profile {
                    r: true_r,
                    ..p.clone()
                },
                inside: f.solid.inside,
            };
            let d = truth(
                &true_outer.shape(),
                cam_src,
                &ob.env,
                o.truth_spp,
                ob.exposure,
            )
            .rgb;
            println!(
                "  true outer profile, fitted inside, traced as truth: {:.2} dB",
                psnr(&d, &photo.rgb, Some(mask))
            );
            println!(
                "  profile: mean |Δr| {:.2} px, slope {:.2}° over {nr} heights",
                dr / nr.max(1) as f64,
                ds / nr.max(1) as f64
            );
            println!(
                "  diagnose {}: true mesh via table {:.2} dB, fitted solid traced as truth {:.2} dB, fitted via table {:.2} dB",
                ob.name,
                psnr(&a, &photo.rgb, Some(mask)),
                psnr(&b, &photo.rgb, Some(mask)),
                psnr(&c, &photo.rgb, Some(mask))
            );
        }
        // The ceiling (`REV_CEILING=1`): the true mesh through the table, traced about its own
        // axis, at the clip's samples and at 16 rays in every pixel with 64 exits.
        let ceiling = if std::env::var_os("REV_CEILING").is_some() {
            let at = |spp, keep| ExitTable::trace(&ob.shape, &cam0, DEFAULT_IOR, spp, keep, 0);
            let clip = Samples {
                edge: o.spp,
                inside: o.inside_spp,
            };
            let fine = std::env::var("REV_CEILING_FINE").unwrap_or_else(|_| "16,16,64".into());
            let fine: Vec<usize> = fine
                .split(',')
                .map(|v| v.parse())
                .collect::<Result<_, _>>()
                .ok()
                .filter(|v: &Vec<usize>| v.len() == 3)
                .with_context(|| format!("REV_CEILING_FINE={fine}: expected EDGE,INSIDE,KEEP"))?;
            let fine_spp = Samples {
                edge: fine[0],
                inside: fine[1],
            };
            Some((at(clip, o.keep), at(fine_spp, fine[2])))
        } else {
            None
        };
        // In the photo's own map the clip's frames are corrected by the photo
        // (`src/revolution/from_photo.rs`), against the table's own source view.
        let fit0 = table.frame(None, &source, &source, &ob.env, params, 0)?.rgb;
        let (mut rev_db, mut copy_db, mut relit_db) = (0.0, 0.0, 0.0);
        for &theta in &ANGLES {
            let cam = Camera::orbit(theta, w, h, DEFAULT_FOV_DEG)?;
            let view = Camera::orbit_about(pivot, theta, Elevation::LEVEL, w, h, DEFAULT_FOV_DEG)?;
            let tv = truth(&ob.shape, &cam, &ob.env, o.truth_spp, ob.exposure);
            let tm = Some(&tv.normals.mask[..]);
            let bg = background(&cam, &ob.env, ob.exposure);
            let t = Instant::now();
            let mut ours = table.frame(None, &view, &source, &ob.env, params, 0)?.rgb;
            let raw = (o.dump.is_some() && std::env::var_os("REV_DUMP_RAW").is_some())
                .then(|| ours.clone());
            tnvs::revolution::from_photo::correct(&mut ours, &fit0, &photo.rgb, mask, &bg, w);
            sums.add("ms/frame", 1e3 * t.elapsed().as_secs_f64());
            let copy: Vec<f32> = (0..w * h * 3)
                .map(|k| mask[k / 3] * photo.rgb[k] + (1.0 - mask[k / 3]) * bg[k])
                .collect();
            let re_truth = truth(&ob.shape, &cam, &ob.relight, o.truth_spp, ob.exposure);
            let re_ours = table
                .frame(None, &view, &source, &ob.relight, params, 0)?
                .rgb;
            let (a, b, c) = (
                psnr(&ours, &tv.rgb, tm),
                psnr(&copy, &tv.rgb, tm),
                psnr(&re_ours, &re_truth.rgb, Some(&re_truth.normals.mask[..])),
            );
            if let Some((clip, fine)) = &ceiling {
                for (name, tab) in [("ceiling dB", clip), ("ceiling 16 dB", fine)] {
                    let img = tab.frame(None, &cam, &cam0, &ob.env, params, 0)?.rgb;
                    sums.add(name, psnr(&img, &tv.rgb, tm));
                }
                // The true shape's frames corrected by the photo, as the clip's are.
                let at0 = clip.frame(None, &cam0, &cam0, &ob.env, params, 0)?.rgb;
                let mut img = clip.frame(None, &cam, &cam0, &ob.env, params, 0)?.rgb;
                tnvs::revolution::from_photo::correct(&mut img, &at0, &photo.rgb, mask, &bg, w);
                sums.add("ceiling corrected dB", psnr(&img, &tv.rgb, tm));
            }
            sums.add("rev dB", a);
            sums.add("copy dB", b);
            sums.add("relit dB", c);
            sums.add("SSIM rev", ssim(&ours, &tv.rgb, w, h, tm));
            sums.add("SSIM copy", ssim(&copy, &tv.rgb, w, h, tm));
            // `--model photo`, and `--model auto`: the revolution model where it holds, else copy.
            let photo_view = photo_mode(&scene, &nets, &ob.env, ob.exposure, theta)?;
            let auto = if holds { &ours } else { &copy };
            sums.add("photo dB", psnr(&photo_view, &tv.rgb, tm));
            sums.add("SSIM photo", ssim(&photo_view, &tv.rgb, w, h, tm));
            sums.add("auto dB", psnr(auto, &tv.rgb, tm));
            sums.add("SSIM auto", ssim(auto, &tv.rgb, w, h, tm));
            sums.add(
                "SSIM relit",
                ssim(
                    &re_ours,
                    &re_truth.rgb,
                    w,
                    h,
                    Some(&re_truth.normals.mask[..]),
                ),
            );
            (rev_db, copy_db, relit_db) = (rev_db + a / 6.0, copy_db + b / 6.0, relit_db + c / 6.0);
            if let Some(d) = &o.dump {
                let stem = format!("{k:03}_{}_{theta:+}", ob.family);
                dump(d, &format!("{stem}_truth.png"), w, h, &tv.rgb)?;
                if let Some(raw) = &raw {
                    dump(d, &format!("{stem}_raw.png"), w, h, raw)?;
                    dump(d, &format!("{stem}_src.png"), w, h, &photo.rgb)?;
                    dump(d, &format!("{stem}_fit0.png"), w, h, &fit0)?;
                }
                dump(d, &format!("{stem}_rev.png"), w, h, &ours)?;
                dump(d, &format!("{stem}_copy.png"), w, h, &copy)?;
                dump(d, &format!("{stem}_photo.png"), w, h, &photo_view)?;
                dump(d, &format!("{stem}_auto.png"), w, h, auto)?;
                dump(d, &format!("{stem}_retruth.png"), w, h, &re_truth.rgb)?;
                dump(d, &format!("{stem}_relit.png"), w, h, &re_ours)?;
                dump_mask(d, &format!("{stem}_mask.png"), w, h, &tv.normals.mask)?;
                dump_mask(
                    d,
                    &format!("{stem}_remask.png"),
                    w,
                    h,
                    &re_truth.normals.mask,
                )?;
            }
            if o.sweep && theta == 6.0 {
                for (edge, inside) in [(4, 1), (4, 2), (4, 4), (16, 4), (16, 16)] {
                    for keep in [1, 2, 4, 8, 16, 64] {
                        let spp = Samples { edge, inside };
                        let tt = Instant::now();
                        let tab = ExitTable::trace(&shape, &source, DEFAULT_IOR, spp, keep, 0);
                        let trace_ms = 1e3 * tt.elapsed().as_secs_f64();
                        let tt = Instant::now();
                        let img = tab.frame(None, &view, &source, &ob.env, params, 0)?.rgb;
                        let s = sweep.entry(((edge, inside), keep)).or_default();
                        s.add("frame ms", 1e3 * tt.elapsed().as_secs_f64());
                        s.add("trace ms", trace_ms);
                        s.add("dB", psnr(&img, &tv.rgb, tm));
                        s.add(
                            "exits/px",
                            tab.exit_count() as f64 / tab.pixels.len().max(1) as f64,
                        );
                    }
                }
            }
        }
        let wall = match (wall_true, wall_fit) {
            (Some(a), Some(b)) => format!("{a:.3}/{b:.3}"),
            _ => "–".into(),
        };
        println!(
            "{} | {:.4} | {:.4} | {:.2} | {} | {inside} | {wall} | {n1_err:.2} | {:.2} | {fit_s:.2} | {rev_db:.2} | {copy_db:.2} | {relit_db:.2}",
            ob.name,
            f.silhouette.mirror_iou,
            f.silhouette_iou,
            f.psnr_db().unwrap_or(f64::NAN),
            if holds { "yes" } else { "no" },
            f.outline_error_px,
        );
    }
    let cols = [
        "objects",
        "recognised %",
        "auto takes %",
        "IoU",
        "sil IoU",
        "fit dB",
        "outline px",
        "N1 °",
        "wall err %",
        "rev dB",
        "ceiling dB",
        "ceiling 16 dB",
        "ceiling corrected dB",
        "copy dB",
        "photo dB",
        "auto dB",
        "SSIM rev",
        "SSIM copy",
        "SSIM photo",
        "SSIM auto",
        "relit dB",
        "SSIM relit",
        "fit s",
        "table s",
        "ms/frame",
    ];
    println!("\n| family | {} |", cols.join(" | "));
    println!("|---|{}", "---|".repeat(cols.len()));
    let order: Vec<String> = MIX
        .iter()
        .map(|(f, _)| f.to_string())
        .chain(["mesh files".to_string()])
        .collect();
    for fam in order {
        if let Some(s) = by_family.get(&fam) {
            let objects = s.n.get("objects").copied().unwrap_or(0);
            let cells: Vec<String> = cols
                .iter()
                .map(|c| {
                    if *c == "objects" {
                        objects.to_string()
                    } else {
                        s.mean(c)
                    }
                })
                .collect();
            println!("| {fam} | {} |", cells.join(" | "));
        }
    }
    if o.sweep {
        println!("\n| rays per silhouette / inside pixel | exits kept | exits/px | dB at 6° | trace ms | frame ms |\n|---|---|---|---|---|---|");
        for (((edge, inside), keep), s) in &sweep {
            println!(
                "| {edge} / {inside} | {keep} | {} | {} | {} | {} |",
                s.mean("exits/px"),
                s.mean("dB"),
                s.mean("trace ms"),
                s.mean("frame ms")
            );
        }
    }
    println!(
        "\n{} objects in {:.0} s",
        obs.len(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
