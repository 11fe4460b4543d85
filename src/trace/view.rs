//! One ground-truth view: every layer the project's normal-map file carries for a traced
//! scene (docs/design.md conventions, issue "Ground-truth synthesizer"):
//!
//! - `R G B`: full dielectric paths (`super::path::radiance`); on the object's silhouette
//!   (pixels whose centre ray and a neighbour's disagree about hitting it) averaged over `spp`
//!   sub-pixel samples (an R2 low-discrepancy pattern, rotated per pixel by a hash of the
//!   pixel: deterministic, no shared random state), elsewhere one sample at the centre;
//! - `mask.Y`: coverage, the fraction of those samples that hit the object;
//! - `N1.*`, `N2.*`, `tir.Y`: from the pixel-centre ray (the rendering layer models one pair
//!   of normals per pixel), in the view's camera space;
//! - `twobounce.R/G/B`: what the rendering layer models — reflection at the first hit plus the
//!   two refractions — on the pixel-centre ray, blended by coverage with the centre ray's
//!   background exactly as the rendering layer blends, so that running the rendering layer on
//!   this file's own `N1`/`N2`/`mask` reproduces it.
//!
//! The centre-ray pass that runs first (every pixel's centre hit, culled by the shape's
//! bounds) is the child module `centre`.

mod centre;

use super::path::{radiance, radiance_known, two_bounce_known, Known, TraceParams};
use super::shape::Hit;
use super::shape::Shape;
use crate::camera::Camera;
use crate::envmap::EnvMap;
use crate::normals::NormalMaps;
use anyhow::{ensure, Result};
use centre::centre_hits;

/// All layers of one traced view (RGB planes interleaved, row-major).
#[derive(Debug, Clone)]
pub struct ViewLayers {
    pub normals: NormalMaps,
    pub rgb: Vec<f32>,
    pub twobounce: Vec<f32>,
    pub tir: Vec<f32>,
    /// Rays cast for the `R G B` layer (every segment of every path).
    pub rays: u64,
}

/// A hash of the pixel index → [0, 1)², the rotation of that pixel's sample pattern.
fn pixel_rotation(k: usize) -> (f32, f32) {
    let mut x = (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    x ^= x >> 31;
    x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x ^= x >> 29;
    (
        (x >> 40) as f32 / (1u64 << 24) as f32,
        ((x >> 16) & 0xff_ffff) as f32 / (1u64 << 24) as f32,
    )
}

/// Sample `s` of the R2 sequence, rotated by `rot`: a point in [0, 1)².
pub(crate) fn r2(s: usize, rot: (f32, f32)) -> (f32, f32) {
    // 1/g and 1/g² for the plastic number g (Roberts' R2 sequence).
    const A1: f64 = 0.754_877_666_246_692_8;
    const A2: f64 = 0.569_840_290_998_053_2;
    let x = (rot.0 as f64 + 0.5 + A1 * s as f64).fract() as f32;
    let y = (rot.1 as f64 + 0.5 + A2 * s as f64).fract() as f32;
    (x, y)
}

/// The part of a camera's frame that is traced: window pixel (i, j) spans the frame positions
/// `x0 + [i, i+1)·scale`, `y0 + [j, j+1)·scale` (frame pixels, continuous). The whole frame is
/// `x0 = y0 = 0`, `scale = 1`; a dataset crop is a square around the object sampled at the
/// network's resolution, so only what training reads is traced (docs/design.md "Pipeline", "The ground-truth synthesizer").
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Window {
    pub x0: f32,
    pub y0: f32,
    pub scale: f32,
    pub width: usize,
    pub height: usize,
}

impl Window {
    /// The whole frame of `camera`, one window pixel per frame pixel.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn full(camera: &Camera) -> Self {
        Window {
            x0: 0.0,
            y0: 0.0,
            scale: 1.0,
            width: camera.width,
            height: camera.height,
        }
    }

    /// The world direction through window position (x, y) (window pixels, continuous).
    pub(crate) fn ray(&self, camera: &Camera, x: f32, y: f32) -> glam::Vec3 {
        camera.to_world(camera.ray_cam_at(self.x0 + x * self.scale, self.y0 + y * self.scale))
    }
}

/// Traces one view of `shape` seen by `camera` in `env`, on `threads` threads (0 = all),
/// supersampling silhouette pixels only.
pub fn render_view(
    shape: &dyn Shape,
    camera: &Camera,
    env: &EnvMap,
    p: &TraceParams,
    spp: usize,
    threads: usize,
) -> ViewLayers {
    render_view_sampled(shape, camera, env, p, spp, threads, false)
}

/// [`render_view`], supersampling every pixel when `everywhere` (reference images: the
/// refraction inside the object has detail finer than a pixel too).
pub fn render_view_sampled(
    shape: &dyn Shape,
    camera: &Camera,
    env: &EnvMap,
    p: &TraceParams,
    spp: usize,
    threads: usize,
    everywhere: bool,
) -> ViewLayers {
    render_window(
        shape,
        camera,
        &Window::full(camera),
        env,
        p,
        spp,
        threads,
        everywhere,
    )
}

/// What a traced view computes besides its radiance.
#[derive(Debug, Clone, Copy)]
enum Outputs<'a> {
    /// Every layer of [`ViewLayers`] (ground truth).
    All,
    /// `rgb` and `rays` only (a clip's frames): no two-bounce path, no normals, no TIR map,
    /// which saves their shading and the background lookup they take. With a background
    /// (interleaved RGB of the whole window), pixels off the silhouette whose centre ray
    /// misses take it instead of a traced lookup.
    Radiance(Option<&'a [f32]>),
}

/// [`render_view_sampled`] over a window of the frame (see [`Window`]).
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn render_window(
    shape: &dyn Shape,
    camera: &Camera,
    win: &Window,
    env: &EnvMap,
    p: &TraceParams,
    spp: usize,
    threads: usize,
    everywhere: bool,
) -> ViewLayers {
    render_window_with(
        shape,
        camera,
        win,
        env,
        p,
        spp,
        threads,
        everywhere,
        Outputs::All,
    )
}

/// The radiance of a whole frame (`rgb`, interleaved), silhouette pixels at `spp` samples:
/// [`render_view`]'s `rgb` to the bit, without the other layers (`normals` is 0×0,
/// `twobounce` and `tir` are empty).
#[cfg(any(test, feature = "internals"))]
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn render_radiance(
    shape: &dyn Shape,
    camera: &Camera,
    env: &EnvMap,
    p: &TraceParams,
    spp: usize,
    threads: usize,
) -> ViewLayers {
    render_window_with(
        shape,
        camera,
        &Window::full(camera),
        env,
        p,
        spp,
        threads,
        false,
        Outputs::Radiance(None),
    )
}

/// [`render_radiance`] over a background already computed for the whole frame (interleaved
/// RGB, unscaled radiance: the rendering layer's, which shades a lane of background pixels in
/// SIMD for a tenth of what tracing their rays costs): pixels off the object's silhouette
/// whose centre ray misses it take their background value; the others are traced. The same
/// frame as [`render_radiance`] wherever the two lookups of the environment agree (both
/// polynomial, ≤ 6e-7 rad).
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn render_radiance_over(
    shape: &dyn Shape,
    camera: &Camera,
    env: &EnvMap,
    p: &TraceParams,
    spp: usize,
    threads: usize,
    background: &[f32],
) -> Result<ViewLayers> {
    let n = camera.width * camera.height * 3;
    ensure!(
        background.len() == n,
        "internal: a background of {} values for a {}×{} frame",
        background.len(),
        camera.width,
        camera.height
    );
    Ok(render_window_with(
        shape,
        camera,
        &Window::full(camera),
        env,
        p,
        spp,
        threads,
        false,
        Outputs::Radiance(Some(background)),
    ))
}

#[allow(clippy::too_many_arguments)]
fn render_window_with(
    shape: &dyn Shape,
    camera: &Camera,
    win: &Window,
    env: &EnvMap,
    p: &TraceParams,
    spp: usize,
    threads: usize,
    everywhere: bool,
    outputs: Outputs,
) -> ViewLayers {
    let (w, h) = (win.width, win.height);
    let spp = spp.max(1);
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    // Which pixel centres see the object: pixels on a silhouette (any of their eight
    // neighbours differs) get `spp` samples, the others one at their centre.
    let hits = centre_hits(shape, camera, win, threads);
    let hit: Vec<bool> = hits.iter().map(Option::is_some).collect();
    let hits = &hits;
    let edge = |i: usize, j: usize| {
        if everywhere {
            return true;
        }
        let c = hit[j * w + i];
        (j.saturating_sub(1)..(j + 2).min(h))
            .any(|y| (i.saturating_sub(1)..(i + 2).min(w)).any(|x| hit[y * w + x] != c))
    };
    let edge = &edge;
    // Each row is computed independently; rows are dealt to threads in interleaved order.
    let rows: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads.min(h))
            .map(|t| {
                s.spawn(move || {
                    (t..h)
                        .step_by(threads)
                        .map(|j| {
                            (
                                j,
                                trace_row(
                                    shape,
                                    camera,
                                    win,
                                    env,
                                    p,
                                    spp,
                                    j,
                                    edge,
                                    &hits[j * w..(j + 1) * w],
                                    outputs,
                                ),
                            )
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a tracing thread panicked"))
            .collect()
    });
    // A radiance-only frame allocates only its radiance: the other layers of a 480×360 frame
    // are 7.6 MB of zeroed memory that nothing reads.
    let all = matches!(outputs, Outputs::All);
    let (wa, ha) = if all { (w, h) } else { (0, 0) };
    let mut out = ViewLayers {
        normals: NormalMaps::background(wa, ha),
        rgb: vec![0.0; w * h * 3],
        twobounce: vec![0.0; wa * ha * 3],
        tir: vec![0.0; wa * ha],
        rays: 0,
    };
    for (j, row) in rows {
        for (i, px) in row.into_iter().enumerate() {
            let k = j * w + i;
            out.rgb[3 * k..3 * k + 3].copy_from_slice(&px.rgb);
            out.rays += px.rays as u64;
            if all {
                out.normals.set(i, j, px.n1, px.n2, px.coverage);
                out.twobounce[3 * k..3 * k + 3].copy_from_slice(&px.twobounce);
                out.tir[k] = px.tir as u8 as f32;
            }
        }
    }
    out
}

struct Pixel {
    n1: glam::Vec3,
    n2: glam::Vec3,
    coverage: f32,
    rgb: [f32; 3],
    twobounce: [f32; 3],
    tir: bool,
    rays: u32,
}

#[allow(clippy::too_many_arguments)]
fn trace_row(
    shape: &dyn Shape,
    cam: &Camera,
    win: &Window,
    env: &EnvMap,
    p: &TraceParams,
    spp: usize,
    j: usize,
    edge: &dyn Fn(usize, usize) -> bool,
    centre_hits: &[Option<Hit>],
    outputs: Outputs,
) -> Vec<Pixel> {
    (0..win.width)
        .map(|i| {
            let o = cam.eye;
            let spp = if edge(i, j) { spp } else { 1 };
            if let (Outputs::Radiance(Some(bg)), 1, None) = (outputs, spp, centre_hits[i]) {
                // Background given by the caller: nothing to trace (its one ray is counted).
                let k = 3 * (j * win.width + i);
                let rgb = [bg[k], bg[k + 1], bg[k + 2]];
                return Pixel {
                    n1: glam::Vec3::ZERO,
                    n2: glam::Vec3::ZERO,
                    coverage: 0.0,
                    rgb,
                    twobounce: [0.0; 3],
                    tir: false,
                    rays: 1,
                };
            }
            let rot = pixel_rotation(j * win.width + i);
            let (mut rgb, mut hits, mut rays) = ([0.0_f32; 3], 0usize, 0u32);
            // The pixel-centre ray's two-bounce path first: its intersections (and the hit
            // map's) are the first two segments of the centre sample's full path too.
            let d = win.ray(cam, i as f32 + 0.5, j as f32 + 0.5);
            let (tb, refracted) = match outputs {
                Outputs::All => two_bounce_known(shape, env, o, d, p, centre_hits[i]),
                Outputs::Radiance(_) => (None, None),
            };
            for s in 0..spp {
                // One sample sits at the pixel centre; a silhouette pixel's spread over it.
                let (l, n) = if spp == 1 {
                    radiance_known(
                        shape,
                        env,
                        o,
                        d,
                        p,
                        Known {
                            first: Some(centre_hits[i]),
                            refracted,
                        },
                    )
                } else {
                    let (sx, sy) = r2(s, rot);
                    radiance(shape, env, o, win.ray(cam, i as f32 + sx, j as f32 + sy), p)
                };
                // A path that met the object cast more than its first ray.
                hits += (n > 1) as usize;
                rays += n;
                for c in 0..3 {
                    rgb[c] += l[c] / spp as f32;
                }
            }
            let coverage = hits as f32 / spp as f32;
            if !matches!(outputs, Outputs::All) {
                return Pixel {
                    n1: glam::Vec3::ZERO,
                    n2: glam::Vec3::ZERO,
                    coverage,
                    rgb,
                    twobounce: [0.0; 3],
                    tir: false,
                    rays,
                };
            }
            let bg = env.lookup(p.level, d);
            match tb {
                Some(tb) if coverage > 0.0 => {
                    let twobounce =
                        [0, 1, 2].map(|c| coverage * tb.radiance[c] + (1.0 - coverage) * bg[c]);
                    Pixel {
                        n1: cam.to_camera(tb.n1),
                        n2: cam.to_camera(tb.n2),
                        coverage,
                        rgb,
                        twobounce,
                        tir: tb.tir,
                        rays,
                    }
                }
                // The centre ray misses: the rendering layer sees background normals here.
                _ => Pixel {
                    n1: glam::Vec3::ZERO,
                    n2: glam::Vec3::ZERO,
                    coverage,
                    rgb,
                    twobounce: bg,
                    tir: false,
                    rays,
                },
            }
        })
        .collect()
}
