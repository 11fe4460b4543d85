//! Converts a folder of the networks' ONNX graphs (one variant of `models/train/export.py`,
//! e.g. `models/int8w/`) to tract's NNEF form, the one the binary embeds (`models/nnef/`):
//! each graph checked against the I/O contract as `--models DIR` checks it, decluttered, its
//! int8 weights kept int8, written reproducibly (`src/infer/convert.rs`). Run it after every
//! export; `tests/models.rs` fails while `models/nnef/` is not what this makes from
//! `models/int8w/`.
//!
//!     cargo run --release --example export_nnef -- models/int8w models/nnef

use anyhow::{ensure, Context, Result};
use std::path::PathBuf;

fn main() -> Result<()> {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    ensure!(args.len() == 2, "usage: export_nnef ONNX_DIR NNEF_DIR");
    let (src, dst) = (&args[0], &args[1]);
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
