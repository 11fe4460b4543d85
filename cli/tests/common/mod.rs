//! Helpers shared by the tests that run `tnvs` from outside (`cli/tests/filter.rs`,
//! `cli/tests/reliability.rs`): the binary, a small test photo, and a run's outcome.
#![allow(dead_code)] // each test file uses its own subset

use assert_cmd::Command;
use std::path::{Path, PathBuf};

pub fn tnvs() -> Command {
    Command::cargo_bin("tnvs").unwrap()
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A small test photo: a glass-ish disc (darker, tinted) in front of a horizontal gradient,
/// its mask, and the same photo with the mask as alpha.
pub fn scene(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let (w, h) = (64u32, 48u32);
    let inside = |x: u32, y: u32| {
        let (dx, dy) = (x as f32 - 30.5, y as f32 - 24.5);
        dx * dx + dy * dy < 15.0 * 15.0
    };
    let photo = image::RgbImage::from_fn(w, h, |x, y| {
        let g = (60 + x * 2) as u8;
        if inside(x, y) {
            image::Rgb([g / 2, g / 2 + 20, g / 2 + 30])
        } else {
            image::Rgb([g, g, 200 - y as u8])
        }
    });
    let mask = image::GrayImage::from_fn(w, h, |x, y| {
        image::Luma([if inside(x, y) { 255 } else { 0 }])
    });
    let rgba = image::RgbaImage::from_fn(w, h, |x, y| {
        let p = photo.get_pixel(x, y);
        image::Rgba([p[0], p[1], p[2], mask.get_pixel(x, y)[0]])
    });
    let (p, m, a) = (
        dir.join("photo.png"),
        dir.join("mask.png"),
        dir.join("alpha.png"),
    );
    photo.save(&p).unwrap();
    mask.save(&m).unwrap();
    rgba.save(&a).unwrap();
    (p, m, a)
}

/// Runs tnvs and returns (success, stdout, stderr).
pub fn run(args: &[&str]) -> (bool, Vec<u8>, String) {
    let out = tnvs().args(args).output().unwrap();
    (
        out.status.success(),
        out.stdout,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A PNG whose header declares `w × h` pixels of 8-bit RGB, with nothing valid after it: a
/// huge declared size that costs nothing to make.
pub fn png_declaring(path: &Path, w: u32, h: u32) {
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    let crc = crc32(&ihdr);
    let mut bytes = b"\x89PNG\r\n\x1a\n".to_vec();
    bytes.extend_from_slice(&13u32.to_be_bytes());
    bytes.extend_from_slice(&ihdr);
    bytes.extend_from_slice(&crc.to_be_bytes());
    bytes.extend_from_slice(&[0; 64]);
    std::fs::write(path, bytes).unwrap();
}

fn crc32(b: &[u8]) -> u32 {
    let mut c = !0u32;
    for &x in b {
        c ^= x as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}
