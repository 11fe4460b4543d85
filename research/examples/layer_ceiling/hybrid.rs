//! The true layers with one part of them replaced by the layered S1's (`--hybrid PART`, issue
//! "Networks that predict the layers": which of the prediction's errors costs the clips). The
//! true layers peeled through the network's crop window reach 23.4 dB where the predicted ones
//! reach 15.1 (`docs/experiments/2026-12-layered-scene-model.md`, "Predicted layers"); each hybrid keeps all of the truth but one part, so
//! the dB it loses against the truth is what that part's error costs, through the same stack,
//! mesher and tracer:
//!
//! - `n1`: the first layer's normal;
//! - `normals`: every layer's normal (the truth's count and depths);
//! - `depths`: every layer's depth (the truth's count and normals);
//! - `behind`: the normals and depths of every layer but the first (what the layers behind a
//!   perfect first layer cost);
//! - `geometry`: normals and depths both, so only the layer count stays the truth's (against
//!   the prediction itself this is what the count costs);
//! - `tilt:DEG`: no network at all, the true first-layer normal tilted by DEG degrees in a
//!   direction that turns slowly across the crop (`tilt_direction`): how close a first layer
//!   has to be for the clips to come near the truth's;
//! - `tilt-all:DEG`: the same tilt given to every layer's normal.
//!
//! A true layer the network has no layer for keeps its own normal and depth. Depths are kept
//! increasing along each ray (each at least `MIN_GAP` behind the one before), as
//! `src/layers/predicted.rs` keeps the network's, with a gap of its own (below).

use anyhow::{bail, ensure, Result};
use glam::Vec3;
use tnvs::layers::Layers;

/// The least spacing kept between a pixel's interfaces, scene units (the dataset's objects are
/// about 1 across; their thinnest walls 0.04). Ten times `tnvs::layers::predicted::MIN_GAP`:
/// here a network's depth can land behind a *true* layer it was not made with, and the hybrid figures
/// of `docs/experiments/2026-12-layered-scene-model.md` were measured with this value, so it is kept apart rather than shared.
const MIN_GAP: f32 = 1e-3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Part {
    N1,
    Normals,
    Depths,
    Geometry,
    Behind,
    /// The first layer's normal tilted, degrees.
    Tilt(f32),
    /// Every layer's normal tilted, degrees.
    TiltAll(f32),
}

impl Part {
    pub fn parse(s: &str) -> Result<Part> {
        Ok(match s {
            "n1" => Part::N1,
            "normals" => Part::Normals,
            "depths" => Part::Depths,
            "geometry" => Part::Geometry,
            "behind" => Part::Behind,
            other => {
                let (all, deg) = match (other.strip_prefix("tilt:"), other.strip_prefix("tilt-all:")) {
                    (Some(d), _) => (false, d),
                    (_, Some(d)) => (true, d),
                    _ => bail!("--hybrid: expected n1, normals, depths, geometry, behind, tilt:DEG or tilt-all:DEG, got {other:?}"),
                };
                match deg.parse::<f32>() {
                    Ok(deg) if deg.is_finite() && (0.0..=90.0).contains(&deg) => {
                        if all {
                            Part::TiltAll(deg)
                        } else {
                            Part::Tilt(deg)
                        }
                    }
                    _ => bail!("--hybrid {other}: the tilt is degrees, 0 to 90"),
                }
            }
        })
    }

    pub fn label(self) -> String {
        match self {
            Part::N1 => "n1".into(),
            Part::Normals => "normals".into(),
            Part::Depths => "depths".into(),
            Part::Geometry => "geometry".into(),
            Part::Behind => "layers behind the first".into(),
            Part::Tilt(deg) => format!("none: the true first normal tilted by {deg}°"),
            Part::TiltAll(deg) => format!("none: every true normal tilted by {deg}°"),
        }
    }

    /// Whether the network's layers are needed at all.
    pub fn uses_prediction(self) -> bool {
        !matches!(self, Part::Tilt(_) | Part::TiltAll(_))
    }

    fn normals(self, k: usize) -> bool {
        matches!(self, Part::Normals | Part::Geometry)
            || (self == Part::N1 && k == 0)
            || (self == Part::Behind && k > 0)
    }

    fn depths(self, k: usize) -> bool {
        matches!(self, Part::Depths | Part::Geometry) || (self == Part::Behind && k > 0)
    }
}

/// The direction (radians about the normal) the true first normal of pixel (x, y) is tilted in
/// under `tilt:DEG`: a few long sinusoids, so it turns by about a radian over 20 pixels — an
/// error smooth like the network's (smoothing its normals changed no clip, `docs/experiments/2026-12-layered-scene-model.md`), not noise.
fn tilt_direction(x: usize, y: usize) -> f32 {
    let (x, y) = (x as f32, y as f32);
    2.0 * (0.05 * x + 0.9).sin() + 2.0 * (0.06 * y + 2.1).sin() + (0.04 * (x + y)).cos()
}

/// `n` turned by `deg` degrees towards the tangent direction `phi` (about `n`).
fn tilt(n: Vec3, deg: f32, phi: f32) -> Vec3 {
    let helper = if n.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
    let t1 = n.cross(helper).normalize();
    let t2 = n.cross(t1);
    let t = t1 * phi.cos() + t2 * phi.sin();
    let a = deg.to_radians();
    (n * a.cos() + t * a.sin()).normalize()
}

/// `truth` with `part` taken from `pred` wherever `pred` has the layer (`pred` unused by
/// `Part::Tilt`); both stacks of the same crop.
pub fn merge(truth: &Layers, pred: &Layers, part: Part) -> Result<Layers> {
    let mut out = truth.clone();
    if let Part::Tilt(deg) | Part::TiltAll(deg) = part {
        let layers = if matches!(part, Part::TiltAll(_)) {
            usize::MAX
        } else {
            1
        };
        for p in 0..truth.width * truth.height {
            let phi = tilt_direction(p % truth.width, p / truth.width);
            for k in 0..truth.count(p).min(layers) {
                out.normal[k][p] = tilt(truth.normal[k][p], deg, phi);
            }
        }
        return Ok(out);
    }
    ensure!(
        (truth.width, truth.height) == (pred.width, pred.height),
        "--hybrid: the true and predicted layers differ in size"
    );
    for p in 0..truth.width * truth.height {
        let (nt, np) = (truth.count(p), pred.count(p));
        for k in 0..nt.min(np) {
            if part.normals(k) {
                out.normal[k][p] = pred.normal[k][p];
            }
            if part.depths(k) {
                out.depth[k][p] = pred.depth[k][p];
            }
        }
        for k in 1..nt {
            out.depth[k][p] = out.depth[k][p].max(out.depth[k - 1][p] + MIN_GAP);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stack(depths: &[f32], normal: Vec3) -> Layers {
        let mut l = Layers::empty(1, 1, 4);
        l.mask[0] = 1.0;
        for (k, &d) in depths.iter().enumerate() {
            l.depth[k][0] = d;
            l.normal[k][0] = if k % 2 == 0 { normal } else { -normal };
        }
        l
    }

    #[test]
    fn each_part_takes_only_its_own_from_the_prediction() {
        let truth = stack(&[2.0, 2.5, 3.0, 3.5], Vec3::Z);
        let tilted = Vec3::new(0.6, 0.0, 0.8);
        let pred = stack(&[2.1, 2.4], tilted);
        let n1 = merge(&truth, &pred, Part::N1).unwrap();
        assert_eq!(
            (n1.normal[0][0], n1.normal[1][0], n1.depth[0][0]),
            (tilted, -Vec3::Z, 2.0)
        );
        let normals = merge(&truth, &pred, Part::Normals).unwrap();
        assert_eq!(
            (
                normals.normal[1][0],
                normals.normal[2][0],
                normals.depth[1][0]
            ),
            (-tilted, Vec3::Z, 2.5)
        );
        let depths = merge(&truth, &pred, Part::Depths).unwrap();
        assert_eq!(
            (
                depths.depth[0][0],
                depths.depth[1][0],
                depths.depth[2][0],
                depths.normal[0][0]
            ),
            (2.1, 2.4, 3.0, Vec3::Z)
        );
        assert_eq!(merge(&truth, &pred, Part::Geometry).unwrap().count(0), 4);
        let behind = merge(&truth, &pred, Part::Behind).unwrap();
        assert_eq!(
            (
                behind.normal[0][0],
                behind.depth[0][0],
                behind.normal[1][0],
                behind.depth[1][0]
            ),
            (Vec3::Z, 2.0, -tilted, 2.4)
        );
        assert_eq!((behind.normal[2][0], behind.depth[2][0]), (Vec3::Z, 3.0));
    }

    #[test]
    fn a_tilt_turns_the_first_normal_by_its_angle_only() {
        let n = Vec3::new(0.3, -0.2, 0.9).normalize();
        let truth = stack(&[2.0, 2.5], n);
        let t = merge(&truth, &Layers::empty(1, 1, 4), Part::Tilt(4.0)).unwrap();
        assert!(
            (t.normal[0][0].dot(n).acos().to_degrees() - 4.0).abs() < 1e-3,
            "{:?}",
            t.normal[0][0]
        );
        assert_eq!((t.normal[1][0], t.depth[0][0]), (-n, 2.0));
        assert!(Part::parse("tilt:100").is_err() && Part::parse("tilt:x").is_err());
        assert_eq!(Part::parse("tilt:2").unwrap(), Part::Tilt(2.0));
        let all = merge(
            &truth,
            &Layers::empty(1, 1, 4),
            Part::parse("tilt-all:4").unwrap(),
        )
        .unwrap();
        assert!(
            (all.normal[1][0].dot(-n).acos().to_degrees() - 4.0).abs() < 1e-3,
            "{:?}",
            all.normal[1][0]
        );
    }

    #[test]
    fn depths_stay_increasing_when_the_prediction_lies_behind_the_truth() {
        let truth = stack(&[2.0, 2.05, 3.0, 3.5], Vec3::Z);
        let pred = stack(&[2.0, 3.2], Vec3::Z);
        let m = merge(&truth, &pred, Part::Depths).unwrap();
        assert_eq!(m.depth[1][0], 3.2);
        assert!(
            m.depth[2][0] > m.depth[1][0] && m.depth[3][0] > m.depth[2][0],
            "{:?}",
            m.depth
        );
    }
}
