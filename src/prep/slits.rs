//! Thin slits of air that one HU threshold misses: the meati around the
//! turbinates and the passages beside the septum where swollen mucosa leaves
//! a gap of a voxel or two. Partial volume lifts such a gap above −400 HU,
//! yet it stays darker than the tissue on both sides of it.
//!
//! A voxel is a slit voxel when it is below [`SlitParams::max_hu`] and its
//! grey closing (a max then a min filter along the array axis nearest LPS x,
//! or the one nearest LPS z, whichever is larger) lies at least
//! [`SlitParams::depth_hu`] above it: a dark valley between brighter walls.
//! The mask then grows into slit voxels that touch it (6-connected), a few
//! steps. The closing is the black top-hat of grey morphology (Soille,
//! *Morphological Image Analysis*, 2003, §4.5), taken along one axis at a
//! time so that it sees walls a few voxels apart.
//!
//! Measured on the 9 NasalSeg CT cases (native grid, Dice with labels
//! 3+4+5 of the `--drop-sinuses` mask after the roof cells;
//! `tests/prep_masks.rs`): mean 0.837 → 0.846 with the defaults (P044
//! 0.757 → 0.823, P059 0.785 → 0.816, P029 0.905 → 0.921; P119 0.883 →
//! 0.854). The CT study's agreement with the label study
//! (`tests/run_ct.rs`) with 2, 3 and 5 steps: 0.800, 0.802, 0.805 (with
//! the label landmarks and template: 0.847, 0.848, 0.846); a depth of
//! 350 HU: 0.795. Thresholds of −450 or −500 HU instead of −400 did not
//! help (mean 0.838 and 0.798 with 2 steps: P044 loses its meati).

use super::mask::{AirwayClass, AirwayMask};
use crate::volume::Volume;
use nalgebra::Vector3;
use ndarray::{Array3, Axis};

/// Parameters of the slit growth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlitParams {
    /// Slit voxels are below this (HU).
    pub max_hu: f32,
    /// The closing must lie this far above the voxel (HU).
    pub depth_hu: f32,
    /// Half-width of the closing along x (mm): walls up to about twice it apart.
    pub half_width_x_mm: f64,
    /// Half-width of the closing along z (mm).
    pub half_width_z_mm: f64,
    /// Growth steps (6-connected).
    pub steps: usize,
}

impl Default for SlitParams {
    fn default() -> Self {
        Self {
            max_hu: -200.0,
            depth_hu: 200.0,
            half_width_x_mm: 1.8,
            half_width_z_mm: 1.5,
            steps: 3,
        }
    }
}

/// Running max (`max = true`) or min over a window of `h` voxels each side
/// along `axis`, the window clipped at the array's ends.
fn filter_along(v: &Array3<f32>, axis: usize, h: usize, max: bool) -> Array3<f32> {
    let mut out = v.clone();
    if h == 0 {
        return out;
    }
    for (src, mut dst) in v
        .lanes(Axis(axis))
        .into_iter()
        .zip(out.lanes_mut(Axis(axis)))
    {
        let n = src.len();
        for i in 0..n {
            let (a, b) = (i.saturating_sub(h), (i + h).min(n - 1));
            let w = src.slice(ndarray::s![a..=b]);
            dst[i] = if max {
                w.fold(f32::NEG_INFINITY, |m, &x| m.max(x))
            } else {
                w.fold(f32::INFINITY, |m, &x| m.min(x))
            };
        }
    }
    out
}

/// Grey closing (max then min) along `axis` with half-width `h` voxels.
fn closing_along(v: &Array3<f32>, axis: usize, h: usize) -> Array3<f32> {
    filter_along(&filter_along(v, axis, h, true), axis, h, false)
}

/// The slit voxels of `ct` (module docs).
pub fn slit_voxels(ct: &Volume<f32>, p: &SlitParams) -> Array3<bool> {
    let g = ct.geometry;
    let sp = g.spacing();
    let (ax, _) = g.axis_along(Vector3::x());
    let (az, _) = g.axis_along(Vector3::z());
    let hx = (p.half_width_x_mm / sp[ax].0).round() as usize;
    let hz = (p.half_width_z_mm / sp[az].0).round() as usize;
    let cx = closing_along(&ct.data, ax, hx);
    let cz = closing_along(&ct.data, az, hz);
    let mut out = Array3::from_elem(ct.data.dim(), false);
    ndarray::Zip::from(&mut out)
        .and(&ct.data)
        .and(&cx)
        .and(&cz)
        .for_each(|o, &v, &a, &b| *o = v < p.max_hu && a.max(b) - v >= p.depth_hu);
    out
}

/// `mask` grown into the slit voxels of `ct` that touch it, `p.steps`
/// 6-connected steps; new voxels take the class `class_of` gives their
/// index. Also the number of voxels added.
pub fn grow_into_slits(
    mask: &AirwayMask,
    ct: &Volume<f32>,
    p: &SlitParams,
    class_of: impl Fn([usize; 3]) -> u8,
) -> (AirwayMask, usize) {
    let slits = slit_voxels(ct, p);
    let mut data = mask.classes.data.clone();
    let (n0, n1, n2) = data.dim();
    let mut added = 0usize;
    for _ in 0..p.steps {
        let mut new = Vec::new();
        for ((i, j, k), &s) in slits.indexed_iter() {
            if !s || data[[i, j, k]] != 0 {
                continue;
            }
            let touches = (i > 0 && data[[i - 1, j, k]] != 0)
                || (i + 1 < n0 && data[[i + 1, j, k]] != 0)
                || (j > 0 && data[[i, j - 1, k]] != 0)
                || (j + 1 < n1 && data[[i, j + 1, k]] != 0)
                || (k > 0 && data[[i, j, k - 1]] != 0)
                || (k + 1 < n2 && data[[i, j, k + 1]] != 0);
            if touches {
                new.push([i, j, k]);
            }
        }
        if new.is_empty() {
            break;
        }
        added += new.len();
        for idx in new {
            data[idx] = class_of(idx);
        }
    }
    (
        AirwayMask {
            classes: Volume {
                data,
                geometry: mask.classes.geometry,
            },
        },
        added,
    )
}

/// The class of a new air voxel of an unsided mask.
pub fn unsided(_: [usize; 3]) -> u8 {
    AirwayClass::Air as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Geometry;
    use ndarray::s;

    /// Tissue at 40 HU with an air room (−1000) and, beside it, a slit one
    /// voxel wide at −300 (partial volume) that joins it: the slit is grown
    /// into; a broad −300 region (no walls) above the room and a slit
    /// apart from the mask are not.
    #[test]
    fn the_mask_grows_into_a_dark_valley_that_touches_it() {
        let mut ct = Array3::from_elem((20, 6, 20), 40.0f32);
        ct.slice_mut(s![2..6, .., 2..10]).fill(-1000.0);
        ct.slice_mut(s![6..7, .., 2..10]).fill(-300.0); // slit joined to the room
        ct.slice_mut(s![8..9, .., 2..10]).fill(-300.0); // slit, apart
        ct.slice_mut(s![.., .., 10..18]).fill(-300.0); // broad, touching the room
        let g = Geometry::from_spacing([0.6, 1.0, 1.5], [0.0; 3]).unwrap();
        let ct = Volume {
            data: ct,
            geometry: g,
        };
        let mask = AirwayMask {
            classes: Volume {
                data: ct.data.mapv(|v| u8::from(v < -400.0)),
                geometry: g,
            },
        };
        let (m, added) = grow_into_slits(
            &mask,
            &ct,
            &SlitParams {
                steps: 1,
                ..Default::default()
            },
            unsided,
        );
        let d = &m.classes.data;
        assert!(d.slice(s![6..7, .., 2..10]).iter().all(|v| *v != 0));
        assert!(d.slice(s![8..9, .., 2..10]).iter().all(|v| *v == 0));
        assert!(d.slice(s![.., .., 10..18]).iter().all(|v| *v == 0));
        assert_eq!(added, 6 * 8);
    }
}
