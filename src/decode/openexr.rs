//! Reading an OpenEXR image's colour planes ([`read_exr_rgb`]: R G B, or Y as grey, and alpha
//! if any) and making a [`LinearImage`] of them (`from_exr`). Apart from [`super`]'s PNG, JPEG,
//! WebP and HDR path because an EXR is read by its named channels through [`crate::exrio`],
//! not by the `image` crate's decoders, and is linear already.

use super::LinearImage;
use crate::error::Result;
use crate::exrio;
use std::path::Path;

/// The R G B planes (or Y as grey) and the alpha plane, if any, of an OpenEXR image.
pub(crate) struct ExrRgb {
    pub width: usize,
    pub height: usize,
    pub rgb: [Vec<f32>; 3],
    pub alpha: Option<Vec<f32>>,
}

/// Reads the colour planes of the OpenEXR image at `path`.
pub(crate) fn read_exr_rgb(path: &Path) -> Result<ExrRgb> {
    let mut p = exrio::read(path)?;
    let alpha = p.planes.remove("A");
    let rgb = if ["R", "G", "B"].iter().all(|c| p.get(c).is_some()) {
        let [r, g, b]: [Vec<f32>; 3] = p
            .take_all(&["R", "G", "B"], path, "R G B")?
            .try_into()
            .unwrap();
        [r, g, b]
    } else if let Some(y) = p.planes.remove("Y") {
        [y.clone(), y.clone(), y]
    } else {
        p.take_all(
            &["R", "G", "B"],
            path,
            "an RGB image (channels R G B, or Y)",
        )?;
        unreachable!("take_all fails when a channel is missing")
    };
    Ok(ExrRgb {
        width: p.width,
        height: p.height,
        rgb,
        alpha,
    })
}

pub(super) fn from_exr(path: &Path) -> Result<LinearImage> {
    let ExrRgb {
        width,
        height,
        rgb,
        alpha,
    } = read_exr_rgb(path)?;
    let mut rgba = Vec::with_capacity(width * height * 4);
    for k in 0..width * height {
        rgba.extend_from_slice(&[
            rgb[0][k],
            rgb[1][k],
            rgb[2][k],
            alpha.as_ref().map_or(1.0, |a| a[k]),
        ]);
    }
    Ok(LinearImage {
        width,
        height,
        rgba,
        has_alpha: alpha.is_some(),
    })
}
