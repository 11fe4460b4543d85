//! What the polynomial atan2/acos cost: their maximum error against f64, and the PSNR of
//! frames rendered with them against the same frames rendered with libm, on the bench scene
//! and on analytic spheres and noisy normals.
//!
//! `cargo run --release -p tnvs-research --example fastmath_report`

use glam::Vec3;
use tnvs::analytic::{sphere, wavy_slab};
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::colour::linear_to_srgb8;
use tnvs::envmap::procedural;
use tnvs::metrics::psnr;
use tnvs::normals::NormalMaps;
use tnvs::quantity::{Exposure, Ior};
use tnvs::render::{render, Frame, MathMode, RenderInputs, ShadeParams, DEFAULT_IOR};

fn max_errors() -> (f64, f64) {
    let n = 2_000_000;
    let (mut ea, mut ec) = (0.0_f64, 0.0_f64);
    for k in 0..n {
        let phi = (k as f64 + 0.5) / n as f64 * std::f64::consts::TAU - std::f64::consts::PI;
        let (y, x) = (phi.sin() as f32, phi.cos() as f32);
        let e = (tnvs::fastmath::atan2(y, x) as f64 - (y as f64).atan2(x as f64)).abs();
        ea = ea.max(e.min((e - std::f64::consts::TAU).abs()));
        let c = -1.0 + 2.0 * (k as f32 + 0.5) / n as f32;
        ec = ec.max((tnvs::fastmath::acos(c) as f64 - (c as f64).acos()).abs());
    }
    (ea, ec)
}

fn noisy(w: usize, h: usize) -> NormalMaps {
    let mut m = NormalMaps::background(w, h);
    let mut rng = tnvs::synth::rng::Rng::new(0x9e37_79b9);
    let mut r = || rng.range(-1.0, 1.0);
    for j in 0..h {
        for i in 0..w {
            let n1 = Vec3::new(0.9 * r(), 0.9 * r(), 0.4 + 0.6 * r().abs());
            let n2 = Vec3::new(1.2 * r(), 1.2 * r(), 0.2 + r().abs());
            m.set(i, j, n1, n2, 1.0);
        }
    }
    m
}

fn main() {
    let (ea, ec) = max_errors();
    println!("max |fast atan2 − f64 atan2| = {ea:.3e} rad, max |fast acos − f64 acos| = {ec:.3e} rad (2e6 samples each)");
    println!(
        "a texel of a 1024-wide map is {:.3e} rad, so the worst error is {:.2e} texel\n",
        std::f64::consts::TAU / 1024.0,
        ea.max(ec) / (std::f64::consts::TAU / 1024.0)
    );
    let (w, h) = (480, 360);
    let env = procedural::test_sky(1024, 512);
    println!("| scene (480×360, 1024×512 test sky) | PSNR fast vs exact, full frame (dB) | max |Δ| linear | 8-bit values that differ |");
    println!("|---|---|---|---|");
    let slab = wavy_slab(w, h);
    let rand = noisy(w, h);
    for theta in [-9.0_f32, 0.0, 5.0] {
        let cam = Camera::orbit(theta, w, h, DEFAULT_FOV_DEG).unwrap();
        let ball = sphere(&cam, DEFAULT_IOR);
        for (name, normals) in [
            ("wavy slab (bench)", &slab),
            ("unit sphere", &ball),
            ("noisy normals", &rand),
        ] {
            let mut frames = [Frame::new(w, h), Frame::new(w, h)];
            for (f, math) in frames.iter_mut().zip([MathMode::Exact, MathMode::Fast]) {
                let p = ShadeParams::new(Ior::DEFAULT, Exposure::ONE).with_math(math);
                render(&RenderInputs::new(normals, &cam, &env, p), f, 0).unwrap();
            }
            let [exact, fast] = &frames;
            let max_d = exact
                .rgb
                .iter()
                .zip(&fast.rgb)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max);
            let diff8 = exact
                .rgb
                .iter()
                .zip(&fast.rgb)
                .filter(|(a, b)| linear_to_srgb8(**a) != linear_to_srgb8(**b))
                .count();
            println!(
                "| {name}, θ = {theta}° | {:.1} | {max_d:.2e} | {diff8} of {} |",
                psnr(&exact.rgb, &fast.rgb, None),
                exact.rgb.len()
            );
        }
    }
}
