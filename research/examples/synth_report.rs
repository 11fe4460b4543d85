//! How much of a glass object the two-bounce rendering layer can explain: for each shape
//! family, traced full-path views against the two-bounce layer (both `M_err` shadings of the
//! rendering layer, fed the tracer's own normals: the layer's ceiling), the share of object
//! pixels with total internal reflection on the two-bounce path, and the tracer's speed.
//!
//! `python3 models/data/fetch_assets.py && cargo run --release -p tnvs-research --example synth_report -- assets/envmaps 4`
//!
//! Masked PSNR (docs/design.md "Metrics": tone-mapped, over the object's coverage), views θ = 0° and 6°,
//! 256×192, 4 samples per pixel, depth 16, exposure set so the map's mean is 0.18.

use std::time::Instant;
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::envmap::EnvMap;
use tnvs::metrics::psnr;
use tnvs::quantity::{Exposure, Ior};
use tnvs::render::{render, Frame, MathMode, RenderInputs, ShadeParams, TirShading, DEFAULT_IOR};
use tnvs::synth::families::{family_mesh, FAMILIES};
use tnvs::trace::bvh::MeshShape;
use tnvs::trace::path::TraceParams;
use tnvs::trace::view::render_view;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = args.get(1).map(String::as_str).unwrap_or("assets/envmaps");
    let per_family: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(4);
    let mut envs: Vec<_> = std::fs::read_dir(dir)
        .expect("an environment-map folder")
        .map(|e| e.unwrap().path())
        .collect();
    envs.sort();
    let envs: Vec<EnvMap> = envs
        .iter()
        .map(|p| tnvs::envmap::load(p).unwrap().0)
        .collect();
    let (w, h) = (256, 192);
    println!("| family | views | TIR (% of object px) | PSNR full vs two-bounce, drop (dB) | … reflect-inside (dB) | rays/s |");
    println!("|---|---|---|---|---|---|");
    let mut all = [0.0f64; 3];
    let mut n_all = 0;
    for family in FAMILIES {
        let (mut tir, mut obj, mut p_drop, mut p_in, mut rays, mut secs, mut views) =
            (0usize, 0usize, 0.0f64, 0.0f64, 0u64, 0.0f64, 0);
        for seed in 1..=per_family {
            let shape = MeshShape::new(family_mesh(family, seed).unwrap());
            let k = (seed as usize * 7 + family.len()) % envs.len();
            let env = envs[k].clone().with_yaw(37.0 * seed as f32).unwrap();
            let exposure = 0.18 / env.mean_radiance().max(1e-6);
            for theta in [0.0, 6.0] {
                let cam = Camera::orbit(theta, w, h, DEFAULT_FOV_DEG).unwrap();
                let level = env.level_for_footprint(cam.pixel_footprint_rad());
                let t0 = Instant::now();
                let v = render_view(
                    &shape,
                    &cam,
                    &env,
                    &TraceParams {
                        ior: DEFAULT_IOR,
                        max_depth: 16,
                        min_weight: 1e-4,
                        level,
                        faint: tnvs::trace::path::Faint::Drop,
                    },
                    4,
                    0,
                );
                secs += t0.elapsed().as_secs_f64();
                rays += v.rays;
                let full: Vec<f32> = v.rgb.iter().map(|x| x * exposure).collect();
                let mut frames = Vec::new();
                for tir_mode in [TirShading::Drop, TirShading::ReflectInside] {
                    let p = ShadeParams::new(Ior::DEFAULT, Exposure::new(exposure).unwrap())
                        .with_math(MathMode::Exact)
                        .with_tir(tir_mode);
                    let mut f = Frame::new(w, h);
                    render(
                        &RenderInputs {
                            level,
                            ..RenderInputs::new(&v.normals, &cam, &env, p)
                        },
                        &mut f,
                        0,
                    )
                    .unwrap();
                    frames.push(f);
                }
                p_drop += psnr(&frames[0].rgb, &full, Some(&v.normals.mask));
                p_in += psnr(&frames[1].rgb, &full, Some(&v.normals.mask));
                tir += frames[0].tir_pixels();
                obj += v.normals.mask.iter().filter(|&&m| m > 0.0).count();
                views += 1;
            }
        }
        let (a, b) = (p_drop / views as f64, p_in / views as f64);
        let t = 100.0 * tir as f64 / obj.max(1) as f64;
        all[0] += t;
        all[1] += a;
        all[2] += b;
        n_all += 1;
        println!(
            "| {family} | {views} | {t:.1} | {a:.2} | {b:.2} | {:.2e} |",
            rays as f64 / secs
        );
    }
    let n = n_all as f64;
    println!(
        "| mean of families | | {:.1} | {:.2} | {:.2} | |",
        all[0] / n,
        all[1] / n,
        all[2] / n
    );
}
