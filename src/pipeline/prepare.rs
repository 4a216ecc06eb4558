//! Per-subject stages up to the labelled skeleton: read → airway mask →
//! landmarks → alignment → slice stack → labelled skeletons. The stack is
//! written to a cache file so that later passes (warping, one per λ) read
//! one subject at a time instead of holding every stack in memory.

use crate::align::{Alignment, landmarks};
use crate::io::{self, ReadLimits};
use crate::prep::mask::{self, LabelSpec, MaskParams};
use crate::skeleton::SkeletonParams;
use crate::skeleton::stack::{SliceSkeleton, skeletonise_stack};
use crate::slice::{SliceParams, SliceStack};
use crate::volume::{AnyVolume, Raster, Volume};
use anyhow::{Context, bail};
use std::path::{Path, PathBuf};

/// What a subject's input file holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// A label map.
    Labels(LabelSpec),
    /// A CT in HU.
    Ct {
        /// Air threshold, HU.
        hu_threshold: f64,
        /// Where the AMS comes from.
        ams: crate::align::ct::CtAms,
        /// Drop the sinuses ([`crate::align::ct::drop_sinuses`]).
        drop_sinuses: bool,
    },
}

/// The occupancy atlas a CT study's finished mask is limited by
/// ([`crate::align::atlas::AirwayAtlas::drop_rare`], after
/// [`crate::align::ct::finish_sinus_drop`]).
#[derive(Debug, Clone, Copy)]
pub struct AtlasUse<'a> {
    /// The atlas.
    pub atlas: &'a crate::align::atlas::AirwayAtlas,
    /// Fewest references that must hold airway in a bin.
    pub min_subjects: u16,
}

/// A subject after the per-subject stages.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// Subject id.
    pub id: String,
    /// True AMS–choana distance, mm.
    pub ams_choana_mm: f64,
    /// 60 / AMS–choana.
    pub scale_factor: f64,
    /// Landmarks, LPS mm: AMS, choana.
    pub ams: [f64; 3],
    /// Choana, LPS mm.
    pub choana: [f64; 3],
    /// Labelled skeleton of every slice.
    pub skeleton: Vec<SliceSkeleton>,
    /// The cached slice stack.
    pub stack_path: PathBuf,
    /// The ground-truth passage codes on the stack's grid, when given
    /// (synthetic cohort; `cache_dir/truth/<id>.nrrd`).
    pub truth_path: Option<PathBuf>,
    /// What looked wrong but did not stop the subject (e.g. swapped sides).
    pub warnings: Vec<String>,
}

/// Where the right and left cavity labels lie across the patient (LPS x:
/// +x is the patient's left). The right cavity lies on the patient's right of
/// the mid-sagittal plane, so its centroid must have the smaller x; the
/// opposite means the two labels are swapped — or the header's x axis is
/// flipped (an LPS/RAS confusion), which mirrors the whole scan. When the
/// maxillary sinuses are labelled ([`LabelSpec::sinuses`]) they tell the two
/// apart: each sinus lies beside its own cavity, so sinuses on the right
/// sides with mirrored cavities mean swapped cavity labels, and sinuses
/// mirrored with the cavities mean a mirrored scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideCheck {
    /// Centroid x (LPS mm) of the right-cavity label.
    pub right_x_mm: f64,
    /// Centroid x (LPS mm) of the left-cavity label.
    pub left_x_mm: f64,
    /// Centroid x (LPS mm) of the right and left sinus labels, when both
    /// were asked for and are present.
    pub sinus_x_mm: Option<[f64; 2]>,
}

/// What [`SideCheck`] concludes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SideVerdict {
    /// Cavities (and sinuses, when labelled) on their sides.
    Consistent,
    /// The cavity labels are swapped (the sinuses, when labelled, are not).
    CavitiesSwapped,
    /// Cavities and sinuses are both mirrored: the scan is mirrored (a
    /// flipped x axis in the header), not the labels.
    ScanMirrored,
    /// The cavities are on their sides but the sinus labels are swapped.
    SinusesSwapped,
}

impl SideCheck {
    /// The verdict from the centroids.
    pub fn verdict(&self) -> SideVerdict {
        let cavities_mirrored = self.right_x_mm > self.left_x_mm;
        let sinuses_mirrored = self.sinus_x_mm.map(|[r, l]| r > l);
        match (cavities_mirrored, sinuses_mirrored) {
            (false, Some(true)) => SideVerdict::SinusesSwapped,
            (false, _) => SideVerdict::Consistent,
            (true, Some(true)) => SideVerdict::ScanMirrored,
            (true, _) => SideVerdict::CavitiesSwapped,
        }
    }

    /// The cavity labels should be swapped (what `--fix-sides` does).
    pub fn swapped(&self) -> bool {
        self.verdict() == SideVerdict::CavitiesSwapped
    }

    /// Anything to warn about.
    pub fn suspicious(&self) -> bool {
        self.verdict() != SideVerdict::Consistent
    }

    /// The warning, with its evidence.
    pub fn message(&self, labels: &LabelSpec, fixed: bool) -> String {
        let cavities = format!(
            "the right cavity (label {}) has its centroid at LPS x = {:.1} mm, the left cavity \
             (label {}) at x = {:.1} mm (+x is the patient's left)",
            labels.right, self.right_x_mm, labels.left, self.left_x_mm
        );
        let sinuses = match (self.sinus_x_mm, labels.sinuses) {
            (Some([r, l]), Some([lr, ll])) => format!(
                "; the right maxillary sinus (label {lr}) at x = {r:.1} mm, the left (label {ll}) \
                 at x = {l:.1} mm"
            ),
            _ => String::new(),
        };
        match self.verdict() {
            SideVerdict::Consistent => format!("sides consistent: {cavities}{sinuses}"),
            SideVerdict::CavitiesSwapped => format!(
                "right and left cavity labels look swapped: {cavities}{sinuses}. {}",
                if fixed {
                    "Swapped back (--fix-sides)."
                } else if sinuses.is_empty() {
                    "Check the labels (or an LPS/RAS flip of the header); --fix-sides swaps them."
                } else {
                    "The sinuses are on their sides, so the cavity labels are swapped; \
                     --fix-sides swaps them."
                }
            ),
            SideVerdict::ScanMirrored => format!(
                "the scan looks mirrored left-right: {cavities}{sinuses} — cavities and sinuses \
                 are both on the wrong side, which a flipped x axis in the header (LPS/RAS \
                 confusion) does, not swapped labels. Fix the header; --fix-sides does not swap \
                 the labels of a mirrored scan."
            ),
            SideVerdict::SinusesSwapped => format!(
                "the maxillary sinus labels look swapped (the cavities are on their sides): \
                 {cavities}{sinuses}. The sinuses are not part of the airway; nothing changed."
            ),
        }
    }
}

/// Centroids of the right and left cavity labels (and of the sinus labels,
/// when [`LabelSpec::sinuses`] is given and both are present); `None` when
/// either cavity is empty.
pub fn side_check(labels_volume: &Volume<i32>, labels: &LabelSpec) -> Option<SideCheck> {
    // Sums of x and counts: right cavity, left cavity, right sinus, left sinus.
    let mut acc = [(0.0f64, 0u64); 4];
    let [rs, ls] = labels.sinuses.unwrap_or([i32::MIN, i32::MIN]);
    let g = &labels_volume.geometry;
    for ((i, j, k), &v) in labels_volume.data.indexed_iter() {
        let slot = if v == labels.right {
            0
        } else if v == labels.left {
            1
        } else if labels.sinuses.is_some() && v == rs {
            2
        } else if labels.sinuses.is_some() && v == ls {
            3
        } else {
            continue;
        };
        let x = g
            .index_to_world(nalgebra::Vector3::new(i as f64, j as f64, k as f64))
            .mm
            .x;
        acc[slot].0 += x;
        acc[slot].1 += 1;
    }
    let mean = |a: (f64, u64)| a.0 / a.1 as f64;
    (acc[0].1 > 0 && acc[1].1 > 0).then(|| SideCheck {
        right_x_mm: mean(acc[0]),
        left_x_mm: mean(acc[1]),
        sinus_x_mm: (acc[2].1 > 0 && acc[3].1 > 0).then(|| [mean(acc[2]), mean(acc[3])]),
    })
}

/// The labels to read `labels_volume` with: [`side_check`]'s warning when
/// anything looks wrong, and with `fix_sides` the cavity labels swapped when
/// the check says they are ([`SideCheck::swapped`]).
pub fn resolve_sides(
    labels_volume: &Volume<i32>,
    mut labels: LabelSpec,
    fix_sides: bool,
) -> (LabelSpec, Option<String>) {
    let Some(c) = side_check(labels_volume, &labels).filter(SideCheck::suspicious) else {
        return (labels, None);
    };
    let fix = fix_sides && c.swapped();
    let warning = c.message(&labels, fix);
    if fix {
        std::mem::swap(&mut labels.right, &mut labels.left);
    }
    (labels, Some(warning))
}

/// Runs the per-subject stages on one input file and caches its stack
/// under `cache_dir/<id>.nrrd`. With `truth_passages` (a per-voxel passage
/// code volume on the input's grid, as the synthetic cohort writes), the
/// skeleton's passage labels are replaced by the truth, so that feature
/// matching is judged against ground truth ([`relabel_with_truth`]).
#[allow(clippy::too_many_arguments)]
pub fn prepare(
    id: &str,
    path: &Path,
    input: Input,
    slice: &SliceParams,
    skeleton: &SkeletonParams,
    cache_dir: &Path,
    limits: &ReadLimits,
    truth_passages: Option<&Path>,
) -> anyhow::Result<Prepared> {
    prepare_with(
        id,
        path,
        input,
        slice,
        skeleton,
        cache_dir,
        limits,
        truth_passages,
        false,
        None,
        None,
    )
}

/// Mouth air dropped by the CT study's mask ([`crate::prep::oral`]) from
/// this volume up (mL) is told in the subject's warnings: an open mouth.
pub const MOUTH_WARNING_ML: f64 = 1.0;

/// [`prepare`], and with `fix_sides` a label map whose right and left
/// cavities look swapped ([`side_check`]) is read with the two swapped.
/// Either way the evidence is in [`Prepared::warnings`]. With
/// `landmarks_file` (the study's per-subject `landmarks = FILE`, e.g. the
/// automatic ones corrected in 3D Slicer) AMS, choana and, when the file
/// has it, the mid-sagittal plane come from the file ([`user_landmarks`]).
#[allow(clippy::too_many_arguments)]
pub fn prepare_with(
    id: &str,
    path: &Path,
    input: Input,
    slice: &SliceParams,
    skeleton: &SkeletonParams,
    cache_dir: &Path,
    limits: &ReadLimits,
    truth_passages: Option<&Path>,
    fix_sides: bool,
    landmarks_file: Option<&Path>,
    atlas: Option<AtlasUse<'_>>,
) -> anyhow::Result<Prepared> {
    let vol = io::read_volume(path, limits)?;
    let mut warnings = Vec::new();
    let (m, lm, ct) = match input {
        Input::Labels(labels) => {
            let lv: Volume<i32> = vol.to_labels().with_context(|| {
                format!(
                    "{}: a label map must hold integers, found {}",
                    path.display(),
                    vol.scalar_type().nrrd_name()
                )
            })?;
            let (labels, warning) = resolve_sides(&lv, labels, fix_sides);
            warnings.extend(warning);
            let p = MaskParams {
                labels,
                ..Default::default()
            };
            let m = mask::from_labels(&lv, &p).with_context(|| path.display().to_string())?;
            let lm = landmarks::from_label_mask(&m).with_context(|| path.display().to_string())?;
            (m, lm, None)
        }
        Input::Ct {
            hu_threshold,
            ams,
            drop_sinuses,
        } => {
            let (m, lm, ct) = ct_mask(&vol, hu_threshold, ams, drop_sinuses, path)?;
            (m, lm, Some(ct))
        }
    };
    let lm = match landmarks_file {
        Some(f) => user_landmarks(f, id, &m, &lm)?,
        None => lm,
    };
    // The CT study's last mask steps need the landmarks (the user's, when given).
    let m = match (input, &ct) {
        (
            Input::Ct {
                drop_sinuses: true, ..
            },
            Some(ct),
        ) => {
            let (m, finish) = crate::align::ct::finish_sinus_drop(&m, ct, &lm);
            let m = match atlas {
                Some(a) => {
                    let (kept, n) = a.atlas.drop_rare(&m, &lm, a.min_subjects);
                    tracing::info!(
                        "{id}: {:.2} mL of air where fewer than {} of the {} atlas references hold airway dropped",
                        n as f64 * ct.geometry.voxel_volume().0 / 1000.0,
                        a.min_subjects,
                        a.atlas.subjects
                    );
                    kept
                }
                None => m,
            };
            let mouth_ml = finish.oral as f64 * ct.geometry.voxel_volume().0 / 1000.0;
            if mouth_ml >= MOUTH_WARNING_ML {
                warnings.push(format!(
                    "{mouth_ml:.1} mL of air in the mouth (under the palate, joined to the airway through the oropharynx, or between lip and teeth below the nostrils) dropped from the airway"
                ));
            }
            let pl = &lm.midsagittal;
            crate::align::air::split_by_plane(
                &m,
                nalgebra::Vector3::from(pl.point),
                nalgebra::Vector3::from(pl.normal),
            )
        }
        _ => m,
    };
    let a = Alignment::from_landmarks(&lm, crate::align::transform::NORMALISED_AMS_CHOANA_MM)
        .with_context(|| path.display().to_string())?;
    let mut stack =
        crate::slice::slice(&m, &a, slice).with_context(|| path.display().to_string())?;
    if matches!(input, Input::Ct { .. }) {
        nasopharynx_behind_choana(&mut stack);
    }
    let mut sk = skeletonise_stack(&stack, skeleton).with_context(|| path.display().to_string())?;
    let mut truth_path = None;
    if let Some(tp) = truth_passages {
        let AnyVolume::U8(codes) = io::read_volume(tp, limits)? else {
            bail!("{}: a passage code volume must hold u8 codes", tp.display());
        };
        let c = crate::slice::sample_codes(&codes, &a, &stack);
        relabel_with_truth(&mut sk, &c, &stack);
        let p = cache_dir.join("truth").join(format!("{id}.nrrd"));
        let truth = SliceStack {
            classes: c,
            ..stack.clone()
        };
        write_stack(&p, &truth, a.ams_choana_mm)?;
        truth_path = Some(p);
    }
    let stack_path = cache_dir.join(format!("{id}.nrrd"));
    write_stack(&stack_path, &stack, a.ams_choana_mm)?;
    Ok(Prepared {
        id: id.to_string(),
        ams_choana_mm: a.ams_choana_mm,
        scale_factor: a.scale_factor,
        ams: lm.ams,
        choana: lm.choana,
        skeleton: sk,
        stack_path,
        truth_path,
        warnings,
    })
}

/// The landmarks of subject `id` from a user's file (`.mrk.json`, `.fcsv`
/// or CSV; see [`crate::cli::landmark_file::read_user`]), the plane taken
/// from `automatic` when the file has none, checked like the automatic
/// ones (inside the volume, AMS anterior of the choana, ≥ 20 mm apart).
pub fn user_landmarks(
    file: &Path,
    id: &str,
    mask: &crate::prep::AirwayMask,
    automatic: &crate::align::Landmarks,
) -> anyhow::Result<crate::align::Landmarks> {
    let lm =
        crate::cli::landmark_file::read_user(file, id)?.with_plane(|| Ok(automatic.midsagittal))?;
    let what = || format!("{}: landmarks of subject {id}", file.display());
    landmarks::check_inside(&lm, &mask.classes.geometry, mask.classes.sizes())
        .with_context(what)?;
    landmarks::lm_check(&lm).with_context(what)?;
    Ok(lm)
}

/// The airway of a CT in HU (`mask::from_ct`: air below `hu_threshold`,
/// outside air removed) split into right / left by the mid-sagittal plane,
/// its automatic CT landmarks (`align::ct::from_ct`: septum plane and
/// choana from the air, AMS at the front tip of the palate bone) and the CT
/// in HU as f32. With
/// `drop_sinuses` the sinuses are dropped first
/// ([`crate::align::ct::drop_sinuses`]) and the landmarks found on what
/// remains; [`prepare_with`] then finishes the mask with them
/// ([`crate::align::ct::finish_sinus_drop`]).
fn ct_mask(
    vol: &AnyVolume,
    hu_threshold: f64,
    ams: crate::align::ct::CtAms,
    drop_sinuses: bool,
    path: &Path,
) -> anyhow::Result<(
    crate::prep::AirwayMask,
    crate::align::Landmarks,
    Volume<f32>,
)> {
    let ct = vol.to_f32();
    let p = MaskParams {
        hu_threshold,
        ..Default::default()
    };
    let (mut m, _) = mask::from_ct(&ct, &p).with_context(|| path.display().to_string())?;
    if drop_sinuses {
        m = crate::align::ct::drop_sinuses(&m, &p)
            .with_context(|| format!("{}: dropping the sinuses", path.display()))?
            .0;
    }
    let lm = crate::align::ct::from_ct_with(&ct, &m, ams)
        .with_context(|| format!("{}: automatic CT landmarks", path.display()))?;
    let pl = &lm.midsagittal;
    let sided = crate::align::air::split_by_plane(
        &m,
        nalgebra::Vector3::from(pl.point),
        nalgebra::Vector3::from(pl.normal),
    );
    Ok((sided, lm, ct))
}

/// CT stacks are sided by the mid-sagittal plane only; from the choana
/// (y = 60 mm of the normalised frame) backwards every airway pixel is
/// nasopharynx, as in a label map (NasalSeg label 5 starts at the choanae).
fn nasopharynx_behind_choana(stack: &mut SliceStack) {
    use crate::prep::AirwayClass;
    for i in 0..stack.len() {
        if stack.y_mm(i) >= crate::align::transform::NORMALISED_AMS_CHOANA_MM {
            stack
                .classes
                .index_axis_mut(ndarray::Axis(1), i)
                .mapv_inplace(|c| {
                    if c != 0 {
                        AirwayClass::Nasopharynx as u8
                    } else {
                        0
                    }
                });
        }
    }
}

/// Replaces the side and passage of every skeleton point by the truth code
/// at its pixel (`10·side + passage`: side 1 right, 2 left, 3 common;
/// passage 1 inferior, 2 middle, 3 superior, 4 common; see
/// `phantom::raster::passage_code`). Points on code 0 keep their labels.
pub fn relabel_with_truth(
    skeleton: &mut [SliceSkeleton],
    codes: &ndarray::Array3<u8>,
    stack: &SliceStack,
) {
    use crate::skeleton::label::{Passage, Side};
    for (iy, s) in skeleton.iter_mut().enumerate() {
        for p in &mut s.points {
            let ix = ((p.xz[0] - stack.origin_mm[0]) / stack.pixel_mm).round() as usize;
            let iz = ((p.xz[1] - stack.origin_mm[2]) / stack.pixel_mm).round() as usize;
            let Some(&c) = codes.get([ix, iy, iz]) else {
                continue;
            };
            let side = match c / 10 {
                1 => Side::Right,
                2 => Side::Left,
                3 => Side::Common,
                _ => continue,
            };
            let passage = match c % 10 {
                1 => Passage::Inferior,
                2 => Passage::Middle,
                3 => Passage::Superior,
                4 => Passage::Common,
                _ => continue,
            };
            p.side = side;
            p.passage = passage;
        }
    }
}

/// Writes a stack as NRRD (normalised frame, key/values naming it).
pub fn write_stack(path: &Path, stack: &SliceStack, ams_choana_mm: f64) -> anyhow::Result<()> {
    let mut kv = std::collections::BTreeMap::new();
    kv.insert(
        "rhinomorph_frame".to_string(),
        "normalised (AMS origin, +y AMS to choana, 60 mm)".to_string(),
    );
    kv.insert(
        "rhinomorph_ams_choana_mm".to_string(),
        format!("{ams_choana_mm}"),
    );
    io::nrrd::write(
        path,
        &Raster::Volume(AnyVolume::U8(stack.to_volume())),
        &io::nrrd::WriteOptions {
            key_values: kv,
            ..Default::default()
        },
    )?;
    Ok(())
}

/// Reads a stack written by [`write_stack`].
pub fn read_stack(path: &Path) -> anyhow::Result<SliceStack> {
    Ok(read_stack_scaled(path)?.0)
}

/// Reads a stack written by [`write_stack`] with its true AMS–choana
/// distance (mm), which gives its true size.
pub fn read_stack_scaled(path: &Path) -> anyhow::Result<(SliceStack, f64)> {
    let f = io::nrrd::read(path, &ReadLimits::default())?;
    let ams_choana_mm: f64 = f
        .key_values
        .get("rhinomorph_ams_choana_mm")
        .and_then(|v| v.trim().parse().ok())
        .filter(|v: &f64| v.is_finite() && *v > 0.0)
        .with_context(|| {
            format!(
                "{}: not a rhinomorph slice stack (no positive `rhinomorph_ams_choana_mm` key)",
                path.display()
            )
        })?;
    let v = f
        .raster
        .into_volume()
        .map_err(|e| io::FileError::new(path, e))?;
    let AnyVolume::U8(v) = v else {
        bail!("{}: a slice stack must hold u8 classes", path.display());
    };
    let d = v.geometry.directions;
    let stack = SliceStack {
        origin_mm: [
            v.geometry.origin.x,
            v.geometry.origin.y,
            v.geometry.origin.z,
        ],
        pixel_mm: d[(0, 0)],
        spacing_mm: d[(1, 1)],
        classes: v.data,
        clipped_voxels: 0,
    };
    Ok((stack, ams_choana_mm))
}
