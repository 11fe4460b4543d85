//! `tnvs batch JOBS.tsv`: many clips, the networks loaded once. One job per line,
//! tab-separated `input  mask  env  output  [options]` (`-` for "no mask: the photo's alpha" and
//! "the default environment"; options exactly as on the command line, e.g.
//! `--angles -3:3:1 --fps 8`); blank lines and `#` comments are skipped.
//!
//! Made for cron and for schedulers: a job whose output already exists is skipped (a rerun
//! after a crash does only what is left; outputs are written atomically, so an existing file
//! is a finished one), a failing job does not stop the others, every failure is listed at the
//! end and the exit status is non-zero if any failed. `--shard I/N` keeps the lines
//! I, I+N, I+2N, … (1-based, counting job lines only), so N machines (a Slurm array, a
//! Kubernetes indexed Job, GNU parallel over ssh) split one file without coordinating.

use crate::clip::{run as run_clip, ClipJob};
use crate::flags::{BatchArgs, Cli};
use anyhow::{bail, ensure, Context, Result};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use tnvs::encode::spec::OutputSpec;
use tnvs::infer::Networks;

/// One parsed line of a job file.
#[derive(Debug, Clone)]
pub struct JobLine {
    /// 1-based line number in the file.
    pub line: usize,
    pub job: ClipJob,
}

/// Parses `I/N` (1 ≤ I ≤ N).
pub fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let parsed = s.split_once('/').and_then(|(i, n)| {
        Some((
            i.trim().parse::<usize>().ok()?,
            n.trim().parse::<usize>().ok()?,
        ))
    });
    match parsed {
        Some((i, n)) if n >= 1 && (1..=n).contains(&i) => Ok((i, n)),
        _ => bail!("--shard: expected I/N with 1 ≤ I ≤ N, such as 2/8; got {s:?}"),
    }
}

/// Parses the text of a job file (`name` for messages). Every line is validated before any
/// job runs, so a typo on line 900 is found at once.
pub fn parse_jobs(text: &str, name: &str) -> Result<Vec<JobLine>> {
    let mut jobs = Vec::new();
    // A file saved with a UTF-8 byte-order mark (as some editors do) is the same job file.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    for (k, raw) in text.lines().enumerate() {
        let line = raw.trim_end_matches('\r');
        if line.trim().is_empty() || line.trim_start().starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split('\t').collect();
        ensure!(fields.len() >= 4, "{name}:{}: expected at least 4 tab-separated fields (input, mask, env, output), found {}", k + 1, fields.len());
        let mut argv: Vec<String> = vec!["tnvs".into(), fields[0].trim().into()];
        let (mask, env, out) = (fields[1].trim(), fields[2].trim(), fields[3].trim());
        if mask != "-" && !mask.is_empty() {
            argv.extend(["--mask".into(), mask.into()]);
        }
        if env != "-" && !env.is_empty() {
            argv.extend(["--env".into(), env.into()]);
        }
        argv.extend(["-o".into(), out.into()]);
        for (f, extra) in fields[4..].iter().enumerate() {
            let extra = extra.trim();
            // Options only: a stray word would be taken for a photo or a subcommand, and clap's
            // message about that would not name the field.
            ensure!(
                extra.is_empty() || extra.starts_with('-'),
                "{name}:{}: field {} is {extra:?}; expected options after the 4 fields (input, mask, env, output), such as --angles -3:3:1 --fps 8",
                k + 1,
                f + 5
            );
            argv.extend(extra.split_whitespace().map(String::from));
        }
        let cli = parse_line(&argv).map_err(|e| anyhow::anyhow!("{name}:{}: {e}", k + 1))?;
        ensure!(
            cli.command.is_none(),
            "{name}:{}: expected a clip job, not a subcommand",
            k + 1
        );
        let job = ClipJob::try_from(&cli.clip).with_context(|| format!("{name}:{}", k + 1))?;
        ensure!(
            !matches!(job.output, OutputSpec::Stdout(_)),
            "{name}:{}: a batch job cannot write to standard output",
            k + 1
        );
        ensure!(
            job.input != "-",
            "{name}:{}: a batch job cannot read standard input",
            k + 1
        );
        jobs.push(JobLine { line: k + 1, job });
    }
    check_distinct_outputs(&jobs, name)?;
    Ok(jobs)
}

/// Options of a clip that a batch does not take per job: it loads the networks once for all
/// its jobs (`tnvs batch --models`), and prints no per-job summary. Given on a job line they
/// would be ignored without a word (issue "Reliability, second round", item 5).
const NOT_PER_JOB: [(&str, &str); 3] = [
    ("models", "--models: the batch loads the networks once for all its jobs; give it to tnvs batch instead"),
    ("infer_threads", "--infer-threads: the batch loads the networks once for all its jobs, each on one thread"),
    ("json", "--json: a batch prints no per-job summary; each job's line says what it wrote"),
];

/// A job line's arguments parsed as the command line's, refusing the options of
/// [`NOT_PER_JOB`] (those given on the line, whatever their value).
fn parse_line(argv: &[String]) -> Result<Cli> {
    use clap::{CommandFactory, FromArgMatches};
    let matches = Cli::command()
        .try_get_matches_from(argv)
        .map_err(|e| anyhow::anyhow!("{}", clap_reason(&e)))?;
    for (id, why) in NOT_PER_JOB {
        if matches.value_source(id) == Some(clap::parser::ValueSource::CommandLine) {
            bail!("{why}; expected the line without it");
        }
    }
    Cli::from_arg_matches(&matches).map_err(|e| anyhow::anyhow!("{}", clap_reason(&e)))
}

/// Fails naming both lines when two jobs write one output: under `--jobs 2` they would
/// overwrite each other, and a rerun would skip the second as done (issue "Reliability, second
/// round", item 5). Outputs are compared by their folder's real path and their file name, so
/// `out/a.gif`, `./out/a.gif` and a link to `out` are the same.
fn check_distinct_outputs(jobs: &[JobLine], name: &str) -> Result<()> {
    let mut seen: std::collections::HashMap<std::path::PathBuf, usize> =
        std::collections::HashMap::new();
    for j in jobs {
        let key = output_key(&j.job.output);
        if let Some(first) = seen.insert(key, j.line) {
            bail!(
                "{name}:{}: writes {}, as line {first} does; expected one job per output (under --jobs they would overwrite each other)",
                j.line,
                j.job.output
            );
        }
    }
    Ok(())
}

/// A job output's identity for [`check_distinct_outputs`]: its folder's real path joined with
/// its file name (or pattern).
fn output_key(out: &OutputSpec) -> std::path::PathBuf {
    let target = std::path::PathBuf::from(out.target());
    let file = target
        .file_name()
        .map(std::path::PathBuf::from)
        .unwrap_or_default();
    let dir = target
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    std::fs::canonicalize(dir)
        .unwrap_or_else(|_| dir.to_path_buf())
        .join(file)
}

/// The whole of clap's message, on one line, without its "error:" prefix, usage and help hint
/// (they describe the command line, not a job file).
fn clap_reason(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
        .collect();
    let joined = lines.join(" ");
    joined
        .strip_prefix("error: ")
        .unwrap_or(&joined)
        .to_string()
}

/// Whether the job's output is already there (a sequence: its first frame).
fn done(job: &ClipJob) -> bool {
    match &job.output {
        OutputSpec::Gif(p) | OutputSpec::Mp4(p) | OutputSpec::Still { path: p, .. } => p.exists(),
        OutputSpec::Sequence { pattern, .. } => {
            tnvs::encode::pattern::Pattern::parse(pattern).is_ok_and(|p| p.path(0).exists())
        }
        OutputSpec::Stdout(_) => false,
    }
}

/// A validated batch: the flags checked, the job file read and every line of this shard
/// parsed into a [`ClipJob`], all before the networks are loaded.
pub struct BatchJob {
    /// The job file's name, for messages.
    pub name: String,
    pub jobs: Vec<JobLine>,
    /// Jobs run at once (1 to 64).
    pub workers: usize,
    pub quiet: bool,
}

impl BatchJob {
    pub fn load(a: &BatchArgs) -> Result<BatchJob> {
        ensure!(
            (1..=64).contains(&a.jobs),
            "--jobs: expected 1 to 64, got {}",
            a.jobs
        );
        let shard = a.shard.as_deref().map(parse_shard).transpose()?;
        let name = a.file.display().to_string();
        let text = std::fs::read_to_string(&a.file)
            .with_context(|| format!("{name}: cannot read the job file"))?;
        let mut jobs = parse_jobs(&text, &name)?;
        if let Some((i, n)) = shard {
            jobs = jobs
                .into_iter()
                .enumerate()
                .filter(|(k, _)| k % n == i - 1)
                .map(|(_, j)| j)
                .collect();
        }
        Ok(BatchJob {
            name,
            jobs,
            workers: a.jobs,
            quiet: a.quiet,
        })
    }
}

/// Runs the batch; `Err` lists every failed job.
pub fn run(batch: &BatchJob, nets: &Networks) -> Result<()> {
    let BatchJob {
        name,
        jobs,
        workers,
        quiet,
    } = batch;
    let (workers, quiet) = (*workers, *quiet);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let per_job_threads = (cores / workers).max(1);
    let next = AtomicUsize::new(0);
    let failures: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let (ran, skipped, finished) = (
        AtomicUsize::new(0),
        AtomicUsize::new(0),
        AtomicUsize::new(0),
    );
    std::thread::scope(|s| {
        for _ in 0..workers.min(jobs.len()).max(1) {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(j) = jobs.get(k) else { return };
                if done(&j.job) {
                    skipped.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                let mut job = j.job.clone();
                job.quiet = true;
                if job.threads == 0 {
                    job.threads = per_job_threads;
                }
                let result = run_clip(&job, nets, &|_| {});
                // Each job's line says how far the batch is: [jobs finished/jobs in the file].
                let at = format!(
                    "[{}/{}]",
                    finished.fetch_add(1, Ordering::Relaxed) + 1 + skipped.load(Ordering::Relaxed),
                    jobs.len()
                );
                match result {
                    Ok(sum) => {
                        ran.fetch_add(1, Ordering::Relaxed);
                        if !quiet {
                            crate::say!(
                                "tnvs batch: {at} {name}:{}: wrote {} ({} frames)",
                                j.line,
                                sum.output,
                                sum.frames
                            );
                        }
                    }
                    Err(e) => {
                        let msg = format!("{name}:{}: {}", j.line, tnvs::error::chain_text(&e));
                        if !quiet {
                            crate::say!("tnvs batch: {at} failed: {msg}");
                        }
                        failures.lock().unwrap_or_else(|p| p.into_inner()).push(msg);
                    }
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap_or_else(|p| p.into_inner());
    if !quiet {
        crate::say!(
            "tnvs batch: {} job(s): {} made, {} already there, {} failed",
            jobs.len(),
            ran.load(Ordering::Relaxed),
            skipped.load(Ordering::Relaxed),
            failures.len()
        );
    }
    if !failures.is_empty() {
        bail!(
            "{} of {} job(s) failed:\n  {}",
            failures.len(),
            jobs.len(),
            failures.join("\n  ")
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn job_lines_parse_and_bad_lines_name_their_line() {
        let dir = std::env::temp_dir();
        let out = dir.join("tnvs-batch-test.gif");
        let text = format!(
            "# photos\n\na.png\tm.png\t-\t{}\t--angles -3:3:1 --fps 8\n",
            out.display()
        );
        let jobs = parse_jobs(&text, "jobs.tsv").unwrap();
        assert_eq!(jobs.len(), 1);
        assert_eq!(jobs[0].line, 3);
        assert_eq!(jobs[0].job.frames.len(), 7);
        assert_eq!(jobs[0].job.fps, 8.0);
        let e = format!(
            "{:#}",
            parse_jobs("a.png\tm.png\n", "jobs.tsv").unwrap_err()
        );
        assert!(
            e.contains("jobs.tsv:1") && e.contains("4 tab-separated"),
            "{e}"
        );
        let e = format!(
            "{:#}",
            parse_jobs(
                &format!("a.png\t-\t-\t{}\t--angles 0:1:0\n", out.display()),
                "jobs.tsv"
            )
            .unwrap_err()
        );
        assert!(e.contains("jobs.tsv:1") && e.contains("STEP"), "{e}");
    }

    /// Issue "Reliability, second round", item 6: a byte-order mark is not part of the first
    /// input's name.
    #[test]
    fn a_job_file_with_a_byte_order_mark_reads_as_without() {
        let out = std::env::temp_dir().join("tnvs-batch-bom.gif");
        let text = format!("a.png\tm.png\t-\t{}\n", out.display());
        let plain = parse_jobs(&text, "jobs.tsv").unwrap();
        let marked = parse_jobs(&format!("\u{feff}{text}"), "jobs.tsv").unwrap();
        assert_eq!(marked[0].job.input, "a.png");
        assert_eq!(marked[0].job.input, plain[0].job.input);
    }

    /// Issue "Reliability, second round", item 5.
    #[test]
    fn options_a_batch_ignores_and_shared_outputs_are_refused_naming_the_lines() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("a.gif");
        for (opt, flag) in [
            ("--models /m", "--models"),
            ("--json", "--json"),
            ("--infer-threads 1", "--infer-threads"),
            ("--infer-threads=2", "--infer-threads"),
        ] {
            let e = format!(
                "{:#}",
                parse_jobs(
                    &format!("a.png\t-\t-\t{}\t{opt}\n", out.display()),
                    "jobs.tsv"
                )
                .unwrap_err()
            );
            assert!(e.contains("jobs.tsv:1") && e.contains(flag), "{opt}: {e}");
        }
        let same = dir.path().join(".").join("a.gif");
        let other = dir.path().join("b.gif");
        let text = format!(
            "a.png\t-\t-\t{}\nb.png\t-\t-\t{}\n# c\nc.png\t-\t-\t{}\n",
            out.display(),
            other.display(),
            same.display()
        );
        let e = format!("{:#}", parse_jobs(&text, "jobs.tsv").unwrap_err());
        assert!(e.contains("jobs.tsv:4") && e.contains("line 1"), "{e}");
        assert_eq!(
            parse_jobs(
                &text.replace(
                    &same.display().to_string(),
                    &dir.path().join("c.gif").display().to_string()
                ),
                "jobs.tsv"
            )
            .unwrap()
            .len(),
            3
        );
    }

    #[test]
    fn shards_are_checked() {
        assert_eq!(parse_shard("2/8").unwrap(), (2, 8));
        assert!(
            parse_shard("0/8").is_err() && parse_shard("9/8").is_err() && parse_shard("x").is_err()
        );
    }
}
