//! Where tract's time goes: S1, the S2 encoder and the S2 decoder of one variant folder, loaded the
//! way `src/infer/graphs.rs` loads them (static input facts, `into_optimized`, one plan, a
//! thread pool when `--threads` > 1), run `--runs` times after one warm-up on `export.py`'s fixed
//! inputs with every node of the optimized plan timed. Prints, per graph, milliseconds per call
//! for each op type of the optimized graph (its nodes, share of the call) and the slowest nodes
//! (with GFLOP/s by tract's own cost model and the m, k, n and kernel of their matrix product).
//!
//!     cargo run --release -p tnvs-research --example tract_profile -- models/int8w [--threads N] [--runs R] [--top K]
//!
//! Per-node times come from wrapping tract's own node evaluation (`SimpleState::
//! run_plan_with_eval`), so their sum is a little under the call's wall time (the rest is the
//! plan's bookkeeping, reported as "outside nodes").

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use tract_onnx::prelude::*;
use tract_onnx::tract_core::ops::Cost;
use tract_onnx::tract_core::plan::{self, SimpleState};

use tnvs::infer::{fixed_inputs, FILES};

mod common;
use common::{load_static, number};

const USAGE: &str = "usage: tract_profile VARIANT_DIR [--threads N] [--runs R] [--top K]";

struct Profile {
    /// Per node id: (op name, node name, total time).
    nodes: HashMap<usize, (String, String, Duration)>,
    /// Per node id: multiply-adds per call (tract's own cost model) and the matrix product line
    /// of the op's info (m, k, n and the kernel), where it has them.
    work: HashMap<usize, (f64, String)>,
    wall: Duration,
    runs: usize,
}

fn profile(plan: &Arc<TypedSimplePlan>, inputs: &TVec<TValue>, runs: usize) -> Result<Profile> {
    let mut state = SimpleState::new(plan)?;
    state.run(inputs.clone())?; // warm-up
    let model = plan.model();
    let mut work = HashMap::new();
    for node in model.nodes() {
        let facts = model.node_input_facts(node.id)?;
        let fma: f64 = node
            .op
            .cost(&facts)?
            .iter()
            .filter(|(c, _)| matches!(c, Cost::FMA(_)))
            .filter_map(|(_, n)| n.to_i64().ok())
            .map(|n| n as f64)
            .sum();
        let mult = node
            .op()
            .info()?
            .into_iter()
            .find(|l| l.starts_with("Mult:"))
            .unwrap_or_default();
        work.insert(node.id, (fma, mult));
    }
    let mut prof = Profile {
        nodes: HashMap::new(),
        work,
        wall: Duration::ZERO,
        runs,
    };
    for _ in 0..runs {
        let t = Instant::now();
        let nodes = &mut prof.nodes;
        state.run_plan_with_eval(inputs.clone(), |ctx, op_state, node, node_inputs| {
            let t = Instant::now();
            let out = plan::eval(ctx, op_state, node, node_inputs);
            let entry = nodes.entry(node.id).or_insert_with(|| {
                (
                    node.op().name().to_string(),
                    node.name.clone(),
                    Duration::ZERO,
                )
            });
            entry.2 += t.elapsed();
            out
        })?;
        prof.wall += t.elapsed();
    }
    Ok(prof)
}

fn report(label: &str, prof: &Profile, top: usize) {
    let per_call = |d: Duration| d.as_secs_f64() * 1e3 / prof.runs as f64;
    let wall = per_call(prof.wall);
    let mut by_op: HashMap<&str, (usize, Duration)> = HashMap::new();
    for (op, _, d) in prof.nodes.values() {
        let e = by_op.entry(op).or_default();
        e.0 += 1;
        e.1 += *d;
    }
    let mut ops: Vec<_> = by_op.into_iter().collect();
    ops.sort_by_key(|o| std::cmp::Reverse(o.1 .1));
    let in_nodes: f64 = ops.iter().map(|(_, (_, d))| per_call(*d)).sum();
    println!(
        "\n### {label}: {wall:.2} ms per call (mean of {} runs)\n",
        prof.runs
    );
    println!("| op (optimized graph) | nodes | ms per call | share |");
    println!("|---|---:|---:|---:|");
    for (op, (n, d)) in &ops {
        println!(
            "| {op} | {n} | {:.2} | {:.0}% |",
            per_call(*d),
            100.0 * per_call(*d) / wall
        );
    }
    println!(
        "| (outside nodes) | | {:.2} | {:.0}% |",
        wall - in_nodes,
        100.0 * (wall - in_nodes) / wall
    );
    let fma: f64 = prof.work.values().map(|w| w.0).sum();
    println!(
        "\n{:.3} GFLOP per call by tract's cost model (2 per multiply-add): {:.1} GFLOP/s over \
         the call",
        2.0 * fma / 1e9,
        2.0 * fma / 1e6 / wall
    );
    let mut nodes: Vec<_> = prof.nodes.iter().collect();
    nodes.sort_by_key(|n| std::cmp::Reverse(n.1 .2));
    println!("\nslowest nodes:\n");
    println!("| node | op | ms per call | GFLOP/s | matrix product (tract's info) |");
    println!("|---|---|---:|---:|---|");
    for (id, (op, name, d)) in nodes.into_iter().take(top) {
        let (fma, mult) = &prof.work[id];
        let rate = if *fma > 0.0 {
            format!("{:.1}", 2.0 * fma / 1e6 / per_call(*d))
        } else {
            "".into()
        };
        println!("| {name} | {op} | {:.2} | {rate} | {mult} |", per_call(*d));
    }
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let (mut dir, mut threads, mut runs, mut top) = (None, 1, 20, 8);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--threads" => threads = number(&mut args, "--threads")?,
            "--runs" => runs = number(&mut args, "--runs")?,
            "--top" => top = number(&mut args, "--top")?,
            _ if dir.is_none() => dir = Some(PathBuf::from(arg)),
            _ => bail!("unexpected argument {arg:?}; {USAGE}"),
        }
    }
    let dir = dir.context(USAGE)?;
    anyhow::ensure!(
        threads >= 1 && runs >= 1,
        "--threads and --runs must be at least 1"
    );
    let executor = (threads > 1)
        .then(|| multithread::Executor::multithread_with_name(threads, "tract-profile"));
    let plans: Vec<Arc<TypedSimplePlan>> = FILES
        .iter()
        .map(|f| load_static(&dir.join(f), executor.as_ref()).map(|(plan, _)| plan))
        .collect::<Result<_>>()?;

    let fixed = fixed_inputs();
    let s = tnvs::infer::SIZE;
    let t = |shape: &[usize], data: &[f32]| -> Result<TValue> {
        Ok(Tensor::from_shape(shape, data)?.into_tvalue())
    };
    let s1_in = tvec![
        t(&[1, 3, s, s], &fixed.image)?,
        t(&[1, 1, s, s], &fixed.mask)?
    ];
    let enc_in = tvec![
        t(&[1, 6, s, s], &fixed.normals)?,
        t(&[1, 1, s, s], &fixed.mask)?
    ];
    let mut dec_in = plans[1].run(enc_in.clone())?;
    dec_in.push(t(&[1], &[4.0])?);

    println!("{}, threads {threads}", dir.display());
    for ((plan, inputs), label) in
        plans
            .iter()
            .zip([&s1_in, &enc_in, &dec_in])
            .zip(["S1", "S2 encoder", "S2 decoder"])
    {
        report(label, &profile(plan, inputs, runs)?, top);
    }
    Ok(())
}
