//! Network speed under tract: one call of S1, of the S2 encoder and of the S2 decoder (one
//! target angle, Δθ = 4°) on `tnvs::infer::fixed_inputs()` (the closed-form inputs of
//! `models/train/export.py`), for each model variant — `int8w` (the shipped default, run from
//! the bytes embedded in the library, `Networks::embedded()`: the same files as
//! `models/int8w/`), `f32` and `int8` (from `models/f32/`, `models/int8/`; a variant whose
//! folder is absent is skipped with a note) — at 1 and 2 threads for tract's matrix products
//! (`tnvs::infer::Options { threads }`). Loading (parse, optimise, plan) is outside the timing.
//! `research/examples/infer_speed.rs` prints the same calls as a table with load times.
//!
//!
//! `clip_networks`: the tract time of one 19-frame clip's networks (issue "Networks that
//! predict the layers": no more than today's), embedded int8w, one thread as the clip runs
//! them: `--bounces 2` (S1, the S2 encoder, the decoder at the 18 angles other than the
//! photo's) against `--bounces layers` (the layered S1 on the photo and its mirror,
//! `Networks::s1_layers_mirror_mean`), same run.
//!
//! `cargo bench --bench infer` (quick check: `cargo bench --bench infer -- --warm-up-time 1 --measurement-time 3`;
//! the clip's networks only: `cargo bench --bench infer -- clip_networks`)

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use std::path::Path;
use std::time::Duration;
use tnvs::infer::{fixed_inputs, Networks, Options, FILES};

/// Δθ of the decoder call (any angle costs the same).
const DTHETA: f32 = 4.0;

fn load(variant: &str, options: &Options) -> Option<Networks> {
    if variant == "int8w" {
        return Some(Networks::embedded_with(options).expect("the embedded networks load"));
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join(variant);
    if !FILES.iter().all(|f| dir.join(f).exists()) {
        println!(
            "note: {} holds no {}: variant {variant} skipped",
            dir.display(),
            FILES.join(", ")
        );
        return None;
    }
    Some(Networks::from_dir_with(&dir, options).unwrap_or_else(|e| panic!("{variant}: {e:#}")))
}

fn networks(c: &mut Criterion) {
    let input = fixed_inputs();
    for variant in ["int8w", "f32", "int8"] {
        let mut g = c.benchmark_group(format!("infer_{variant}"));
        // Calls of 10–100 ms: few samples, one call each.
        g.sample_size(20)
            .sampling_mode(SamplingMode::Flat)
            .warm_up_time(Duration::from_secs(2))
            .measurement_time(Duration::from_secs(6));
        for threads in [1, 2] {
            let Some(nets) = load(
                variant,
                &Options {
                    threads,
                    ..Options::default()
                },
            ) else {
                break;
            };
            g.bench_function(format!("s1/threads={threads}"), |b| {
                b.iter(|| nets.s1(&input.image, &input.mask).unwrap())
            });
            g.bench_function(format!("s2_encode/threads={threads}"), |b| {
                b.iter(|| nets.s2_encode(&input.normals, &input.mask).unwrap())
            });
            let features = nets.s2_encode(&input.normals, &input.mask).unwrap();
            g.bench_function(format!("s2_decode/threads={threads}"), |b| {
                b.iter(|| nets.s2_decode(&features, DTHETA).unwrap())
            });
        }
        g.finish();
    }
}

fn clip_networks(c: &mut Criterion) {
    let input = fixed_inputs();
    let nets = Networks::embedded().expect("the embedded networks load");
    let mut g = c.benchmark_group("clip_networks");
    g.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(2))
        .measurement_time(Duration::from_secs(10));
    g.bench_function("bounces_2/s1+encoder+18_decoder", |b| {
        b.iter(|| {
            let n = nets.s1(&input.image, &input.mask).unwrap();
            let f = nets.s2_encode(&n, &input.mask).unwrap();
            for k in (-9..=9).filter(|&k| k != 0) {
                nets.s2_decode(&f, k as f32).unwrap();
            }
        })
    });
    g.bench_function("bounces_layers/s1l_mirror_mean", |b| {
        b.iter(|| {
            nets.s1_layers_mirror_mean(&input.image, &input.mask, &input.rays)
                .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, networks, clip_networks);
criterion_main!(benches);
