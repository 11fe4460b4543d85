//! Environment maps from every supported file type decode to the same linear radiance
//! (within each format's precision): OpenEXR (ZIP and DWAB), Radiance `.hdr`, 8-bit sRGB PNG
//! and JPEG; and 8-bit inputs are decoded from sRGB to linear.

use image::{ImageBuffer, Rgb};
use std::path::Path;
use tnvs::encode::still::planes_of;
use tnvs::envmap::{self, procedural, EnvMap};
use tnvs::exrio;

const W: usize = 64;
const H: usize = 32;

/// The procedural sky scaled into [0, 1] so 8-bit files can hold it.
fn ldr_sky() -> Vec<f32> {
    procedural::test_sky_rgb(W, H)
        .into_iter()
        .map(|v| (v / 2.0).min(1.0))
        .collect()
}

fn mean_abs_diff(a: &EnvMap, b: &[f32]) -> f32 {
    let l = a.level(0);
    assert_eq!((l.width, l.height), (W, H));
    let mut s = 0.0;
    for y in 0..H {
        for x in 0..W {
            let t = l.texel(x, y);
            for c in 0..3 {
                s += (t[c] - b[3 * (y * W + x) + c]).abs();
            }
        }
    }
    s / (W * H * 3) as f32
}

fn write_8bit(path: &Path, rgb: &[f32]) {
    let bytes = tnvs::encode::still::to_srgb8(rgb);
    let img: ImageBuffer<Rgb<u8>, _> = ImageBuffer::from_raw(W as u32, H as u32, bytes).unwrap();
    img.save(path).unwrap();
}

#[test]
fn every_format_decodes_to_the_same_linear_radiance() {
    let dir = tempfile::tempdir().unwrap();
    let hdr_sky = procedural::test_sky_rgb(W, H);
    let [r, g, b] = planes_of(&hdr_sky);
    let zip = dir.path().join("sky_zip.exr");
    exrio::write(&zip, W, H, &[("R", &r), ("G", &g), ("B", &b)]).unwrap();
    let dwab = dir.path().join("sky_dwab.exr");
    exrio::write_compressed(
        &dwab,
        W,
        H,
        &[("R", &r), ("G", &g), ("B", &b)],
        exr::prelude::Compression::DWAB(None),
    )
    .unwrap();
    let hdr = dir.path().join("sky.hdr");
    let pixels: Vec<Rgb<f32>> = hdr_sky
        .chunks_exact(3)
        .map(|p| Rgb([p[0], p[1], p[2]]))
        .collect();
    image::codecs::hdr::HdrEncoder::new(std::fs::File::create(&hdr).unwrap())
        .encode(&pixels, W, H)
        .unwrap();

    assert_eq!(
        mean_abs_diff(&envmap::load(&zip).unwrap().0, &hdr_sky),
        0.0,
        "ZIP EXR is lossless"
    );
    // DWAB is lossy (16-bit DCT); Radiance RGBE keeps 8 bits of mantissa.
    let e = mean_abs_diff(&envmap::load(&dwab).unwrap().0, &hdr_sky);
    assert!(e < 0.02, "DWAB {e}");
    let e = mean_abs_diff(&envmap::load(&hdr).unwrap().0, &hdr_sky);
    assert!(e < 0.01, "HDR {e}");

    let ldr = ldr_sky();
    let png = dir.path().join("sky.png");
    write_8bit(&png, &ldr);
    let jpg = dir.path().join("sky.jpg");
    write_8bit(&jpg, &ldr);
    let e = mean_abs_diff(&envmap::load(&png).unwrap().0, &ldr);
    assert!(e < 2e-3, "PNG {e}");
    let e = mean_abs_diff(&envmap::load(&jpg).unwrap().0, &ldr);
    assert!(e < 0.03, "JPEG {e}");
}

#[test]
fn eight_bit_files_are_decoded_from_srgb() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grey188.png");
    let img: ImageBuffer<Rgb<u8>, _> = ImageBuffer::from_pixel(4, 2, Rgb([188, 188, 188]));
    img.save(&path).unwrap();
    let (m, _) = envmap::load(&path).unwrap();
    // sRGB code 188 is linear 0.5029 (not 188/255 = 0.737).
    let t = m.level(0).texel(1, 1);
    assert!((t[0] - 0.502_886).abs() < 1e-4, "{t:?}");
}

#[test]
fn the_format_comes_from_the_content_not_the_name() {
    let dir = tempfile::tempdir().unwrap();
    let [r, g, b] = planes_of(&procedural::test_sky_rgb(W, H));
    let misnamed = dir.path().join("actually_exr.png");
    exrio::write(&misnamed, W, H, &[("R", &r), ("G", &g), ("B", &b)]).unwrap();
    assert!(envmap::load(&misnamed).is_ok());
}
