//! The maintainers' tasks: regenerating files the repository commits.
//!
//! ```text
//! cargo run --release -p xtask -- export-nnef ONNX_DIR NNEF_DIR   # e.g. models/int8w models/nnef
//! cargo run --release -p xtask -- bless [TEST ARGS...]
//! ```
//!
//! (`cargo xtask …` is the same, through the alias in `.cargo/config.toml`.)
//!
//! - `export-nnef` converts a folder of the networks' ONNX graphs (one variant of
//!   `models/train/export.py`, e.g. `models/int8w/`) to tract's NNEF form, the one the binary
//!   embeds (`models/nnef/`): each graph checked against the I/O contract as `--models DIR`
//!   checks it, decluttered, its int8 weights kept int8, written reproducibly
//!   (`src/infer/convert.rs`). Run it after every export; `tests/nnef.rs` fails while
//!   `models/nnef/` is not what this makes from `models/int8w/`.
//! - `bless` rewrites the rendering layer's golden set (`tests/golden/`): it runs
//!   `cargo test --release -p tnvs --test render` with `TNVS_BLESS=1` at the repository root
//!   (`tests/render.rs`), passing any further arguments to the test binary (a case filter).

use anyhow::{bail, ensure, Context, Result};
use std::path::{Path, PathBuf};
use std::process::Command;

const USAGE: &str = "usage: xtask export-nnef ONNX_DIR NNEF_DIR | xtask bless [TEST ARGS...]";

fn main() -> Result<()> {
    let mut args = std::env::args_os().skip(1);
    let task = args.next().context(USAGE)?;
    let rest: Vec<_> = args.collect();
    match task.to_str() {
        Some("export-nnef") => {
            ensure!(rest.len() == 2, "{USAGE}");
            export_nnef(Path::new(&rest[0]), Path::new(&rest[1]))
        }
        Some("bless") => bless(&rest),
        _ => bail!("unknown task {task:?}; {USAGE}"),
    }
}

/// Converts every graph of `tnvs::infer::GRAPH_FILES` found in `src` into `dst`.
fn export_nnef(src: &Path, dst: &Path) -> Result<()> {
    std::fs::create_dir_all(dst).with_context(|| format!("creating {}", dst.display()))?;
    let mut converted = 0;
    for (onnx, nnef) in tnvs::infer::GRAPH_FILES {
        let from = src.join(onnx);
        if !from.exists() {
            println!("{}: absent, skipped", from.display());
            continue;
        }
        let bytes = std::fs::read(&from).with_context(|| format!("reading {}", from.display()))?;
        let t0 = std::time::Instant::now();
        let archive = tnvs::infer::onnx_to_nnef(onnx, &bytes)
            .with_context(|| format!("converting {}", from.display()))?;
        // Written beside the target and renamed into place: an interrupted run leaves the old file.
        let to = dst.join(nnef);
        let tmp = dst.join(format!(".{nnef}.tmp"));
        std::fs::write(&tmp, &archive).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &to)
            .with_context(|| format!("renaming {} to {}", tmp.display(), to.display()))?;
        println!(
            "{} ({} bytes) -> {} ({} bytes, {:.2} s)",
            from.display(),
            bytes.len(),
            to.display(),
            archive.len(),
            t0.elapsed().as_secs_f64()
        );
        converted += 1;
    }
    ensure!(
        converted > 0,
        "{}: holds none of {:?}",
        src.display(),
        tnvs::infer::GRAPH_FILES.map(|g| g.0)
    );
    Ok(())
}

/// `TNVS_BLESS=1 cargo test --release -p tnvs --test render [-- ARGS]` at the repository root.
fn bless(test_args: &[std::ffi::OsString]) -> Result<()> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(&root).env("TNVS_BLESS", "1").args([
        "test",
        "--release",
        "-p",
        "tnvs",
        "--test",
        "render",
    ]);
    if !test_args.is_empty() {
        cmd.arg("--").args(test_args);
    }
    let status = cmd.status().context("running cargo test")?;
    ensure!(
        status.success(),
        "cargo test --test render (blessing): {status}"
    );
    println!("blessed tests/golden/ (review with `git diff --stat tests/golden`)");
    Ok(())
}
