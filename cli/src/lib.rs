//! The programs of tnvs: what a user types, checked once, and handed to the model.
//!
//! ```text
//! argv ─▶ flags (clap) ─▶ a validated job (TryFrom, every value checked once) ─▶ tnvs::pipeline / tnvs::synth
//! ```
//!
//! | module | owns |
//! |---|---|
//! | [`flags`] | the `tnvs` command line: clap's types, `tnvs shade`'s config |
//! | [`flagged`] | the library's typed failures named by the flag the value came from |
//! | [`args`] | the value parsers and defaults shared by `tnvs` and `tnvs-synth` (ranges, sizes, IoRs) |
//! | [`model`] | `--model`: the scene model a clip renders, and `auto`'s choice with its reasons |
//! | [`job`] | `tnvs IN …`'s validated job: every value checked once, before a file is read |
//! | [`clip`] | `tnvs IN …`: the job's inputs read and settled, the clip run |
//! | [`inputs`] | reading the photo, its mask and the maps, in bounded memory |
//! | [`lineup`] | the photo's camera elevation, the map turned to line up with it, the photo as its own map |
//! | [`normals`] | `tnvs normals`: the networks' normal maps of the photo |
//! | [`batch`] | `tnvs batch JOBS.tsv`: the job-file format, shards, many clips on one set of networks |
//! | [`mesh`] | `tnvs mesh`: the fitted solid of revolution written as OBJ, PLY or glTF |
//! | [`say`] | messages on stderr that never panic when stderr is closed or full |
//! | [`progress`] | the clip's progress line on a terminal |
//! | [`shade`] | `tnvs shade`: a normal-map or layer file rendered in an environment |
//!
//! The binaries are `src/main.rs` (`tnvs`) and `src/bin/tnvs-synth.rs`. Nothing in the
//! `tnvs` library depends on this crate: the model can be used without a command line.

pub mod args;
pub mod batch;
pub mod clip;
pub mod flagged;
pub mod flags;
pub mod inputs;
pub mod job;
pub mod lineup;
pub mod mesh;
pub mod model;
pub mod normals;
pub mod progress;
pub mod say;
pub mod shade;
