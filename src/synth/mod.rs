//! The ground-truth synthesizer (issue "Ground-truth synthesizer"): shapes, a multi-bounce
//! dielectric path tracer and the per-view layers it writes. It reuses the library's camera,
//! environment map and optics, so its two-bounce layer is the rendering layer's ground truth.
//!
//! So far: the analytic unit sphere ([`shape::UnitSphere`]), the tracer ([`trace`]) and one
//! view with all layers ([`view`]); the random shapes, glassware, meshes, BVH and the dataset
//! writer are still to come.

pub mod bvh;
pub mod dataset;
pub mod families;
pub mod mesh;
pub mod meshio;
pub mod peel;
pub mod rng;
pub mod shape;
pub mod spec;
pub mod tets;
pub mod trace;
pub mod view;
