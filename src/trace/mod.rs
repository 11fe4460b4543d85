//! The path tracer, in its own module (pbrt's shape): what can be intersected ([`shape`]),
//! triangle meshes and their watertight ray test ([`mesh`]), the 4-wide BVH that makes a mesh
//! a [`shape::Shape`] ([`bvh`]), mesh files ([`meshio`]: OBJ, PLY, OFF), dielectric path
//! tracing with Fresnel splitting at every interface ([`path`]), and whole views traced
//! through a camera ([`view`]). The product's scene models (the layered model in
//! [`crate::layers`], the clip's frames in [`crate::pipeline`]) and the ground-truth
//! synthesizer ([`crate::synth`]) both render through it; it imports neither of them, so a
//! change here is one change to both, seen by the tests of both.

pub mod bvh;
pub mod mesh;
pub mod meshio;
pub mod path;
pub(crate) mod revolve;
pub mod shape;
pub mod view;
