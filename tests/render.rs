//! Integration tests of the rendering layer: the golden set (`tests/golden/cases.json`),
//! the lane kernel against the plain reference, closed forms (IoR 1 is invisible), and the
//! hard cases (grazing, zero/NaN normals, extreme IoR, odd sizes, poisoned environment maps).
//!
//! Goldens: `cargo run --release -p xtask -- bless` (`TNVS_BLESS=1 cargo test --release --test
//! render`) rewrites them; a failing comparison writes `target/golden-diff/NAME.{actual,expected,diff}.png`.

use glam::Vec3;
use std::path::{Path, PathBuf};
use tnvs::analytic;
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::encode::still::write_png_rgb;
use tnvs::envmap::{procedural, EnvMap};
use tnvs::exrio;
use tnvs::normals::NormalMaps;
use tnvs::quantity::{Exposure, Ior};
use tnvs::render::{
    lanes, reference, render, render_with_kernel, Frame, MathMode, RenderInputs, ShadeParams,
    TirShading, DEFAULT_IOR,
};

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn blessing() -> bool {
    std::env::var_os("TNVS_BLESS").is_some_and(|v| v != "0")
}

/// A tiny deterministic hash → [0, 1).
fn hash01(mut x: u32) -> f32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    (x >> 8) as f32 / (1u32 << 24) as f32
}

/// Noisy camera-facing normals with soft coverage, including pixels that totally reflect
/// inside, zero-coverage holes and one of every kind of broken normal.
fn bumpy_normals(w: usize, h: usize) -> NormalMaps {
    let mut m = NormalMaps::background(w, h);
    for j in 0..h {
        for i in 0..w {
            let k = (j * w + i) as u32;
            let r = |s: u32| hash01(k.wrapping_mul(8).wrapping_add(s)) * 2.0 - 1.0;
            let n1 = Vec3::new(0.9 * r(0), 0.9 * r(1), 0.4 + 0.6 * r(2).abs());
            let n2 = Vec3::new(1.2 * r(3), 1.2 * r(4), 0.2 + r(5).abs());
            let cov = (1.2 * hash01(k.wrapping_mul(8).wrapping_add(6))).min(1.0);
            let cov = if cov < 0.1 { 0.0 } else { cov };
            // Not unit length on purpose: the renderer renormalises.
            m.set(i, j, n1 * 1.7, n2 * 0.6, cov);
        }
    }
    if w < 5 {
        return m;
    }
    m.set(0, 0, Vec3::ZERO, Vec3::Z, 1.0);
    m.set(1, 0, Vec3::splat(f32::NAN), Vec3::Z, 1.0);
    m.set(2, 0, Vec3::new(f32::INFINITY, 0.0, 1.0), Vec3::Z, 1.0);
    m.set(3, 0, Vec3::Z, Vec3::Z, f32::NAN);
    m.set(4, 0, Vec3::Z, Vec3::Z, 7.0);
    m
}

fn sky() -> EnvMap {
    procedural::test_sky(64, 32)
}

fn render_with(
    normals: &NormalMaps,
    cam: &Camera,
    env: &EnvMap,
    params: ShadeParams,
    threads: usize,
) -> Frame {
    let inp = RenderInputs::new(normals, cam, env, params);
    let mut f = Frame::new(cam.width, cam.height);
    render(&inp, &mut f, threads).unwrap();
    f
}

fn reference_of(normals: &NormalMaps, cam: &Camera, env: &EnvMap, params: ShadeParams) -> Frame {
    let inp = RenderInputs::new(normals, cam, env, params);
    let mut f = Frame::new(cam.width, cam.height);
    reference::render_reference(&inp, &mut f);
    f
}

/// Largest |a − b| / max(1, |b|).
fn max_rel(a: &[f32], b: &[f32]) -> (f32, usize) {
    a.iter()
        .zip(b)
        .enumerate()
        .fold((0.0, 0), |(m, at), (k, (x, y))| {
            let e = (x - y).abs() / y.abs().max(1.0);
            if e > m {
                (e, k)
            } else {
                (m, at)
            }
        })
}

fn assert_finite(f: &Frame) {
    assert!(
        f.rgb.iter().all(|v| v.is_finite() && *v >= 0.0),
        "non-finite or negative output"
    );
}

fn exact(ior: f32) -> ShadeParams {
    ShadeParams::new(Ior::new(ior).unwrap(), Exposure::ONE).with_math(MathMode::Exact)
}

// ---------------------------------------------------------------- golden set

fn ensure_golden_inputs() {
    let dir = golden_dir();
    if !blessing() {
        return;
    }
    let cam = Camera::orbit(0.0, 96, 72, DEFAULT_FOV_DEG).unwrap();
    analytic::sphere(&cam, DEFAULT_IOR)
        .write_exr(&dir.join("sphere_normals.exr"), &[])
        .unwrap();
    bumpy_normals(64, 48)
        .write_exr(&dir.join("bumpy_normals.exr"), &[])
        .unwrap();
    let [r, g, b] = tnvs::encode::still::planes_of(&procedural::test_sky_rgb(64, 32));
    exrio::write(
        &dir.join("env_sky.exr"),
        64,
        32,
        &[("R", &r), ("G", &g), ("B", &b)],
    )
    .unwrap();
}

fn write_diff_images(name: &str, w: usize, h: usize, actual: &[f32], expected: &[f32]) -> PathBuf {
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/golden-diff");
    std::fs::create_dir_all(&out).unwrap();
    let diff: Vec<f32> = actual
        .iter()
        .zip(expected)
        .map(|(a, b)| ((a - b).abs() * 1000.0).min(1.0))
        .collect();
    write_png_rgb(&out.join(format!("{name}.actual.png")), w, h, actual).unwrap();
    write_png_rgb(&out.join(format!("{name}.expected.png")), w, h, expected).unwrap();
    write_png_rgb(&out.join(format!("{name}.diff.png")), w, h, &diff).unwrap();
    out
}

#[test]
fn golden_set_reproduces() {
    ensure_golden_inputs();
    let dir = golden_dir();
    let spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("cases.json")).unwrap()).unwrap();
    let tol = spec["tolerance_rel"].as_f64().unwrap() as f32;
    let cases = spec["cases"].as_array().unwrap();
    assert!(cases.len() >= 5);
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let num = |k: &str| case[k].as_f64().unwrap() as f32;
        let (normals, _) =
            NormalMaps::read_exr(&dir.join(case["normals"].as_str().unwrap())).unwrap();
        let env = tnvs::envmap::load(&dir.join(case["env"].as_str().unwrap()))
            .unwrap()
            .0
            .with_yaw(num("yaw_deg"))
            .unwrap();
        let cam = Camera::orbit(
            num("angle_deg"),
            normals.width,
            normals.height,
            num("fov_deg"),
        )
        .unwrap();
        let tir = match case["tir"].as_str().unwrap() {
            "drop" => TirShading::Drop,
            "reflect_inside" => TirShading::ReflectInside,
            other => panic!("{name}: unknown tir mode {other}"),
        };
        let params = ShadeParams::new(
            Ior::new(num("ior")).unwrap(),
            Exposure::new(num("exposure")).unwrap(),
        )
        .with_math(MathMode::Exact)
        .with_tir(tir);
        let level = case["level"].as_u64().unwrap() as usize;
        let mut inp = RenderInputs::new(&normals, &cam, &env, params);
        assert_eq!(
            inp.level, level,
            "{name}: the level the renderer picks for this camera"
        );
        inp.level = level;
        let mut frame = Frame::new(cam.width, cam.height);
        render(&inp, &mut frame, 2).unwrap();
        let path = dir.join(case["expected"].as_str().unwrap());
        if blessing() {
            tnvs::encode::still::write_frame(&path, &frame).unwrap();
            continue;
        }
        let mut want = exrio::read(&path)
            .unwrap_or_else(|e| panic!("{name}: {e:#} (bless with TNVS_BLESS=1)"));
        let planes = want
            .take_all(&["R", "G", "B", "err.Y"], &path, "a golden frame")
            .unwrap();
        let expected: Vec<f32> = (0..cam.width * cam.height)
            .flat_map(|k| [planes[0][k], planes[1][k], planes[2][k]])
            .collect();
        let (e, at) = max_rel(&frame.rgb, &expected);
        let err_ok = frame
            .err
            .iter()
            .zip(&planes[3])
            .all(|(&a, &b)| a as f32 == b);
        if e > tol || !err_ok {
            let out = write_diff_images(name, cam.width, cam.height, &frame.rgb, &expected);
            panic!("{name}: max relative error {e:e} at pixel {} (tolerance {tol:e}); M_err equal: {err_ok}; diff images in {}", at / 3, out.display());
        }
        // The reference agrees with the golden too: the golden is not just the kernel's output.
        let mut refr = Frame::new(cam.width, cam.height);
        reference::render_reference(&inp, &mut refr);
        assert!(
            max_rel(&refr.rgb, &expected).0 <= tol,
            "{name}: reference renderer disagrees with the golden"
        );
    }
}

#[test]
fn golden_sphere_normals_are_the_closed_form() {
    if blessing() {
        ensure_golden_inputs();
    }
    let (stored, _) = NormalMaps::read_exr(&golden_dir().join("sphere_normals.exr")).unwrap();
    let cam = Camera::orbit(0.0, 96, 72, DEFAULT_FOV_DEG).unwrap();
    let now = analytic::sphere(&cam, DEFAULT_IOR);
    assert_eq!(stored.mask, now.mask);
    let worst = (0..96 * 72)
        .map(|k| {
            (stored.n1_at(k) - now.n1_at(k))
                .length()
                .max((stored.n2_at(k) - now.n2_at(k)).length())
        })
        .fold(0.0, f32::max);
    assert!(worst < 1e-6, "{worst}");
}

// ---------------------------------------------------------------- kernel against reference

#[test]
fn lane_kernel_matches_the_scalar_reference() {
    let env = sky().with_yaw(17.0).unwrap();
    for (w, h) in [(61, 37), (8, 8), (1, 1), (4097, 3)] {
        let normals = bumpy_normals(w, h);
        for theta in [-9.0, 0.0, 4.0] {
            let cam = Camera::orbit(theta, w, h, DEFAULT_FOV_DEG).unwrap();
            for tir in [TirShading::Drop, TirShading::ReflectInside] {
                let want = reference_of(&normals, &cam, &env, exact(1.4723).with_tir(tir));
                let got = render_with(&normals, &cam, &env, exact(1.4723).with_tir(tir), 2);
                assert!(
                    max_rel(&got.rgb, &want.rgb).0 <= 1e-5,
                    "{w}×{h} θ={theta} {tir:?} exact"
                );
                assert_eq!(got.err, want.err);
                let fast = render_with(
                    &normals,
                    &cam,
                    &env,
                    exact(1.4723).with_tir(tir).with_math(MathMode::Fast),
                    2,
                );
                // Fast (u, v) are within 6e-7 rad; the sun's edge is the steepest gradient.
                assert!(
                    max_rel(&fast.rgb, &want.rgb).0 <= 2e-3,
                    "{w}×{h} θ={theta} {tir:?} fast"
                );
                assert_eq!(fast.err, want.err);
                assert_finite(&got);
            }
        }
    }
}

#[test]
fn same_bytes_on_any_thread_count_and_either_kernel() {
    let normals = analytic::wavy_slab(123, 77);
    let cam = Camera::orbit(5.0, 123, 77, DEFAULT_FOV_DEG).unwrap();
    let env = sky();
    for math in [MathMode::Exact, MathMode::Fast] {
        let p = ShadeParams::new(Ior::new(1.4723).unwrap(), Exposure::ONE).with_math(math);
        let one = render_with(&normals, &cam, &env, p, 1);
        for t in [2, 3, 8] {
            assert_eq!(
                render_with(&normals, &cam, &env, p, t),
                one,
                "{t} threads, {math:?}"
            );
        }
        // The portable build of the kernel gives the same bits as the dispatched (AVX2) one.
        let inp = RenderInputs::new(&normals, &cam, &env, p);
        let mut f = Frame::new(123, 77);
        render_with_kernel(&inp, &mut f, 2, lanes::portable_kernel(math)).unwrap();
        assert_eq!(f, one, "portable kernel, {math:?}");
    }
}

// ---------------------------------------------------------------- closed forms

#[test]
fn ior_one_makes_the_object_invisible() {
    let (w, h) = (97, 53);
    let normals = bumpy_normals(w, h);
    let empty = NormalMaps::background(w, h);
    let env = sky().with_yaw(-60.0).unwrap();
    for theta in [-9.0, 0.0, 5.0] {
        let cam = Camera::orbit(theta, w, h, DEFAULT_FOV_DEG).unwrap();
        for math in [MathMode::Exact, MathMode::Fast] {
            let p = ShadeParams::new(Ior::new(1.0).unwrap(), Exposure::ONE).with_math(math);
            let obj = render_with(&normals, &cam, &env, p, 2);
            let bg = render_with(&empty, &cam, &env, p, 2);
            let (e, at) = max_rel(&obj.rgb, &bg.rgb);
            assert!(e <= 1e-5, "θ={theta} {math:?}: {e:e} at pixel {}", at / 3);
            assert_eq!(obj.tir_pixels(), 0);
        }
    }
}

#[test]
fn sphere_head_on_pixel_matches_closed_form_fresnel() {
    // Under a constant environment of radiance 1, a pixel is F1 + (1−F1)(1−F2); at the
    // sphere's centre both interfaces are at normal incidence: F = ((n−1)/(n+1))².
    let (_, w, h) = ((), 33, 33);
    let cam = Camera::orbit(0.0, w, h, 40.0).unwrap();
    let env = EnvMap::from_rgb(4, 2, &[1.0; 24]).unwrap().0;
    for ior in [1.0001_f32, 1.4723, 3.0] {
        let f = render_with(&analytic::sphere(&cam, ior), &cam, &env, exact(ior), 1);
        let r = ((ior - 1.0) / (ior + 1.0)).powi(2);
        let want = r + (1.0 - r) * (1.0 - r);
        let got = f.rgb[3 * (16 * w + 16)];
        assert!((got - want).abs() < 1e-5, "ior {ior}: {got} vs {want}");
        // Energy: a lossless two-bounce pixel never exceeds the incoming radiance.
        assert!(f.rgb.iter().all(|&v| v <= 1.0 + 1e-5));
    }
}

#[test]
fn coverage_blends_object_and_background_linearly() {
    let (w, h) = (40, 30);
    let cam = Camera::orbit(2.0, w, h, DEFAULT_FOV_DEG).unwrap();
    let env = sky();
    let full = analytic::wavy_slab(w, h);
    let mut half = full.clone();
    half.mask.iter_mut().for_each(|m| *m = 0.25);
    let p = exact(1.4723);
    let (a, b, c) = (
        render_with(&full, &cam, &env, p, 1),
        render_with(&NormalMaps::background(w, h), &cam, &env, p, 1),
        render_with(&half, &cam, &env, p, 1),
    );
    for k in 0..w * h * 3 {
        let want = 0.25 * a.rgb[k] + 0.75 * b.rgb[k];
        assert!((c.rgb[k] - want).abs() <= 1e-5 * want.max(1.0), "{k}");
    }
}

// ---------------------------------------------------------------- hard cases

#[test]
fn zero_nan_and_infinite_normals_are_background() {
    let (w, h) = (16, 4);
    let cam = Camera::orbit(0.0, w, h, DEFAULT_FOV_DEG).unwrap();
    let env = sky();
    let bg = render_with(&NormalMaps::background(w, h), &cam, &env, exact(1.5), 1);
    let mut m = NormalMaps::background(w, h);
    let bad = [
        Vec3::ZERO,
        Vec3::splat(1e-7),
        Vec3::splat(f32::NAN),
        Vec3::new(0.0, f32::INFINITY, 1.0),
        Vec3::new(f32::NEG_INFINITY, 0.0, 0.0),
    ];
    for (i, n) in bad.iter().enumerate() {
        m.set(i, 0, *n, Vec3::Z, 1.0); // bad N1
        m.set(i, 1, Vec3::Z, *n, 1.0); // bad N2
    }
    let f = render_with(&m, &cam, &env, exact(1.5), 1);
    assert_eq!(f.rgb, bg.rgb);
    assert_eq!(f.tir_pixels(), 0);
}

#[test]
fn grazing_normals_give_finite_mostly_reflected_pixels() {
    let (w, h) = (32, 24);
    let cam = Camera::orbit(0.0, w, h, DEFAULT_FOV_DEG).unwrap();
    let mut m = NormalMaps::background(w, h);
    for j in 0..h {
        for i in 0..w {
            let d = cam.ray_cam(i, j);
            // Exactly perpendicular to the ray, and a hair either side of it.
            let perp = d.cross(Vec3::Y).normalize();
            let n1 = match (i + j) % 3 {
                0 => perp,
                1 => (perp - 1e-4 * d).normalize(),
                _ => (perp + 1e-4 * d).normalize(),
            };
            m.set(i, j, n1, perp, 1.0);
        }
    }
    let env = EnvMap::from_rgb(4, 2, &[1.0; 24]).unwrap().0;
    for ior in [1.0001, 1.4723, 3.0] {
        let f = render_with(&m, &cam, &env, exact(ior), 2);
        assert_finite(&f);
        // At grazing incidence F1 → 1: the pixel is the reflection, radiance ≈ 1.
        assert!(f.rgb.iter().all(|&v| (v - 1.0).abs() < 0.05), "ior {ior}");
        let fast = render_with(&m, &cam, &env, exact(ior).with_math(MathMode::Fast), 2);
        assert_finite(&fast);
    }
}

#[test]
fn extreme_ior_stays_finite_and_bounded() {
    let (w, h) = (64, 48);
    let env = procedural::test_sky(128, 64);
    let max_env = procedural::test_sky_rgb(128, 64)
        .into_iter()
        .fold(0.0_f32, f32::max);
    for ior in [1.0001_f32, 3.0, 5.0] {
        for normals in [bumpy_normals(w, h), analytic::wavy_slab(w, h)] {
            let cam = Camera::orbit(-9.0, w, h, DEFAULT_FOV_DEG).unwrap();
            let f = render_with(
                &normals,
                &cam,
                &env,
                ShadeParams::new(Ior::new(ior).unwrap(), Exposure::ONE),
                2,
            );
            assert_finite(&f);
            assert!(f.rgb.iter().all(|&v| v <= max_env * 1.0001), "ior {ior}");
        }
    }
    // IoR 3 totally reflects far more often than 1.0001, which almost never does.
    let slab = analytic::wavy_slab(w, h);
    let cam = Camera::orbit(0.0, w, h, DEFAULT_FOV_DEG).unwrap();
    let t_lo = render_with(&slab, &cam, &env, exact(1.0001), 1).tir_pixels();
    let t_hi = render_with(&slab, &cam, &env, exact(3.0), 1).tir_pixels();
    assert!(t_hi > t_lo, "{t_lo} {t_hi}");
}

#[test]
fn tir_pixels_follow_the_chosen_shading() {
    let (w, h) = (64, 48);
    let slab = analytic::wavy_slab(w, h);
    let cam = Camera::orbit(0.0, w, h, DEFAULT_FOV_DEG).unwrap();
    let env = sky();
    let drop = render_with(&slab, &cam, &env, exact(1.8).with_tir(TirShading::Drop), 1);
    let inside = render_with(
        &slab,
        &cam,
        &env,
        exact(1.8).with_tir(TirShading::ReflectInside),
        1,
    );
    assert!(drop.tir_pixels() > 0, "the slab at IoR 1.8 has TIR pixels");
    assert_eq!(drop.err, inside.err);
    for k in 0..w * h {
        let same = drop.rgb[3 * k..3 * k + 3] == inside.rgb[3 * k..3 * k + 3];
        // Only M_err pixels differ, and ReflectInside only adds light.
        assert_eq!(
            same,
            drop.err[k] == 0
                || inside.rgb[3 * k..3 * k + 3]
                    .iter()
                    .zip(&drop.rgb[3 * k..3 * k + 3])
                    .all(|(a, b)| a == b),
            "{k}"
        );
        assert!(inside.rgb[3 * k..3 * k + 3]
            .iter()
            .zip(&drop.rgb[3 * k..3 * k + 3])
            .all(|(a, b)| a >= b));
    }
}

#[test]
fn poisoned_environment_maps_give_finite_frames() {
    let (ew, eh) = (32, 16);
    let mut rgb = procedural::test_sky_rgb(ew, eh);
    for (k, v) in rgb.iter_mut().enumerate() {
        match k % 7 {
            0 => *v = f32::NAN,
            1 => *v = f32::INFINITY,
            2 => *v = -3900.0,
            3 => *v = f32::NEG_INFINITY,
            _ => {}
        }
    }
    let (env, report) = EnvMap::from_rgb(ew, eh, &rgb).unwrap();
    assert!(report.nan > 0 && report.pos_inf > 0 && report.negative > 0);
    let (w, h) = (50, 40);
    for normals in [
        bumpy_normals(w, h),
        analytic::wavy_slab(w, h),
        NormalMaps::background(w, h),
    ] {
        for theta in [-9.0, 9.0] {
            let cam = Camera::orbit(theta, w, h, DEFAULT_FOV_DEG).unwrap();
            for math in [MathMode::Exact, MathMode::Fast] {
                assert_finite(&render_with(
                    &normals,
                    &cam,
                    &env,
                    ShadeParams::new(Ior::new(1.4723).unwrap(), Exposure::ONE).with_math(math),
                    2,
                ));
            }
        }
    }
}

#[test]
fn looking_straight_up_and_down_through_the_poles_is_finite() {
    // Cameras on a vertical orbit see both poles in frame: rows around them read one texel row.
    let env = sky();
    for eye in [Vec3::new(0.0, 3.0, 1e-3), Vec3::new(0.0, -3.0, 1e-3)] {
        let cam = Camera::look_at(eye, Vec3::ZERO, Vec3::Z, 45, 45, 90.0).unwrap();
        let f = render_with(
            &analytic::sphere(&cam, 1.5),
            &cam,
            &env,
            ShadeParams::new(Ior::new(1.5).unwrap(), Exposure::ONE),
            2,
        );
        assert_finite(&f);
    }
}

#[test]
fn mismatched_sizes_are_an_error_not_a_panic() {
    let normals = NormalMaps::background(10, 10);
    let cam = Camera::orbit(0.0, 10, 9, DEFAULT_FOV_DEG).unwrap();
    let env = sky();
    let inp = RenderInputs::new(
        &normals,
        &cam,
        &env,
        ShadeParams::new(Ior::new(1.5).unwrap(), Exposure::ONE),
    );
    let e = render(&inp, &mut Frame::new(10, 9), 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("mismatched sizes"), "{e}");
}
