//! What the embedded networks hold in memory, in this process's resident set (`VmRSS` of
//! `/proc/self/status`, Linux): after loading the two-bounce graphs, after planning the layered
//! S1, after its mirrored run on `fixed_inputs()` (what `--bounces layers` runs once per clip),
//! and after `Networks::release_layers` (the plan let go and freed pages returned, as the
//! layered clip does before it traces; `benches/README.md`, "The layered clip's memory").
//!
//!     cargo run --release -p tnvs-research --example network_memory

use anyhow::{Context, Result};
use tnvs::infer::{fixed_inputs, Networks};

/// Resident set size, MB.
fn rss_mb() -> Result<f64> {
    let status = std::fs::read_to_string("/proc/self/status")
        .context("/proc/self/status: this example needs Linux")?;
    let kb = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .context("/proc/self/status has no VmRSS line")?;
    Ok(kb
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse::<f64>()
        .context("VmRSS: expected kB")?
        / 1024.0)
}

fn main() -> Result<()> {
    let input = fixed_inputs();
    let mut last = rss_mb()?;
    let mut report = |what: &str| -> Result<()> {
        let now = rss_mb()?;
        println!("{what:<44} {now:6.1} MB ({:+.1})", now - last);
        last = now;
        Ok(())
    };
    report("start")?;
    let nets = Networks::embedded()?;
    report("two-bounce networks loaded")?;
    nets.prepare_layers();
    report("layered S1 planned")?;
    nets.s1_layers_mirror_mean(&input.image, &input.mask, &input.rays)?;
    report("layered S1 run, photo and mirror")?;
    nets.release_layers();
    report("Networks::release_layers")?;
    drop(nets);
    tnvs::memory::return_freed();
    report("every network dropped, freed pages returned")?;
    Ok(())
}
