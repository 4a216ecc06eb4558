//! Ethmoid cells: the air rooms above the nasal cavity that open into it
//! only through ostia lying in other coronal planes.
//!
//! The ethmoid labyrinth is a stack of small cells (a few mm, walled by thin
//! bone) above the middle meatus and beside the olfactory cleft; they join
//! the meatus through ostia of 1–2 mm, too small and too many for the
//! 6 mm-ball rule of [`super::mask::drop_chambers`]. In one coronal plane a
//! cell is an island of air of its own, above the plane's cavities, while
//! the nasal cavity of each side is mostly one piece. So per coronal plane
//! (the array axis nearest LPS y) the air is split into 8-connected pieces;
//! each side's largest piece (by its voxels on that side of the mid-sagittal
//! plane) is the cavity, and every other piece whose centroid lies more than
//! [`ISLAND_RISE_MM`] above the higher of the two cavities' centroids is
//! dropped. The cavities' own pieces split off by a pinched meatus lie
//! beside or below them and stay.
//!
//! Measured on the 9 NasalSeg CT cases (native grid, CT mask after
//! `drop_chambers`, Dice with labels 3+4+5): 2.4–4.9 mL dropped per case, of
//! it 0.0–0.7 mL labelled (P044 the most); Dice 0.68–0.88 → 0.70–0.90
//! (+0.02–0.05 on every case). On the label maps themselves the rule would
//! drop 0.07–1.0 % of the airway; a rise of 2 or 10 mm instead of 5 changes
//! the Dice by ≤ 0.006.

use super::components::{self, Connectivity};
use super::mask::AirwayMask;
use nalgebra::Vector3;
use ndarray::{Axis, Zip};

/// How far (mm) above the higher cavity's centroid an island's centroid
/// must lie to be dropped.
pub const ISLAND_RISE_MM: f64 = 5.0;

/// `mask` without the islands of air above the cavities in each coronal
/// plane (module docs), sides told apart by the plane through `point` with
/// normal `normal` (LPS mm); also the number of voxels dropped.
pub fn drop_islands_above(
    mask: &AirwayMask,
    point: Vector3<f64>,
    normal: Vector3<f64>,
    rise_mm: f64,
) -> (AirwayMask, usize) {
    drop_pieces_per_plane(mask, |sizes, voxels| {
        let n = sizes.len();
        let mut per_side = vec![[0usize; 2]; n];
        let mut height_sum = vec![0.0; n];
        for &(k, p) in voxels {
            per_side[k][usize::from(normal.dot(&(p - point)) >= 0.0)] += 1;
            height_sum[k] += p.z;
        }
        let centroid = |k: usize| height_sum[k] / sizes[k] as f64;
        let mains: Vec<usize> = (0..2)
            .filter_map(|s| {
                (0..n)
                    .filter(|&k| per_side[k][s] > 0)
                    .max_by_key(|&k| (per_side[k][s], std::cmp::Reverse(k)))
            })
            .collect();
        let top = mains
            .iter()
            .map(|&k| centroid(k))
            .fold(f64::NEG_INFINITY, f64::max);
        (0..n)
            .map(|k| !mains.contains(&k) && centroid(k) > top + rise_mm)
            .collect()
    })
}

/// `mask` with the 8-connected pieces of air of each coronal plane (the
/// array axis nearest LPS y) removed where `choose` says: it gets the
/// pieces' sizes and every voxel as (piece, LPS mm) and returns one flag per
/// piece. A plane holding one piece only is left alone. Also the number of
/// voxels dropped.
fn drop_pieces_per_plane<F>(mask: &AirwayMask, mut choose: F) -> (AirwayMask, usize)
where
    F: FnMut(&[usize], &[(usize, Vector3<f64>)]) -> Vec<bool>,
{
    let g = mask.classes.geometry;
    let (ax, _) = g.axis_along(Vector3::y());
    let mut data = mask.classes.data.clone();
    let mut dropped = 0usize;
    for t in 0..data.len_of(Axis(ax)) {
        let layer = data.index_axis(Axis(ax), t);
        if layer.iter().all(|v| *v == 0) {
            continue;
        }
        // One layer thick: 26-connectivity is 8-connectivity in the plane.
        let slab = layer.mapv(|v| v != 0).insert_axis(Axis(ax));
        let c = components::label(&slab, Connectivity::TwentySix);
        if c.sizes.len() < 2 {
            continue;
        }
        let voxels: Vec<(usize, Vector3<f64>)> = c
            .labels
            .indexed_iter()
            .filter(|(_, l)| **l != 0)
            .map(|(idx, &l)| {
                let mut full = [idx.0, idx.1, idx.2];
                full[ax] = t;
                let p = g
                    .index_to_world(Vector3::new(full[0] as f64, full[1] as f64, full[2] as f64))
                    .mm;
                (l as usize - 1, p)
            })
            .collect();
        let drop = choose(&c.sizes, &voxels);
        if !drop.iter().any(|d| *d) {
            continue;
        }
        let labels = c.labels.index_axis(Axis(ax), 0);
        Zip::from(data.index_axis_mut(Axis(ax), t))
            .and(&labels)
            .for_each(|v, &l| {
                if l != 0 && drop[l as usize - 1] {
                    *v = 0;
                    dropped += 1;
                }
            });
    }
    (
        AirwayMask {
            classes: crate::volume::Volume { data, geometry: g },
        },
        dropped,
    )
}

/// How far (mm) above a coronal plane's air centroid the roof rule starts.
pub const ROOF_RISE_MM: f64 = 8.0;

/// How far (mm) from the mid-sagittal plane air under the roof must lie to
/// be dropped by the roof rule.
pub const ROOF_LATERAL_MM: f64 = 6.0;

/// `mask` without the ethmoid cells that join the meatus inside a coronal
/// plane, which [`drop_islands_above`] cannot see; also the number of
/// voxels dropped.
///
/// Near the roof the nasal cavity is the olfactory cleft, a slit beside the
/// septum; the air beside it, high and lateral, is the ethmoid labyrinth.
/// So in each coronal plane, in front of `choana` (LPS y; behind it the
/// nasopharynx is wide and kept), air more than `rise_mm` above the plane's
/// air centroid and more than `lateral_mm` from the plane through `point`
/// with unit `normal` is dropped.
///
/// Measured on the 9 NasalSeg CT cases (native grid, after
/// `drop_islands_above`, Dice with labels 3+4+5; `tests/prep_masks.rs`):
/// mean 0.817 → 0.837 (P001 0.817 → 0.861, P119 0.845 → 0.883, no case
/// lower by more than 0.001). 8 mm and 6 mm were the best of rises 4–14 and
/// widths 3–8 mm in a Python prototype; applied behind the choana too, the
/// rule cut the nasopharynx (mean 0.818).
pub fn drop_roof_cells(
    mask: &AirwayMask,
    point: Vector3<f64>,
    normal: Vector3<f64>,
    choana: Vector3<f64>,
    rise_mm: f64,
    lateral_mm: f64,
) -> (AirwayMask, usize) {
    let g = mask.classes.geometry;
    let (ax, _) = g.axis_along(Vector3::y());
    let mut data = mask.classes.data.clone();
    let mut dropped = 0usize;
    for t in 0..data.len_of(Axis(ax)) {
        let mut layer = data.index_axis_mut(Axis(ax), t);
        let world = |(a, b): (usize, usize)| {
            let f = match ax {
                0 => [t, a, b],
                1 => [a, t, b],
                _ => [a, b, t],
            };
            g.index_to_world(Vector3::new(f[0] as f64, f[1] as f64, f[2] as f64))
                .mm
        };
        let (mut sum_z, mut n) = (0.0, 0usize);
        for (idx, &v) in layer.indexed_iter() {
            if v != 0 {
                let p = world(idx);
                if p.y < choana.y {
                    sum_z += p.z;
                    n += 1;
                }
            }
        }
        if n == 0 {
            continue;
        }
        let roof = sum_z / n as f64 + rise_mm;
        for (idx, v) in layer.indexed_iter_mut() {
            if *v != 0 {
                let p = world(idx);
                if p.y < choana.y && p.z > roof && normal.dot(&(p - point)).abs() > lateral_mm {
                    *v = 0;
                    dropped += 1;
                }
            }
        }
    }
    (
        AirwayMask {
            classes: crate::volume::Volume { data, geometry: g },
        },
        dropped,
    )
}

/// How far (mm of the normalised frame) above the AMS the lowest voxel of
/// a piece of air must lie for [`drop_high_islands`].
pub const HIGH_ISLAND_RISE_MM: f64 = 16.0;

/// How far (mm) from the mid-sagittal plane the nearest voxel of a piece of
/// air must lie for [`drop_high_islands`].
pub const HIGH_ISLAND_LATERAL_MM: f64 = 2.0;

/// `mask` without the ethmoid cells that are pieces of their own in a
/// coronal plane but rise too little above the cavities' centroid for
/// [`drop_islands_above`]; also the number of voxels dropped.
///
/// Per coronal plane (the array axis nearest LPS y) the air is split into
/// 8-connected pieces; a piece is dropped when its lowest voxel lies more
/// than `rise_mm` above the AMS (`to_normalised`: LPS mm to the normalised
/// frame, AMS at the origin, +z superior), its nearest voxel more than
/// `lateral_mm` from the plane through `point` with unit `normal` (the
/// olfactory cleft hugs the septum), and its mean normalised y within
/// `y_range_mm` (between AMS and choana: in front, the vestibule; behind,
/// the nasopharynx). A plane holding one piece only is left alone.
///
/// Measured on the 9 NasalSeg CT cases (session 20, Python prototype of this
/// rule on the study's finished masks, native grid, Dice with labels 3–5):
/// mean 0.856 → 0.866, higher on 8 cases (P059 0.816 → 0.836, P105 0.838 →
/// 0.853), P092 0.9002 → 0.8995; 12.1 mL dropped over the 9, of it 9.1 mL
/// more than 2 mm from the labels and 1.6 mL labelled. Rises 8–20 mm and
/// widths 1–3 mm all give a mean of 0.865–0.867.
pub fn drop_high_islands<F>(
    mask: &AirwayMask,
    to_normalised: F,
    point: Vector3<f64>,
    normal: Vector3<f64>,
    y_range_mm: [f64; 2],
    rise_mm: f64,
    lateral_mm: f64,
) -> (AirwayMask, usize)
where
    F: Fn(Vector3<f64>) -> Vector3<f64>,
{
    drop_pieces_per_plane(mask, |sizes, voxels| {
        let n = sizes.len();
        let mut lowest = vec![f64::INFINITY; n];
        let mut nearest = vec![f64::INFINITY; n];
        let mut y_sum = vec![0.0; n];
        for &(k, p) in voxels {
            let q = to_normalised(p);
            lowest[k] = lowest[k].min(q.z);
            nearest[k] = nearest[k].min(normal.dot(&(p - point)).abs());
            y_sum[k] += q.y;
        }
        (0..n)
            .map(|k| {
                let y = y_sum[k] / sizes[k] as f64;
                lowest[k] > rise_mm
                    && nearest[k] > lateral_mm
                    && (y_range_mm[0]..=y_range_mm[1]).contains(&y)
            })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Geometry;
    use ndarray::{Array3, s};

    /// Two cavities (x 2–5 and 9–12, z 0–14) and, in coronal planes y 3–6,
    /// a cell above the right one (z 18–21, its own island) and a piece of
    /// the right meatus split off beside it (x 0–1, z 2–6): the cell goes,
    /// the meatus piece and the cavities stay.
    #[test]
    fn an_island_above_the_cavities_is_dropped_and_a_piece_beside_them_kept() {
        let mut air = Array3::from_elem((14, 10, 24), false);
        air.slice_mut(s![2..6, .., 0..15]).fill(true);
        air.slice_mut(s![9..13, .., 0..15]).fill(true);
        air.slice_mut(s![3..6, 3..7, 18..22]).fill(true); // cell
        air.slice_mut(s![0..1, 3..7, 2..7]).fill(true); // meatus piece
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let m = AirwayMask::unsided(&air, g);
        let (d, n) = drop_islands_above(
            &m,
            Vector3::new(7.5, 0.0, 0.0),
            Vector3::x(),
            ISLAND_RISE_MM,
        );
        assert_eq!(n, 3 * 4 * 4);
        let k = d.classes.data;
        assert!(k.slice(s![3..6, 3..7, 18..22]).iter().all(|v| *v == 0));
        assert!(k.slice(s![0..1, 3..7, 2..7]).iter().all(|v| *v != 0));
        assert_eq!(
            k.iter().filter(|v| **v != 0).count(),
            air.iter().filter(|v| **v).count() - 48
        );
    }

    /// Mid-sagittal plane x = 10 (1 mm voxels, the normalised frame the
    /// scan's own: AMS at the origin). Two cavities from the floor (z 0–21),
    /// and pieces high up: in planes y 3–6 a cell 6–7 mm lateral (z 18–21,
    /// dropped) and a cleft 1 mm from the plane (z 17–21, kept), and in
    /// planes y 12–13, outside the AMS–choana range, the same cell (kept).
    #[test]
    fn a_high_lateral_piece_is_dropped_and_the_cleft_by_the_septum_kept() {
        let mut air = Array3::from_elem((21, 16, 24), false);
        air.slice_mut(s![6..8, .., 0..22]).fill(true);
        air.slice_mut(s![13..15, .., 0..22]).fill(true);
        air.slice_mut(s![3..5, 3..7, 18..22]).fill(true); // cell, 6–7 mm from the plane
        air.slice_mut(s![11..12, 3..7, 17..22]).fill(true); // cleft beside the septum
        air.slice_mut(s![3..5, 12..14, 18..22]).fill(true); // a cell outside the y range
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let m = AirwayMask::unsided(&air, g);
        let (d, n) = drop_high_islands(
            &m,
            |p| p,
            Vector3::new(10.0, 0.0, 0.0),
            Vector3::x(),
            [0.0, 10.0],
            HIGH_ISLAND_RISE_MM,
            HIGH_ISLAND_LATERAL_MM,
        );
        let k = d.classes.data;
        assert!(k.slice(s![3..5, 3..7, 18..22]).iter().all(|v| *v == 0));
        assert!(k.slice(s![11..12, 3..7, 17..22]).iter().all(|v| *v != 0));
        assert!(k.slice(s![3..5, 12..14, 18..22]).iter().all(|v| *v != 0));
        assert_eq!(n, 2 * 4 * 4);
    }
}
