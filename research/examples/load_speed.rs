//! Start-up cost of the networks in their two forms (issue "Speed", binary size): the three
//! graphs of `models/int8w/` parsed, checked, optimized and planned from the ONNX files and from
//! their NNEF archives (`models/nnef/`, what the binary embeds), alternated, median of N.
//!
//!     cargo run --release -p tnvs-research --example load_speed -- [N]

use std::time::Instant;
use tnvs::infer::Networks;

fn main() -> anyhow::Result<()> {
    let n: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(7);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let (mut onnx, mut nnef) = (Vec::new(), Vec::new());
    for _ in 0..n {
        for (dir, times) in [("int8w", &mut onnx), ("nnef", &mut nnef)] {
            let t0 = Instant::now();
            let nets = Networks::from_dir(&root.join(dir))?;
            times.push(t0.elapsed().as_secs_f64());
            drop(nets);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (o, e) = (median(&mut onnx), median(&mut nnef));
    println!(
        "S1 + S2 encoder + S2 decoder loaded, median of {n}: ONNX {:.1} ms, NNEF {:.1} ms ({:.2}×)",
        1e3 * o,
        1e3 * e,
        e / o
    );
    Ok(())
}
