//! Airway masks from label maps and from CT (paper, *Airway segmentation*).
//!
//! Array contract: inputs are volumes on the scan grid; outputs are
//! [`AirwayMask`]s on the same grid (`u8` classes, geometry copied).
//!
//! CT: air = HU below a threshold. The air in front of the face is connected to
//! the nasal cavity through the nostrils; it is removed as in the paper by a
//! morphological **opening with a ball of radius r** (10 mm: larger than the
//! cavity's wall-to-wall size, smaller than the space outside the face). Only
//! opened air connected to the anterior face of the field of view counts as
//! outside (so a wide maxillary sinus or nasopharynx, which a 10 mm ball also
//! fits, is not removed), it is grown by `r_ε` (2 mm) inside the air to catch
//! narrow outlier channels such as between nose and upper lip, and removed.
//! The cavity is then the remaining air component chosen by [`CavitySeed`].
//! Finally the grown band (not the opened core) is given back within
//! `restore_mm` of the cavity: the growth only has to sever the thin channels
//! joining the outside shell of air to the nostrils (the shell then drops out
//! as a separate component); where it bit into the vestibule it is undone.
//! Measured on the 9 NasalSeg CT cases (`examples/ct_air_removal.rs`): growth
//! 2 mm without the give-back kept a median 98.9 % of the cavity air; growth
//! 3 mm with a 3 mm give-back keeps 99.75 % and removes 99.03 % of the far
//! outside air (the rest is mostly the frontal sinus, which is anatomy).
//!
//! **Sinuses** (`drop_sinuses`, off by default as issue 5 asks: sinuses
//! whose ostia are open stay in): [`drop_chambers`] removes the air rooms
//! behind a neck that a 6 mm ball cannot pass. Measured on the 9 NasalSeg CT
//! cases (`examples/ct_extra_air.rs`, `tests/prep_masks.rs`): without it
//! the mask holds, besides labels 3–5, 10–42 mL of the maxillary sinuses
//! (labels 1/2) and 10–42 mL of unlabelled air in one component above and
//! behind the cavities (sphenoid sinus, posterior ethmoid), little below the
//! nasal floor (0–1.6 mL: the oral cavity is closed or outside the crop on
//! these scans) and 0–1.8 mL below the nasopharynx; with it 98.8–99.9 % of
//! the label 3+4 air stays, 92.8–100 % of the label 1+2 air goes, and the
//! extra air falls from 20–77 mL to 3.6–30 mL (ethmoid cells and sphenoid
//! sinuses whose core is below `sinus_min_core_mm3`, and on P074 14 mL
//! beside the nasopharynx that shares its room). The CT path's
//! `drop_sinuses` ([`crate::align::ct::drop_sinuses`]) then drops the
//! ethmoid cells as islands above the cavities in the coronal planes
//! ([`super::islands`]): 2.4–5.1 mL more per case, extra air 1.6–26.5 mL
//! (median 5.1), label 3+4 air kept 93.8 % (P044) and 97.7–99.9 %, Dice with
//! labels 3–5 up by 0.020–0.049 on every case (`tests/prep_masks.rs`).

use super::PrepError;
use super::components::{self, Connectivity};
use super::morph::{self, BorderMode};
use crate::volume::{Geometry, Volume};
use ndarray::{Array3, Zip};
use serde::{Deserialize, Serialize};

/// Class of an airway-mask voxel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum AirwayClass {
    /// Not airway.
    Background = 0,
    /// Right nasal cavity.
    Right = 1,
    /// Left nasal cavity.
    Left = 2,
    /// Nasopharynx.
    Nasopharynx = 3,
    /// Airway whose side is not known (CT or mesh input).
    Air = 4,
}

/// An airway mask on the scan grid: `u8` values of [`AirwayClass`].
#[derive(Debug, Clone, PartialEq)]
pub struct AirwayMask {
    /// Classes per voxel.
    pub classes: Volume<u8>,
}

impl AirwayMask {
    /// Unsided airway ([`AirwayClass::Air`]) where `air` is true.
    pub fn unsided(air: &Array3<bool>, geometry: Geometry) -> Self {
        Self {
            classes: Volume {
                data: air.mapv(|a| if a { AirwayClass::Air as u8 } else { 0 }),
                geometry,
            },
        }
    }
    /// Airway (any class) as a boolean volume.
    pub fn airway(&self) -> Array3<bool> {
        self.classes.data.mapv(|c| c != 0)
    }
    /// Number of airway voxels.
    pub fn count(&self) -> usize {
        self.classes.data.iter().filter(|c| **c != 0).count()
    }
    /// Airway volume in mm³.
    pub fn volume_mm3(&self) -> f64 {
        self.count() as f64 * self.classes.geometry.voxel_volume().0
    }
    /// The mask as a 0/1 volume (`rhinomorph mask` output: 1 = airway).
    pub fn binary(&self) -> Volume<u8> {
        Volume {
            data: self.classes.data.mapv(|c| u8::from(c != 0)),
            geometry: self.classes.geometry,
        }
    }
}

/// Label values of the right cavity, left cavity and nasopharynx (NasalSeg: 3, 4, 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LabelSpec {
    /// Right nasal cavity.
    pub right: i32,
    /// Left nasal cavity.
    pub left: i32,
    /// Nasopharynx.
    pub nasopharynx: i32,
    /// Right and left maxillary sinus (NasalSeg: 1, 2), when labelled: not
    /// part of the airway, only evidence for the side check
    /// ([`crate::pipeline::prepare::side_check`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sinuses: Option<[i32; 2]>,
}

impl Default for LabelSpec {
    fn default() -> Self {
        Self {
            right: 3,
            left: 4,
            nasopharynx: 5,
            sinuses: None,
        }
    }
}

/// How the nasal-cavity component is chosen among the air left after
/// external-air removal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CavitySeed {
    /// The largest remaining air component (6-connected). With the outside air
    /// removed this is the nasal cavity with the nasopharynx and the sinuses
    /// whose ostia are open.
    #[default]
    Largest,
}

/// Parameters of the airway mask.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MaskParams {
    /// Label values (label-map input).
    pub labels: LabelSpec,
    /// Air threshold in HU (CT input); the paper varied it from −1000 to −400.
    pub hu_threshold: f64,
    /// Radius of the opening ball in mm (paper: r = 10 mm).
    pub opening_radius_mm: f64,
    /// Growth of the removed outside region, in mm (paper: the extra erosion r_ε).
    pub growth_mm: f64,
    /// Removed air within this distance (mm) of the cavity is given back
    /// (0 disables); see [`from_ct`].
    pub restore_mm: f64,
    /// Components smaller than this (mm³) besides the largest are dropped.
    pub min_component_mm3: f64,
    /// Cavity component rule (CT input).
    pub seed: CavitySeed,
    /// Drop the paranasal sinuses (air chambers behind a narrow neck) from
    /// the CT mask; see [`drop_chambers`]. Off by default (the paper's
    /// mask): sinuses whose ostia are open stay in.
    pub drop_sinuses: bool,
    /// `drop_sinuses`: diameter (mm) of the ball that defines a chamber: the
    /// chamber's core is where such a ball fits, and the ball cannot pass
    /// its neck (ostium) into the nasal airway.
    pub sinus_neck_mm: f64,
    /// `drop_sinuses`: a core smaller than this (mm³ of ball centres) is not
    /// a chamber (wide spots of the vestibule and cavity: ≤ 420 mm³ on the
    /// NasalSeg CT cases; the maxillary and most sphenoid sinuses ≥ 1000 mm³).
    pub sinus_min_core_mm3: f64,
    /// `drop_sinuses`: the removed chambers are grown by this much (mm)
    /// inside the air, to sever the wall corners and the ostium's mouth
    /// that the balls do not reach.
    pub sinus_growth_mm: f64,
}

impl Default for MaskParams {
    fn default() -> Self {
        Self {
            labels: LabelSpec::default(),
            hu_threshold: -400.0,
            opening_radius_mm: 10.0,
            growth_mm: 3.0,
            restore_mm: 3.0,
            min_component_mm3: 20.0,
            seed: CavitySeed::Largest,
            drop_sinuses: false,
            sinus_neck_mm: 6.0,
            sinus_min_core_mm3: 500.0,
            sinus_growth_mm: 1.0,
        }
    }
}

impl MaskParams {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), PrepError> {
        let bad = |field: &'static str, message: String| Err(PrepError::Param { field, message });
        if !(self.opening_radius_mm.is_finite() && self.opening_radius_mm > 0.0) {
            return bad(
                "opening_radius_mm",
                format!("{} must be > 0", self.opening_radius_mm),
            );
        }
        if !(self.growth_mm.is_finite() && self.growth_mm >= 0.0) {
            return bad("growth_mm", format!("{} must be ≥ 0", self.growth_mm));
        }
        if !(self.hu_threshold.is_finite() && (-1100.0..=500.0).contains(&self.hu_threshold)) {
            return bad(
                "hu_threshold",
                format!("{} HU is outside −1100…500", self.hu_threshold),
            );
        }
        if !(self.min_component_mm3.is_finite() && self.min_component_mm3 >= 0.0) {
            return bad(
                "min_component_mm3",
                format!("{} must be ≥ 0", self.min_component_mm3),
            );
        }
        if !(self.sinus_neck_mm.is_finite() && self.sinus_neck_mm > 0.0) {
            return bad(
                "sinus_neck_mm",
                format!("{} must be > 0", self.sinus_neck_mm),
            );
        }
        if !(self.sinus_min_core_mm3.is_finite() && self.sinus_min_core_mm3 >= 0.0) {
            return bad(
                "sinus_min_core_mm3",
                format!("{} must be ≥ 0", self.sinus_min_core_mm3),
            );
        }
        if !(self.sinus_growth_mm.is_finite() && self.sinus_growth_mm >= 0.0) {
            return bad(
                "sinus_growth_mm",
                format!("{} must be ≥ 0", self.sinus_growth_mm),
            );
        }
        let l = self.labels;
        if l.right == l.left || l.right == l.nasopharynx || l.left == l.nasopharynx {
            return bad(
                "labels",
                format!(
                    "right, left and nasopharynx labels must differ: {},{},{}",
                    l.right, l.left, l.nasopharynx
                ),
            );
        }
        Ok(())
    }
}

fn spacing(g: &Geometry) -> [f64; 3] {
    let s = g.spacing();
    [s[0].0, s[1].0, s[2].0]
}

/// Keeps the largest component and those of at least `min_mm3`.
fn keep_big(set: &Array3<bool>, g: &Geometry, min_mm3: f64) -> Array3<bool> {
    let c = components::label(set, Connectivity::TwentySix);
    let largest = c.largest();
    let vv = g.voxel_volume().0;
    c.select(|l, n| Some(l) == largest || n as f64 * vv >= min_mm3)
}

/// Airway mask from a label map: the union of the three labels, keeping side
/// identity; the largest component plus components above the size threshold.
pub fn from_labels(labels: &Volume<i32>, params: &MaskParams) -> Result<AirwayMask, PrepError> {
    params.validate()?;
    let spec = params.labels;
    let mut present = std::collections::BTreeSet::new();
    for &v in labels.data.iter() {
        if v != 0 {
            present.insert(v);
        }
    }
    let missing: Vec<i32> = [spec.right, spec.left, spec.nasopharynx]
        .into_iter()
        .filter(|l| !present.contains(l))
        .collect();
    if missing.len() == 3 || missing.contains(&spec.right) || missing.contains(&spec.left) {
        return Err(PrepError::MissingLabels {
            missing,
            present: present.into_iter().collect(),
        });
    }
    let classes = labels.data.mapv(|v| {
        if v == spec.right {
            AirwayClass::Right as u8
        } else if v == spec.left {
            AirwayClass::Left as u8
        } else if v == spec.nasopharynx {
            AirwayClass::Nasopharynx as u8
        } else {
            0
        }
    });
    let keep = keep_big(
        &classes.mapv(|c| c != 0),
        &labels.geometry,
        params.min_component_mm3,
    );
    let mut classes = classes;
    Zip::from(&mut classes).and(&keep).for_each(|c, &k| {
        if !k {
            *c = 0;
        }
    });
    Ok(AirwayMask {
        classes: Volume {
            data: classes,
            geometry: labels.geometry,
        },
    })
}

/// What the CT air extraction did, for reports and tests.
#[derive(Debug, Clone, PartialEq)]
pub struct CtAirReport {
    /// Voxels below the threshold.
    pub air_voxels: usize,
    /// Voxels removed as outside air (opening + growth).
    pub removed_voxels: usize,
    /// Voxels in the final mask.
    pub kept_voxels: usize,
    /// Which array face was taken as anterior: (axis, at_max_index).
    pub anterior_face: (usize, bool),
}

/// The array face whose outward normal points most anterior (−y in LPS).
fn anterior_face(g: &Geometry) -> (usize, bool) {
    let mut best = (0usize, false, f64::NEG_INFINITY);
    for a in 0..3 {
        let d = g.directions.column(a);
        let y = d[1] / d.norm(); // +y = posterior
        // The face at index 0 has outward normal −d; at max index, +d.
        for (at_max, score) in [(false, y), (true, -y)] {
            if score > best.2 {
                best = (a, at_max, score);
            }
        }
    }
    (best.0, best.1)
}

/// Air outside the face: the opening of the air by an r-ball, restricted to its
/// components that touch the anterior face of the field of view.
pub fn outside_air(
    air: &Array3<bool>,
    g: &Geometry,
    params: &MaskParams,
) -> (Array3<bool>, (usize, bool)) {
    let sp = spacing(g);
    let opened = morph::open(air, sp, params.opening_radius_mm, BorderMode::Foreground);
    let face = anterior_face(g);
    let dim = air.dim();
    let n = [dim.0, dim.1, dim.2];
    let idx = if face.1 { n[face.0] - 1 } else { 0 };
    let mut seeds = Array3::from_elem(dim, false);
    seeds
        .index_axis_mut(ndarray::Axis(face.0), idx)
        .assign(&opened.index_axis(ndarray::Axis(face.0), idx));
    (
        components::connected_to(&opened, &seeds, Connectivity::TwentySix),
        face,
    )
}

/// Airway mask from a CT volume in HU, with the outside air removed.
pub fn from_ct(
    ct: &Volume<f32>,
    params: &MaskParams,
) -> Result<(AirwayMask, CtAirReport), PrepError> {
    params.validate()?;
    let g = ct.geometry;
    let air = ct.data.mapv(|hu| f64::from(hu) < params.hu_threshold);
    let air_voxels = air.iter().filter(|a| **a).count();
    if air_voxels == 0 {
        return Err(PrepError::NoAir {
            threshold: params.hu_threshold,
        });
    }
    let (outside, face) = outside_air(&air, &g, params);
    let grown = morph::dilate(&outside, spacing(&g), params.growth_mm);
    let mut remaining = air.clone();
    Zip::from(&mut remaining)
        .and(&grown)
        .for_each(|r, &o| *r &= !o);
    let removed_voxels = air_voxels - remaining.iter().filter(|a| **a).count();
    let c = components::label(&remaining, Connectivity::Six);
    let Some(cavity) = c.largest() else {
        return Err(PrepError::NoCavity {
            threshold: params.hu_threshold,
        });
    };
    let vv = g.voxel_volume().0;
    if (c.sizes[cavity as usize - 1] as f64 * vv) < 1000.0 {
        return Err(PrepError::NoCavity {
            threshold: params.hu_threshold,
        });
    }
    let mut keep = c.select(|l, _| l == cavity);
    if params.restore_mm > 0.0 {
        // Give back the removed air within `restore_mm` of the cavity: the growth
        // only has to cut the thin channels between the outside and the
        // nostrils; where it bit into the vestibule it is undone here.
        let near = morph::dilate(&keep, spacing(&g), params.restore_mm);
        Zip::from(&mut keep)
            .and(&near)
            .and(&grown)
            .and(&outside)
            .and(&air)
            .for_each(|k, &n, &gr, &o, &a| {
                if n && gr && a && !o {
                    *k = true;
                }
            });
    }
    let kept_voxels = keep.iter().filter(|k| **k).count();
    Ok((
        AirwayMask::unsided(&keep, g),
        CtAirReport {
            air_voxels,
            removed_voxels,
            kept_voxels,
            anterior_face: face,
        },
    ))
}

/// What [`drop_chambers`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct ChamberReport {
    /// Chambers dropped.
    pub chambers: usize,
    /// Voxels in the mask before.
    pub before_voxels: usize,
    /// Voxels in the mask after.
    pub kept_voxels: usize,
    /// Voxels of the mask inside the removed (grown) chambers.
    pub removed_voxels: usize,
    /// The largest piece (voxels) that fell off with the chambers: air
    /// neither removed nor kept (the chambers' corners, cells behind them).
    pub largest_severed_voxels: usize,
    /// Voxels of ethmoid cells dropped after the chambers
    /// ([`super::islands`], by [`crate::align::ct::drop_sinuses`]; 0 here).
    pub island_voxels: usize,
}

/// Drops the air chambers that hang off the nasal airway behind a narrow
/// neck — the paranasal sinuses behind their ostia — from an airway mask
/// (the `drop_sinuses` option of the CT mask).
///
/// A ball of diameter `sinus_neck_mm` (6 mm) fits in a sinus but cannot
/// pass its ostium (a few mm), nor most of the nasal passages (slits of
/// 1–4 mm). With the exact EDT of the mask's complement: the **cores**
/// (centres of those balls, EDT ≥ radius) fall apart into separate 26-connected
/// components, one per room. The component nearest `seed` (LPS mm; the
/// pipeline gives the choana, whose room is the nasopharynx, joined to the
/// cavities by the wide choanae) is the airway's own and is kept, and so
/// are cores smaller than `sinus_min_core_mm3` (wide spots of the vestibule
/// and the cavity, which are not behind an ostium but between two slits).
/// Every other core is a chamber: its balls (the opening of the chamber) grown
/// by `sinus_growth_mm` are removed, and of the rest the 6-connected
/// component holding most of the seed room is kept (the chambers' corners
/// and ostium mouths fall off with the other pieces).
///
/// Measured on the 9 NasalSeg CT cases (`examples/ct_extra_air.rs`, cores at
/// 6 mm): the maxillary sinuses' cores are separate components holding only
/// label 1 or 2, the sphenoid's only unlabelled air, the nasopharynx's label 5
/// (and a little of 3/4); wide spots of the cavity are 50–420 mm³.
pub fn drop_chambers(
    mask: &AirwayMask,
    seed: nalgebra::Vector3<f64>,
    params: &MaskParams,
) -> Result<(AirwayMask, ChamberReport), PrepError> {
    params.validate()?;
    let g = mask.classes.geometry;
    let sp = spacing(&g);
    let air = mask.airway();
    let before_voxels = air.iter().filter(|a| **a).count();
    let r = 0.5 * params.sinus_neck_mm;
    let d2 = super::edt::squared_edt(&air.mapv(|a| !a), sp);
    let core = d2.mapv(|d| d >= r * r);
    let c = components::label(&core, Connectivity::TwentySix);
    // The core component nearest the seed.
    let mut best = (f64::INFINITY, 0u32);
    for ((i, j, k), &l) in c.labels.indexed_iter() {
        if l != 0 {
            let p = g
                .index_to_world(nalgebra::Vector3::new(i as f64, j as f64, k as f64))
                .mm;
            let dd = (p - seed).norm_squared();
            if dd < best.0 {
                best = (dd, l);
            }
        }
    }
    let own = best.1;
    let vv = g.voxel_volume().0;
    let is_chamber: Vec<bool> = (0..c.sizes.len())
        .map(|i| i as u32 + 1 != own && c.sizes[i] as f64 * vv >= params.sinus_min_core_mm3)
        .collect();
    let chambers = is_chamber.iter().filter(|c| **c).count();
    if chambers == 0 {
        return Ok((
            mask.clone(),
            ChamberReport {
                chambers,
                before_voxels,
                kept_voxels: before_voxels,
                removed_voxels: 0,
                largest_severed_voxels: 0,
                island_voxels: 0,
            },
        ));
    }
    let chamber_cores = c.labels.mapv(|l| l != 0 && is_chamber[l as usize - 1]);
    let removed = morph::dilate(&chamber_cores, sp, r + params.sinus_growth_mm);
    let mut rest = air.clone();
    Zip::from(&mut rest)
        .and(&removed)
        .for_each(|a, &x| *a &= !x);
    let rc = components::label(&rest, Connectivity::Six);
    let mut hits = vec![0usize; rc.sizes.len()];
    for (&l, &cl) in rc.labels.iter().zip(c.labels.iter()) {
        if l != 0 && cl == own && own != 0 {
            hits[l as usize - 1] += 1;
        }
    }
    let keep_label = match hits.iter().enumerate().max_by_key(|(_, h)| **h) {
        Some((i, &h)) if h > 0 => Some(i as u32 + 1),
        _ => rc.largest(),
    };
    let Some(keep_label) = keep_label else {
        return Err(PrepError::NoCavity {
            threshold: params.hu_threshold,
        });
    };
    let mut data = mask.classes.data.clone();
    Zip::from(&mut data).and(&rc.labels).for_each(|v, &l| {
        if l != keep_label {
            *v = 0;
        }
    });
    let kept_voxels = data.iter().filter(|v| **v != 0).count();
    let removed_voxels = before_voxels - rest.iter().filter(|a| **a).count();
    let largest_severed_voxels = rc
        .sizes
        .iter()
        .enumerate()
        .filter(|(i, _)| *i as u32 + 1 != keep_label)
        .map(|(_, n)| *n)
        .max()
        .unwrap_or(0);
    Ok((
        AirwayMask {
            classes: Volume { data, geometry: g },
        },
        ChamberReport {
            chambers,
            before_voxels,
            kept_voxels,
            removed_voxels,
            largest_severed_voxels,
            island_voxels: 0,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::s;

    /// A corridor (the nasal passage, 3 × 3 mm) from a wide spot (8 mm
    /// cube) to a room at its end (the nasopharynx, 16 mm cube, the seed's),
    /// and a sinus (16 mm cube) joined to the corridor by a 2 × 2 mm neck.
    #[test]
    fn a_sinus_behind_a_neck_is_dropped_and_the_passage_kept() {
        let mut air = Array3::from_elem((60, 70, 40), false);
        air.slice_mut(s![28..31, 2..50, 10..13]).fill(true); // corridor
        air.slice_mut(s![26..34, 10..18, 8..16]).fill(true); // wide spot
        air.slice_mut(s![22..38, 48..64, 4..20]).fill(true); // nasopharynx
        air.slice_mut(s![31..40, 27..29, 11..13]).fill(true); // neck
        air.slice_mut(s![40..56, 20..36, 10..26]).fill(true); // sinus
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let m = AirwayMask::unsided(&air, g);
        let seed = nalgebra::Vector3::new(30.0, 56.0, 12.0);
        let (d, r) = drop_chambers(&m, seed, &MaskParams::default()).unwrap();
        assert_eq!(r.chambers, 1);
        let kept = d.airway();
        let sinus = kept.slice(s![40..56, 20..36, 10..26]);
        assert_eq!(sinus.iter().filter(|v| **v).count(), 0, "sinus dropped");
        // Everything but the sinus and the neck's far end is kept.
        let mut rest = air.clone();
        rest.slice_mut(s![31..56, 20..36, 10..26]).fill(false);
        let lost = rest
            .iter()
            .zip(kept.iter())
            .filter(|(a, k)| **a && !**k)
            .count();
        assert_eq!(lost, 0, "passage, wide spot and nasopharynx kept");
        // The neck is cut within r + growth = 4 mm of the sinus core (x ≥ 42,
        // z ≥ 13): its last voxels go with the sinus, the rest stays.
        assert!(kept[[37, 27, 11]] && !kept[[39, 27, 11]]);
        let lost = r.before_voxels - r.kept_voxels;
        assert!(
            (16 * 16 * 16 + 1..=16 * 16 * 16 + 8).contains(&lost),
            "{lost}"
        );
        // An 8 mm duct from the sinus to the nasopharynx passes the 6 mm
        // ball: one room, nothing dropped.
        let mut wide = air.clone();
        wide.slice_mut(s![36..44, 30..56, 10..18]).fill(true);
        let m = AirwayMask::unsided(&wide, g);
        let (w, r) = drop_chambers(&m, seed, &MaskParams::default()).unwrap();
        assert_eq!(r.chambers, 0);
        assert_eq!(w, m);
    }
}
