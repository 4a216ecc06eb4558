//! `rhinomorph average STUDY.toml`: the deformable-template average of a
//! study (template, TPS-RPM registrations, median mask, overlap vs λ).

use super::GlobalArgs;
use crate::pipeline::average::{self, AverageOutcome, AverageStudy};
use crate::pipeline::prepare::Input;
use crate::prep::mask::LabelSpec;
use crate::study::{InputKind, Study};
use anyhow::Context;
use clap::Args;
use std::path::{Path, PathBuf};

/// Arguments of `average`.
#[derive(Debug, Args)]
pub struct AverageArgs {
    /// The study file (analyses/NAME.toml).
    pub study: PathBuf,
    /// Output folder (default `reports/<study name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The average's inputs from a study.
pub fn from_study(study: &Study, out: &Path, global: &GlobalArgs) -> anyhow::Result<AverageStudy> {
    let input = match &study.input {
        InputKind::Labels { labels } => Input::Labels(LabelSpec {
            right: labels.right,
            left: labels.left,
            nasopharynx: labels.nasopharynx,
            sinuses: labels.sinuses,
        }),
        InputKind::Ct { atlas: Some(_), .. } => anyhow::bail!(
            "{}: `[input] atlas` is applied by `rhinomorph run`, not by `average`",
            study
                .source
                .as_deref()
                .map_or("the study".into(), |p| p.display().to_string())
        ),
        InputKind::Ct {
            hu_threshold,
            ams,
            drop_sinuses,
            atlas: None,
        } => Input::Ct {
            hu_threshold: *hu_threshold,
            ams: *ams,
            drop_sinuses: *drop_sinuses,
        },
        InputKind::Mesh => anyhow::bail!("the average does not read mesh inputs yet"),
    };
    let subjects = study
        .subjects
        .iter()
        .map(|s| {
            let f = s
                .files
                .first()
                .with_context(|| format!("subject {} has no file", s.id))?;
            Ok((s.id.clone(), f.clone()))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(AverageStudy {
        subjects,
        input,
        slice: study.params.slice.clone(),
        skeleton: study.params.skeleton,
        template: study.params.template.clone(),
        register: study.params.register.clone(),
        average: study.params.average.clone(),
        out: out.to_path_buf(),
        limits: global.limits(),
        truth_passages: Default::default(),
    })
}

/// Records the outcome in a run record and the `subjects` table.
pub fn record(rec: &mut crate::runlog::RunRecord, o: &AverageOutcome) {
    for p in &o.prepared {
        rec.subjects.push(crate::runlog::SubjectStatus {
            subject: p.id.clone(),
            status: "ok".into(),
            reason: String::new(),
        });
    }
    for f in &o.failed {
        rec.subjects.push(crate::runlog::SubjectStatus {
            subject: f.id.clone(),
            status: "failed".into(),
            reason: f.reason.clone(),
        });
    }
    rec.warnings.extend(o.warnings.iter().cloned());
}

/// One line per stage for the terminal.
pub fn summary(o: &AverageOutcome, lambda: f64) -> String {
    let regs: Vec<_> = o.main.regs.iter().flatten().flatten().collect();
    let conv = regs.iter().filter(|r| r.converged).count();
    let dist: Vec<f64> = regs
        .iter()
        .map(|r| r.mean_dist_mm)
        .filter(|v| v.is_finite())
        .collect();
    let mean = dist.iter().sum::<f64>() / dist.len().max(1) as f64;
    format!(
        "average: {} subjects ({} failed), template = symmetric {} {}, {} slices; \
         λ = {lambda}: {} registrations, {} converged, mean template→target distance {:.3} mm; {} warnings",
        o.prepared.len(),
        o.failed.len(),
        o.template_rule,
        o.template_subject,
        o.template.len(),
        regs.len(),
        conv,
        mean,
        o.warnings.len()
    )
}

/// Runs `average`.
pub fn run(global: &GlobalArgs, args: AverageArgs) -> anyhow::Result<()> {
    let study = Study::from_file(&args.study)?;
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from("reports").join(&study.name));
    let a = from_study(&study, &out, global)?;
    let mut rec = crate::runlog::RunRecord::new("average");
    rec.seed = Some(study.seed);
    rec.params = serde_json::to_value(&study.params).unwrap_or_default();
    for (_, f) in &a.subjects {
        rec.add_input(f)?;
    }
    let o = rec.time("average", || average::run(&a))?;
    record(&mut rec, &o);
    for w in &o.warnings {
        tracing::warn!("{w}");
    }
    rec.write(&out.join("run.json"))?;
    if !global.quiet {
        eprintln!("{}", summary(&o, a.register.lambda));
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
