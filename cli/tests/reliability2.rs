//! Reliability from the outside, second round (issue "Reliability, second round"): a file is
//! renamed into place only once checked complete (`TNVS_FAULT=write@finish`, a full disk at
//! every sink's last write), and inputs and outputs that were silently accepted are refused
//! or followed as documented, with messages that name the real cause.

mod common;

use common::{s, scene, tnvs};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Longest a run may take here.
const LIMIT: Duration = Duration::from_secs(60);

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn have_ffmpeg() -> bool {
    tnvs::encode::ffmpeg::locate().is_some()
}

/// The outputs of every sink, with the flags that pick it: (output name, extra flags).
fn sinks() -> Vec<(&'static str, &'static [&'static str])> {
    const CLIP: &[&str] = &["--angles=-1:1:1"];
    let mut v: Vec<(&str, &[&str])> = vec![
        ("clip.gif", CLIP),
        ("%03d.png", CLIP),
        ("%03d.exr", CLIP),
        ("view.png", &["--angles", "0"]),
        ("view.exr", &["--angles", "0"]),
    ];
    if have_ffmpeg() {
        v.extend([
            ("clip.mp4", CLIP),
            ("ffmpeg.gif", &["--angles=-1:1:1", "--ffmpeg-gif"][..]),
        ]);
    }
    v
}

/// Issue item 1: a full disk at the last write (ffmpeg's trailer, the final flush and sync)
/// keeps the file already there, leaves no temporary, exits 1 and names the output and the
/// disk; for a new output it leaves nothing at all. ffmpeg's file is cut short as ffmpeg 5.1
/// leaves it (exit 0), so only the check of the finished file can catch it.
#[test]
fn a_full_disk_at_the_last_write_keeps_the_old_file_and_leaves_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let mut problems = Vec::new();
    for (out, extra) in sinks() {
        for existing in [false, true] {
            // Sequences never overwrite frames: only a new one is tried.
            if existing && out.contains('%') {
                continue;
            }
            let work = tempfile::tempdir().unwrap();
            let target = work.path().join(out);
            let run = |fault: bool| {
                let mut cmd = tnvs();
                cmd.args([
                    s(&photo),
                    "--mask",
                    s(&mask),
                    "-o",
                    s(&target),
                    "--size",
                    "48x36",
                ])
                .args(extra)
                .timeout(LIMIT);
                if fault {
                    cmd.env(tnvs::fault::VAR, "write@finish");
                }
                cmd.output().unwrap()
            };
            if existing {
                let o = run(false);
                assert!(
                    o.status.success(),
                    "{out}: {}",
                    String::from_utf8_lossy(&o.stderr)
                );
            }
            let before: Vec<(String, Vec<u8>)> = listing(work.path())
                .into_iter()
                .map(|n| (n.clone(), std::fs::read(work.path().join(&n)).unwrap()))
                .collect();
            let o = run(true);
            let err = String::from_utf8_lossy(&o.stderr);
            let what = format!("{out} {extra:?} (existing: {existing})");
            let after: Vec<(String, Vec<u8>)> = listing(work.path())
                .into_iter()
                .map(|n| (n.clone(), std::fs::read(work.path().join(&n)).unwrap()))
                .collect();
            if o.status.code() != Some(1) {
                problems.push(format!(
                    "{what}: exit status {:?}, expected 1: {err}",
                    o.status.code()
                ));
            } else if !err.contains("the disk may be full")
                || !err.contains(
                    &target
                        .file_name()
                        .unwrap()
                        .to_string_lossy()
                        .replace("%03d", "000")
                        .to_string(),
                )
            {
                problems.push(format!(
                    "{what}: the message names neither the output nor the disk: {err}"
                ));
            } else if (out.ends_with(".mp4") || extra.contains(&"--ffmpeg-gif"))
                && !err.contains("cut short")
            {
                problems.push(format!(
                    "{what}: ffmpeg's short file was not caught by its check: {err}"
                ));
            }
            if after != before {
                problems.push(format!(
                    "{what}: the folder changed: {:?} → {:?}",
                    before.iter().map(|p| &p.0).collect::<Vec<_>>(),
                    after.iter().map(|p| &p.0).collect::<Vec<_>>()
                ));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "{} case(s) failed:\n{}",
        problems.len(),
        problems.join("\n")
    );
}

/// The stream sinks fail at their last write too (exit 1, the disk's error).
#[test]
fn a_full_disk_at_the_end_of_a_stream_fails_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let mut formats = vec!["png", "gif"];
    if have_ffmpeg() {
        formats.push("mp4");
    }
    for format in formats {
        let o = tnvs()
            .args([
                s(&photo),
                "--mask",
                s(&mask),
                "-o",
                "-",
                "--format",
                format,
                "--angles=-1:1:1",
                "--size",
                "48x36",
            ])
            .env(tnvs::fault::VAR, "write@finish")
            .timeout(LIMIT)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{format}: {err}");
        assert!(
            err.contains("standard output")
                && err.contains("os error 28")
                && !err.contains("wrote"),
            "{format}: {err}"
        );
    }
}

/// A JPEG made of the scene's photo, or of its mask.
fn jpeg(dir: &Path, from: &Path, name: &str) -> PathBuf {
    let path = dir.join(name);
    image::open(from)
        .unwrap()
        .to_rgb8()
        .save_with_format(&path, image::ImageFormat::Jpeg)
        .unwrap();
    path
}

/// Issue item 5: a JPEG photo or mask cut short is an error naming it (the JPEG decoder
/// returns a grey-filled image without one); the whole file still reads.
#[test]
fn a_truncated_jpeg_photo_or_mask_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let (pj, mj) = (
        jpeg(dir.path(), &photo, "photo.jpg"),
        jpeg(dir.path(), &mask, "mask.jpg"),
    );
    let out = dir.path().join("c.gif");
    let run = |p: &Path, m: &Path| {
        tnvs()
            .args([s(p), "--mask", s(m), "-o", s(&out), "--angles", "0"])
            .timeout(LIMIT)
            .output()
            .unwrap()
    };
    let o = run(&pj, &mj);
    assert!(
        o.status.success(),
        "the whole JPEGs read: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::remove_file(&out).unwrap();
    for (k, cut) in [&pj, &mj].into_iter().enumerate() {
        let bytes = std::fs::read(cut).unwrap();
        let short = dir.path().join(format!("short{k}.jpg"));
        std::fs::write(&short, &bytes[..bytes.len() / 3]).unwrap();
        let o = if k == 0 {
            run(&short, &mj)
        } else {
            run(&pj, &short)
        };
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains(&format!("short{k}.jpg")) && err.contains("cut short or corrupt"),
            "{err}"
        );
        assert!(!out.exists());
    }
    // Bytes flipped through the file (its segment lengths among them) are refused too.
    let mut bytes = std::fs::read(&pj).unwrap();
    for b in bytes.iter_mut().skip(7).step_by(97) {
        *b ^= 0xFF;
    }
    let flipped = dir.path().join("flipped.jpg");
    std::fs::write(&flipped, &bytes).unwrap();
    let err = String::from_utf8_lossy(&run(&flipped, &mj).stderr).into_owned();
    assert!(
        err.contains("flipped.jpg") && err.contains("cut short or corrupt"),
        "{err}"
    );
}

/// Issue item 5: `--ffmpeg-gif` without ffmpeg is an error saying so, not a quiet fall-back.
#[test]
fn ffmpeg_gif_without_ffmpeg_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let empty = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.gif");
    let o = tnvs()
        .args([
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&out),
            "--angles",
            "0",
            "--ffmpeg-gif",
        ])
        .env("PATH", empty.path())
        .timeout(LIMIT)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--ffmpeg-gif") && err.contains("not found") && err.contains("built-in"),
        "{err}"
    );
    assert!(!out.exists());
}

/// Issue item 5: job-line options a batch ignores are refused naming the option and the line;
/// two lines with one output are refused naming both, before any job runs.
#[test]
fn a_batch_refuses_ignored_options_and_two_jobs_for_one_output() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let jobs = dir.path().join("jobs.tsv");
    let line = |out: &Path, opts: &str| {
        format!(
            "{}\t{}\t-\t{}\t--angles 0 {opts}\n",
            s(&photo),
            s(&mask),
            s(out)
        )
    };
    let (a, b) = (dir.path().join("a.gif"), dir.path().join("b.gif"));
    for (opt, flag) in [("--models /nowhere", "--models"), ("--json", "--json")] {
        std::fs::write(&jobs, [line(&a, ""), line(&b, opt)].concat()).unwrap();
        let o = tnvs()
            .args(["batch", s(&jobs)])
            .timeout(LIMIT)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains("jobs.tsv:2") && err.contains(flag),
            "{opt}: {err}"
        );
        assert!(!a.exists(), "no job runs");
    }
    std::fs::write(
        &jobs,
        [
            line(&a, ""),
            line(&b, ""),
            line(&dir.path().join(".").join("a.gif"), ""),
        ]
        .concat(),
    )
    .unwrap();
    let o = tnvs()
        .args(["batch", s(&jobs), "--jobs", "2"])
        .timeout(LIMIT)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("jobs.tsv:3") && err.contains("line 1"),
        "{err}"
    );
    assert!(!a.exists() && !b.exists());
}

/// Issue item 5: a FIFO or device output is refused, naming what it is; a symbolic link is
/// followed (its file replaced, the link kept); a dangling link is refused.
#[cfg(unix)]
#[test]
fn special_outputs_are_refused_and_a_symbolic_link_is_followed() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let run = |out: &Path| {
        tnvs()
            .args([s(&photo), "--mask", s(&mask), "-o", s(out), "--angles", "0"])
            .timeout(LIMIT)
            .output()
            .unwrap()
    };
    let fifo = dir.path().join("fifo.gif");
    let c = std::ffi::CString::new(s(&fifo)).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    let device = dir.path().join("device.gif");
    std::os::unix::fs::symlink("/dev/null", &device).unwrap();
    for (out, kind) in [(&fifo, "FIFO"), (&device, "character device")] {
        let o = run(out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains(kind) && err.contains(&*out.file_name().unwrap().to_string_lossy()),
            "{err}"
        );
    }
    let meta = std::fs::symlink_metadata(&fifo).unwrap();
    assert!(
        std::os::unix::fs::FileTypeExt::is_fifo(&meta.file_type()),
        "the FIFO is still one"
    );
    let real = dir.path().join("real.gif");
    std::fs::write(&real, b"old").unwrap();
    let link = dir.path().join("link.gif");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let o = run(&link);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink(),
        "the link is kept"
    );
    assert!(
        std::fs::read(&real).unwrap().starts_with(b"GIF89a"),
        "the file it points to is the clip"
    );
    let dangling = dir.path().join("dangling.gif");
    std::os::unix::fs::symlink(dir.path().join("missing.gif"), &dangling).unwrap();
    let o = run(&dangling);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("dangling.gif") && err.contains("symbolic link"),
        "{err}"
    );
}

/// Issue item 5: `-o -` with standard output closed fails, and says so; `>/dev/null` still
/// takes the clip.
#[cfg(unix)]
#[test]
fn a_closed_standard_output_is_not_reported_as_written() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let bin = assert_cmd::cargo::cargo_bin("tnvs");
    let script = |redirect: &str| {
        format!(
            "exec '{}' '{}' --mask '{}' -o - --format gif --angles 0 {redirect}",
            s(&bin),
            s(&photo),
            s(&mask)
        )
    };
    let o = std::process::Command::new("sh")
        .args(["-c", &script(">&-")])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("standard output is closed") && !err.contains("wrote"),
        "{err}"
    );
    let o = std::process::Command::new("sh")
        .args(["-c", &script(">/dev/null")])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Issue item 6: a map whose values are all negative, or all +Inf, is named for them.
#[test]
fn a_map_without_light_names_its_negative_or_non_finite_values() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let out = dir.path().join("c.gif");
    for (name, v, expected) in [
        ("neg.exr", -1.0f32, "negative"),
        ("inf.exr", f32::INFINITY, "non-finite"),
    ] {
        let env = dir.path().join(name);
        let px = vec![v; 32 * 16];
        tnvs::exrio::write(&env, 32, 16, &[("R", &px), ("G", &px), ("B", &px)]).unwrap();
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
            .timeout(LIMIT)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains(name) && err.contains(expected) && err.contains("1536"),
            "{name}: {err}"
        );
    }
}

/// Issue item 6: a GIF photo is named as a format tnvs does not read, not as corrupt.
#[test]
fn a_gif_photo_is_named_as_unsupported() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let clip = dir.path().join("photo.gif");
    let o = tnvs()
        .args([
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&clip),
            "--angles",
            "0",
        ])
        .timeout(LIMIT)
        .output()
        .unwrap();
    assert!(o.status.success());
    let o = tnvs()
        .args([
            s(&clip),
            "--mask",
            s(&mask),
            "-o",
            s(&dir.path().join("c.gif")),
        ])
        .timeout(LIMIT)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("photo.gif")
            && err.contains("a GIF image")
            && err.contains("PNG")
            && !err.contains("corrupt"),
        "{err}"
    );
}

/// Issue item 6: a long output name that the file system takes works, although the hidden
/// temporary's name would be longer than the limit.
#[test]
fn a_long_valid_output_name_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let out = dir.path().join(format!("{}.gif", "a".repeat(240)));
    let o = tnvs()
        .args([
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&out),
            "--angles",
            "0",
        ])
        .timeout(LIMIT)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.exists());
    assert_eq!(
        listing(dir.path()).len(),
        4,
        "no temporary left: {:?}",
        listing(dir.path())
    );
}
