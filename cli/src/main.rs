//! The `tnvs` command: parse the arguments, validate them into a job, run, and print any
//! error with its chain of causes (`{:#}`). Exit codes: 0 success, 1 failure, 2 usage errors
//! (from clap), 130 interrupted; a reader that closes standard output early ends the run
//! quietly with 0 (`tnvs … -o - | head -c 100`).

use clap::Parser;
use std::process::ExitCode;
use tnvs_cli::flags::{Cli, Command, ShadeConfig};

/// The networks, from `models` or embedded, with `threads` for tract's matrix products (1 by
/// default: in a clip S2 runs beside the renderer, which takes the cores); S1 and S2 loaded at
/// once when `two_bounce` (the job runs them), else only if something asks for them. The
/// embedded S2 halves load beside the clip's start (`infer::Options::s2_in_background`); a
/// models folder's are loaded, and any error in them reported, before the clip starts.
fn networks(
    models: Option<&std::path::Path>,
    threads: usize,
    two_bounce: bool,
) -> anyhow::Result<tnvs::infer::Networks> {
    let options = tnvs::infer::Options {
        threads: threads.max(1),
        two_bounce,
        s2_in_background: models.is_none(),
    };
    match models {
        Some(dir) => tnvs::infer::Networks::from_dir_with(dir, &options),
        None => tnvs::infer::Networks::embedded_with(&options),
    }
}

fn clip(args: &tnvs_cli::flags::ClipArgs, stdout_closed: bool) -> anyhow::Result<()> {
    let job = tnvs_cli::clip::ClipJob::try_from(args)?;
    // A closed standard output (`>&-`) takes no clip: Rust would report every write to it as
    // done, and the run as "wrote standard output" (issue "Reliability, second round", item 5).
    anyhow::ensure!(
        !(stdout_closed && matches!(job.output, tnvs::encode::spec::OutputSpec::Stdout(_))),
        "-o -: standard output is closed, so nothing written there can be read; expected it open (a pipe or a file), or -o with a file name"
    );
    let t = std::time::Instant::now();
    // Only the paper's model runs S1 and S2 (the others' networks load when first asked for).
    let nets = networks(
        args.models.as_deref(),
        args.infer_threads,
        job.model.fixed() == Some(tnvs::pipeline::Bounces::Two),
    )?;
    let networks_s = t.elapsed().as_secs_f64();
    let summary = tnvs_cli::clip::Summary {
        networks_s,
        ..tnvs_cli::clip::run(
            &job,
            &nets,
            &tnvs_cli::progress::reporter(job.frames.len(), job.quiet),
        )?
    };
    if job.json {
        let text = serde_json::to_string_pretty(&summary.to_json())?;
        if matches!(job.output, tnvs::encode::spec::OutputSpec::Stdout(_)) {
            tnvs_cli::say!("{text}");
        } else {
            use std::io::Write as _;
            let mut out = std::io::stdout().lock();
            // A reader that went away ends the run quietly, as a clip on stdout does; a full
            // disk or a closed stdout is an error (the clip itself is already in place).
            if let Err(e) = writeln!(out, "{text}").and_then(|()| out.flush()) {
                if e.kind() == std::io::ErrorKind::BrokenPipe {
                    return Err(tnvs::Error::StdoutClosed.into());
                }
                anyhow::bail!("standard output: cannot write the --json summary ({e}); the clip itself was written to {}", summary.output);
            }
        }
    } else if !job.quiet {
        tnvs_cli::say!(
            "tnvs: wrote {} ({} frames, {}×{}, {:.2} s)",
            summary.output,
            summary.frames,
            summary.width,
            summary.height,
            summary.decode_s + summary.timings.total.as_secs_f64()
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let stdout_closed = tnvs::encode::output::stdout_was_closed();
    let cli = Cli::parse();
    if let Err(e) = tnvs::encode::interrupt::install() {
        tnvs_cli::say!("tnvs: warning: {e:#}");
    }
    let result = match &cli.command {
        None => clip(&cli.clip, stdout_closed),
        Some(Command::Shade(args)) => ShadeConfig::try_from(args.clone()).and_then(|cfg| {
            let s = tnvs_cli::shade::run(&cfg)?;
            if !cfg.quiet {
                let model = s.tir_pixels.map_or_else(
                    || "layers traced".to_string(),
                    |n| format!("{n} TIR pixel(s)"),
                );
                tnvs_cli::say!(
                    "tnvs shade: wrote {} ({}×{}, {model}, environment mip level {})",
                    cfg.output.display(),
                    s.width,
                    s.height,
                    s.env_level
                );
            }
            Ok(())
        }),
        Some(Command::Normals(args)) => {
            tnvs_cli::normals::NormalsJob::try_from(args).and_then(|job| {
                tnvs_cli::normals::write_normals(&job, &networks(args.models.as_deref(), 1, true)?)
            })
        }
        Some(Command::Mesh(args)) => tnvs_cli::mesh::MeshJob::try_from(args).and_then(|job| {
            let line = tnvs_cli::mesh::run(&job)?;
            if !job.quiet {
                tnvs_cli::say!("{line}");
            }
            Ok(())
        }),
        Some(Command::Batch(args)) => tnvs_cli::batch::BatchJob::load(args).and_then(|job| {
            tnvs_cli::batch::run(&job, &networks(args.models.as_deref(), 1, true)?)
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if tnvs::encode::is_stdout_closed(&e) => ExitCode::SUCCESS,
        Err(e) => {
            tnvs_cli::say!("tnvs: error: {}", tnvs::error::chain_text(&e));
            ExitCode::FAILURE
        }
    }
}
