//! `rhinomorph export STUDY.toml [--subject ID]`: the CFD-ready surface of
//! the study's average (or of one subject) as glTF, STL and an OpenFOAM case
//! (see `pipeline::export`).

use super::GlobalArgs;
use crate::mesh::Units;
use crate::pipeline::export::{self, ExportOptions};
use crate::study::Study;
use anyhow::Context;
use clap::Args;
use std::path::{Path, PathBuf};

/// Arguments of `export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The study file (analyses/NAME.toml).
    pub study: PathBuf,
    /// Export this subject's stack instead of the average (prepared first
    /// when the study has not been run).
    #[arg(long, value_name = "ID")]
    pub subject: Option<String>,
    /// Output folder (default `reports/<study name>`); meshes go to OUT/meshes/.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Folder of the OpenFOAM case (default OUT/meshes/NAME_openfoam).
    #[arg(long, value_name = "DIR")]
    pub openfoam: Option<PathBuf>,
    /// Units of the STL files: mm (default) or m. glTF is always metres.
    #[arg(long, default_value = "mm")]
    pub units: Units,
    /// Write a surface that fails the CFD checks (with a warning) instead of refusing it.
    #[arg(long)]
    pub allow_defects: bool,
    /// Background cell size of the OpenFOAM case, mm (refined once at the
    /// surface; 1.5 mm meshes the demo average in ~1 min to 66 k cells).
    #[arg(long, default_value_t = 1.5, value_name = "MM")]
    pub cell_mm: f64,
    /// Decimate the surface to at most N triangles (quadric edge collapse;
    /// overrides the study's `[surface] target_triangles`).
    #[arg(long, value_name = "N")]
    pub target_triangles: Option<usize>,
    /// Remove handles thinner than X mm (true size) before meshing: thin air
    /// bridges cut, thin tissue pillars filled (overrides the study's
    /// `[surface] remove_handles_mm`); the genus before and after is reported.
    #[arg(long, value_name = "X")]
    pub remove_handles_mm: Option<f64>,
    /// Print the surface report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Reads a stack written by `write_stack` with its true AMS–choana distance.
pub fn read_true_size_stack(path: &Path) -> anyhow::Result<(crate::slice::SliceStack, f64)> {
    let kv = crate::io::nrrd::read(path, &Default::default())?.key_values;
    let ams = kv
        .get("rhinomorph_ams_choana_mm")
        .with_context(|| {
            format!(
                "{}: no `rhinomorph_ams_choana_mm` key (not a stack written by rhinomorph)",
                path.display()
            )
        })?
        .trim()
        .parse::<f64>()
        .with_context(|| {
            format!(
                "{}: `rhinomorph_ams_choana_mm` is not a number",
                path.display()
            )
        })?;
    anyhow::ensure!(
        ams.is_finite() && ams > 0.0,
        "{}: rhinomorph_ams_choana_mm = {ams} must be a positive length",
        path.display()
    );
    Ok((crate::pipeline::prepare::read_stack(path)?, ams))
}

/// Runs `export`.
pub fn run(global: &GlobalArgs, args: ExportArgs) -> anyhow::Result<()> {
    let study = Study::from_file(&args.study)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("reports").join(&study.name));
    let stacks = out.join("stacks");
    let (name, stack_path, source_file) = match &args.subject {
        None => {
            let p = stacks.join("average.nrrd");
            anyhow::ensure!(
                p.exists(),
                "{} does not exist: run `rhinomorph average {}` first (or give --subject ID)",
                p.display(),
                args.study.display()
            );
            ("average".to_string(), p, None)
        }
        Some(id) => {
            let subject = study
                .subjects
                .iter()
                .find(|s| &s.id == id)
                .with_context(|| {
                    format!(
                        "{}: no subject `{id}` (subjects: {})",
                        args.study.display(),
                        study
                            .subjects
                            .iter()
                            .map(|s| s.id.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                })?;
            let file = subject
                .files
                .first()
                .with_context(|| format!("subject {id} has no file"))?
                .clone();
            let cache = stacks.join("subjects");
            let p = cache.join(format!("{id}.nrrd"));
            if !p.exists() {
                let a = super::average::from_study(&study, &out, global)?;
                crate::pipeline::prepare::prepare(
                    id,
                    &file,
                    a.input,
                    &a.slice,
                    &a.skeleton,
                    &cache,
                    &a.limits,
                    None,
                )?;
            }
            (id.clone(), p, Some(file))
        }
    };
    let (stack, ams) = read_true_size_stack(&stack_path)?;
    let opts = ExportOptions {
        name,
        stl_units: args.units,
        allow_defects: args.allow_defects,
        openfoam: args.openfoam.clone(),
        openfoam_cell_mm: args.cell_mm,
        provenance: serde_json::json!({
            "study": study.name,
            "study_file": args.study.display().to_string(),
            "stack": stack_path.display().to_string(),
            "input": source_file.map(|f| f.display().to_string()),
        }),
    };
    let mut params = study.params.surface.clone();
    if let Some(n) = args.target_triangles {
        params.target_triangles = Some(n);
    }
    if let Some(x) = args.remove_handles_mm {
        params.remove_handles_mm = Some(x);
    }
    let o = export::export(&stack, ams, &params, &out, &opts)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&o.surface.report)?);
    }
    if !global.quiet {
        eprintln!("{}", export::summary(&o));
        eprintln!(
            "wrote {} and {}",
            out.join("meshes").display(),
            o.openfoam.display()
        );
    }
    Ok(())
}
