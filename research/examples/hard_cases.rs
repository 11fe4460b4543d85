//! Hard-case stability report (issue "Speed against error"): one markdown table, a row per
//! case, saying what was measured, whether every output value is finite, and an error figure
//! wherever a ground truth exists. Everything is made here (no assets, no files outside a
//! temporary folder):
//!
//! - **grazing**: the analytic unit sphere (`tnvs::analytic::sphere`) near its silhouette, in a
//!   0.5° window centred on the limb (256×256) and in the plain 480×360 view, pixels binned by
//!   the incidence cosine. Against the closed form (white map of radiance 1, where a sphere
//!   pixel is `F + (1 − F)²` with `F` the exact Fresnel factor at the ray's true incidence
//!   angle, f64; also on the same maps computed in f64 and rounded once, which leaves the
//!   layer's own error) and against the tracer's two-bounce path
//!   (`tnvs::trace::path::two_bounce`, procedural sky) on the same pixel-centre ray;
//! - **TIR-heavy**: the torus and `li` families (the two with most total internal reflection,
//!   `docs/experiments/2026-12-rendering-layer.md`) and the wavy slab at IoR 1.8; the rendering layer on the tracer's own
//!   normals against the tracer's two-bounce layer (the consistency bound, `tests/synth.rs`)
//!   and against its full paths (masked PSNR, the layer's ceiling); the slab, which has no
//!   traced counterpart, against the scalar per-pixel reference renderer;
//! - **IoR 1.2 / 1.4723 / 1.8** (paper Fig. 14) through the rendering layer, the same figures
//!   on the sphere and on `li:3`;
//! - **environment maps** written to EXR and read back through `tnvs::envmap::load`
//!   (sanitising): a sun of radiance 30 000, and NaN texels; rendered on the sphere and the
//!   slab, against the tracer on the same (sanitised) map;
//! - **the whole filter** (S1 → S2 → render → EXR frames, `tnvs_cli::clip::run` on the embedded
//!   networks, frames read back): masks of one pixel (centre, corner), of the whole frame and
//!   of all but one pixel; the sun and NaN maps; an IoR sweep 1.2, 1.8 at 6°; the masks and
//!   maps again with `--bounces all` (the appearance network instead of S1 → S2).
//!
//! Errors: `max |Δ|` is the largest absolute difference of any linear RGB value; `rel` is
//! `max |Δ| / max(1, |truth|)` (the golden set's measure); PSNR is as in docs/design.md "Metrics" (tone-mapped,
//! masked by coverage, exposure so the map's mean is 0.18). "exact" and "fast" are the two
//! `MathMode`s of the kernel.
//!
//! `cargo run --release -p tnvs-research --example hard_cases`

use anyhow::{Context, Result};
use clap::Parser;
use glam::{DVec3, Vec3};
use std::path::Path;
use std::time::Instant;
use tnvs::analytic;
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::envmap::{self, procedural, EnvMap};
use tnvs::infer::Networks;
use tnvs::metrics::psnr;
use tnvs::normals::NormalMaps;
use tnvs::quantity::{Exposure, Ior};
use tnvs::render::{
    reference, render, Frame, MathMode, RenderInputs, ShadeParams, TirShading, DEFAULT_IOR,
};
use tnvs::synth::families::family_mesh;
use tnvs::trace::bvh::MeshShape;
use tnvs::trace::path::{two_bounce, TraceParams};
use tnvs::trace::shape::{Shape, UnitSphere};
use tnvs::trace::view::render_view;

/// One row of the table.
struct Row {
    case: String,
    measured: String,
    finite: String,
    error: String,
}

fn row(
    rows: &mut Vec<Row>,
    case: impl Into<String>,
    measured: impl Into<String>,
    finite: bool,
    error: impl Into<String>,
) {
    let finite = if finite { "yes" } else { "**NO**" };
    rows.push(Row {
        case: case.into(),
        measured: measured.into(),
        finite: finite.into(),
        error: error.into(),
    });
}

fn all_finite(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn max_abs(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn max_rel(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, f32::max)
}

fn params(ior: f32, math: MathMode, tir: TirShading) -> ShadeParams {
    ShadeParams::new(Ior::new(ior).unwrap(), Exposure::ONE)
        .with_math(math)
        .with_tir(tir)
}

fn shade(normals: &NormalMaps, cam: &Camera, env: &EnvMap, p: ShadeParams) -> Frame {
    let mut f = Frame::new(cam.width, cam.height);
    render(&RenderInputs::new(normals, cam, env, p), &mut f, 0).unwrap();
    f
}

fn trace_params(ior: f32, env: &EnvMap, cam: &Camera) -> TraceParams {
    TraceParams {
        ior,
        max_depth: 16,
        min_weight: 1e-4,
        level: env.level_for_footprint(cam.pixel_footprint_rad()),
        faint: tnvs::trace::path::Faint::Drop,
    }
}

fn sci(x: f32) -> String {
    format!("{x:.1e}")
}

/// Exact unpolarised Fresnel reflectance from outside at incidence cosine `cos_i`, IoR `n`.
fn fresnel64(cos_i: f64, n: f64) -> f64 {
    let sin2_t = (1.0 - cos_i * cos_i) / (n * n);
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (cos_i - n * cos_t) / (cos_i + n * cos_t);
    let rp = (n * cos_i - cos_t) / (n * cos_i + cos_t);
    0.5 * (rs * rs + rp * rp)
}

// ---------------------------------------------------------------- grazing

/// `analytic::sphere` computed in f64 (intersections, Snell) and rounded to f32 at the end.
fn sphere64(cam: &Camera, ior: f64) -> NormalMaps {
    let mut m = NormalMaps::background(cam.width, cam.height);
    let c = cam.to_camera(Vec3::ZERO - cam.eye).as_dvec3();
    let eta = 1.0 / ior;
    for j in 0..cam.height {
        for i in 0..cam.width {
            let d = cam.ray_cam(i, j).as_dvec3().normalize();
            let b = d.dot(c);
            let disc = 1.0 - (c.length_squared() - b * b);
            if disc < 0.0 {
                continue;
            }
            let p1 = (b - disc.sqrt()) * d;
            let n1 = (p1 - c).normalize();
            let cos_i = -d.dot(n1);
            let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
            let t1 = (eta * d + (eta * cos_i - k.sqrt()) * n1).normalize();
            let p2 = p1 - 2.0 * (p1 - c).dot(t1) * t1;
            m.set(i, j, n1.as_vec3(), (c - p2).normalize().as_vec3(), 1.0);
        }
    }
    m
}

fn grazing(rows: &mut Vec<Row>) {
    let white = EnvMap::from_rgb(4, 2, &[1.0; 24]).unwrap().0;
    let sky = procedural::test_sky(512, 256).with_yaw(40.0).unwrap();
    let ior = DEFAULT_IOR;
    let eye = Vec3::new(0.0, 0.0, 3.0);
    let alpha = (1.0f32 / 3.0).asin();
    let limb = Camera::look_at(
        eye,
        eye + Vec3::new(alpha.sin(), 0.0, -alpha.cos()),
        Vec3::Y,
        256,
        256,
        0.5,
    )
    .unwrap();
    let full = Camera::orbit(0.0, 480, 360, DEFAULT_FOV_DEG).unwrap();
    for (view, cam, bins) in [
        (
            "0.5° window on the limb, 256×256",
            &limb,
            &[(0.0, 0.01), (0.01, 0.05), (0.05, 0.2)][..],
        ),
        ("480×360 view, θ = 0°", &full, &[(0.0, 0.1), (0.1, 0.3)][..]),
    ] {
        let normals = analytic::sphere(cam, ior);
        let tir = TirShading::Drop; // a sphere never totally reflects: either shading is the same
        let white_exact = shade(&normals, cam, &white, params(ior, MathMode::Exact, tir));
        let white_fast = shade(&normals, cam, &white, params(ior, MathMode::Fast, tir));
        let sky_exact = shade(&normals, cam, &sky, params(ior, MathMode::Exact, tir));
        let sky_fast = shade(&normals, cam, &sky, params(ior, MathMode::Fast, tir));
        // The same maps computed in f64 and rounded once: what is left is the layer's own error.
        let normals64 = sphere64(cam, ior as f64);
        let white64 = shade(&normals64, cam, &white, params(ior, MathMode::Exact, tir));
        let finite = [&white_exact, &white_fast, &sky_exact, &sky_fast, &white64]
            .iter()
            .all(|f| all_finite(&f.rgb));
        let tp = trace_params(ior, &sky, cam);
        let c = cam.to_camera(Vec3::ZERO - cam.eye).as_dvec3();
        let mut min_cos = f64::INFINITY;
        let mut stats = vec![Bin::default(); bins.len()];
        let mut disagree = 0;
        for j in 0..cam.height {
            for i in 0..cam.width {
                let k = j * cam.width + i;
                if normals.mask[k] != 1.0 {
                    continue;
                }
                let d: DVec3 = cam.ray_cam(i, j).as_dvec3().normalize();
                let b = d.dot(c);
                let dist2 = c.length_squared() - b * b; // squared distance of the ray from the centre
                if dist2 >= 1.0 {
                    disagree += 1; // f32 says hit, f64 says miss
                    continue;
                }
                let cos_i = (1.0 - dist2).sqrt();
                min_cos = min_cos.min(cos_i);
                let Some(bin) = bins.iter().position(|&(lo, hi)| cos_i >= lo && cos_i < hi) else {
                    continue;
                };
                let f = fresnel64(cos_i, ior as f64);
                let want = (f + (1.0 - f) * (1.0 - f)) as f32;
                let s = &mut stats[bin];
                s.px += 1;
                for ch in 0..3 {
                    s.closed_exact = s
                        .closed_exact
                        .max((white_exact.rgb[3 * k + ch] - want).abs());
                    s.closed_fast = s.closed_fast.max((white_fast.rgb[3 * k + ch] - want).abs());
                    if normals64.mask[k] == 1.0 {
                        s.closed_64 = s.closed_64.max((white64.rgb[3 * k + ch] - want).abs());
                    }
                }
                match two_bounce(
                    &UnitSphere,
                    &sky,
                    cam.eye,
                    cam.to_world(cam.ray_cam(i, j)),
                    &tp,
                ) {
                    Some(tb) => {
                        let r = &tb.radiance;
                        s.tracer_exact = s
                            .tracer_exact
                            .max(max_rel(&sky_exact.rgb[3 * k..3 * k + 3], r));
                        s.tracer_fast = s
                            .tracer_fast
                            .max(max_rel(&sky_fast.rgb[3 * k..3 * k + 3], r));
                        let angle = |a: Vec3, b: Vec3| {
                            (a.normalize().dot(b.normalize()) as f64)
                                .clamp(-1.0, 1.0)
                                .acos()
                                .to_degrees()
                        };
                        s.n1_deg = s.n1_deg.max(angle(cam.to_camera(tb.n1), normals.n1_at(k)));
                        s.n2_deg = s.n2_deg.max(angle(cam.to_camera(tb.n2), normals.n2_at(k)));
                    }
                    None => s.tracer_misses += 1,
                }
            }
        }
        for (&(lo, hi), s) in bins.iter().zip(&stats) {
            row(
                rows,
                format!("grazing: unit sphere, {view}, cos θi ∈ [{lo}, {hi})"),
                format!(
                    "{} px (view's smallest cos θi {:.4}); rendering layer (IoR {ior}) on `analytic::sphere` vs the closed form F + (1−F)² (white map, f64) and vs the tracer's two-bounce path on the same ray (sky)",
                    s.px, min_cos
                ),
                finite,
                format!(
                    "closed form max \\|Δ\\| exact {} / fast {} (on the f64 maps rounded to f32: {}); tracer rel exact {} / fast {} (its N1, N2 differ from the closed-form maps by ≤ {:.3}°, {:.3}°); {} px the tracer misses, {} the f64 ray misses",
                    sci(s.closed_exact),
                    sci(s.closed_fast),
                    sci(s.closed_64),
                    sci(s.tracer_exact),
                    sci(s.tracer_fast),
                    s.n1_deg,
                    s.n2_deg,
                    s.tracer_misses,
                    disagree
                ),
            );
        }
    }
}

/// Figures of one bin of incidence cosines.
#[derive(Debug, Clone, Default)]
struct Bin {
    px: usize,
    closed_exact: f32,
    closed_fast: f32,
    closed_64: f32,
    tracer_exact: f32,
    tracer_fast: f32,
    n1_deg: f64,
    n2_deg: f64,
    tracer_misses: usize,
}

// ---------------------------------------------------------------- traced shapes

struct Traced {
    finite: bool,
    object_px: usize,
    tir_pct: f64,
    tir_mismatch: usize,
    vs_twobounce: f32,
    psnr_drop: f64,
    psnr_inside: f64,
}

/// The rendering layer on the tracer's own normals of `shape` (160×120, θ = 3°, 4 spp).
fn traced(shape: &dyn Shape, env: &EnvMap, ior: f32) -> Traced {
    let cam = Camera::orbit(3.0, 160, 120, DEFAULT_FOV_DEG).unwrap();
    let v = render_view(shape, &cam, env, &trace_params(ior, env, &cam), 4, 0);
    let drop_exact = shade(
        &v.normals,
        &cam,
        env,
        params(ior, MathMode::Exact, TirShading::Drop),
    );
    let drop_fast = shade(
        &v.normals,
        &cam,
        env,
        params(ior, MathMode::Fast, TirShading::Drop),
    );
    let inside_fast = shade(
        &v.normals,
        &cam,
        env,
        params(ior, MathMode::Fast, TirShading::ReflectInside),
    );
    let inside_exact = shade(
        &v.normals,
        &cam,
        env,
        params(ior, MathMode::Exact, TirShading::ReflectInside),
    );
    let finite = [&drop_exact, &drop_fast, &inside_fast, &inside_exact]
        .iter()
        .all(|f| all_finite(&f.rgb))
        && all_finite(&v.rgb);
    let object_px = v.normals.mask.iter().filter(|&&m| m > 0.0).count();
    let exposure = 0.18 / env.mean_radiance().max(1e-6);
    let scaled = |x: &[f32]| x.iter().map(|v| v * exposure).collect::<Vec<f32>>();
    let full = scaled(&v.rgb);
    Traced {
        finite,
        object_px,
        tir_pct: 100.0 * drop_exact.tir_pixels() as f64 / object_px.max(1) as f64,
        tir_mismatch: v
            .tir
            .iter()
            .zip(&drop_exact.err)
            .filter(|(t, e)| (**t != 0.0) != (**e != 0))
            .count(),
        vs_twobounce: max_abs(&drop_exact.rgb, &v.twobounce),
        psnr_drop: psnr(&scaled(&drop_fast.rgb), &full, Some(&v.normals.mask)),
        psnr_inside: psnr(&scaled(&inside_fast.rgb), &full, Some(&v.normals.mask)),
    }
}

fn traced_row(rows: &mut Vec<Row>, case: String, t: &Traced) {
    row(
        rows,
        case,
        format!(
            "160×120, θ = 3°, {} object px, TIR {:.1} % of them; rendering layer on the tracer's normals vs its two-bounce layer (drop, exact) and vs its full paths (depth 16, masked PSNR, fast)",
            t.object_px, t.tir_pct
        ),
        t.finite,
        format!(
            "two-bounce max \\|Δ\\| {}; M_err ≠ tracer TIR on {} px; full paths {:.2} dB drop / {:.2} dB reflect-inside",
            sci(t.vs_twobounce),
            t.tir_mismatch,
            t.psnr_drop,
            t.psnr_inside
        ),
    );
}

fn tir_heavy(rows: &mut Vec<Row>) {
    let sky = procedural::test_sky(512, 256);
    for (name, seed) in [("torus", 1), ("li", 1)] {
        let shape = MeshShape::new(family_mesh(name, seed).unwrap());
        let t = traced(&shape, &sky, DEFAULT_IOR);
        traced_row(
            rows,
            format!("TIR-heavy: {name}:{seed}, IoR {DEFAULT_IOR}"),
            &t,
        );
    }
    // The wavy slab (every pixel object) at IoR 1.8: no traced scene, so the scalar reference.
    let (w, h) = (240, 180);
    let cam = Camera::orbit(3.0, w, h, DEFAULT_FOV_DEG).unwrap();
    let slab = analytic::wavy_slab(w, h);
    let mut worst = (0.0f32, 0.0f32);
    let mut finite = true;
    let mut tir = 0;
    let mut err_same = true;
    for t in [TirShading::Drop, TirShading::ReflectInside] {
        let p = params(1.8, MathMode::Exact, t);
        let mut want = Frame::new(w, h);
        reference::render_reference(&RenderInputs::new(&slab, &cam, &sky, p), &mut want);
        let exact = shade(&slab, &cam, &sky, p);
        let fast = shade(&slab, &cam, &sky, p.with_math(MathMode::Fast));
        finite &= all_finite(&exact.rgb) && all_finite(&fast.rgb) && all_finite(&want.rgb);
        worst.0 = worst.0.max(max_rel(&exact.rgb, &want.rgb));
        worst.1 = worst.1.max(max_rel(&fast.rgb, &want.rgb));
        err_same &= exact.err == want.err && fast.err == want.err;
        tir = want.tir_pixels();
    }
    row(
        rows,
        "TIR-heavy: wavy slab, IoR 1.8",
        format!("{w}×{h}, θ = 3°, TIR on {:.1} % of px; lane kernel (both shadings) vs the scalar per-pixel reference", 100.0 * tir as f64 / (w * h) as f64),
        finite,
        format!("rel exact {} / fast {}; M_err identical: {}", sci(worst.0), sci(worst.1), if err_same { "yes" } else { "NO" }),
    );
}

fn iors(rows: &mut Vec<Row>) {
    let sky = procedural::test_sky(512, 256).with_yaw(40.0).unwrap();
    let li = MeshShape::new(family_mesh("li", 3).unwrap());
    for ior in [1.2, DEFAULT_IOR, 1.8] {
        for (name, shape) in [
            ("unit sphere", &UnitSphere as &dyn Shape),
            ("li:3", &li as &dyn Shape),
        ] {
            let t = traced(shape, &sky, ior);
            traced_row(rows, format!("IoR {ior} (Fig. 14): {name}"), &t);
        }
    }
}

// ---------------------------------------------------------------- environment maps

fn write_env(path: &Path, w: usize, h: usize, rgb: &[f32]) {
    let [r, g, b] = tnvs::encode::still::planes_of(rgb);
    tnvs::exrio::write(path, w, h, &[("R", &r), ("G", &g), ("B", &b)]).unwrap();
}

/// Direction of texel (x, y)'s centre (the inverse of `EnvMap::dir_to_uv`).
fn texel_dir(x: usize, y: usize, w: usize, h: usize) -> Vec3 {
    let (u, v) = ((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
    let (st, ct) = (
        (v * std::f32::consts::PI).sin(),
        (v * std::f32::consts::PI).cos(),
    );
    let phi = u * std::f32::consts::TAU;
    Vec3::new(st * phi.sin(), ct, -st * phi.cos())
}

/// The sphere (θ = 3°, traced normals, 160×120) and the slab (closed form) in `env`: finite
/// in both kernels and shadings, and against the tracer on the same map.
fn env_rows(rows: &mut Vec<Row>, case: &str, loaded: &str, env: &EnvMap, bright: Option<f32>) {
    let cam = Camera::orbit(3.0, 160, 120, DEFAULT_FOV_DEG).unwrap();
    let v = render_view(
        &UnitSphere,
        &cam,
        env,
        &trace_params(DEFAULT_IOR, env, &cam),
        4,
        0,
    );
    let exact = shade(
        &v.normals,
        &cam,
        env,
        params(DEFAULT_IOR, MathMode::Exact, TirShading::Drop),
    );
    let fast = shade(
        &v.normals,
        &cam,
        env,
        params(DEFAULT_IOR, MathMode::Fast, TirShading::Drop),
    );
    let slab = analytic::wavy_slab(160, 120);
    let mut finite = all_finite(&exact.rgb) && all_finite(&fast.rgb) && all_finite(&v.rgb);
    let mut max_out = exact
        .rgb
        .iter()
        .chain(&fast.rgb)
        .fold(0.0f32, |a, &b| a.max(b));
    for math in [MathMode::Exact, MathMode::Fast] {
        for tir in [TirShading::Drop, TirShading::ReflectInside] {
            let f = shade(&slab, &cam, env, params(1.8, math, tir));
            finite &= all_finite(&f.rgb);
            max_out = max_out.max(f.rgb.iter().fold(0.0f32, |a, &b| a.max(b)));
        }
    }
    let seen = bright.map_or(String::new(), |b| {
        let n = (0..160 * 120)
            .filter(|&k| {
                v.normals.mask[k] > 0.0 && exact.rgb[3 * k..3 * k + 3].iter().any(|&x| x > b)
            })
            .count();
        format!(", {n} object px above {b}")
    });
    row(
        rows,
        case,
        format!(
            "{loaded}; sphere 160×120 θ = 3° (rendering layer on the tracer's normals{seen}) vs the tracer's two-bounce layer on the same map; wavy slab IoR 1.8, both kernels and shadings: finite only"
        ),
        finite,
        format!(
            "exact max \\|Δ\\| {} (rel {}), fast max \\|Δ\\| {} (rel {}); largest output {:.0}",
            sci(max_abs(&exact.rgb, &v.twobounce)),
            sci(max_rel(&exact.rgb, &v.twobounce)),
            sci(max_abs(&fast.rgb, &v.twobounce)),
            sci(max_rel(&fast.rgb, &v.twobounce)),
            max_out
        ),
    );
}

/// Writes `sun.exr` and `nan.exr` into `dir`, reports them, returns their paths.
fn env_maps(rows: &mut Vec<Row>, dir: &Path) -> Result<(std::path::PathBuf, std::path::PathBuf)> {
    let (w, h) = (512, 256);
    // A sun of radiance 30 000 (a disc of 1° radius) behind the object, so that the sphere
    // refracts it, on the procedural sky.
    let sun_dir = Vec3::new(0.25, 0.12, -1.0).normalize();
    let mut rgb = procedural::test_sky_rgb(w, h);
    let mut sun_texels = 0;
    for y in 0..h {
        for x in 0..w {
            if texel_dir(x, y, w, h).dot(sun_dir) > (1.0f32).to_radians().cos() {
                rgb[3 * (y * w + x)..3 * (y * w + x) + 3]
                    .copy_from_slice(&[30000.0, 30000.0, 30000.0]);
                sun_texels += 1;
            }
        }
    }
    let sun_path = dir.join("sun.exr");
    write_env(&sun_path, w, h, &rgb);
    let (sun, report) = envmap::load(&sun_path)?;
    env_rows(
        rows,
        "env: sun of radiance 30 000",
        &format!(
            "{w}×{h} EXR, {sun_texels} sun texels, loaded ({} texels sanitised)",
            report.total()
        ),
        &sun,
        Some(1000.0),
    );

    // NaN texels, all channels: every 37th texel, and a 24×12 block on the horizon behind the
    // camera (+Z), where the sphere's reflections look.
    let mut rgb = procedural::test_sky_rgb(w, h);
    let mut poisoned = 0;
    for y in 0..h {
        for x in 0..w {
            let k = y * w + x;
            if k % 37 == 0 || ((244..268).contains(&x) && (122..134).contains(&y)) {
                rgb[3 * k..3 * k + 3].copy_from_slice(&[f32::NAN; 3]);
                poisoned += 1;
            }
        }
    }
    let nan_path = dir.join("nan.exr");
    write_env(&nan_path, w, h, &rgb);
    let (nan, report) = envmap::load(&nan_path)?;
    let levels_finite = nan.levels().iter().all(|l| {
        (0..l.height)
            .all(|y| (0..l.width).all(|x| l.texel(x, y).iter().all(|c| c.is_finite() && *c >= 0.0)))
    });
    env_rows(
        rows,
        "env: NaN texels",
        &format!(
            "{w}×{h} EXR, {poisoned} NaN texels; loader replaced {} NaN samples (expected {}), every mip level finite and ≥ 0: {}",
            report.nan,
            3 * poisoned,
            if levels_finite { "yes" } else { "NO" }
        ),
        &nan,
        None,
    );
    Ok((sun_path, nan_path))
}

// ---------------------------------------------------------------- the whole filter

fn write_mask(path: &Path, w: u32, h: u32, on: impl Fn(u32, u32) -> bool) {
    let img = image::GrayImage::from_fn(w, h, |x, y| image::Luma([if on(x, y) { 255 } else { 0 }]));
    img.save(path).unwrap();
}

/// One clip through the library, EXR frames read back: (finite, frames, largest value) or
/// the error as the user sees it.
fn clip(
    nets: &Networks,
    dir: &Path,
    name: &str,
    mask: &Path,
    extra: &[&str],
) -> Result<(bool, usize, f32), String> {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let out = dir.join(name);
    std::fs::create_dir_all(&out).unwrap();
    let pattern = out.join("%03d.exr");
    let mut args: Vec<String> = vec![
        "tnvs".into(),
        root.join("tests/fixtures/bottle.png").display().to_string(),
        "--mask".into(),
        mask.display().to_string(),
    ];
    args.extend(
        [
            "--size",
            "480x360",
            "-o",
            &pattern.display().to_string(),
            "-q",
        ]
        .map(String::from),
    );
    args.extend(extra.iter().map(|s| s.to_string()));
    let cli = tnvs_cli::flags::Cli::try_parse_from(&args).map_err(|e| e.to_string())?;
    let job = tnvs_cli::clip::ClipJob::try_from(&cli.clip).map_err(|e| format!("{e:#}"))?;
    let summary = tnvs_cli::clip::run(&job, nets, &|_| {}).map_err(|e| format!("{e:#}"))?;
    let (mut finite, mut max) = (true, 0.0f32);
    for k in 0..summary.frames {
        let p =
            tnvs::exrio::read(&out.join(format!("{k:03}.exr"))).map_err(|e| format!("{e:#}"))?;
        for c in ["R", "G", "B"] {
            let plane = p.get(c).ok_or("a frame without RGB")?;
            finite &= all_finite(plane);
            max = plane.iter().fold(max, |a, &b| a.max(b));
        }
    }
    Ok((finite, summary.frames, max))
}

fn filter(rows: &mut Vec<Row>, dir: &Path, sun: &Path, nan: &Path) -> Result<()> {
    let nets = Networks::embedded().context("the embedded networks")?;
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let (w, h) = image::image_dimensions(root.join("tests/fixtures/bottle.png"))?;
    let masks = dir.join("masks");
    std::fs::create_dir_all(&masks)?;
    let bottle_mask = root.join("tests/fixtures/bottle_mask.png");
    let mut cases: Vec<(String, std::path::PathBuf, Vec<&str>)> = Vec::new();
    for (name, on) in [
        (
            "one pixel at the centre",
            Box::new(move |x, y| x == w / 2 && y == h / 2) as Box<dyn Fn(u32, u32) -> bool>,
        ),
        (
            "one pixel in the corner (0, 0)",
            Box::new(|x, y| x == 0 && y == 0),
        ),
        ("the whole frame", Box::new(|_, _| true)),
        ("all but one pixel", Box::new(|x, y| !(x == 0 && y == 0))),
    ] {
        let p = masks.join(format!("{}.png", name.replace([' ', '(', ')', ','], "_")));
        write_mask(&p, w, h, on);
        cases.push((
            format!("mask: {name}"),
            p.clone(),
            vec!["--angles", "-9:9:9"],
        ));
        cases.push((
            format!("mask: {name}, --bounces all"),
            p,
            vec!["--angles", "-9:9:9", "--bounces", "all"],
        ));
    }
    let (sun, nan) = (sun.display().to_string(), nan.display().to_string());
    cases.push((
        "env: sun of radiance 30 000 (--env sun.exr)".into(),
        bottle_mask.clone(),
        vec!["--angles", "-9:9:9", "--env", sun.as_str()],
    ));
    cases.push((
        "env: NaN texels (--env nan.exr)".into(),
        bottle_mask.clone(),
        vec!["--angles", "-9:9:9", "--env", nan.as_str()],
    ));
    for (what, env) in [
        ("sun of radiance 30 000", sun.as_str()),
        ("NaN texels", nan.as_str()),
    ] {
        cases.push((
            format!("env: {what}, --bounces all"),
            bottle_mask.clone(),
            vec!["--angles", "-9:9:9", "--env", env, "--bounces", "all"],
        ));
    }
    cases.push((
        "IoR sweep 1.2, 1.8 at 6° (--ior 1.2,1.8 --angles 6)".into(),
        bottle_mask,
        vec!["--ior", "1.2,1.8", "--angles", "6"],
    ));
    for (k, (name, mask, extra)) in cases.iter().enumerate() {
        let t = Instant::now();
        let tmp = dir.display().to_string();
        let stages = if extra.contains(&"all") {
            "appearance network → copy + residual over the rendered background"
        } else {
            "S1 → S2 → render"
        };
        let what =
            format!("bottle.png {w}×{h} → 480×360 EXR frames `{}`, embedded networks, {stages}; frames read back", extra.join(" ").replace(&tmp, "$TMP"));
        match clip(&nets, dir, &format!("clip{k}"), mask, extra) {
            Ok((finite, frames, max)) => row(
                rows,
                format!("filter: {name}"),
                what,
                finite,
                format!("clean result: {frames} frames, largest value {max:.1} ({:.1} s); no ground truth", t.elapsed().as_secs_f64()),
            ),
            Err(e) => {
                let left = std::fs::read_dir(dir.join(format!("clip{k}")))?.count();
                let written = if left == 0 { "nothing written".to_string() } else { format!("**{left} file(s) left behind**") };
                rows.push(Row {
                    case: format!("filter: {name}"),
                    measured: what,
                    finite: "no output".into(),
                    error: format!("clear error, {written}: “{}”", e.replace(&tmp, "$TMP")),
                })
            }
        }
    }
    Ok(())
}

fn main() -> Result<()> {
    let t0 = Instant::now();
    let tmp = tempfile::tempdir()?;
    let mut rows = Vec::new();
    let mut timed = |name: &str, f: &mut dyn FnMut(&mut Vec<Row>) -> Result<()>| -> Result<()> {
        let t = Instant::now();
        f(&mut rows)?;
        eprintln!(
            "hard_cases: {name} done in {:.1} s",
            t.elapsed().as_secs_f64()
        );
        Ok(())
    };
    timed("grazing", &mut |r| {
        grazing(r);
        Ok(())
    })?;
    timed("TIR-heavy", &mut |r| {
        tir_heavy(r);
        Ok(())
    })?;
    timed("IoR", &mut |r| {
        iors(r);
        Ok(())
    })?;
    let mut paths = None;
    timed("environment maps", &mut |r| {
        paths = Some(env_maps(r, tmp.path())?);
        Ok(())
    })?;
    let (sun, nan) = paths.unwrap();
    timed("filter", &mut |r| filter(r, tmp.path(), &sun, &nan))?;
    println!("| case | what was measured | every output value finite | error figure / result |");
    println!("|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {} |",
            r.case, r.measured, r.finite, r.error
        );
    }
    println!();
    println!(
        "{} cases in {:.1} s",
        rows.len(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
