//! Scores of the CT air extraction against a label map of the same case
//! (issue acceptance metrics; used by tests, `examples/ct_air_removal.rs` and
//! `examples/ct_extra_air.rs`).

use super::edt::edt;
use super::mask::{AirwayMask, MaskParams};
use crate::volume::Volume;

/// Kept and removed shares of one case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CtScore {
    /// Share of label 3+4 voxels that are air at the threshold and lie in the mask.
    pub kept: f64,
    /// Share removed of the air voxels farther than 3 mm from labels 1–5 in the
    /// 30 most anterior coronal index planes (smallest LPS y).
    pub removed: f64,
}

/// Scores `mask` (from `ct`) against `labels` (NasalSeg: 3, 4 cavities; 1–5 all).
pub fn score_ct_case(
    ct: &Volume<f32>,
    labels: &Volume<i32>,
    mask: &AirwayMask,
    params: &MaskParams,
) -> CtScore {
    let air = ct.data.mapv(|hu| f64::from(hu) < params.hu_threshold);
    let in_mask = mask.airway();
    let (mut cav, mut cav_kept) = (0usize, 0usize);
    for ((&l, &a), &m) in labels.data.iter().zip(air.iter()).zip(in_mask.iter()) {
        if (l == params.labels.right || l == params.labels.left) && a {
            cav += 1;
            cav_kept += usize::from(m);
        }
    }
    let any_label = labels.data.mapv(|l| (1..=5).contains(&l));
    let s = labels.geometry.spacing();
    let dist = edt(&any_label, [s[0].0, s[1].0, s[2].0]);
    // Coronal planes are planes of constant LPS y index: the axis most aligned with y.
    let g = &labels.geometry;
    let axis = (0..3)
        .max_by(|&a, &b| {
            let ya = (g.directions.column(a)[1] / g.directions.column(a).norm()).abs();
            let yb = (g.directions.column(b)[1] / g.directions.column(b).norm()).abs();
            ya.total_cmp(&yb)
        })
        .unwrap();
    let n = labels.data.shape()[axis];
    let increasing_y_posterior = g.directions.column(axis)[1] > 0.0;
    let anterior = |idx: usize| {
        if increasing_y_posterior {
            idx < 30
        } else {
            idx + 30 >= n
        }
    };
    let (mut far, mut far_removed) = (0usize, 0usize);
    for ((idx, &a), (&d, &m)) in air.indexed_iter().zip(dist.iter().zip(in_mask.iter())) {
        let i = [idx.0, idx.1, idx.2][axis];
        if a && d > 3.0 && anterior(i) {
            far += 1;
            far_removed += usize::from(!m);
        }
    }
    CtScore {
        kept: cav_kept as f64 / cav.max(1) as f64,
        removed: far_removed as f64 / far.max(1) as f64,
    }
}

/// Scores of the `drop_sinuses` option against a NasalSeg label map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinusScore {
    /// Share of the label 3+4 voxels that are air at the threshold and lie
    /// in the mask.
    pub kept: f64,
    /// Share of the label 1+2 (maxillary sinus) air voxels not in the mask.
    pub removed_sinus: f64,
    /// Air in the mask that the labels do not hold as airway, mm³: voxels of
    /// labels 1/2 and unlabelled voxels farther than 2 mm from labels 3–5
    /// (nearer: partial volume and the threshold, not extra anatomy).
    pub extra_mm3: f64,
}

/// Scores `mask` (from `ct`) against `labels` (NasalSeg: 1, 2 maxillary
/// sinuses, 3, 4 cavities, 5 nasopharynx).
pub fn score_sinus_case(
    ct: &Volume<f32>,
    labels: &Volume<i32>,
    mask: &AirwayMask,
    params: &MaskParams,
) -> SinusScore {
    let air = ct.data.mapv(|hu| f64::from(hu) < params.hu_threshold);
    let in_mask = mask.airway();
    let s = labels.geometry.spacing();
    let dist = edt(
        &labels.data.mapv(|l| (3..=5).contains(&l)),
        [s[0].0, s[1].0, s[2].0],
    );
    let (mut cav, mut cav_kept, mut sin, mut sin_kept, mut extra) = (0usize, 0, 0, 0, 0);
    for (((&l, &a), &m), &d) in labels
        .data
        .iter()
        .zip(air.iter())
        .zip(in_mask.iter())
        .zip(dist.iter())
    {
        let m = usize::from(m);
        match l {
            3 | 4 if a => {
                cav += 1;
                cav_kept += m;
            }
            1 | 2 => {
                if a {
                    sin += 1;
                    sin_kept += m;
                }
                extra += m;
            }
            0 if d > 2.0 => extra += m,
            _ => {}
        }
    }
    SinusScore {
        kept: cav_kept as f64 / cav.max(1) as f64,
        removed_sinus: 1.0 - sin_kept as f64 / sin.max(1) as f64,
        extra_mm3: extra as f64 * labels.geometry.voxel_volume().0,
    }
}
