//! The `tnvs` command: parse the arguments, validate them into a configuration, run, and
//! print any error with its chain of causes (`{:#}`). Exit codes: 0 success, 1 failure,
//! 2 usage errors (from clap).

use clap::Parser;
use std::process::ExitCode;
use tnvs::cli::{Cli, Command, ShadeConfig};

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Shade(args) => ShadeConfig::try_from(args).and_then(|cfg| {
            let s = tnvs::shade::run(&cfg)?;
            if !cfg.quiet {
                eprintln!(
                    "tnvs shade: wrote {} ({}×{}, {} TIR pixel(s), environment mip level {})",
                    cfg.output.display(),
                    s.width,
                    s.height,
                    s.tir_pixels,
                    s.env_level
                );
            }
            Ok(())
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tnvs: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
