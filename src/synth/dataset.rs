//! `tnvs-synth dataset`: the training and test set (issue "Ground-truth synthesizer").
//!
//! Object `i` of a dataset made with seed `S` is a deterministic function of (S, i): its shape
//! family and seed, its split, its environment map, yaw and exposure. Everything needed to
//! re-render any sample is in `manifest.json`, written before any view. Splits are by shape
//! *and* by environment map: a seeded fraction of the maps is reserved for test objects, and
//! test objects (a seeded fraction of the objects, so of the shapes) see only those maps.
//!
//! Layout: `DIR/manifest.json`; `DIR/objects/NNNNN/theta_T.exr`, one file per view angle in
//! the normal-map format with every layer of [`crate::trace::view`] (16-bit floats, ZIP; `R G B`
//! and `twobounce.*` already multiplied by the object's exposure); `DIR/objects/NNNNN/done.json`
//! written last, atomically. A rerun skips objects that have their `done.json` (resume after a
//! crash), and refuses a folder whose manifest was made with other parameters.
//!
//! With crops (the default), each object also gets its true layers (issue "Layered scene
//! model"): `layers.f16` ([`LAYERS_FILE`]), the straight-ray layers of every [`is_layer_view`]
//! view through the same crop window, described by the dataset's `layers.json`. Peeling needs
//! no path tracing, so a rerun on a dataset made before layers existed adds them to every
//! finished object in minutes (the manifest is unchanged: the crops are the same).

mod layer_file;
mod render;
mod window;

pub use layer_file::{crop_layer_channels, is_layer_view, CROP_LAYERS, LAYERS_FILE};
pub use render::{CROPS_FILE, CROP_CHANNELS};

use super::rng::Rng;
use crate::atomic::write_atomically;
use crate::envmap;
use anyhow::{bail, ensure, Context, Result};
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// The dataset's tracer depth and pruning threshold. Measured with
/// `cargo run --release -p tnvs-research --example prune_report -- assets/envmaps 1` against depth 32 and
/// threshold 1e-5: light trapped by total internal reflection needs depth far more than faint
/// branches need keeping (1e-2 / depth 32: 38.2 dB masked PSNR in 0.46 of the time of
/// 1e-4 / depth 16, which scores 33.4 dB).
pub const DATASET_DEPTH: u32 = 32;
pub const DATASET_MIN_WEIGHT: f32 = 1e-2;

/// Shape families and their share of the objects.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) const MIX: [(&str, f32); 8] = [
    ("li", 0.5),
    ("jar", 0.06),
    ("vase", 0.06),
    ("bottle", 0.06),
    ("tumbler", 0.06),
    ("wineglass", 0.06),
    ("box", 0.1),
    ("torus", 0.1),
];

/// What a dataset is made of; all of it goes into the manifest.
#[derive(Debug, Clone)]
pub struct DatasetSpec {
    pub out: PathBuf,
    pub count: usize,
    pub seed: u64,
    pub width: usize,
    pub height: usize,
    pub spp: usize,
    /// Supersample every pixel, not only silhouettes.
    pub aa_everywhere: bool,
    pub depth: u32,
    /// Tracer branches whose weight falls below this are dropped.
    pub min_weight: f32,
    /// `Some(C)`: store each view as a C×C crop around the object (what training reads,
    /// docs/design.md "The ground-truth synthesizer"); `None`: whole-frame multi-layer EXRs.
    pub crop: Option<usize>,
    pub ior: f32,
    pub fov: f32,
    /// View angles, degrees.
    pub views: Vec<f32>,
    /// Environment maps (sorted by file name for a stable order).
    pub envs: Vec<PathBuf>,
    /// Fraction of objects (and of environment maps) kept for testing.
    pub test_fraction: f32,
    pub threads: usize,
}

/// One object's parameters, as the manifest records them.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ObjectSpec {
    pub index: usize,
    pub family: &'static str,
    pub shape_seed: u64,
    pub test: bool,
    pub env: usize,
    pub yaw_deg: f32,
    pub exposure: f32,
}

impl DatasetSpec {
    /// Which environment maps (by index into `envs`) are test maps.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn test_envs(&self) -> Vec<bool> {
        let n = self.envs.len();
        let mut order: Vec<usize> = (0..n).collect();
        let mut rng = Rng::new(self.seed ^ 0xe5e5_e5e5);
        for k in (1..n).rev() {
            order.swap(k, rng.below(k + 1));
        }
        let n_test = ((self.test_fraction * n as f32).round() as usize).clamp(1, n - 1);
        let mut test = vec![false; n];
        for &k in &order[..n_test] {
            test[k] = true;
        }
        test
    }

    /// The first `per_family` test-split objects of each family among the `count`, in index
    /// order, each with a second test map to relight it in (another test map than its own; the
    /// same yaw applies): what the measurement harnesses (`research/examples/layer_ceiling/`,
    /// `research/examples/revolution_report.rs`) measure.
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn test_sample(&self, per_family: usize) -> Vec<(ObjectSpec, usize)> {
        let test_envs = self.test_envs();
        let test_maps: Vec<usize> = (0..self.envs.len()).filter(|&k| test_envs[k]).collect();
        let mut taken: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
        let mut out = Vec::new();
        for i in 0..self.count {
            let ob = self.object(i, &test_envs);
            if !ob.test || taken.get(ob.family).copied().unwrap_or(0) >= per_family {
                continue;
            }
            *taken.entry(ob.family).or_default() += 1;
            let other = test_maps
                .iter()
                .copied()
                .find(|&k| k != ob.env)
                .unwrap_or((ob.env + 1) % self.envs.len());
            out.push((ob, other));
        }
        out
    }

    /// The parameters of object `index`.
    pub(crate) fn object(&self, index: usize, test_envs: &[bool]) -> ObjectSpec {
        let mut rng = Rng::new(
            self.seed
                .wrapping_mul(0x9e37_79b9)
                .wrapping_add(index as u64),
        );
        let pick = rng.f32();
        let mut acc = 0.0;
        let family = MIX.iter().find(|(_, w)| {
            acc += w;
            pick < acc
        });
        let family = family.map_or(MIX[0].0, |f| f.0);
        let shape_seed = rng.next_u64() >> 16;
        let test = rng.f32() < self.test_fraction;
        let pool: Vec<usize> = (0..self.envs.len())
            .filter(|&k| test_envs[k] == test)
            .collect();
        let env = pool[rng.below(pool.len())];
        let yaw_deg = rng.range(0.0, 360.0);
        // Log-uniform over two stops either way.
        let exposure = 2f32.powf(rng.range(-1.0, 1.0));
        ObjectSpec {
            index,
            family,
            shape_seed,
            test,
            env,
            yaw_deg,
            exposure,
        }
    }

    fn manifest(&self) -> Value {
        let test_envs = self.test_envs();
        json!({
            "format": "tnvs-synth dataset 2",
            "seed": self.seed,
            "count": self.count,
            "size": [self.width, self.height],
            "spp": self.spp,
            "aa_everywhere": self.aa_everywhere,
            "depth": self.depth,
            "min_weight": self.min_weight,
            "crop": self.crop,
            "crop_channels": CROP_CHANNELS,
            "ior": self.ior,
            "fov_deg": self.fov,
            "views_deg": self.views,
            "test_fraction": self.test_fraction,
            "envs": self.envs.iter().zip(&test_envs).map(|(p, &t)| json!({
                "file": p.file_name().map(|f| f.to_string_lossy().into_owned()),
                "split": if t { "test" } else { "train" },
            })).collect::<Vec<_>>(),
            "objects": (0..self.count).map(|i| {
                let o = self.object(i, &test_envs);
                json!({
                    "index": i,
                    "dir": format!("objects/{i:05}"),
                    "shape": format!("{}:{}", o.family, o.shape_seed),
                    "split": if o.test { "test" } else { "train" },
                    "env": o.env,
                    "yaw_deg": o.yaw_deg,
                    "exposure": o.exposure,
                })
            }).collect::<Vec<_>>(),
        })
    }
}

/// The file name of the view at `theta` degrees.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn view_file(theta: f32) -> String {
    format!("theta_{theta}.exr")
}

/// Fails unless `n` environment maps are enough for a dataset: at least 2, one for training
/// and one for testing ([`make_dataset`] checks it; a caller may check first to name where the
/// maps came from).
pub fn check_env_count(n: usize) -> Result<()> {
    ensure!(
        n >= 2,
        "expected at least 2 environment maps (one for training, one for testing), found {n}"
    );
    Ok(())
}

/// Makes (or resumes) the dataset; reports progress on stderr unless `quiet`.
pub fn make_dataset(spec: &DatasetSpec, quiet: bool) -> Result<()> {
    check_env_count(spec.envs.len())?;
    std::fs::create_dir_all(spec.out.join("objects"))
        .with_context(|| format!("{}: cannot create the dataset folder", spec.out.display()))?;
    // Compared as text: serde_json's default float parsing does not round-trip every value.
    let text = serde_json::to_string_pretty(&spec.manifest())?;
    let mpath = spec.out.join("manifest.json");
    if mpath.exists() {
        let old = std::fs::read_to_string(&mpath)
            .with_context(|| format!("{}: cannot read", mpath.display()))?;
        if old != text {
            bail!("{}: this folder holds a dataset made with other parameters; expected an empty folder or the same command", spec.out.display());
        }
    } else {
        write_atomically(&mpath, |tmp| Ok(std::fs::write(tmp, &text)?))?;
    }
    export_envs(spec)?;
    if spec.crop.is_some() {
        let text = serde_json::to_string_pretty(&layer_file::layers_index(spec))?;
        write_atomically(&spec.out.join("layers.json"), |tmp| {
            Ok(std::fs::write(tmp, &text)?)
        })?;
    }
    let test_envs = spec.test_envs();
    let start = Instant::now();
    // Objects not rendered yet, and (crops) rendered ones without their layer file.
    let missing = |i: usize| {
        let dir = spec.out.join(format!("objects/{i:05}"));
        !dir.join("done.json").exists() || (spec.crop.is_some() && !dir.join(LAYERS_FILE).exists())
    };
    let todo: Vec<usize> = (0..spec.count).filter(|&i| missing(i)).collect();
    let skipped = spec.count - todo.len();
    // Objects, not pixels, are dealt to the workers: each object renders on one thread, so
    // meshing, BVH building and EXR compression (serial within an object) overlap too.
    let workers = if spec.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        spec.threads
    };
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let errors: Vec<anyhow::Error> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers.min(todo.len()).max(1))
            .map(|_| {
                s.spawn(|| -> Result<()> {
                    loop {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        if k >= todo.len() || failed.load(Ordering::Relaxed) {
                            return Ok(());
                        }
                        let i = todo[k];
                        let dir = spec.out.join(format!("objects/{i:05}"));
                        let t0 = Instant::now();
                        let o = spec.object(i, &test_envs);
                        let only_layers = dir.join("done.json").exists();
                        let made = if only_layers { layer_file::add_layers(spec, &o, &dir) } else { render::render_object(spec, &o, &dir, 1) };
                        if let Err(e) = made {
                            failed.store(true, Ordering::Relaxed);
                            return Err(e.context(format!("object {i} ({}:{})", o.family, o.shape_seed)));
                        }
                        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                        if !quiet {
                            let per = start.elapsed().as_secs_f64() / n as f64;
                            eprintln!(
                                "[{}/{}] object {i:05} {}:{} ({}) {} in {:.1} s; about {:.0} s left",
                                n + skipped,
                                spec.count,
                                o.family,
                                o.shape_seed,
                                if o.test { "test" } else { "train" },
                                if only_layers { "layers added".to_string() } else { format!("{} views", spec.views.len()) },
                                t0.elapsed().as_secs_f64(),
                                per * (todo.len() - n) as f64
                            );
                        }
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .filter_map(|h| h.join().expect("a dataset worker panicked").err())
            .collect()
    });
    if let Some(e) = errors.into_iter().next() {
        return Err(e);
    }
    if !quiet {
        eprintln!(
            "dataset: {} object(s) rendered, {skipped} already there, in {:.1} s",
            done.into_inner(),
            start.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// Writes each environment map as training reads it (the twin of the rendering layer looks
/// it up): `envs/NN.f32`, level 0 after sanitising, `[row][column][rgb]` little-endian f32,
/// with `envs/index.json` giving the sizes. Maps already exported are kept.
fn export_envs(spec: &DatasetSpec) -> Result<()> {
    let dir = spec.out.join("envs");
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let mut index = Vec::new();
    for (k, path) in spec.envs.iter().enumerate() {
        let (env, _) = envmap::load(path)?;
        let l = env.level(0);
        let file = dir.join(format!("{k:02}.f32"));
        if !file.exists() {
            let mut bytes = Vec::with_capacity(l.width * l.height * 12);
            for y in 0..l.height {
                for x in 0..l.width {
                    bytes.extend(l.texel(x, y).iter().flat_map(|c| c.to_le_bytes()));
                }
            }
            write_atomically(&file, |tmp| Ok(std::fs::write(tmp, &bytes)?))?;
        }
        index.push(json!({ "index": k, "file": format!("{k:02}.f32"), "source": path.file_name().map(|f| f.to_string_lossy().into_owned()), "width": l.width, "height": l.height }));
    }
    let text = serde_json::to_string_pretty(&index)?;
    write_atomically(&dir.join("index.json"), |tmp| {
        Ok(std::fs::write(tmp, &text)?)
    })
}
