//! Where tract's f32 error on the layered S1 comes from: the exported `f32/s1l.onnx` of a
//! models folder run by tract typed only, decluttered, and optimized (what the library runs),
//! each against `export.py`'s float64 reference on the fixed inputs, fed training's prior
//! (`reference/s1l_prior.f32`) and the prior Rust makes from the mask (what `tests/models.rs`
//! feeds it). Equal errors at every stage put them in tract's own arithmetic, not in its
//! graph rewrites.
//!
//!     cargo run --release -p tnvs-research --example tract_f32_stages -- models

use std::path::{Path, PathBuf};

use anyhow::{ensure, Context, Result};
use tnvs::infer::{fixed_inputs, Networks, SIZE};
use tract_onnx::prelude::*;

fn read_f32(path: &Path) -> Result<Vec<f32>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn main() -> Result<()> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .context("usage: tract_f32_stages MODELS_DIR")?,
    );
    let (onnx, rdir) = (dir.join("f32/s1l.onnx"), dir.join("reference"));
    let want =
        ["s1l_exist", "s1l_depth", "s1l_normal"].map(|n| read_f32(&rdir.join(format!("{n}.f32"))));
    let want: Vec<Vec<f32>> = want.into_iter().collect::<Result<_>>()?;
    let input = fixed_inputs();
    let training_prior = read_f32(&rdir.join("s1l_prior.f32"))?;
    let rust_prior = Networks::s1_layers_prior(&input.mask, &input.rays);
    ensure!(
        rust_prior.len() == training_prior.len(),
        "the reference prior has {} values, Rust's {}",
        training_prior.len(),
        rust_prior.len()
    );
    println!(
        "prior: Rust's against training's, max |Δ| {:.2e}",
        max_abs_diff(&rust_prior, &training_prior)
    );
    let planes = training_prior.len() / (SIZE * SIZE);
    for (which, prior) in [
        ("training's prior", &training_prior),
        ("Rust's prior", &rust_prior),
    ] {
        let inputs: TVec<TValue> = tvec![
            Tensor::from_shape(&[1, 3, SIZE, SIZE], &input.image)?.into(),
            Tensor::from_shape(&[1, 1, SIZE, SIZE], &input.mask)?.into(),
            Tensor::from_shape(&[1, planes, SIZE, SIZE], prior)?.into(),
        ];
        for stage in ["typed", "decluttered", "optimized"] {
            let mut model = tract_onnx::onnx()
                .model_for_path(&onnx)
                .with_context(|| format!("reading {}", onnx.display()))?;
            for (ix, c) in [3, 1, planes].into_iter().enumerate() {
                model.set_input_fact(
                    ix,
                    InferenceFact::dt_shape(f32::datum_type(), [1, c, SIZE, SIZE]),
                )?;
            }
            let typed = model.into_typed()?;
            let model = match stage {
                "typed" => typed,
                "decluttered" => typed.into_decluttered()?,
                _ => typed.into_optimized()?,
            };
            let out = model.into_runnable()?.run(inputs.clone())?;
            let mut line = format!("{which}, {stage}:");
            for ((name, o), w) in ["exist", "depth", "normal"].iter().zip(&out).zip(&want) {
                let got = o.try_as_plain_ram()?;
                line += &format!(" {name} {:.2e}", max_abs_diff(got.as_slice::<f32>()?, w));
            }
            println!("{line}");
        }
    }
    Ok(())
}
