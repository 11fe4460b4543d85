//! Where a `--bounces layers` frame's time goes (issue "Layered scene model", the clip's
//! budget): the photo's layered S1 layers meshed as the clip meshes them, then one frame at
//! each angle traced with the clip's path policy, timed; prints the mesh's size, the object's
//! pixels, rays per object pixel and the median time of a frame, per thread count.
//!
//!     cargo run --release -p tnvs-research --example layer_frame_cost -- [IN.png MASK.png] [--size 480x360] [--runs 5]
//!
//! Defaults: the README's fixture (`tests/fixtures/bottle.png` and its mask), 480×360, the
//! embedded networks and procedural sky, angles −9°, 0°, 3°, 9°.

use anyhow::{Context, Result};
use std::time::Instant;
use tnvs::camera::{Camera, Elevation, DEFAULT_FOV_DEG};
use tnvs::pipeline::{CLIP_TRACE_DEPTH, CLIP_TRACE_MIN_WEIGHT};
use tnvs::trace::path::{Faint, TraceParams};

fn main() -> Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut take = |flag: &str, default: &str| -> String {
        match args.iter().position(|a| a == flag) {
            Some(i) => {
                let v = args.get(i + 1).cloned().unwrap_or_default();
                args.drain(i..(i + 2).min(args.len()));
                v
            }
            None => default.to_string(),
        }
    };
    let (w, h) = tnvs_cli::args::parse_size("--size", &take("--size", "480x360"))?;
    let runs: usize = take("--runs", "5").parse().context("--runs")?;
    let (input, mask) = match &args[..] {
        [i, m] => (i.clone(), m.clone()),
        [] => (
            "tests/fixtures/bottle.png".to_string(),
            "tests/fixtures/bottle_mask.png".to_string(),
        ),
        _ => anyhow::bail!("usage: layer_frame_cost [IN MASK] [--size WxH] [--runs N]"),
    };
    let scene =
        tnvs_cli::inputs::load_scene(&input, Some(std::path::Path::new(&mask)), true, None)?;
    let nets = tnvs::infer::Networks::embedded()?;
    let env = tnvs_cli::inputs::load_envs(&[], true, 0.0)?.remove(0);
    let (window, out_mask, _) = tnvs::scene::output_geometry(&scene, w, h, false);
    let pivot = scene.pivot(DEFAULT_FOV_DEG)?;
    let (image, crop_mask) = scene.crop();
    let source = Camera::orbit_about(pivot, 0.0, Elevation::LEVEL, w, h, DEFAULT_FOV_DEG)?;
    let t = Instant::now();
    let pred = nets.s1_layers(&image, &crop_mask, &window.rays(&source, tnvs::infer::SIZE))?;
    let t_net = t.elapsed();
    let (layers, _) = tnvs::layers::predicted::to_layers(&pred, &crop_mask, tnvs::infer::SIZE)?;
    let t = Instant::now();
    let (mesh, stats) = tnvs::layers::mesh::mesh_crop_layers(&layers, &source, &window)?;
    let t_mesh = t.elapsed();
    let object_px: f32 = out_mask.iter().sum();
    println!(
        "{input} at {w}x{h}: layered S1 {:.1} ms, meshing {:.1} ms, {} triangles, {:.0} object pixels ({:.1} % of the frame)",
        t_net.as_secs_f64() * 1e3,
        t_mesh.as_secs_f64() * 1e3,
        stats.triangles,
        object_px,
        100.0 * object_px / (w * h) as f32
    );
    // The first-hit pass alone (what `render_radiance` does first, on the calling thread).
    let cam = Camera::orbit_about(pivot, 3.0, Elevation::LEVEL, w, h, DEFAULT_FOV_DEG)?;
    let mut times = Vec::new();
    for _ in 0..runs {
        let t = Instant::now();
        let n = (0..w * h)
            .filter(|&k| {
                tnvs::trace::shape::Shape::intersect(
                    &mesh,
                    cam.eye,
                    cam.to_world(cam.ray_cam(k % w, k / w)),
                    1e-4,
                )
                .is_some()
            })
            .count();
        times.push(t.elapsed().as_secs_f64());
        std::hint::black_box(n);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "first-hit pass at +3°: {:.1} ms (median of {runs})",
        times[runs / 2] * 1e3
    );
    for threads in [1, 2] {
        for theta in [-9.0f32, 0.0, 3.0, 9.0] {
            let cam = Camera::orbit_about(pivot, theta, Elevation::LEVEL, w, h, DEFAULT_FOV_DEG)?;
            let p = TraceParams {
                ior: tnvs::render::DEFAULT_IOR,
                max_depth: CLIP_TRACE_DEPTH,
                min_weight: CLIP_TRACE_MIN_WEIGHT,
                level: env.level_for_footprint(cam.pixel_footprint_rad()),
                faint: Faint::Environment,
            };
            let mut times = Vec::new();
            let mut rays = 0;
            for _ in 0..runs {
                let t = Instant::now();
                let v = tnvs::trace::view::render_radiance(&mesh, &cam, &env, &p, 4, threads);
                times.push(t.elapsed().as_secs_f64());
                rays = v.rays;
            }
            times.sort_by(f64::total_cmp);
            println!(
                "threads {threads} θ {theta:+}°: {:.1} ms a frame (median of {runs}), {:.2} rays a frame per object pixel (every pixel's first ray counted)",
                times[runs / 2] * 1e3,
                rays as f64 / object_px as f64
            );
        }
    }
    Ok(())
}
