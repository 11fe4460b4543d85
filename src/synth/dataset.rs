//! `tnvs-synth dataset`: the training and test set (issue "Ground-truth synthesizer").
//!
//! Object `i` of a dataset made with seed `S` is a deterministic function of (S, i): its shape
//! family and seed, its split, its environment map, yaw and exposure. Everything needed to
//! re-render any sample is in `manifest.json`, written before any view. Splits are by shape
//! *and* by environment map: a seeded fraction of the maps is reserved for test objects, and
//! test objects (a seeded fraction of the objects, so of the shapes) see only those maps.
//!
//! Layout: `DIR/manifest.json`; `DIR/objects/NNNNN/theta_T.exr`, one file per view angle in
//! the normal-map format with every layer of [`super::view`] (16-bit floats, ZIP; `R G B`
//! and `twobounce.*` already multiplied by the object's exposure); `DIR/objects/NNNNN/done.json`
//! written last, atomically. A rerun skips objects that have their `done.json` (resume after a
//! crash), and refuses a folder whose manifest was made with other parameters.

use super::bvh::MeshShape;
use super::families::family_mesh;
use super::rng::Rng;
use super::trace::TraceParams;
use super::view::render_view_sampled;
use crate::camera::Camera;
use crate::encode::atomic::write_atomically;
use crate::encode::still::planes_of;
use crate::envmap;
use anyhow::{bail, ensure, Context, Result};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Shape families and their share of the objects.
pub const MIX: [(&str, f32); 8] =
    [("li", 0.5), ("jar", 0.06), ("vase", 0.06), ("bottle", 0.06), ("tumbler", 0.06), ("wineglass", 0.06), ("box", 0.1), ("torus", 0.1)];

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
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSpec {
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
    pub fn test_envs(&self) -> Vec<bool> {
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

    /// The parameters of object `index`.
    pub fn object(&self, index: usize, test_envs: &[bool]) -> ObjectSpec {
        let mut rng = Rng::new(self.seed.wrapping_mul(0x9e37_79b9).wrapping_add(index as u64));
        let pick = rng.f32();
        let mut acc = 0.0;
        let family = MIX.iter().find(|(_, w)| {
            acc += w;
            pick < acc
        });
        let family = family.map_or(MIX[0].0, |f| f.0);
        let shape_seed = rng.next_u64() >> 16;
        let test = rng.f32() < self.test_fraction;
        let pool: Vec<usize> = (0..self.envs.len()).filter(|&k| test_envs[k] == test).collect();
        let env = pool[rng.below(pool.len())];
        let yaw_deg = rng.range(0.0, 360.0);
        // Log-uniform over two stops either way.
        let exposure = 2f32.powf(rng.range(-1.0, 1.0));
        ObjectSpec { index, family, shape_seed, test, env, yaw_deg, exposure }
    }

    fn manifest(&self) -> Value {
        let test_envs = self.test_envs();
        json!({
            "format": "tnvs-synth dataset 1",
            "seed": self.seed,
            "count": self.count,
            "size": [self.width, self.height],
            "spp": self.spp,
            "aa_everywhere": self.aa_everywhere,
            "depth": self.depth,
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
pub fn view_file(theta: f32) -> String {
    format!("theta_{theta}.exr")
}

/// Makes (or resumes) the dataset; reports progress on stderr unless `quiet`.
pub fn make_dataset(spec: &DatasetSpec, quiet: bool) -> Result<()> {
    ensure!(spec.envs.len() >= 2, "--envs: expected at least 2 environment maps (one for training, one for testing), found {}", spec.envs.len());
    std::fs::create_dir_all(spec.out.join("objects")).with_context(|| format!("{}: cannot create the dataset folder", spec.out.display()))?;
    // Compared as text: serde_json's default float parsing does not round-trip every value.
    let text = serde_json::to_string_pretty(&spec.manifest())?;
    let mpath = spec.out.join("manifest.json");
    if mpath.exists() {
        let old = std::fs::read_to_string(&mpath).with_context(|| format!("{}: cannot read", mpath.display()))?;
        if old != text {
            bail!("{}: this folder holds a dataset made with other parameters; expected an empty folder or the same command", spec.out.display());
        }
    } else {
        write_atomically(&mpath, |tmp| Ok(std::fs::write(tmp, &text)?))?;
    }
    let test_envs = spec.test_envs();
    let start = Instant::now();
    let (mut done, mut skipped) = (0usize, 0usize);
    for i in 0..spec.count {
        let dir = spec.out.join(format!("objects/{i:05}"));
        if dir.join("done.json").exists() {
            skipped += 1;
            continue;
        }
        let t0 = Instant::now();
        let o = spec.object(i, &test_envs);
        render_object(spec, &o, &dir).with_context(|| format!("object {i} ({}:{})", o.family, o.shape_seed))?;
        done += 1;
        if !quiet {
            let per = start.elapsed().as_secs_f64() / done as f64;
            eprintln!(
                "[{}/{}] object {i:05} {}:{} ({}) {} views in {:.1} s; about {:.0} s left",
                i + 1,
                spec.count,
                o.family,
                o.shape_seed,
                if o.test { "test" } else { "train" },
                spec.views.len(),
                t0.elapsed().as_secs_f64(),
                per * (spec.count - i - 1) as f64
            );
        }
    }
    if !quiet {
        eprintln!("dataset: {done} object(s) rendered, {skipped} already there, in {:.1} s", start.elapsed().as_secs_f64());
    }
    Ok(())
}

fn render_object(spec: &DatasetSpec, o: &ObjectSpec, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let shape = MeshShape::new(family_mesh(o.family, o.shape_seed)?);
    let (env, _) = envmap::load(&spec.envs[o.env])?;
    let env = env.with_yaw(o.yaw_deg)?;
    let t0 = Instant::now();
    let mut tir_pixels = 0usize;
    let mut object_pixels = 0usize;
    for &theta in &spec.views {
        let cam = Camera::orbit(theta, spec.width, spec.height, spec.fov)?;
        let level = env.level_for_footprint(cam.pixel_footprint_rad());
        let p = TraceParams { ior: spec.ior, max_depth: spec.depth, min_weight: 1e-4, level };
        let mut v = render_view_sampled(&shape, &cam, &env, &p, spec.spp, spec.threads, spec.aa_everywhere);
        for x in v.rgb.iter_mut().chain(v.twobounce.iter_mut()) {
            *x *= o.exposure;
        }
        tir_pixels += v.tir.iter().filter(|&&t| t != 0.0).count();
        object_pixels += v.normals.mask.iter().filter(|&&m| m > 0.0).count();
        let [r, g, b] = planes_of(&v.rgb);
        let [tr, tg, tb] = planes_of(&v.twobounce);
        let mut ch: Vec<(&str, &[f32])> = crate::normals::CHANNELS.iter().copied().zip(v.normals.planes()).collect();
        ch.extend([("R", &r[..]), ("G", &g[..]), ("B", &b[..]), ("twobounce.R", &tr[..]), ("twobounce.G", &tg[..]), ("twobounce.B", &tb[..]), ("tir.Y", &v.tir[..])]);
        let path = dir.join(view_file(theta));
        write_atomically(&path, |tmp| crate::exrio::write_as(tmp, spec.width, spec.height, &ch, exr::prelude::Compression::ZIP16, true))?;
    }
    let stats = json!({
        "seconds": t0.elapsed().as_secs_f64(),
        "triangles": shape.triangle_count(),
        "tir_fraction_of_object_pixels": tir_pixels as f64 / object_pixels.max(1) as f64,
    });
    let text = serde_json::to_string_pretty(&stats)?;
    write_atomically(&dir.join("done.json"), |tmp| Ok(std::fs::write(tmp, &text)?))
}
