//! The ground-truth synthesizer: the procedural shape families ([`families`], built from
//! tetrahedral unions by `tets` or revolved), shape specifications ([`spec`]), a seeded RNG
//! ([`rng`]) and the dataset writer ([`dataset`]). It renders through the library's path
//! tracer ([`crate::trace`]) and peels layers with [`crate::layers::peel`], the same code the
//! product traces with, so its images are the ground truth of every scene model; nothing in
//! the product imports this module.

pub mod dataset;
pub mod families;
pub mod rng;
pub mod spec;
pub(crate) mod tets;
