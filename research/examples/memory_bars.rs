//! Peak memory of `tnvs` against inputs far larger than the output (issue 33 item 2,
//! "Memory out of proportion to the output"): makes the inputs, runs the binary on each and
//! prints its exit status, wall time and peak resident set (the kernel's `ru_maxrss` of the
//! child, what `/usr/bin/time -v` reports as "Maximum resident set size") beside the bar.
//!
//! ```text
//! cargo build --release --locked -p tnvs-cli
//! cargo run --release --locked -p tnvs-research --example memory_bars -- [DIR] [TNVS]
//! ```
//!
//! DIR (default `/tmp/tnvs-memory`) receives the inputs, about 70 MB, made once and reused:
//! 16000×8000 maps as Radiance `.hdr` (run-length-encoded scanlines), PNG and OpenEXR (ZIP,
//! half floats), a 16000×16000 photo PNG with its mask (almost uniform: under 1 MB each),
//! an 8000×6000 one (at the photo budget, `inputs::PHOTO_PIXEL_BUDGET`), and the fixture
//! bottle's normal maps for `tnvs shade`. TNVS defaults to the `tnvs` built beside this
//! example. Making the inputs takes about 3 GB (the EXR's planes); the runs are measured
//! one at a time. The figures are in `docs/reliability.md`.

use anyhow::{ensure, Context, Result};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const MAP: (usize, usize) = (16000, 8000);

fn main() -> Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    // Inputs are made by a child process: a child's peak RSS starts from its parent's (Linux
    // carries the high-water mark of the process image an exec replaces), so the measuring
    // process must stay small.
    let making = args.first().is_some_and(|a| a == "--make");
    if making {
        args.remove(0);
    }
    let dir = PathBuf::from(args.first().map_or("/tmp/tnvs-memory", String::as_str));
    let tnvs = match args.get(1) {
        Some(t) => PathBuf::from(t),
        None => std::env::current_exe()?
            .parent()
            .and_then(Path::parent)
            .context("no folder above the example")?
            .join("tnvs"),
    };
    ensure!(
        tnvs.is_file(),
        "{}: no tnvs binary there; build it first (cargo build --release -p tnvs-cli) or name it",
        tnvs.display()
    );
    std::fs::create_dir_all(&dir)?;
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let (photo, mask) = (
        root.join("tests/fixtures/bottle.png"),
        root.join("tests/fixtures/bottle_mask.png"),
    );
    let p = |name: &str| dir.join(name);
    const INPUTS: [&str; 8] = [
        "map.hdr",
        "map.png",
        "map.exr",
        "photo16k.png",
        "photo16k_mask.png",
        "photo48m.png",
        "photo48m_mask.png",
        "normals.exr",
    ];
    if !making {
        if INPUTS.iter().any(|n| !p(n).exists()) {
            let s = Command::new(std::env::current_exe()?)
                .arg("--make")
                .arg(&dir)
                .arg(&tnvs)
                .status()?;
            ensure!(s.success(), "making the inputs failed");
        }
        return run_cases(&tnvs, &dir, &photo, &mask);
    }

    make(&p("map.hdr"), write_hdr)?;
    make(&p("map.png"), write_png_map)?;
    make(&p("map.exr"), write_exr_map)?;
    make(&p("photo16k.png"), |path| {
        write_photo(path, 16000, 16000, false)
    })?;
    make(&p("photo16k_mask.png"), |path| {
        write_photo(path, 16000, 16000, true)
    })?;
    make(&p("photo48m.png"), |path| {
        write_photo(path, 8000, 6000, false)
    })?;
    make(&p("photo48m_mask.png"), |path| {
        write_photo(path, 8000, 6000, true)
    })?;
    make(&p("normals.exr"), |path| {
        let s = Command::new(&tnvs)
            .args(["normals", "-q"])
            .arg(&photo)
            .arg("--mask")
            .arg(&mask)
            .arg("-o")
            .arg(path)
            .status()?;
        ensure!(s.success(), "tnvs normals failed");
        Ok(())
    })
}

/// Runs and reports every case.
fn run_cases(tnvs: &Path, dir: &Path, photo: &Path, mask: &Path) -> Result<()> {
    let p = |name: &str| dir.join(name);
    let s = |x: &Path| x.display().to_string();
    let clip = |env: &str| {
        vec![
            s(photo),
            "--mask".into(),
            s(mask),
            "--env".into(),
            s(&p(env)),
            "-o".into(),
            s(&p("x.gif")),
        ]
    };
    let cases: Vec<(&str, Vec<String>, f64)> = vec![
        ("clip, 16000×8000 .hdr map", clip("map.hdr"), 300.0),
        ("clip, 16000×8000 PNG map", clip("map.png"), 300.0),
        ("clip, 16000×8000 EXR map", clip("map.exr"), 300.0),
        (
            "shade, 16000×8000 EXR map",
            vec![
                "shade".into(),
                s(&p("normals.exr")),
                "--env".into(),
                s(&p("map.exr")),
                "-o".into(),
                s(&p("x.png")),
            ],
            300.0,
        ),
        (
            "clip, 16000×16000 photo, 320x320",
            vec![
                s(&p("photo16k.png")),
                "--mask".into(),
                s(&p("photo16k_mask.png")),
                "--size".into(),
                "320x320".into(),
                "-o".into(),
                s(&p("y.gif")),
            ],
            1500.0,
        ),
        (
            "clip, 8000×6000 photo, 320x320",
            vec![
                s(&p("photo48m.png")),
                "--mask".into(),
                s(&p("photo48m_mask.png")),
                "--size".into(),
                "320x320".into(),
                "-o".into(),
                s(&p("z.gif")),
            ],
            1500.0,
        ),
    ];
    println!(
        "{:<36} {:>6} {:>8} {:>10} {:>8}",
        "case", "exit", "wall s", "peak MB", "bar MB"
    );
    for (name, argv, bar) in cases {
        let (code, wall, peak_kb, stderr) = measure(tnvs, &argv)?;
        let peak = peak_kb as f64 / 1024.0;
        println!(
            "{name:<36} {code:>6} {wall:>8.2} {peak:>10.0} {bar:>8.0} {}",
            if peak <= bar { "ok" } else { "OVER" }
        );
        if code != 0 {
            println!("    {}", stderr.lines().last().unwrap_or(""));
        }
    }
    println!(
        "command lines: {} ARGS (inputs in {})",
        tnvs.display(),
        dir.display()
    );
    Ok(())
}

/// Makes `path` with `write` unless it is already there.
fn make(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    if !path.exists() {
        let t = Instant::now();
        write(path).with_context(|| format!("making {}", path.display()))?;
        eprintln!(
            "made {} in {:.1} s",
            path.display(),
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// Runs `tnvs ARGS` and returns its exit code, wall seconds, peak RSS (KiB) and stderr.
fn measure(tnvs: &Path, argv: &[String]) -> Result<(i32, f64, i64, String)> {
    let err = tempfile::NamedTempFile::new()?;
    let t = Instant::now();
    let child = Command::new(tnvs)
        .args(argv)
        .stdout(std::process::Stdio::null())
        .stderr(err.reopen()?)
        .spawn()?;
    let (mut status, mut usage) = (0, unsafe { std::mem::zeroed::<libc::rusage>() });
    // SAFETY: waits for our own child by pid; `status` and `usage` are valid for writing.
    let r = unsafe { libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut usage) };
    ensure!(r == child.id() as libc::pid_t, "wait4 failed");
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        128 + libc::WTERMSIG(status)
    };
    Ok((
        code,
        t.elapsed().as_secs_f64(),
        usage.ru_maxrss,
        std::fs::read_to_string(err.path())?,
    ))
}

/// Sky-like radiance at texel (x, y) of the 16000×8000 map: a gradient, a sun, some bands.
fn radiance(x: usize, y: usize) -> [f32; 3] {
    let v = y as f32 / MAP.1 as f32;
    let band = ((x / 127 + y / 61) % 7) as f32 * 0.05;
    let sun = if (x as i64 - 9000).abs() < 40 && (y as i64 - 2000).abs() < 40 {
        200.0
    } else {
        0.0
    };
    [
        0.3 + 0.8 * (1.0 - v) + band + sun,
        0.4 + 0.7 * (1.0 - v) + sun,
        0.6 + 0.9 * (1.0 - v) - band + sun,
    ]
}

/// RGBE of a linear value triple (Greg Ward's encoding).
fn rgbe([r, g, b]: [f32; 3]) -> [u8; 4] {
    let m = r.max(g).max(b);
    if m < 1e-32 {
        return [0; 4];
    }
    let e = m.log2().floor() as i32 + 1;
    let s = 256.0 / 2f32.powi(e);
    [(r * s) as u8, (g * s) as u8, (b * s) as u8, (e + 128) as u8]
}

/// A 16000×8000 Radiance HDR map with new-style run-length-encoded scanlines.
fn write_hdr(path: &Path) -> Result<()> {
    use std::io::Write;
    let (w, h) = MAP;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    write!(f, "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n")?;
    let mut line = vec![[0u8; 4]; w];
    for y in 0..h {
        for (x, t) in line.iter_mut().enumerate() {
            *t = rgbe(radiance(x, y));
        }
        f.write_all(&[2, 2, (w >> 8) as u8, (w & 255) as u8])?;
        for c in 0..4 {
            let mut x = 0;
            while x < w {
                let v = line[x][c];
                let mut n = 1;
                while x + n < w && n < 127 && line[x + n][c] == v {
                    n += 1;
                }
                if n > 1 {
                    f.write_all(&[128 + n as u8, v])?;
                } else {
                    // A literal run of up to 128 values that do not repeat.
                    let mut m = 1;
                    while x + m < w
                        && m < 128
                        && !(x + m + 1 < w && line[x + m][c] == line[x + m + 1][c])
                    {
                        m += 1;
                    }
                    f.write_all(&[m as u8])?;
                    f.write_all(&line[x..x + m].iter().map(|t| t[c]).collect::<Vec<u8>>())?;
                    n = m;
                }
                x += n;
            }
        }
    }
    f.flush()?;
    Ok(())
}

/// The same map as an 8-bit sRGB PNG.
fn write_png_map(path: &Path) -> Result<()> {
    let (w, h) = MAP;
    let enc =
        |c: f32| (tnvs::colour::linear_to_srgb((c / 3.0).clamp(0.0, 1.0)) * 255.0).round() as u8;
    let img = image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
        image::Rgb(radiance(x as usize, y as usize).map(enc))
    });
    img.save(path)?;
    Ok(())
}

/// The same map as OpenEXR (ZIP, half floats), through the project's writer.
fn write_exr_map(path: &Path) -> Result<()> {
    let (w, h) = MAP;
    let planes: Vec<Vec<f32>> = (0..3)
        .map(|c| (0..w * h).map(|k| radiance(k % w, k / w)[c]).collect())
        .collect();
    tnvs::exrio::write_as(
        path,
        w,
        h,
        &[
            ("R", planes[0].as_slice()),
            ("G", planes[1].as_slice()),
            ("B", planes[2].as_slice()),
        ],
        exr::prelude::Compression::ZIP16,
        true,
    )
}

/// An almost uniform photo (or its mask): an ellipse of glass on a grey ground.
fn write_photo(path: &Path, w: u32, h: u32, mask: bool) -> Result<()> {
    let inside = |x: u32, y: u32| {
        let (dx, dy) = (
            (x as f64 + 0.5) / w as f64 - 0.5,
            (y as f64 + 0.5) / h as f64 - 0.5,
        );
        (dx / 0.25).powi(2) + (dy / 0.3).powi(2) <= 1.0
    };
    if mask {
        image::GrayImage::from_fn(w, h, |x, y| {
            image::Luma([if inside(x, y) { 255 } else { 0 }])
        })
        .save(path)?;
    } else {
        image::RgbImage::from_fn(w, h, |x, y| {
            image::Rgb(if inside(x, y) {
                [150, 170, 190]
            } else {
                [120, 130, 140]
            })
        })
        .save(path)?;
    }
    Ok(())
}
