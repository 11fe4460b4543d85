//! The closed-form inputs `models/train/export.py` (`fixed_inputs()`) feeds PyTorch to write the
//! reference outputs in `models/reference/`: made here the same way (f64 math, rounded to f32)
//! so the tract-against-PyTorch test and the speed example need no input file.

use super::SIZE;

/// Planar batch-1 inputs of `SIZE`²: `image` 3 planes, `mask` 1, `normals` 6 (N1, N2);
/// `rays`, the crop's camera-space pixel rays the layered S1 takes with them.
#[derive(Debug, Clone)]
pub struct FixedInputs {
    pub image: Vec<f32>,
    pub mask: Vec<f32>,
    pub normals: Vec<f32>,
    pub rays: Vec<glam::Vec3>,
}

/// The frame and window of [`FixedInputs::rays`]: the [`SIZE`]² window at ([`FIXED_WINDOW`])
/// of the source camera's `FIXED_FRAME` frame, one crop pixel per frame pixel
/// (`export.py`'s `fixed_rays`).
pub(crate) const FIXED_FRAME: (usize, usize) = (256, 192);
/// See [`FIXED_FRAME`]: the window's corner, frame pixels.
pub(crate) const FIXED_WINDOW: (f32, f32) = (64.0, 32.0);

/// Pixel (i, j) (column, row): x = −1 + 2i/(S−1), y = −1 + 2j/(S−1); mask = [x² + y² < 0.6];
/// image_c = (0.25 + 0.2·(1 + sin(0.11 i + 0.07 j + 1.3 c)))·(0.5 + 0.5|x|);
/// N1 = unit(x, −y, z), N2 = unit(−x, y, z) with z = √max(1 − x² − y², 0.05), zero off the mask.
pub fn fixed_inputs() -> FixedInputs {
    let s = SIZE;
    let plane = s * s;
    let camera = crate::camera::Camera::orbit(
        0.0,
        FIXED_FRAME.0,
        FIXED_FRAME.1,
        crate::camera::DEFAULT_FOV_DEG,
    )
    .expect("a valid camera");
    let rays = crate::crop::CropWindow {
        x0: FIXED_WINDOW.0,
        y0: FIXED_WINDOW.1,
        side: s as f32,
    }
    .rays(&camera, s);
    let mut out = FixedInputs {
        image: vec![0.0; 3 * plane],
        mask: vec![0.0; plane],
        normals: vec![0.0; 6 * plane],
        rays,
    };
    let unit = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|c| c / n)
    };
    for j in 0..s {
        for i in 0..s {
            let p = j * s + i;
            let (fi, fj) = (i as f64, j as f64);
            let x = -1.0 + 2.0 * fi / (s - 1) as f64;
            let y = -1.0 + 2.0 * fj / (s - 1) as f64;
            let mask = if x * x + y * y < 0.6 { 1.0 } else { 0.0 };
            out.mask[p] = mask as f32;
            for c in 0..3 {
                let v = (0.25 + 0.2 * (1.0 + (0.11 * fi + 0.07 * fj + 1.3 * c as f64).sin()))
                    * (0.5 + 0.5 * x.abs());
                out.image[c * plane + p] = v as f32;
            }
            let z = (1.0 - x * x - y * y).max(0.05).sqrt();
            let n1 = unit([x, -y, z]);
            let n2 = unit([-x, y, z]);
            for c in 0..3 {
                out.normals[c * plane + p] = (n1[c] * mask) as f32;
                out.normals[(3 + c) * plane + p] = (n2[c] * mask) as f32;
            }
        }
    }
    out
}
