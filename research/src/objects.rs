//! The objects the ceiling harness (`layer_ceiling`) and `revolution_report` measure: the
//! first `per_family` test-split objects of each family of the dataset a seed and a count
//! name (each in its own map, relit in another), then every mesh file of a folder. Both
//! probes measure the same set, so their figures stand side by side.

use anyhow::{ensure, Result};
use std::path::{Path, PathBuf};
use tnvs::camera::DEFAULT_FOV_DEG;
use tnvs::envmap::EnvMap;
use tnvs::render::DEFAULT_IOR;
use tnvs::synth::dataset::{DatasetSpec, DATASET_DEPTH, DATASET_MIN_WEIGHT};
use tnvs::trace::bvh::MeshShape;

/// One object to measure, with the map it was photographed in and the map it is relit in.
pub struct Object {
    pub name: String,
    pub family: String,
    pub shape: MeshShape,
    pub env: EnvMap,
    pub relight: EnvMap,
    pub exposure: f32,
}

/// Which objects: the dataset (`count` objects from `seed`, rendered at `size` with `spp`)
/// whose test split is sampled, and the maps (`.exr`, `.hdr`) in `envs`.
pub struct Sample<'a> {
    pub envs: &'a Path,
    pub count: usize,
    pub seed: u64,
    pub size: (usize, usize),
    pub spp: usize,
    pub per_family: usize,
    /// A folder of mesh files measured after the families (normalised to the unit sphere,
    /// in the first test map, relit in the second turned by 90°).
    pub meshes: Option<&'a Path>,
}

fn load_env(path: &Path, yaw: f32) -> Result<EnvMap> {
    tnvs::envmap::load(path)?.0.with_yaw(yaw)
}

/// The files of `dir`, sorted.
fn sorted_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .map(|e| e.map(|e| e.path()))
        .collect::<std::io::Result<_>>()?;
    files.sort();
    Ok(files)
}

/// The objects of `s`, families first, then the mesh files.
pub fn test_objects(s: &Sample<'_>) -> Result<Vec<Object>> {
    let mut envs = sorted_files(s.envs)?;
    envs.retain(|p| p.extension().is_some_and(|e| e == "exr" || e == "hdr"));
    ensure!(
        envs.len() >= 2,
        "{}: expected at least 2 environment maps",
        s.envs.display()
    );
    let spec = DatasetSpec {
        out: PathBuf::new(),
        count: s.count,
        seed: s.seed,
        width: s.size.0,
        height: s.size.1,
        spp: s.spp,
        aa_everywhere: true,
        depth: DATASET_DEPTH,
        min_weight: DATASET_MIN_WEIGHT,
        crop: None,
        ior: DEFAULT_IOR,
        fov: DEFAULT_FOV_DEG,
        views: vec![0.0],
        envs: envs.clone(),
        test_fraction: 0.1,
        threads: 0,
    };
    let test_envs = spec.test_envs();
    let test_maps: Vec<usize> = (0..envs.len()).filter(|&k| test_envs[k]).collect();
    let mut out = Vec::new();
    for (ob, other) in spec.test_sample(s.per_family) {
        out.push(Object {
            name: format!("{}:{} (object {})", ob.family, ob.shape_seed, ob.index),
            family: ob.family.to_string(),
            shape: MeshShape::new(tnvs::synth::families::family_mesh(
                ob.family,
                ob.shape_seed,
            )?),
            env: load_env(&envs[ob.env], ob.yaw_deg)?,
            relight: load_env(&envs[other], ob.yaw_deg)?,
            exposure: ob.exposure,
        });
    }
    if let Some(dir) = s.meshes {
        for f in sorted_files(dir)? {
            let mut mesh = tnvs::trace::meshio::read_mesh(&f)?;
            mesh.normalise_to_unit_sphere();
            out.push(Object {
                name: f
                    .file_name()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned(),
                family: "mesh files".into(),
                shape: MeshShape::new(mesh),
                env: load_env(&envs[test_maps[0]], 0.0)?,
                relight: load_env(&envs[test_maps[test_maps.len().min(2) - 1]], 90.0)?,
                exposure: 1.0,
            });
        }
    }
    Ok(out)
}
