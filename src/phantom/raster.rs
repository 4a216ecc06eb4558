//! Voxelisation of a [`Model`] into label volumes on an axis-aligned LPS grid.
//!
//! A voxel is airway when the model's signed distance at its centre is
//! negative. The distance is exact per section and interpolated linearly in
//! y between neighbouring sections (0.25 mm apart), so the surface is smooth
//! and no tube thinner than a voxel disappears between sections: every tube
//! is at least 1.5 mm across ([`super::model::MIN_RADIUS_MM`]), the coarsest
//! voxel axis 1.5 mm.
//!
//! Two volumes on the same grid:
//! * the segmentation, NasalSeg convention: 3 right cavity, 4 left cavity,
//!   5 nasopharynx (aligned y ≥ L), 0 elsewhere;
//! * the passage labels [`passage_code`]: `10·side + passage`, side 1 right,
//!   2 left, 3 common (nasopharynx); passage 1 inferior, 2 middle,
//!   3 superior, 4 common. The label of an airway voxel is the role of the
//!   tube attaining the smallest signed distance (the tube the voxel lies
//!   deepest in — see [`super::truth`] for why this is the paper's growth
//!   rule on the analytic skeleton), or `common` when the nearest section
//!   has no main branch point on that side.

use super::model::{Model, NP_SLOT, Passage, Side, slot_role};
use crate::volume::{Geometry, Volume};
use nalgebra::Vector3;

/// Segmentation label of the right cavity.
pub const RIGHT_CAVITY: u8 = 3;
/// Segmentation label of the left cavity.
pub const LEFT_CAVITY: u8 = 4;
/// Segmentation label of the nasopharynx.
pub const NASOPHARYNX: u8 = 5;
/// Passage code of the nasopharynx (side common, passage common).
pub const NASOPHARYNX_PASSAGE: u8 = 34;

/// Passage code `10·side + passage` of a cavity voxel.
pub fn passage_code(side: Side, passage: Passage) -> u8 {
    let s = match side {
        Side::Right => 1,
        Side::Left => 2,
    };
    let p = match passage {
        Passage::Inferior => 1,
        Passage::Middle => 2,
        Passage::Superior => 3,
        Passage::Common => 4,
    };
    10 * s + p
}

/// Name of a passage code (`right inferior`, …, `common common`).
pub fn passage_name(code: u8) -> Option<&'static str> {
    Some(match code {
        11 => "right inferior",
        12 => "right middle",
        13 => "right superior",
        14 => "right common",
        21 => "left inferior",
        22 => "left middle",
        23 => "left superior",
        24 => "left common",
        34 => "common common",
        _ => return None,
    })
}

/// Every passage code in use.
pub const PASSAGE_CODES: [u8; 9] = [11, 12, 13, 14, 21, 22, 23, 24, 34];

/// The voxelised subject.
#[derive(Debug, Clone)]
pub struct Rasters {
    /// NasalSeg labels 3/4/5.
    pub seg: Volume<u8>,
    /// Passage codes.
    pub passages: Volume<u8>,
}

/// The axis-aligned LPS grid holding the posed model with a 3 mm margin;
/// the origin is a multiple of the spacing.
pub fn grid_for(model: &Model, spacing: [f64; 3]) -> (Geometry, [usize; 3]) {
    let (lo, hi) = model.bounds();
    let pose = &model.subject.pose;
    let mut plo = [f64::INFINITY; 3];
    let mut phi = [f64::NEG_INFINITY; 3];
    for c in 0..8 {
        let a = Vector3::new(
            if c & 1 == 0 { lo[0] } else { hi[0] },
            if c & 2 == 0 { lo[1] } else { hi[1] },
            if c & 4 == 0 { lo[2] } else { hi[2] },
        );
        let p = pose.to_lps(a);
        for k in 0..3 {
            plo[k] = plo[k].min(p[k]);
            phi[k] = phi[k].max(p[k]);
        }
    }
    let margin = 3.0;
    let mut origin = [0.0; 3];
    let mut sizes = [0usize; 3];
    for k in 0..3 {
        let o = ((plo[k] - margin) / spacing[k]).floor();
        origin[k] = o * spacing[k];
        sizes[k] = (((phi[k] + margin) / spacing[k]).ceil() - o) as usize + 1;
    }
    let g = Geometry::from_spacing(spacing, origin).expect("positive spacing");
    (g, sizes)
}

/// Voxelises a model on its own grid ([`grid_for`]).
pub fn voxelise(model: &Model, spacing: [f64; 3]) -> Rasters {
    let (g, sizes) = grid_for(model, spacing);
    voxelise_on(model, g, sizes)
}

/// Voxelises a model on a given axis-aligned grid.
pub fn voxelise_on(model: &Model, g: Geometry, sizes: [usize; 3]) -> Rasters {
    let n = sizes[0] * sizes[1] * sizes[2];
    let mut seg = vec![0u8; n];
    let mut pas = vec![0u8; n];
    let pose = &model.subject.pose;
    let l = model.length();
    let rt = pose.rotation.transpose();
    let mut idx = 0;
    for k in 0..sizes[2] {
        for j in 0..sizes[1] {
            // Aligned coordinates are affine in i: a(i) = a0 + i·da.
            let p0 = g.origin + g.directions * Vector3::new(0.0, j as f64, k as f64);
            let a0 = rt * (p0 - pose.translation);
            let da = rt * g.directions.column(0);
            for i in 0..sizes[0] {
                let a = a0 + da * i as f64;
                if let Some((d, slot)) = model.eval(a) {
                    if d < 0.0 {
                        let (s, p) = labels_at(model, a, slot, l);
                        seg[idx] = s;
                        pas[idx] = p;
                    }
                }
                idx += 1;
            }
        }
    }
    Rasters {
        seg: Volume::from_file_order(sizes, seg, g).expect("sizes match"),
        passages: Volume::from_file_order(sizes, pas, g).expect("sizes match"),
    }
}

/// Segmentation label and passage code of an airway point (aligned `a`)
/// whose nearest tube is `slot`.
fn labels_at(model: &Model, a: Vector3<f64>, slot: usize, l: f64) -> (u8, u8) {
    if a.y >= l {
        return (NASOPHARYNX, NASOPHARYNX_PASSAGE);
    }
    let (side, role) = match slot_role(slot) {
        Some(sr) => (sr.0, Some(sr.1)),
        // Nasopharynx tube reaching in front of the choana (only by
        // interpolation): side by the septum plane.
        None => {
            debug_assert_eq!(slot, NP_SLOT);
            (if a.x < 0.0 { Side::Right } else { Side::Left }, None)
        }
    };
    let sec = &model.sections[model.nearest_section(a.y)];
    let passage = match role {
        Some(r) if sec.branch[side.index()] => r.passage(),
        _ => Passage::Common,
    };
    let seg = match side {
        Side::Right => RIGHT_CAVITY,
        Side::Left => LEFT_CAVITY,
    };
    (seg, passage_code(side, passage))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::phantom::model::{Congestion, Pose, SubjectParams};

    #[test]
    fn codes_round_trip_to_names() {
        for c in PASSAGE_CODES {
            assert!(passage_name(c).is_some());
        }
        assert_eq!(passage_code(Side::Left, Passage::Middle), 22);
        assert_eq!(passage_name(22), Some("left middle"));
        assert_eq!(passage_name(15), None);
    }

    #[test]
    fn unposed_phantom_has_sides_where_expected() {
        let sp = SubjectParams {
            ams_choana_mm: 60.0,
            septal_deviation_mm: 0.0,
            nasal_cycle_asymmetry: 0.0,
            thinner_side: Side::Left,
            passage_width_scale: 1.0,
            conchae: 3,
            congestion: Congestion::None,
            valve_factor: 0.6,
            pose: Pose::identity(),
        };
        let m = Model::build(sp, 0.25);
        let r = voxelise(&m, [0.6, 0.6, 1.5]);
        let g = r.seg.geometry;
        let mut counts = [0usize; 6];
        for ((i, j, k), v) in r.seg.data.indexed_iter() {
            counts[*v as usize] += 1;
            if *v == RIGHT_CAVITY || *v == LEFT_CAVITY {
                let p = g.index_to_world(Vector3::new(i as f64, j as f64, k as f64));
                // Right cavity at x < 0 (patient right), left at x > 0.
                assert_eq!(*v == RIGHT_CAVITY, p.mm.x < 0.0);
                assert!(p.mm.y < 60.0);
            }
        }
        assert!(counts[3] > 10_000 && counts[4] > 10_000 && counts[5] > 5_000);
        // Mirror symmetry of the unposed, undeviated phantom: volumes agree.
        let rel = (counts[3] as f64 - counts[4] as f64).abs() / counts[3] as f64;
        assert!(rel < 0.02, "right {} left {}", counts[3], counts[4]);
    }
}
