//! Memory in proportion to the output (issue "Reliability, second round", item 2), from the
//! outside: 16000×8000 maps as Radiance `.hdr` and PNG, which were decoded whole (4.6 GB),
//! are read within an address-space limit of 1 GiB by a clip and by `tnvs shade`, and a
//! photo that declares a size far beyond the output is refused before a pixel is decoded.
//! The peak-RSS figures themselves come from `research/examples/memory_bars.rs`
//! (`docs/reliability.md`).

mod common;

use common::{png_declaring, s, scene};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Output};

const MAP: (usize, usize) = (16000, 8000);

/// Runs `tnvs ARGS` with its address space limited to `bytes` (RLIMIT_AS): an allocation
/// beyond it fails, so a reader that decodes a 16000×8000 map whole aborts.
fn tnvs_limited(args: &[&str], bytes: u64) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tnvs"));
    cmd.args(args);
    // SAFETY: setrlimit is async-signal-safe and touches no memory of the parent.
    unsafe {
        cmd.pre_exec(move || {
            let lim = libc::rlimit {
                rlim_cur: bytes,
                rlim_max: bytes,
            };
            if libc::setrlimit(libc::RLIMIT_AS, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.output().unwrap()
}

const GIB: u64 = 1 << 30;

/// A 16000×8000 Radiance HDR map of run-length-encoded scanlines (8 MB): bands of colour
/// 127 texels wide, brighter towards the top.
fn write_hdr(path: &Path) {
    let (w, h) = MAP;
    let mut bytes = format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n").into_bytes();
    for y in 0..h {
        bytes.extend_from_slice(&[2, 2, (w >> 8) as u8, (w & 255) as u8]);
        for c in 0..4 {
            let mut x = 0;
            while x < w {
                let n = (w - x).min(127);
                let v = if c == 3 {
                    128
                } else {
                    (40 + (y * 200 / h + x / 127 * 5 + c * 50) % 200) as u8
                };
                bytes.extend_from_slice(&[128 + n as u8, v]);
                x += n;
            }
        }
    }
    std::fs::write(path, bytes).unwrap();
}

/// A 16000×8000 8-bit RGB PNG map written row by row (a few hundred KB).
fn write_png(path: &Path) {
    let (w, h) = MAP;
    let mut e = png::Encoder::new(
        std::io::BufWriter::new(std::fs::File::create(path).unwrap()),
        w as u32,
        h as u32,
    );
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    let mut writer = e.write_header().unwrap();
    let mut stream = writer.stream_writer().unwrap();
    let mut row = vec![0u8; 3 * w];
    for y in 0..h {
        for (x, p) in row.chunks_exact_mut(3).enumerate() {
            p.copy_from_slice(&[(60 + y * 150 / h) as u8, 120, (200 - x * 60 / w) as u8]);
        }
        std::io::Write::write_all(&mut stream, &row).unwrap();
    }
    stream.finish().unwrap();
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn large_hdr_and_png_maps_are_read_in_memory_that_follows_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let (hdr, png) = (dir.path().join("big.hdr"), dir.path().join("big.png"));
    write_hdr(&hdr);
    write_png(&png);
    let normals = dir.path().join("n.exr");
    let o = tnvs_limited(
        &[
            "normals",
            "-q",
            s(&photo),
            "--mask",
            s(&mask),
            "-o",
            s(&normals),
        ],
        4 * GIB,
    );
    assert!(o.status.success(), "tnvs normals: {}", stderr(&o));
    for map in [&hdr, &png] {
        let out = dir.path().join("clip.gif");
        let o = tnvs_limited(
            &[
                s(&photo),
                "--mask",
                s(&mask),
                "--env",
                s(map),
                "--angles",
                "0",
                "-q",
                "-o",
                s(&out),
            ],
            GIB,
        );
        assert!(
            o.status.success(),
            "a clip with {} under 1 GiB: {:?} {}",
            map.display(),
            o.status,
            stderr(&o)
        );
        let view = dir.path().join("view.png");
        let o = tnvs_limited(
            &["shade", s(&normals), "--env", s(map), "-q", "-o", s(&view)],
            GIB,
        );
        assert!(
            o.status.success(),
            "tnvs shade with {} under 1 GiB: {:?} {}",
            map.display(),
            o.status,
            stderr(&o)
        );
    }
}

/// A PNG header declaring `w`×`h` followed by no valid image data: only a reader that
/// decodes could find out.
#[test]
fn a_photo_far_larger_than_the_output_is_refused_before_decoding() {
    let dir = tempfile::tempdir().unwrap();
    let (photo, mask, _) = scene(dir.path());
    let big = dir.path().join("huge.png");
    png_declaring(&big, 16000, 16000);
    let out = dir.path().join("x.gif");
    let o = tnvs_limited(
        &[
            s(&big),
            "--mask",
            s(&mask),
            "--size",
            "320x320",
            "-o",
            s(&out),
        ],
        4 * GIB,
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    for want in [s(&big), "16000×16000", "48.0 Mpx", "--size 320x320"] {
        assert!(e.contains(want), "expected {want:?} in: {e}");
    }
    assert!(!out.exists());
    // A mask that declares another size than the photo is refused before it is decoded, with
    // the message a decoded one gets.
    let o = tnvs_limited(&[s(&photo), "--mask", s(&big), "-o", s(&out)], 4 * GIB);
    let e = stderr(&o);
    assert!(
        e.contains("the mask is 16000×16000 but") && e.contains("is 64×48"),
        "{e}"
    );
}
