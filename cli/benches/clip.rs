//! The whole filter in-process: one `tnvs_cli::clip::run` of the main job — the 19-frame −9…9°
//! clip of `tests/fixtures/bottle.png` with `tests/fixtures/bottle_mask.png` at 480×360, in
//! the embedded default environment, written by the built-in GIF encoder into a temporary
//! folder (decode, S1, S2 encoder, 18 S2 decoder calls, 19 renders, encode, atomic rename) —
//! with the job parsed from the same arguments as the command line
//! (`tnvs IN --mask M --size 480x360 -o OUT.gif -q`: rendering on all cores, one inference
//! thread). Networks: the embedded default (int8w), then the `f32` and `int8` variants from
//! `models/` (`--models DIR`; skipped with a note when a folder is absent); loading is outside
//! the timing; and `--bounces all` on the embedded networks (the appearance network instead of
//! S1 and S2, issue "beyond two bounces"). Ten samples each (30 s each): the run takes about
//! three minutes.
//! `benches/clip_speed.py` measures the binary (wall time, first frame, peak RSS) instead.
//!
//! `cargo bench --bench clip`

use clap::Parser;
use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use std::path::{Path, PathBuf};
use std::time::Duration;
use tnvs::infer::{Networks, Options, FILES};
use tnvs_cli::clip::ClipJob;

fn job(out: &Path, extra: &[&str]) -> ClipJob {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let photo = root.join("tests/fixtures/bottle.png");
    let mask = root.join("tests/fixtures/bottle_mask.png");
    let args = [
        "tnvs".into(),
        photo.into_os_string(),
        "--mask".into(),
        mask.into_os_string(),
        "--size".into(),
        "480x360".into(),
        "-o".into(),
        out.as_os_str().to_owned(),
        "-q".into(),
    ];
    let args = args.into_iter().chain(extra.iter().map(|a| a.into()));
    let cli = tnvs_cli::flags::Cli::try_parse_from(args).expect("the clip arguments parse");
    let job = ClipJob::try_from(&cli.clip).expect("a valid clip job");
    assert_eq!(job.frames.len(), 19);
    job
}

fn variant(name: &str) -> Option<Networks> {
    let options = Options {
        threads: 1,
        ..Options::default()
    }; // the command line's default --infer-threads
    if name == "embedded" {
        return Some(Networks::embedded_with(&options).expect("the embedded networks load"));
    }
    let dir: PathBuf = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .join("models")
        .join(name);
    if !FILES.iter().all(|f| dir.join(f).exists()) {
        println!(
            "note: {} holds no {}: variant {name} skipped",
            dir.display(),
            FILES.join(", ")
        );
        return None;
    }
    Some(Networks::from_dir_with(&dir, &options).unwrap_or_else(|e| panic!("{name}: {e:#}")))
}

fn clip(c: &mut Criterion) {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let out = tmp.path().join("bottle.gif");
    let job = job(&out, &[]);
    let mut g = c.benchmark_group("clip_bottle_480x360_19_frames_gif");
    g.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(2))
        .measurement_time(Duration::from_secs(30));
    for name in ["embedded", "f32", "int8"] {
        let Some(nets) = variant(name) else { continue };
        g.bench_function(name, |b| {
            b.iter(|| {
                let summary = tnvs_cli::clip::run(&job, &nets, &|_| {}).expect("the clip runs");
                assert_eq!(summary.frames, 19);
            })
        });
    }
    let all = self::job(&out, &["--bounces", "all"]);
    let nets = variant("embedded").expect("the embedded networks");
    g.bench_function("embedded, --bounces all", |b| {
        b.iter(|| {
            let summary = tnvs_cli::clip::run(&all, &nets, &|_| {}).expect("the clip runs");
            assert_eq!(summary.frames, 19);
        })
    });
    g.finish();
    assert!(out.exists(), "the clip was written");
}

criterion_group!(benches, clip);
criterion_main!(benches);
