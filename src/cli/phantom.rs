//! `rhinomorph phantom`: write a synthetic cohort with ground truth.

use super::GlobalArgs;
use crate::phantom::{GroupSpec, PhantomParams, cohort};
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `phantom`.
#[derive(Debug, Args)]
#[command(after_long_help = GROUPS_HELP)]
pub struct PhantomArgs {
    /// Number of subjects (optional with --groups; must then equal the sum of the group sizes).
    #[arg(long, value_name = "N")]
    pub n: Option<usize>,
    /// Seed of every random draw (same seed → byte-identical files).
    #[arg(long, default_value_t = 1, value_name = "S")]
    pub seed: u64,
    /// Output folder: <id>_seg.nrrd, <id>_passages.nrrd, <id>_truth.json, groups.csv.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Groups with known mean differences, e.g. "A:10,B:10:septal_deviation_mm=+3"
    /// (see the syntax below; `rhinomorph phantom --help`).
    #[arg(long, value_name = "SPEC")]
    pub groups: Option<String>,
    /// A TOML file of cohort parameters (the fields of PhantomParams; missing fields keep their defaults).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Also write a CT-like HU volume per subject, <id>_ct.nrrd (air −1000
    /// in the airway and in front of the face, joined through the nostrils;
    /// soft tissue 40; bone-like walls and anterior nasal spine 700), on the
    /// subject's grid extended 30 mm anteriorly.
    #[arg(long)]
    pub ct: bool,
}

const GROUPS_HELP: &str = "\
GROUP SPEC (--groups)
  Groups are separated by ',', each is NAME:N[:KEY=VALUE]...
    NAME   letters, digits, '_' or '-' (the `group` column of groups.csv)
    N      number of subjects in the group
    KEY    ams_choana_mm | septal_deviation_mm | nasal_cycle_asymmetry |
           passage_width_scale (the mean of that per-subject distribution)
           | p_four_conchae | p_congestion (probabilities)
    VALUE  signed (+3, -0.1, +0): shifts the cohort default;
           unsigned (3): replaces it.
  A zero shift (or no KEY at all) makes a null cohort: the groups differ by chance only.
  Examples:
    A:10,B:10:septal_deviation_mm=+3      group B's septum 3 mm further to the patient's left
    ctrl:12,congested:12:p_congestion=1   every subject of `congested` has a congested passage
    A:10,B:10:passage_width_scale=+0      null cohort

OUTPUT (LPS mm, 0.6 x 0.6 x 1.5 mm voxels by default)
  <id>_seg.nrrd        labels 3 right cavity, 4 left cavity, 5 nasopharynx (NasalSeg convention)
  <id>_passages.nrrd   10*side + passage: side 1 right, 2 left, 3 common; passage 1 inferior,
                       2 middle, 3 superior, 4 common (34 = nasopharynx)
  <id>_truth.json      AMS, choana, mid-sagittal plane, pose, features
  <id>_ct.nrrd         (with --ct) CT-like HU volume, grid extended 30 mm anteriorly
  groups.csv           subject, group and the drawn covariates";

/// Runs `phantom`.
pub fn run(global: &GlobalArgs, args: PhantomArgs) -> anyhow::Result<()> {
    let base: PhantomParams = match &args.params {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("reading phantom parameters {}", p.display()))?;
            toml::from_str(&text)
                .with_context(|| format!("{}: invalid phantom parameters", p.display()))?
        }
        None => PhantomParams::default(),
    };
    let groups = match &args.groups {
        Some(s) => GroupSpec::parse_list(s)?,
        None => Vec::new(),
    };
    let specs = cohort::plan(args.n, &groups, &base)?;
    let pb = progress(global, specs.len() as u64, "phantom");
    let t = std::time::Instant::now();
    let written = cohort::generate_and_write(&args.out, &specs, args.seed, &|| pb.inc(1))?;
    pb.finish_and_clear();
    if args.ct {
        use rayon::prelude::*;
        specs
            .par_iter()
            .map(|spec| {
                let s = cohort::generate_one(spec, args.seed);
                let (ct, _) = crate::phantom::ct::ct_volume(&s.model, spec.params.spacing_mm);
                let v = crate::volume::Volume {
                    data: ct.data.mapv(|h| h.round() as i16),
                    geometry: ct.geometry,
                };
                crate::io::write_volume(
                    args.out.join(format!("{}_ct.nrrd", spec.id)),
                    &crate::volume::AnyVolume::I16(v),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
    }
    if !global.quiet {
        eprintln!(
            "phantom: {} subjects (seed {}) written to {} in {:.1} s",
            written.len(),
            args.seed,
            args.out.display(),
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// A progress bar on stderr (hidden with --quiet).
pub fn progress(global: &GlobalArgs, n: u64, what: &str) -> indicatif::ProgressBar {
    if global.quiet {
        return indicatif::ProgressBar::hidden();
    }
    let style = indicatif::ProgressStyle::with_template(
        "{prefix} [{bar:30}] {pos}/{len} subjects, {elapsed} (eta {eta})",
    )
    .expect("valid template")
    .progress_chars("=> ");
    indicatif::ProgressBar::new(n)
        .with_style(style)
        .with_prefix(what.to_string())
}
