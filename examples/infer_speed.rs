//! Milliseconds per call of S1, the S2 encoder and the S2 decoder under tract, for each variant
//! folder (`f32/`, `int8w/`, `int8/`) of a models folder, on `export.py`'s fixed inputs: the
//! median of 10 runs after one warm-up run, plus the load (parse + optimize + plan) time.
//!
//!     cargo run --release --example infer_speed -- target/fixture-models [--threads N]
//!
//! A variant tract cannot load is reported with the error, not skipped silently.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use tnvs::infer::{fixed_inputs, Networks, Options, FILES};

const RUNS: usize = 10;

fn median_ms(mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    f()?; // warm-up: first-touch allocations and caches
    let mut ms = Vec::with_capacity(RUNS);
    for _ in 0..RUNS {
        let t = Instant::now();
        f()?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    ms.sort_by(f64::total_cmp);
    Ok((ms[RUNS / 2 - 1] + ms[RUNS / 2]) / 2.0)
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let mut dir = None;
    let mut options = Options::default();
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--threads" => {
                let n = args.next().context("--threads: expected a number")?;
                options.threads = n
                    .parse()
                    .with_context(|| format!("--threads: expected a number, got {n:?}"))?;
            }
            _ if dir.is_none() => dir = Some(PathBuf::from(arg)),
            _ => bail!("unexpected argument {arg:?}; usage: infer_speed MODELS_DIR [--threads N]"),
        }
    }
    let dir = dir.context("usage: infer_speed MODELS_DIR [--threads N]")?;
    let input = fixed_inputs();
    println!("models: {}, threads: {}, median of {RUNS} runs", dir.display(), options.threads);
    println!("| variant | load s | S1 ms | S2 encode ms | S2 decode ms |");
    println!("|---|---:|---:|---:|---:|");
    for variant in ["f32", "int8w", "int8"] {
        let vdir = dir.join(variant);
        if !vdir.join(FILES[0]).exists() {
            println!("| {variant} | absent | | | |");
            continue;
        }
        let t = Instant::now();
        let nets = match Networks::from_dir_with(&vdir, &options) {
            Ok(nets) => nets,
            Err(e) => {
                println!("| {variant} | does not load | | | |");
                eprintln!("{variant}: {e:#}");
                continue;
            }
        };
        let load_s = t.elapsed().as_secs_f64();
        let s1 = median_ms(|| nets.s1(&input.image, &input.mask).map(drop))?;
        let enc = median_ms(|| nets.s2_encode(&input.normals, &input.mask).map(drop))?;
        let features = nets.s2_encode(&input.normals, &input.mask)?;
        let dec = median_ms(|| nets.s2_decode(&features, 4.0).map(drop))?;
        println!("| {variant} | {load_s:.2} | {s1:.1} | {enc:.1} | {dec:.1} |");
    }
    Ok(())
}
