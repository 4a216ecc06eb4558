//! `rhinomorph csa STUDY.toml`: cross-sectional area, wetted perimeter and
//! hydraulic diameter per passage of every subject and of the average
//! geometry, the population band and the figures (paper Figs. 18–19).
//!
//! It reads the stacks a previous `average` run left in the output folder
//! (`stacks/subjects/<id>.nrrd`, `stacks/average.nrrd`); when they are
//! missing, or with `--rerun`, it runs the average stage first.

use super::GlobalArgs;
use crate::pipeline::csa::{self, CsaOutcome, CsaStudy, CsaSubject};
use crate::pipeline::prepare::read_stack_scaled;
use crate::skeleton::Side;
use crate::study::Study;
use clap::Args;
use std::path::{Path, PathBuf};

/// Arguments of `csa`.
#[derive(Debug, Args)]
pub struct CsaArgs {
    /// The study file (analyses/NAME.toml).
    pub study: PathBuf,
    /// Output folder (default `reports/<study name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run the average stage again even when its stacks exist.
    #[arg(long)]
    pub rerun: bool,
}

/// One line for the terminal: subjects measured and the band check per side.
pub fn summary(o: &CsaOutcome) -> String {
    let band: Vec<String> = o
        .band
        .iter()
        .filter(|b| b.part == crate::csa::Part::Total && b.side != Side::Common)
        .map(|b| format!("{} {}/{} positions", b.side.name(), b.inside, b.positions))
        .collect();
    let truth = o
        .truth
        .iter()
        .filter(|t| t.passage != crate::skeleton::Passage::Common)
        .filter_map(|t| t.relative_error())
        .fold(0.0f64, |m, e| m.max(e.abs()));
    let mut s = format!(
        "csa: {} subjects measured ({} failed); average's total CSA within p10–p90: {}",
        o.measured,
        o.failed.len(),
        band.join(", ")
    );
    if !o.truth.is_empty() {
        s.push_str(&format!(
            "; per-passage CSA vs ground truth (slices split in both): worst {:.1} %",
            100.0 * truth
        ));
    }
    s
}

/// The subjects of `out/stacks/subjects/` for the study's ids, when all are there.
fn cached_subjects(study: &Study, out: &Path) -> Option<Vec<CsaSubject>> {
    let dir = out.join("stacks").join("subjects");
    let v: Vec<CsaSubject> = study
        .subjects
        .iter()
        .map(|s| CsaSubject {
            id: s.id.clone(),
            stack_path: dir.join(format!("{}.nrrd", s.id)),
            truth_path: None,
        })
        .filter(|s| s.stack_path.is_file())
        .collect();
    (!v.is_empty() && out.join("stacks").join("average.nrrd").is_file()).then_some(v)
}

/// Runs `csa`.
pub fn run(global: &GlobalArgs, args: CsaArgs) -> anyhow::Result<()> {
    let study = Study::from_file(&args.study)?;
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from("reports").join(&study.name));
    let mut rec = crate::runlog::RunRecord::new("csa");
    rec.seed = Some(study.seed);
    rec.params = serde_json::to_value(&study.params).unwrap_or_default();
    let subjects = match cached_subjects(&study, &out).filter(|_| !args.rerun) {
        Some(s) => s,
        None => {
            let a = super::average::from_study(&study, &out, global)?;
            let o = rec.time("average", || crate::pipeline::average::run(&a))?;
            super::average::record(&mut rec, &o);
            if !global.quiet {
                eprintln!("{}", super::average::summary(&o, a.register.lambda));
            }
            o.prepared
                .iter()
                .map(|p| CsaSubject {
                    id: p.id.clone(),
                    stack_path: p.stack_path.clone(),
                    truth_path: p.truth_path.clone(),
                })
                .collect()
        }
    };
    let (average, mean_ams_choana) = read_stack_scaled(&out.join("stacks").join("average.nrrd"))?;
    let c = CsaStudy {
        subjects,
        average: Some((&average, mean_ams_choana)),
        skeleton: study.params.skeleton,
        csa: study.params.csa.clone(),
        out: out.clone(),
    };
    let o = rec.time("csa", || csa::run(&c))?;
    for (id, why) in &o.failed {
        tracing::warn!("csa: subject {id} not measured: {why}");
    }
    rec.write(&out.join("run.json"))?;
    if !global.quiet {
        eprintln!("{}", summary(&o));
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
