//! `rhinomorph mask` and `rhinomorph landmarks`: one subject's airway mask and landmarks.

use super::GlobalArgs;
use super::landmark_file;
use crate::align::landmarks;
use crate::align::{Landmarks, Plane};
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
    /// A closed surface mesh of the airway (STL, OBJ, PLY, glTF), voxelised.
    Mesh,
}

/// Input options shared by `mask` and `landmarks`.
#[derive(Debug, Args, Clone)]
pub struct InputArgs {
    /// The scan: a label map or a CT (.nrrd, .nhdr, .nii, .nii.gz).
    pub input: PathBuf,
    /// What the input holds.
    #[arg(long, value_enum, default_value = "labels")]
    pub kind: InputKind,
    /// Label values of the right cavity, left cavity and nasopharynx, and
    /// optionally the right and left maxillary sinus (`3,4,5,1,2` for
    /// NasalSeg), used only as evidence for the side check.
    #[arg(long, default_value = "3,4,5", value_name = "R,L,NP[,RS,LS]")]
    pub labels: String,
    /// Swap the right and left cavity labels when the anatomy says they are
    /// swapped (the side check's warning says why); without it only warn.
    #[arg(long)]
    pub fix_sides: bool,
    /// Air threshold in HU (CT input).
    #[arg(long, default_value_t = -400.0, allow_negative_numbers = true)]
    pub threshold: f64,
    /// Drop the paranasal sinuses (air chambers behind a neck narrower than
    /// a 6 mm ball) from a CT's mask; by default they stay in.
    #[arg(long)]
    pub drop_sinuses: bool,
    /// With `--drop-sinuses`: reference label maps (labels 3, 4, 5) of
    /// other people; in front of the choana and above the AMS the CT's air
    /// where fewer than `--atlas-min-subjects` of them hold airway is
    /// dropped (`[input] atlas` of a study; `align::atlas`).
    #[arg(long, num_args = 1.., value_name = "LABELS", requires = "drop_sinuses")]
    pub atlas: Vec<PathBuf>,
    /// Fewest atlas references that must hold airway where a CT's air stays.
    #[arg(long, default_value_t = crate::align::atlas::ATLAS_MIN_SUBJECTS, value_name = "N", requires = "atlas")]
    pub atlas_min_subjects: u16,
    /// Where a CT's AMS comes from: `bone` (the front tip of the palate at
    /// the nasal floor) or `floor` (the label path's surrogate on the
    /// tracked cavities), as `[input] ams` of a study; with `floor` and
    /// `--drop-sinuses` these are the landmarks `analyses/nasalseg-ct.toml`
    /// aligns with.
    #[arg(long, value_enum, default_value = "bone")]
    pub ams: crate::align::ct::CtAms,
    /// Landmarks from this file (.mrk.json, .fcsv, .csv; names `AMS`,
    /// `choana`, optionally `midsagittal` + `midsagittal_left`) instead of
    /// finding them automatically — e.g. a file written by `landmarks --out`
    /// and corrected in 3D Slicer.
    #[arg(long, value_name = "FILE")]
    pub landmarks: Option<PathBuf>,
    /// Voxel size (mm) of the grid a mesh input is voxelised on.
    #[arg(long, default_value_t = 0.5, value_name = "MM")]
    pub mesh_spacing: f64,
    /// Units of a mesh input's coordinates (`mm` or `m`); a mesh whose
    /// bounding box is below 1 is taken for metres and refused without it.
    #[arg(long, value_name = "UNITS")]
    pub units: Option<String>,
}

/// A loaded input: its airway mask and, for a CT, the HU volume.
pub struct Loaded {
    /// Airway mask on the input's grid.
    pub mask: AirwayMask,
    /// The CT in HU (CT input only).
    pub ct: Option<Volume<f32>>,
    /// Landmarks found before the mask's last step (CT with
    /// `--drop-sinuses`: [`crate::align::ct::drop_roof_cells`] needs them),
    /// reused by [`InputArgs::landmarks`] so that they match a study's.
    pub landmarks: Option<Landmarks>,
}

impl InputArgs {
    fn params(&self) -> anyhow::Result<MaskParams> {
        let v: Vec<i32> = self
            .labels
            .split(',')
            .map(|s| s.trim().parse::<i32>())
            .collect::<Result<_, _>>()
            .ok()
            .filter(|v: &Vec<i32>| v.len() == 3 || v.len() == 5)
            .with_context(|| {
                format!(
                    "--labels `{}`: expected three integers R,L,NP such as 3,4,5 \
                     (or five, R,L,NP,RS,LS with the maxillary sinuses)",
                    self.labels
                )
            })?;
        let p = MaskParams {
            labels: LabelSpec {
                right: v[0],
                left: v[1],
                nasopharynx: v[2],
                sinuses: (v.len() == 5).then(|| [v[3], v[4]]),
            },
            hu_threshold: self.threshold,
            ..Default::default()
        };
        p.validate()?;
        Ok(p)
    }

    fn mask(&self, global: &GlobalArgs) -> anyhow::Result<AirwayMask> {
        Ok(self.load(global)?.mask)
    }

    /// The landmarks of a loaded input: from `--landmarks` when given (the
    /// plane computed when the file has none), else automatic; checked
    /// (inside the volume, AMS anterior of the choana, ≥ 20 mm apart).
    fn landmarks(&self, loaded: &Loaded) -> anyhow::Result<Landmarks> {
        if let Some(lm) = loaded.landmarks {
            return Ok(lm);
        }
        let name = self.input.display().to_string();
        let auto_plane =
            || -> anyhow::Result<Plane> { Ok(self.auto_landmarks(loaded)?.midsagittal) };
        let lm = match &self.landmarks {
            Some(f) => landmark_file::read_user(f, &landmark_file::subject_id(&self.input))?
                .with_plane(auto_plane)
                .with_context(|| format!("{}: the mid-sagittal plane", f.display()))?,
            None => self.auto_landmarks(loaded)?,
        };
        let what = match &self.landmarks {
            Some(f) => format!("{}: landmarks of {}", f.display(), name),
            None => name,
        };
        let g = loaded.mask.classes.geometry;
        landmarks::check_inside(&lm, &g, loaded.mask.classes.sizes())
            .with_context(|| what.clone())?;
        landmarks::lm_check(&lm).with_context(|| what)?;
        Ok(lm)
    }

    fn load_mesh(&self, global: &GlobalArgs) -> anyhow::Result<Loaded> {
        use crate::prep::voxelize;
        let units = match &self.units {
            Some(u) => Some(
                u.parse::<crate::mesh::Units>()
                    .map_err(|e| anyhow::anyhow!("--units `{u}`: {e}"))?,
            ),
            None => None,
        };
        let mesh = io::mesh::read_mesh(
            &self.input,
            &io::mesh::MeshReadOptions {
                units,
                limits: global.limits(),
            },
        )?;
        let vp = voxelize::VoxelizeParams {
            spacing_mm: self.mesh_spacing,
            ..Default::default()
        };
        vp.validate()?;
        let name = self.input.display().to_string();
        voxelize::check_closed(&mesh, &vp).with_context(|| name.clone())?;
        let (g, sizes) = voxelize::grid_for(&mesh, &vp);
        let n: usize = sizes.iter().product();
        anyhow::ensure!(
            (n as u64) <= global.max_voxels,
            "{name}: a {} mm grid over the mesh needs {n} voxels (more than --max-voxels {}); use a larger --mesh-spacing",
            vp.spacing_mm,
            global.max_voxels
        );
        let inside = voxelize::voxelize(&mesh, &g, sizes);
        let classes = inside.mapv(|b| {
            if b {
                crate::prep::AirwayClass::Air as u8
            } else {
                0
            }
        });
        anyhow::ensure!(
            classes.iter().any(|c| *c != 0),
            "{name}: no voxel centre lies inside the mesh at {} mm; use a smaller --mesh-spacing",
            vp.spacing_mm
        );
        Ok(Loaded {
            mask: AirwayMask {
                classes: Volume {
                    data: classes,
                    geometry: g,
                },
            },
            ct: None,
            landmarks: None,
        })
    }

    fn auto_landmarks(&self, loaded: &Loaded) -> anyhow::Result<Landmarks> {
        let name = self.input.display().to_string();
        Ok(match self.kind {
            InputKind::Labels => landmarks::from_label_mask(&loaded.mask).with_context(|| name)?,
            InputKind::Ct => {
                let ct = loaded.ct.as_ref().expect("a CT input keeps its volume");
                crate::align::ct::from_ct_with(ct, &loaded.mask, self.ams).with_context(|| {
                    format!("{name}: automatic CT landmarks (give them with --landmarks FILE)")
                })?
            }
            InputKind::Mesh => crate::align::air::from_air_mask(&loaded.mask)
                .with_context(|| format!("{name}: automatic landmarks of the voxelised mesh"))?,
        })
    }

    fn load(&self, global: &GlobalArgs) -> anyhow::Result<Loaded> {
        let params = self.params()?;
        if self.kind == InputKind::Mesh {
            return self.load_mesh(global);
        }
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
                let mut params = params;
                let (resolved, warning) =
                    crate::pipeline::prepare::resolve_sides(&labels, params.labels, self.fix_sides);
                if let Some(w) = warning {
                    tracing::warn!("{}: {w}", ctx(&self.input));
                }
                params.labels = resolved;
                Ok(Loaded {
                    mask: mask::from_labels(&labels, &params).with_context(|| ctx(&self.input))?,
                    ct: None,
                    landmarks: None,
                })
            }
            InputKind::Ct => {
                let ct = vol.to_f32();
                let (mut m, r) = mask::from_ct(&ct, &params).with_context(|| ctx(&self.input))?;
                tracing::info!(
                    "{}: {} air voxels, {} removed as outside air, {} kept",
                    ctx(&self.input),
                    r.air_voxels,
                    r.removed_voxels,
                    r.kept_voxels
                );
                if self.drop_sinuses {
                    let (d, r) = crate::align::ct::drop_sinuses(&m, &params)
                        .with_context(|| format!("{}: dropping the sinuses", ctx(&self.input)))?;
                    tracing::info!(
                        "{}: {} sinus chambers dropped, {} of {} voxels kept",
                        ctx(&self.input),
                        r.chambers,
                        r.kept_voxels,
                        r.before_voxels
                    );
                    m = d;
                }
                let mut loaded = Loaded {
                    mask: m,
                    ct: Some(ct),
                    landmarks: None,
                };
                if self.drop_sinuses {
                    let lm = self.landmarks(&loaded)?;
                    let ct = loaded.ct.as_ref().expect("a CT input keeps its volume");
                    let (m, f) = crate::align::ct::finish_sinus_drop(&loaded.mask, ct, &lm);
                    tracing::info!(
                        "{}: {} voxels of mouth air, {} of ethmoid cells under the roof and {} of high cells dropped, {} voxels of thin slits added",
                        ctx(&self.input),
                        f.oral,
                        f.roof,
                        f.high,
                        f.added
                    );
                    loaded.mask = m;
                    if !self.atlas.is_empty() {
                        if self.atlas_min_subjects == 0
                            || usize::from(self.atlas_min_subjects) > self.atlas.len()
                        {
                            anyhow::bail!(
                                "--atlas-min-subjects {} must be between 1 and the {} atlas references",
                                self.atlas_min_subjects,
                                self.atlas.len()
                            );
                        }
                        let atlas = crate::align::atlas::AirwayAtlas::from_label_files(
                            &self.atlas,
                            Default::default(),
                            &global.limits(),
                        )?;
                        let (m, n) = atlas.drop_rare(&loaded.mask, &lm, self.atlas_min_subjects);
                        tracing::info!(
                            "{}: {n} voxels where fewer than {} of the {} atlas references hold airway dropped",
                            ctx(&self.input),
                            self.atlas_min_subjects,
                            atlas.subjects
                        );
                        loaded.mask = m;
                    }
                    loaded.landmarks = Some(lm);
                }
                Ok(loaded)
            }
            InputKind::Mesh => unreachable!("handled above"),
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
    /// Also write the landmarks to FILE: `.mrk.json` (3D Slicer markups) or
    /// `.csv` (`subject,name,x,y,z,frame`, LPS mm); names `AMS`, `choana`,
    /// `midsagittal`, `midsagittal_left` (10 mm along the plane normal).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// Runs `landmarks`.
pub fn run_landmarks(global: &GlobalArgs, args: LandmarksArgs) -> anyhow::Result<()> {
    let loaded = args.input.load(global)?;
    let lm = args.input.landmarks(&loaded)?;
    if let Some(out) = &args.out {
        landmark_file::write(out, &lm, &landmark_file::subject_id(&args.input.input))?;
        tracing::info!("wrote {}", out.display());
    }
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
    let loaded = args.input.load(global)?;
    let lm = args.input.landmarks(&loaded)?;
    let m = loaded.mask;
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
