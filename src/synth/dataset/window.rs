//! The one crop window of an object: the square around the union of its views' silhouettes,
//! with the runtime crop's margin, through which every view and the layer file are sampled.
//! Its own file because rendering an object ([`super::render`]) and adding the layers to one
//! already rendered ([`super::layer_file`]) both compute it, and must agree.

use crate::camera::Camera;
use crate::trace::bvh::MeshShape;
use crate::trace::view::Window;

/// One square window for all views of an object: the bounding box of the union of its masks
/// (found on a half-resolution hit map), plus the runtime crop's margin (`crate::crop::MARGIN`,
/// so training and inference see one window), sampled at `c`×`c`. One window for every view,
/// as the networks see it: the crop follows the source mask and stays fixed while the view
/// moves.
pub(super) fn crop_window(shape: &MeshShape, cams: &[Camera], c: usize) -> Window {
    use crate::trace::shape::Shape;
    let (w, h) = (cams[0].width, cams[0].height);
    let (mut x_lo, mut x_hi, mut y_lo, mut y_hi) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
    for cam in cams {
        for j in (0..h).step_by(2) {
            for i in (0..w).step_by(2) {
                if shape
                    .intersect(cam.eye, cam.to_world(cam.ray_cam(i, j)), 1e-4)
                    .is_some()
                {
                    // The 2×2 block this sample stands for, widened by one sample either way.
                    x_lo = x_lo.min(i as f32 - 2.0);
                    x_hi = x_hi.max(i as f32 + 4.0);
                    y_lo = y_lo.min(j as f32 - 2.0);
                    y_hi = y_hi.max(j as f32 + 4.0);
                }
            }
        }
    }
    if x_lo > x_hi {
        // Nothing seen (a degenerate shape): the frame's central square.
        (x_lo, x_hi, y_lo, y_hi) = (
            (w as f32 - h as f32) / 2.0,
            (w as f32 + h as f32) / 2.0,
            0.0,
            h as f32,
        );
    }
    let w = crate::crop::CropWindow::around_box(x_lo, x_hi, y_lo, y_hi);
    Window {
        x0: w.x0,
        y0: w.y0,
        scale: w.side / c as f32,
        width: c,
        height: c,
    }
}
