//! Peak memory of a clip against the size of its environment map (issue "Reliability": the
//! map is reduced while it is read, so memory follows the output, not the file). Writes a
//! half-float OpenEXR map (ZIP, a smooth sky with a sun) of each asked width × width/2 into
//! a temporary folder, runs `target/release/tnvs` on the README's fixture at 480×360 with
//! each map under `/usr/bin/time -f %M`, and prints the peak resident set of each run and
//! their ratio.
//!
//!     cargo build --release && cargo run --release -p tnvs-research --example env_memory -- 2048 16000

use anyhow::{ensure, Context, Result};
use std::process::Command;

fn write_map(path: &std::path::Path, w: usize) -> Result<()> {
    let h = w / 2;
    let mut planes = [vec![0f32; w * h], vec![0f32; w * h], vec![0f32; w * h]];
    for y in 0..h {
        let sky = 1.0 - y as f32 / h as f32;
        for x in 0..w {
            let k = y * w + x;
            let sun = if (x as f32 / w as f32 - 0.3).abs() < 0.004
                && (y as f32 / h as f32 - 0.3).abs() < 0.008
            {
                500.0
            } else {
                0.0
            };
            planes[0][k] = 0.2 + 0.6 * sky + sun;
            planes[1][k] = 0.3 + 0.6 * sky + sun;
            planes[2][k] = 0.5 + 0.5 * sky + sun + 0.05 * ((x / 64 + y / 64) % 2) as f32;
        }
    }
    tnvs::exrio::write_as(
        path,
        w,
        h,
        &[("R", &planes[0]), ("G", &planes[1]), ("B", &planes[2])],
        exr::prelude::Compression::ZIP16,
        true,
    )
}

fn main() -> Result<()> {
    let widths: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().context("expected map widths"))
        .collect::<Result<_>>()?;
    ensure!(!widths.is_empty(), "usage: env_memory WIDTH [WIDTH ...]");
    let dir = tempfile::tempdir()?;
    let mut peaks = Vec::new();
    for &w in &widths {
        let map = dir.path().join(format!("sky{w}.exr"));
        write_map(&map, w)?;
        let out = dir.path().join(format!("clip{w}.gif"));
        let o = Command::new("/usr/bin/time")
            .args(["-f", "%M %e"])
            .arg("target/release/tnvs")
            .args([
                "tests/fixtures/bottle.png",
                "--mask",
                "tests/fixtures/bottle_mask.png",
                "--env",
            ])
            .arg(&map)
            .args(["--size", "480x360", "--quiet", "-o"])
            .arg(&out)
            .output()
            .context("running /usr/bin/time target/release/tnvs")?;
        let err = String::from_utf8_lossy(&o.stderr);
        ensure!(
            o.status.success(),
            "tnvs with the {w}-wide map failed: {err}"
        );
        let last = err.lines().last().unwrap_or_default();
        let mut it = last.split_whitespace();
        let kb: f64 = it
            .next()
            .and_then(|v| v.parse().ok())
            .context("no peak RSS from /usr/bin/time")?;
        let secs: f64 = it.next().and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
        println!(
            "{w}×{}: peak RSS {:.1} MB, {secs:.2} s wall (map file {:.1} MB)",
            w / 2,
            kb / 1024.0,
            std::fs::metadata(&map)?.len() as f64 / 1e6
        );
        peaks.push(kb);
    }
    if peaks.len() > 1 {
        println!(
            "ratio of the last to the first: {:.2}",
            peaks[peaks.len() - 1] / peaks[0]
        );
    }
    Ok(())
}
