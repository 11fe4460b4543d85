//! Tests of `src/decode.rs`.

use super::*;
use image::ImageFormat;

/// Row by row, a photo or mask is what [`decode_linear`] makes of it, to the bit, from a
/// file or from bytes, with alpha 1 where the file has none.
#[test]
fn rows_are_the_whole_decode() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (37u32, 19u32);
    let v = |x: u32, y: u32, c: u32| ((x * 7 + y * 3 + c * 50) % 256) as u8;
    let rgb8 = DynamicImage::ImageRgb8(image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([v(x, y, 0), v(x, y, 1), v(x, y, 2)])
    }));
    let rgba8 = DynamicImage::ImageRgba8(image::RgbaImage::from_fn(w, h, |x, y| {
        image::Rgba([v(x, y, 0), 9, v(x, y, 2), v(x, y, 1)])
    }));
    let la8 = DynamicImage::ImageLumaA8(image::ImageBuffer::from_fn(w, h, |x, y| {
        image::LumaA([v(x, y, 0), v(x, y, 2)])
    }));
    let rgb16 = DynamicImage::ImageRgb16(image::ImageBuffer::from_fn(w, h, |x, y| {
        image::Rgb([v(x, y, 0) as u16 * 250, 7, 65535])
    }));
    let hdr = DynamicImage::ImageRgb32F(image::ImageBuffer::from_fn(w, h, |x, y| {
        image::Rgb([x as f32 * 0.3, y as f32, 1e-3])
    }));
    let mut paths = Vec::new();
    for (name, img, format) in [
        ("a.png", &rgb8, ImageFormat::Png),
        ("b.png", &rgba8, ImageFormat::Png),
        ("c.png", &la8, ImageFormat::Png),
        ("d.png", &rgb16, ImageFormat::Png),
        ("e.jpg", &rgb8, ImageFormat::Jpeg),
        ("f.webp", &rgba8, ImageFormat::WebP),
        ("g.hdr", &hdr, ImageFormat::Hdr),
    ] {
        let path = dir.path().join(name);
        img.save_with_format(&path, format).unwrap();
        paths.push(path);
    }
    let plane: Vec<f32> = (0..w * h).map(|k| k as f32 / 7.0).collect();
    let exr = dir.path().join("h.exr");
    crate::exrio::write(
        &exr,
        w as usize,
        h as usize,
        &[("R", &plane), ("G", &plane), ("B", &plane), ("A", &plane)],
    )
    .unwrap();
    paths.push(exr);
    for path in &paths {
        let whole = decode_linear(path).unwrap();
        let bytes = std::fs::read(path).unwrap();
        for input in [Input::File(path), Input::Bytes(&bytes, "bytes")] {
            let mut rgba = Vec::new();
            let (rw, rh, alpha) = decode_linear_rows(input, &mut |rgb, a| {
                assert_eq!(rgb.len(), 3 * a.len());
                for (p, &a) in rgb.chunks_exact(3).zip(a) {
                    rgba.extend_from_slice(&[p[0], p[1], p[2], a]);
                }
            })
            .unwrap();
            assert_eq!(
                (rw, rh, alpha),
                (whole.width, whole.height, whole.has_alpha),
                "{}",
                path.display()
            );
            assert!(
                rgba == whole.rgba,
                "{}: rows differ from the whole decode",
                path.display()
            );
        }
        assert_eq!(
            declared_size(path).unwrap(),
            Some((w as usize, h as usize)),
            "{}",
            path.display()
        );
        assert_eq!(
            declared_size_bytes(&bytes),
            Some((w as usize, h as usize)),
            "{}",
            path.display()
        );
    }
}
