//! The clip encoders (`tnvs::encode`) from the outside: each output kind is written and read
//! back; each bad case (unknown extension, missing folder, existing frames, ffmpeg missing,
//! failing or killed mid-stream, a reader closing the stream early) ends in a message naming
//! the file and what was expected, with nothing written and nothing clobbered. Tests that need
//! a real ffmpeg print a skip note when it is not on PATH; the pure-Rust paths always run, and
//! ffmpeg's failure modes are also exercised with small fake `ffmpeg` scripts.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use tnvs::encode::{
    is_stdout_closed, open_sink_with, open_stream_sink, ClipFrame, Encoders, Format, FrameSink,
    OutputSpec,
};

/// Linear RGB frames: frame `k` is a solid colour from `COLOURS`, with a 2-pixel white bar at
/// column `k` so frames differ in content too.
const COLOURS: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 0.2158, 0.0], [0.0, 0.0, 1.0]]; // 0.2158 → sRGB 128

fn frame_rgb(k: usize, w: usize, h: usize) -> Vec<f32> {
    let mut v = Vec::with_capacity(w * h * 3);
    for _y in 0..h {
        for x in 0..w {
            let c = if x == k % w {
                [1.0, 1.0, 1.0]
            } else {
                COLOURS[k % 3]
            };
            v.extend_from_slice(&c);
        }
    }
    v
}

/// Deterministic noise frames (hard to compress: streams bigger than a pipe buffer).
fn noise_rgb(k: usize, w: usize, h: usize) -> Vec<f32> {
    let mut s = 0x9e37_79b9_u32.wrapping_add(k as u32 * 7919);
    (0..w * h * 3)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s >> 8) as f32 / (1u32 << 24) as f32
        })
        .collect()
}

fn have(tool: &str) -> bool {
    Command::new(tool)
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn real_ffmpeg() -> Option<Encoders> {
    let e = Encoders::detect(true);
    if e.ffmpeg.is_none() {
        eprintln!("skipped: ffmpeg is not on PATH");
    }
    e.ffmpeg.is_some().then_some(e)
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn write_clip(
    spec: &OutputSpec,
    enc: &Encoders,
    w: usize,
    h: usize,
    n: usize,
) -> anyhow::Result<()> {
    let mut sink = open_sink_with(spec, w, h, 10.0, enc)?;
    for k in 0..n {
        sink.push(&ClipFrame::new(w, h, &frame_rgb(k, w, h)))?;
    }
    sink.finish()
}

/// Decodes a GIF: (width, height, frames as RGB, delays in centiseconds).
fn decode_gif(path: &Path) -> (usize, usize, Vec<Vec<u8>>, Vec<u16>) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (d.width() as usize, d.height() as usize);
    let (mut frames, mut delays) = (Vec::new(), Vec::new());
    while let Some(f) = d.read_next_frame().unwrap() {
        assert_eq!(
            (f.width as usize, f.height as usize),
            (w, h),
            "every frame covers the canvas"
        );
        frames.push(
            f.buffer
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect(),
        );
        delays.push(f.delay);
    }
    (w, h, frames, delays)
}

fn check_gif(path: &Path, w: usize, h: usize, n: usize, tolerance: i32) {
    let (gw, gh, frames, delays) = decode_gif(path);
    assert_eq!((gw, gh), (w, h));
    assert_eq!(frames.len(), n);
    assert!(
        delays.iter().all(|&d| d == 10),
        "10 fps is 10 cs a frame: {delays:?}"
    );
    let expect = [[255, 0, 0], [0, 128, 0], [0, 0, 255]];
    for (k, f) in frames.iter().enumerate() {
        // A pixel away from the white bar.
        let x = (k + w / 2) % w;
        let p = &f[3 * (h / 2 * w + x)..][..3];
        for c in 0..3 {
            assert!(
                (p[c] as i32 - expect[k % 3][c]).abs() <= tolerance,
                "frame {k}: pixel {p:?}, expected {:?}",
                expect[k % 3]
            );
        }
        let bar = &f[3 * (h / 2 * w + k % w)..][..3];
        assert!(
            bar.iter().all(|&v| v >= 255 - tolerance as u8),
            "frame {k}: white bar is {bar:?}"
        );
    }
}

#[test]
fn pure_rust_gif_decodes_to_the_frames() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("clip.gif");
    let spec = OutputSpec::parse(out.to_str().unwrap(), None).unwrap();
    write_clip(&spec, &Encoders::without_ffmpeg(), 17, 9, 5).unwrap();
    check_gif(&out, 17, 9, 5, 0);
    assert_eq!(names(dir.path()), ["clip.gif"], "no temporary file is left");
}

#[test]
fn pure_rust_gif_with_many_colours_is_close() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("noise.gif");
    let (w, h) = (40, 30);
    let mut sink = open_sink_with(
        &OutputSpec::Gif(out.clone()),
        w,
        h,
        10.0,
        &Encoders::without_ffmpeg(),
    )
    .unwrap();
    // A smooth gradient: every 8-bit value of red, so more than 256 colours over the clip.
    let frames: Vec<Vec<f32>> = (0..3)
        .map(|k| {
            (0..w * h)
                .flat_map(|i| {
                    [
                        (i % w) as f32 / w as f32,
                        (i / w) as f32 / h as f32,
                        k as f32 / 3.0,
                    ]
                })
                .collect()
        })
        .collect();
    for f in &frames {
        sink.push(&ClipFrame::new(w, h, f)).unwrap();
    }
    sink.finish().unwrap();
    let (_, _, got, _) = decode_gif(&out);
    assert_eq!(got.len(), 3);
    // Dithered: single pixels may be off by a palette step, local means must hold (3600
    // colours in 256 entries: about a 9×9 grid per blue level, so steps of ~30 levels).
    let (mut sum, mut count, mut worst_block) = (0.0, 0.0, 0.0f64);
    for (f, g) in frames.iter().zip(&got) {
        let want = ClipFrame::new(w, h, f).srgb8();
        sum += want
            .iter()
            .zip(g)
            .map(|(&a, &b)| (a as f64 - b as f64).abs())
            .sum::<f64>();
        count += want.len() as f64;
        for by in (0..h).step_by(5) {
            for bx in (0..w).step_by(5) {
                for c in 0..3 {
                    let at = |v: &[u8]| {
                        (by..by + 5)
                            .flat_map(|y| (bx..bx + 5).map(move |x| (y, x)))
                            .map(|(y, x)| v[3 * (y * w + x) + c] as f64)
                            .sum::<f64>()
                            / 25.0
                    };
                    worst_block = worst_block.max((at(&want) - at(g)).abs());
                }
            }
        }
    }
    let mean = sum / count;
    assert!(
        mean <= 6.0 && worst_block <= 12.0,
        "mean error {mean}, worst 5×5 block mean error {worst_block}"
    );
}

#[test]
fn ffmpeg_gif_decodes_to_the_frames() {
    let Some(enc) = real_ffmpeg() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("clip.gif");
    write_clip(&OutputSpec::Gif(out.clone()), &enc, 17, 9, 5).unwrap();
    check_gif(&out, 17, 9, 5, 2);
    assert_eq!(
        names(dir.path()),
        ["clip.gif"],
        "no temporary file (spool, palette) is left"
    );
}

#[test]
fn png_sequence_has_numbered_srgb_frames() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_%03d.png");
    let spec = OutputSpec::parse(pattern.to_str().unwrap(), None).unwrap();
    write_clip(&spec, &Encoders::without_ffmpeg(), 6, 4, 3).unwrap();
    assert_eq!(names(dir.path()), ["f_000.png", "f_001.png", "f_002.png"]);
    let img = image::open(dir.path().join("f_001.png")).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (6, 4));
    assert_eq!(img.get_pixel(3, 2).0, [0, 128, 0]);
    assert_eq!(img.get_pixel(1, 2).0, [255, 255, 255]);
}

#[test]
fn exr_sequence_is_linear() {
    let dir = tempfile::tempdir().unwrap();
    let spec = OutputSpec::parse(dir.path().join("%d.exr").to_str().unwrap(), None).unwrap();
    let (w, h) = (5, 3);
    let mut sink = open_sink_with(&spec, w, h, 10.0, &Encoders::without_ffmpeg()).unwrap();
    let rgb = noise_rgb(0, w, h)
        .iter()
        .map(|v| v * 4.0)
        .collect::<Vec<_>>(); // above 1: not clamped
    let err = vec![0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1];
    sink.push(&ClipFrame {
        width: w,
        height: h,
        rgb: &rgb,
        err: Some(&err),
    })
    .unwrap();
    sink.push(&ClipFrame::new(w, h, &rgb)).unwrap();
    sink.finish().unwrap();
    assert_eq!(names(dir.path()), ["0.exr", "1.exr"]);
    let p = tnvs::exrio::read(&dir.path().join("0.exr")).unwrap();
    assert_eq!((p.width, p.height), (w, h));
    let r = p.get("R").unwrap();
    assert!(r.iter().zip(rgb.iter().step_by(3)).all(|(a, b)| a == b));
    assert_eq!(p.get("err.Y").unwrap()[14], 1.0);
    assert!(tnvs::exrio::read(&dir.path().join("1.exr"))
        .unwrap()
        .get("err.Y")
        .is_none());
}

#[test]
fn existing_sequence_frames_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("007.png"), b"mine").unwrap();
    let spec = OutputSpec::parse(dir.path().join("%03d.png").to_str().unwrap(), None).unwrap();
    let e = open_sink_with(&spec, 4, 4, 10.0, &Encoders::without_ffmpeg())
        .err()
        .expect("refused");
    let msg = format!("{e:#}");
    assert!(
        msg.contains("007.png") && msg.contains("already exists"),
        "{msg}"
    );
    assert_eq!(names(dir.path()), ["007.png"]);
    assert_eq!(std::fs::read(dir.path().join("007.png")).unwrap(), b"mine");
}

#[test]
fn an_unfinished_sink_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    for spec in [
        OutputSpec::Gif(dir.path().join("a.gif")),
        OutputSpec::parse(dir.path().join("%02d.png").to_str().unwrap(), None).unwrap(),
    ] {
        let mut sink = open_sink_with(&spec, 8, 8, 10.0, &Encoders::without_ffmpeg()).unwrap();
        sink.push(&ClipFrame::new(8, 8, &frame_rgb(0, 8, 8)))
            .unwrap();
        sink.push(&ClipFrame::new(8, 8, &frame_rgb(1, 8, 8)))
            .unwrap();
        drop(sink);
    }
    assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
}

#[test]
fn a_frame_of_the_wrong_size_is_an_error_naming_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a.gif");
    let mut sink = open_sink_with(
        &OutputSpec::Gif(out),
        8,
        8,
        10.0,
        &Encoders::without_ffmpeg(),
    )
    .unwrap();
    let e = sink
        .push(&ClipFrame::new(4, 4, &frame_rgb(0, 4, 4)))
        .unwrap_err();
    let msg = format!("{e:#}");
    assert!(
        msg.contains("a.gif") && msg.contains("4×4") && msg.contains("8×8"),
        "{msg}"
    );
}

#[test]
fn a_successful_clip_replaces_the_file_atomically() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("clip.gif");
    std::fs::write(&out, b"old").unwrap();
    write_clip(
        &OutputSpec::Gif(out.clone()),
        &Encoders::without_ffmpeg(),
        4,
        4,
        2,
    )
    .unwrap();
    assert_eq!(&std::fs::read(&out).unwrap()[..6], b"GIF89a");
    assert_eq!(names(dir.path()), ["clip.gif"]);
}

#[test]
fn unknown_extensions_are_named_with_what_is_accepted() {
    for out in ["movie.avi", "noext"] {
        let msg = format!("{:#}", OutputSpec::parse(out, None).unwrap_err());
        assert!(
            msg.contains(out)
                && msg.contains(".gif")
                && msg.contains(".mp4")
                && msg.contains("%03d.png")
                && msg.contains("- for standard output, with an output format (gif, mp4 or png)")
                // The library names values, not the CLI's flags (`tnvs` adds those).
                && !msg.contains("--"),
            "{msg}"
        );
    }
    // A single .png/.exr file holds one view; the job refuses it for a clip of several.
    let still = OutputSpec::parse("still.png", None).unwrap();
    assert!(still.check_frames(1).is_ok());
    let msg = format!("{:#}", still.check_frames(19).unwrap_err());
    assert!(
        msg.contains("still.png")
            && msg.contains("19")
            && msg.contains("still_%03d.png")
            && !msg.contains("--"),
        "{msg}"
    );
    let msg = format!("{:#}", OutputSpec::parse("-", None).unwrap_err());
    assert!(
        msg.contains("standard output needs an output format (gif, mp4 or png)")
            && !msg.contains("--"),
        "{msg}"
    );
    let msg = format!("{:#}", OutputSpec::parse("-", Some("webm")).unwrap_err());
    assert!(
        msg.contains("output format: expected gif, mp4 or png, got \"webm\"")
            && !msg.contains("--"),
        "{msg}"
    );
    let msg = format!("{:#}", OutputSpec::parse("a.gif", Some("mp4")).unwrap_err());
    assert!(
        msg.contains("output format mp4: does not match the output a.gif") && !msg.contains("--"),
        "{msg}"
    );
    assert_eq!(
        OutputSpec::parse("-", Some("PNG")).unwrap(),
        OutputSpec::Stdout(Format::Png)
    );
    assert_eq!(
        OutputSpec::parse("a.GIF", Some("gif")).unwrap(),
        OutputSpec::Gif(PathBuf::from("a.GIF"))
    );
}

#[test]
fn a_missing_output_folder_is_named() {
    for out in [
        "/nonexistent-tnvs/clip.gif",
        "/nonexistent-tnvs/clip.mp4",
        "/nonexistent-tnvs/%03d.exr",
    ] {
        let msg = format!("{:#}", OutputSpec::parse(out, None).unwrap_err());
        assert!(
            msg.contains("/nonexistent-tnvs") && msg.contains("does not exist"),
            "{msg}"
        );
    }
    // Also when the folder disappears between parsing and opening.
    let dir = tempfile::tempdir().unwrap();
    let e = OutputSpec::parse(dir.path().join("sub/a.gif").to_str().unwrap(), None)
        .expect_err("missing");
    assert!(format!("{e:#}").contains("sub"));
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let spec = OutputSpec::parse(dir.path().join("sub/a.gif").to_str().unwrap(), None).unwrap();
    std::fs::remove_dir(dir.path().join("sub")).unwrap();
    let msg = format!(
        "{:#}",
        open_sink_with(&spec, 4, 4, 10.0, &Encoders::without_ffmpeg())
            .err()
            .expect("missing")
    );
    assert!(
        msg.contains("sub") && msg.contains("does not exist"),
        "{msg}"
    );
}

#[test]
fn mp4_without_ffmpeg_says_how_to_install_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("clip.mp4");
    let msg = format!(
        "{:#}",
        open_sink_with(
            &OutputSpec::Mp4(out),
            4,
            4,
            10.0,
            &Encoders::without_ffmpeg()
        )
        .err()
        .expect("no ffmpeg")
    );
    assert!(
        msg.contains("clip.mp4")
            && msg.contains("ffmpeg")
            && msg.contains("apt-get install ffmpeg"),
        "{msg}"
    );
    assert!(names(dir.path()).is_empty());
}

/// (frame count, width, height) of an MP4's video stream, by ffprobe.
fn probe(path: &Path) -> Option<(usize, usize, usize)> {
    if !have("ffprobe") {
        eprintln!("skipped the ffprobe checks: ffprobe is not on PATH");
        return None;
    }
    let out = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=nb_read_frames,width,height",
            "-of",
            "csv=p=0",
        ])
        .arg(path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let v: Vec<usize> = text.trim().split(',').map(|s| s.parse().unwrap()).collect();
    // csv order follows the stream's field order: width, height, nb_read_frames.
    Some((v[2], v[0], v[1]))
}

#[test]
fn mp4_pads_an_odd_size_to_even() {
    let Some(enc) = real_ffmpeg() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("clip.mp4");
    write_clip(
        &OutputSpec::parse(out.to_str().unwrap(), None).unwrap(),
        &enc,
        33,
        17,
        7,
    )
    .unwrap();
    assert!(std::fs::metadata(&out).unwrap().len() > 0);
    assert_eq!(names(dir.path()), ["clip.mp4"]);
    if let Some(p) = probe(&out) {
        assert_eq!(p, (7, 34, 18));
    }
}

/// Writes an executable fake `ffmpeg` that answers `-encoders` and otherwise runs `body`.
fn fake_ffmpeg(dir: &Path, body: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let path = dir.join("fake-ffmpeg");
    let script = format!("#!/bin/sh\ncase \"$*\" in *-encoders*) echo ' V....D libx264  libx264 H.264'; exit 0;; esac\n{body}\n");
    std::fs::write(&path, script).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    path
}

/// Opens a sink, retrying while the just-written script is busy (another test thread's fork
/// may briefly hold it open: ETXTBSY).
fn open_retrying(
    spec: &OutputSpec,
    w: usize,
    h: usize,
    enc: &Encoders,
) -> anyhow::Result<Box<dyn FrameSink>> {
    for _ in 0..20 {
        match open_sink_with(spec, w, h, 10.0, enc) {
            Err(e) if format!("{e:#}").contains("Text file busy") => {
                std::thread::sleep(std::time::Duration::from_millis(50))
            }
            r => return r,
        }
    }
    open_sink_with(spec, w, h, 10.0, enc)
}

/// Pushes frames until one fails (or `limit` frames went in) and returns that error.
fn push_until_error(
    sink: &mut Box<dyn FrameSink>,
    w: usize,
    h: usize,
    limit: usize,
) -> Option<anyhow::Error> {
    for k in 0..limit {
        if let Err(e) = sink.push(&ClipFrame::new(w, h, &noise_rgb(k, w, h))) {
            return Some(e);
        }
    }
    None
}

#[cfg(unix)]
#[test]
fn a_killed_ffmpeg_is_an_error_and_clobbers_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let tools = tempfile::tempdir().unwrap();
    let ff = fake_ffmpeg(
        tools.path(),
        "head -c 20000 >/dev/null\necho 'fake ffmpeg: about to be killed' >&2\nkill -9 $$",
    );
    let enc = Encoders {
        ffmpeg: Some(ff),
        prefer_ffmpeg: true,
        declined: false,
    };
    for name in ["clip.mp4", "clip.gif"] {
        let out = dir.path().join(name);
        std::fs::write(&out, b"old").unwrap();
        let mut sink = open_retrying(
            &OutputSpec::parse(out.to_str().unwrap(), None).unwrap(),
            64,
            64,
            &enc,
        )
        .unwrap();
        let e = push_until_error(&mut sink, 64, 64, 200).expect("pushing into a dead ffmpeg fails");
        let msg = format!("{e:#}");
        assert!(
            msg.contains(name)
                && msg.contains("killed by signal 9")
                && msg.contains("about to be killed"),
            "{msg}"
        );
        drop(sink);
        assert_eq!(std::fs::read(&out).unwrap(), b"old", "{name} is kept");
    }
    assert_eq!(
        names(dir.path()),
        ["clip.gif", "clip.mp4"],
        "no temporary file is left"
    );
}

#[cfg(unix)]
#[test]
fn ffmpeg_error_text_surfaces() {
    let dir = tempfile::tempdir().unwrap();
    let tools = tempfile::tempdir().unwrap();
    let ff = fake_ffmpeg(
        tools.path(),
        "cat >/dev/null\necho \"[error] Unknown encoder 'libx264'\" >&2\nexit 1",
    );
    let enc = Encoders {
        ffmpeg: Some(ff),
        prefer_ffmpeg: true,
        declined: false,
    };
    let out = dir.path().join("clip.mp4");
    let mut sink = open_retrying(&OutputSpec::Mp4(out.clone()), 8, 8, &enc).unwrap();
    assert!(push_until_error(&mut sink, 8, 8, 3).is_none());
    let msg = format!("{:#}", sink.finish().unwrap_err());
    assert!(
        msg.contains("clip.mp4")
            && msg.contains("exited with status 1")
            && msg.contains("Unknown encoder 'libx264'"),
        "{msg}"
    );
    assert!(names(dir.path()).is_empty());
}

#[cfg(unix)]
#[test]
fn a_real_ffmpeg_killed_mid_stream_leaves_nothing() {
    let Some(real) = real_ffmpeg() else { return };
    let dir = tempfile::tempdir().unwrap();
    let tools = tempfile::tempdir().unwrap();
    // The wrapper becomes ffmpeg (exec) and a background shell kills it shortly after it starts.
    let real = real.ffmpeg.unwrap();
    let body = format!(
        "(sleep 0.5; kill -9 $$) </dev/null >/dev/null 2>&1 &\nexec '{}' \"$@\"",
        real.display()
    );
    let enc = Encoders {
        ffmpeg: Some(fake_ffmpeg(tools.path(), &body)),
        prefer_ffmpeg: true,
        declined: false,
    };
    let out = dir.path().join("clip.mp4");
    let mut sink = open_retrying(&OutputSpec::Mp4(out.clone()), 256, 256, &enc).unwrap();
    let start = std::time::Instant::now();
    let e = loop {
        if let Some(e) = push_until_error(&mut sink, 256, 256, 10) {
            break e;
        }
        assert!(start.elapsed().as_secs() < 20, "ffmpeg was not killed");
    };
    let msg = format!("{e:#}");
    assert!(
        msg.contains("clip.mp4") && msg.contains("killed by signal 9"),
        "{msg}"
    );
    drop(sink);
    assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
}

/// A stream whose reader takes 100 bytes and leaves: `tnvs … -o - | head -c 100`.
fn head_100() -> (std::process::Child, Box<dyn Write + Send>) {
    let mut child = Command::new("head")
        .args(["-c", "100"])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let stdin = child.stdin.take().unwrap();
    (child, Box::new(stdin))
}

fn closes_early(format: Format, enc: &Encoders) {
    let (mut head, w) = head_100();
    let (fw, fh) = (256, 256);
    let mut sink = open_stream_sink(format, w, fw, fh, 10.0, enc).unwrap();
    let e = match push_until_error(&mut sink, fw, fh, 12) {
        Some(e) => e,
        None => sink.finish().expect_err("the reader left after 100 bytes"),
    };
    assert!(is_stdout_closed(&e), "{format:?}: {e:#}");
    head.wait().unwrap();
}

#[test]
fn a_stream_closed_early_is_stdout_closed() {
    closes_early(Format::Png, &Encoders::without_ffmpeg());
    closes_early(Format::Gif, &Encoders::without_ffmpeg());
    if let Some(enc) = real_ffmpeg() {
        closes_early(Format::Gif, &enc);
        closes_early(Format::Mp4, &enc);
    }
}

#[test]
fn streams_carry_the_clip() {
    let path = std::env::temp_dir().join(format!("tnvs-stream-test-{}.gif", std::process::id()));
    let file = std::fs::File::create(&path).unwrap();
    let mut sink = open_stream_sink(
        Format::Gif,
        Box::new(file),
        17,
        9,
        10.0,
        &Encoders::without_ffmpeg(),
    )
    .unwrap();
    for k in 0..4 {
        sink.push(&ClipFrame::new(17, 9, &frame_rgb(k, 17, 9)))
            .unwrap();
    }
    sink.finish().unwrap();
    check_gif(&path, 17, 9, 4, 0);
    std::fs::remove_file(&path).unwrap();

    // PNG frames back to back.
    let mut buf = Vec::new();
    {
        struct Shared(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
        impl Write for Shared {
            fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
                self.0.lock().unwrap().extend_from_slice(b);
                Ok(b.len())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let shared = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let mut sink = open_stream_sink(
            Format::Png,
            Box::new(Shared(shared.clone())),
            6,
            4,
            10.0,
            &Encoders::without_ffmpeg(),
        )
        .unwrap();
        for k in 0..3 {
            sink.push(&ClipFrame::new(6, 4, &frame_rgb(k, 6, 4)))
                .unwrap();
        }
        sink.finish().unwrap();
        buf.extend_from_slice(&shared.lock().unwrap());
    }
    let signature = b"\x89PNG\r\n\x1a\n";
    assert_eq!(buf.windows(8).filter(|w| w == signature).count(), 3);
    let first = image::load_from_memory_with_format(&buf, image::ImageFormat::Png)
        .unwrap()
        .to_rgb8();
    assert_eq!(first.get_pixel(3, 1).0, [255, 0, 0]);
}

#[test]
fn ffmpeg_is_looked_for_only_where_the_output_can_run_it() {
    let gif = OutputSpec::parse("clip.gif", None).unwrap();
    let png = OutputSpec::parse("%03d.png", None).unwrap();
    let stream = OutputSpec::parse("-", Some("png")).unwrap();
    for spec in [&gif, &png, &stream] {
        assert!(
            Encoders::for_output(spec, false).ffmpeg.is_none(),
            "{spec:?}"
        );
    }
    assert!(Encoders::for_output(&png, true).ffmpeg.is_none());
    // Where ffmpeg is installed, the outputs that run it find it.
    if real_ffmpeg().is_some() {
        let mp4 = OutputSpec::parse("clip.mp4", None).unwrap();
        assert!(Encoders::for_output(&mp4, false).ffmpeg.is_some());
        assert!(Encoders::for_output(&gif, true).ffmpeg.is_some());
    }
}
