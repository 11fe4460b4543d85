//! The `tnvs` filter from the outside (issue "The `tnvs` filter"): photo + mask → clip on the
//! embedded models, every output kind, batch files, and each kind of bad input, which must
//! give a message naming the file and what was expected, a non-zero exit and nothing written.

mod common;

use common::{run, s, scene, tnvs};
use std::path::{Path, PathBuf};

fn gif_frames(path: &Path) -> (usize, u16, u16) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (d.width(), d.height());
    let mut n = 0;
    while d.read_next_frame().unwrap().is_some() {
        n += 1;
    }
    (n, w, h)
}

#[test]
fn a_photo_and_mask_become_a_gif_of_the_asked_angles() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let out = dir.path().join("out.gif");
    let (ok, stdout, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&out),
        "--angles",
        "-2:2:1",
        "--no-ffmpeg",
        "--json",
    ]);
    assert!(ok, "{err}");
    assert_eq!(gif_frames(&out), (5, 64, 48));
    // --json: a summary on stdout, nothing else there.
    let v: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    assert_eq!(v["frames"], 5);
    assert!(
        v["seconds"]["s2"].as_f64().unwrap() >= 0.0
            && v["seconds"]["first_frame"].as_f64().unwrap() > 0.0
    );
    // Nothing left beside it but the inputs.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 4, "{names:?}");
}

#[test]
fn the_alpha_channel_is_the_mask_when_none_is_given_and_frames_can_be_a_sequence() {
    let dir = tempfile::tempdir().unwrap();
    let (_, _, alpha) = scene(dir.path());
    std::fs::create_dir(dir.path().join("frames")).unwrap();
    let pattern = dir.path().join("frames/%03d.png");
    let (ok, _, err) = run(&[
        s(&alpha),
        "-o",
        s(&pattern),
        "--angles",
        "0:2:1",
        "--pingpong",
        "--size",
        "32x24",
    ]);
    assert!(ok, "{err}");
    // 0, 1, 2 then back 1: four frames.
    for k in 0..4 {
        let img = image::open(dir.path().join(format!("frames/{k:03}.png"))).unwrap();
        assert_eq!((img.width(), img.height()), (32, 24));
    }
    assert!(!dir.path().join("frames/004.png").exists());
}

#[test]
fn stdin_to_stdout_and_a_reader_that_stops_early_is_a_quiet_exit() {
    let dir = tempfile::tempdir().unwrap();
    let (_, _, alpha) = scene(dir.path());
    let bytes = std::fs::read(&alpha).unwrap();
    let out = tnvs()
        .args([
            "-",
            "-o",
            "-",
            "--format",
            "gif",
            "--angles",
            "-1:1:1",
            "--no-ffmpeg",
            "-q",
        ])
        .write_stdin(bytes.clone())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.stdout.starts_with(b"GIF89a"), "stdout is the clip");
    // `| head -c 100`: the pipe closes after 100 bytes.
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("tnvs"))
        .args([
            s(&alpha),
            "-o",
            "-",
            "--format",
            "png",
            "--angles",
            "-9:9:1",
            "-q",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let mut first = [0u8; 100];
    std::io::Read::read_exact(&mut stdout, &mut first).unwrap();
    drop(stdout);
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        String::from_utf8_lossy(&out.stderr).is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn ior_sweeps_and_relighting_sequences_are_one_frame_per_value() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let out = dir.path().join("ior.gif");
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&out),
        "--ior",
        "1.2:1.8:0.2",
        "--no-ffmpeg",
    ]);
    assert!(ok, "{err}");
    assert_eq!(gif_frames(&out).0, 4);
    let env =
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join("tests/golden/env_sky.exr");
    let out = dir.path().join("relit.gif");
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "--env",
        s(&env),
        "--env",
        s(&env),
        "--env",
        s(&env),
        "-o",
        s(&out),
        "--no-ffmpeg",
    ]);
    assert!(ok, "{err}");
    assert_eq!(gif_frames(&out).0, 3);
}

/// Expects failure, a message containing every `needle`, and no output file.
fn fails(args: &[&str], needles: &[&str], output: &Path) {
    let (ok, _, err) = run(args);
    assert!(!ok, "expected failure: {args:?}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err:?} does not mention {n:?}");
    }
    assert!(!output.exists(), "{args:?} wrote {}", output.display());
}

#[test]
fn bad_inputs_are_named_with_what_was_expected_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (photo, mask, _) = scene(d);
    let out = d.join("out.gif");
    let o = s(&out);
    let missing = d.join("missing.png");
    fails(
        &[s(&missing), "--mask", s(&mask), "-o", o],
        &["missing.png"],
        &out,
    );
    let text = d.join("notes.png");
    std::fs::write(&text, "not an image at all").unwrap();
    fails(
        &[s(&text), "--mask", s(&mask), "-o", o],
        &["notes.png", "not an image"],
        &out,
    );
    let truncated = d.join("truncated.png");
    let bytes = std::fs::read(&photo).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    fails(
        &[s(&truncated), "--mask", s(&mask), "-o", o],
        &["truncated.png"],
        &out,
    );
    // No mask and no alpha.
    fails(&[s(&photo), "-o", o], &["photo.png", "alpha"], &out);
    // Mask of another size.
    let small = d.join("small.png");
    image::GrayImage::new(10, 10).save(&small).unwrap();
    fails(
        &[s(&photo), "--mask", s(&small), "-o", o],
        &["small.png", "10×10", "same size"],
        &out,
    );
    // Empty and full masks.
    let empty = d.join("empty.png");
    image::GrayImage::new(64, 48).save(&empty).unwrap();
    fails(&[s(&photo), "--mask", s(&empty), "-o", o], &["empty"], &out);
    let full = d.join("full.png");
    image::GrayImage::from_pixel(64, 48, image::Luma([255]))
        .save(&full)
        .unwrap();
    fails(
        &[s(&photo), "--mask", s(&full), "-o", o],
        &["whole frame"],
        &out,
    );
    // Angles.
    fails(
        &[s(&photo), "--mask", s(&mask), "-o", o, "--angles", "0:5:0"],
        &["--angles", "STEP"],
        &out,
    );
    fails(
        &[s(&photo), "--mask", s(&mask), "-o", o, "--angles", "5:-5:1"],
        &["--angles", "START ≤ END"],
        &out,
    );
    fails(
        &[
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            o,
            "--angles",
            "-9:9:0.001",
        ],
        &["--angles", "at most 1000"],
        &out,
    );
    // Output: unknown extension, missing folder.
    let bad = d.join("out.bmp");
    fails(
        &[s(&photo), "--mask", s(&mask), "-o", s(&bad)],
        &["out.bmp", ".gif"],
        &bad,
    );
    let nowhere = d.join("no/such/folder/out.gif");
    fails(
        &[s(&photo), "--mask", s(&mask), "-o", s(&nowhere)],
        &["no/such/folder"],
        &nowhere,
    );
    // An unreadable environment map.
    fails(
        &[s(&photo), "--mask", s(&mask), "--env", s(&text), "-o", o],
        &["notes.png"],
        &out,
    );
    // Huge declared dimensions: a PNG header claiming 100000×100000 pixels.
    let huge = d.join("huge.png");
    let mut png = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec();
    png.extend(100_000u32.to_be_bytes());
    png.extend(100_000u32.to_be_bytes());
    png.extend([8, 2, 0, 0, 0]);
    let crc = crc32(&png[12..]);
    png.extend(crc.to_be_bytes());
    std::fs::write(&huge, &png).unwrap();
    fails(
        &[s(&huge), "--mask", s(&mask), "-o", o],
        &["huge.png"],
        &out,
    );
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

#[test]
fn a_failed_run_never_clobbers_an_existing_output_and_nan_maps_only_warn() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let out = dir.path().join("keep.gif");
    std::fs::write(&out, b"precious").unwrap();
    let empty = dir.path().join("empty.png");
    image::GrayImage::new(64, 48).save(&empty).unwrap();
    let (ok, _, _) = run(&[s(&photo), "--mask", s(&empty), "-o", s(&out)]);
    assert!(!ok);
    assert_eq!(std::fs::read(&out).unwrap(), b"precious");
    // An environment map with NaN and infinite texels is sanitised with a warning.
    let env = dir.path().join("nan.exr");
    let (w, h) = (32, 16);
    let mut rgb = vec![0.5f32; w * h * 3];
    rgb[7] = f32::NAN;
    rgb[40] = f32::INFINITY;
    let plane = |c: usize| rgb.iter().skip(c).step_by(3).copied().collect::<Vec<f32>>();
    let (r, g, b) = (plane(0), plane(1), plane(2));
    tnvs::exrio::write(&env, w, h, &[("R", &r[..]), ("G", &g[..]), ("B", &b[..])]).unwrap();
    let gif = dir.path().join("nan.gif");
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "--env",
        s(&env),
        "-o",
        s(&gif),
        "--angles",
        "0:1:1",
        "--no-ffmpeg",
    ]);
    assert!(ok, "{err}");
    assert!(err.contains("warning") && err.contains("NaN"), "{err}");
}

#[test]
fn batch_runs_every_job_skips_finished_ones_and_reports_every_failure() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (photo, mask, alpha) = scene(d);
    let (a, b, c) = (d.join("a.gif"), d.join("b.gif"), d.join("c.gif"));
    let jobs = d.join("jobs.tsv");
    let text = format!(
        "# input\tmask\tenv\toutput\toptions\n{}\t{}\t-\t{}\t--angles -1:1:1 --no-ffmpeg\n{}\t-\t-\t{}\t--angles 0:1:1 --no-ffmpeg\n{}\t{}\t-\t{}\n",
        s(&photo),
        s(&mask),
        s(&a),
        s(&alpha),
        s(&b),
        s(&d.join("missing.png")),
        s(&mask),
        s(&c)
    );
    std::fs::write(&jobs, text).unwrap();
    let (ok, _, err) = run(&["batch", s(&jobs), "--jobs", "2"]);
    assert!(!ok, "one job fails");
    assert!(
        err.contains("jobs.tsv:4") && err.contains("missing.png") && err.contains("1 of 3"),
        "{err}"
    );
    assert_eq!(gif_frames(&a).0, 3);
    assert_eq!(gif_frames(&b).0, 2);
    assert!(!c.exists());
    // A rerun skips what is there (its files are untouched).
    let stamp = std::fs::metadata(&a).unwrap().modified().unwrap();
    let (_, _, err) = run(&["batch", s(&jobs)]);
    assert!(err.contains("2 already there"), "{err}");
    assert_eq!(std::fs::metadata(&a).unwrap().modified().unwrap(), stamp);
    // Shards split the job lines.
    std::fs::remove_file(&a).unwrap();
    std::fs::remove_file(&b).unwrap();
    let (_, _, err) = run(&["batch", s(&jobs), "--shard", "2/3"]);
    assert!(err.contains("1 job(s)"), "{err}");
    assert!(b.exists() && !a.exists());
}

#[test]
fn normals_writes_a_file_that_shade_renders() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let n = dir.path().join("n.exr");
    let (ok, _, err) = run(&[
        "normals",
        s(&photo),
        "--mask",
        s(&mask),
        "--angle",
        "4",
        "-o",
        s(&n),
    ]);
    assert!(ok, "{err}");
    let (maps, _) = tnvs::NormalMaps::read_exr(&n).unwrap();
    assert_eq!((maps.width, maps.height), (64, 48));
    assert!(maps.mask.iter().any(|&m| m > 0.5));
    let png = dir.path().join("v.png");
    let env =
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join("tests/golden/env_sky.exr");
    let (ok, _, err) = run(&[
        "shade",
        s(&n),
        "--env",
        s(&env),
        "--angle",
        "4",
        "-o",
        s(&png),
    ]);
    assert!(ok, "{err}");
}

/// Ctrl-C (SIGINT) and SIGTERM sent to a running clip: the conventional exit status, no file at
/// the target, no hidden temporary beside it, and the file that was there before untouched.
#[cfg(unix)]
#[test]
fn an_interrupted_run_leaves_nothing_and_clobbers_nothing() {
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    let kept = out_dir.join("kept.gif");
    std::fs::write(&kept, b"the previous clip").unwrap();
    for (signal, status) in [(libc::SIGINT, 130), (libc::SIGTERM, 130)] {
        for target in [out_dir.join("new.gif"), kept.clone()] {
            // A long clip (721 frames at 640×480) so that the signal lands mid-run.
            let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("tnvs"))
                .args([
                    s(&photo),
                    "--mask",
                    s(&mask),
                    "--size",
                    "640x480",
                    "--angles=-45:45:0.125",
                    "-q",
                    "-o",
                    s(&target),
                ])
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            // Wait until the run is writing (a hidden temporary beside the target: the GIF
            // encoder's frame spool, later the GIF itself), then interrupt it.
            let start = Instant::now();
            let writing = || {
                std::fs::read_dir(&out_dir)
                    .unwrap()
                    .any(|e| e.unwrap().file_name().to_string_lossy().starts_with('.'))
            };
            while !writing() {
                assert!(
                    start.elapsed() < Duration::from_secs(60),
                    "no temporary file appeared"
                );
                assert!(
                    child.try_wait().unwrap().is_none(),
                    "the run ended before it could be interrupted"
                );
                std::thread::sleep(Duration::from_millis(20));
            }
            std::thread::sleep(Duration::from_millis(200));
            unsafe { libc::kill(child.id() as i32, signal) };
            let out = child.wait_with_output().unwrap();
            assert_eq!(
                out.status.code(),
                Some(status),
                "signal {signal}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let mut names: Vec<String> = std::fs::read_dir(&out_dir)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            names.sort();
            assert_eq!(
                names,
                ["kept.gif"],
                "signal {signal}, target {}",
                target.display()
            );
            assert_eq!(std::fs::read(&kept).unwrap(), b"the previous clip");
        }
    }
}

/// The clip's frames at 0° and 6° with `--bounces mode`, as linear EXRs read back.
fn views_0_and_6(
    dir: &Path,
    photo: &Path,
    mask: &Path,
    mode: &str,
) -> Vec<tnvs::decode::LinearImage> {
    let d = dir.join(format!("b{mode}"));
    std::fs::create_dir(&d).unwrap();
    let pattern = d.join("%03d.exr");
    let (ok, _, err) = run(&[
        s(photo),
        "--mask",
        s(mask),
        "-o",
        s(&pattern),
        "--angles",
        "0:6:6",
        "--bounces",
        mode,
    ]);
    assert!(ok, "--bounces {mode}: {err}");
    (0..2)
        .map(|k| tnvs::decode::decode_linear(&d.join(format!("{k:03}.exr"))).unwrap())
        .collect()
}

/// A models folder under `dir` with S1 and S2 only (no appearance network, no layered S1).
fn models_without_optional_graphs(dir: &Path) -> PathBuf {
    let models = dir.join("models");
    std::fs::create_dir(&models).unwrap();
    for f in tnvs::infer::FILES {
        std::fs::copy(
            Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
                .join("models/int8w")
                .join(f),
            models.join(f),
        )
        .unwrap();
    }
    models
}

/// `--bounces all` (issue "beyond two bounces"): at the photo's own view the frame is the photo
/// on the object and the environment around it (exact by construction, no network runs); at
/// another view nothing changes outside the crop window, where both modes show the environment;
/// an IoR sweep is refused, and a models folder without the appearance network is named.
#[test]
fn bounces_all_is_the_photo_at_its_view_and_needs_the_appearance_network() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let frames = |mode: &str| views_0_and_6(dir.path(), &photo, &mask, mode);
    let (all, two) = (frames("all"), frames("2"));
    let p = tnvs::decode::decode_linear(&photo).unwrap();
    let m = tnvs::decode::decode_linear(&mask).unwrap();
    let (w, h) = (p.width, p.height);
    let m: Vec<f32> = m
        .rgba
        .chunks_exact(4)
        .map(|q| tnvs::colour::linear_to_srgb(q[0]))
        .collect();
    let win = tnvs::crop::CropWindow::from_mask(&m, w, h, "mask").unwrap();
    let close = |a: f32, b: f32| (a - b).abs() <= 2e-3 * b.abs().max(1e-2);
    let (mut on_object, mut around) = (0, 0);
    for (k, &mk) in m.iter().enumerate() {
        for c in 0..3 {
            let (got, rendered) = (all[0].rgba[4 * k + c], two[0].rgba[4 * k + c]);
            if mk > 0.999 {
                assert!(
                    close(got, p.rgba[4 * k + c]),
                    "pixel {k}: {got} is not the photo's {}",
                    p.rgba[4 * k + c]
                );
                on_object += 1;
            } else if mk < 0.001 {
                assert!(
                    close(got, rendered),
                    "pixel {k}: {got} is not the environment's {rendered}"
                );
                around += 1;
            }
            let (x, y) = (k % w, k / w);
            let v = all[1].rgba[4 * k + c];
            assert!(v.is_finite() && v >= 0.0, "6°, pixel {k}: {v}");
            if win.frame_to_crop(x, y, 128).is_none() {
                assert!(
                    close(v, two[1].rgba[4 * k + c]),
                    "6°, pixel ({x}, {y}) outside the window: {v} vs {}",
                    two[1].rgba[4 * k + c]
                );
            }
        }
    }
    assert!(
        on_object > 300 && around > 300,
        "{on_object} object and {around} background values checked"
    );

    let out = dir.path().join("sweep.gif");
    fails(
        &[
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&out),
            "--bounces",
            "all",
            "--ior",
            "1.3,1.5",
        ],
        &["--bounces all", "--bounces 2"],
        &out,
    );
    let models = models_without_optional_graphs(dir.path());
    let out = dir.path().join("noapp.gif");
    fails(
        &[
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&out),
            "--bounces",
            "all",
            "--models",
            s(&models),
            "--angles",
            "3",
        ],
        &["appearance.onnx", "--bounces 2"],
        &out,
    );
}

/// `--bounces layers` (issue "Layered scene model"): the layered S1's layers traced in every
/// frame. Clear of the crop window no ray meets the mesh, so there the frame is the environment
/// the two-bounce frame shows too (one sample at each pixel centre either way); on the object
/// the frames are finite and differ from the two-bounce ones; a relighting sequence is
/// allowed (the layers hold the geometry, not the light); a models folder without the
/// layered S1 is named.
#[test]
fn bounces_layers_traces_the_predicted_layers() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let frames = |mode: &str| views_0_and_6(dir.path(), &photo, &mask, mode);
    let (layers, two) = (frames("layers"), frames("2"));
    let m = tnvs::decode::decode_linear(&mask).unwrap();
    let (w, h) = (m.width, m.height);
    let m: Vec<f32> = m
        .rgba
        .chunks_exact(4)
        .map(|q| tnvs::colour::linear_to_srgb(q[0]))
        .collect();
    let win = tnvs::crop::CropWindow::from_mask(&m, w, h, "mask").unwrap();
    let close = |a: f32, b: f32| (a - b).abs() <= 2e-3 * b.abs().max(1e-2);
    // At 6° the object moves: count as outside only pixels well clear of the window.
    let clear = |x: usize, y: usize, margin: f32| {
        let (x, y) = (x as f32 + 0.5, y as f32 + 0.5);
        x < win.x0 - margin
            || y < win.y0 - margin
            || x > win.x0 + win.side + margin
            || y > win.y0 + win.side + margin
    };
    for f in 0..2 {
        let (mut outside, mut differ) = (0, 0);
        for (k, &mk) in m.iter().enumerate() {
            for c in 0..3 {
                let (v, r) = (layers[f].rgba[4 * k + c], two[f].rgba[4 * k + c]);
                assert!(v.is_finite() && v >= 0.0, "frame {f}, pixel {k}: {v}");
                if clear(k % w, k / w, 6.0 * f as f32) {
                    assert!(
                        close(v, r),
                        "frame {f}, pixel {k} outside the window: {v} vs the environment's {r}"
                    );
                    outside += 1;
                } else if mk > 0.999 && !close(v, r) {
                    differ += 1;
                }
            }
        }
        assert!(
            outside > 300 && differ > 300,
            "frame {f}: {outside} values outside the window, {differ} object values differ"
        );
    }
    let out = dir.path().join("relit.gif");
    let env = dir.path().join("env.exr");
    tnvs::exrio::write(
        &env,
        4,
        2,
        &[("R", &[1.0; 8]), ("G", &[0.5; 8]), ("B", &[0.25; 8])],
    )
    .unwrap();
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&out),
        "--bounces",
        "layers",
        "--env",
        s(&env),
        "--env",
        s(&env),
        "--spp",
        "1",
    ]);
    assert!(
        ok && out.exists(),
        "a relighting sequence with --bounces layers: {err}"
    );
    let models = models_without_optional_graphs(dir.path());
    let out = dir.path().join("nolayers.gif");
    fails(
        &[
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&out),
            "--bounces",
            "layers",
            "--models",
            s(&models),
            "--angles",
            "3",
        ],
        &["s1l.onnx", "--bounces 2"],
        &out,
    );
}

#[test]
fn one_view_to_one_file_and_several_views_need_a_pattern() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    for (name, angle) in [("view.png", "5"), ("view.exr", "0")] {
        let out = dir.path().join(name);
        let (ok, _, err) = run(&[
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&out),
            "--angles",
            angle,
        ]);
        assert!(ok, "{name}: {err}");
        let size = if name.ends_with(".png") {
            let img = image::open(&out).unwrap_or_else(|e| panic!("{name}: {e}"));
            (img.width() as usize, img.height() as usize)
        } else {
            let p = tnvs::exrio::read(&out).unwrap();
            assert!(
                p.get("R").is_some() && p.get("err.Y").is_some(),
                "{name}: linear RGB and the TIR mask"
            );
            (p.width, p.height)
        };
        assert_eq!(size, (64, 48), "{name}");
    }
    let many = dir.path().join("many.png");
    fails(
        &[s(&photo), "--mask", s(&mask), "-o", s(&many)],
        &["many.png", "one frame", "19", "many_%03d.png"],
        &many,
    );
}

/// `--bounces 2` runs the S2 decoder at key angles (`src/key_angles.rs`, default 2° apart:
/// ±1°, ±3°, …): a key's frame is the one decoded at its own angle (`--s2-step 0`, every
/// angle, the paper's way) to the bit, a frame between keys is close to it but not the same,
/// keys are not used where they would take more decoder calls than the frames' own angles, and
/// the step is validated and refused where no per-angle network runs.
#[test]
fn the_s2_decoder_runs_at_key_angles_and_blends_between() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let frames = |step: &str, angles: &str, n: usize| -> Vec<tnvs::decode::LinearImage> {
        let d = dir.path().join(format!("step{step}_{angles}"));
        std::fs::create_dir(&d).unwrap();
        let (ok, _, err) = run(&[
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&d.join("%03d.exr")),
            "--angles",
            angles,
            "--s2-step",
            step,
            "--model",
            "paper",
        ]);
        assert!(ok, "--s2-step {step}: {err}");
        (0..n)
            .map(|k| tnvs::decode::decode_linear(&d.join(format!("{k:03}.exr"))).unwrap())
            .collect()
    };
    // 1°, 2°, 3°, 4°: the keys 1°, 3°, 5° are fewer calls than the four angles.
    let (every, keyed) = (frames("0", "1:4:1", 2), frames("2", "1:4:1", 2));
    assert_eq!(
        every[0].rgba, keyed[0].rgba,
        "1° is a key: decoded at its own angle"
    );
    let (mut se, mut n) = (0.0f64, 0usize);
    for (a, b) in every[1].rgba.iter().zip(&keyed[1].rgba) {
        assert!(b.is_finite() && *b >= 0.0);
        se += ((a - b) as f64).powi(2);
        n += 1;
    }
    let rmse = (se / n as f64).sqrt();
    assert!(
        rmse > 0.0 && rmse < 0.02,
        "2° lies between the keys 1° and 3°: blended, close to decoded (RMSE {rmse})"
    );
    // One view between keys would take two calls: it is decoded at its own angle.
    assert_eq!(
        frames("0", "1:2:1", 2)[1].rgba,
        frames("2", "1:2:1", 2)[1].rgba,
        "1° and 2° alone: no keys"
    );
    let out = dir.path().join("bad.gif");
    for (step, needle) in [
        ("-1", "--s2-step"),
        ("12", "--s2-step"),
        ("nan", "--s2-step"),
    ] {
        fails(
            &[
                s(&photo),
                "--mask",
                s(&mask),
                "-o",
                s(&out),
                "--s2-step",
                step,
                "--model",
                "paper",
            ],
            &[needle, "degrees"],
            &out,
        );
    }
    fails(
        &[
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&out),
            "--s2-step",
            "2",
            "--bounces",
            "layers",
        ],
        &["--s2-step", "--bounces 2"],
        &out,
    );
}

/// Issue "Reliability, second round", item 4: an output that is one of the inputs is refused
/// before anything is written, and the input is left as it was.
#[test]
fn an_input_given_as_the_output_is_refused_and_kept() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let before = std::fs::read(&photo).unwrap();
    for (out, what) in [(&photo, "the input photo"), (&mask, "the mask")] {
        let (ok, _, err) = run(&[s(&photo), "--mask", s(&mask), "-o", s(out), "--angles", "2"]);
        assert!(
            !ok && err.contains(what) && err.contains("expected another output"),
            "{err}"
        );
    }
    // By another path to the same file, too.
    let other = dir.path().join(".").join("photo.png");
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&other),
        "--angles",
        "2",
    ]);
    assert!(!ok && err.contains("the input photo"), "{err}");
    let (ok, _, err) = run(&["mesh", s(&photo), "--mask", s(&mask), "-o", s(&mask)]);
    assert!(!ok, "{err}");
    assert_eq!(std::fs::read(&photo).unwrap(), before);
}

/// Issue "Reliability, second round", item 6: `--no-ffmpeg` with an MP4 output says that this
/// run was told not to use ffmpeg, not that ffmpeg is missing.
#[test]
fn an_mp4_with_no_ffmpeg_says_why_it_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let out = dir.path().join("a.mp4");
    let (ok, _, err) = run(&[
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&out),
        "--angles",
        "0:1:1",
        "--no-ffmpeg",
    ]);
    assert!(
        !ok && err.contains("told not to use it") && !err.contains("not found on PATH"),
        "{err}"
    );
    assert!(!out.exists());
}
