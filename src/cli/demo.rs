//! `rhinomorph demo`: the whole study on the built-in synthetic cohort.
//!
//! Generates the default cohort (analyses/demo.toml, embedded) into a
//! temporary folder, then runs it through the same pipeline as
//! `rhinomorph run` (`pipeline::run`: prepare → average → csa → export →
//! shape, cached under `OUT/cache`) into `reports/demo/`. The phantoms'
//! ground-truth passage labels replace the skeleton's for feature matching
//! and CSA checks; the group and the generator's features are the
//! covariates of `tables/subjects.csv`.

use super::GlobalArgs;
use crate::phantom::{GroupSpec, PhantomParams, cohort};
use crate::study::{Covariate, InputKind, StageParams, Study, Subject};
use anyhow::Context;
use clap::Args;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The embedded demo study file.
pub const DEMO_STUDY: &str = include_str!("../../analyses/demo.toml");

/// Arguments of `demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder of the report.
    #[arg(long, default_value = "reports/demo")]
    pub out: PathBuf,
    /// Also write a small committable snapshot of the report (CSV tables,
    /// one file per figure, index.html) to this folder.
    #[arg(long, value_name = "DIR")]
    pub snapshot: Option<PathBuf>,
}

/// The parts of the demo study file the demo needs until the study-file
/// parser (src/study.rs) takes over.
#[derive(Debug, Deserialize)]
struct DemoStudy {
    name: String,
    seed: u64,
    generator: Generator,
    #[serde(default)]
    template: crate::template::TemplateParams,
    #[serde(default)]
    register: crate::register::RegisterParams,
    #[serde(default)]
    average: crate::average::AverageParams,
    #[serde(default)]
    surface: crate::surface::SurfaceParams,
}

#[derive(Debug, Deserialize)]
struct Generator {
    kind: String,
    groups: String,
    #[serde(default)]
    params: PhantomParams,
}

/// Runs `demo`: the phantom cohort, then the run pipeline.
pub fn run(global: &GlobalArgs, args: DemoArgs) -> anyhow::Result<()> {
    let demo: DemoStudy = toml::from_str(DEMO_STUDY).context("embedded analyses/demo.toml")?;
    anyhow::ensure!(
        demo.generator.kind == "phantom",
        "embedded demo study: generator kind `{}` (expected `phantom`)",
        demo.generator.kind
    );
    let groups = GroupSpec::parse_list(&demo.generator.groups)?;
    let specs = cohort::plan(None, &groups, &demo.generator.params)?;
    let tmp = tempfile::tempdir().context("creating a temporary folder for the cohort")?;
    let pb = super::phantom::progress(global, specs.len() as u64, "demo: phantom");
    let t = std::time::Instant::now();
    let written = cohort::generate_and_write(tmp.path(), &specs, demo.seed, &|| pb.inc(1))?;
    pb.finish_and_clear();
    let phantom_seconds = t.elapsed().as_secs_f64();
    let study = study_of(&demo, &written);
    let opts = crate::pipeline::run::RunOptions {
        out: args.out.clone(),
        limits: global.limits(),
        truth_passages: written
            .iter()
            .map(|w| {
                (
                    w.spec.id.clone(),
                    w.seg_path
                        .with_file_name(format!("{}_passages.nrrd", w.spec.id)),
                )
            })
            .collect(),
        command: "demo".into(),
        fix_sides: false,
        extra_params: serde_json::json!({
            "generator": "phantom",
            "phantom": demo.generator.params,
            "groups": groups,
        }),
    };
    if !global.quiet {
        eprintln!(
            "demo: {} phantom subjects in {} groups ({phantom_seconds:.1} s)",
            written.len(),
            groups.len(),
        );
    }
    let quiet = global.quiet;
    let outcome = crate::pipeline::run::run(&study, &opts, &|line| {
        if !quiet {
            eprintln!("{line}");
        }
    })?;
    if let Some(dir) = &args.snapshot {
        crate::report::snapshot::write_snapshot(&args.out, dir, &Default::default())?;
    }
    if !quiet {
        eprintln!("wrote {}", args.out.display());
    }
    super::run::no_failed_stage(&outcome.record, &args.out)
}

/// The demo's study: one subject per phantom, its group and generator
/// features as covariates, the demo file's parameters.
fn study_of(demo: &DemoStudy, written: &[cohort::Written]) -> Study {
    let subjects = written
        .iter()
        .map(|w| {
            let f = &w.truth.features;
            let n = Covariate::Number;
            let covariates: BTreeMap<String, Covariate> = [
                ("group", Covariate::Text(w.spec.group.clone())),
                ("septal_deviation_mm", n(f.septal_deviation_mm)),
                ("nasal_cycle_asymmetry", n(f.nasal_cycle_asymmetry)),
                ("passage_width_scale", n(f.passage_width_scale)),
                ("conchae", n(f.conchae as f64)),
                ("congestion", Covariate::Text(f.congestion.kind.clone())),
                ("rotation_deg", n(w.truth.pose.angle_deg)),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
            Subject {
                id: w.spec.id.clone(),
                files: vec![w.seg_path.clone()],
                landmarks: None,
                covariates,
            }
        })
        .collect();
    Study {
        name: demo.name.clone(),
        seed: demo.seed,
        source: None,
        input: InputKind::Labels {
            labels: Default::default(),
        },
        subjects,
        params: StageParams {
            template: demo.template.clone(),
            register: demo.register.clone(),
            average: demo.average.clone(),
            surface: demo.surface.clone(),
            ..Default::default()
        },
    }
}
