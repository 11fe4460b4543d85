//! What the tracer's pruning costs and buys: for a few objects per shape family, the full-path
//! layer at a given branch-weight threshold and depth against the finest setting (threshold
//! 1e-5, depth 32), as masked PSNR (docs/design.md "Metrics", tone-mapped) and rays per object pixel and time.
//! It sets the dataset's defaults (issue "Ground-truth synthesizer": the training set must
//! build in 30 minutes on two cores).
//!
//! `cargo run --release -p tnvs-research --example prune_report -- assets/envmaps 2`

use std::time::Instant;
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::metrics::psnr;
use tnvs::render::DEFAULT_IOR;
use tnvs::synth::families::{family_mesh, FAMILIES};
use tnvs::trace::bvh::MeshShape;
use tnvs::trace::path::TraceParams;
use tnvs::trace::view::render_view;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = args.get(1).map(String::as_str).unwrap_or("assets/envmaps");
    let per_family: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2);
    let mut envs: Vec<_> = std::fs::read_dir(dir)
        .expect("an environment-map folder")
        .map(|e| e.unwrap().path())
        .collect();
    envs.sort();
    let (w, h) = (256, 192);
    let settings: [(f32, u32); 6] = [
        (1e-4, 16),
        (3e-3, 24),
        (1e-2, 24),
        (3e-2, 24),
        (1e-2, 32),
        (3e-2, 32),
    ];
    println!("| min weight | depth | masked PSNR vs 1e-5/32 (dB, mean / min) | rays per object px | time vs 1e-4/16 |");
    println!("|---|---|---|---|---|");
    let mut rows = vec![(0.0f64, f64::INFINITY, 0u64, 0.0f64); settings.len()];
    let mut obj_px = 0usize;
    let mut n = 0;
    for family in FAMILIES {
        for seed in 1..=per_family {
            let shape = MeshShape::new(family_mesh(family, seed).unwrap());
            let k = (seed as usize * 5 + family.len()) % envs.len();
            let env = tnvs::envmap::load(&envs[k])
                .unwrap()
                .0
                .with_yaw(53.0 * seed as f32)
                .unwrap();
            let cam = Camera::orbit(3.0, w, h, DEFAULT_FOV_DEG).unwrap();
            let level = env.level_for_footprint(cam.pixel_footprint_rad());
            let reference = render_view(
                &shape,
                &cam,
                &env,
                &TraceParams {
                    ior: DEFAULT_IOR,
                    max_depth: 32,
                    min_weight: 1e-5,
                    level,
                    faint: tnvs::trace::path::Faint::Drop,
                },
                1,
                1,
            );
            let mask = reference.normals.mask.clone();
            obj_px += mask.iter().filter(|&&m| m > 0.0).count();
            n += 1;
            for (r, &(mw, depth)) in rows.iter_mut().zip(&settings) {
                let t0 = Instant::now();
                let v = render_view(
                    &shape,
                    &cam,
                    &env,
                    &TraceParams {
                        ior: DEFAULT_IOR,
                        max_depth: depth,
                        min_weight: mw,
                        level,
                        faint: tnvs::trace::path::Faint::Drop,
                    },
                    1,
                    1,
                );
                r.3 += t0.elapsed().as_secs_f64();
                let p = psnr(&v.rgb, &reference.rgb, Some(&mask));
                r.0 += p;
                r.1 = r.1.min(p);
                r.2 += v.rays;
            }
        }
    }
    let base = rows[0].3;
    for (r, &(mw, depth)) in rows.iter().zip(&settings) {
        println!(
            "| {mw:e} | {depth} | {:.1} / {:.1} | {:.1} | {:.2} |",
            r.0 / n as f64,
            r.1,
            r.2 as f64 / obj_px as f64,
            r.3 / base
        );
    }
}
