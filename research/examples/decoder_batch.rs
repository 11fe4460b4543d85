//! Issue "Speed": does batching the S2 decoder's per-angle calls pay on the CPU? Loads the
//! shipped decoder (`models/int8w/s2_decoder.onnx`) once with batch 1 and once with batch B
//! (the same graph, its input facts set to B), runs B angles both ways on the same features,
//! checks the outputs agree, and prints the medians.
//!
//!     cargo run --release -p tnvs-research --example decoder_batch -- [B] [REPEATS]

use std::time::Instant;
use tract_onnx::prelude::*;

const S: usize = 128;
const SKIPS: [(usize, usize); 5] = [
    (16, S),
    (32, S / 2),
    (64, S / 4),
    (96, S / 8),
    (128, S / 16),
];

fn plan(bytes: &[u8], batch: usize) -> TractResult<std::sync::Arc<TypedRunnableModel>> {
    let mut model = tract_onnx::onnx().model_for_read(&mut &bytes[..])?;
    for (i, &(c, s)) in SKIPS.iter().enumerate() {
        model.set_input_fact(
            i,
            InferenceFact::dt_shape(f32::datum_type(), [batch, c, s, s]),
        )?;
    }
    model.set_input_fact(5, InferenceFact::dt_shape(f32::datum_type(), [batch]))?;
    model.into_optimized()?.into_runnable()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> TractResult<()> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (b, repeats) = (
        args.first().copied().unwrap_or(6),
        args.get(1).copied().unwrap_or(5),
    );
    let bytes = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/int8w/s2_decoder.onnx"
    ))?;
    let (one, many) = (plan(&bytes, 1)?, plan(&bytes, b)?);
    // Features that vary in space (a smooth pattern), the same for every angle.
    let feat = |c: usize, s: usize, n: usize| -> Tensor {
        let one: Vec<f32> = (0..c * s * s)
            .map(|i| ((i % 97) as f32 * 0.07).sin())
            .collect();
        tract_ndarray::Array4::from_shape_vec((n, c, s, s), one.repeat(n))
            .unwrap()
            .into_tensor()
    };
    let angles: Vec<f32> = (0..b)
        .map(|k| -9.0 + 18.0 * k as f32 / (b.max(2) - 1) as f32)
        .collect();
    let single: Vec<TValue> = SKIPS
        .iter()
        .map(|&(c, s)| feat(c, s, 1).into_tvalue())
        .collect();
    let batched: Vec<TValue> = SKIPS
        .iter()
        .map(|&(c, s)| feat(c, s, b).into_tvalue())
        .collect();
    let (mut t1, mut tb) = (Vec::new(), Vec::new());
    let mut worst = 0.0f32;
    for _ in 0..repeats {
        let t = Instant::now();
        let mut outs = Vec::new();
        for &a in &angles {
            let mut inp = single.clone();
            inp.push(tensor1(&[a]).into_tvalue());
            outs.push(one.run(inp.into())?);
        }
        t1.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let mut inp = batched.clone();
        inp.push(tensor1(&angles).into_tvalue());
        let out = many.run(inp.into())?;
        tb.push(t.elapsed().as_secs_f64());
        let n = out[0].to_plain_array_view::<f32>()?;
        for (k, o) in outs.iter().enumerate() {
            let m = o[0].to_plain_array_view::<f32>()?;
            for (x, y) in m
                .iter()
                .zip(n.slice(tract_ndarray::s![k..k + 1, .., .., ..]).iter())
            {
                worst = worst.max((x - y).abs());
            }
        }
    }
    let (m1, mb) = (median(t1), median(tb));
    println!(
        "S2 decoder, {b} angles, one thread: {b} calls of batch 1 {:.1} ms ({:.1} ms/angle), one call of batch {b} {:.1} ms ({:.1} ms/angle); batched/single {:.3}; largest output difference {worst:.2e}",
        m1 * 1e3,
        m1 * 1e3 / b as f64,
        mb * 1e3,
        mb * 1e3 / b as f64,
        mb / m1
    );
    Ok(())
}
