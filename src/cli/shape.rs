//! `rhinomorph shape --landmarks FILE.csv [--curves SLIDERS.csv]
//! [--groups GROUPS.csv] [--formula 'shape ~ a * b'] [--aligned]
//! [--compat geomorph] --out DIR`: GPA (with sliding semilandmarks), PCA and
//! (with a formula) the type I Procrustes ANOVA table, written as the
//! output-contract tables under `DIR/tables/`, figures under `DIR/figures/`,
//! the aligned coordinates as `DIR/aligned.tps`, and `DIR/run.json`.

use super::GlobalArgs;
use crate::report::plot::save_svg_png;
use crate::shape::analysis::{AnalysisParams, analyse};
use crate::shape::data::{self, Sliders};
use crate::shape::{GpaParams, SlideCriterion, export, formula};
use anyhow::Context;
use clap::{Args, ValueEnum};
use std::path::PathBuf;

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
    #[arg(long, value_name = "FILE.csv")]
    pub landmarks: PathBuf,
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
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Runs `shape`.
pub fn run(global: &GlobalArgs, args: ShapeArgs) -> anyhow::Result<()> {
    let mut record = crate::runlog::RunRecord::new("shape");
    let data = data::read_landmarks(&args.landmarks)?;
    record.add_input(&args.landmarks)?;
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
        sliders.validate(data.p(), data.k()).with_context(|| {
            format!(
                "{} (landmarks: {})",
                which.display(),
                args.landmarks.display()
            )
        })?;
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
    let mut params = AnalysisParams {
        gpa: match args.compat {
            CompatArg::Converged => GpaParams::default(),
            CompatArg::Geomorph => GpaParams::geomorph(),
        },
        aligned: args.aligned,
        permutations: args.permutations,
        seed: args.seed,
        ..AnalysisParams::default()
    };
    params.gpa.slide = match args.slide {
        SlideArg::BendingEnergy => SlideCriterion::BendingEnergy,
        SlideArg::ProcrustesDistance => SlideCriterion::ProcrustesDistance,
    };
    record.params = serde_json::to_value(&params)?;
    let analysis = record
        .time("shape", || {
            analyse(&data, &sliders, groups.as_ref(), formula.as_ref(), &params)
        })
        .with_context(|| match &args.groups {
            Some(g) => format!("{} with {}", args.landmarks.display(), g.display()),
            None => args.landmarks.display().to_string(),
        })?;

    let tables = args.out.join("tables");
    let figures = args.out.join("figures");
    for d in [&tables, &figures] {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    for t in analysis.tables() {
        t.write(&tables)?;
    }
    let tps = args.out.join("aligned.tps");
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
        save_svg_png(&figures.join("tps_grid"), &analysis.tps_grid())?;
        Ok(())
    })?;
    record.write(&args.out.join("run.json"))?;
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
            args.out.display()
        );
    }
    Ok(())
}
