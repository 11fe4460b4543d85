//! A graph loaded the first time a clip asks for it: the appearance network (`--bounces all`)
//! and the layered S1 (`--bounces layers`) are each needed by one scene model only, so a
//! two-bounce clip never parses them, and a models folder without their files still serves
//! `--bounces 2`. A failure to load is kept and repeated, not retried per frame. A graph a
//! clip runs once can be released after ([`LazyGraph::release`]): its plan is most of the
//! memory a layered clip holds while it traces.

use std::borrow::Cow;
use std::fmt;
use std::sync::{Mutex, PoisonError};

use anyhow::{anyhow, Result};
use tract_nnef::prelude::*;

use super::contract::GraphSpec;
use super::graphs::{self, Plan};

/// One optional graph's bytes and, once asked for, its plan.
pub(crate) struct LazyGraph {
    spec: &'static GraphSpec,
    /// What needs this graph, for the error when it is absent ("the appearance network, which
    /// the `photo` model runs").
    needed_by: &'static str,
    bytes: Option<Cow<'static, [u8]>>,
    /// Where the bytes came from, for errors ("the embedded networks", a folder).
    origin: String,
    executor: Option<multithread::Executor>,
    /// The plan once asked for (or why it could not be made); `None` before and after a
    /// [`LazyGraph::release`]. A mutex, not a `OnceLock`, so that it can be emptied again.
    plan: Mutex<Option<std::result::Result<Plan, String>>>,
}

impl fmt::Debug for LazyGraph {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LazyGraph")
            .field("graph", &self.spec.file)
            .field("bytes", &self.bytes.as_ref().map(|b| b.len()))
            .field("origin", &self.origin)
            .field(
                "loaded",
                &self
                    .plan
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .is_some(),
            )
            .finish()
    }
}

impl LazyGraph {
    pub(crate) fn new(
        spec: &'static GraphSpec,
        needed_by: &'static str,
        bytes: Option<Cow<'static, [u8]>>,
        origin: String,
        executor: Option<multithread::Executor>,
    ) -> Self {
        LazyGraph {
            spec,
            needed_by,
            bytes,
            origin,
            executor,
            plan: Mutex::new(None),
        }
    }

    pub(crate) fn is_present(&self) -> bool {
        self.bytes.is_some()
    }

    /// The plan, parsed, checked and optimized on first use (a failure is kept and repeated).
    /// Two threads asking at once get one parse: the second waits for the first's.
    pub(crate) fn plan(&self) -> Result<Plan> {
        let Some(bytes) = &self.bytes else {
            return Err(anyhow!(
                "{} hold no {} ({}); expected a models folder that has it, or the two-bounce model \
                 (`paper`), which needs only S1 and S2",
                self.origin,
                self.spec.file,
                self.needed_by
            ));
        };
        // A panic while another thread held the lock left nothing half-made in it (the slot is
        // written once, whole), so a poisoned lock is used as it is.
        let mut slot = self.plan.lock().unwrap_or_else(PoisonError::into_inner);
        slot.get_or_insert_with(|| {
            graphs::load(self.spec, bytes, self.executor.as_ref())
                .map_err(|e| format!("loading {}: {e:#}", self.origin))
        })
        .clone()
        .map_err(|e| anyhow!("{e}"))
    }

    /// Drops the plan (its weights and code), so the memory can go back to the system while
    /// the rest of a clip runs; the next [`LazyGraph::plan`] parses the graph again. A kept
    /// failure stays. Runs already holding the plan keep it until they finish.
    pub(crate) fn release(&self) {
        let mut slot = self.plan.lock().unwrap_or_else(PoisonError::into_inner);
        if matches!(*slot, Some(Ok(_))) {
            *slot = None;
        }
    }
}
