//! Landmarks from a CT: the septum plane from the CT air mask ([`super::air`]),
//! the choana by tracking the cavities ([`super::track`]), AMS from bone.
//!
//! **AMS from bone** (the paper places it by hand on the bone): the tip of the
//! anterior nasal spine is the most anterior bone of the maxilla at the level
//! of the nasal floor on the midline. On the mid-sagittal plane the CT is
//! sampled on a 0.5 mm (a, h) lattice, each pixel the largest HU over lateral
//! offsets −1.5…1.5 mm (the spine is a few mm wide and the septum may bend),
//! bone = HU ≥ [`BONE_HU`]. An anchor on the air floor fixes the search
//! window: heights from 8 mm below to 8 mm above it (below lie the incisor
//! roots), anteriority from 15 mm behind to 15 mm in front of it. The
//! anchors, tried in turn until one finds bone: the label surrogate
//! ([`ams::floor_end_head_frame`], the top of the step down into the
//! vestibule) of the tracked cavities, then the front of the trough under
//! the vestibule ([`ams::trough_front`]) of the tracked cavities and of
//! the air split by the plane. Within the window the bone component
//! (8-connected) that reaches 5 mm or more behind the anchor — the palate under
//! the nasal floor — is taken, and AMS is its most anterior pixel (the top
//! of that most anterior column: the spine's upper edge, at the floor level).

use super::AlignError;
use super::air;
use super::ams::{self, PlaneAxes};
use super::landmarks::{Landmarks, Plane, lm_check};
use crate::frame::LpsPoint;
use crate::prep::{AirwayClass, AirwayMask};
use crate::volume::Volume;
use nalgebra::Vector3;

/// `ams = "floor"`: the head-frame AMS ([`ams::floor_end_head_frame`]) of
/// the tracked cavities is taken only when it lies within this distance
/// (mm) of the scanner-frame one ([`ams::floor_end`]); farther, the
/// iteration has run away (air outside the vestibule tilts the choana → AMS
/// axis, the tilted axis makes that air the "flat floor": NasalSeg P074,
/// 17 mm from the scanner-frame point and 12 mm from the label AMS, against
/// 1–3 mm between the two frames on the other 8 CT cases) and the
/// scanner-frame point is kept (5.8 mm from the label AMS on P074).
/// Session 17: on P092 the head-frame point moves 8.5 mm and is the better
/// one (2.2 mm from the label AMS, the kept scanner point 6.3 mm); with 10
/// mm P092 takes it but P074's runaway stays under the limit too (9.3 mm
/// from the label AMS) and the aligned-median proxy of
/// `examples/ct_vs_labels.rs` falls from 0.795 to 0.788; the scanner-frame
/// point always (0 mm) brings P001, P016 and P119 within 1.3 mm but moves
/// P029, P044 and P105 away (proxy 0.785). So 5 mm stays.
pub const HEAD_FRAME_MAX_MOVE_MM: f64 = 5.0;

/// `ams = "floor"`: a straight line of air at or below this HU ahead of a
/// voxel (towards the face) is the air in front of the face
/// ([`without_front_sight`]).
pub const OUTSIDE_AIR_HU: f32 = -800.0;

/// `ams = "floor"`: voxels at or above this HU (soft tissue, bone) block
/// the line of sight of [`without_front_sight`].
pub const SIGHT_BLOCK_HU: f32 = -400.0;

/// The tracked `cavities` without the voxels that see the air in front of
/// the face straight ahead: marching along the scan's anterior–posterior
/// axis from its anterior face, a voxel of `mask` is dropped while the run
/// of air in front of it (mask voxels, and voxels off the mask below
/// [`OUTSIDE_AIR_HU`]: the removed outside air) reaches the face of the
/// volume or outside air, unbroken by tissue (≥ [`SIGHT_BLOCK_HU`]). The
/// vestibule lies behind the tip of the nose and keeps its floor; the air
/// left under the nostrils in front of the upper lip, which the opening's
/// ball does not reach (NasalSeg P044: 25 mm below the label floor, the
/// floor end — and AMS — dropped to it), does not. Measured on the 9
/// NasalSeg CT cases (`examples/ct_vs_labels.rs`): the `ams = "floor"` AMS
/// lies 0.5–6.2 mm from the label AMS (was 0.6–24.8 mm); the rule drops
/// 210–1380 label 3+4 voxels (the nostrils' front rims) and 320–4680 others.
pub fn without_front_sight(
    ct: &Volume<f32>,
    mask: &AirwayMask,
    cavities: &AirwayMask,
) -> AirwayMask {
    let g = mask.classes.geometry;
    let (ax, sign) = super::track::ap_axis(&g);
    let mut out = cavities.classes.data.clone();
    let dims = out.dim();
    let n = [dims.0, dims.1, dims.2];
    let others: Vec<usize> = (0..3).filter(|k| *k != ax).collect();
    for a in 0..n[others[0]] {
        for b in 0..n[others[1]] {
            let mut sees = true; // the face of the volume counts as outside
            for step in 0..n[ax] {
                let t = if sign > 0.0 { step } else { n[ax] - 1 - step };
                let mut idx = [0usize; 3];
                idx[ax] = t;
                idx[others[0]] = a;
                idx[others[1]] = b;
                let hu = ct.data[idx];
                if mask.classes.data[idx] != 0 {
                    if sees {
                        out[idx] = 0;
                    }
                } else if hu <= OUTSIDE_AIR_HU {
                    sees = true;
                } else if hu >= SIGHT_BLOCK_HU {
                    sees = false;
                }
            }
        }
    }
    AirwayMask {
        classes: Volume {
            data: out,
            geometry: g,
        },
    }
}

/// Bone threshold (HU) for the spine.
pub const BONE_HU: f64 = 250.0;

/// Trilinear HU at an LPS point (−1024 outside).
fn hu_at(ct: &Volume<f32>, p: &Vector3<f64>) -> f64 {
    let f = ct.geometry.world_to_index(&LpsPoint::from_vector(*p));
    let (n0, n1, n2) = ct.data.dim();
    let n = [n0 as isize, n1 as isize, n2 as isize];
    let b = [f.x.floor(), f.y.floor(), f.z.floor()];
    let t = [f.x - b[0], f.y - b[1], f.z - b[2]];
    let mut s = 0.0;
    for c in 0..8usize {
        let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
        let idx = [
            b[0] as isize + o[0] as isize,
            b[1] as isize + o[1] as isize,
            b[2] as isize + o[2] as isize,
        ];
        let v = if (0..3).any(|k| idx[k] < 0 || idx[k] >= n[k]) {
            -1024.0
        } else {
            f64::from(ct.data[[idx[0] as usize, idx[1] as usize, idx[2] as usize]])
        };
        let mut w = 1.0;
        for k in 0..3 {
            w *= if o[k] == 1 { t[k] } else { 1.0 - t[k] };
        }
        s += w * v;
    }
    s
}

/// AMS from bone near the floor end `(a0, h0)` of the plane `axes`.
pub fn ams_from_bone(ct: &Volume<f32>, axes: &PlaneAxes, a0: f64, h0: f64) -> Option<Vector3<f64>> {
    let step = 0.5;
    let (na, nh) = (61usize, 33usize); // a0 − 15 … a0 + 15, h0 − 8 … h0 + 8
    let a_of = |ia: usize| a0 - 15.0 + ia as f64 * step;
    let h_of = |ih: usize| h0 - 8.0 + ih as f64 * step;
    let mut bone = vec![false; na * nh];
    for ia in 0..na {
        for ih in 0..nh {
            let mut m = f64::NEG_INFINITY;
            for iu in -3..=3 {
                m = m.max(hu_at(ct, &axes.at(a_of(ia), h_of(ih), 0.5 * iu as f64)));
            }
            bone[ia * nh + ih] = m >= BONE_HU;
        }
    }
    // 8-connected components.
    let mut lab = vec![0u32; na * nh];
    let mut next = 0u32;
    let mut palate = Vec::new();
    for start in 0..na * nh {
        if !bone[start] || lab[start] != 0 {
            continue;
        }
        next += 1;
        let mut stack = vec![start];
        lab[start] = next;
        let mut reaches_back = false;
        while let Some(p) = stack.pop() {
            let (ia, ih) = (p / nh, p % nh);
            reaches_back |= a_of(ia) <= a0 - 5.0;
            for da in -1i64..=1 {
                for dh in -1i64..=1 {
                    let (x, y) = (ia as i64 + da, ih as i64 + dh);
                    if x < 0 || y < 0 || x >= na as i64 || y >= nh as i64 {
                        continue;
                    }
                    let q = x as usize * nh + y as usize;
                    if bone[q] && lab[q] == 0 {
                        lab[q] = next;
                        stack.push(q);
                    }
                }
            }
        }
        if reaches_back {
            palate.push(next);
        }
    }
    // Most anterior column holding palate bone.
    for ia in (0..na).rev() {
        let hs: Vec<f64> = (0..nh)
            .filter(|&ih| palate.contains(&lab[ia * nh + ih]))
            .map(h_of)
            .collect();
        if !hs.is_empty() {
            let h = hs.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x));
            return Some(axes.at(a_of(ia), h, 0.0));
        }
    }
    None
}

/// Landmarks of a CT whose air mask is `mask` (from [`crate::prep::mask::from_ct`]).
///
/// The choana comes from tracking the two cavities through the coronal
/// planes ([`super::track`]): on the 9 NasalSeg CT cases it lies 1.9–4.4 mm
/// from the label path's choana of the same case (the mid-sagittal section
/// rule of [`air::choana`], kept as the fallback, was 7–45 mm off on 4 of
/// them: the oral cavity and a deviated septum reach the section). The bone
/// search window is anchored at the floor end of the tracked cavities, or,
/// where tracking fails or no palate bone lies there, of the air split by
/// the plane (which air in front of the upper lip can pull down, NasalSeg P044).
pub fn from_ct(ct: &Volume<f32>, mask: &AirwayMask) -> Result<Landmarks, AlignError> {
    from_ct_with(ct, mask, CtAms::Bone)
}

/// Where the AMS of a CT comes from.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum CtAms {
    /// From bone: the front tip of the palate at the nasal floor ([`ams_from_bone`]).
    #[default]
    #[value(help = "the front tip of the palate at the nasal floor")]
    Bone,
    /// The label path's surrogate ([`ams::floor_end_head_frame`]) on the tracked cavities:
    /// the anterior end of the flat air floor, 8–17 mm in front of the bone
    /// AMS on the NasalSeg CT cases. For comparing a CT study with a label
    /// study of the same cases in the same frame. The head-frame iteration is
    /// kept only within [`HEAD_FRAME_MAX_MOVE_MM`] of the scanner-frame point.
    #[value(
        help = "the label path's surrogate: the front end of the tracked cavities' flat air floor"
    )]
    Floor,
}

/// The `drop_sinuses` option: the CT air mask without the air chambers
/// behind narrow necks ([`crate::prep::mask::drop_chambers`]: the maxillary
/// and sphenoid sinuses), the room kept being the one nearest the choana of
/// the undropped mask ([`air::plane_and_choana`]: the nasopharynx), and then
/// without the ethmoid cells ([`crate::prep::islands`]; skipped when no
/// septum plane is found). Once the landmarks are found on its result,
/// [`finish_sinus_drop`] does the rest.
pub fn drop_sinuses(
    mask: &AirwayMask,
    params: &crate::prep::MaskParams,
) -> Result<(AirwayMask, crate::prep::mask::ChamberReport), crate::prep::PrepError> {
    let choana = match air::plane_and_choana(mask) {
        Ok((_, _, ch, _)) => ch,
        // Without a choana the room nearest the centre of the air is kept.
        Err(_) => {
            let g = mask.classes.geometry;
            let (mut s, mut n) = (Vector3::zeros(), 0.0f64);
            for ((i, j, k), &v) in mask.classes.data.indexed_iter() {
                if v != 0 {
                    s += g
                        .index_to_world(Vector3::new(i as f64, j as f64, k as f64))
                        .mm;
                    n += 1.0;
                }
            }
            s / n.max(1.0)
        }
    };
    let (m, mut report) = crate::prep::mask::drop_chambers(mask, choana, params)?;
    // Then the ethmoid cells, sides told apart by the septum plane of what is left.
    match air::plane(&m) {
        Ok((point, normal)) => {
            let (m, n) = crate::prep::islands::drop_islands_above(
                &m,
                point,
                normal,
                crate::prep::islands::ISLAND_RISE_MM,
            );
            report.island_voxels = n;
            report.kept_voxels -= n;
            Ok((m, report))
        }
        Err(_) => Ok((m, report)),
    }
}

/// The roof step of [`finish_sinus_drop`], once the landmarks are known:
/// the ethmoid cells that join the meatus inside a coronal plane
/// ([`crate::prep::islands::drop_roof_cells`], in front of `lm`'s choana,
/// sides by its mid-sagittal plane); also the voxels dropped. The landmarks
/// are found before it: on P074 and P016 the cut roof moved the tracked
/// choana 33 mm and the AMS 10 mm.
pub fn drop_roof_cells(mask: &AirwayMask, lm: &Landmarks) -> (AirwayMask, usize) {
    let pl = &lm.midsagittal;
    let normal = Vector3::from(pl.normal).normalize();
    crate::prep::islands::drop_roof_cells(
        mask,
        Vector3::from(pl.point),
        normal,
        Vector3::from(lm.choana),
        crate::prep::islands::ROOF_RISE_MM,
        crate::prep::islands::ROOF_LATERAL_MM,
    )
}

/// The rest of the `drop_sinuses` option once the landmarks `lm` are known
/// (found on the mask of [`drop_sinuses`]): the air of the mouth
/// ([`crate::prep::oral`]: under the palate, reached from the choana only
/// the way round through the oropharynx, and between lip and teeth below
/// the nostrils), the cells under the roof
/// ([`drop_roof_cells`]), then the growth into thin slits of `ct`
/// ([`crate::prep::slits`], after the landmarks: grown before them it moved
/// the AMS of P001 from 4.2 to 6.5 mm off the label AMS and the study's
/// Dice fell from 0.800 to 0.794), and last the high cells that are pieces
/// of their own in a coronal plane ([`drop_high_islands`]); unsided. Also
/// the voxels dropped as mouth air, as roof cells, as high cells, and added.
pub fn finish_sinus_drop(
    mask: &AirwayMask,
    ct: &Volume<f32>,
    lm: &Landmarks,
) -> (AirwayMask, SinusFinish) {
    let (m, oral) = crate::prep::oral::drop_oral_air(
        mask,
        Vector3::from(lm.ams),
        Vector3::from(lm.choana),
        Vector3::from(lm.midsagittal.normal),
        &crate::prep::oral::OralParams::default(),
    );
    let (m, roof) = drop_roof_cells(&m, lm);
    let (m, added) = crate::prep::slits::grow_into_slits(
        &m,
        ct,
        &crate::prep::slits::SlitParams::default(),
        crate::prep::slits::unsided,
    );
    let (m, high) = drop_high_islands(&m, lm);
    (
        m,
        SinusFinish {
            oral,
            roof,
            added,
            high,
        },
    )
}

/// The last step of [`finish_sinus_drop`]: the ethmoid cells that are
/// pieces of their own in a coronal plane, wholly high (16 mm above the AMS,
/// normalised) and off the septum (2 mm), between AMS and choana
/// ([`crate::prep::islands::drop_high_islands`]); also the voxels dropped.
/// Nothing is dropped when the landmarks give no frame.
pub fn drop_high_islands(mask: &AirwayMask, lm: &Landmarks) -> (AirwayMask, usize) {
    use crate::align::transform::{Alignment, NORMALISED_AMS_CHOANA_MM};
    let Ok(frame) = Alignment::from_landmarks(lm, NORMALISED_AMS_CHOANA_MM) else {
        return (mask.clone(), 0);
    };
    let pl = &lm.midsagittal;
    crate::prep::islands::drop_high_islands(
        mask,
        |p| {
            frame
                .to_normalised(&crate::frame::LpsPoint::from_vector(p))
                .mm
        },
        Vector3::from(pl.point),
        Vector3::from(pl.normal).normalize(),
        [0.0, NORMALISED_AMS_CHOANA_MM],
        crate::prep::islands::HIGH_ISLAND_RISE_MM,
        crate::prep::islands::HIGH_ISLAND_LATERAL_MM,
    )
}

/// What [`finish_sinus_drop`] changed, in voxels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SinusFinish {
    /// Dropped as the mouth's air.
    pub oral: usize,
    /// Dropped as ethmoid cells under the roof.
    pub roof: usize,
    /// Added by the growth into thin slits.
    pub added: usize,
    /// Dropped as ethmoid cells, pieces of their own high in a coronal plane.
    pub high: usize,
}

/// [`from_ct`] with the AMS taken as `ams` says.
pub fn from_ct_with(
    ct: &Volume<f32>,
    mask: &AirwayMask,
    ams_from: CtAms,
) -> Result<Landmarks, AlignError> {
    let (c, n, ch, tracked) = air::plane_and_choana(mask)?;
    let axes = PlaneAxes::new(c, n);
    let sided = air::split_by_plane(mask, c, n);
    let mut anchors = Vec::new();
    let mut head_frame = None;
    if let Some(t) = &tracked {
        let cavities = AirwayMask {
            classes: Volume {
                data: t.classes.mapv(|v| {
                    if v == AirwayClass::Nasopharynx as u8 {
                        0
                    } else {
                        v
                    }
                }),
                geometry: mask.classes.geometry,
            },
        };
        anchors.push(ams::floor_end_head_frame(&cavities, &axes, &ch));
        anchors.push(ams::trough_front(&cavities, &axes));
        if ams_from == CtAms::Floor {
            let inside = without_front_sight(ct, mask, &cavities);
            let rule = ams::StepRule::CT;
            let scanner = ams::floor_end_with(&inside, &axes, &rule);
            head_frame = match (
                ams::floor_end_head_frame_with(&inside, &axes, &ch, &rule),
                scanner,
            ) {
                (Some(h), Some(s)) if (h - s).norm() > HEAD_FRAME_MAX_MOVE_MM => Some(s),
                (h, _) => h,
            };
        }
    }
    anchors.push(ams::trough_front(&sided, &axes));
    let anchors: Vec<Vector3<f64>> = anchors.into_iter().flatten().collect();
    if anchors.is_empty() {
        return Err(AlignError::Missing("anterior nasal floor"));
    }
    let ams = match ams_from {
        CtAms::Floor => head_frame.unwrap_or(anchors[0]),
        CtAms::Bone => anchors
            .iter()
            .find_map(|k| ams_from_bone(ct, &axes, axes.ant.dot(k), axes.sup.dot(k)))
            .ok_or(AlignError::Missing(
                "bone (≥ 250 HU) at the anterior nasal floor on the midline",
            ))?,
    };
    let lm = Landmarks {
        ams: [ams.x, ams.y, ams.z],
        choana: [ch.x, ch.y, ch.z],
        midsagittal: Plane {
            point: [c.x, c.y, c.z],
            normal: [n.x, n.y, n.z],
        },
    };
    lm_check(&lm)?;
    Ok(lm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Geometry;
    use ndarray::{Array3, s};

    /// In front of the face (y < 5) air at −1000 HU, tissue behind it; a
    /// vestibule (air at −900 HU, y 10–19) behind 5 mm of tissue (the tip of
    /// the nose), and below it a channel of air reaching the outside air
    /// straight ahead (y 5–19, z 0–3: under the nostril, before the lip).
    #[test]
    fn air_that_sees_the_outside_straight_ahead_is_dropped() {
        let mut hu = Array3::from_elem((10, 30, 20), 40.0f32);
        hu.slice_mut(s![.., 0..5, ..]).fill(-1000.0);
        let mut air = Array3::from_elem((10, 30, 20), false);
        air.slice_mut(s![2..8, 10..20, 5..15]).fill(true);
        air.slice_mut(s![2..8, 5..20, 0..4]).fill(true);
        hu.zip_mut_with(&air, |h, &a| {
            if a {
                *h = -900.0;
            }
        });
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let mask = AirwayMask::unsided(&air, g);
        let cavities = AirwayMask {
            classes: Volume {
                data: air.mapv(|a| if a { AirwayClass::Right as u8 } else { 0 }),
                geometry: g,
            },
        };
        let ct = Volume {
            data: hu,
            geometry: g,
        };
        let kept = without_front_sight(&ct, &mask, &cavities).classes.data;
        let n = |r: ndarray::ArrayView3<u8>| r.iter().filter(|v| **v != 0).count();
        assert_eq!(
            n(kept.slice(s![.., .., 5..15])),
            6 * 10 * 10,
            "vestibule kept"
        );
        assert_eq!(n(kept.slice(s![.., .., 0..4])), 0, "channel dropped");
    }
}
