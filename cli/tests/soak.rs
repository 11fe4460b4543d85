//! A seeded random soak of the `tnvs` command line (issue "Reliability"): random valid and
//! invalid combinations of inputs, flags, outputs and injected faults, each run with a time
//! limit. A hang, a panic, an exit status other than 0/1/2, a temporary left behind or an
//! earlier output changed by a failed run is a failure that prints its reproduction (the
//! command line and environment).
//!
//! CI runs `TNVS_SOAK_CASES` cases (default 48) from `TNVS_SOAK_SEED` (default 1); the long
//! run is `benches/soak.sh` (2 000 cases). Since issue "Reliability, second round" the cases
//! also draw a full disk at the last write (`write@finish`), a full standard error, an input
//! named as the output (which must be refused and left as it was), a photo whose header
//! declares 16000×16000 pixels and a truncated JPEG.

mod common;

use common::{png_declaring, s, scene};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use tnvs::synth::rng::Rng;

const LIMIT: Duration = Duration::from_secs(30);

fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The inputs every case may pick from, made once per worker folder.
struct Inputs {
    photo: PathBuf,
    /// The photo's bytes, which no case may change (one names it as its output).
    photo_bytes: Vec<u8>,
    mask: PathBuf,
    alpha: PathBuf,
    bad: Vec<PathBuf>,
    env: PathBuf,
    dark_env: PathBuf,
}

fn inputs(dir: &Path) -> Inputs {
    let (photo, mask, alpha) = scene(dir);
    let text = dir.join("notes.png");
    std::fs::write(&text, "not an image").unwrap();
    let bytes = std::fs::read(&photo).unwrap();
    let truncated = dir.join("truncated.png");
    std::fs::write(&truncated, &bytes[..bytes.len() / 3]).unwrap();
    let small = dir.join("small.png");
    image::GrayImage::new(9, 7).save(&small).unwrap();
    let empty = dir.join("empty.png");
    image::GrayImage::new(64, 48).save(&empty).unwrap();
    let huge = dir.join("huge.png");
    png_declaring(&huge, 16000, 16000);
    let jpeg = dir.join("cut.jpg");
    image::open(&photo).unwrap().to_rgb8().save(&jpeg).unwrap();
    let jb = std::fs::read(&jpeg).unwrap();
    std::fs::write(&jpeg, &jb[..jb.len() / 3]).unwrap();
    let px: Vec<f32> = (0..64 * 32).map(|k| 0.2 + (k % 64) as f32 / 64.0).collect();
    let env = dir.join("sky.exr");
    tnvs::exrio::write(&env, 64, 32, &[("R", &px), ("G", &px), ("B", &px)]).unwrap();
    let zero = vec![0f32; 64 * 32];
    let dark_env = dir.join("black.exr");
    tnvs::exrio::write(
        &dark_env,
        64,
        32,
        &[("R", &zero), ("G", &zero), ("B", &zero)],
    )
    .unwrap();
    let photo_bytes = std::fs::read(&photo).unwrap();
    Inputs {
        photo,
        photo_bytes,
        mask,
        alpha,
        bad: vec![
            text,
            truncated,
            small,
            empty,
            dir.join("missing.png"),
            huge,
            jpeg,
        ],
        env,
        dark_env,
    }
}

fn pick<'a, T>(rng: &mut Rng, items: &'a [T]) -> &'a T {
    &items[rng.below(items.len())]
}

/// One random case: its arguments, environment, and where it writes.
struct Case {
    args: Vec<String>,
    fault: Option<String>,
    stdin: Option<PathBuf>,
    /// The output file or pattern, `None` for standard output.
    target: Option<PathBuf>,
    /// Standard error is `/dev/full`: the messages are lost, never the work or the status.
    stderr_full: bool,
}

fn make_case(rng: &mut Rng, inp: &Inputs, work: &Path) -> Case {
    let mut args: Vec<String> = Vec::new();
    let mut stdin = None;
    // The photo and mask: mostly good, sometimes broken or from standard input.
    match rng.below(10) {
        0 => args.push(s(pick(rng, &inp.bad).as_path()).into()),
        1 => {
            args.push("-".into());
            stdin = Some(inp.alpha.clone());
        }
        2 => args.push(s(&inp.alpha).into()),
        _ => args.push(s(&inp.photo).into()),
    }
    match rng.below(8) {
        0 => args.extend(["--mask".into(), s(pick(rng, &inp.bad).as_path()).into()]),
        1 => {
            args.extend(["--mask".into(), "-".into()]);
            stdin = stdin.or(Some(inp.mask.clone()));
        }
        2 => {}
        _ => args.extend(["--mask".into(), s(&inp.mask).into()]),
    }
    match rng.below(6) {
        0 => args.extend(["--env".into(), s(&inp.env).into()]),
        1 => {
            let env = if rng.below(2) == 0 {
                &inp.dark_env
            } else {
                &inp.bad[0]
            };
            args.extend(["--env".into(), s(env).into()]);
        }
        2 => args.extend([
            "--env".into(),
            s(&inp.env).into(),
            "--env".into(),
            s(&inp.env).into(),
            "--angles".into(),
            "2".into(),
        ]),
        _ => {}
    }
    // The output.
    let target = match rng.below(9) {
        0 => {
            args.extend([
                "-o".into(),
                "-".into(),
                "--format".into(),
                pick(rng, &["png", "gif", "mp4", "bmp"]).to_string(),
            ]);
            None
        }
        1 => Some(work.join("%03d.png")),
        2 => Some(work.join("%03d.exr")),
        3 => Some(work.join(pick(rng, &["out.bmp", "no/such/dir/out.gif", "out"]))),
        4 => Some(work.to_path_buf()),
        // The input photo as the output, where it is the input: refused, the photo kept.
        8 if args[0] == s(&inp.photo) && rng.below(2) == 0 => Some(inp.photo.clone()),
        5 => Some(work.join("out.mp4")),
        _ => Some(work.join("out.gif")),
    };
    if let Some(t) = &target {
        args.extend(["-o".into(), s(t).into()]);
    }
    // Flags, valid and not.
    let angles = [
        "-9:9:1",
        "-3:3:1",
        "0",
        "-2:2:0.5",
        "5:-5:1",
        "0:1:0",
        "x",
        "-90:90:1",
        "-1:1:0.002",
    ];
    if rng.below(3) > 0 {
        args.push(format!("--angles={}", pick(rng, &angles)));
    }
    let flags: [&[&str]; 14] = [
        &["--ior", "1.3,1.5"],
        &["--ior", "0.5"],
        &["--ior", "1.2:1.8:0.2"],
        &["--exposure", "2"],
        &["--exposure", "1e30"],
        &["--exposure", "-1"],
        &["--size", "40x30"],
        &["--size", "0x5"],
        &["--fps", "0"],
        &["--pingpong"],
        &["--tir", "drop"],
        &["--bounces", "all"],
        &["--threads", "1"],
        &["--no-ffmpeg"],
    ];
    for _ in 0..rng.below(4) {
        args.extend(pick(rng, &flags).iter().map(|a| a.to_string()));
    }
    if !args.iter().any(|a| a == "--size") && rng.below(4) > 0 {
        args.extend(["--size".into(), "48x36".into()]);
    }
    args.push("--quiet".into());
    let stages = ["decode", "s1", "s2", "render", "encode", "write"];
    let fault = (rng.below(3) == 0).then(|| {
        let (stage, frame) = (pick(rng, &stages), rng.below(20));
        if rng.below(4) == 0 {
            return "write@finish".to_string(); // a full disk at the trailer
        }
        // decode and s1 run once: a later frame is refused as a mistake (src/fault.rs).
        format!(
            "{stage}@{}",
            if matches!(*stage, "decode" | "s1") {
                0
            } else {
                frame
            }
        )
    });
    let stderr_full = rng.below(12) == 0;
    Case {
        args,
        fault,
        stdin,
        target,
        stderr_full,
    }
}

/// The exit status of one run of `case`, or what is wrong with it.
fn check(case: &Case, inp: &Inputs, work: &Path) -> Result<i32, String> {
    // An earlier result where the case writes, which a failed run must leave as it was.
    let old = work.join("out.gif");
    std::fs::write(&old, b"an earlier clip").unwrap();
    let mut cmd = Command::new(assert_cmd::cargo::cargo_bin("tnvs"));
    cmd.args(&case.args)
        .env("TMPDIR", work)
        .stdout(Stdio::null());
    if case.stderr_full {
        cmd.stderr(Stdio::from(
            std::fs::OpenOptions::new()
                .write(true)
                .open("/dev/full")
                .unwrap(),
        ));
    } else {
        cmd.stderr(Stdio::piped());
    }
    cmd.env_remove(tnvs::fault::VAR);
    if let Some(f) = &case.fault {
        cmd.env(tnvs::fault::VAR, f);
    }
    cmd.stdin(match &case.stdin {
        Some(p) => Stdio::from(std::fs::File::open(p).unwrap()),
        None => Stdio::null(),
    });
    let mut child = cmd.spawn().unwrap();
    let t = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if t.elapsed() > LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("did not end within {LIMIT:?} (hang)"));
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut err = String::new();
    if let Some(e) = child.stderr.as_mut() {
        std::io::Read::read_to_string(e, &mut err).unwrap();
    }
    let code = status.code();
    if err.contains("panicked") || !matches!(code, Some(0..=2)) {
        return Err(format!("exit status {code:?} (panic or crash): {err}"));
    }
    if code != Some(0) && !case.stderr_full && !err.contains("error") {
        return Err(format!(
            "failed (status {code:?}) without saying why: {err:?}"
        ));
    }
    let litter: Vec<String> = std::fs::read_dir(work)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tnvs-") || n.starts_with("tnvs-"))
        .collect();
    if !litter.is_empty() {
        return Err(format!("left temporaries: {litter:?}"));
    }
    if std::fs::read(&inp.photo).ok().as_deref() != Some(&inp.photo_bytes[..]) {
        std::fs::write(&inp.photo, &inp.photo_bytes).unwrap();
        return Err("changed the input photo".to_string());
    }
    let wrote_gif = code == Some(0) && case.target.as_deref() == Some(old.as_path());
    if !wrote_gif && std::fs::read(&old).unwrap() != b"an earlier clip" {
        return Err("changed an earlier output it did not write".to_string());
    }
    Ok(code.unwrap_or(-1))
}

/// Empties `work` for the next case.
fn clear(work: &Path) {
    for e in std::fs::read_dir(work).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            std::fs::remove_dir_all(&p).unwrap();
        } else {
            std::fs::remove_file(&p).unwrap();
        }
    }
}

#[test]
fn random_command_lines_never_hang_panic_litter_or_clobber() {
    let cases = env_number("TNVS_SOAK_CASES", 48) as usize;
    let seed = env_number("TNVS_SOAK_SEED", 1);
    let workers = std::thread::available_parallelism()
        .map_or(2, |n| n.get())
        .clamp(1, 4);
    let t = Instant::now();
    let results: Vec<(Vec<String>, usize)> = std::thread::scope(|sc| {
        let handles: Vec<_> = (0..workers)
            .map(|w| {
                sc.spawn(move || {
                    let dir = tempfile::tempdir().unwrap();
                    let inp = inputs(dir.path());
                    let work = dir.path().join("work");
                    std::fs::create_dir(&work).unwrap();
                    let (mut found, mut made) = (Vec::new(), 0usize);
                    for k in (w..cases).step_by(workers) {
                        // Each case has its own seed, so a failure reproduces alone.
                        let mut rng = Rng::new(seed.wrapping_mul(1_000_003).wrapping_add(k as u64));
                        let case = make_case(&mut rng, &inp, &work);
                        match check(&case, &inp, &work) {
                            Ok(code) => made += (code == 0) as usize,
                            Err(why) => found.push(format!(
                                "case {k} (seed {seed}): {why}\n  reproduce: {}tnvs {}{}{}",
                                case.fault.as_ref().map_or(String::new(), |f| format!(
                                    "{}={f} ",
                                    tnvs::fault::VAR
                                )),
                                case.args.join(" "),
                                case.stdin
                                    .as_ref()
                                    .map_or(String::new(), |p| format!(" < {}", p.display())),
                                if case.stderr_full { " 2>/dev/full" } else { "" }
                            )),
                        }
                        clear(&work);
                    }
                    (found, made)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let made: usize = results.iter().map(|r| r.1).sum();
    let problems: Vec<String> = results.into_iter().flat_map(|r| r.0).collect();
    eprintln!(
        "soak: {cases} cases from seed {seed} on {workers} workers in {:.1} s: {made} succeeded, {} refused or failed as expected, {} problem(s)",
        t.elapsed().as_secs_f64(),
        cases - made - problems.len(),
        problems.len()
    );
    assert!(
        problems.is_empty(),
        "{} of {cases} case(s) failed:\n{}",
        problems.len(),
        problems.join("\n")
    );
}
