//! The fitted glass as something the tracer can intersect: an outer [`Profile`] (radius
//! against height about a vertical axis) and what is inside it ([`Inside`]: solid, hollow with
//! a wall and a floor, or a ring) make one closed cross-section (`Solid::section`), which
//! [`Revolved`] intersects in closed form, one cone frustum per profile edge. No mesh is built
//! to fit or to trace, so trying another inside costs nothing but its rays, and no facet can
//! show at any output size; [`Solid::mesh`] makes the watertight mesh for export.
//!
//! Normals are smooth: each profile vertex has the mean of its two edges' normals, unless the
//! edges meet at a corner (more than `CORNER_DEG` apart, the rim's top, a floor), and each
//! edge interpolates between its ends, as a smooth mesh's vertex normals do.

use crate::trace::mesh::Mesh;
use crate::trace::shape::{Hit, Shape};
use glam::{Vec2, Vec3};

/// Profile edges whose normals differ by more than this meet at a sharp corner.
pub(crate) const CORNER_DEG: f32 = 30.0;

/// The outer surface: radius `r[k]` at height `y[k]` (world units, ascending), about the
/// vertical axis through `(axis.x, ·, axis.y)` (world x and z). `y[0]` is the base, the last
/// height the rim; the solid is closed by flat discs there.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    pub axis: Vec2,
    pub y: Vec<f32>,
    pub r: Vec<f32>,
}

impl Profile {
    /// The radius at height `y`, linear between the samples, held past the ends.
    pub(crate) fn radius_at(&self, y: f32) -> f32 {
        let n = self.y.len();
        if y <= self.y[0] {
            return self.r[0];
        }
        if y >= self.y[n - 1] {
            return self.r[n - 1];
        }
        let k = self.y.partition_point(|&v| v <= y).clamp(1, n - 1);
        let (y0, y1) = (self.y[k - 1], self.y[k]);
        let s = if y1 > y0 { (y - y0) / (y1 - y0) } else { 0.0 };
        self.r[k - 1] + s * (self.r[k] - self.r[k - 1])
    }

    pub fn height(&self) -> f32 {
        self.y[self.y.len() - 1] - self.y[0]
    }

    pub fn max_radius(&self) -> f32 {
        self.r.iter().copied().fold(0.0, f32::max)
    }
}

/// What fills the outer surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inside {
    /// Glass all through (a paperweight, a solid figure of revolution).
    Solid,
    /// A vessel open at the rim: the wall is `wall` thick (measured across, as a lathe cuts it)
    /// down to a floor `floor` above the base; below the floor, and wherever the outside is
    /// narrower than about the wall (a stem), glass all through.
    Hollow { wall: f32, floor: f32 },
    /// A ring (a torus): the cross-section is the outer profile mirrored about the radius
    /// `centre`, so the hole's radius at height `y` is `2·centre − r(y)`.
    Ring { centre: f32 },
}

/// An outer profile with its inside.
#[derive(Debug, Clone, PartialEq)]
pub struct Solid {
    pub profile: Profile,
    pub inside: Inside,
}

impl Solid {
    /// The closed cross-section in the (ρ, y) half-plane, counter-clockwise (the glass on the
    /// left of each edge). Edges along the axis are left out: they bound no surface.
    pub(crate) fn section(&self) -> Vec<Vec2> {
        let p = &self.profile;
        let n = p.y.len();
        let outer: Vec<Vec2> = (0..n).map(|k| Vec2::new(p.r[k].max(0.0), p.y[k])).collect();
        let (y0, yn) = (p.y[0], p.y[n - 1]);
        let mut pts = Vec::with_capacity(2 * n + 4);
        match self.inside {
            Inside::Solid => {
                pts.push(Vec2::new(0.0, y0));
                pts.extend(&outer);
                pts.push(Vec2::new(0.0, yn));
            }
            Inside::Hollow { wall, floor } => {
                pts.push(Vec2::new(0.0, y0));
                pts.extend(&outer);
                // The inner wall from the rim down, while there is room for it above the
                // floor: a stem narrower than the wall stays solid.
                let floor_y = y0 + floor.max(0.0);
                let mut inner = Vec::new();
                for k in (0..n).rev() {
                    let ri = p.r[k] - wall;
                    if p.y[k] <= floor_y || ri < 0.5 * wall {
                        break;
                    }
                    inner.push(Vec2::new(ri, p.y[k]));
                }
                match inner.last().copied() {
                    // No room for a cavity: it is solid.
                    None => pts.push(Vec2::new(0.0, yn)),
                    Some(last) => {
                        // The floor: where the wall stopped, or at `floor` between samples.
                        let fy = floor_y.max(p.y[0]).min(last.y);
                        let fr = (p.radius_at(fy) - wall)
                            .max(0.5 * wall)
                            .min(last.x.max(0.5 * wall));
                        pts.extend(&inner);
                        if fy < last.y {
                            pts.push(Vec2::new(fr, fy));
                        }
                        pts.push(Vec2::new(0.0, fy));
                    }
                }
            }
            Inside::Ring { centre } => {
                pts.extend(&outer);
                pts.extend(
                    outer
                        .iter()
                        .rev()
                        .map(|q| Vec2::new((2.0 * centre - q.x).clamp(0.0, q.x), q.y)),
                );
            }
        }
        pts.dedup_by(|a, b| (*a - *b).length() < 1e-7);
        pts
    }

    /// The solid as a [`Shape`], in world space.
    pub fn shape(&self) -> Revolved {
        Revolved::new(self.profile.axis, &self.section())
    }

    /// A watertight mesh with smooth outward normals, in world space, `segments` around
    /// (export: `tnvs mesh`; the tracer never needs it).
    pub fn mesh(&self, segments: usize) -> Mesh {
        let section = self.section();
        let mut m = crate::trace::revolve::revolve_loop(&section, segments);
        for v in &mut m.positions {
            v.x += self.profile.axis.x;
            v.z += self.profile.axis.y;
        }
        m
    }
}

/// One profile edge, a cone frustum once revolved: its ends and the smooth normals there.
#[derive(Debug, Clone, Copy)]
struct Edge {
    a: Vec2,
    b: Vec2,
    na: Vec2,
    nb: Vec2,
}

/// A closed cross-section revolved about a vertical axis, intersected in closed form. Edges are
/// bucketed by height, so a ray tests only the edges in the heights it spans inside the
/// bounding cylinder.
#[derive(Debug, Clone)]
pub struct Revolved {
    axis: Vec2,
    edges: Vec<Edge>,
    buckets: Vec<Vec<u32>>,
    y_lo: f32,
    y_hi: f32,
    r_max: f32,
}

impl Revolved {
    const BUCKETS: usize = 64;

    /// `section` counter-clockwise in (ρ, y), closed (the last point joins the first).
    pub(crate) fn new(axis: Vec2, section: &[Vec2]) -> Self {
        let m = section.len();
        let on_axis = |p: Vec2| p.x.abs() < 1e-7;
        // Outward normal of each edge: right of the walking direction on a CCW loop.
        let normal = |a: Vec2, b: Vec2| {
            let e = (b - a).normalize_or_zero();
            Vec2::new(e.y, -e.x)
        };
        let en: Vec<Vec2> = (0..m)
            .map(|k| normal(section[k], section[(k + 1) % m]))
            .collect();
        let cos_corner = CORNER_DEG.to_radians().cos();
        let mut edges = Vec::new();
        for k in 0..m {
            let (a, b) = (section[k], section[(k + 1) % m]);
            if (on_axis(a) && on_axis(b)) || (b - a).length() < 1e-7 {
                continue;
            }
            let prev = en[(k + m - 1) % m];
            let next = en[(k + 1) % m];
            let smooth = |other: Vec2| {
                if other.dot(en[k]) >= cos_corner {
                    (other + en[k]).normalize_or_zero()
                } else {
                    en[k]
                }
            };
            edges.push(Edge {
                a,
                b,
                na: smooth(prev),
                nb: smooth(next),
            });
        }
        let y_lo = section.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
        let y_hi = section
            .iter()
            .map(|p| p.y)
            .fold(f32::NEG_INFINITY, f32::max);
        let r_max = section.iter().map(|p| p.x).fold(0.0, f32::max);
        let mut buckets = vec![Vec::new(); Self::BUCKETS];
        let span = (y_hi - y_lo).max(1e-6);
        let bucket =
            |y: f32| (((y - y_lo) / span * Self::BUCKETS as f32) as usize).min(Self::BUCKETS - 1);
        for (i, e) in edges.iter().enumerate() {
            for b in &mut buckets[bucket(e.a.y.min(e.b.y))..=bucket(e.a.y.max(e.b.y))] {
                b.push(i as u32);
            }
        }
        Revolved {
            axis,
            edges,
            buckets,
            y_lo,
            y_hi,
            r_max,
        }
    }

    fn bucket(&self, y: f32) -> usize {
        let span = (self.y_hi - self.y_lo).max(1e-6);
        (((y - self.y_lo) / span * Self::BUCKETS as f32).max(0.0) as usize).min(Self::BUCKETS - 1)
    }

    /// The nearest crossing of edge `e` by the ray (axis-relative origin `(ox, oy, oz)`) with
    /// `t_min < t < t_best`: its distance and the height on the edge, as a fraction from `a`.
    fn edge_hit(
        e: &Edge,
        ox: f32,
        oy: f32,
        oz: f32,
        d: Vec3,
        t_min: f32,
        t_best: f32,
    ) -> Option<(f32, f32)> {
        let dy_e = e.b.y - e.a.y;
        if dy_e.abs() < 1e-9 {
            // A flat ring (a floor, a rim, a base): the plane y = a.y between the radii.
            if d.y.abs() < 1e-12 {
                return None;
            }
            let t = (e.a.y - oy) / d.y;
            if t <= t_min || t >= t_best {
                return None;
            }
            let (qx, qz) = (ox + t * d.x, oz + t * d.z);
            let rho = (qx * qx + qz * qz).sqrt();
            let (lo, hi) = (e.a.x.min(e.b.x), e.a.x.max(e.b.x));
            if rho < lo || rho > hi {
                return None;
            }
            let s = if (e.b.x - e.a.x).abs() > 1e-9 {
                (rho - e.a.x) / (e.b.x - e.a.x)
            } else {
                0.5
            };
            return Some((t, s));
        }
        // ρ = c0 + k·y along the edge; on the ray ρ(t)² = (g + h t)².
        let k = (e.b.x - e.a.x) / dy_e;
        let g = e.a.x + k * (oy - e.a.y);
        let h = k * d.y;
        let qa = d.x * d.x + d.z * d.z - h * h;
        let qb = 2.0 * (ox * d.x + oz * d.z - g * h);
        let qc = ox * ox + oz * oz - g * g;
        let mut roots = [f32::NAN; 2];
        if qa.abs() < 1e-9 {
            if qb.abs() > 1e-12 {
                roots[0] = -qc / qb;
            }
        } else {
            let disc = qb * qb - 4.0 * qa * qc;
            if disc < 0.0 {
                return None;
            }
            // The stable form: no cancellation between −b and √disc.
            let q = -0.5 * (qb + qb.signum() * disc.sqrt());
            roots = [q / qa, if q != 0.0 { qc / q } else { f32::NAN }];
        }
        let mut best: Option<(f32, f32)> = None;
        for t in roots {
            if !(t > t_min && t < best.map_or(t_best, |b| b.0)) {
                continue;
            }
            let y = oy + t * d.y;
            let s = (y - e.a.y) / dy_e;
            // On the edge, and on the cone's nappe with ρ ≥ 0.
            if (-1e-6..=1.0 + 1e-6).contains(&s) && g + h * t >= -1e-6 {
                best = Some((t, s.clamp(0.0, 1.0)));
            }
        }
        best
    }
}

impl Shape for Revolved {
    fn intersect(&self, o: Vec3, d: Vec3, t_min: f32) -> Option<Hit> {
        let (ox, oy, oz) = (o.x - self.axis.x, o.y, o.z - self.axis.y);
        // The span of t inside the bounding cylinder ρ ≤ r_max, then the heights it covers.
        let a = d.x * d.x + d.z * d.z;
        let b = ox * d.x + oz * d.z;
        let c = ox * ox + oz * oz - self.r_max * self.r_max * (1.0 + 1e-5);
        let (mut t0, mut t1) = (t_min, f32::INFINITY);
        if a > 1e-12 {
            let disc = b * b - a * c;
            if disc < 0.0 {
                return None;
            }
            let s = disc.sqrt();
            t0 = t0.max((-b - s) / a);
            t1 = (-b + s) / a;
        } else if c > 0.0 {
            return None;
        }
        // And within the solid's heights.
        if d.y.abs() > 1e-12 {
            let (ta, tb) = ((self.y_lo - oy) / d.y, (self.y_hi - oy) / d.y);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        } else if oy < self.y_lo || oy > self.y_hi {
            return None;
        }
        if t1 < t0 {
            return None;
        }
        let (ya, yb) = (oy + t0 * d.y, oy + t1.min(t0 + 1e6) * d.y);
        let (ba, bb) = (self.bucket(ya.min(yb)), self.bucket(ya.max(yb)));
        let mut best: Option<(f32, usize, f32)> = None;
        let mut test = |bucket: &[u32]| {
            for &i in bucket {
                let e = &self.edges[i as usize];
                let t_best = best.map_or(f32::INFINITY, |b| b.0);
                if let Some((t, s)) = Self::edge_hit(e, ox, oy, oz, d, t_min, t_best) {
                    best = Some((t, i as usize, s));
                }
            }
            best.map_or(f32::INFINITY, |b| b.0)
        };
        // The buckets in the order the ray crosses them. A crossing in a later bucket lies
        // past the height where the ray leaves this one, so once the nearest crossing found is
        // nearer than that (with a margin for the rounding of the bucket's bounds), the rest
        // cannot hold a nearer one: a ray rising or falling through a tall glass (inside it,
        // after a reflection) stops a few buckets on, not at the far end.
        if d.y.abs() > 1e-6 && ba < bb {
            let edge_y = |k: usize| {
                self.y_lo + (self.y_hi - self.y_lo).max(1e-6) * k as f32 / Self::BUCKETS as f32
            };
            let leaves = |k: usize| {
                let y = if d.y > 0.0 { edge_y(k + 1) } else { edge_y(k) };
                (y - oy) / d.y
            };
            let order: &mut dyn Iterator<Item = usize> = if d.y > 0.0 {
                &mut (ba..=bb)
            } else {
                &mut (ba..=bb).rev()
            };
            for k in order {
                let t_best = test(&self.buckets[k]);
                if t_best < leaves(k) * (1.0 - 1e-4) - 1e-5 {
                    break;
                }
            }
        } else {
            for bucket in &self.buckets[ba..=bb] {
                test(bucket);
            }
        }
        let (t, i, s) = best?;
        let e = &self.edges[i];
        let n2 = (e.na + s * (e.nb - e.na)).normalize_or_zero();
        let (qx, qz) = (ox + t * d.x, oz + t * d.z);
        let rho = (qx * qx + qz * qz).sqrt();
        let (ux, uz) = if rho > 1e-9 {
            (qx / rho, qz / rho)
        } else {
            (0.0, 0.0)
        };
        let normal = Vec3::new(n2.x * ux, n2.y, n2.x * uz)
            .try_normalize()
            .unwrap_or(Vec3::new(0.0, n2.y.signum(), 0.0));
        Some(Hit { t, normal })
    }

    fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let r = self.r_max * 1.0001;
        Some((
            Vec3::new(self.axis.x - r, self.y_lo, self.axis.y - r),
            Vec3::new(self.axis.x + r, self.y_hi, self.axis.y + r),
        ))
    }
}

#[cfg(test)]
mod tests;
