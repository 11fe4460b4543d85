//! Reliability from the outside (issue "Reliability"): an error anywhere in a clip ends the run
//! promptly with its own message, exit 1 and nothing at or beside the target; computed values
//! are blamed on the input that made them; a killed run's temporaries are swept by the next;
//! inputs without light or in odd places get clear messages.
//!
//! The harness arms one failure at a time through `TNVS_FAULT=STAGE@FRAME` (`src/fault.rs`):
//! every stage × first, second, middle and last frame × a 19- and a 361-frame clip, each run
//! with a time limit, so a hang fails the test instead of stalling it.

mod common;

use common::{s, scene, tnvs};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Longest a failing run may take (the bar: every case ends within 30 s).
const LIMIT: Duration = Duration::from_secs(30);

/// A clip shape of the harness: its frame count and the flags that make it.
struct Clip {
    frames: usize,
    args: &'static [&'static str],
}

/// 19 views (the README's clip), and 361 frames at one view (an IoR sweep, so the case costs
/// one S2 call, not 360; the per-frame stages run 361 times all the same). The IoR step
/// 1/128 is exact in binary floating point, so the sweep has exactly 361 values. And the 19
/// views traced through the layered S1's layers (`--bounces layers`: its own per-angle stage
/// and renderer).
const CLIPS: [Clip; 3] = [
    Clip {
        frames: 19,
        args: &["--angles", "-9:9:1"],
    },
    Clip {
        frames: 361,
        args: &["--angles", "1", "--ior", "1:3.8125:0.0078125"],
    },
    Clip {
        frames: 19,
        args: &["--angles", "-9:9:1", "--bounces", "layers", "--spp", "1"],
    },
];

/// Where a case writes: the kinds of sink in turn (the built-in GIF through its spool, PNG and
/// EXR sequences, the PNG stream on standard output).
#[derive(Clone, Copy, Debug)]
enum Out {
    Gif,
    PngSequence,
    ExrSequence,
    Stdout,
}

const OUTS: [Out; 4] = [Out::Gif, Out::PngSequence, Out::ExrSequence, Out::Stdout];

/// Runs one armed case in a fresh folder and returns what is wrong with it, if anything.
fn case(stage: &str, frame: usize, clip: &Clip, out: Out) -> Option<String> {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let work = dir.path().join("out");
    std::fs::create_dir(&work).unwrap();
    // An earlier result at the target, which a failed run must leave as it was.
    let old = work.join("clip.gif");
    std::fs::write(&old, b"an earlier clip").unwrap();
    let target = match out {
        Out::Gif => old.clone(),
        Out::PngSequence => work.join("%03d.png"),
        Out::ExrSequence => work.join("%03d.exr"),
        Out::Stdout => PathBuf::from("-"),
    };
    let mut cmd = tnvs();
    cmd.args([
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        s(&target),
        "--size",
        "48x36",
        "--no-ffmpeg",
    ])
    .args(clip.args);
    if let Out::Stdout = out {
        cmd.args(["--format", "png"]);
    }
    cmd.env(tnvs::fault::VAR, format!("{stage}@{frame}"))
        .env("TMPDIR", &work)
        .timeout(LIMIT);
    let t = Instant::now();
    let o = cmd.output().unwrap();
    let took = t.elapsed();
    let err = String::from_utf8_lossy(&o.stderr);
    let what = format!("{stage}@{frame}, {} frames, {out:?}", clip.frames);
    // A failed write is the disk's error (ENOSPC), the others say what was injected.
    let expected = if stage == "write" {
        "No space left on device (os error 28)".to_string()
    } else {
        format!("injected failure (TNVS_FAULT): {stage} at frame {frame}")
    };
    if took >= LIMIT || o.status.code().is_none() {
        return Some(format!(
            "{what}: did not end within {LIMIT:?} (hang); stderr: {err}"
        ));
    }
    if o.status.code() != Some(1) {
        return Some(format!(
            "{what}: exit status {:?}, expected 1; stderr: {err}",
            o.status.code()
        ));
    }
    if !err.contains(&expected) || err.matches("tnvs: error").count() != 1 {
        return Some(format!(
            "{what}: stderr does not report the injected failure once: {err}"
        ));
    }
    let left: Vec<String> = std::fs::read_dir(&work)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    if left != ["clip.gif"] || std::fs::read(&old).unwrap() != b"an earlier clip" {
        return Some(format!("{what}: the output folder holds {left:?} (expected the earlier clip.gif alone, unchanged)"));
    }
    None
}

/// Every frame position of `stage` over both clips and rotating outputs; all failures listed.
fn harness(stage: &str, per_frame: bool) {
    let mut problems = Vec::new();
    let mut k = 0;
    for clip in &CLIPS {
        let positions: Vec<usize> = if per_frame {
            vec![0, 1, clip.frames / 2, clip.frames - 1]
        } else {
            vec![0]
        };
        for frame in positions {
            problems.extend(case(stage, frame, clip, OUTS[k % OUTS.len()]));
            k += 1;
        }
    }
    assert!(
        problems.is_empty(),
        "{} case(s) failed:\n{}",
        problems.len(),
        problems.join("\n")
    );
}

#[test]
fn a_failure_while_decoding_ends_the_run_cleanly() {
    harness("decode", false);
}

#[test]
fn a_failure_in_s1_ends_the_run_cleanly() {
    harness("s1", false);
}

#[test]
fn a_failure_in_the_per_angle_stage_at_any_frame_ends_the_run_cleanly() {
    harness("s2", true);
}

#[test]
fn a_failure_in_the_renderer_at_any_frame_ends_the_run_cleanly() {
    harness("render", true);
}

#[test]
fn a_failure_in_the_encoder_at_any_frame_ends_the_run_cleanly() {
    harness("encode", true);
}

#[test]
fn a_failed_write_at_any_frame_ends_the_run_cleanly_and_says_so_once() {
    harness("write", true);
    // The message of a full disk names the cause once (decoders' error types repeat it).
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let pattern = dir.path().join("%03d.png");
    let o = tnvs()
        .args([
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&pattern),
            "--angles",
            "0:2:1",
        ])
        .env(tnvs::fault::VAR, "write@1")
        .timeout(LIMIT)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.matches("os error 28").count(), 1, "{err}");
    assert!(
        err.contains("001.png"),
        "the frame being written is named: {err}"
    );
}

/// A float EXR photo (`R G B A`), the scene's photo with `poison` written at pixel (2, 2),
/// which is outside the object.
fn exr_photo(dir: &Path, poison: f32) -> PathBuf {
    let (photo, _, alpha) = scene(dir);
    let img = image::open(&photo).unwrap().to_rgb32f();
    let a = image::open(&alpha).unwrap().to_rgba8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut planes: Vec<Vec<f32>> = (0..4).map(|_| Vec::with_capacity(w * h)).collect();
    for (k, (p, q)) in img.pixels().zip(a.pixels()).enumerate() {
        for c in 0..3 {
            planes[c].push(if k == 2 * w + 2 { poison } else { p[c] });
        }
        planes[3].push(q[3] as f32 / 255.0);
    }
    let path = dir.join(format!("poison-{poison}.exr"));
    tnvs::exrio::write(
        &path,
        w,
        h,
        &[
            ("R", &planes[0]),
            ("G", &planes[1]),
            ("B", &planes[2]),
            ("A", &planes[3]),
        ],
    )
    .unwrap();
    path
}

#[test]
fn nan_or_infinite_photo_pixels_are_replaced_with_a_warning_naming_the_photo() {
    for poison in [f32::NAN, f32::INFINITY] {
        for angles in ["0:2:1", "-3:3:1"] {
            let dir = tempfile::tempdir().unwrap();
            let photo = exr_photo(dir.path(), poison);
            let out = dir.path().join("c.gif");
            let o = tnvs()
                .args([
                    s(&photo),
                    "-o",
                    s(&out),
                    "--angles",
                    angles,
                    "--size",
                    "48x36",
                ])
                .timeout(LIMIT)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(o.status.success(), "{poison} {angles}: {err}");
            assert!(
                err.contains("poison-") && err.contains("replaced 3"),
                "{poison} {angles}: the photo is named with what was replaced: {err}"
            );
            assert!(
                !err.contains("--exposure"),
                "{poison} {angles}: a flag the user never gave is blamed: {err}"
            );
        }
    }
}

#[test]
fn computed_and_given_exposures_fail_before_any_output_naming_their_cause() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let out = dir.path().join("c.gif");
    for e in ["1e30", "2e6", "0", "nan"] {
        let o = tnvs()
            .args([
                s(&photo),
                "--mask",
                s(&mask),
                "-o",
                s(&out),
                "--angles=-2:2:1",
                "--exposure",
                e,
            ])
            .timeout(LIMIT)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "--exposure {e}: {err}");
        assert!(
            err.contains("--exposure") && err.contains("up to 1e6"),
            "--exposure {e}: {err}"
        );
    }
    // A map far darker than the photo: the exposure that would match is out of range, and the
    // map is named, not the flag.
    let dim = dir.path().join("dim.exr");
    let px = vec![1e-9f32; 32 * 16];
    tnvs::exrio::write(&dim, 32, 16, &[("R", &px), ("G", &px), ("B", &px)]).unwrap();
    let o = tnvs()
        .args([
            s(&photo),
            "--mask",
            s(&mask),
            "--env",
            s(&dim),
            "-o",
            s(&out),
        ])
        .timeout(LIMIT)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("dim.exr") && err.contains("give --exposure"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        4,
        "nothing but the inputs"
    );
}

#[test]
fn maps_without_light_are_errors_naming_the_map() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let out = dir.path().join("c.gif");
    for (name, v) in [
        ("zero.exr", 0.0f32),
        ("inf.exr", f32::INFINITY),
        ("nan.exr", f32::NAN),
    ] {
        let env = dir.path().join(name);
        let px = vec![v; 32 * 16];
        tnvs::exrio::write(&env, 32, 16, &[("R", &px), ("G", &px), ("B", &px)]).unwrap();
        for extra in [&[][..], &["--exposure", "1"][..]] {
            let o = tnvs()
                .args([
                    s(&photo),
                    "--mask",
                    s(&mask),
                    "--env",
                    s(&env),
                    "-o",
                    s(&out),
                ])
                .args(extra)
                .timeout(LIMIT)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(1), "{name}: {err}");
            assert!(err.contains(name) && err.contains("black"), "{name}: {err}");
            assert!(!out.exists());
        }
    }
}

/// Waits for `child` at most [`LIMIT`]; a child still running then is killed and the test fails.
fn wait_limited(child: &mut std::process::Child, what: &str) -> std::process::ExitStatus {
    let t = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st;
        }
        if t.elapsed() >= LIMIT {
            let _ = child.kill();
            panic!("{what}: the run did not end within {LIMIT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn standard_output_errors_end_the_run_full_disk_fails_and_a_closed_pipe_is_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let base = [
        s(&photo),
        "--mask",
        s(&mask),
        "-o",
        "-",
        "--format",
        "png",
        "--angles=-9:9:1",
        "--size",
        "48x36",
    ];
    // /dev/full: every write fails with ENOSPC.
    if Path::new("/dev/full").exists() {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("tnvs"))
            .args(base)
            .stdout(full)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let status = wait_limited(&mut child, "-o - > /dev/full");
        let mut err = String::new();
        std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(1), "{err}");
        assert!(
            err.contains("standard output") && err.matches("os error 28").count() == 1,
            "{err}"
        );
    }
    // A reader that takes 100 bytes and goes: the run ends by itself, status 0, no "wrote".
    // Frames of 480×360 are larger than a pipe's buffer, so the clip cannot have been
    // written whole before the reader left.
    let mut formats = vec!["png", "gif"];
    if tnvs::encode::ffmpeg::locate().is_some() {
        formats.push("mp4");
    }
    for format in formats {
        let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("tnvs"))
            .args([
                s(&photo),
                "--mask",
                s(&mask),
                "-o",
                "-",
                "--format",
                format,
                "--angles=-9:9:1",
                "--size",
                "480x360",
            ])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut first = [0u8; 100];
        std::io::Read::read_exact(child.stdout.as_mut().unwrap(), &mut first).unwrap();
        drop(child.stdout.take());
        let status = wait_limited(&mut child, format);
        let mut err = String::new();
        std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(0), "{format}: {err}");
        assert!(
            !err.contains("wrote"),
            "{format}: a closed pipe reported as a full write: {err}"
        );
    }
}

#[test]
fn a_killed_runs_temporaries_are_removed_by_the_next_run_into_that_folder() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let out = dir.path().join("long.gif");
    // A clip long enough to be killed mid-way: its spool appears beside the target.
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("tnvs"))
        .args([
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&out),
            "--angles",
            "1",
            "--ior",
            "1:4.90234375:0.00390625",
            "--size",
            "640x480",
            "--quiet",
        ])
        .spawn()
        .unwrap();
    let hidden = |d: &Path| -> Vec<PathBuf> {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| {
                p.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with(".long.gif.tnvs-")
            })
            .collect()
    };
    let t = Instant::now();
    while hidden(dir.path()).is_empty() {
        assert!(
            t.elapsed() < LIMIT && child.try_wait().unwrap().is_none(),
            "no temporary appeared while the clip ran"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap(); // SIGKILL: no handler runs
    child.wait().unwrap();
    let litter = hidden(dir.path());
    assert!(
        !litter.is_empty(),
        "SIGKILL should have left the spool behind"
    );
    let next = dir.path().join("next.gif");
    let o = tnvs()
        .args([
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&next),
            "--angles",
            "0",
        ])
        .timeout(LIMIT)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        hidden(dir.path()).is_empty(),
        "the killed run's temporaries are still there: {litter:?}"
    );
    assert!(next.exists() && !out.exists());
}

#[test]
fn odd_places_get_clear_messages() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    // An existing folder as the output is named as a folder.
    let o = tnvs()
        .args([s(&photo), "--mask", s(&mask), "-o", s(dir.path())])
        .timeout(LIMIT)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("is a folder") && err.contains("clip.gif"),
        "{err}"
    );
    // `--mask -` reads the mask from standard input when the photo is a file...
    let out = dir.path().join("m.gif");
    let o = tnvs()
        .args([s(&photo), "--mask", "-", "-o", s(&out), "--angles", "0"])
        .pipe_stdin(&mask)
        .unwrap()
        .timeout(LIMIT)
        .output()
        .unwrap();
    assert!(
        o.status.success() && out.exists(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // ... and is refused, saying why, when the photo already comes from there.
    let o = tnvs()
        .args(["-", "--mask", "-", "-o", s(&out)])
        .pipe_stdin(&photo)
        .unwrap()
        .timeout(LIMIT)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--mask -") && err.contains("already carries the photo"),
        "{err}"
    );
    // A batch line with a stray field names the file, the line and the field; a bad option
    // gives clap's whole reason.
    let jobs = dir.path().join("jobs.tsv");
    std::fs::write(
        &jobs,
        format!(
            "{}\t{}\t-\t{}\textra\n",
            s(&photo),
            s(&mask),
            s(&dir.path().join("b.gif"))
        ),
    )
    .unwrap();
    let o = tnvs()
        .args(["batch", s(&jobs)])
        .timeout(LIMIT)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("jobs.tsv:1") && err.contains("field 5") && err.contains("\"extra\""),
        "{err}"
    );
    std::fs::write(
        &jobs,
        format!(
            "{}\t{}\t-\t{}\t--fps\n",
            s(&photo),
            s(&mask),
            s(&dir.path().join("b.gif"))
        ),
    )
    .unwrap();
    let o = tnvs()
        .args(["batch", s(&jobs)])
        .timeout(LIMIT)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("jobs.tsv:1") && err.contains("--fps") && err.contains("value is required"),
        "{err}"
    );
}

#[test]
fn a_batch_goes_on_past_a_job_that_fails_in_the_pipeline() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let (a, b, c) = (
        dir.path().join("a.gif"),
        dir.path().join("b.gif"),
        dir.path().join("c.gif"),
    );
    let line = |angles: &str, out: &Path| {
        format!(
            "{}\t{}\t-\t{}\t--angles {angles} --size 48x36\n",
            s(&photo),
            s(&mask),
            s(out)
        )
    };
    let jobs = dir.path().join("jobs.tsv");
    std::fs::write(
        &jobs,
        [line("-3:3:1", &a), line("-9:9:1", &b), line("-3:3:1", &c)].concat(),
    )
    .unwrap();
    // Only the second job (19 frames; the others have 7) reaches frame 10, where its
    // renderer fails in the middle of the pipeline.
    let o = tnvs()
        .args(["batch", s(&jobs)])
        .env(tnvs::fault::VAR, "render@10")
        .timeout(LIMIT * 2)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(a.exists() && !b.exists() && c.exists(), "{err}");
    assert!(
        err.contains("jobs.tsv:2")
            && err.contains("render at frame 10")
            && err.contains("1 of 3 job(s) failed"),
        "{err}"
    );
}

/// Issue "Reliability, second round", item 3: a full or closed stderr loses the messages, not
/// the run; a full stdout under `--json` is an error naming it, the clip still written.
#[test]
fn a_full_or_closed_stderr_or_stdout_is_no_panic() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = common::scene(dir.path());
    let full = || {
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    // std's Command: assert_cmd's sets its own stdio.
    let bin = || std::process::Command::new(assert_cmd::cargo::cargo_bin("tnvs"));
    let out = dir.path().join("a.gif");
    let st = bin()
        .args([
            common::s(&photo),
            "--mask",
            common::s(&mask),
            "-o",
            common::s(&out),
            "--angles",
            "-1:1:1",
        ])
        .stderr(full())
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(0), "stderr on /dev/full");
    assert!(out.exists());
    let out = dir.path().join("b.gif");
    let st = bin()
        .args([
            common::s(&photo),
            "--mask",
            common::s(&mask),
            "-o",
            common::s(&out),
            "--angles",
            "-1:1:1",
        ])
        .stderr(std::process::Stdio::null())
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(0));
    let out = dir.path().join("c.gif");
    let st = bin()
        .args([
            common::s(&photo),
            "--mask",
            common::s(&mask),
            "-o",
            common::s(&out),
            "--angles",
            "-1:1:1",
            "--json",
        ])
        .stdout(full())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert_eq!(st.status.code(), Some(1), "{err}");
    assert!(
        err.contains("standard output") && err.contains("--json"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.exists(), "the clip is in place");
}
