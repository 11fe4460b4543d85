//! The appearance network (`models/train/nets.py::Appearance`, issue "beyond two bounces"): the
//! learned residual that moves the photo's own appearance to a new view. Its input is *copy* —
//! the photo's object pixels over the target view's background — with that background and the
//! photo's mask; its output is what to add to copy so that it looks like the target view
//! (every bounce of light, not only the two the rendering layer follows).
//!
//! The graph is loaded the first time a clip asks for it ([`LazyAppearance::plan`]), so a
//! two-bounce clip never parses it, and a models folder without `appearance.onnx` (or
//! `appearance.nnef.tar`) still serves
//! `--bounces 2`.

use std::borrow::Cow;
use std::fmt;
use std::sync::OnceLock;

use anyhow::{anyhow, Result};
use tract_nnef::prelude::*;

use super::contract::{GraphSpec, Io, DTHETA, MASK};
use super::graphs::{self, Plan};
use super::SIZE;

const S: usize = SIZE;

/// Linear RGB of the source object over the target background, 3 planes.
pub(crate) const COPY: Io = Io { name: "copy", shape: &[1, 3, S, S] };
/// Linear RGB of the environment behind every crop pixel at the target view, 3 planes.
pub(crate) const BACKGROUND: Io = Io { name: "bg", shape: &[1, 3, S, S] };
/// What to add to `copy`, linear RGB, 3 planes.
pub(crate) const RESIDUAL: Io = Io { name: "residual", shape: &[1, 3, S, S] };

pub(crate) const APPEARANCE: GraphSpec =
    GraphSpec { file: "appearance.onnx", nnef: "appearance.nnef.tar", inputs: &[COPY, BACKGROUND, MASK, DTHETA], outputs: &[RESIDUAL] };

/// The appearance graph's bytes and, once asked for, its plan.
pub(crate) struct LazyAppearance {
    bytes: Option<Cow<'static, [u8]>>,
    /// Where the bytes came from, for errors ("the embedded networks", a folder).
    origin: String,
    executor: Option<multithread::Executor>,
    plan: OnceLock<std::result::Result<Plan, String>>,
}

impl fmt::Debug for LazyAppearance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LazyAppearance")
            .field("bytes", &self.bytes.as_ref().map(|b| b.len()))
            .field("origin", &self.origin)
            .field("loaded", &self.plan.get().is_some())
            .finish()
    }
}

impl LazyAppearance {
    pub(crate) fn new(bytes: Option<Cow<'static, [u8]>>, origin: String, executor: Option<multithread::Executor>) -> Self {
        LazyAppearance { bytes, origin, executor, plan: OnceLock::new() }
    }

    pub(crate) fn is_present(&self) -> bool {
        self.bytes.is_some()
    }

    /// The plan, parsed, checked and optimized on first use (a failure is kept and repeated).
    pub(crate) fn plan(&self) -> Result<&Plan> {
        let Some(bytes) = &self.bytes else {
            return Err(anyhow!(
                "{} hold no {} (the appearance network `--bounces all` runs); use --bounces 2 \
                 or a models folder that has it",
                self.origin,
                APPEARANCE.file
            ));
        };
        self.plan
            .get_or_init(|| graphs::load(&APPEARANCE, bytes, self.executor.as_ref()).map_err(|e| format!("loading {}: {e:#}", self.origin)))
            .as_ref()
            .map_err(|e| anyhow!("{e}"))
    }
}
