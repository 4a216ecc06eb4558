//! `rhinomorph map STAGE --subject ID STUDY.toml` and `rhinomorph reduce
//! STAGE STUDY.toml`: the stages of `run` one at a time, for a workflow
//! engine (examples/snakemake/) that spreads a study over many processes
//! or machines. Both read and write the cache of `run` (`--out DIR`, the
//! cache is DIR/cache; see `pipeline::run`), so after every map and reduce
//! `rhinomorph run STUDY.toml --out DIR` computes nothing. `map
//! --list-subjects STUDY.toml` prints the subject ids, one per line.

use super::GlobalArgs;
use super::run::{StageArgs, options};
use crate::pipeline::run::{Stage, marker_path, subject_ids};
use crate::study::Study;
use clap::{Args, ValueEnum};
use std::path::PathBuf;

/// The per-subject stages.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum MapStage {
    /// Mask → landmarks → alignment → slice stack → labelled skeletons.
    Prepare,
}

/// The population stages.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ReduceStage {
    /// Template, registrations, median mask, overlap (needs every
    /// subject's prepare).
    Average,
    /// Cross-sectional areas (needs average).
    Csa,
    /// CFD surface of the average (needs average).
    Export,
    /// Shape statistics (needs csa).
    Shape,
    /// The output folder of `run` (tables, figures, meshes, stacks,
    /// run.json, index.html) from the cached stages (needs all).
    Report,
}

impl From<ReduceStage> for Stage {
    fn from(s: ReduceStage) -> Self {
        match s {
            ReduceStage::Average => Stage::Average,
            ReduceStage::Csa => Stage::Csa,
            ReduceStage::Export => Stage::Export,
            ReduceStage::Shape => Stage::Shape,
            ReduceStage::Report => Stage::Report,
        }
    }
}

/// Arguments of `map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// The per-subject stage.
    #[arg(value_enum, required_unless_present = "list_subjects")]
    pub stage: Option<MapStage>,
    /// The study file (analyses/NAME.toml).
    #[arg(required_unless_present = "list_subjects")]
    pub study: Option<PathBuf>,
    /// The subject's id (as in `tables/subjects.csv`).
    #[arg(long, value_name = "ID", required_unless_present = "list_subjects")]
    pub subject: Option<String>,
    /// Print the subject ids of STUDY, one per line, and do nothing else.
    #[arg(long, value_name = "STUDY", conflicts_with_all = ["stage", "study", "subject"])]
    pub list_subjects: Option<PathBuf>,
    /// Output, cache and threads.
    #[command(flatten)]
    pub common: StageArgs,
}

/// Arguments of `reduce`.
#[derive(Debug, Args)]
pub struct ReduceArgs {
    /// The population stage.
    #[arg(value_enum)]
    pub stage: ReduceStage,
    /// The study file (analyses/NAME.toml).
    pub study: PathBuf,
    /// Output, cache and threads.
    #[command(flatten)]
    pub common: StageArgs,
}

/// Runs `map`.
pub fn run_map(global: &GlobalArgs, args: MapArgs) -> anyhow::Result<()> {
    if let Some(f) = &args.list_subjects {
        for id in subject_ids(&Study::from_file(f)?) {
            println!("{id}");
        }
        return Ok(());
    }
    let (Some(MapStage::Prepare), Some(f), Some(id)) = (args.stage, &args.study, &args.subject)
    else {
        anyhow::bail!("give STAGE, --subject ID and STUDY.toml, or --list-subjects STUDY.toml");
    };
    let study = Study::from_file(f)?;
    let opts = options(
        &study,
        &args.common,
        global,
        format!("map prepare --subject {id}"),
    );
    let quiet = global.quiet;
    let o = super::run::in_pool(args.common.threads, || {
        crate::pipeline::run::map(&study, &opts, id, &|line| {
            if !quiet {
                eprintln!("{line}");
            }
        })
    })?;
    if !quiet {
        for s in &o.record.subjects {
            if s.status != "ok" {
                eprintln!("{}: {} ({})", s.subject, s.status, s.reason);
            }
        }
        let m = opts.out.join(marker_path(Stage::Prepare, Some(id)));
        eprintln!("wrote {}", m.display());
    }
    Ok(())
}

/// Runs `reduce`.
pub fn run_reduce(global: &GlobalArgs, args: ReduceArgs) -> anyhow::Result<()> {
    let study = Study::from_file(&args.study)?;
    let stage = Stage::from(args.stage);
    let opts = options(
        &study,
        &args.common,
        global,
        format!("reduce {}", stage.name()),
    );
    let quiet = global.quiet;
    super::run::in_pool(args.common.threads, || {
        crate::pipeline::run::reduce(&study, &opts, stage, &|line| {
            if !quiet {
                eprintln!("{line}");
            }
        })
    })?;
    if !quiet {
        eprintln!(
            "wrote {}",
            opts.out.join(marker_path(stage, None)).display()
        );
    }
    Ok(())
}
