//! Research code of tnvs that the product does not ship: what the measurement probes in
//! `research/examples/` share beyond the library's public API. Each probe runs as
//! `cargo run --release -p tnvs-research --example NAME -- ...`; this package is a workspace
//! member but not a default one, so the root's `cargo test --release` does not build it (CI
//! lints it with `cargo clippy --workspace`).
//!
//! - [`ldi`]: the layers as a layered depth image marched in the source camera's image space,
//!   the second tracer `layer_ceiling --tracer ldi` measures beside the library's mesh.
//! - [`objects`]: the test-split objects and mesh files `layer_ceiling` and
//!   `revolution_report` both measure.

pub mod ldi;
pub mod objects;
