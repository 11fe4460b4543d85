//! What the tracer can intersect. A [`Shape`] is closed and watertight, centred at the origin
//! and inside the unit sphere (docs/design.md "Frames"); intersections report the outward normal.

use glam::Vec3;

/// A ray–surface intersection: distance along the (unit) ray and the outward unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub normal: Vec3,
}

/// A closed surface.
pub trait Shape: Sync {
    /// The nearest intersection of `o + t·d` (unit `d`) with `t > t_min`.
    fn intersect(&self, o: Vec3, d: Vec3, t_min: f32) -> Option<Hit>;

    /// An axis-aligned box (lowest, highest corner) that holds the whole surface, where the
    /// shape knows one: a view then casts no ray at pixels whose ray cannot reach it.
    fn bounds(&self) -> Option<(Vec3, Vec3)> {
        None
    }
}

/// The unit sphere at the origin, intersected in closed form.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct UnitSphere;

impl Shape for UnitSphere {
    fn intersect(&self, o: Vec3, d: Vec3, t_min: f32) -> Option<Hit> {
        // |o + t d|² = 1 → t² + 2(o·d)t + |o|² − 1 = 0, solved in the stable form.
        let b = o.dot(d);
        let c = o.length_squared() - 1.0;
        let disc = b * b - c;
        if disc < 0.0 {
            return None;
        }
        let q = -b - b.signum() * disc.sqrt();
        let (t0, t1) = if q != 0.0 { (q, c / q) } else { (0.0, 0.0) };
        let (near, far) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
        let t = if near > t_min {
            near
        } else if far > t_min {
            far
        } else {
            return None;
        };
        Some(Hit {
            t,
            normal: (o + t * d).normalize(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_hits_from_outside_and_inside() {
        let h = UnitSphere
            .intersect(Vec3::new(0.0, 0.0, 3.0), Vec3::NEG_Z, 1e-4)
            .unwrap();
        assert!((h.t - 2.0).abs() < 1e-6 && (h.normal - Vec3::Z).length() < 1e-6);
        let h = UnitSphere.intersect(Vec3::ZERO, Vec3::X, 1e-4).unwrap();
        assert!((h.t - 1.0).abs() < 1e-6 && (h.normal - Vec3::X).length() < 1e-6);
        assert!(UnitSphere
            .intersect(Vec3::new(0.0, 2.0, 3.0), Vec3::NEG_Z, 1e-4)
            .is_none());
    }
}
