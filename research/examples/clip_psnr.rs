//! PSNR between clips, for `benches/speed_baseline.py` (issue "Speed": a faster clip must
//! keep its frames). Two modes, both on 8-bit sRGB (the tone map every 8-bit output uses):
//!
//!     clip_psnr frames A_DIR B_DIR   # PNG sequences frame by frame (NNN.png in both folders)
//!     clip_psnr gif CLIP.gif DIR     # each GIF frame against the PNG frame it was made from
//!
//! Prints one JSON object: the PSNR of all frames together (dB, peak 255) and per frame.

use anyhow::{bail, ensure, Context, Result};
use std::path::{Path, PathBuf};

/// One PNG frame: its path, 8-bit RGB pixels and size.
type PngFrame = (PathBuf, Vec<u8>, (u32, u32));

fn png_frames(dir: &Path) -> Result<Vec<PngFrame>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    paths.sort();
    ensure!(!paths.is_empty(), "{}: no PNG frames", dir.display());
    paths
        .into_iter()
        .map(|p| {
            let img = image::open(&p)
                .with_context(|| format!("{}", p.display()))?
                .to_rgb8();
            let size = img.dimensions();
            Ok((p, img.into_raw(), size))
        })
        .collect()
}

fn gif_frames(path: &Path) -> Result<Vec<Vec<u8>>> {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec =
        opts.read_info(std::fs::File::open(path).with_context(|| format!("{}", path.display()))?)?;
    let mut out = Vec::new();
    while let Some(f) = dec.read_next_frame()? {
        out.push(
            f.buffer
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect(),
        );
    }
    Ok(out)
}

/// Sum of squared differences and the number of values.
fn sse(a: &[u8], b: &[u8]) -> (f64, usize) {
    (
        a.iter()
            .zip(b)
            .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
            .sum(),
        a.len(),
    )
}

fn psnr(sse: f64, n: usize) -> f64 {
    if sse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0f64 * 255.0 / (sse / n as f64)).log10()
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let pairs: Vec<(Vec<u8>, Vec<u8>)> = match args.iter().map(String::as_str).collect::<Vec<_>>()[..]
    {
        ["frames", a, b] => {
            let (fa, fb) = (png_frames(Path::new(a))?, png_frames(Path::new(b))?);
            ensure!(
                fa.len() == fb.len(),
                "{a} has {} frames, {b} {}",
                fa.len(),
                fb.len()
            );
            fa.into_iter()
                .zip(fb)
                .map(|((pa, a, sa), (pb, b, sb))| {
                    ensure!(
                        sa == sb,
                        "{} is {sa:?}, {} {sb:?}",
                        pa.display(),
                        pb.display()
                    );
                    Ok((a, b))
                })
                .collect::<Result<_>>()?
        }
        ["gif", g, dir] => {
            let (gf, pf) = (gif_frames(Path::new(g))?, png_frames(Path::new(dir))?);
            ensure!(
                gf.len() == pf.len(),
                "{g} has {} frames, {dir} {}",
                gf.len(),
                pf.len()
            );
            gf.into_iter()
                .zip(pf)
                .map(|(g, (_, p, _))| (g, p))
                .collect()
        }
        _ => bail!("usage: clip_psnr frames A_DIR B_DIR | clip_psnr gif CLIP.gif DIR"),
    };
    let per: Vec<(f64, usize)> = pairs.iter().map(|(a, b)| sse(a, b)).collect();
    let (total, n) = per.iter().fold((0.0, 0), |(s, n), &(e, k)| (s + e, n + k));
    let show = |v: f64| {
        if v.is_finite() {
            serde_json::json!((v * 1000.0).round() / 1000.0)
        } else {
            serde_json::json!("inf")
        }
    };
    let frames: Vec<_> = per.iter().map(|&(e, k)| show(psnr(e, k))).collect();
    println!(
        "{}",
        serde_json::json!({ "psnr_db": show(psnr(total, n)), "frames": frames })
    );
    Ok(())
}
