//! Dielectric path tracing with Fresnel-weighted splitting: at every interface both the
//! reflected and the refracted ray are followed (the refracted one unless there is total
//! internal reflection), each weighted by its Fresnel factor, until the accumulated weight
//! falls below [`TraceParams::min_weight`] or the depth reaches [`TraceParams::max_depth`];
//! rays that leave the object read the environment map, and so does a path cut at the depth
//! limit (along its last direction). The result is deterministic (no random numbers). What a
//! branch under the threshold does is [`Faint`]: dropped (ground truth: only the pruned faint
//! branches lose energy, which the white-environment tests bound), or read from the
//! environment along its direction without being traced further (the product's layered
//! frames: no energy lost, a few rays per pixel instead of a tree, measured against full
//! paths in `research/examples/layer_ceiling/`). Escaping rays read the map through
//! `EnvMap::lookup_fast` (polynomial angles, ≤ 6e-7 rad from libm's): libm's `atan2f` and
//! `acosf` calls were 7 % of a traced frame's time.

use super::shape::{Hit, Shape};
use crate::envmap::EnvMap;
use crate::optics::{fresnel_dielectric, reflect, refract};
use glam::Vec3;

/// How deep and how faint paths are followed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceParams {
    pub ior: f32,
    /// Interfaces a path may cross or reflect at (≥ 10 for ground truth).
    pub max_depth: u32,
    /// Branches whose weight falls below this are dropped.
    pub min_weight: f32,
    /// Mip level of the environment map that escaping rays read.
    pub level: usize,
    /// What happens to a branch whose weight falls below `min_weight`.
    pub faint: Faint,
}

/// The fate of a branch too faint to trace.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Faint {
    /// Dropped, with its energy (the synthesizer's ground truth).
    #[default]
    Drop,
    /// Not traced, but its weight reads the environment along its direction, as a path cut at
    /// the depth limit does: exact for a reflection that leaves the object, the same
    /// approximation as the depth cut for one inside it.
    Environment,
}

/// Offset along the normal that keeps a new ray off the surface it leaves.
const EPS: f32 = 1e-4;

/// Radiance arriving along the world ray `o + t·d` (unit `d`, `o` outside the object), and
/// the number of rays the path tree cast.
pub(crate) fn radiance(
    shape: &dyn Shape,
    env: &EnvMap,
    o: Vec3,
    d: Vec3,
    p: &TraceParams,
) -> ([f32; 3], u32) {
    radiance_known(shape, env, o, d, p, Known::default())
}

/// Intersections already found for the first two segments of a path (the pixel-centre ray's
/// hit map and two-bounce path find them first): the tracer reuses them instead of casting
/// those rays again. `None` = not known, `Some(None)` = known to miss.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Known {
    /// The first ray's intersection.
    pub first: Option<Option<Hit>>,
    /// The intersection of the ray refracted into the object at the first hit.
    pub refracted: Option<Option<Hit>>,
}

/// [`radiance`] reusing intersections already found (same result, fewer rays cast).
pub(crate) fn radiance_known(
    shape: &dyn Shape,
    env: &EnvMap,
    o: Vec3,
    d: Vec3,
    p: &TraceParams,
    known: Known,
) -> ([f32; 3], u32) {
    let mut out = [0.0; 3];
    let mut rays = 0;
    let mut look = |w: f32, dir: Vec3| {
        let e = env.lookup_fast(p.level, dir);
        for c in 0..3 {
            out[c] += w * e[c];
        }
    };
    trace(shape, o, d, false, 0, 1.0, p, &mut look, &mut rays, known);
    (out, rays)
}

/// Where the light of the world ray `o + t·d` comes from: `emit(w, dir)` for every branch of
/// its path tree that leaves the object (or is cut at the depth limit, or, with
/// [`Faint::Environment`], is too faint to follow), with the branch's Fresnel weight and its
/// direction (not always of unit length), in the order [`radiance`] sums them. So
/// [`radiance`] is `Σ w · E(dir)`, and a scene whose environment turns (a solid of revolution
/// seen from another orbit angle, `src/revolution/lookup.rs`) is the same exits looked up in
/// the turned map. Returns the number of rays cast.
pub(crate) fn exits(
    shape: &dyn Shape,
    o: Vec3,
    d: Vec3,
    p: &TraceParams,
    mut emit: impl FnMut(f32, Vec3),
) -> u32 {
    let mut rays = 0;
    trace(
        shape,
        o,
        d,
        false,
        0,
        1.0,
        p,
        &mut emit,
        &mut rays,
        Known::default(),
    );
    rays
}

#[allow(clippy::too_many_arguments)]
fn trace<E: FnMut(f32, Vec3)>(
    shape: &dyn Shape,
    o: Vec3,
    d: Vec3,
    inside: bool,
    depth: u32,
    weight: f32,
    p: &TraceParams,
    emit: &mut E,
    rays: &mut u32,
    known: Known,
) {
    *rays += 1;
    // At the depth limit the ray reads the environment whether it hits or not, so it is not
    // intersected (a bottle's paths reach the clip's limit of 4 after its four walls: that
    // intersection was a sixth of the clip's rays).
    let hit = if depth >= p.max_depth {
        None
    } else {
        known.first.unwrap_or_else(|| shape.intersect(o, d, EPS))
    };
    let hit = match hit {
        Some(hit) => hit,
        // Escaped (from inside only through numerical error on a closed surface), or cut at
        // the depth limit: the weight still carried — mostly light trapped by total internal
        // reflection in thin walls, which in a real object leaves somewhere after many more
        // bounces — reads the environment along the ray instead of being lost.
        _ => {
            emit(weight, d);
            return;
        }
    };
    let x = o + hit.t * d;
    // The normal on the side the ray comes from, and the ratio of indices across. A mesh's
    // interpolated normal can tip past the ray near a silhouette: face it against the ray,
    // the rule the rendering layer applies to N1 and N2.
    let (n, eta) = if inside {
        (-hit.normal, p.ior)
    } else {
        (hit.normal, 1.0 / p.ior)
    };
    let n = face_against(n, d);
    let f = fresnel_dielectric(-d.dot(n), eta);
    let t = refract(d, n, eta);
    let f = if t.is_none() { 1.0 } else { f };
    let r = reflect(d, n);
    if weight * f >= p.min_weight {
        trace(
            shape,
            x + EPS * n,
            r.normalize(),
            inside,
            depth + 1,
            weight * f,
            p,
            emit,
            rays,
            Known::default(),
        );
    } else {
        faint(r, weight * f, p, emit);
    }
    if let Some(t) = t {
        if weight * (1.0 - f) >= p.min_weight {
            let known = Known {
                first: known.refracted,
                refracted: None,
            };
            trace(
                shape,
                x - EPS * n,
                t.normalize(),
                !inside,
                depth + 1,
                weight * (1.0 - f),
                p,
                emit,
                rays,
                known,
            );
        } else {
            faint(t, weight * (1.0 - f), p, emit);
        }
    }
}

/// A branch of weight `w` along `d` (not normalized: a dropped branch costs nothing, and the
/// lookup takes any length) too faint to trace (see [`Faint`]).
fn faint<E: FnMut(f32, Vec3)>(d: Vec3, w: f32, p: &TraceParams, emit: &mut E) {
    if p.faint == Faint::Environment && w > 0.0 {
        emit(w, d);
    }
}

/// `n` flipped if needed so that `n·d ≤ 0`.
fn face_against(n: Vec3, d: Vec3) -> Vec3 {
    if n.dot(d) > 0.0 {
        -n
    } else {
        n
    }
}

/// The first two interfaces of the ray, as the rendering layer models them.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TwoBounce {
    /// Outward normal at the first hit (faces the camera).
    pub n1: Vec3,
    /// Inward normal at the exit point of the refracted ray (docs/design.md "Normals").
    pub n2: Vec3,
    /// `F1·E(r) + (1 − F1)(1 − F2)·E(t2)`; `F1·E(r)` when the exit totally reflects.
    pub radiance: [f32; 3],
    /// Total internal reflection at the exit.
    pub tir: bool,
}

/// The two-bounce path of the world ray `o + t·d`, or `None` if it misses the object.
#[cfg(any(test, feature = "internals"))]
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn two_bounce(
    shape: &dyn Shape,
    env: &EnvMap,
    o: Vec3,
    d: Vec3,
    p: &TraceParams,
) -> Option<TwoBounce> {
    two_bounce_known(shape, env, o, d, p, shape.intersect(o, d, EPS)).0
}

/// [`two_bounce`] given the first ray's intersection `h1`; also returns the intersection of
/// the refracted ray (for [`Known::refracted`]), `None` when it was not cast.
pub(crate) fn two_bounce_known(
    shape: &dyn Shape,
    env: &EnvMap,
    o: Vec3,
    d: Vec3,
    p: &TraceParams,
    h1: Option<Hit>,
) -> (Option<TwoBounce>, Option<Option<Hit>>) {
    let Some(h1) = h1 else { return (None, None) };
    let x1 = o + h1.t * d;
    let n1 = face_against(h1.normal, d);
    let eta = 1.0 / p.ior;
    let f1 = fresnel_dielectric(-d.dot(n1), eta);
    let er = env.lookup(p.level, reflect(d, n1));
    let mut rad = er.map(|c| f1 * c);
    let Some(t1) = refract(d, n1, eta) else {
        return (None, None);
    };
    let t1 = t1.normalize();
    let h2 = shape.intersect(x1 - EPS * n1, t1, EPS);
    let Some(h2) = h2 else {
        return (None, Some(None));
    };
    let n2 = face_against(-h2.normal, t1);
    let tir = match refract(t1, n2, p.ior) {
        Some(t2) => {
            let f2 = fresnel_dielectric(-t1.dot(n2), p.ior);
            let et = env.lookup(p.level, t2);
            for c in 0..3 {
                rad[c] += (1.0 - f1) * (1.0 - f2) * et[c];
            }
            false
        }
        None => true,
    };
    (
        Some(TwoBounce {
            n1,
            n2,
            radiance: rad,
            tir,
        }),
        Some(Some(h2)),
    )
}
