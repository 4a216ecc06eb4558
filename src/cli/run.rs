//! `rhinomorph run STUDY.toml` (or `run --inputs 'GLOB' --kind labels|ct
//! --out DIR`): every stage of a study with a cache (see
//! `pipeline::run`), one summary line per stage on stderr.

use super::GlobalArgs;
use crate::pipeline::run::{RunOptions, run as run_study};
use crate::study::{QuickStudy, Study};
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The study file (analyses/NAME.toml); or give --inputs and --kind.
    #[arg(required_unless_present = "inputs", conflicts_with_all = ["inputs", "kind", "labels"])]
    pub study: Option<PathBuf>,
    /// Quick form: a glob of the subjects' files, e.g. 'data/*_seg.nrrd'.
    #[arg(long, requires = "kind", value_name = "GLOB")]
    pub inputs: Option<String>,
    /// Quick form: what the files hold (`labels` or `ct`).
    #[arg(long, value_name = "labels|ct")]
    pub kind: Option<String>,
    /// Quick form: label values of the right cavity, left cavity and nasopharynx.
    #[arg(long, value_name = "R,L,NP")]
    pub labels: Option<String>,
    /// Output folder, side fix and threads.
    #[command(flatten)]
    pub common: StageArgs,
}

/// Options `run`, `map` and `reduce` share (the maps and reduces of a study
/// take the values its `run` takes: `--fix-sides` is part of the prepare
/// stage's cache key).
#[derive(Debug, Args)]
pub struct StageArgs {
    /// Output folder (default `reports/<study name>`; the cache is DIR/cache).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Swap the right and left cavity labels of a subject whose right cavity
    /// lies on the patient's left (the warning gives the evidence).
    #[arg(long)]
    pub fix_sides: bool,
    /// Worker threads (default: one per core). Results do not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

/// Runs `run`.
pub fn run(global: &GlobalArgs, args: RunArgs) -> anyhow::Result<()> {
    let study = match (&args.study, &args.inputs) {
        (Some(f), _) => Study::from_file(f)?,
        (None, Some(g)) => Study::quick(&QuickStudy {
            inputs: g,
            kind: args.kind.as_deref().unwrap_or("labels"),
            labels: args.labels.as_deref(),
            groups: None,
            name: None,
            seed: 0,
        })?,
        (None, None) => anyhow::bail!("give a study file or --inputs GLOB --kind labels|ct"),
    };
    let opts = options(&study, &args.common, global, "run".into());
    let out = opts.out.clone();
    let quiet = global.quiet;
    let outcome = in_pool(args.common.threads, || {
        run_study(&study, &opts, &|line| {
            if !quiet {
                eprintln!("{line}");
            }
        })
    })?;
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    no_failed_stage(&outcome.record, &out)
}

/// An error naming every population stage of `record` that failed (csa,
/// export, shape: `run` reports them and goes on, so the output folder is
/// whole, but a script must not take the run for a success).
pub fn no_failed_stage(
    record: &crate::runlog::RunRecord,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    let failed: Vec<&str> = record
        .stages
        .iter()
        .filter(|s| s.failed > 0 && s.stage != "prepare")
        .map(|s| s.summary.as_str())
        .collect();
    anyhow::ensure!(
        failed.is_empty(),
        "{} stage(s) failed (the rest of {} was written): {}",
        failed.len(),
        out.display(),
        failed.join("; ")
    );
    Ok(())
}

/// Runs `go` on `threads` worker threads (default: rayon's, one per core).
pub fn in_pool<T: Send>(
    threads: Option<usize>,
    go: impl FnOnce() -> anyhow::Result<T> + Send,
) -> anyhow::Result<T> {
    match threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .context("starting the worker threads")?
            .install(go),
        None => go(),
    }
}

/// The options of a run, map or reduce of `study`, recorded as `command`.
pub fn options(
    study: &Study,
    common: &StageArgs,
    global: &GlobalArgs,
    command: String,
) -> RunOptions {
    RunOptions {
        out: common
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("reports").join(&study.name)),
        limits: global.limits(),
        truth_passages: Default::default(),
        command,
        fix_sides: common.fix_sides,
        extra_params: serde_json::Value::Null,
    }
}
