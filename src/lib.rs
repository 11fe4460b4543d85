//! tnvs — novel views of a transparent object from a single photo.
//!
//! The method is the paper's, *Novel View Synthesis of Transparent Objects from a Single Image*
//! (`docs/design.md`): S1
//! predicts two normal maps (`N1`, first surface hit; `N2`, where the refracted ray leaves)
//! from the photo and its mask, S2 predicts them at each new view angle, and an exact
//! two-bounce **rendering layer** refracts and reflects an environment map through them.
//!
//! ```text
//! decode ─▶ S1 (once) ─▶ S2 per target angle ─▶ render (tiles) ─▶ encode ─▶ file / stdout
//!   │                        ▲                                        │
//!   └─ env map, mip levels ──┴──────────── background ────────────────┘
//! ```
//!
//! This crate is the model, with no command line. The programs `tnvs` and `tnvs-synth`, their
//! flags and validated jobs, are the crate `tnvs-cli` in `cli/`; the measurement probes are
//! `tnvs-research` in `research/`. Every convention (frames, camera, normals, environment
//! mapping, optics, colour) is in `docs/design.md`.
//!
//! # Where to start
//!
//! - One view from a normal map: read it with [`NormalMaps::read_exr`], make a [`Camera`] with
//!   [`Camera::orbit`], an [`EnvMap`] with [`envmap::load`], and call [`render()`] with
//!   [`ShadeParams`]. `examples/render_view.rs` does it (and path traces a mask's balloon).
//! - A clip into your own sink: a [`scene::Scene`], the [`infer::Networks`], a
//!   [`pipeline::ClipConfig`] of [`pipeline::FramePlan`]s, and a type implementing
//!   [`encode::frame::FrameSink`], run by [`pipeline::run_clip`]. `examples/custom_sink.rs`
//!   does it.
//! - A glass as a solid of revolution: [`revolution::fit`] from the photo, then its lookups.
//!
//! Values a caller gives are checked once, where they are made: [`quantity::Ior`],
//! [`quantity::Exposure`], [`quantity::FieldOfView`], [`quantity::SamplesPerPixel`],
//! [`camera::Elevation`]. Failures are [`Error`]s (an invalid value, a file that cannot be read
//! or written, a decode, a model's contract), naming the value or the file, never a program's
//! flag.
//!
//! # The modules
//!
//! The camera and orbit ([`camera`]), environment maps ([`envmap`]), the rendering layer
//! ([`render`](mod@render)), the normal-map and layer file formats ([`normals`], [`layers`],
//! which also meshes and traces layers), the path tracer ([`trace`]: shapes, meshes, BVH, path
//! tracing, views), the solid of revolution fitted to a glass ([`revolution`]), the networks
//! ([`infer`]), the clip's stage threads ([`pipeline`]) and the per-pixel work between them
//! ([`scene`], [`crop`]), file decoding ([`decode`], [`exrio`]), encoders ([`encode`]), image
//! metrics ([`metrics`]) and the ground-truth synthesizer ([`synth`]: shape families and
//! datasets, traced with [`trace`]).

// Scenes with closed-form normal maps for the tests, benches and research probes; not in the
// shipped build (the `test-scenes` feature, on for this package's own tests and benches
// through its dev-dependency on itself).
#[cfg(feature = "test-scenes")]
pub mod analytic;
pub(crate) mod atomic;
pub mod camera;
pub mod colour;
pub mod crop;
pub mod decode;
pub mod distance;
pub mod encode;
pub mod envmap;
pub mod error;
pub mod exrio;
pub mod fastmath;
pub mod fault;
pub mod infer;
pub mod key_angles;
pub mod layers;
pub mod memory;
pub mod metrics;
pub mod normals;
pub(crate) mod optics;
pub mod pipeline;
pub mod quantity;
pub mod render;
pub mod revolution;
pub mod scene;
mod search;
pub mod synth;
pub mod trace;

pub use camera::Camera;
pub use envmap::EnvMap;
pub use error::{Error, Result};
pub use normals::NormalMaps;
pub use render::{render, Frame, MathMode, RenderInputs, ShadeParams, TirShading};
