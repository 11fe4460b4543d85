//! The command line of `layer_ceiling` (see `main.rs`): what to measure and how the layers
//! are traced (`--layer-trace`).

use anyhow::{ensure, Context, Result};
use std::path::PathBuf;
use tnvs::synth::dataset::{DATASET_DEPTH, DATASET_MIN_WEIGHT};
use tnvs::trace::path::Faint;

pub struct Opts {
    pub envs: PathBuf,
    pub count: usize,
    pub seed: u64,
    pub per_family: usize,
    pub meshes: Option<PathBuf>,
    pub size: (usize, usize),
    pub spp: usize,
    /// The layers are peeled at this many times the output's size each way.
    pub layer_scale: usize,
    /// Also measure the balloon prior of the mask (`src/layers/prior.rs`) traced as layers.
    pub prior: bool,
    /// How the layers are traced: meshed (`src/layers/mesh.rs`) or marched as a layered depth
    /// image (`research/src/ldi.rs`).
    pub ldi: bool,
    /// How the layers are traced; the first one also feeds the main tables.
    pub layer_traces: Vec<Tracing>,
    /// Trace the layered S1's layers of the photo instead of the true ones, beside today's
    /// `--bounces 2` (S1 + S2 + the rendering layer): `Some(None)` the embedded networks,
    /// `Some(Some(dir))` a models folder.
    pub predicted: Option<Option<PathBuf>>,
    /// With `--predicted`: the true layers peeled through the network's crop window in place
    /// of the layered S1's (the same stack, mesher and tracer: the ceiling at the crop's
    /// resolution, and a check of the plumbing).
    pub truth_in_crop: bool,
    /// With `--predicted`: the true layers as `truth_in_crop`'s with one part of them the
    /// layered S1's (`hybrid.rs`).
    pub hybrid: Option<crate::hybrid::Part>,
    /// Measure the source view (0°) only: the other views and the relit ones are skipped
    /// (issue 13's source-view bar at a layer scale where the whole table would take hours).
    pub source_only: bool,
    /// With `--predicted`: the layered S1's layers averaged with its layers of the mirrored
    /// photo (`Networks::s1_layers_mirror_mean`) instead of one run's.
    pub mirror_mean: bool,
    /// With `--predicted`: the "bounces 2" columns with the S2 decoder at key angles this far
    /// apart and the views between blended, as a 19-frame clip at whole degrees runs it
    /// (`src/key_angles.rs`; `tnvs --s2-step`); 0 (the default) decodes each view's angle.
    pub s2_step: f32,
    /// Also the photo warped along the refraction flow (`warp.rs`): of the traced layers, and
    /// of the true shape (its ceiling).
    pub warp: bool,
    /// Also copy and the layers' render blended (`BLENDS` in `main.rs`).
    pub blend: bool,
    /// With `--predicted`: the layers fitted to the photo through the tracer first (`fit.rs`).
    pub fit: bool,
}

/// How one set of rays is traced: branch threshold, depth, faint branches, samples per pixel
/// and whether every pixel gets them (else the silhouette only).
#[derive(Debug, Clone, Copy)]
pub struct Tracing {
    pub min_weight: f32,
    pub depth: u32,
    pub faint: Faint,
    pub spp: usize,
    pub everywhere: bool,
}

impl Tracing {
    /// The truth's: the dataset's threshold and depth, faint branches dropped, `spp` everywhere.
    pub fn truth(spp: usize) -> Self {
        Tracing {
            min_weight: DATASET_MIN_WEIGHT,
            depth: DATASET_DEPTH,
            faint: Faint::Drop,
            spp,
            everywhere: true,
        }
    }

    fn parse(s: &str) -> Result<Self> {
        let f: Vec<&str> = s.split(':').collect();
        ensure!(
            f.len() == 5,
            "--layer-trace: expected W:D:F:SPP:AA, got {s:?}"
        );
        let faint = match f[2] {
            "drop" => Faint::Drop,
            "env" => Faint::Environment,
            other => anyhow::bail!("--layer-trace: faint branches are drop or env, got {other:?}"),
        };
        let everywhere = match f[4] {
            "all" => true,
            "edge" => false,
            other => anyhow::bail!("--layer-trace: AA is all or edge, got {other:?}"),
        };
        Ok(Tracing {
            min_weight: f[0].parse()?,
            depth: f[1].parse()?,
            faint,
            spp: f[3].parse()?,
            everywhere,
        })
    }

    pub fn label(&self) -> String {
        let faint = if self.faint == Faint::Drop {
            "drop"
        } else {
            "env"
        };
        format!(
            "{}:{}:{faint}:{}:{}",
            self.min_weight,
            self.depth,
            self.spp,
            if self.everywhere { "all" } else { "edge" }
        )
    }
}

pub fn opts() -> Result<Opts> {
    let mut o = Opts {
        envs: PathBuf::new(),
        count: 1200,
        seed: 1,
        per_family: 3,
        meshes: None,
        size: (256, 192),
        spp: 4,
        layer_scale: 1,
        prior: false,
        ldi: false,
        layer_traces: Vec::new(),
        predicted: None,
        truth_in_crop: false,
        hybrid: None,
        source_only: false,
        mirror_mean: false,
        s2_step: 0.0,
        warp: false,
        blend: false,
        fit: false,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut v = || {
            args.next()
                .with_context(|| format!("{a}: expected a value"))
        };
        match a.as_str() {
            "--envs" => o.envs = v()?.into(),
            "--count" => o.count = v()?.parse()?,
            "--seed" => o.seed = v()?.parse()?,
            "--per-family" => o.per_family = v()?.parse()?,
            "--meshes" => o.meshes = Some(v()?.into()),
            "--size" => o.size = tnvs_cli::args::parse_size("--size", &v()?)?,
            "--spp" => o.spp = v()?.parse()?,
            "--layer-scale" => o.layer_scale = v()?.parse()?,
            "--prior" => o.prior = true,
            "--predicted" => o.predicted = Some(None),
            "--truth-in-crop" => o.truth_in_crop = true,
            "--hybrid" => o.hybrid = Some(crate::hybrid::Part::parse(&v()?)?),
            "--source-only" => o.source_only = true,
            "--mirror-mean" => o.mirror_mean = true,
            "--warp" => o.warp = true,
            "--blend" => o.blend = true,
            "--fit" => o.fit = true,
            "--s2-step" => o.s2_step = v()?.parse()?,
            "--models" => o.predicted = Some(Some(v()?.into())),
            "--layer-trace" => o.layer_traces.push(Tracing::parse(&v()?)?),
            "--tracer" => {
                o.ldi = match v()?.as_str() {
                    "mesh" => false,
                    "ldi" => true,
                    other => anyhow::bail!("--tracer: expected mesh or ldi, got {other:?}"),
                }
            }
            _ => anyhow::bail!("unknown argument {a}"),
        }
    }
    ensure!(!o.envs.as_os_str().is_empty(), "--envs DIR is required");
    ensure!(
        !o.truth_in_crop || o.predicted.is_some(),
        "--truth-in-crop: goes with --predicted or --models DIR"
    );
    ensure!(
        o.hybrid.is_none() || o.predicted.is_some(),
        "--hybrid: goes with --predicted or --models DIR"
    );
    ensure!(
        !(o.hybrid.is_some() && o.truth_in_crop),
        "--hybrid: already the true layers; not with --truth-in-crop"
    );
    ensure!(
        !o.fit || o.predicted.is_some(),
        "--fit: goes with --predicted or --models DIR"
    );
    if o.layer_traces.is_empty() {
        o.layer_traces.push(Tracing::truth(o.spp));
    }
    Ok(o)
}
