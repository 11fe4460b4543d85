//! The rendering layer written plainly: one pixel at a time, `glam` vectors, libm `atan2`
//! and `acos`, the `crate::optics` functions. It is the readable statement of the formulas
//! (see [`super`] for the rules), the oracle the lane kernel is tested against, and the
//! scalar baseline of the render bench. Same operations in the same order as the kernel.

use super::{Frame, RenderInputs, TirShading};
use crate::fastmath::clamp_nan_low;
use crate::optics::{cos2_transmitted, fresnel_from_cosines, reflect};

/// Linear RGB (exposure applied) and the `M_err` flag of pixel (i, j).
pub(crate) fn shade_pixel(inp: &RenderInputs, i: usize, j: usize) -> ([f32; 3], bool) {
    let (cam, nm, env, prm) = (inp.camera, inp.normals, inp.env, &inp.params);
    let k = j * nm.width + i;
    let d = cam.ray_cam(i, j);
    let bg = || env.lookup(inp.level, cam.to_world(d));
    let (n1, n2) = (nm.n1_at(k), nm.n2_at(k));
    let (l1, l2) = (n1.length_squared(), n2.length_squared());
    let valid = l1 > 1e-12 && l1 <= f32::MAX && l2 > 1e-12 && l2 <= f32::MAX;
    let c = if valid {
        clamp_nan_low(nm.mask[k], 0.0, 1.0)
    } else {
        0.0
    };
    let mut px = [0.0_f32; 3];
    let mut tir = false;
    if c > 0.0 {
        let mut n1 = n1 * (1.0 / l1.sqrt());
        let mut n2 = n2 * (1.0 / l2.sqrt());
        // Entering: N1 faces the camera; eta = 1 / ior.
        let mut c1 = -d.dot(n1);
        if c1 < 0.0 {
            n1 = -n1;
            c1 = -c1;
        }
        let r = reflect(d, n1);
        let eta = 1.0 / prm.ior();
        let k1 = cos2_transmitted(c1, eta);
        let ct1 = k1.max(0.0).sqrt();
        let t1 = eta * d + (eta * c1 - ct1) * n1;
        let f1 = if k1 < 0.0 {
            1.0
        } else {
            fresnel_from_cosines(c1, ct1, eta)
        };
        // Leaving: N2 faces against the ray inside; eta = ior.
        let mut c2 = -t1.dot(n2);
        if c2 < 0.0 {
            n2 = -n2;
            c2 = -c2;
        }
        let k2 = cos2_transmitted(c2, prm.ior());
        let ct2 = k2.max(0.0).sqrt();
        let mut t2 = prm.ior() * t1 + (prm.ior() * c2 - ct2) * n2;
        let mut f2 = if k2 < 0.0 {
            1.0
        } else {
            fresnel_from_cosines(c2, ct2, prm.ior())
        };
        if k2 < 0.0 && prm.tir() == TirShading::ReflectInside {
            t2 = reflect(t1, n2);
            f2 = 0.0;
        }
        tir = k1 < 0.0 || k2 < 0.0;
        let (wr, wt) = (f1, (1.0 - f1) * (1.0 - f2));
        if wr > 0.0 {
            let s = env.lookup(inp.level, cam.to_world(r));
            for ch in 0..3 {
                px[ch] = wr * s[ch];
            }
        }
        if wt > 0.0 {
            let s = env.lookup(inp.level, cam.to_world(t2));
            for ch in 0..3 {
                px[ch] += wt * s[ch];
            }
        }
        for v in &mut px {
            *v *= c;
        }
    }
    if c < 1.0 {
        let s = bg();
        for ch in 0..3 {
            px[ch] += (1.0 - c) * s[ch];
        }
    }
    (
        px.map(|v| clamp_nan_low(v * prm.exposure(), 0.0, f32::MAX)),
        tir && c > 0.0,
    )
}

/// Renders the whole frame with `shade_pixel` on the calling thread.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn render_reference(inp: &RenderInputs, frame: &mut Frame) {
    let w = frame.width;
    for j in 0..frame.height {
        for i in 0..w {
            let (px, tir) = shade_pixel(inp, i, j);
            frame.rgb[3 * (j * w + i)..3 * (j * w + i) + 3].copy_from_slice(&px);
            frame.err[j * w + i] = tir as u8;
        }
    }
}
