//! The ONNX networks under tract against PyTorch (docs/design.md "Networks: the I/O contract"): `models/train/export.py` writes
//! PyTorch's outputs on its closed-form `fixed_inputs()` to `reference/` (the exported weights
//! computed in float64, rounded once: `export.in_float64`); this test makes the
//! same inputs ([`tnvs::infer::fixed_inputs`]), runs S1 and S2 (encode, then decode at the
//! reference's Δθ) with tract, and compares.
//!
//! The models folder is `$TNVS_MODELS_DIR` when set (e.g. the random-weight fixtures:
//! `TNVS_MODELS_DIR=target/fixture-models`, made by
//! `.venv-train/bin/python models/train/export.py --random --out target/fixture-models`), else
//! `models/` once trained models are there; without either the model tests print a note and
//! pass. `f32/` must match within [`F32_TOL`]; `int8w/` and `int8/` are quantized, so only
//! their distance to the f32 reference is printed, with sanity bars (finite; unit normals for
//! `int8w`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, Result};
use tnvs::infer::{fixed_inputs, Networks, FILES, SIZE};

/// Max abs difference allowed between tract's f32 graphs and the float64 reference.
const F32_TOL: f32 = 1e-4;

fn models_dir() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("TNVS_MODELS_DIR") {
        return Some(PathBuf::from(dir));
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    dir.join("f32").join("s1.onnx").exists().then_some(dir)
}

fn models_or_skip(test: &str) -> Option<PathBuf> {
    let dir = models_dir();
    if dir.is_none() {
        eprintln!(
            "{test}: skipped, no models (set TNVS_MODELS_DIR, e.g. to target/fixture-models from \
             `export.py --random`, or train models into models/)"
        );
    }
    dir
}

/// The f32 networks, loaded once for all tests of this binary.
fn f32_networks(dir: &Path) -> &'static Networks {
    static NETS: OnceLock<Networks> = OnceLock::new();
    NETS.get_or_init(|| match Networks::from_dir(&dir.join("f32")) {
        Ok(nets) => nets,
        Err(e) => panic!("{e:#}"),
    })
}

struct Reference {
    dtheta_deg: f32,
    s1_normals: Vec<f32>,
    dec_normals: Vec<f32>,
    dec_mask: Vec<f32>,
}

fn read_reference(dir: &Path) -> Result<Reference> {
    let rdir = dir.join("reference");
    let index_path = rdir.join("index.json");
    let index: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&index_path)
            .with_context(|| format!("reading {}", index_path.display()))?,
    )
    .with_context(|| format!("parsing {}", index_path.display()))?;
    let read = |key: &str| -> Result<Vec<f32>> {
        let shape: Vec<usize> = serde_json::from_value(index[key].clone())
            .with_context(|| format!("{}: `{key}` is not a shape", index_path.display()))?;
        let path = rdir.join(format!("{key}.f32"));
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        anyhow::ensure!(
            bytes.len() == 4 * shape.iter().product::<usize>(),
            "{}: {} bytes, expected shape {shape:?} of f32",
            path.display(),
            bytes.len()
        );
        Ok(bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect())
    };
    let dtheta_deg = index["dtheta_deg"]
        .as_f64()
        .with_context(|| format!("{}: no number `dtheta_deg`", index_path.display()))?
        as f32;
    Ok(Reference {
        dtheta_deg,
        s1_normals: read("s1_normals")?,
        dec_normals: read("dec_normals")?,
        dec_mask: read("dec_mask")?,
    })
}

/// Outputs of one variant on the fixed inputs.
struct Outputs {
    s1_normals: Vec<f32>,
    dec_normals: Vec<f32>,
    dec_mask: Vec<f32>,
}

fn run_fixed(nets: &Networks, dtheta_deg: f32) -> Result<Outputs> {
    let input = fixed_inputs();
    let s1_normals = nets.s1(&input.image, &input.mask)?;
    let features = nets.s2_encode(&input.normals, &input.mask)?;
    let (dec_normals, dec_mask) = nets.s2_decode(&features, dtheta_deg)?;
    Ok(Outputs {
        s1_normals,
        dec_normals,
        dec_mask,
    })
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Largest | |n| − 1 | over the mask pixels, for both normal maps of a `6·S·S` tensor.
fn max_unit_error(normals: &[f32], mask: &[f32]) -> f32 {
    let plane = SIZE * SIZE;
    let mut worst = 0.0f32;
    for p in (0..plane).filter(|&p| mask[p] > 0.5) {
        for map in 0..2 {
            let n: f32 = (0..3)
                .map(|c| normals[(3 * map + c) * plane + p].powi(2))
                .sum::<f32>()
                .sqrt();
            worst = worst.max((n - 1.0).abs());
        }
    }
    worst
}

/// Max abs differences to the reference: S1 normals, decoder normals, decoder mask.
fn diffs(out: &Outputs, reference: &Reference) -> [f32; 3] {
    [
        max_abs_diff(&out.s1_normals, &reference.s1_normals),
        max_abs_diff(&out.dec_normals, &reference.dec_normals),
        max_abs_diff(&out.dec_mask, &reference.dec_mask),
    ]
}

#[test]
fn f32_graphs_match_pytorch() {
    let Some(dir) = models_or_skip("f32_graphs_match_pytorch") else {
        return;
    };
    let reference = read_reference(&dir).unwrap_or_else(|e| panic!("{e:#}"));
    let out =
        run_fixed(f32_networks(&dir), reference.dtheta_deg).unwrap_or_else(|e| panic!("{e:#}"));
    let [s1, dec_n, dec_m] = diffs(&out, &reference);
    eprintln!("f32 vs PyTorch ({}): max |Δ| S1 normals {s1:.2e}, S2 normals {dec_n:.2e}, S2 mask {dec_m:.2e} (Δθ = {}°)", dir.display(), reference.dtheta_deg);
    for (what, d) in [
        ("S1 normals", s1),
        ("S2 decoder normals", dec_n),
        ("S2 decoder mask", dec_m),
    ] {
        assert!(
            d <= F32_TOL,
            "{what}: max abs difference to PyTorch {d:.3e} > {F32_TOL:.0e}"
        );
    }
}

#[test]
fn quantized_graphs_stay_sane() {
    let Some(dir) = models_or_skip("quantized_graphs_stay_sane") else {
        return;
    };
    let reference = read_reference(&dir).unwrap_or_else(|e| panic!("{e:#}"));
    let mask = fixed_inputs().mask;
    for variant in ["int8w", "int8"] {
        let vdir = dir.join(variant);
        if !vdir.join(FILES[0]).exists() {
            eprintln!("{variant}: not present in {}", dir.display());
            continue;
        }
        let nets = match Networks::from_dir(&vdir) {
            Ok(nets) => nets,
            // The full-int8 QOperator graphs use onnxruntime's com.microsoft operators, which
            // tract may not implement: reported, not failed, because the f32 and int8w graphs
            // are the ones the binary can embed.
            Err(e) if variant == "int8" => {
                eprintln!("int8: tract cannot load it: {e:#}");
                continue;
            }
            Err(e) => panic!("{e:#}"),
        };
        let out =
            run_fixed(&nets, reference.dtheta_deg).unwrap_or_else(|e| panic!("{variant}: {e:#}"));
        let [s1, dec_n, dec_m] = diffs(&out, &reference);
        eprintln!("{variant} vs PyTorch (float64): max |Δ| S1 normals {s1:.3e}, S2 normals {dec_n:.3e}, S2 mask {dec_m:.3e}");
        for (what, v) in [
            ("S1 normals", &out.s1_normals),
            ("S2 normals", &out.dec_normals),
            ("S2 mask", &out.dec_mask),
        ] {
            assert!(
                v.iter().all(|x| x.is_finite()),
                "{variant}: {what} has non-finite values"
            );
        }
        if variant == "int8w" {
            for (what, n) in [("S1", &out.s1_normals), ("S2", &out.dec_normals)] {
                let e = max_unit_error(n, &mask);
                assert!(
                    e <= 1e-3,
                    "{variant}: {what} normals are not unit on the mask (max ||n| − 1| = {e:.3e})"
                );
            }
        }
    }
}

/// A reference tensor of `export.py` (raw little-endian f32).
fn reference_f32(rdir: &Path, name: &str) -> Vec<f32> {
    let bytes = std::fs::read(rdir.join(format!("{name}.f32")))
        .unwrap_or_else(|e| panic!("{}: {e}", rdir.join(name).display()));
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// The layered S1 (`--bounces layers`) under tract against PyTorch on `fixed_inputs()` and
/// training's own prior of that mask (`export.s1l_prior`); the prior Rust makes from the mask
/// and the crop's rays (`Networks::s1_layers_prior`) is training's to f32 rounding, and the
/// rays are training's (`export.fixed_rays`, where the reference has them), so what the
/// binary feeds the graph is what training fed it. f32 within [`F32_TOL`]; int8w: existence logits keep their sign
/// where PyTorch's are clear of 0, depths within 0.005 on average (0.05 at most) over the
/// layers PyTorch's logits say exist (a missing layer's depth is never read: off the mask
/// one moved by 0.058 with the step-3 071 s1lm weights, where the existing ones moved by
/// 0.0085 at most) and normals within 1° on average, a sanity bar on made-up inputs (its
/// accuracy is measured on the test split, `models/README.md`).
#[test]
fn layered_s1_matches_pytorch() {
    let Some(dir) = models_or_skip("layered_s1_matches_pytorch") else {
        return;
    };
    let rdir = dir.join("reference");
    assert!(
        dir.join("f32/s1l.onnx").exists() && rdir.join("s1l_exist.f32").exists(),
        "{}: no layered S1 or reference (export.py writes both)",
        dir.display()
    );
    let input = fixed_inputs();
    if rdir.join("s1l_rays.f32").exists() {
        let rays = reference_f32(&rdir, "s1l_rays");
        let ours: Vec<f32> = input.rays.iter().flat_map(|r| r.to_array()).collect();
        let dr = max_abs_diff(&ours, &rays);
        assert!(
            dr <= 1e-6,
            "Rust's crop rays differ from training's by {dr:.2e}"
        );
    }
    let prior = reference_f32(&rdir, "s1l_prior");
    let ours = Networks::s1_layers_prior(&input.mask, &input.rays);
    assert_eq!(
        ours.len(),
        prior.len(),
        "the prior Rust makes has {} values, training's {}",
        ours.len(),
        prior.len()
    );
    let dp = max_abs_diff(&ours, &prior);
    assert!(
        dp <= 1e-5,
        "Rust's prior differs from training's by {dp:.2e}"
    );
    assert!(
        prior.iter().any(|&v| v != 0.0),
        "the reference prior is empty"
    );
    let (exist, depth, normal) = (
        reference_f32(&rdir, "s1l_exist"),
        reference_f32(&rdir, "s1l_depth"),
        reference_f32(&rdir, "s1l_normal"),
    );
    for variant in ["f32", "int8w"] {
        let nets = Networks::from_dir(&dir.join(variant)).unwrap_or_else(|e| panic!("{e:#}"));
        assert!(nets.has_layers());
        let got = nets
            .s1_layers(&input.image, &input.mask, &input.rays)
            .unwrap_or_else(|e| panic!("{variant}: {e:#}"));
        let d = [
            max_abs_diff(&got.exist, &exist),
            max_abs_diff(&got.depth, &depth),
            max_abs_diff(&got.normal, &normal),
        ];
        eprintln!("layered S1 {variant} vs PyTorch (float64): max |Δ| exist {:.2e}, depth {:.2e}, normal {:.2e}", d[0], d[1], d[2]);
        if variant == "f32" {
            assert!(
                d.iter().all(|&d| d <= F32_TOL),
                "{variant}: layered S1 differs from PyTorch by {d:?} > {F32_TOL:e}"
            );
        } else {
            let flipped = got
                .exist
                .iter()
                .zip(&exist)
                .filter(|(a, b)| b.abs() > 0.5 && a.signum() != b.signum())
                .count();
            // Layer l at pixel p exists where PyTorch's logits of layers 0..=l are all > 0.
            let plane = SIZE * SIZE;
            let exists: Vec<bool> = (0..depth.len())
                .map(|i| (0..=i / plane).all(|l| exist[l * plane + i % plane] > 0.0))
                .collect();
            let dz: Vec<f64> = got
                .depth
                .iter()
                .zip(&depth)
                .zip(&exists)
                .filter(|(_, &e)| e)
                .map(|((a, b), _)| (a - b).abs() as f64)
                .collect();
            assert!(
                !dz.is_empty(),
                "{variant}: the reference has no layer anywhere"
            );
            let mean_dz = dz.iter().sum::<f64>() / dz.len() as f64;
            let max_dz = dz.iter().copied().fold(0.0f64, f64::max);
            let angles: Vec<f32> = (0..got.normal.len() / 3)
                .map(|i| {
                    let (l, p) = (i / (SIZE * SIZE), i % (SIZE * SIZE));
                    let at = |v: &[f32], c: usize| v[(3 * l + c) * SIZE * SIZE + p];
                    let dot: f32 = (0..3).map(|c| at(&got.normal, c) * at(&normal, c)).sum();
                    dot.clamp(-1.0, 1.0).acos().to_degrees()
                })
                .collect();
            let mean_angle = angles.iter().map(|&a| a as f64).sum::<f64>() / angles.len() as f64;
            eprintln!("layered S1 {variant}: {flipped} clear logits flipped, mean |Δdepth| {mean_dz:.2e}, mean normal angle {mean_angle:.3}°");
            assert_eq!(
                flipped, 0,
                "{variant}: {flipped} existence logits changed sign"
            );
            eprintln!("layered S1 {variant}: over the {} existing layer pixels, mean |Δdepth| {mean_dz:.2e}, max {max_dz:.2e}", dz.len());
            assert!(mean_dz <= 5e-3 && max_dz <= 0.05, "{variant}: existing layers' depths differ by {mean_dz:.2e} on average, {max_dz:.2e} at most");
            assert!(
                mean_angle <= 1.0,
                "{variant}: normals {mean_angle:.2}° off on average"
            );
        }
    }
}

/// The appearance graph (`--bounces all`) under tract against PyTorch, f32 and int8w, on
/// `export.appearance_inputs()`: bg = 0.5·image + 0.1, copy = mask·image + (1 − mask)·bg.
/// f32 within [`F32_TOL`]; int8w (rounded weights) within 1 % of the image's largest value, a
/// sanity bar on these made-up inputs: its accuracy is measured on the test split
/// (`evaluate.py --appearance-only --onnx models/int8w`, `models/README.md`).
#[test]
fn appearance_graph_matches_pytorch() {
    let Some(dir) = models_or_skip("appearance_graph_matches_pytorch") else {
        return;
    };
    let rdir = dir.join("reference");
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rdir.join("index.json")).unwrap()).unwrap();
    assert!(
        index.get("app_residual").is_some() && dir.join("f32/appearance.onnx").exists(),
        "{}: no appearance graph or reference (export.py writes both)",
        dir.display()
    );
    let bytes = std::fs::read(rdir.join("app_residual.f32")).unwrap();
    let want: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let dtheta = index["dtheta_deg"].as_f64().unwrap() as f32;
    let input = fixed_inputs();
    let n = SIZE * SIZE;
    let bg: Vec<f32> = input.image.iter().map(|v| 0.5 * v + 0.1).collect();
    let copy: Vec<f32> = (0..3 * n)
        .map(|k| input.mask[k % n] * input.image[k] + (1.0 - input.mask[k % n]) * bg[k])
        .collect();
    let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(
        scale > 1e-4,
        "the reference residual is zero: nothing would be compared"
    );
    let image_max = copy.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    for (variant, tol) in [("f32", F32_TOL), ("int8w", 0.01 * image_max)] {
        let nets = Networks::from_dir(&dir.join(variant)).unwrap_or_else(|e| panic!("{e:#}"));
        assert!(nets.has_appearance());
        let got = nets
            .appearance(&copy, &bg, &input.mask, dtheta)
            .unwrap_or_else(|e| panic!("{e:#}"));
        assert!(
            got.iter().all(|v| v.is_finite()),
            "{variant}: non-finite residual"
        );
        let d = max_abs_diff(&got, &want);
        eprintln!("appearance {variant} vs PyTorch (float64): max |Δ| {d:.2e} (largest |residual| {scale:.2e})");
        assert!(
            d <= tol,
            "{variant}: appearance residual differs from PyTorch by {d:.3e} > {tol:.1e}"
        );
    }
}

/// A models folder without `appearance.onnx` still serves S1 and S2; asking it for the
/// appearance network is an error that names the file and the way out.
#[test]
fn missing_appearance_graph_is_a_clear_error() {
    let Some(dir) = models_or_skip("missing_appearance_graph_is_a_clear_error") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    for f in FILES {
        std::fs::copy(dir.join("f32").join(f), tmp.path().join(f)).unwrap();
    }
    let nets = Networks::from_dir(tmp.path()).unwrap_or_else(|e| panic!("{e:#}"));
    assert!(!nets.has_appearance());
    let input = fixed_inputs();
    let n = SIZE * SIZE;
    let err = nets
        .appearance(&vec![0.1; 3 * n], &vec![0.1; 3 * n], &input.mask, 3.0)
        .unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.contains("appearance.onnx")
            && msg.contains("expected a models folder that has it, or the two-bounce model"),
        "{msg}"
    );
    assert!(msg.contains(&tmp.path().display().to_string()), "{msg}");
}

/// Pipeline stages on different threads share one `Networks` and pass features along.
#[test]
fn networks_are_shareable_across_threads() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<Networks>();
    send_sync::<tnvs::infer::S2Features>();
}

#[test]
fn wrong_input_lengths_are_errors() {
    let Some(dir) = models_or_skip("wrong_input_lengths_are_errors") else {
        return;
    };
    let nets = f32_networks(&dir);
    let input = fixed_inputs();
    let err = nets.s1(&input.image[1..], &input.mask).unwrap_err();
    assert!(format!("{err:#}").contains("`image`"), "{err:#}");
    let err = nets
        .s2_encode(&input.normals, &input.mask[..SIZE])
        .unwrap_err();
    assert!(format!("{err:#}").contains("`mask`"), "{err:#}");
    let features = nets
        .s2_encode(&input.normals, &input.mask)
        .unwrap_or_else(|e| panic!("{e:#}"));
    assert!(nets.s2_decode(&features, f32::NAN).is_err());
}

/// A folder whose three files are `files` (name, bytes).
fn folder(files: &[(&str, Vec<u8>)]) -> tempfile::TempDir {
    let tmp = tempfile::tempdir().expect("temp dir");
    for (name, bytes) in files {
        std::fs::write(tmp.path().join(name), bytes).expect("writing a fixture file");
    }
    tmp
}

#[test]
fn garbage_onnx_error_names_the_file() {
    let tmp = folder(&FILES.map(|name| (name, b"not an onnx graph".to_vec())));
    let err = format!("{:#}", Networks::from_dir(tmp.path()).unwrap_err());
    eprintln!("{err}");
    assert!(
        err.contains("s1.onnx") && err.contains(&tmp.path().display().to_string()),
        "{err}"
    );
}

#[test]
fn missing_file_error_names_the_path() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let err = format!("{:#}", Networks::from_dir(tmp.path()).unwrap_err());
    eprintln!("{err}");
    assert!(
        err.contains(&tmp.path().join("s1.onnx").display().to_string()),
        "{err}"
    );
}

#[test]
fn truncated_onnx_error_names_the_file() {
    let Some(dir) = models_or_skip("truncated_onnx_error_names_the_file") else {
        return;
    };
    let read = |name: &str| std::fs::read(dir.join("f32").join(name)).expect("reading a model");
    let mut enc = read(FILES[1]);
    enc.truncate(enc.len() / 2);
    let tmp = folder(&[
        (FILES[0], read(FILES[0])),
        (FILES[1], enc),
        (FILES[2], read(FILES[2])),
    ]);
    let err = format!("{:#}", Networks::from_dir(tmp.path()).unwrap_err());
    eprintln!("{err}");
    assert!(err.contains("s2_encoder.onnx"), "{err}");
}

/// The contract check at load: a graph in the wrong slot is refused, naming what was expected.
#[test]
fn graph_with_other_interface_is_refused() {
    let Some(dir) = models_or_skip("graph_with_other_interface_is_refused") else {
        return;
    };
    let read = |name: &str| std::fs::read(dir.join("f32").join(name)).expect("reading a model");
    let (s1, enc, dec) = (read(FILES[0]), read(FILES[1]), read(FILES[2]));
    let err = format!("{:#}", Networks::from_bytes(&enc, &enc, &dec).unwrap_err());
    eprintln!("{err}");
    assert!(
        err.contains("s1.onnx") && err.contains("image f32 [1, 3, 128, 128]"),
        "{err}"
    );
    let err = format!("{:#}", Networks::from_bytes(&s1, &enc, &enc).unwrap_err());
    eprintln!("{err}");
    assert!(
        err.contains("s2_decoder.onnx") && err.contains("dtheta"),
        "{err}"
    );
}
