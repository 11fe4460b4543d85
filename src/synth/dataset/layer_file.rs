//! The layer file of an object (crops only): the true straight-ray layers of every layer view,
//! peeled through the object's crop window ([`LAYERS_FILE`], channels
//! [`crop_layer_channels`]), described by the dataset's `layers.json`, and added to objects
//! rendered before layers existed. Its own file because peeling needs no path tracing: it is
//! written for a new object and for an old one alike.

use super::window::crop_window;
use super::{DatasetSpec, ObjectSpec};
use crate::atomic::write_atomically;
use crate::camera::Camera;
use crate::layers::peel::peel_window;
use crate::synth::families::family_mesh;
use crate::trace::bvh::MeshShape;
use crate::trace::view::Window;
use anyhow::{ensure, Context, Result};
use serde_json::{json, Value};
use std::path::Path;

/// Most layers per pixel a crop layer file keeps (the training families cross at most six;
/// the count channel gives the true number where a ray crosses more).
pub const CROP_LAYERS: usize = 6;

/// The layer file of an object (crops only): `[layer view][channel][row][column]` little-endian
/// f16, channels [`crop_layer_channels`], layer views ([`is_layer_view`]) in the manifest's
/// order, C×C each, through the object's crop window.
pub const LAYERS_FILE: &str = "layers.f16";

/// Whether the view at `theta` degrees has its layers in the layer file: every 3° (7 of the
/// 19 views of −9…9), enough photos for S1 and a third of the space.
pub fn is_layer_view(theta: f32) -> bool {
    theta.rem_euclid(3.0) == 0.0
}

/// `L.count` (the interfaces the pixel-centre ray crosses, all of them, an odd count of a
/// grazing ray repaired to even as `Layers::validate` does), then for k = 1…
/// [`CROP_LAYERS`] the layer file's `Lk.Z Lk.NX Lk.NY Lk.NZ` (distance from the view's eye,
/// world units, and the outward normal in the view's camera space; 0 beyond the count).
pub fn crop_layer_channels() -> Vec<String> {
    std::iter::once("L.count".to_string())
        .chain((1..=CROP_LAYERS).flat_map(crate::layers::channels))
        .collect()
}

/// What `layers.json` says of the layer files.
pub(super) fn layers_index(spec: &DatasetSpec) -> Value {
    json!({
        "format": "tnvs-synth crop layers 1",
        "file": LAYERS_FILE,
        "views_deg": spec.views.iter().copied().filter(|&t| is_layer_view(t)).collect::<Vec<f32>>(),
        "max_layers": CROP_LAYERS,
        "channels": crop_layer_channels(),
        "crop": spec.crop,
    })
}

/// The layer file of an object already rendered: the same window (recomputed, and checked
/// against the one its `done.json` records), peeled.
pub(super) fn add_layers(spec: &DatasetSpec, o: &ObjectSpec, dir: &Path) -> Result<()> {
    let c = spec
        .crop
        .context("layers are added to crop datasets only")?;
    let shape = MeshShape::new(family_mesh(o.family, o.shape_seed)?);
    let cams: Vec<Camera> = spec
        .views
        .iter()
        .map(|&theta| Camera::orbit(theta, spec.width, spec.height, spec.fov))
        .collect::<crate::Result<_>>()?;
    let win = crop_window(&shape, &cams, c);
    let done = dir.join("done.json");
    let stats: Value = serde_json::from_str(
        &std::fs::read_to_string(&done)
            .with_context(|| format!("{}: cannot read", done.display()))?,
    )
    .with_context(|| format!("{}: not JSON", done.display()))?;
    let recorded = |k: &str| stats["crop"][k].as_f64().unwrap_or(f64::NAN) as f32;
    let same = (recorded("x0") - win.x0).abs() <= 1e-3
        && (recorded("y0") - win.y0).abs() <= 1e-3
        && (recorded("side") - win.scale * c as f32).abs() <= 1e-3;
    ensure!(same, "{}: its crop window is not the one this version computes; regenerate the object (delete its folder)", done.display());
    write_layers(spec, &shape, &cams, &win, dir)
}

/// Peels the layer views through `win` and writes the object's layer file.
pub(super) fn write_layers(
    spec: &DatasetSpec,
    shape: &MeshShape,
    cams: &[Camera],
    win: &Window,
    dir: &Path,
) -> Result<()> {
    let n = win.width * win.height;
    let mut bytes: Vec<u8> = Vec::new();
    let mut put = |plane: &mut dyn Iterator<Item = f32>| {
        bytes.extend(plane.flat_map(|x| half::f16::from_f32(x).to_le_bytes()))
    };
    for (&theta, cam) in spec.views.iter().zip(cams) {
        if !is_layer_view(theta) {
            continue;
        }
        let mut layers = peel_window(shape, cam, win, &vec![1.0; n]);
        // A grazing ray can cross a closed mesh an odd number of times: repaired as the layer
        // file's reader repairs it (its last layer dropped), so every count here is even.
        layers.validate(&format!("{}: layers at {theta}°", dir.display()))?;
        put(&mut (0..n).map(|p| layers.count(p) as f32));
        for k in 0..CROP_LAYERS {
            let kept = k < layers.depth.len();
            put(&mut (0..n).map(|p| if kept { layers.depth[k][p] } else { 0.0 }));
            for c in 0..3 {
                put(&mut (0..n).map(|p| if kept { layers.normal[k][p][c] } else { 0.0 }));
            }
        }
    }
    write_atomically(&dir.join(LAYERS_FILE), |tmp| {
        Ok(std::fs::write(tmp, &bytes)?)
    })
}
