//! The layered S1's output made a layer stack (issue "Networks that predict the layers"): the
//! network (`src/infer/layered.rs`) predicts, per crop pixel, K layers' existence logits,
//! depths and normals; the tracer needs a stack that obeys the layer file's invariants
//! (`src/layers/mod.rs`): an even count per pixel (a closed object is entered as often as it
//! is left), depths strictly increasing, unit normals.
//!
//! The rules, applied once here, where the prediction enters the scene model:
//! - the photo's mask decides *where* the object is: a crop pixel under ½ coverage has no
//!   layers whatever the network says, and a covered pixel whose prediction has none gets
//!   two (entering and leaving at the first two predicted depths), counted as *filled*;
//! - the count is the leading layers whose logit is over 0; an odd count is made even by
//!   taking the next predicted layer (or, with all K present, dropping the last), counted as
//!   *evened*;
//! - depths are lifted to at least `MIN_GAP` beyond the previous one (the graph's steps are
//!   a softplus, positive but able to underflow); normals are normalised, and one the graph
//!   gave as zero faces the eye (entering) or away from it (leaving);
//! - a non-finite value is an error naming the layer and pixel: it means the graph is broken,
//!   and nothing downstream can repair it.

use super::Layers;
use anyhow::{ensure, Result};
use glam::Vec3;

/// The layered S1's output for one crop (`src/infer/layered.rs`), planar row-major planes.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LayerPrediction {
    /// K planes of existence logits (> 0: the layer exists).
    pub exist: Vec<f32>,
    /// K planes of distances from the eye along each crop pixel's ray, world units.
    pub depth: Vec<f32>,
    /// 3K planes: layer k's outward normal x, y, z at planes 3k, 3k+1, 3k+2, camera space.
    pub normal: Vec<f32>,
}

impl LayerPrediction {
    /// The prediction seen in a mirror (left and right swapped, `size`² planes): the layers
    /// of the mirrored photo, as the network's prediction on the mirrored photo would be if it
    /// were exactly symmetric. Normals' x components change sign.
    pub(crate) fn mirrored(&self, size: usize) -> LayerPrediction {
        let mut normal = mirror_planes(&self.normal, size);
        for x in normal.chunks_exact_mut(size * size).step_by(3) {
            x.iter_mut().for_each(|v| *v = -*v);
        }
        LayerPrediction {
            exist: mirror_planes(&self.exist, size),
            depth: mirror_planes(&self.depth, size),
            normal,
        }
    }

    /// The mean of two predictions of the same crop (the network's, and its mirrored one's
    /// [`Self::mirrored`] back: a test-time ensemble of the mirroring training augments with):
    /// logits, depths and normals averaged (normals made unit by [`to_layers`]; opposite ones
    /// average to zero, which it repairs as it repairs a zero normal).
    /// Depths stay increasing: the mean of two increasing sequences is one.
    pub(crate) fn mean(&self, other: &LayerPrediction) -> LayerPrediction {
        let avg = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| 0.5 * (x + y)).collect();
        LayerPrediction {
            exist: avg(&self.exist, &other.exist),
            depth: avg(&self.depth, &other.depth),
            normal: avg(&self.normal, &other.normal),
        }
    }
}

/// Planes of `size`² values (row-major), each mirrored left to right.
pub(crate) fn mirror_planes(planes: &[f32], size: usize) -> Vec<f32> {
    let mut out = planes.to_vec();
    for row in out.chunks_exact_mut(size) {
        row.reverse();
    }
    out
}

/// The least distance between successive layers along a ray, world units.
pub(crate) const MIN_GAP: f32 = 1e-4;

/// What [`to_layers`] changed in the prediction, for the caller to report.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct PredictionRepairs {
    /// Covered pixels the network gave no layer, given two.
    pub filled: usize,
    /// Pixels with an odd predicted count, made even.
    pub evened: usize,
}

/// The layer stack of one `size`×`size` crop: `pred` from the layered S1 and the crop's
/// coverage `mask` (what the network was given).
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn to_layers(
    pred: &LayerPrediction,
    mask: &[f32],
    size: usize,
) -> Result<(Layers, PredictionRepairs)> {
    let n = size * size;
    ensure!(
        mask.len() == n,
        "layered S1: a mask of {} values for a {size}×{size} crop",
        mask.len()
    );
    let k = pred.exist.len() / n.max(1);
    ensure!(
        k >= 2
            && pred.exist.len() == k * n
            && pred.depth.len() == k * n
            && pred.normal.len() == 3 * k * n,
        "layered S1: output sizes {}, {}, {} do not hold K ≥ 2 layers of {size}×{size}",
        pred.exist.len(),
        pred.depth.len(),
        pred.normal.len()
    );
    let mut layers = Layers::empty(size, size, k);
    layers.mask.copy_from_slice(mask);
    let mut repairs = PredictionRepairs::default();
    for (p, _) in mask.iter().enumerate().filter(|(_, &m)| m >= 0.5) {
        let mut count = (0..k).take_while(|&l| pred.exist[l * n + p] > 0.0).count();
        if count == 0 {
            count = 2;
            repairs.filled += 1;
        } else if count % 2 == 1 {
            count = if count < k { count + 1 } else { count - 1 };
            repairs.evened += 1;
        }
        let mut last = 0.0f32;
        for l in 0..count {
            let z = pred.depth[l * n + p];
            let raw = Vec3::new(
                pred.normal[3 * l * n + p],
                pred.normal[(3 * l + 1) * n + p],
                pred.normal[(3 * l + 2) * n + p],
            );
            let (x, y) = (p % size, p / size);
            ensure!(z.is_finite() && raw.is_finite(), "layered S1: layer {} at crop pixel ({x}, {y}) is not finite (depth {z}, normal {raw})", l + 1);
            let z = z.max(last + MIN_GAP);
            layers.depth[l][p] = z;
            let facing = if l % 2 == 0 { Vec3::Z } else { -Vec3::Z };
            layers.normal[l][p] = raw.try_normalize().unwrap_or(facing);
            last = z;
        }
    }
    Ok((layers, repairs))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two pixels of a 2×1 "crop" (size is square, so 2×2 with two pixels unused).
    fn prediction(exist: [[f32; 4]; 4], depth: [[f32; 4]; 4]) -> LayerPrediction {
        let n = 4;
        let mut normal = vec![0.0; 12 * n];
        for l in 0..4 {
            for p in 0..n {
                normal[(3 * l + 2) * n + p] = if l % 2 == 0 { 2.0 } else { -2.0 };
            }
        }
        LayerPrediction {
            exist: exist.concat(),
            depth: depth.concat(),
            normal,
        }
    }

    #[test]
    fn a_mirrored_prediction_swaps_left_and_right_and_negates_x() {
        // 2×2 planes, K = 1: pixel (x, y) at y·2 + x.
        let pred = LayerPrediction {
            exist: vec![1.0, 2.0, 3.0, 4.0],
            depth: vec![2.1, 2.2, 2.3, 2.4],
            normal: vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2],
        };
        let m = pred.mirrored(2);
        assert_eq!(m.exist, [2.0, 1.0, 4.0, 3.0]);
        assert_eq!(m.depth, [2.2, 2.1, 2.4, 2.3]);
        assert_eq!(
            m.normal,
            [-0.2, -0.1, -0.4, -0.3, 0.6, 0.5, 0.8, 0.7, 1.0, 0.9, 1.2, 1.1]
        );
        assert_eq!(m.mirrored(2), pred);
        // The mean of a prediction and itself is itself; of it and its mirror, symmetric.
        assert_eq!(pred.mean(&pred), pred);
        let sym = pred.mean(&m);
        assert_eq!(sym.mirrored(2), sym);
    }

    #[test]
    fn the_mask_decides_where_and_counts_are_even() {
        // Layer-major: exist[l][p]. Pixel 0: layers 1–3 exist (odd → 4); pixel 1: none but
        // covered (filled → 2); pixel 2: uncovered with layers (→ none); pixel 3: all four (→ 4).
        let exist = [
            [1.0, -1.0, 1.0, 1.0],
            [1.0, -1.0, 1.0, 1.0],
            [1.0, -1.0, 1.0, 1.0],
            [-1.0, -1.0, -1.0, 1.0],
        ];
        let depth = [[2.5; 4], [3.0; 4], [3.0; 4], [3.5; 4]];
        let pred = prediction(exist, depth);
        let (l, r) = to_layers(&pred, &[1.0, 1.0, 0.2, 1.0], 2).unwrap();
        assert_eq!(
            [l.count(0), l.count(1), l.count(2), l.count(3)],
            [4, 2, 0, 4]
        );
        assert_eq!(
            r,
            PredictionRepairs {
                filled: 1,
                evened: 1
            }
        );
        // Equal predicted depths are pulled apart, normals made unit.
        assert!(l.depth[2][0] > l.depth[1][0] && l.depth[2][0] - l.depth[1][0] <= 2.0 * MIN_GAP);
        assert_eq!(l.normal[0][0], Vec3::Z);
        assert_eq!(l.normal[1][0], -Vec3::Z);
        let mut l = l;
        assert_eq!(
            l.validate("predicted").unwrap(),
            crate::layers::Repairs::default(),
            "a valid stack needs no file repair"
        );
    }

    #[test]
    fn a_broken_graph_is_an_error_naming_the_pixel() {
        let mut pred = prediction([[1.0; 4]; 4], [[2.5; 4], [3.0; 4], [3.2; 4], [3.4; 4]]);
        pred.depth[4 + 3] = f32::NAN; // layer 2, pixel 3 = (1, 1)
        let e = format!("{:#}", to_layers(&pred, &[1.0; 4], 2).unwrap_err());
        assert!(e.contains("layer 2 at crop pixel (1, 1)"), "{e}");
        assert!(
            to_layers(&pred, &[1.0; 3], 2).is_err(),
            "a mask of the wrong size"
        );
    }
}
