//! `rhinomorph shape --landmarks FILE.csv [--curves SLIDERS.csv]
//! [--groups GROUPS.csv] [--formula 'shape ~ a * b'] [--aligned]
//! [--compat geomorph] --out DIR`: GPA (with sliding semilandmarks), PCA,
//! allometry, (with a formula) the type I Procrustes ANOVA table and (with a
//! grouping) pairwise comparisons and disparity, written as the
//! output-contract tables under `DIR/tables/`, figures under `DIR/figures/`,
//! the aligned coordinates as `DIR/aligned.tps`, and `DIR/run.json`.
//!
//! `rhinomorph shape --study-out DIR [--groups GROUPS.csv] [--formula F]
//! [--missing drop-slice|drop-subject] [--no-fixed-landmarks]`: the shape
//! statistics of a study whose average is in DIR (`demo --out DIR`,
//! `average ... --out DIR`), on the nasal configurations
//! ([`crate::pipeline::shape`]); tables and figures go into DIR (or
//! `--out`), the run record to `shape_run.json`.

use super::GlobalArgs;
use crate::report::plot::save_svg_png;
use crate::shape::analysis::{AnalysisParams, analyse};
use crate::shape::data::{self, Sliders};
use crate::shape::{GpaParams, SlideCriterion, export, formula};
use anyhow::Context;
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};

/// GPA behaviour on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CompatArg {
    /// Fully converged GPA and sliding (the default).
    Converged,
    /// Reproduce geomorph::gpagen's defaults exactly (tol 1e-4, pass caps,
    /// no re-scaling after sliding).
    Geomorph,
}

/// Sliding criterion on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SlideArg {
    /// Minimise bending energy (geomorph's default).
    BendingEnergy,
    /// Minimise Procrustes distance.
    ProcrustesDistance,
}

/// Arguments of `shape`.
#[derive(Debug, Args)]
pub struct ShapeArgs {
    /// Landmarks in long CSV: specimen, specimen_name, landmark, x, y[, z].
    #[arg(
        long,
        value_name = "FILE.csv",
        required_unless_present = "study_out",
        conflicts_with = "study_out"
    )]
    pub landmarks: Option<PathBuf>,
    /// A study output folder holding the average's tables: analyse its nasal
    /// configurations (registered control points) instead of a landmark file.
    #[arg(long, value_name = "DIR")]
    pub study_out: Option<PathBuf>,
    /// With --study-out: a slice some subject has no registration for drops
    /// the slice (default) or the subject.
    #[arg(long, value_enum, default_value_t = MissingArg::DropSlice)]
    pub missing: MissingArg,
    /// With --study-out: leave AMS and the choana out of the configuration.
    #[arg(long)]
    pub no_fixed_landmarks: bool,
    /// Sliding semilandmarks on curves: before, slide, after (1-based).
    #[arg(long, value_name = "SLIDERS.csv")]
    pub curves: Option<PathBuf>,
    /// Sliding semilandmarks on surfaces (3-D): one column `landmark`.
    #[arg(long, value_name = "SURFACES.csv")]
    pub surfaces: Option<PathBuf>,
    /// Per-specimen variables keyed by `specimen` (groups for figures, formula terms).
    #[arg(long, value_name = "GROUPS.csv")]
    pub groups: Option<PathBuf>,
    /// Model formula for the Procrustes ANOVA, e.g. 'shape ~ species * site'.
    #[arg(long, value_name = "FORMULA")]
    pub formula: Option<String>,
    /// The coordinates are already Procrustes-aligned: skip the GPA.
    #[arg(long)]
    pub aligned: bool,
    /// GPA behaviour.
    #[arg(long, value_enum, default_value_t = CompatArg::Converged)]
    pub compat: CompatArg,
    /// Sliding criterion for semilandmarks.
    #[arg(long, value_enum, default_value_t = SlideArg::BendingEnergy)]
    pub slide: SlideArg,
    /// RRPP permutations for the ANOVA's Z and P (geomorph `iter`; 0 = none).
    #[arg(long, default_value_t = 999, value_name = "N")]
    pub permutations: usize,
    /// Seed of the permutations (same seed, same P and Z).
    #[arg(long, default_value_t = 1, value_name = "S")]
    pub seed: u64,
    /// Output folder (default with --study-out: that folder).
    #[arg(long, value_name = "DIR", required_unless_present = "study_out")]
    pub out: Option<PathBuf>,
}

/// Missing-slice policy on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MissingArg {
    /// Drop the slice from every subject.
    DropSlice,
    /// Drop the subject.
    DropSubject,
}

fn gpa_params(args: &ShapeArgs) -> GpaParams {
    let mut g = match args.compat {
        CompatArg::Converged => GpaParams::default(),
        CompatArg::Geomorph => GpaParams::geomorph(),
    };
    g.slide = match args.slide {
        SlideArg::BendingEnergy => SlideCriterion::BendingEnergy,
        SlideArg::ProcrustesDistance => SlideCriterion::ProcrustesDistance,
    };
    g
}

/// `shape --study-out DIR`.
fn run_study(global: &GlobalArgs, args: &ShapeArgs, study: &Path) -> anyhow::Result<()> {
    use crate::pipeline::shape::{ShapeStudyParams, run_to, summary};
    use crate::shape::nasal::{MissingSlices, NasalParams};
    let mut record = crate::runlog::RunRecord::new("shape");
    let groups = match &args.groups {
        Some(g) => {
            record.add_input(g)?;
            Some(data::read_groups(g)?)
        }
        None => None,
    };
    let params = ShapeStudyParams {
        nasal: NasalParams {
            fixed_landmarks: !args.no_fixed_landmarks,
            missing: match args.missing {
                MissingArg::DropSlice => MissingSlices::DropSlice,
                MissingArg::DropSubject => MissingSlices::DropSubject,
            },
            ..NasalParams::default()
        },
        analysis: AnalysisParams {
            gpa: gpa_params(args),
            permutations: args.permutations,
            seed: args.seed,
            ..AnalysisParams::default()
        },
        formula: args.formula.clone(),
        ..ShapeStudyParams::default()
    };
    record.params = serde_json::to_value(&params)?;
    record.seed = Some(args.seed);
    let out = args.out.clone().unwrap_or_else(|| study.to_path_buf());
    let outcome = run_to(study, &out, groups.as_ref(), &params)?;
    record.timings.extend(outcome.timings.iter().cloned());
    for (s, r) in &outcome.dataset.dropped_subjects {
        record.subjects.push(crate::runlog::SubjectStatus {
            subject: s.clone(),
            status: "excluded".into(),
            reason: r.clone(),
        });
    }
    record.write(&out.join("shape_run.json"))?;
    if !global.quiet {
        eprintln!("{}", summary(&outcome));
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// Runs `shape`.
pub fn run(global: &GlobalArgs, args: ShapeArgs) -> anyhow::Result<()> {
    if let Some(study) = args.study_out.clone() {
        return run_study(global, &args, &study);
    }
    let landmarks = args.landmarks.clone().expect("clap requires --landmarks");
    let out_dir = args.out.clone().expect("clap requires --out");
    let mut record = crate::runlog::RunRecord::new("shape");
    let data = data::read_landmarks(&landmarks)?;
    record.add_input(&landmarks)?;
    let mut sliders = Sliders::default();
    if let Some(c) = &args.curves {
        sliders.curves = data::read_curves(c)?;
        record.add_input(c)?;
    }
    if let Some(s) = &args.surfaces {
        sliders.surfaces = data::read_surfaces(s)?;
        record.add_input(s)?;
    }
    if !sliders.is_empty() {
        let which = args
            .curves
            .as_ref()
            .or(args.surfaces.as_ref())
            .expect("some sliders");
        sliders
            .validate(data.p(), data.k())
            .with_context(|| format!("{} (landmarks: {})", which.display(), landmarks.display()))?;
    }
    let groups = match &args.groups {
        Some(g) => {
            record.add_input(g)?;
            Some(data::read_groups(g)?)
        }
        None => None,
    };
    let formula = match &args.formula {
        Some(f) => Some(formula::parse(f)?),
        None => None,
    };
    if formula.is_some() && groups.is_none() {
        anyhow::bail!("--formula needs --groups GROUPS.csv holding the formula's variables");
    }
    let params = AnalysisParams {
        gpa: gpa_params(&args),
        aligned: args.aligned,
        permutations: args.permutations,
        seed: args.seed,
        ..AnalysisParams::default()
    };
    record.params = serde_json::to_value(&params)?;
    let analysis = record
        .time("shape", || {
            analyse(&data, &sliders, groups.as_ref(), formula.as_ref(), &params)
        })
        .with_context(|| match &args.groups {
            Some(g) => format!("{} with {}", landmarks.display(), g.display()),
            None => landmarks.display().to_string(),
        })?;

    let tables = out_dir.join("tables");
    let figures = out_dir.join("figures");
    for d in [&tables, &figures] {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    for t in analysis.tables() {
        t.write(&tables)?;
    }
    let tps = out_dir.join("aligned.tps");
    crate::io::atomic::write_bytes(
        &tps,
        export::to_tps(&analysis.gpa.coords, &analysis.subjects).as_bytes(),
    )?;
    record.time("figures", || -> anyhow::Result<()> {
        save_svg_png(&figures.join("pca_scatter"), &analysis.scatter())?;
        save_svg_png(&figures.join("scree"), &analysis.scree())?;
        save_svg_png(
            &figures.join("mean_shape_pc1"),
            &analysis.mean_shape_vectors(),
        )?;
        let grid = analysis.tps_grid();
        save_svg_png(
            &figures.join("tps_grid"),
            &grid.warped().map_err(anyhow::Error::msg)?,
        )?;
        Ok(())
    })?;
    record.write(&out_dir.join("run.json"))?;
    if !global.quiet {
        let g = &analysis.gpa;
        eprintln!(
            "shape: {} specimens × {} points ({}-D); GPA {} passes{}, Q = {:.3e}{}; {} PCs, PC1 {:.1} %, PC2 {:.1} %. Wrote {}",
            data.n(),
            data.p(),
            data.k(),
            g.iterations,
            if g.sliding_passes > 0 {
                format!(" ({} sliding)", g.sliding_passes)
            } else {
                String::new()
            },
            g.q,
            if g.converged || args.aligned {
                ""
            } else {
                " (pass cap reached)"
            },
            analysis.pca.components(),
            100.0 * analysis.pca.proportions.first().copied().unwrap_or(0.0),
            100.0 * analysis.pca.proportions.get(1).copied().unwrap_or(0.0),
            out_dir.display()
        );
    }
    Ok(())
}
