//! Trace once, look up per frame. A solid of revolution about the orbit's axis is the same
//! object from every orbit angle, so the frame at θ is the source view's with the environment
//! turned: every path traced once at the source view serves every frame. `ExitTable::trace`
//! follows each object pixel's path tree once (`spp` samples on the silhouette and on the
//! breaks in the paths inside it — an inner wall's edge, the onset of total internal
//! reflection —, one ray elsewhere) and keeps, per pixel, its exits — the Fresnel-weighted directions its light
//! leaves the glass along (`crate::trace::path::exits`), a sample that misses the glass being
//! one exit straight through — compressed to the `keep` heaviest, each dropped exit's weight
//! given to the kept one nearest its direction, so no light is lost. `ExitTable::shade` is
//! then `Σ w · E(R(θ)·d)` per pixel: environment lookups only, at any angle, in any map.

use crate::camera::Camera;
use crate::envmap::EnvMap;
use crate::normals::NormalMaps;
use crate::render::{render, Frame, RenderInputs, ShadeParams};
use crate::trace::path::{exits, Faint, TraceParams};
use crate::trace::shape::Shape;
use crate::trace::view::r2;
use glam::{Mat3, Vec3};

/// How a table's paths are traced: the ground truth's depth and a branch threshold low enough
/// to keep what a pixel's few heaviest exits carry (`docs/revolution.md`, "Samples and exits").
pub(crate) fn table_tracing(ior: f32) -> TraceParams {
    TraceParams {
        ior,
        max_depth: 16,
        min_weight: 0.005,
        level: 0,
        faint: Faint::Environment,
    }
}

/// Rays per pixel: on the glass's silhouette (where a neighbour's centre ray disagrees) and on
/// the breaks in its paths inside it (`edge`), and elsewhere inside it (`inside`), where
/// refraction detail finer than a pixel aliases with one ray.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Samples {
    pub edge: usize,
    pub inside: usize,
}

impl Samples {
    /// `n` rays in every pixel the glass touches.
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn everywhere(n: usize) -> Samples {
        Samples { edge: n, inside: n }
    }
}

/// The exits of every pixel the glass covers, at one camera and one IoR.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Debug, Clone)]
pub(crate) struct ExitTable {
    pub width: usize,
    pub height: usize,
    /// The pixels the glass covers (row-major index), ascending.
    pub pixels: Vec<u32>,
    /// `exits[offsets[k]..offsets[k + 1]]` are pixel k's: direction (source world) and weight.
    offsets: Vec<u32>,
    exits: Vec<[f32; 4]>,
    /// Rays cast to make it.
    pub rays: u64,
}

impl ExitTable {
    /// Traces `shape` from `camera` (the source view about the solid's axis): `spp.edge`
    /// samples in each pixel on the glass's silhouette, `spp.inside` in the others; where
    /// `spp.edge` is the more, a pixel inside whose exits break from a neighbour's is traced
    /// again with `spp.edge` (and twice the exits). At most `keep` exits kept per pixel.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn trace(
        shape: &dyn Shape,
        camera: &Camera,
        ior: f32,
        spp: Samples,
        keep: usize,
        threads: usize,
    ) -> ExitTable {
        Self::trace_breaks(shape, camera, ior, spp, keep, threads, true)
    }

    /// [`ExitTable::trace`], the breaks inside the silhouette traced again or not.
    fn trace_breaks(
        shape: &dyn Shape,
        camera: &Camera,
        ior: f32,
        spp: Samples,
        keep: usize,
        threads: usize,
        breaks: bool,
    ) -> ExitTable {
        let (w, h) = (camera.width, camera.height);
        let p = table_tracing(ior);
        let ray = |x: f32, y: f32| camera.to_world(camera.ray_cam_at(x, y));
        // The pixels whose rays can meet the glass: its bounds' projection, a pixel wider.
        let (x0, x1, y0, y1) = match shape.bounds() {
            Some((lo, hi)) => {
                let corners = (0..8).map(|k| {
                    Vec3::new(
                        if k & 1 == 0 { lo.x } else { hi.x },
                        if k & 2 == 0 { lo.y } else { hi.y },
                        if k & 4 == 0 { lo.z } else { hi.z },
                    )
                });
                let pts: Vec<(f32, f32)> = corners.filter_map(|c| camera.project(c)).collect();
                if pts.len() < 8 {
                    (0, w, 0, h)
                } else {
                    let f =
                        |a: f32, lo: usize, hi: usize| (a.max(lo as f32) as usize).clamp(lo, hi);
                    let (mut ax, mut bx, mut ay, mut by) = (
                        f32::INFINITY,
                        f32::NEG_INFINITY,
                        f32::INFINITY,
                        f32::NEG_INFINITY,
                    );
                    for (u, v) in pts {
                        (ax, bx, ay, by) = (ax.min(u), bx.max(u), ay.min(v), by.max(v));
                    }
                    (
                        f(ax - 1.0, 0, w),
                        f(bx + 2.0, 0, w),
                        f(ay - 1.0, 0, h),
                        f(by + 2.0, 0, h),
                    )
                }
            }
            None => (0, w, 0, h),
        };
        let (bw, bh) = (x1.saturating_sub(x0), y1.saturating_sub(y0));
        // Centre hits, one pixel of margin around the box, for the silhouette test.
        let centre_hit: Vec<bool> = (0..(bw + 2) * (bh + 2))
            .map(|q| {
                let (i, j) = (
                    (q % (bw + 2)) as i64 + x0 as i64 - 1,
                    (q / (bw + 2)) as i64 + y0 as i64 - 1,
                );
                i >= 0
                    && j >= 0
                    && (i as usize) < w
                    && (j as usize) < h
                    && shape
                        .intersect(camera.eye, ray(i as f32 + 0.5, j as f32 + 0.5), 1e-4)
                        .is_some()
            })
            .collect();
        // Pixel (i, j), one outside the box at most (the margin), saw the glass at its centre.
        let hit_at = |i: i64, j: i64| {
            centre_hit[(j + 1 - y0 as i64) as usize * (bw + 2) + (i + 1 - x0 as i64) as usize]
        };
        let pixels: Vec<usize> = (y0..y1)
            .flat_map(|j| (x0..x1).map(move |i| (i, j)))
            .map(|(i, j)| j * w + i)
            .collect();
        // `n` rays in pixel `px`, their exits compressed to `keep`; `None` when none met the glass.
        let sample = |px: usize, n: usize, keep: usize| {
            let (i, j) = (px % w, px / w);
            // A per-pixel rotation of the sequence, so neighbours do not share a pattern.
            let shift = r2(
                (px as u64).wrapping_mul(0x9e37_79b9) as usize % 4096,
                (0.0, 0.0),
            );
            let mut out: Vec<[f32; 4]> = Vec::new();
            let mut rays = 0u64;
            let mut any = false;
            for k in 0..n {
                let (ox, oy) = if n == 1 { (0.5, 0.5) } else { r2(k, shift) };
                let d = ray(i as f32 + ox, j as f32 + oy);
                let wt = 1.0 / n as f32;
                if shape.intersect(camera.eye, d, 1e-4).is_none() {
                    out.push([d.x, d.y, d.z, wt]);
                    continue;
                }
                any = true;
                rays += exits(shape, camera.eye, d, &p, |wgt, dir| {
                    let dir = dir.normalize_or_zero();
                    out.push([dir.x, dir.y, dir.z, wgt * wt]);
                }) as u64;
            }
            any.then(|| (px as u32, compress(out, keep), rays, n))
        };
        let mut per_pixel = super::par_map(&pixels, threads, |&px| {
            let (i, j) = (px % w, px / w);
            let centre = hit_at(i as i64, j as i64);
            let edge = NEIGHBOURS
                .iter()
                .any(|&(di, dj)| hit_at(i as i64 + di, j as i64 + dj) != centre);
            if !centre && !edge {
                return None;
            }
            let n = if edge {
                spp.edge.max(1)
            } else {
                spp.inside.max(1)
            };
            sample(px, n, keep)
        });
        // Inside the silhouette, the paths break too (a wall's inner edge, the onset of total
        // internal reflection): a pixel whose exits disagree with a neighbour's is given the
        // silhouette's rays.
        if breaks && spp.edge > spp.inside {
            // `pixels` (and `per_pixel`) are the box's, row by row.
            let at = |i: usize, j: usize| (j - y0) * bw + (i - x0);
            let cos_break = BREAK_RAD.cos();
            let disagrees = |q: usize| -> bool {
                let Some((px, ex, _, n)) = &per_pixel[q] else {
                    return false;
                };
                // Already traced with the silhouette's rays (or more): nothing to add.
                if *n >= spp.edge {
                    return false;
                }
                let (i, j) = (*px as usize % w, *px as usize / w);
                let mut near = NEIGHBOURS.iter().filter_map(|&(di, dj)| {
                    let (a, b) = (i as i64 + di, j as i64 + dj);
                    (a >= x0 as i64 && a < x1 as i64 && b >= y0 as i64 && b < y1 as i64)
                        .then(|| per_pixel[at(a as usize, b as usize)].as_ref())
                        .flatten()
                });
                near.any(|(_, other, _, _)| {
                    ex.iter().filter(|e| e[3] >= BREAK_WEIGHT).any(|e| {
                        let d = Vec3::new(e[0], e[1], e[2]);
                        other
                            .iter()
                            .map(|f| d.dot(Vec3::new(f[0], f[1], f[2])))
                            .fold(-1.0f32, f32::max)
                            < cos_break
                    })
                })
            };
            let qs: Vec<usize> = (0..per_pixel.len()).collect();
            let again: Vec<usize> = super::par_map(&qs, threads, |&q| disagrees(q))
                .into_iter()
                .enumerate()
                .filter_map(|(q, b)| b.then_some(q))
                .collect();
            // Their rays leave in more directions than one ray's: twice the exits.
            let redone =
                super::par_map(&again, threads, |&q| sample(pixels[q], spp.edge, 2 * keep));
            for (q, r) in again.into_iter().zip(redone) {
                per_pixel[q] = r;
            }
        }
        let mut table = ExitTable {
            width: w,
            height: h,
            pixels: Vec::new(),
            offsets: vec![0],
            exits: Vec::new(),
            rays: 0,
        };
        for (px, ex, rays, _) in per_pixel.into_iter().flatten() {
            table.pixels.push(px);
            table.exits.extend(ex);
            table.offsets.push(table.exits.len() as u32);
            table.rays += rays;
        }
        table
    }

    /// Exits kept, over all pixels.
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn exit_count(&self) -> usize {
        self.exits.len()
    }

    /// Writes the glass's pixels into `rgb` (the frame, interleaved linear RGB, its background
    /// already there): each pixel's exits looked up in `env` turned by `turn` (the view's
    /// rotation of source-world directions: the orbit camera's), times `exposure`, on `threads`
    /// threads (0: every core).
    pub(crate) fn shade(
        &self,
        env: &EnvMap,
        level: usize,
        turn: Mat3,
        exposure: f32,
        rgb: &mut [f32],
        threads: usize,
    ) {
        let (lvl, yaw_u, m) = (env.level(level), env.yaw_u(), turn.to_cols_array());
        // Runs of pixels, their exits contiguous: the kernel colours a run's exits in lanes,
        // then each pixel sums its own.
        let runs: Vec<usize> = (0..self.pixels.len()).step_by(SHADE_RUN).collect();
        let colours = super::par_map_from(&runs, threads, 2, |&k0| {
            let k1 = (k0 + SHADE_RUN).min(self.pixels.len());
            let (e0, e1) = (self.offsets[k0] as usize, self.offsets[k1] as usize);
            let mut c = vec![[0.0f32; 3]; e1 - e0];
            kernel::exit_colours(lvl, yaw_u, &m, &self.exits[e0..e1], &mut c);
            (k0..k1)
                .map(|k| {
                    let own = &c[self.offsets[k] as usize - e0..self.offsets[k + 1] as usize - e0];
                    own.iter()
                        .fold([0.0f32; 3], |a, e| [a[0] + e[0], a[1] + e[1], a[2] + e[2]])
                })
                .collect::<Vec<_>>()
        });
        for (&px, c) in self.pixels.iter().zip(colours.into_iter().flatten()) {
            let q = 3 * px as usize;
            for ch in 0..3 {
                rgb[q + ch] = c[ch] * exposure;
            }
        }
    }
}

impl ExitTable {
    /// The frame `camera` sees (a view on the orbit about the solid's axis; `source` is the
    /// table's camera, at 0°): the background from the rendering layer on `no_object` (the
    /// frame's size, all background; `None` makes one), the glass's pixels its exits looked up
    /// in `env` turned to the view.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn frame(
        &self,
        no_object: Option<&NormalMaps>,
        camera: &Camera,
        source: &Camera,
        env: &EnvMap,
        params: ShadeParams,
        threads: usize,
    ) -> anyhow::Result<Frame> {
        let mut frame = backdrop(no_object, camera, env, params, threads)?;
        self.shade_view(&mut frame, camera, source, env, params, threads);
        Ok(frame)
    }

    /// Draws the glass's pixels of the view `camera` into `frame` (its background already
    /// there, [`backdrop`]): [`ExitTable::frame`]'s second half.
    pub(crate) fn shade_view(
        &self,
        frame: &mut Frame,
        camera: &Camera,
        source: &Camera,
        env: &EnvMap,
        params: ShadeParams,
        threads: usize,
    ) {
        debug_assert_eq!((self.width, self.height), (source.width, source.height));
        // Source-world directions into this view's world: the orbit's turn about the axis.
        let turn = camera.to_world * source.to_world.transpose();
        self.shade(
            env,
            env.level_for_footprint(camera.pixel_footprint_rad()),
            turn,
            params.exposure(),
            &mut frame.rgb,
            threads,
        );
    }
}

/// The view's background from the rendering layer on `no_object` (the frame's size, all
/// background; `None` makes one): [`ExitTable::frame`]'s first half.
pub(crate) fn backdrop(
    no_object: Option<&NormalMaps>,
    camera: &Camera,
    env: &EnvMap,
    params: ShadeParams,
    threads: usize,
) -> anyhow::Result<Frame> {
    let made;
    let no_object = match no_object {
        Some(n) => n,
        None => {
            made = NormalMaps::background(camera.width, camera.height);
            &made
        }
    };
    let mut frame = Frame::new(camera.width, camera.height);
    render(
        &RenderInputs::new(no_object, camera, env, params),
        &mut frame,
        threads,
    )?;
    Ok(frame)
}

/// A pixel's four neighbours, as (column, row) steps: the silhouette and the breaks are both
/// where a pixel disagrees with one of them.
const NEIGHBOURS: [(i64, i64); 4] = [(0, -1), (0, 1), (-1, 0), (1, 0)];

/// A pixel one of whose exits of at least `BREAK_WEIGHT` is further than `BREAK_RAD` (radians)
/// from every exit of a neighbour is on a break in the paths (`docs/revolution.md`, "Samples
/// and exits": 0.05 and 0.15 re-trace about a third of a glass's pixels; 0.1 loses 0.1–0.4 dB,
/// and 2 or 3 rays there in place of 4 lose 0.3 or 0.1 dB).
const BREAK_RAD: f32 = 0.05;
const BREAK_WEIGHT: f32 = 0.15;

/// Exits closer than this (radians) are one: their lookups differ by under half a texel of
/// a 512-wide map.
const SAME_DIRECTION_RAD: f32 = 0.006;

/// A pixel's exits clustered by direction, heaviest first: each exit joins the kept one
/// within [`SAME_DIRECTION_RAD`] of it (their directions averaged by weight), or is kept on
/// its own while fewer than `keep` are, or else gives its weight to the nearest kept one. So
/// no light is lost, and the samples of a pixel whose paths leave alike cost one lookup.
fn compress(mut ex: Vec<[f32; 4]>, keep: usize) -> Vec<[f32; 4]> {
    ex.sort_by(|a, b| b[3].total_cmp(&a[3]));
    let cos_same = SAME_DIRECTION_RAD.cos();
    let keep = keep.max(1);
    // Kept: the weight-summed direction (its length is no weight) and the weight.
    let mut kept: Vec<(Vec3, f32)> = Vec::with_capacity(keep);
    for e in ex {
        let d = Vec3::new(e[0], e[1], e[2]);
        let nearest = kept
            .iter()
            .enumerate()
            .map(|(i, k)| (k.0.normalize_or_zero().dot(d), i))
            .max_by(|a, b| a.0.total_cmp(&b.0));
        match nearest {
            Some((dot, i)) if dot >= cos_same || kept.len() == keep => {
                kept[i].0 += e[3] * d;
                kept[i].1 += e[3];
            }
            _ => kept.push((e[3] * d, e[3])),
        }
    }
    kept.into_iter()
        .map(|(sum, w)| {
            let d = sum.normalize_or_zero();
            [d.x, d.y, d.z, w]
        })
        .collect()
}

/// Pixels a thread shades at a time: enough exits for whole lanes, few enough to balance.
const SHADE_RUN: usize = 512;

mod kernel;
#[cfg(test)]
mod tests;
