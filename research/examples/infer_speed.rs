//! Milliseconds per call of S1, the S2 encoder and the S2 decoder under tract, for each variant
//! folder (`f32/`, `int8w/`, `int8/`, and `nnef/`: int8w converted to NNEF) of a models folder, on `export.py`'s fixed inputs: the
//! median of 10 runs (`--runs`) after one warm-up run, plus the load (parse + optimize + plan)
//! time.
//!
//!     cargo run --release -p tnvs-research --example infer_speed -- target/fixture-models [--threads N] [--runs R] [--json]
//!
//! `--json` prints one JSON object instead of the markdown table (what `benches/peers.py`
//! reads): `{"models", "threads", "runs", "variants": {NAME: {"load_s", "s1_ms", "enc_ms",
//! "dec_ms"} | {"absent": true} | {"error": "..."}}}`.
//!
//! A variant tract cannot load is reported with the error, not skipped silently.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, ensure, Context, Result};
use serde_json::json;
use tnvs::infer::{fixed_inputs, Networks, Options, FILES, NNEF_FILES};

mod common;
use common::number;

const USAGE: &str = "usage: infer_speed MODELS_DIR [--threads N] [--runs R] [--json]";

fn median_ms(runs: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    f()?; // warm-up: first-touch allocations and caches
    let mut ms = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        f()?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    ms.sort_by(f64::total_cmp);
    Ok(if runs.is_multiple_of(2) {
        (ms[runs / 2 - 1] + ms[runs / 2]) / 2.0
    } else {
        ms[runs / 2]
    })
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let mut dir = None;
    let mut options = Options::default();
    let mut runs = 10;
    let mut as_json = false;
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--threads" => options.threads = number(&mut args, "--threads")?,
            "--runs" => runs = number(&mut args, "--runs")?,
            "--json" => as_json = true,
            _ if dir.is_none() => dir = Some(PathBuf::from(arg)),
            _ => bail!("unexpected argument {arg:?}; {USAGE}"),
        }
    }
    ensure!(runs >= 1, "--runs: must be at least 1");
    let dir = dir.context(USAGE)?;
    let input = fixed_inputs();
    if !as_json {
        println!(
            "models: {}, threads: {}, median of {runs} runs",
            dir.display(),
            options.threads
        );
        println!("| variant | load s | S1 ms | S2 encode ms | S2 decode ms |");
        println!("|---|---:|---:|---:|---:|");
    }
    let mut variants = serde_json::Map::new();
    // `nnef/`: the int8w graphs in the NNEF form the binary embeds (`cargo run --release -p xtask -- export-nnef`).
    for variant in ["f32", "int8w", "int8", "nnef"] {
        let vdir = dir.join(variant);
        if !vdir.join(FILES[0]).exists() && !vdir.join(NNEF_FILES[0]).exists() {
            if !as_json {
                println!("| {variant} | absent | | | |");
            }
            variants.insert(variant.into(), json!({ "absent": true }));
            continue;
        }
        let t = Instant::now();
        let nets = match Networks::from_dir_with(&vdir, &options) {
            Ok(nets) => nets,
            Err(e) => {
                if !as_json {
                    println!("| {variant} | does not load | | | |");
                }
                eprintln!("{variant}: {e:#}");
                variants.insert(variant.into(), json!({ "error": format!("{e:#}") }));
                continue;
            }
        };
        let load_s = t.elapsed().as_secs_f64();
        let s1 = median_ms(runs, || nets.s1(&input.image, &input.mask).map(drop))?;
        let enc = median_ms(runs, || {
            nets.s2_encode(&input.normals, &input.mask).map(drop)
        })?;
        let features = nets.s2_encode(&input.normals, &input.mask)?;
        let dec = median_ms(runs, || nets.s2_decode(&features, 4.0).map(drop))?;
        if !as_json {
            println!("| {variant} | {load_s:.2} | {s1:.1} | {enc:.1} | {dec:.1} |");
        }
        variants.insert(
            variant.into(),
            json!({ "load_s": load_s, "s1_ms": s1, "enc_ms": enc, "dec_ms": dec }),
        );
    }
    if as_json {
        let out = json!({
            "models": dir.display().to_string(),
            "threads": options.threads,
            "runs": runs,
            "variants": variants,
        });
        println!("{out}");
    }
    Ok(())
}
