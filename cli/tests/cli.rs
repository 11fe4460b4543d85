//! `tnvs shade` from the outside: what a user runs, what they get, and what they are told
//! when an input is wrong (a message naming the file and what was expected, a non-zero exit
//! code, and nothing written or clobbered).

use assert_cmd::Command;
use std::path::{Path, PathBuf};
use tnvs::quantity::{Exposure, Ior};

fn golden(name: &str) -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .join("tests/golden")
        .join(name)
}

fn tnvs() -> Command {
    Command::cargo_bin("tnvs").unwrap()
}

/// Runs `tnvs shade` and returns (success, stderr).
fn shade(args: &[&str]) -> (bool, String) {
    let out = tnvs().arg("shade").args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn renders_exr_and_png_matching_the_library() {
    let dir = tempfile::tempdir().unwrap();
    let (exr, png) = (dir.path().join("view.exr"), dir.path().join("view.png"));
    let normals = golden("sphere_normals.exr");
    let env = golden("env_sky.exr");
    for out in [&exr, &png] {
        let (ok, err) = shade(&[
            s(&normals),
            "--env",
            s(&env),
            "--angle",
            "-9",
            "--yaw",
            "20",
            "-o",
            s(out),
        ]);
        assert!(ok, "{err}");
    }
    // The EXR holds exactly what the library renders for the same inputs.
    use tnvs::{camera::Camera, render::*};
    let (n, _) = tnvs::NormalMaps::read_exr(&normals).unwrap();
    let e = tnvs::envmap::load(&env).unwrap().0.with_yaw(20.0).unwrap();
    let cam = Camera::orbit(-9.0, n.width, n.height, tnvs::camera::DEFAULT_FOV_DEG).unwrap();
    let mut f = Frame::new(n.width, n.height);
    render(
        &RenderInputs::new(&n, &cam, &e, ShadeParams::new(Ior::DEFAULT, Exposure::ONE)),
        &mut f,
        1,
    )
    .unwrap();
    let mut got = tnvs::exrio::read(&exr).unwrap();
    let p = got
        .take_all(&["R", "G", "B", "err.Y"], &exr, "RGB")
        .unwrap();
    for (k, px) in f.rgb.chunks_exact(3).enumerate() {
        assert_eq!([p[0][k], p[1][k], p[2][k]], px, "pixel {k}");
    }
    // The PNG is the 8-bit sRGB tone map of the same frame.
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!(
        (img.width() as usize, img.height() as usize),
        (n.width, n.height)
    );
    assert_eq!(img.into_raw(), tnvs::encode::still::to_srgb8(&f.rgb));
    // Nothing but the two outputs was left in the folder.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[test]
fn exposure_scales_the_linear_output() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.exr"), dir.path().join("b.exr"));
    let (n, e) = (golden("bumpy_normals.exr"), golden("env_sky.exr"));
    assert!(shade(&[s(&n), "--env", s(&e), "-o", s(&a)]).0);
    assert!(shade(&[s(&n), "--env", s(&e), "--exposure", "0.5", "-o", s(&b)]).0);
    let (ra, rb) = (
        tnvs::exrio::read(&a).unwrap(),
        tnvs::exrio::read(&b).unwrap(),
    );
    for (x, y) in ra.get("G").unwrap().iter().zip(rb.get("G").unwrap()) {
        assert!((0.5 * x - y).abs() <= 1e-6 * x.max(1.0));
    }
}

#[test]
fn missing_normals_file_is_named_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.png");
    let (ok, err) = shade(&[
        "no-such-normals.exr",
        "--env",
        s(&golden("env_sky.exr")),
        "-o",
        s(&out),
    ]);
    assert!(!ok);
    assert!(err.contains("no-such-normals.exr"), "{err}");
    assert!(!out.exists());
}

#[test]
fn normals_without_the_layers_say_which_are_missing() {
    let dir = tempfile::tempdir().unwrap();
    let rgb = dir.path().join("just_rgb.exr");
    tnvs::exrio::write(
        &rgb,
        2,
        2,
        &[("R", &[0.0; 4]), ("G", &[0.0; 4]), ("B", &[0.0; 4])],
    )
    .unwrap();
    let (ok, err) = shade(&[
        s(&rgb),
        "--env",
        s(&golden("env_sky.exr")),
        "-o",
        s(&dir.path().join("o.png")),
    ]);
    assert!(!ok);
    assert!(
        err.contains("just_rgb.exr")
            && err.contains("missing channel(s) N1.X N1.Y N1.Z N2.X N2.Y N2.Z mask.Y"),
        "{err}"
    );
}

#[test]
fn normals_layers_of_different_sizes_are_refused() {
    use exr::prelude::*;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mismatched_sizes.exr");
    let part = |name: &str, w: usize, h: usize, chans: &[&str]| {
        let list: Vec<AnyChannel<FlatSamples>> = chans
            .iter()
            .map(|c| AnyChannel::new(*c, FlatSamples::F32(vec![0.0; w * h])))
            .collect();
        Layer::new(
            (w, h),
            LayerAttributes::named(name),
            Encoding::UNCOMPRESSED,
            AnyChannels::sort(SmallVec::from_vec(list)),
        )
    };
    let layers = smallvec::smallvec![
        part("N1", 4, 4, &["X", "Y", "Z"]),
        part("N2", 4, 3, &["X", "Y", "Z"])
    ];
    Image::from_layers(
        ImageAttributes::new(IntegerBounds::from_dimensions((4, 4))),
        layers,
    )
    .write()
    .to_file(&path)
    .unwrap();
    let (ok, err) = shade(&[
        s(&path),
        "--env",
        s(&golden("env_sky.exr")),
        "-o",
        s(&dir.path().join("o.png")),
    ]);
    assert!(!ok);
    assert!(
        err.contains("mismatched_sizes.exr") && err.contains("mismatched sizes"),
        "{err}"
    );
}

#[test]
fn corrupt_truncated_and_non_image_environment_maps_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(golden("env_sky.exr")).unwrap();
    let truncated = dir.path().join("truncated.exr");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let corrupt = dir.path().join("corrupt.exr");
    let mut c = bytes.clone();
    for b in c.iter_mut().skip(400).step_by(3) {
        *b = 0xa5;
    }
    std::fs::write(&corrupt, &c).unwrap();
    let text = dir.path().join("not_an_image.png");
    std::fs::write(&text, "hello, I am text").unwrap();
    let empty = dir.path().join("empty.hdr");
    std::fs::write(&empty, "").unwrap();
    for env in [&truncated, &corrupt, &text, &empty] {
        let out = dir.path().join("out.png");
        std::fs::write(&out, b"precious").unwrap();
        let (ok, err) = shade(&[
            s(&golden("sphere_normals.exr")),
            "--env",
            s(env),
            "-o",
            s(&out),
        ]);
        assert!(!ok, "{}", env.display());
        assert!(
            err.contains(env.file_name().unwrap().to_str().unwrap()),
            "{err}"
        );
        assert!(err.contains("environment map"), "{err}");
        // The file already at the output path is left as it was.
        assert_eq!(std::fs::read(&out).unwrap(), b"precious");
    }
}

#[test]
fn bad_parameters_say_what_was_expected_before_reading_anything() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["--ior", "0.5"],
            "--ior: expected a refractive index in [1, 5]",
        ),
        (&["--ior", "NaN"], "--ior"),
        (
            &["--exposure", "0"],
            "--exposure: expected a positive factor",
        ),
        (
            &["--fov", "180"],
            "--fov: expected a horizontal field of view",
        ),
        (&["--angle", "inf"], "--angle: expected a finite number"),
    ];
    for (extra, want) in cases {
        let mut args = vec!["whatever.exr", "--env", "whatever.hdr", "-o", "x.png"];
        args.extend_from_slice(extra);
        let (ok, err) = shade(&args);
        assert!(!ok && err.contains(want), "{extra:?}: {err}");
    }
    let (ok, err) = shade(&["n.exr", "--env", "e.exr", "-o", "out.jpg"]);
    assert!(
        !ok && err.contains("out.jpg: expected an output file ending in .exr"),
        "{err}"
    );
}

#[test]
fn negative_angles_and_yaws_parse() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.png");
    let (ok, err) = shade(&[
        s(&golden("sphere_normals.exr")),
        "--env",
        s(&golden("env_sky.exr")),
        "--angle",
        "-9",
        "--yaw",
        "-30",
        "-o",
        s(&out),
    ]);
    assert!(ok, "{err}");
    assert!(out.exists());
}

#[test]
fn a_poisoned_environment_map_warns_once_and_renders() {
    let dir = tempfile::tempdir().unwrap();
    let env = dir.path().join("nan_inf_negative.exr");
    let mut r = vec![0.5_f32; 64];
    r[3] = f32::NAN;
    r[9] = f32::INFINITY;
    r[20] = -3900.0;
    tnvs::exrio::write(&env, 8, 8, &[("R", &r), ("G", &r), ("B", &r)]).unwrap();
    let out = dir.path().join("o.exr");
    let (ok, err) = shade(&[
        s(&golden("sphere_normals.exr")),
        "--env",
        s(&env),
        "-o",
        s(&out),
    ]);
    assert!(ok, "{err}");
    assert_eq!(err.matches("warning:").count(), 1, "{err}");
    assert!(
        err.contains("nan_inf_negative.exr") && err.contains("3 NaN"),
        "{err}"
    );
    let got = tnvs::exrio::read(&out).unwrap();
    assert!(got.planes.values().flatten().all(|v| v.is_finite()));
}

#[test]
fn output_into_a_missing_folder_is_an_error_naming_it() {
    let (ok, err) = shade(&[
        s(&golden("sphere_normals.exr")),
        "--env",
        s(&golden("env_sky.exr")),
        "-o",
        "/no/such/folder/o.png",
    ]);
    assert!(!ok && err.contains("/no/such/folder"), "{err}");
}

#[test]
fn synth_render_writes_every_layer_and_shade_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let traced = dir.path().join("sphere_theta3.exr");
    let out = Command::cargo_bin("tnvs-synth")
        .unwrap()
        .args([
            "render",
            "--shape",
            "sphere",
            "--env",
            s(&golden("env_sky.exr")),
            "--angle",
            "3",
            "--size",
            "40x30",
            "--spp",
            "4",
            "-o",
            s(&traced),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let p = tnvs::exrio::read(&traced).unwrap();
    for ch in tnvs::normals::CHANNELS.iter().chain(&[
        "R",
        "G",
        "B",
        "twobounce.R",
        "twobounce.G",
        "twobounce.B",
        "tir.Y",
    ]) {
        assert!(p.get(ch).is_some(), "missing {ch}");
    }
    // The file is a normal-map file: `tnvs shade` renders it.
    let (ok, err) = shade(&[
        s(&traced),
        "--env",
        s(&golden("env_sky.exr")),
        "--angle",
        "3",
        "-o",
        s(&dir.path().join("o.png")),
    ]);
    assert!(ok, "{err}");
}

#[test]
fn synth_render_names_what_it_expected() {
    let run = |args: &[&str]| {
        let out = Command::cargo_bin("tnvs-synth")
            .unwrap()
            .arg("render")
            .args(args)
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let env = golden("env_sky.exr");
    let (ok, err) = run(&[
        "--shape",
        "teapot",
        "--env",
        s(&env),
        "--angle",
        "0",
        "-o",
        "x.exr",
    ]);
    assert!(
        !ok && err.contains("teapot") && err.contains("--shape: expected sphere, <family>:<seed>"),
        "{err}"
    );
    let (ok, err) = run(&[
        "--shape",
        "li:x",
        "--env",
        s(&env),
        "--angle",
        "0",
        "-o",
        "x.exr",
    ]);
    assert!(
        !ok && err.contains("--shape: li:x: expected li:<seed> with an integer seed"),
        "{err}"
    );
    let (ok, err) = run(&[
        "--shape",
        "sphere",
        "--env",
        s(&env),
        "--angle",
        "0",
        "--yaw",
        "inf",
        "-o",
        "x.exr",
    ]);
    assert!(
        !ok && err.contains("--yaw: expected a finite yaw in degrees"),
        "{err}"
    );
    let (ok, err) = run(&[
        "--shape",
        "sphere",
        "--env",
        s(&env),
        "--angle",
        "0",
        "--size",
        "12",
        "-o",
        "x.exr",
    ]);
    assert!(
        !ok && err.contains("--size: expected WIDTHxHEIGHT"),
        "{err}"
    );
    let (ok, err) = run(&[
        "--shape",
        "sphere",
        "--env",
        "missing.exr",
        "--angle",
        "0",
        "-o",
        "x.exr",
    ]);
    assert!(!ok && err.contains("missing.exr"), "{err}");
}

/// A dataset needs a map for training and one for testing: one map in `--envs` is refused,
/// naming the flag and its folder, before the dataset folder is made.
#[test]
fn synth_dataset_names_a_folder_of_too_few_maps() {
    let dir = tempfile::tempdir().unwrap();
    let envs = dir.path().join("envs");
    std::fs::create_dir(&envs).unwrap();
    std::fs::copy(golden("env_sky.exr"), envs.join("sky.exr")).unwrap();
    let out = dir.path().join("d");
    let o = Command::cargo_bin("tnvs-synth")
        .unwrap()
        .args([
            "dataset",
            "--out",
            s(&out),
            "--count",
            "1",
            "--envs",
            s(&envs),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("--envs {}", envs.display()))
            && err.contains("expected at least 2 environment maps")
            && err.contains("found 1"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn flags_shade_cannot_honour_are_refused() {
    // `--bounces all` carries a photo's appearance; shade renders normal maps and has no photo.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("v.png");
    let o = tnvs()
        .args([
            "shade",
            s(&golden("sphere_normals.exr")),
            "--env",
            s(&golden("env_sky.exr")),
            "--bounces",
            "all",
            "-o",
            s(&out),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--bounces"), "{err}");
    assert!(!out.exists());
}

#[test]
fn a_synthesized_view_is_a_layer_file_that_shade_traces_to_any_view() {
    let dir = tempfile::tempdir().unwrap();
    let traced = dir.path().join("sphere.exr");
    let env = golden("env_sky.exr");
    let out = Command::cargo_bin("tnvs-synth")
        .unwrap()
        .args([
            "render",
            "--shape",
            "sphere",
            "--env",
            s(&env),
            "--angle",
            "0",
            "--size",
            "64x48",
            "--spp",
            "4",
            "--aa-everywhere",
            "-o",
            s(&traced),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let truth = tnvs::exrio::read(&traced).unwrap();
    assert!(
        tnvs::layers::is_layer_file(truth.planes.keys()),
        "the true layers are written beside the normal maps"
    );
    let (layers, repairs) = tnvs::layers::Layers::read_exr(&traced).unwrap();
    assert_eq!(repairs.odd_pixels, 0);
    assert_eq!(layers.depth.len(), 2, "a sphere is crossed twice");
    // Traced from its own layers at its own view, the sphere agrees with the synthesizer.
    let again = dir.path().join("again.exr");
    let (ok, err) = shade(&[
        s(&traced),
        "--env",
        s(&env),
        "--angle",
        "0",
        "-o",
        s(&again),
    ]);
    assert!(ok, "{err}");
    assert!(err.contains("layers traced"), "{err}");
    let a = tnvs::exrio::read(&again).unwrap();
    let interleave = |p: &tnvs::exrio::Planes| -> Vec<f32> {
        (0..64 * 48)
            .flat_map(|k| ["R", "G", "B"].map(|c| p.get(c).unwrap()[k]))
            .collect()
    };
    let db = tnvs::metrics::psnr(
        &interleave(&a),
        &interleave(&truth),
        Some(truth.get("mask.Y").unwrap()),
    );
    assert!(
        db >= 26.0,
        "source view from the true layers: {db:.1} dB against the synthesizer"
    );
    // Another view and the rendering layer on the same file both render.
    let (ok, err) = shade(&[
        s(&traced),
        "--env",
        s(&env),
        "--angle",
        "6",
        "-o",
        s(&dir.path().join("six.png")),
    ]);
    assert!(ok, "{err}");
    let (ok, err) = shade(&[
        s(&traced),
        "--env",
        s(&env),
        "--model",
        "normals",
        "-o",
        s(&dir.path().join("two.png")),
    ]);
    assert!(ok && err.contains("TIR pixel(s)"), "{err}");
    // Flags of the other model are refused, naming why.
    let (ok, err) = shade(&[
        s(&traced),
        "--env",
        s(&env),
        "--tir",
        "drop",
        "-o",
        s(&dir.path().join("x.png")),
    ]);
    assert!(
        !ok && err.contains("--tir") && err.contains("layer file"),
        "{err}"
    );
    let (ok, err) = shade(&[
        s(&golden("sphere_normals.exr")),
        "--env",
        s(&env),
        "--spp",
        "8",
        "-o",
        s(&dir.path().join("y.png")),
    ]);
    assert!(
        !ok && err.contains("--spp") && err.contains("normal-map file"),
        "{err}"
    );
    assert!(!dir.path().join("x.png").exists() && !dir.path().join("y.png").exists());
}
