//! Oral-cavity air: air in a CT's mouth, which reaches the airway only
//! through the oropharynx.
//!
//! With the mouth open (or the tongue low) a CT holds a sheet of air between
//! the tongue and the palate. It is joined to the pharynx through the
//! oropharyngeal isthmus, so the air mask holds it, and the slicing
//! (`slice`) puts it in the cavities' coronal planes, below their floor. The
//! hard palate parts it from the nasal floor by a few mm only, so it cannot be
//! told by position alone; it is told by the way round: seen from the choana,
//! nasal air lies about as far along the airway as in a straight line, but
//! the mouth's air lies down the pharynx and forward again. An airway voxel
//! is oral when it lies
//! - in front of the choana and less than [`OralParams::front_mm`] in front
//!   of the AMS (along AMS → choana),
//! - more than [`OralParams::below_mm`] below the AMS–choana line (the nasal
//!   floor), and
//! - [`OralParams::detour`] times farther from the choana along the airway
//!   (shortest path through the mask's voxels, 26-neighbours; Dijkstra) than
//!   in a straight line (the straight line taken as at least
//!   [`OralParams::near_mm`]).
//!
//! Air in front of the AMS that lies more than [`OralParams::lip_below_mm`]
//! below the AMS–choana line is oral too, whatever the way round: the oral
//! vestibule (between the upper lip and the teeth), which the outside air
//! joins to the nostrils past the removal of the air in front of the face.
//! The nostrils lie higher: on the 27 NasalSeg label maps (their own
//! landmarks) labels 3–5 in front of the AMS reach 3.7–11.5 mm below the
//! line, never more.
//!
//! Pieces of air that lose their link to the airway when these voxels go
//! (mouth air beside them) go too. The air under the soft palate, behind the
//! choana, stays: from the choana it is reached straight down the pharynx.
//!
//! Measured on the 9 NasalSeg CT cases (native grid, CT mask of
//! `analyses/nasalseg-ct.toml`, session 18): P074 (open mouth) loses 9.96 mL,
//! none of it in labels 3–5; the other 8 cases lose nothing. In a Python
//! prototype of the three conditions (without the cut-off pieces) a detour
//! of 1.5 took 11.5 mL of P074 and 2.5 took 5.8 mL, none labelled and
//! nothing on the other cases; without the condition on height, 1.5 also
//! took 0.1–0.9 mL of ethmoid cells and meatus on 7 cases, up to 0.55 mL
//! of it labelled.

use super::components::{self, Connectivity};
use super::mask::AirwayMask;
use nalgebra::Vector3;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Parameters of [`drop_oral_air`] (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OralParams {
    /// How far in front of the AMS the rule reaches, mm.
    pub front_mm: f64,
    /// How far below the AMS–choana line a voxel must lie, mm.
    pub below_mm: f64,
    /// Airway distance over straight distance from the choana above which a
    /// voxel is oral.
    pub detour: f64,
    /// Straight distances shorter than this count as this, mm (near the
    /// choana a short detour is no evidence).
    pub near_mm: f64,
    /// In front of the AMS, air more than this below the AMS–choana line is
    /// the oral vestibule's, mm (module docs).
    pub lip_below_mm: f64,
}

impl Default for OralParams {
    fn default() -> Self {
        Self {
            front_mm: 20.0,
            below_mm: 5.0,
            detour: 2.0,
            near_mm: 5.0,
            lip_below_mm: 15.0,
        }
    }
}

/// `mask` without the oral cavity's air (module docs), for the landmarks
/// `ams` and `choana` and the mid-sagittal normal `normal` (LPS mm); also the
/// number of voxels dropped. Without airway or with a degenerate frame the
/// mask is returned unchanged.
pub fn drop_oral_air(
    mask: &AirwayMask,
    ams: Vector3<f64>,
    choana: Vector3<f64>,
    normal: Vector3<f64>,
    params: &OralParams,
) -> (AirwayMask, usize) {
    let unchanged = || (mask.clone(), 0);
    let g = mask.classes.geometry;
    let data = &mask.classes.data;
    let dims = data.dim();
    let ac = choana - ams;
    let length = ac.norm();
    let ant_post = ac / length;
    let sup = normal.cross(&ant_post);
    if !(length > 0.0 && sup.norm() > 1e-6) {
        return unchanged();
    }
    // +z of LPS is superior: orient `sup` upwards.
    let sup = sup.normalize() * sup.z.signum();
    let world = |i: usize, j: usize, k: usize| {
        g.index_to_world(Vector3::new(i as f64, j as f64, k as f64))
            .mm
    };
    let Some(source) = nearest_airway_voxel(mask, choana) else {
        return unchanged();
    };
    let along = airway_distances(mask, source);
    let src_world = world(source.0, source.1, source.2);
    let mut oral = ndarray::Array3::from_elem(dims, false);
    let mut dropped = 0usize;
    for ((i, j, k), &v) in data.indexed_iter() {
        if v == 0 {
            continue;
        }
        let p = world(i, j, k);
        let y = ant_post.dot(&(p - ams));
        let z = sup.dot(&(p - ams));
        if y >= length || z >= -params.below_mm {
            continue;
        }
        if y < 0.0 && z < -params.lip_below_mm {
            oral[[i, j, k]] = true;
            dropped += 1;
            continue;
        }
        if y <= -params.front_mm {
            continue;
        }
        let straight = (p - src_world).norm().max(params.near_mm);
        let path = along[[i, j, k]];
        if path.is_finite() && path > params.detour * straight {
            oral[[i, j, k]] = true;
            dropped += 1;
        }
    }
    if dropped == 0 {
        return unchanged();
    }
    let kept = ndarray::Zip::from(data)
        .and(&oral)
        .map_collect(|&v, &o| v != 0 && !o);
    // Pieces cut off by the removal, apart from the choana's own piece.
    let c = components::label(&kept, Connectivity::TwentySix);
    let main = c.labels[[source.0, source.1, source.2]];
    let mut orphaned = vec![false; c.sizes.len() + 1];
    for ((i, j, k), &o) in oral.indexed_iter() {
        if !o {
            continue;
        }
        for n in neighbours((i, j, k), dims) {
            let l = c.labels[n];
            if l != 0 && l != main {
                orphaned[l as usize] = true;
            }
        }
    }
    let mut out = data.clone();
    for ((idx, v), &l) in out.indexed_iter_mut().zip(c.labels.iter()) {
        if oral[idx] || (l != 0 && orphaned[l as usize]) {
            if *v != 0 && !oral[idx] {
                dropped += 1;
            }
            *v = 0;
        }
    }
    (
        AirwayMask {
            classes: crate::volume::Volume {
                data: out,
                geometry: g,
            },
        },
        dropped,
    )
}

/// The airway voxel nearest `p` (LPS mm).
fn nearest_airway_voxel(mask: &AirwayMask, p: Vector3<f64>) -> Option<(usize, usize, usize)> {
    let g = mask.classes.geometry;
    mask.classes
        .data
        .indexed_iter()
        .filter(|(_, v)| **v != 0)
        .map(|((i, j, k), _)| {
            let w = g
                .index_to_world(Vector3::new(i as f64, j as f64, k as f64))
                .mm;
            ((w - p).norm_squared(), (i, j, k))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .map(|(_, idx)| idx)
}

/// The 26 neighbours of `idx` inside `dims`.
fn neighbours(
    idx: (usize, usize, usize),
    dims: (usize, usize, usize),
) -> impl Iterator<Item = [usize; 3]> {
    let (i, j, k) = (idx.0 as i64, idx.1 as i64, idx.2 as i64);
    let d = [dims.0 as i64, dims.1 as i64, dims.2 as i64];
    (-1i64..=1)
        .flat_map(|a| (-1i64..=1).flat_map(move |b| (-1i64..=1).map(move |c| (a, b, c))))
        .filter(|&o| o != (0, 0, 0))
        .map(move |(a, b, c)| [i + a, j + b, k + c])
        .filter(move |n| (0..3).all(|t| n[t] >= 0 && n[t] < d[t]))
        .map(|n| [n[0] as usize, n[1] as usize, n[2] as usize])
}

/// Shortest path lengths (mm) from `source` through the airway voxels of
/// `mask`, steps to the 26 neighbours weighted by their length in the
/// volume's geometry (Dijkstra); infinite where the airway does not reach.
fn airway_distances(mask: &AirwayMask, source: (usize, usize, usize)) -> ndarray::Array3<f64> {
    let g = mask.classes.geometry;
    let data = &mask.classes.data;
    let dims = data.dim();
    // Length (mm) of the step to each neighbour, by offset + 1 per axis.
    let origin = g.index_to_world(Vector3::zeros()).mm;
    let step = ndarray::Array3::from_shape_fn((3, 3, 3), |(a, b, c)| {
        let o = Vector3::new(a as f64 - 1.0, b as f64 - 1.0, c as f64 - 1.0);
        (g.index_to_world(o).mm - origin).norm()
    });
    let mut dist = ndarray::Array3::from_elem(dims, f64::INFINITY);
    let mut heap = BinaryHeap::new();
    dist[[source.0, source.1, source.2]] = 0.0;
    // Non-negative f64 order as their bits do.
    heap.push(Reverse((0.0f64.to_bits(), [source.0, source.1, source.2])));
    while let Some(Reverse((bits, at))) = heap.pop() {
        let d = f64::from_bits(bits);
        if d > dist[at] {
            continue;
        }
        for n in neighbours((at[0], at[1], at[2]), dims) {
            if data[n] == 0 {
                continue;
            }
            let nd = d + step[[n[0] + 1 - at[0], n[1] + 1 - at[1], n[2] + 1 - at[2]]];
            if nd < dist[n] {
                dist[n] = nd;
                heap.push(Reverse((nd.to_bits(), n)));
            }
        }
    }
    dist
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::{Geometry, Volume};
    use ndarray::{Array3, s};

    /// A nose (z 40–43, y 2–39) running back to a pharynx (y 40–47, z 0–43);
    /// a mouth under the palate (z 30–32, y 5–33, 8–10 mm below the floor)
    /// that reaches the pharynx only at its bottom, down the back of the
    /// tongue (y 34–37, z 0–32; a wall at y 38–39 above z 2). The AMS at y 20
    /// and a reach of 5 mm in front of it: the mouth's part in front of that
    /// goes as a piece cut off. The nose and the pharynx stay.
    #[test]
    fn the_mouth_under_the_palate_goes_and_the_nose_stays() {
        let mut air = Array3::from_elem((8, 50, 46), false);
        air.slice_mut(s![2..6, 2..40, 40..44]).fill(true); // nose
        air.slice_mut(s![2..6, 40..48, 0..44]).fill(true); // pharynx
        air.slice_mut(s![2..6, 5..34, 30..33]).fill(true); // mouth
        air.slice_mut(s![2..6, 34..38, 0..33]).fill(true); // back of the tongue
        air.slice_mut(s![2..6, 38..40, 0..2]).fill(true); // isthmus
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let mask = |a: &Array3<bool>| AirwayMask::unsided(a, g);
        let (ams, choana) = (Vector3::new(3.5, 20.0, 40.0), Vector3::new(3.5, 40.0, 40.0));
        let params = OralParams {
            front_mm: 5.0,
            ..OralParams::default()
        };
        let (d, n) = drop_oral_air(&mask(&air), ams, choana, Vector3::x(), &params);
        let k = &d.classes.data;
        assert!(k.slice(s![2..6, 2..40, 40..44]).iter().all(|v| *v != 0));
        assert!(k.slice(s![2..6, 40..48, 0..44]).iter().all(|v| *v != 0));
        assert!(k.slice(s![2..6, 5..34, 30..33]).iter().all(|v| *v == 0));
        // The lower back of the tongue is reached straight from the choana.
        assert!(k.slice(s![2..6, 34..38, 0..4]).iter().all(|v| *v != 0));
        let before = air.iter().filter(|v| **v).count();
        assert_eq!(k.iter().filter(|v| **v != 0).count(), before - n);
        assert!(n >= 4 * 29 * 3, "{n}");
        // Without the mouth nothing changes.
        let mut nose = air.clone();
        nose.slice_mut(s![2..6, 5..38, 0..33]).fill(false);
        nose.slice_mut(s![2..6, 38..40, 0..2]).fill(false);
        let (d2, n2) = drop_oral_air(&mask(&nose), ams, choana, Vector3::x(), &params);
        assert_eq!(n2, 0);
        assert_eq!(d2.classes.data, mask(&nose).classes.data);
    }

    /// A nose (z 40–43, y 10–39) whose nostril hangs down in front of the
    /// AMS (y 10–19, to z 30: 10 mm below the floor) and on to a sheet of lip
    /// air (y 10–15, z 15–29: 11–25 mm below). The lip air more than 15 mm
    /// below goes, and what it leaves cut off; the nostril stays. With the
    /// rule set past the sheet nothing goes.
    #[test]
    fn the_lip_air_below_the_nostrils_goes_and_the_nostril_stays() {
        let mut air = Array3::from_elem((8, 44, 46), false);
        air.slice_mut(s![2..6, 10..40, 40..44]).fill(true); // nose
        air.slice_mut(s![2..6, 10..20, 30..40]).fill(true); // nostril
        air.slice_mut(s![2..6, 10..16, 15..30]).fill(true); // lip
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let mask = AirwayMask::unsided(&air, g);
        let (ams, choana) = (Vector3::new(3.5, 20.0, 40.0), Vector3::new(3.5, 39.0, 40.0));
        let (d, n) = drop_oral_air(&mask, ams, choana, Vector3::x(), &OralParams::default());
        let k = &d.classes.data;
        assert!(k.slice(s![2..6, 10..40, 40..44]).iter().all(|v| *v != 0));
        assert!(k.slice(s![2..6, 10..20, 30..40]).iter().all(|v| *v != 0));
        // z < 25 lies more than 15 mm below the floor at z 40.
        assert!(k.slice(s![2..6, 10..16, 15..25]).iter().all(|v| *v == 0));
        assert!(k.slice(s![2..6, 10..16, 26..30]).iter().all(|v| *v != 0));
        assert_eq!(n, 4 * 6 * 10);
        let params = OralParams {
            lip_below_mm: 26.0,
            ..OralParams::default()
        };
        assert_eq!(
            drop_oral_air(&mask, ams, choana, Vector3::x(), &params).1,
            0
        );
    }

    #[test]
    fn airway_distances_follow_the_mask_round_a_wall() {
        // A U: two arms (y 0–1 and y 4–5) joined at x 8–9; from (0,0,0) to
        // (0,4,0) the way round is 14 mm straight and 3 diagonal steps.
        let mut air = Array3::from_elem((10, 6, 1), false);
        air.slice_mut(s![.., 0..2, ..]).fill(true);
        air.slice_mut(s![.., 4..6, ..]).fill(true);
        air.slice_mut(s![8..10, .., ..]).fill(true);
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let m = AirwayMask {
            classes: Volume {
                data: air.mapv(u8::from),
                geometry: g,
            },
        };
        let d = airway_distances(&m, (0, 0, 0));
        let far = d[[0, 4, 0]];
        assert!((far - (14.0 + 3.0 * 2f64.sqrt())).abs() < 1e-9, "{far}");
        assert!(d[[5, 3, 0]].is_infinite());
        assert_eq!(d[[3, 0, 0]], 3.0);
    }
}
