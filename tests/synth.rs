//! The synthesizer against closed forms (issue "Ground-truth synthesizer", correctness): on
//! the analytic unit sphere its N1/N2 equal the closed form, its two-bounce layer equals the
//! library's rendering layer run on its own normals, a lossless dielectric under a white sky
//! returns ≈ 1 everywhere with deep paths, and IoR 1 is invisible.

use glam::Vec3;
use tnvs::analytic;
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::envmap::{procedural, EnvMap};
use tnvs::quantity::{Exposure, Ior};
use tnvs::render::{render, Frame, MathMode, RenderInputs, ShadeParams, TirShading, DEFAULT_IOR};
use tnvs::trace::path::TraceParams;
use tnvs::trace::shape::{Hit, Shape, UnitSphere};
use tnvs::trace::view::render_view;

fn params(ior: f32, level: usize) -> TraceParams {
    TraceParams {
        ior,
        max_depth: 16,
        min_weight: 1e-4,
        level,
        faint: tnvs::trace::path::Faint::Drop,
    }
}

fn angle_deg(a: Vec3, b: Vec3) -> f64 {
    (a.normalize().dot(b.normalize()) as f64)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

#[test]
fn sphere_normals_equal_the_closed_form() {
    let env = procedural::test_sky(64, 32);
    for theta in [-9.0, 0.0, 5.0] {
        let cam = Camera::orbit(theta, 96, 72, DEFAULT_FOV_DEG).unwrap();
        let v = render_view(&UnitSphere, &cam, &env, &params(DEFAULT_IOR, 0), 4, 2);
        let want = analytic::sphere(&cam, DEFAULT_IOR);
        let (mut e1, mut e2, mut n) = (0.0, 0.0, 0);
        for k in 0..96 * 72 {
            if v.normals.mask[k] > 0.0 && want.mask[k] > 0.0 && v.normals.n1_at(k) != Vec3::ZERO {
                e1 += angle_deg(v.normals.n1_at(k), want.n1_at(k));
                e2 += angle_deg(v.normals.n2_at(k), want.n2_at(k));
                n += 1;
            }
        }
        assert!(n > 900, "{n}");
        let (e1, e2) = (e1 / n as f64, e2 / n as f64);
        assert!(e1 <= 0.01 && e2 <= 0.01, "θ={theta}: N1 {e1}°, N2 {e2}°");
    }
}

#[test]
fn two_bounce_layer_is_the_rendering_layer_on_its_own_normals() {
    let env = procedural::test_sky(128, 64).with_yaw(40.0).unwrap();
    for (theta, ior) in [(-9.0, DEFAULT_IOR), (3.0, 1.2), (7.0, 1.8)] {
        let cam = Camera::orbit(theta, 80, 60, DEFAULT_FOV_DEG).unwrap();
        let inputs_level = env.level_for_footprint(cam.pixel_footprint_rad());
        let v = render_view(&UnitSphere, &cam, &env, &params(ior, inputs_level), 9, 2);
        let p = ShadeParams::new(Ior::new(ior).unwrap(), Exposure::ONE)
            .with_math(MathMode::Exact)
            .with_tir(TirShading::Drop);
        let inp = RenderInputs::new(&v.normals, &cam, &env, p);
        let mut f = Frame::new(80, 60);
        render(&inp, &mut f, 2).unwrap();
        let worst = f
            .rgb
            .iter()
            .zip(&v.twobounce)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(worst <= 1e-3, "θ={theta} ior={ior}: max |Δ| {worst}");
        let tir_tb = v.tir.iter().filter(|&&t| t != 0.0).count();
        assert_eq!(
            tir_tb,
            f.tir_pixels(),
            "a sphere never totally reflects on the two-bounce path"
        );
    }
}

#[test]
fn white_sky_energy_is_conserved_with_deep_paths() {
    let env = EnvMap::from_rgb(8, 4, &[1.0; 96]).unwrap().0;
    let cam = Camera::orbit(0.0, 64, 48, DEFAULT_FOV_DEG).unwrap();
    for ior in [1.2, DEFAULT_IOR, 1.8] {
        let v = render_view(
            &UnitSphere,
            &cam,
            &env,
            &TraceParams {
                ior,
                max_depth: 10,
                min_weight: 1e-4,
                level: 0,
                faint: tnvs::trace::path::Faint::Drop,
            },
            4,
            2,
        );
        let worst = v.rgb.iter().map(|&x| (x - 1.0).abs()).fold(0.0, f32::max);
        assert!(worst <= 0.01, "ior {ior}: worst |L − 1| = {worst}");
        // Two bounces alone lose energy to internal reflection: the full paths must not.
        let object: Vec<usize> = (0..64 * 48).filter(|&k| v.normals.mask[k] == 1.0).collect();
        let tb_mean = object.iter().map(|&k| v.twobounce[3 * k]).sum::<f32>() / object.len() as f32;
        assert!(tb_mean < 0.99, "ior {ior}: two-bounce mean {tb_mean}");
    }
}

/// Faint branches read from the environment instead of dropped (`Faint::Environment`, the
/// product's option): nothing is lost, however coarse the threshold, while dropping them at the
/// same threshold loses a visible share.
#[test]
fn faint_branches_read_from_the_environment_lose_no_energy() {
    use tnvs::trace::path::Faint;
    let env = EnvMap::from_rgb(8, 4, &[1.0; 96]).unwrap().0;
    let cam = Camera::orbit(0.0, 64, 48, DEFAULT_FOV_DEG).unwrap();
    for ior in [1.2, DEFAULT_IOR, 1.8] {
        let p = |faint| TraceParams {
            ior,
            max_depth: 6,
            min_weight: 0.2,
            level: 0,
            faint,
        };
        let kept = render_view(&UnitSphere, &cam, &env, &p(Faint::Environment), 1, 2);
        let worst = kept
            .rgb
            .iter()
            .map(|&x| (x - 1.0).abs())
            .fold(0.0, f32::max);
        assert!(
            worst <= 1e-4,
            "ior {ior}: worst |L − 1| = {worst} with faint branches read from the environment"
        );
        let dropped = render_view(&UnitSphere, &cam, &env, &p(Faint::Drop), 1, 2);
        let lost = dropped.rgb.iter().map(|&x| 1.0 - x).fold(0.0, f32::max);
        assert!(lost >= 0.02, "ior {ior}: dropping branches under 0.2 lost only {lost}: the test would not see a leak");
    }
}

struct Nothing;

impl Shape for Nothing {
    fn intersect(&self, _: Vec3, _: Vec3, _: f32) -> Option<Hit> {
        None
    }
}

#[test]
fn ior_one_is_invisible() {
    let env = procedural::test_sky(128, 64);
    let cam = Camera::orbit(4.0, 48, 36, DEFAULT_FOV_DEG).unwrap();
    let glass = render_view(&UnitSphere, &cam, &env, &params(1.0, 0), 4, 2);
    let empty = render_view(&Nothing, &cam, &env, &params(1.0, 0), 4, 2);
    // Silhouette pixels are supersampled only where there is a silhouette: compare the
    // pixels both renders sample once, at their centre (fully covered or empty).
    let hit = |i: i64, j: i64| {
        let (i, j) = (i.clamp(0, 47) as usize, j.clamp(0, 35) as usize);
        UnitSphere
            .intersect(cam.eye, cam.to_world(cam.ray_cam(i, j)), 1e-4)
            .is_some()
    };
    let single = |k: usize| {
        let (i, j) = ((k % 48) as i64, (k / 48) as i64);
        (-1..=1).all(|dy| (-1..=1).all(|dx| hit(i + dx, j + dy) == hit(i, j)))
    };
    let worst = (0..48 * 36)
        .filter(|&k| single(k))
        .flat_map(|k| (0..3).map(move |c| 3 * k + c))
        .map(|k| (glass.rgb[k] - empty.rgb[k]).abs() / empty.rgb[k].max(1.0))
        .fold(0.0, f32::max);
    assert!(worst <= 1e-4, "{worst}");
    assert!(glass.normals.mask.iter().filter(|&&m| m == 1.0).count() > 100);
    assert!(
        glass.normals.mask.iter().any(|&m| m > 0.0),
        "the sphere is in frame"
    );
}

#[test]
fn same_layers_on_any_thread_count() {
    let env = procedural::test_sky(64, 32);
    let cam = Camera::orbit(-3.0, 40, 30, DEFAULT_FOV_DEG).unwrap();
    let a = render_view(&UnitSphere, &cam, &env, &params(DEFAULT_IOR, 0), 4, 1);
    let b = render_view(&UnitSphere, &cam, &env, &params(DEFAULT_IOR, 0), 4, 3);
    assert_eq!(a.rgb, b.rgb);
    assert_eq!(a.normals, b.normals);
}

/// A clip's traced frame (`render_radiance`: radiance only) is the ground truth's `rgb` to
/// the bit, on a hollow mesh (reflections inside, TIR) with silhouette supersampling.
#[test]
fn radiance_only_frames_are_the_full_views_rgb() {
    let env = procedural::test_sky(64, 32);
    let cam = Camera::orbit(4.0, 48, 36, DEFAULT_FOV_DEG).unwrap();
    let shape =
        tnvs::trace::bvh::MeshShape::new(tnvs::synth::families::family_mesh("bottle", 3).unwrap());
    for faint in [
        tnvs::trace::path::Faint::Drop,
        tnvs::trace::path::Faint::Environment,
    ] {
        let p = TraceParams {
            faint,
            min_weight: 0.05,
            ..params(DEFAULT_IOR, 0)
        };
        let full = tnvs::trace::view::render_view_sampled(&shape, &cam, &env, &p, 4, 2, false);
        let fast = tnvs::trace::view::render_radiance(&shape, &cam, &env, &p, 4, 2);
        assert!(
            full.rgb
                .iter()
                .zip(&fast.rgb)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{faint:?}: the radiance differs"
        );
        assert!(full.rays > 0 && fast.rays > 0);
    }
}

/// A shape that hides its bounds: every pixel's ray is intersected.
struct Unbounded<'a>(&'a dyn Shape);

impl Shape for Unbounded<'_> {
    fn intersect(&self, o: Vec3, d: Vec3, t_min: f32) -> Option<Hit> {
        self.0.intersect(o, d, t_min)
    }
}

/// Culling the rays that cannot reach the mesh's box changes no pixel: a small object in a
/// corner of the frame, one cut by the frame's edge, one seen whole, a dataset-style crop
/// window and a camera inside the box (no culling possible).
#[test]
fn rays_culled_by_the_bounds_change_no_pixel() {
    use tnvs::trace::view::{render_window, Window};
    let env = procedural::test_sky(64, 32);
    let shape = MeshShape::new(family_mesh("wineglass", 2).unwrap());
    let p = params(DEFAULT_IOR, 0);
    let cams = [
        Camera::look_at(
            Vec3::new(0.0, 0.0, 3.0),
            Vec3::new(0.9, 0.6, 0.0),
            Vec3::Y,
            60,
            45,
            DEFAULT_FOV_DEG,
        )
        .unwrap(),
        Camera::look_at(
            Vec3::new(0.0, 0.0, 3.0),
            Vec3::new(0.25, 0.0, 0.0),
            Vec3::Y,
            60,
            45,
            DEFAULT_FOV_DEG,
        )
        .unwrap(),
        Camera::orbit(7.0, 60, 45, DEFAULT_FOV_DEG).unwrap(),
        Camera::look_at(
            Vec3::new(0.05, 0.1, 0.2),
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::Y,
            30,
            20,
            DEFAULT_FOV_DEG,
        )
        .unwrap(),
    ];
    for (c, cam) in cams.iter().enumerate() {
        let wins = [
            Window::full(cam),
            Window {
                x0: 17.0,
                y0: 9.0,
                scale: 0.75,
                width: 32,
                height: 32,
            },
        ];
        for win in wins {
            let culled = render_window(&shape, cam, &win, &env, &p, 4, 2, false);
            let all = render_window(&Unbounded(&shape), cam, &win, &env, &p, 4, 2, false);
            assert!(
                culled
                    .rgb
                    .iter()
                    .zip(&all.rgb)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "camera {c}: the radiance differs"
            );
            assert_eq!(culled.normals, all.normals, "camera {c}");
            if c < 3 && win.scale == 1.0 {
                assert!(
                    all.rays > (win.width * win.height) as u64,
                    "camera {c} sees the object"
                );
            }
        }
    }
}

/// A traced frame over the rendering layer's background (what a `--bounces layers` clip
/// traces) is the fully traced frame: object and silhouette pixels to the bit (they are traced
/// the same way), background pixels within the two polynomial lookups' agreement.
#[test]
fn a_frame_over_the_rendering_layers_background_is_the_traced_frame() {
    use tnvs::normals::NormalMaps;
    let env = procedural::test_sky(128, 64);
    let shape = MeshShape::new(family_mesh("bottle", 3).unwrap());
    let p = TraceParams {
        faint: tnvs::trace::path::Faint::Environment,
        min_weight: 0.2,
        max_depth: 4,
        ..params(DEFAULT_IOR, 0)
    };
    for theta in [-7.0, 0.0, 5.0] {
        let cam = Camera::orbit(theta, 64, 48, DEFAULT_FOV_DEG).unwrap();
        let p = TraceParams {
            level: env.level_for_footprint(cam.pixel_footprint_rad()),
            ..p
        };
        let mut bg = Frame::new(64, 48);
        let none = NormalMaps::background(64, 48);
        render(
            &RenderInputs::new(
                &none,
                &cam,
                &env,
                ShadeParams::new(Ior::DEFAULT, Exposure::ONE),
            ),
            &mut bg,
            2,
        )
        .unwrap();
        let over =
            tnvs::trace::view::render_radiance_over(&shape, &cam, &env, &p, 4, 2, &bg.rgb).unwrap();
        let traced = tnvs::trace::view::render_radiance(&shape, &cam, &env, &p, 4, 2);
        let (mut same, mut worst) = (0, 0.0f32);
        for (k, (a, b)) in over.rgb.iter().zip(&traced.rgb).enumerate() {
            if a.to_bits() == b.to_bits() {
                same += 1;
            } else {
                // Only background pixels may differ, and only by the lookups' rounding.
                assert_eq!(
                    bg.rgb[k].to_bits(),
                    a.to_bits(),
                    "θ {theta}: value {k} is neither traced nor background"
                );
                worst = worst.max((a - b).abs() / b.abs().max(1e-3));
            }
        }
        assert!(
            worst < 1e-4,
            "θ {theta}: background differs by {worst} (relative)"
        );
        assert!(
            same > over.rgb.len() / 10,
            "θ {theta}: the object is traced the same ({same})"
        );
        assert_eq!(
            over.rays, traced.rays,
            "θ {theta}: the same rays counted (a background pixel's one)"
        );
    }
    // A background of the wrong size is an error, not a panic.
    let cam = Camera::orbit(0.0, 64, 48, DEFAULT_FOV_DEG).unwrap();
    assert!(
        tnvs::trace::view::render_radiance_over(&shape, &cam, &env, &p, 4, 2, &[0.0; 5]).is_err()
    );
}

// ---------------------------------------------------------------- meshes

use tnvs::synth::families::family_mesh;
use tnvs::trace::bvh::MeshShape;

#[test]
fn bvh_finds_the_same_nearest_hit_as_testing_every_triangle() {
    for (name, seed) in [("li", 1), ("wineglass", 1), ("torus", 2)] {
        let shape = MeshShape::new(family_mesh(name, seed).unwrap());
        let mut rng = tnvs::synth::rng::Rng::new(12345);
        let mut r = || rng.range(-1.0, 1.0);
        let mut hits = 0;
        for _ in 0..300 {
            // From outside towards the middle, and from inside in any direction.
            let (o, d) = if hits % 2 == 0 {
                let o = Vec3::new(r(), r(), r()).normalize() * 2.5;
                (o, (Vec3::new(r(), r(), r()) * 0.6 - o).normalize())
            } else {
                (
                    Vec3::new(r(), r(), r()) * 0.3,
                    Vec3::new(r(), r(), r()).normalize(),
                )
            };
            let a = shape.intersect_triangle(o, d, 1e-4).map(|h| h.0);
            let b = shape.intersect_brute_force(o, d, 1e-4).map(|h| h.0);
            assert_eq!(a, b, "{name}:{seed} o={o} d={d}");
            hits += a.is_some() as usize + 1;
        }
    }
}

#[test]
fn mesh_two_bounce_layer_is_the_rendering_layer_on_its_own_normals() {
    let env = procedural::test_sky(128, 64);
    for (name, seed, theta) in [("li", 2, -5.0), ("tumbler", 3, 4.0)] {
        let shape = MeshShape::new(family_mesh(name, seed).unwrap());
        let cam = Camera::orbit(theta, 64, 48, DEFAULT_FOV_DEG).unwrap();
        let level = env.level_for_footprint(cam.pixel_footprint_rad());
        let v = render_view(&shape, &cam, &env, &params(DEFAULT_IOR, level), 4, 2);
        let p = ShadeParams::new(Ior::DEFAULT, Exposure::ONE)
            .with_math(MathMode::Exact)
            .with_tir(TirShading::Drop);
        let mut f = Frame::new(64, 48);
        render(&RenderInputs::new(&v.normals, &cam, &env, p), &mut f, 2).unwrap();
        let worst = f
            .rgb
            .iter()
            .zip(&v.twobounce)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(worst <= 1e-3, "{name}:{seed}: max |Δ| {worst}");
        // The tracer's TIR flags and the rendering layer's M_err agree.
        let mismatched = v
            .tir
            .iter()
            .zip(&f.err)
            .filter(|(t, e)| (**t != 0.0) != (**e != 0))
            .count();
        assert!(
            mismatched <= 2,
            "{name}:{seed}: {mismatched} TIR flags differ"
        );
    }
}

#[test]
fn mesh_energy_under_a_white_sky() {
    let env = EnvMap::from_rgb(8, 4, &[1.0; 96]).unwrap().0;
    let cam = Camera::orbit(0.0, 32, 24, DEFAULT_FOV_DEG).unwrap();
    for (name, seed) in [("li", 4), ("vase", 1), ("box", 2)] {
        let shape = MeshShape::new(family_mesh(name, seed).unwrap());
        for depth in [10, 16] {
            let v = render_view(
                &shape,
                &cam,
                &env,
                &TraceParams {
                    ior: DEFAULT_IOR,
                    max_depth: depth,
                    min_weight: 1e-4,
                    level: 0,
                    faint: tnvs::trace::path::Faint::Drop,
                },
                2,
                2,
            );
            let obj: Vec<f32> = (0..32 * 24)
                .filter(|&k| v.normals.mask[k] == 1.0)
                .map(|k| v.rgb[3 * k])
                .collect();
            let mean = obj.iter().sum::<f32>() / obj.len() as f32;
            let worst = obj.iter().map(|x| (x - 1.0).abs()).fold(0.0, f32::max);
            eprintln!("{name}:{seed} depth {depth}: mean {mean:.5} worst {worst:.5}");
            assert!(
                v.rgb.iter().all(|&x| x <= 1.0 + 1e-4),
                "no energy is created"
            );
            assert!(
                (1.0 - mean) <= 0.01 && worst <= 0.02,
                "{name}:{seed}: mean {mean}, worst {worst} at depth {depth}"
            );
        }
    }
}

// ---------------------------------------------------------------- dataset

use tnvs::synth::dataset::{make_dataset, view_file, DatasetSpec};

fn tiny_spec(out: &std::path::Path, envs: Vec<std::path::PathBuf>) -> DatasetSpec {
    DatasetSpec {
        out: out.to_path_buf(),
        count: 12,
        seed: 5,
        width: 16,
        height: 12,
        spp: 1,
        aa_everywhere: false,
        depth: 6,
        min_weight: 1e-2,
        crop: None,
        ior: DEFAULT_IOR,
        fov: DEFAULT_FOV_DEG,
        views: vec![-1.0, 0.0, 1.0],
        envs,
        test_fraction: 0.3,
        threads: 2,
    }
}

#[test]
fn dataset_splits_by_shape_and_by_map_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let golden = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/env_sky.exr");
    let envs: Vec<_> = (0..4)
        .map(|k| {
            let p = dir.path().join(format!("env{k}.exr"));
            std::fs::copy(&golden, &p).unwrap();
            p
        })
        .collect();
    let out = dir.path().join("ds");
    let spec = tiny_spec(&out, envs.clone());
    make_dataset(&spec, true).unwrap();
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let env_split: Vec<&str> = manifest["envs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["split"].as_str().unwrap())
        .collect();
    assert!(env_split.contains(&"test") && env_split.contains(&"train"));
    let objects = manifest["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 12);
    for o in objects {
        // An object sees only maps of its own split.
        assert_eq!(
            o["split"].as_str().unwrap(),
            env_split[o["env"].as_u64().unwrap() as usize]
        );
        let d = out.join(o["dir"].as_str().unwrap());
        assert!(d.join("done.json").exists());
        for t in [-1.0, 0.0, 1.0] {
            let (n, rest) = tnvs::NormalMaps::read_exr(&d.join(view_file(t))).unwrap();
            assert_eq!((n.width, n.height), (16, 12));
            assert!(rest.get("twobounce.G").is_some() && rest.get("tir.Y").is_some());
        }
    }
    assert!(
        objects.iter().any(|o| o["split"] == "test")
            && objects.iter().any(|o| o["split"] == "train")
    );
    // Test shapes never appear in training.
    let shapes = |split: &str| {
        objects
            .iter()
            .filter(|o| o["split"] == split)
            .map(|o| o["shape"].as_str().unwrap().to_string())
            .collect::<std::collections::HashSet<_>>()
    };
    assert!(shapes("test").is_disjoint(&shapes("train")));

    // Resume: a finished object is skipped (its files are not rewritten), a missing one redone.
    let first = out.join("objects/00000").join(view_file(0.0));
    let stamp = std::fs::metadata(&first).unwrap().modified().unwrap();
    std::fs::remove_file(out.join("objects/00003/done.json")).unwrap();
    make_dataset(&spec, true).unwrap();
    assert_eq!(
        std::fs::metadata(&first).unwrap().modified().unwrap(),
        stamp
    );
    assert!(out.join("objects/00003/done.json").exists());

    // Other parameters on the same folder are refused.
    let mut other = spec.clone();
    other.seed = 6;
    let e = format!("{:#}", make_dataset(&other, true).unwrap_err());
    assert!(e.contains("other parameters"), "{e}");
}

#[test]
fn a_window_at_frame_scale_is_that_block_of_the_frame() {
    use tnvs::trace::view::{render_window, Window};
    let env = procedural::test_sky(64, 32);
    let cam = Camera::orbit(3.0, 40, 30, DEFAULT_FOV_DEG).unwrap();
    let p = params(DEFAULT_IOR, 0);
    let full = render_view(&UnitSphere, &cam, &env, &p, 1, 2);
    let win = Window {
        x0: 7.0,
        y0: 4.0,
        scale: 1.0,
        width: 20,
        height: 15,
    };
    let part = render_window(&UnitSphere, &cam, &win, &env, &p, 1, 2, false);
    for j in 0..15 {
        for i in 0..20 {
            let (k, kf) = (j * 20 + i, (j + 4) * 40 + i + 7);
            assert_eq!(part.normals.n1_at(k), full.normals.n1_at(kf), "({i}, {j})");
            assert_eq!(part.normals.mask[k], full.normals.mask[kf]);
            assert_eq!(part.rgb[3 * k..3 * k + 3], full.rgb[3 * kf..3 * kf + 3]);
        }
    }
}

/// A 3-object crop dataset (48×36 frames, 24² crops) in `dir/ds`, over two copies of the
/// golden test map.
fn tiny_crop_spec(dir: &std::path::Path) -> DatasetSpec {
    let golden = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/env_sky.exr");
    let envs: Vec<_> = (0..2)
        .map(|k| {
            let p = dir.join(format!("env{k}.exr"));
            std::fs::copy(&golden, &p).unwrap();
            p
        })
        .collect();
    let mut spec = tiny_spec(&dir.join("ds"), envs);
    (spec.count, spec.width, spec.height, spec.crop) = (3, 48, 36, Some(24));
    spec
}

#[test]
fn dataset_crops_hold_every_view_around_the_object_and_the_maps_for_training() {
    let dir = tempfile::tempdir().unwrap();
    let spec = tiny_crop_spec(dir.path());
    let out = spec.out.clone();
    make_dataset(&spec, true).unwrap();
    let c = 24;
    for i in 0..3 {
        let d = out.join(format!("objects/{i:05}"));
        let bytes = std::fs::read(d.join(tnvs::synth::dataset::CROPS_FILE)).unwrap();
        assert_eq!(
            bytes.len(),
            3 * 10 * c * c * 2,
            "views × channels × C² half floats"
        );
        let px: Vec<f32> = bytes
            .chunks(2)
            .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
            .collect();
        let done: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("done.json")).unwrap()).unwrap();
        assert_eq!(done["crop"]["size"], 24);
        for v in 0..3 {
            let mask = &px[(v * 10 + 9) * c * c..(v * 10 + 10) * c * c];
            let covered = mask.iter().filter(|&&m| m > 0.0).count();
            assert!(
                covered > c * c / 5,
                "object {i} view {v}: {covered} covered pixels"
            );
            // The margin keeps the object off the crop's border.
            let border = (0..c).flat_map(|t| [t, (c - 1) * c + t, t * c, t * c + c - 1]);
            assert!(
                border.into_iter().all(|k| mask[k] == 0.0),
                "object {i} view {v} touches the border"
            );
            // Unit normals where covered (zero, the rendering layer's "background", only where
            // the centre ray's refracted ray slips out of a coarse mesh), finite everywhere.
            let n1x = &px[(v * 10 + 3) * c * c..];
            let (mut zero, mut full) = (0, 0);
            for k in (0..c * c).filter(|&k| mask[k] == 1.0) {
                let n = Vec3::new(n1x[k], n1x[c * c + k], n1x[2 * c * c + k]);
                full += 1;
                if n == Vec3::ZERO {
                    zero += 1;
                } else {
                    assert!((n.length() - 1.0).abs() < 2e-3, "{n}");
                }
            }
            assert!(
                zero * 20 <= full,
                "object {i} view {v}: {zero} of {full} covered pixels without normals"
            );
            assert!(px.iter().all(|x| x.is_finite()));
        }
    }
    // The environment maps, as the training twin reads them.
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("envs/index.json")).unwrap())
            .unwrap();
    assert_eq!(index.as_array().unwrap().len(), 2);
    let (w, h) = (
        index[0]["width"].as_u64().unwrap() as usize,
        index[0]["height"].as_u64().unwrap() as usize,
    );
    assert_eq!(
        std::fs::metadata(out.join("envs/00.f32")).unwrap().len() as usize,
        w * h * 12
    );
}

/// The crops' layer file: every 3° view's straight-ray layers through the crop window — an
/// even count on a closed mesh, depths inside the object's sphere, unit normals whose first
/// one is the crop's N1 — and a rerun on a dataset without them adds the same bytes.
#[test]
fn dataset_crops_carry_the_true_layers_and_a_rerun_adds_missing_ones() {
    use tnvs::synth::dataset::{crop_layer_channels, CROPS_FILE, CROP_LAYERS, LAYERS_FILE};
    let dir = tempfile::tempdir().unwrap();
    let mut spec = tiny_crop_spec(dir.path());
    spec.views = vec![-3.0, 0.0, 1.0, 3.0];
    let out = spec.out.clone();
    make_dataset(&spec, true).unwrap();
    let (c, nch) = (24, crop_layer_channels().len());
    assert_eq!(nch, 1 + 4 * CROP_LAYERS);
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("layers.json")).unwrap()).unwrap();
    assert_eq!(index["views_deg"], serde_json::json!([-3.0, 0.0, 3.0]));
    let half = |b: &[u8]| -> Vec<f32> {
        b.chunks(2)
            .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
            .collect()
    };
    let mut first = Vec::new();
    for i in 0..3 {
        let d = out.join(format!("objects/{i:05}"));
        let bytes = std::fs::read(d.join(LAYERS_FILE)).unwrap();
        assert_eq!(
            bytes.len(),
            3 * nch * c * c * 2,
            "layer views × channels × C² half floats"
        );
        let l = half(&bytes);
        let crops = half(&std::fs::read(d.join(CROPS_FILE)).unwrap());
        // Layer view k is crop view [0, 1, 3][k].
        for (k, v) in [0usize, 1, 3].into_iter().enumerate() {
            let plane = |ch: usize| &l[(k * nch + ch) * c * c..(k * nch + ch + 1) * c * c];
            let crop = |ch: usize| &crops[(v * 10 + ch) * c * c..(v * 10 + ch + 1) * c * c];
            let (mut agree, mut hit) = (0, 0);
            for p in 0..c * c {
                let count = plane(0)[p] as usize;
                assert!(
                    count.is_multiple_of(2),
                    "object {i} view {v}: a closed mesh crossed {count} times"
                );
                for layer in 0..count.min(CROP_LAYERS) {
                    let z = plane(1 + 4 * layer)[p];
                    let n = Vec3::new(
                        plane(2 + 4 * layer)[p],
                        plane(3 + 4 * layer)[p],
                        plane(4 + 4 * layer)[p],
                    );
                    assert!(
                        (2.0 - 1e-2..=4.0 + 1e-2).contains(&z),
                        "depth {z} outside the unit sphere at distance 3"
                    );
                    assert!((n.length() - 1.0).abs() < 2e-3, "{n}");
                }
                if count > 0 && crop(9)[p] == 1.0 {
                    hit += 1;
                    let n1 = Vec3::new(crop(3)[p], crop(4)[p], crop(5)[p]);
                    let l1 = Vec3::new(plane(2)[p], plane(3)[p], plane(4)[p]);
                    agree += usize::from(n1.dot(l1) > 0.999);
                }
                if crop(9)[p] == 0.0 {
                    assert_eq!(
                        count, 0,
                        "object {i} view {v}: layers where the crop has no coverage"
                    );
                }
            }
            assert!(
                hit > 0 && agree * 20 >= hit * 19,
                "object {i} view {v}: L1 is N1 at {agree} of {hit} covered pixels"
            );
        }
        first.push(bytes);
    }
    // A dataset made before layers existed: the rerun adds them, the same bytes, crops untouched.
    let crops_before = std::fs::read(out.join("objects/00001").join(CROPS_FILE)).unwrap();
    std::fs::remove_file(out.join("objects/00001").join(LAYERS_FILE)).unwrap();
    make_dataset(&spec, true).unwrap();
    assert_eq!(
        std::fs::read(out.join("objects/00001").join(LAYERS_FILE)).unwrap(),
        first[1]
    );
    assert_eq!(
        std::fs::read(out.join("objects/00001").join(CROPS_FILE)).unwrap(),
        crops_before
    );
}

/// Peeling a hollow family mesh: the middle of a bottle is crossed four times (outer and inner
/// wall on each side), and a closed mesh always an even number of times.
#[test]
fn a_hollow_bottle_peels_into_four_layers() {
    let cam = Camera::orbit(0.0, 64, 48, DEFAULT_FOV_DEG).unwrap();
    let bottle = tnvs::synth::spec::ShapeSpec::parse("bottle:3")
        .unwrap()
        .build()
        .unwrap();
    let l = tnvs::layers::peel::peel(bottle.as_ref(), &cam, &vec![1.0; 64 * 48]);
    assert!(
        (0..64 * 48).any(|p| l.count(p) == 4),
        "a hollow bottle's middle is crossed four times"
    );
    assert!(
        (0..64 * 48).all(|p| l.count(p).is_multiple_of(2)),
        "a closed mesh is crossed an even number of times"
    );
}
