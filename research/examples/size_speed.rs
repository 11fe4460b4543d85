//! Milliseconds per call of S1, the S2 encoder and the S2 decoder under tract at other network
//! input sizes (issue "Speed against error"). `tnvs::infer::Networks` holds the graphs to the
//! 128 contract, so this loads each ONNX file with tract-onnx directly, the way
//! `src/infer/graphs.rs` does (static input facts, `into_optimized`, one plan, one shared
//! thread pool for tract's multi-threaded matrix products when `--threads` > 1).
//!
//!     .venv-train/bin/python models/train/export.py --size S --out target/size-models/S --variants f32,int8w
//!     cargo run --release -p tnvs-research --example size_speed -- target/size-models [--variants f32,int8w] [--threads 2] [--runs 15] [--json]
//!
//! Every folder `ROOT/<S>/<variant>/` with the three graphs is timed. Inputs are closed-form
//! (a disc mask, a smooth image, sphere-like normals; the decoder gets the encoder's output,
//! Δθ = 4°). Rounds are interleaved over sizes and graphs (one warm-up round, then `--runs`
//! rounds, each timing every graph once), so a load change on a shared machine hits all sizes
//! alike; the median of the rounds is printed.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, ensure, Context, Result};
use serde_json::json;
use tnvs::infer::FILES;
use tract_onnx::prelude::*;

mod common;
use common::{load_static as load, number};

const USAGE: &str =
    "usage: size_speed ROOT [--variants f32,int8w] [--threads N] [--runs R] [--json]";

type Plan = Arc<TypedRunnableModel>;

/// A [1, C, S, S] tensor from a closed-form pixel function of (channel, x, y), x, y in [−1, 1].
fn field(c: usize, s: usize, f: impl Fn(usize, f32, f32) -> f32) -> Tensor {
    let k = 2.0 / (s - 1) as f32;
    tract_ndarray::Array4::from_shape_fn((1, c, s, s), |(_, ch, j, i)| {
        f(ch, -1.0 + k * i as f32, -1.0 + k * j as f32)
    })
    .into_tensor()
}

struct Graphs {
    label: String,
    size: usize,
    variant: String,
    s1: Plan,
    enc: Plan,
    dec: Plan,
    s1_in: TVec<TValue>,
    enc_in: TVec<TValue>,
    dec_in: TVec<TValue>,
}

impl Graphs {
    fn load(
        dir: &Path,
        label: &str,
        variant: &str,
        ex: Option<&multithread::Executor>,
    ) -> Result<Self> {
        let (s1, s1_shapes) = load(&dir.join(FILES[0]), ex)?;
        let (enc, _) = load(&dir.join(FILES[1]), ex)?;
        let (dec, _) = load(&dir.join(FILES[2]), ex)?;
        let size = s1_shapes[0][3];
        ensure!(
            s1_shapes[0] == [1, 3, size, size],
            "{}: image input is {:?}, expected [1, 3, S, S]",
            dir.display(),
            s1_shapes[0]
        );
        let inside = |x: f32, y: f32| x * x + y * y < 0.6;
        let mask = field(1, size, |_, x, y| if inside(x, y) { 1.0 } else { 0.0 });
        let image = field(3, size, |c, x, y| {
            (0.25 + 0.2 * (1.0 + (3.0 * x + 2.0 * y + 1.3 * c as f32).sin()))
                * (0.5 + 0.5 * x.abs())
        });
        let normals = field(6, size, |c, x, y| {
            if !inside(x, y) {
                return 0.0;
            }
            let z = (1.0 - x * x - y * y).max(0.05).sqrt();
            let v = if c < 3 { [x, -y, z] } else { [-x, y, z] };
            v[c % 3] / (x * x + y * y + z * z).sqrt()
        });
        let s1_in = tvec!(image.into(), mask.clone().into());
        let enc_in: TVec<TValue> = tvec!(normals.into(), mask.into());
        let mut dec_in = enc.run(enc_in.clone())?;
        dec_in.push(tensor1(&[4.0f32]).into());
        Ok(Graphs {
            label: label.to_owned(),
            size,
            variant: variant.to_owned(),
            s1,
            enc,
            dec,
            s1_in,
            enc_in,
            dec_in,
        })
    }

    /// One call of each graph: milliseconds [S1, encoder, decoder].
    fn round(&self) -> Result<[f64; 3]> {
        let mut ms = [0.0; 3];
        for (k, (plan, input)) in [
            (&self.s1, &self.s1_in),
            (&self.enc, &self.enc_in),
            (&self.dec, &self.dec_in),
        ]
        .into_iter()
        .enumerate()
        {
            let t = Instant::now();
            drop(plan.run(input.clone())?);
            ms[k] = t.elapsed().as_secs_f64() * 1e3;
        }
        Ok(ms)
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n.is_multiple_of(2) {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    } else {
        v[n / 2]
    }
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let (mut root, mut threads, mut runs, mut as_json) = (None, 2, 15, false);
    let mut variants = vec!["f32".to_owned(), "int8w".to_owned()];
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--threads" => threads = number(&mut args, "--threads")?,
            "--runs" => runs = number(&mut args, "--runs")?,
            "--variants" => {
                let v = args.next().context("--variants: expected a list")?;
                variants = v.split(',').map(str::to_owned).collect();
            }
            "--json" => as_json = true,
            _ if root.is_none() => root = Some(PathBuf::from(arg)),
            _ => bail!("unexpected argument {arg:?}; {USAGE}"),
        }
    }
    ensure!(
        threads >= 1 && runs >= 1,
        "--threads and --runs must be at least 1"
    );
    let root = root.context(USAGE)?;
    let executor =
        (threads > 1).then(|| multithread::Executor::multithread_with_name(threads, "size-speed"));

    // Every subfolder is one configuration: a size (`export.py --size S --out ROOT/S`) or any
    // other label (a network design); numeric labels sort as numbers, the others by name.
    let mut labels: Vec<String> = std::fs::read_dir(&root)
        .with_context(|| format!("reading {}", root.display()))?
        .filter_map(|e| Some(e.ok()?.file_name().to_str()?.to_owned()))
        .collect();
    labels.sort_by_key(|l| (l.parse::<usize>().unwrap_or(usize::MAX), l.clone()));
    let mut all = Vec::new();
    for label in &labels {
        for variant in &variants {
            let dir = root.join(label).join(variant);
            if dir.join(FILES[0]).exists() {
                all.push(Graphs::load(&dir, label, variant, executor.as_ref())?);
            }
        }
    }
    ensure!(
        !all.is_empty(),
        "{}: no LABEL/VARIANT folders with {}",
        root.display(),
        FILES.join(", ")
    );

    let mut times = vec![[Vec::new(), Vec::new(), Vec::new()]; all.len()];
    for round in 0..=runs {
        for (g, t) in all.iter().zip(&mut times) {
            let ms = g.round()?;
            if round > 0 {
                for k in 0..3 {
                    t[k].push(ms[k]);
                }
            }
        }
    }

    let rows: Vec<_> = all
        .iter()
        .zip(times)
        .map(|(g, [s1, enc, dec])| {
            (
                &g.label,
                g.size,
                g.variant.clone(),
                median(s1),
                median(enc),
                median(dec),
            )
        })
        .collect();
    if as_json {
        let rows: Vec<_> = rows.iter().map(|(l, s, v, a, b, c)| json!({"label": l, "size": s, "variant": v, "s1_ms": a, "enc_ms": b, "dec_ms": c})).collect();
        println!(
            "{}",
            json!({"root": root.display().to_string(), "threads": threads, "runs": runs, "rows": rows})
        );
    } else {
        println!(
            "{}, threads {threads}, median of {runs} interleaved rounds",
            root.display()
        );
        println!("| folder | size | variant | S1 ms | S2 encode ms | S2 decode ms |");
        println!("|---|---:|---|---:|---:|---:|");
        for (l, s, v, a, b, c) in rows {
            println!("| {l} | {s} | {v} | {a:.1} | {b:.1} | {c:.1} |");
        }
    }
    Ok(())
}
