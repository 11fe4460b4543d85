//! The rendering layer (paper §3.4; docs/design.md "Optics"): normal maps + camera + environment
//! map → linear RGB image and the total-internal-reflection mask `M_err`.
//!
//! Per object pixel with camera ray `d`: reflect `d` at `N1` (`r`), refract it into the
//! object at `N1` (`t1`) and out at `N2` (`t2`), and shade
//! `I0 = F1·E(r) + (1 − F1)(1 − F2)·E(t2)` with exact Fresnel `F1`, `F2`. Background pixels
//! are `E(d)`; a pixel of coverage `m` is `m·I0 + (1 − m)·E(d)`. Everything is multiplied by
//! the exposure at the end.
//!
//! Robustness rules (each is tested):
//! - normals are renormalised; a normal of length² ≤ 1e-12, or with a NaN/Inf component, makes
//!   the pixel background, whatever its coverage; coverage is clamped to [0, 1], NaN → 0;
//! - a normal on the wrong side (`N1·d > 0`, `N2·t1 > 0`) is flipped to the side docs/design.md "Normals"
//!   defines rather than producing a ray that goes backwards;
//! - output is finite: NaN → 0, +Inf → `f32::MAX` (it can only come from an absurd exposure).
//!
//! **`M_err` pixels** (TIR at either interface; object pixels only). What they are shaded
//! with is [`TirShading`]: `Drop`, the paper's choice, keeps the reflection `F1·E(r)` and
//! drops the refracted term (no light is known to leave); `ReflectInside`, the default,
//! follows the internally reflected ray out as if it left the object there, with weight
//! `1 − F1`. Measured against full-path ray tracing (`cargo run --release -p tnvs-research
//! --example synth_report`), `ReflectInside` is closer in every shape family, by 2.0 dB of masked PSNR
//! on average (`docs/experiments/2026-12-rendering-layer.md`,
//! "How far two bounces are from a real glass object").
//!
//! The work is split into bands of rows (`TILE_ROWS`) pulled by scoped worker threads; the
//! kernel ([`lanes`]) shades `lanes::LANES` pixels at a time in structure-of-arrays form so
//! the compiler emits SIMD code; it allocates nothing per pixel. Every pixel is computed from
//! its own inputs only, so the bytes do not depend on the thread count.

pub mod lanes;
#[cfg(any(test, feature = "internals"))]
pub mod reference;

use crate::camera::Camera;
use crate::envmap::EnvMap;
use crate::error::{Error, Quantity};
use crate::normals::NormalMaps;
use crate::quantity::{Exposure, Ior};
use std::sync::Mutex;

/// Default refractive index of the object (paper §4, "average real-world transparent object").
pub const DEFAULT_IOR: f32 = Ior::DEFAULT.get();
/// Rows per work item: small enough to balance two to sixteen threads on 360 rows.
pub(crate) const TILE_ROWS: usize = 8;

/// What `M_err` (total internal reflection) pixels are shaded with; see the module doc.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TirShading {
    /// The paper's choice: reflection only, the refracted term is dropped.
    Drop,
    /// Follow the internally reflected ray out, weighted by `1 − F1` (closer to ground truth).
    #[default]
    ReflectInside,
}

/// How the direction → (u, v) mapping is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MathMode {
    /// libm `atan2`/`acos`: the reference, used by the golden set.
    Exact,
    /// Polynomial `atan2`/`acos` ([`crate::fastmath`], ≤ 6e-7 rad): vectorises.
    #[default]
    Fast,
}

/// Shading parameters, each checked where it entered ([`Ior`], [`Exposure`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadeParams {
    ior: Ior,
    exposure: Exposure,
    tir: TirShading,
    math: MathMode,
}

impl ShadeParams {
    /// The IoR and exposure; the TIR shading and math mode take their defaults.
    pub fn new(ior: Ior, exposure: Exposure) -> Self {
        ShadeParams {
            ior,
            exposure,
            tir: TirShading::default(),
            math: MathMode::default(),
        }
    }

    pub fn with_math(mut self, math: MathMode) -> Self {
        self.math = math;
        self
    }

    pub fn with_tir(mut self, tir: TirShading) -> Self {
        self.tir = tir;
        self
    }

    /// The same shading at another refractive index (a frame of an IoR sweep).
    pub(crate) fn with_ior(mut self, ior: Ior) -> Self {
        self.ior = ior;
        self
    }

    pub fn ior(&self) -> f32 {
        self.ior.get()
    }

    pub fn exposure(&self) -> f32 {
        self.exposure.get()
    }

    pub(crate) fn tir(&self) -> TirShading {
        self.tir
    }

    pub(crate) fn math(&self) -> MathMode {
        self.math
    }
}

/// Everything one frame needs.
#[derive(Debug, Clone, Copy)]
pub struct RenderInputs<'a> {
    /// tN1, tN2 and coverage, in `camera`'s space.
    pub normals: &'a NormalMaps,
    pub camera: &'a Camera,
    pub env: &'a EnvMap,
    /// Mip level of `env` to read (see [`EnvMap::level_for_footprint`]).
    pub level: usize,
    pub params: ShadeParams,
}

impl<'a> RenderInputs<'a> {
    /// Inputs that read the mip level matching the camera's pixel footprint.
    pub fn new(
        normals: &'a NormalMaps,
        camera: &'a Camera,
        env: &'a EnvMap,
        params: ShadeParams,
    ) -> Self {
        let level = env.level_for_footprint(camera.pixel_footprint_rad());
        RenderInputs {
            normals,
            camera,
            env,
            level,
            params,
        }
    }
}

/// A rendered frame: linear RGB (interleaved, exposure applied) and `M_err` (1 = TIR).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<f32>,
    pub err: Vec<u8>,
}

impl Frame {
    pub fn new(width: usize, height: usize) -> Self {
        Frame {
            width,
            height,
            rgb: vec![0.0; width * height * 3],
            err: vec![0; width * height],
        }
    }

    /// Number of `M_err` pixels.
    pub fn tir_pixels(&self) -> usize {
        self.err.iter().filter(|&&e| e != 0).count()
    }
}

fn check_sizes(inp: &RenderInputs, frame: &Frame) -> crate::Result<()> {
    let (n, c) = (inp.normals, inp.camera);
    let size = |what: &str, got: String| Error::invalid(Quantity::ImageSize, what, got);
    if (n.width, n.height) != (c.width, c.height)
        || (frame.width, frame.height) != (c.width, c.height)
    {
        let got = format!(
            "mismatched sizes: normal maps {}×{}, camera {}×{}, frame {}×{}",
            n.width, n.height, c.width, c.height, frame.width, frame.height
        );
        return Err(size("normal maps, camera and frame of one size", got));
    }
    let len = n.width * n.height;
    if !(n.n1.iter().chain(&n.n2).all(|p| p.len() == len) && n.mask.len() == len) {
        let got = format!("planes that do not hold {}×{} values", n.width, n.height);
        return Err(size("normal maps whose planes hold their size", got));
    }
    if frame.rgb.len() != len * 3 || frame.err.len() != len {
        let got = "buffers that do not match its size".to_string();
        return Err(size("a frame whose buffers hold its size", got));
    }
    Ok(())
}

/// Renders `inp` into `frame` on `threads` threads (0 = all cores).
pub fn render(inp: &RenderInputs, frame: &mut Frame, threads: usize) -> crate::Result<()> {
    render_with_kernel(inp, frame, threads, lanes::select_kernel(inp.params.math()))
}

/// [`render`] with a chosen band kernel (benches and tests compare the portable build with
/// the dispatched one).
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn render_with_kernel(
    inp: &RenderInputs,
    frame: &mut Frame,
    threads: usize,
    kernel: lanes::Kernel,
) -> crate::Result<()> {
    check_sizes(inp, frame)?;
    let prepared = lanes::Prepared::new(inp);
    let w = frame.width;
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let tiles = frame.height.div_ceil(TILE_ROWS);
    let bands = frame
        .rgb
        .chunks_mut(TILE_ROWS * w * 3)
        .zip(frame.err.chunks_mut(TILE_ROWS * w))
        .enumerate();
    if threads <= 1 || tiles <= 1 {
        for (t, (rgb, err)) in bands {
            kernel(&prepared, t * TILE_ROWS, rgb, err);
        }
        return Ok(());
    }
    let queue = Mutex::new(bands);
    let work = || loop {
        // Take the next band; the lock is held only for the hand-out.
        let next = queue.lock().unwrap_or_else(|e| e.into_inner()).next();
        let Some((t, (rgb, err))) = next else { break };
        kernel(&prepared, t * TILE_ROWS, rgb, err);
    };
    std::thread::scope(|s| {
        // The calling thread is one of the workers: one spawn fewer per frame.
        for k in 1..threads.min(tiles) {
            let work = &work;
            std::thread::Builder::new()
                .name(format!("render-{k}"))
                .spawn_scoped(s, work)
                .expect("spawning a render thread");
        }
        work();
    });
    Ok(())
}
