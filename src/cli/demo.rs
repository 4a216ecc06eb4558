//! `rhinomorph demo`: the whole study on the built-in synthetic cohort.
//!
//! Generates the default cohort (analyses/demo.toml, embedded) into a
//! temporary folder and runs the stages built so far into `reports/demo/`:
//! `run.json`, `tables/subjects.csv`, and the deformable-template average
//! (stacks, tables, figures; see `pipeline::average`), and the CFD surface
//! of the average (`meshes/`, see `pipeline::export`). Later stages extend
//! this command.

use super::GlobalArgs;
use crate::phantom::{GroupSpec, PhantomParams, cohort};
use anyhow::Context;
use clap::Args;
use serde::Deserialize;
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
}

#[derive(Debug, Deserialize)]
struct Generator {
    kind: String,
    groups: String,
    #[serde(default)]
    params: PhantomParams,
}

/// Runs `demo`: writes what the stages built so far can produce.
pub fn run(global: &GlobalArgs, args: DemoArgs) -> anyhow::Result<()> {
    let study: DemoStudy = toml::from_str(DEMO_STUDY).context("embedded analyses/demo.toml")?;
    anyhow::ensure!(
        study.generator.kind == "phantom",
        "embedded demo study: generator kind `{}` (expected `phantom`)",
        study.generator.kind
    );
    let mut record = crate::runlog::RunRecord::new("demo");
    record.seed = Some(study.seed);
    let groups = GroupSpec::parse_list(&study.generator.groups)?;
    let specs = cohort::plan(None, &groups, &study.generator.params)?;
    let tmp = tempfile::tempdir().context("creating a temporary folder for the cohort")?;
    let pb = super::phantom::progress(global, specs.len() as u64, "demo: phantom");
    let written = record.time("phantom", || {
        cohort::generate_and_write(tmp.path(), &specs, study.seed, &|| pb.inc(1))
    })?;
    pb.finish_and_clear();
    record.params = serde_json::json!({
        "study": study.name,
        "stages": ["phantom", "prep", "align", "slice", "skeleton", "template", "register", "average", "csa", "shape", "surface", "export"],
        "phantom": study.generator.params,
        "groups": groups,
        "template": study.template,
        "register": study.register,
        "average": study.average,
    });
    let avg = crate::pipeline::average::AverageStudy {
        subjects: written
            .iter()
            .map(|w| (w.spec.id.clone(), w.seg_path.clone()))
            .collect(),
        input: crate::pipeline::prepare::Input::Labels(Default::default()),
        slice: Default::default(),
        skeleton: Default::default(),
        template: study.template.clone(),
        register: study.register.clone(),
        average: study.average.clone(),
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
    };
    let outcome = record.time("average", || crate::pipeline::average::run(&avg))?;
    super::average::record(&mut record, &outcome);
    let csa_study = crate::pipeline::csa::CsaStudy {
        subjects: outcome
            .prepared
            .iter()
            .map(|p| crate::pipeline::csa::CsaSubject {
                id: p.id.clone(),
                stack_path: p.stack_path.clone(),
                truth_path: p.truth_path.clone(),
            })
            .collect(),
        average: Some((&outcome.average, outcome.mean_ams_choana_mm)),
        skeleton: Default::default(),
        csa: Default::default(),
        out: args.out.clone(),
    };
    let csa = record.time("csa", || crate::pipeline::csa::run(&csa_study))?;
    // The CFD surface of the average (meshes/).
    let exported = record.time("export", || {
        crate::pipeline::export::export(
            &outcome.average,
            outcome.mean_ams_choana_mm,
            // Every second pixel in-plane: 0.43 M instead of 1.1 M triangles.
            // At field_step 1 pymeshlab's self-intersection test flags 44
            // faces of the phantom's flat septum (336 already on the
            // unsmoothed surface) that our own test does not (unresolved).
            &crate::surface::SurfaceParams {
                field_step: 2,
                ..Default::default()
            },
            &args.out,
            &crate::pipeline::export::ExportOptions {
                provenance: serde_json::json!({ "study": study.name, "stack": "stacks/average.nrrd" }),
                ..Default::default()
            },
        )
    })?;
    let tables = args.out.join("tables");
    subjects_table(&written).write(&tables)?;
    // Shape statistics of the registered control points (reads subjects.csv).
    let shape = record.time("shape", || {
        crate::pipeline::shape::run(
            &args.out,
            None,
            &crate::pipeline::shape::ShapeStudyParams::default(),
        )
    })?;
    record.timings.extend(shape.timings.iter().cloned());
    record.write(&args.out.join("run.json"))?;
    crate::report::index::write_index(&args.out)?;
    if let Some(dir) = &args.snapshot {
        crate::report::snapshot::write_snapshot(&args.out, dir, &Default::default())?;
    }
    if !global.quiet {
        eprintln!(
            "demo: {} phantom subjects in {} groups",
            written.len(),
            groups.len(),
        );
        eprintln!("{}", super::average::summary(&outcome, avg.register.lambda));
        eprintln!("{}", super::csa::summary(&csa));
        eprintln!("{}", crate::pipeline::shape::summary(&shape));
        eprintln!("{}", crate::pipeline::export::summary(&exported));
        eprintln!("wrote {}", args.out.display());
    }
    Ok(())
}

/// `subjects.csv` of the output contract: subject, status, reason,
/// ams_choana_mm, scale_factor, then the group and covariates.
fn subjects_table(written: &[cohort::Written]) -> crate::report::table::Table {
    let n = written.len();
    let t = crate::report::table::Table::new("subjects")
        .with(
            "subject",
            written
                .iter()
                .map(|w| w.spec.id.clone())
                .collect::<Vec<_>>(),
        )
        .with("status", vec!["ok"; n])
        .with("reason", vec![None::<String>; n])
        .with(
            "ams_choana_mm",
            written
                .iter()
                .map(|w| w.truth.ams_choana_mm)
                .collect::<Vec<_>>(),
        )
        .with(
            "scale_factor",
            written
                .iter()
                .map(|w| 60.0 / w.truth.ams_choana_mm)
                .collect::<Vec<_>>(),
        );
    cohort::with_covariates(t, written, false)
}
