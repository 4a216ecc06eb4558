//! `rhinomorph mask` and `rhinomorph landmarks`: one subject's airway mask and landmarks.

use super::GlobalArgs;
use crate::align::landmarks;
use crate::io;
use crate::prep::AirwayMask;
use crate::prep::mask::{self, LabelSpec, MaskParams};
use crate::volume::{AnyVolume, Volume};
use anyhow::Context;
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};

/// Kind of input scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InputKind {
    /// A label map (NasalSeg: 3 right cavity, 4 left cavity, 5 nasopharynx).
    Labels,
    /// A CT in Hounsfield units.
    Ct,
}

/// Input options shared by `mask` and `landmarks`.
#[derive(Debug, Args, Clone)]
pub struct InputArgs {
    /// The scan: a label map or a CT (.nrrd, .nhdr, .nii, .nii.gz).
    pub input: PathBuf,
    /// What the input holds.
    #[arg(long, value_enum, default_value = "labels")]
    pub kind: InputKind,
    /// Label values of the right cavity, left cavity and nasopharynx.
    #[arg(long, default_value = "3,4,5", value_name = "R,L,NP")]
    pub labels: String,
    /// Air threshold in HU (CT input).
    #[arg(long, default_value_t = -400.0, allow_negative_numbers = true)]
    pub threshold: f64,
}

impl InputArgs {
    fn params(&self) -> anyhow::Result<MaskParams> {
        let v: Vec<i32> = self
            .labels
            .split(',')
            .map(|s| s.trim().parse::<i32>())
            .collect::<Result<_, _>>()
            .ok()
            .filter(|v: &Vec<i32>| v.len() == 3)
            .with_context(|| {
                format!(
                    "--labels `{}`: expected three integers R,L,NP such as 3,4,5",
                    self.labels
                )
            })?;
        let p = MaskParams {
            labels: LabelSpec {
                right: v[0],
                left: v[1],
                nasopharynx: v[2],
            },
            hu_threshold: self.threshold,
            ..Default::default()
        };
        p.validate()?;
        Ok(p)
    }

    fn mask(&self, global: &GlobalArgs) -> anyhow::Result<AirwayMask> {
        let params = self.params()?;
        let vol = io::read_volume(&self.input, &global.limits())?;
        let ctx = |p: &Path| format!("{}", p.display());
        match self.kind {
            InputKind::Labels => {
                let labels = vol.to_labels().with_context(|| {
                    format!(
                        "{}: a label map must hold integers, found {}",
                        ctx(&self.input),
                        vol.scalar_type().nrrd_name()
                    )
                })?;
                Ok(mask::from_labels(&labels, &params).with_context(|| ctx(&self.input))?)
            }
            InputKind::Ct => {
                let f = vol.to_f64();
                let ct = Volume {
                    data: f.data.mapv(|v| v as f32),
                    geometry: f.geometry,
                };
                let (m, r) = mask::from_ct(&ct, &params).with_context(|| ctx(&self.input))?;
                tracing::info!(
                    "{}: {} air voxels, {} removed as outside air, {} kept",
                    ctx(&self.input),
                    r.air_voxels,
                    r.removed_voxels,
                    r.kept_voxels
                );
                Ok(m)
            }
        }
    }
}

/// Arguments of `mask`.
#[derive(Debug, Args)]
pub struct MaskArgs {
    /// Input.
    #[command(flatten)]
    pub input: InputArgs,
    /// Output mask on the input's grid (1 = airway), .nrrd or .nii(.gz).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `mask`.
pub fn run_mask(global: &GlobalArgs, args: MaskArgs) -> anyhow::Result<()> {
    let m = args.input.mask(global)?;
    io::write_volume(&args.out, &AnyVolume::U8(m.binary()))?;
    tracing::info!(
        "wrote {} ({:.2} mL of airway)",
        args.out.display(),
        m.volume_mm3() / 1000.0
    );
    Ok(())
}

/// Arguments of `landmarks`.
#[derive(Debug, Args)]
pub struct LandmarksArgs {
    /// Input.
    #[command(flatten)]
    pub input: InputArgs,
    /// Print only `{"ams": …, "choana": …, "midsagittal": {"point": …, "normal": …}}` (LPS mm).
    #[arg(long)]
    pub json: bool,
}

/// Runs `landmarks`.
pub fn run_landmarks(global: &GlobalArgs, args: LandmarksArgs) -> anyhow::Result<()> {
    if args.input.kind == InputKind::Ct {
        anyhow::bail!(
            "{}: automatic landmarks from CT are not implemented yet; use the label map of the case",
            args.input.input.display()
        );
    }
    let m = args.input.mask(global)?;
    let lm =
        landmarks::from_label_mask(&m).with_context(|| args.input.input.display().to_string())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&lm)?);
    } else {
        println!("AMS     {:?} mm (LPS)", lm.ams);
        println!("choana  {:?} mm (LPS)", lm.choana);
        println!("AMS–choana {:.2} mm", lm.ams_choana_mm());
        println!(
            "mid-sagittal plane through {:?}, normal {:?}",
            lm.midsagittal.point, lm.midsagittal.normal
        );
    }
    Ok(())
}

/// Arguments of `slice`.
#[derive(Debug, Args)]
pub struct SliceArgs {
    /// Input.
    #[command(flatten)]
    pub input: InputArgs,
    /// Output stack (3-D NRRD, normalised frame: axis 0 = x, 1 = slice y, 2 = z).
    #[arg(long)]
    pub out: PathBuf,
    /// Distance between slices, mm of the normalised frame.
    #[arg(long, default_value_t = 1.0)]
    pub spacing: f64,
    /// Pixel size, mm of the normalised frame.
    #[arg(long, default_value_t = 0.25)]
    pub pixel: f64,
    /// Also write a contact sheet of every 5th slice (PNG + SVG beside STACK).
    #[arg(long)]
    pub contact_sheet: bool,
}

/// Runs `slice`.
pub fn run_slice(global: &GlobalArgs, args: SliceArgs) -> anyhow::Result<()> {
    if args.input.kind == InputKind::Ct {
        anyhow::bail!(
            "{}: slicing a CT needs its landmarks, which are found from label maps only so far",
            args.input.input.display()
        );
    }
    let m = args.input.mask(global)?;
    let lm =
        landmarks::from_label_mask(&m).with_context(|| args.input.input.display().to_string())?;
    let a = crate::align::Alignment::from_landmarks(
        &lm,
        crate::align::transform::NORMALISED_AMS_CHOANA_MM,
    )?;
    let params = crate::slice::SliceParams {
        spacing_mm: args.spacing,
        pixel_mm: args.pixel,
        ..Default::default()
    };
    let stack = crate::slice::slice(&m, &a, &params)?;
    let mut kv = std::collections::BTreeMap::new();
    kv.insert(
        "rhinomorph_frame".to_string(),
        "normalised (AMS origin, +y AMS to choana, 60 mm)".to_string(),
    );
    kv.insert(
        "rhinomorph_scale_factor".to_string(),
        format!("{}", a.scale_factor),
    );
    kv.insert(
        "rhinomorph_ams_choana_mm".to_string(),
        format!("{}", a.ams_choana_mm),
    );
    io::nrrd::write(
        &args.out,
        &crate::volume::Raster::Volume(AnyVolume::U8(stack.to_volume())),
        &io::nrrd::WriteOptions {
            key_values: kv,
            ..Default::default()
        },
    )?;
    tracing::info!(
        "wrote {} ({} slices, y {:.0}…{:.0} mm)",
        args.out.display(),
        stack.len(),
        stack.y_mm(0),
        stack.y_mm(stack.len().saturating_sub(1))
    );
    if args.contact_sheet {
        let stem = args.out.with_extension("");
        let stem = stem.with_file_name(format!(
            "{}_sheet",
            stem.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .trim_end_matches(".nrrd")
        ));
        let sheet = crate::report::stack_sheet::StackSheet {
            stack: &stack,
            step: 5,
            title: format!("{}: coronal cross-sections", args.input.input.display()),
            columns: 8,
        };
        let [svg, png] = crate::report::plot::save_svg_png(&stem, &sheet)?;
        tracing::info!("wrote {} and {}", svg.display(), png.display());
    }
    Ok(())
}
