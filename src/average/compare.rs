//! How far two slice stacks of the normalised frame agree: the averages of
//! two studies of the same subjects (a CT study against a label study, the
//! check of issue 12) or of two groups. Dice and Jaccard per airway class
//! and overall, the airway's Dice and areas slice by slice, and the Dice with
//! one stack moved along y by whole slices (a systematic landmark offset
//! between the studies shows as a best offset other than 0).
//!
//! The stacks must share the pixel size and the slice spacing, and their
//! origins must differ by whole pixels and slices: pixels are then compared
//! one to one, with no resampling (what lies outside one grid counts as
//! that stack's background).

use crate::prep::AirwayClass;
use crate::slice::SliceStack;
use std::collections::BTreeMap;

/// Relative tolerance on pixel sizes, spacings and origin offsets.
const GRID_TOLERANCE: f64 = 1e-6;

/// Why two stacks cannot be compared.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CompareError {
    /// Different pixel sizes or slice spacings.
    #[error(
        "the grids differ: pixels {a_pixel} vs {b_pixel} mm, slices every {a_spacing} vs {b_spacing} mm (slice both with the same [slice] parameters)"
    )]
    Grid {
        /// Pixel size of A.
        a_pixel: f64,
        /// Pixel size of B.
        b_pixel: f64,
        /// Slice spacing of A.
        a_spacing: f64,
        /// Slice spacing of B.
        b_spacing: f64,
    },
    /// Origins offset by a fraction of a pixel or slice.
    #[error("the origins differ by {offset_mm:?} mm, not by whole pixels and slices")]
    Misaligned {
        /// B's origin minus A's, mm.
        offset_mm: [f64; 3],
    },
    /// A stack holds no airway.
    #[error("stack {0} holds no airway pixel")]
    Empty(&'static str),
}

/// Agreement of one airway class (or of all airway, `airway`).
#[derive(Debug, Clone, PartialEq)]
pub struct RegionAgreement {
    /// `airway`, `right`, `left`, `nasopharynx` or `air` (unsided).
    pub region: &'static str,
    /// Volume in A and B and in both (mm³ of the normalised frame).
    pub volume_a_mm3: f64,
    /// Volume in B.
    pub volume_b_mm3: f64,
    /// Volume in both.
    pub volume_both_mm3: f64,
}

impl RegionAgreement {
    /// 2|A∩B| / (|A| + |B|); `None` when both are empty.
    pub fn dice(&self) -> Option<f64> {
        let s = self.volume_a_mm3 + self.volume_b_mm3;
        (s > 0.0).then(|| 2.0 * self.volume_both_mm3 / s)
    }
    /// |A∩B| / |A∪B|; `None` when both are empty.
    pub fn jaccard(&self) -> Option<f64> {
        let u = self.volume_a_mm3 + self.volume_b_mm3 - self.volume_both_mm3;
        (u > 0.0).then(|| self.volume_both_mm3 / u)
    }
}

/// The airway of one slice position (a position only one stack has counts
/// as empty in the other).
#[derive(Debug, Clone, PartialEq)]
pub struct SliceAgreement {
    /// Position along the airway, mm.
    pub y_mm: f64,
    /// Airway area in A, mm².
    pub area_a_mm2: f64,
    /// Airway area in B, mm².
    pub area_b_mm2: f64,
    /// Area in both, mm².
    pub area_both_mm2: f64,
}

impl SliceAgreement {
    /// Dice of the slice's airway; `None` when both are empty.
    pub fn dice(&self) -> Option<f64> {
        let s = self.area_a_mm2 + self.area_b_mm2;
        (s > 0.0).then(|| 2.0 * self.area_both_mm2 / s)
    }
}

/// Everything [`compare`] measures.
#[derive(Debug, Clone, PartialEq)]
pub struct StackComparison {
    /// `airway` first, then every class either stack holds, in class order.
    pub regions: Vec<RegionAgreement>,
    /// Every slice position of either stack, ascending.
    pub slices: Vec<SliceAgreement>,
    /// (offset mm, airway Dice) with B's slice at y + offset compared to
    /// A's at y, for offsets of −k … k slices.
    pub offsets: Vec<(f64, f64)>,
}

impl StackComparison {
    /// The airway's Dice (both stacks are non-empty, so it is defined).
    pub fn airway_dice(&self) -> f64 {
        self.regions[0].dice().unwrap_or(0.0)
    }
    /// The offset with the highest airway Dice (the smallest |offset| of ties).
    pub fn best_offset(&self) -> (f64, f64) {
        let mut best: (f64, f64) = (0.0, f64::NEG_INFINITY);
        for &(o, d) in &self.offsets {
            if d > best.1 || (d == best.1 && o.abs() < best.0.abs()) {
                best = (o, d);
            }
        }
        best
    }
}

fn region_name(class: u8) -> &'static str {
    match class {
        x if x == AirwayClass::Right as u8 => "right",
        x if x == AirwayClass::Left as u8 => "left",
        x if x == AirwayClass::Nasopharynx as u8 => "nasopharynx",
        x if x == AirwayClass::Air as u8 => "air",
        _ => "other",
    }
}

/// Whole steps of `d` in units of `step`, if it is one.
fn whole_steps(d: f64, step: f64) -> Option<i64> {
    let k = d / step;
    ((k - k.round()).abs() <= GRID_TOLERANCE * k.abs().max(1.0)).then(|| k.round() as i64)
}

/// B's origin minus A's in whole pixels and slices (x, slices, z), or why
/// the grids cannot be matched pixel to pixel.
fn grid_shift(a: &SliceStack, b: &SliceStack) -> Result<[i64; 3], CompareError> {
    let close = |x: f64, y: f64| (x - y).abs() <= GRID_TOLERANCE * x.abs().max(y.abs());
    if !close(a.pixel_mm, b.pixel_mm) || !close(a.spacing_mm, b.spacing_mm) {
        return Err(CompareError::Grid {
            a_pixel: a.pixel_mm,
            b_pixel: b.pixel_mm,
            a_spacing: a.spacing_mm,
            b_spacing: b.spacing_mm,
        });
    }
    let offset_mm = [0, 1, 2].map(|k| b.origin_mm[k] - a.origin_mm[k]);
    let steps = [a.pixel_mm, a.spacing_mm, a.pixel_mm];
    let shift: Vec<i64> = (0..3)
        .filter_map(|k| whole_steps(offset_mm[k], steps[k]))
        .collect();
    <[i64; 3]>::try_from(shift).map_err(|_| CompareError::Misaligned { offset_mm })
}

/// Codes of the cross-section at `y_mm` on A's x/z grid: 0 neither, 1 A
/// only, 2 B only, 3 both (a stack without that position adds nothing).
pub fn overlay_codes(
    a: &SliceStack,
    b: &SliceStack,
    y_mm: f64,
) -> Result<ndarray::Array2<u8>, CompareError> {
    let [sx, _, sz] = grid_shift(a, b)?;
    let (nx, _, nz) = a.classes.dim();
    let (bx, _, bz) = b.classes.dim();
    let index = |s: &SliceStack| {
        let k = ((y_mm - s.origin_mm[1]) / s.spacing_mm).round();
        (k >= 0.0 && (k as usize) < s.len()).then_some(k as usize)
    };
    let (ja, jb) = (index(a), index(b));
    let mut out = ndarray::Array2::zeros((nx, nz));
    for ((ix, iz), v) in out.indexed_iter_mut() {
        let in_a = ja.is_some_and(|j| a.classes[[ix, j, iz]] != 0);
        let (qx, qz) = (ix as i64 - sx, iz as i64 - sz);
        let in_b = jb.is_some_and(|j| {
            qx >= 0
                && qz >= 0
                && (qx as usize) < bx
                && (qz as usize) < bz
                && b.classes[[qx as usize, j, qz as usize]] != 0
        });
        *v = u8::from(in_a) | (u8::from(in_b) << 1);
    }
    Ok(out)
}

/// Compares `a` with `b` (see the module docs); `max_offset_slices` bounds
/// the search along y.
pub fn compare(
    a: &SliceStack,
    b: &SliceStack,
    max_offset_slices: usize,
) -> Result<StackComparison, CompareError> {
    let [sx, sy, sz] = grid_shift(a, b)?;
    if a.classes.iter().all(|&c| c == 0) {
        return Err(CompareError::Empty("A"));
    }
    if b.classes.iter().all(|&c| c == 0) {
        return Err(CompareError::Empty("B"));
    }
    let (pixel_mm2, voxel_mm3) = (
        a.pixel_mm * a.pixel_mm,
        a.pixel_mm * a.pixel_mm * a.spacing_mm,
    );
    let (bx, by, bz) = b.classes.dim();
    // B's class at A's index (ix, j, iz) moved by `dj` slices.
    let b_at = |ix: usize, j: usize, iz: usize, dj: i64| -> u8 {
        let q = [ix as i64 - sx, j as i64 - sy + dj, iz as i64 - sz];
        if q[0] < 0 || q[1] < 0 || q[2] < 0 {
            return 0;
        }
        let q = [q[0] as usize, q[1] as usize, q[2] as usize];
        if q[0] >= bx || q[1] >= by || q[2] >= bz {
            return 0;
        }
        b.classes[q]
    };
    // Counts per class: [in A, in B, in both]; airway under key 0.
    let mut counts: BTreeMap<u8, [usize; 3]> = BTreeMap::new();
    // Per slice position (whole slices from A's first): [in A, in B, in both].
    let mut per_slice: BTreeMap<i64, [usize; 3]> = BTreeMap::new();
    for ((ix, j, iz), &ca) in a.classes.indexed_iter() {
        let cb = b_at(ix, j, iz, 0);
        let e = per_slice.entry(j as i64).or_default();
        if ca != 0 {
            e[0] += 1;
            counts.entry(0).or_default()[0] += 1;
            counts.entry(ca).or_default()[0] += 1;
        }
        if ca != 0 && cb != 0 {
            e[2] += 1;
            counts.entry(0).or_default()[2] += 1;
        }
        if ca != 0 && ca == cb {
            counts.entry(ca).or_default()[2] += 1;
        }
    }
    for ((_, j, _), &cb) in b.classes.indexed_iter() {
        let e = per_slice.entry(j as i64 + sy).or_default();
        if cb != 0 {
            e[1] += 1;
            counts.entry(0).or_default()[1] += 1;
            counts.entry(cb).or_default()[1] += 1;
        }
    }
    let regions = counts
        .iter()
        .map(|(&c, n)| RegionAgreement {
            region: if c == 0 { "airway" } else { region_name(c) },
            volume_a_mm3: n[0] as f64 * voxel_mm3,
            volume_b_mm3: n[1] as f64 * voxel_mm3,
            volume_both_mm3: n[2] as f64 * voxel_mm3,
        })
        .collect();
    let slices = per_slice
        .iter()
        .map(|(&j, n)| SliceAgreement {
            y_mm: a.origin_mm[1] + j as f64 * a.spacing_mm,
            area_a_mm2: n[0] as f64 * pixel_mm2,
            area_b_mm2: n[1] as f64 * pixel_mm2,
            area_both_mm2: n[2] as f64 * pixel_mm2,
        })
        .collect();
    let (na, nb) = (counts[&0][0], counts[&0][1]);
    let k = max_offset_slices as i64;
    let offsets = (-k..=k)
        .map(|dj| {
            let both = a
                .classes
                .indexed_iter()
                .filter(|&((ix, j, iz), &ca)| ca != 0 && b_at(ix, j, iz, dj) != 0)
                .count();
            (
                dj as f64 * a.spacing_mm,
                2.0 * both as f64 / (na + nb) as f64,
            )
        })
        .collect();
    Ok(StackComparison {
        regions,
        slices,
        offsets,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array3, s};

    fn stack(classes: Array3<u8>, origin_mm: [f64; 3]) -> SliceStack {
        SliceStack {
            classes,
            origin_mm,
            pixel_mm: 0.5,
            spacing_mm: 1.0,
            clipped_voxels: 0,
        }
    }

    /// A 10 × 4 × 10 block of right cavity in A; in B the same block one
    /// slice further on, with its upper half labelled left: every number is
    /// a count one can do by hand.
    #[test]
    fn a_block_and_its_copy_one_slice_on() {
        let mut ca = Array3::zeros((20, 6, 20));
        ca.slice_mut(s![5..15, 1..5, 5..15]).fill(1);
        let mut cb = Array3::zeros((20, 6, 20));
        cb.slice_mut(s![5..15, 2..6, 5..15]).fill(1);
        cb.slice_mut(s![5..15, 2..6, 10..15]).fill(2);
        let (a, b) = (stack(ca, [-5.0, 0.0, -5.0]), stack(cb, [-5.0, 0.0, -5.0]));
        let c = compare(&a, &b, 2).unwrap();
        let v = 0.25; // mm³ per voxel
        let airway = &c.regions[0];
        assert_eq!(airway.region, "airway");
        assert_eq!(airway.volume_a_mm3, 400.0 * v);
        assert_eq!(airway.volume_b_mm3, 400.0 * v);
        assert_eq!(airway.volume_both_mm3, 300.0 * v);
        assert_eq!(airway.dice(), Some(0.75));
        assert_eq!(airway.jaccard(), Some(0.6));
        // Right: A 400, B 200, both 3 slices × 50.
        let right = &c.regions[1];
        assert_eq!(right.region, "right");
        assert_eq!(right.dice(), Some(2.0 * 150.0 / 600.0));
        let left = &c.regions[2];
        assert_eq!((left.region, left.dice()), ("left", Some(0.0)));
        // Slices: y 0 empty in both, y 1 A only, y 2–4 both, y 5 B only.
        let d: Vec<Option<f64>> = c.slices.iter().map(|s| s.dice()).collect();
        assert_eq!(
            d,
            [None, Some(0.0), Some(1.0), Some(1.0), Some(1.0), Some(0.0)]
        );
        assert_eq!(c.slices[1].area_a_mm2, 25.0);
        // Moving B back one slice makes them one.
        assert_eq!(c.offsets.len(), 5);
        assert_eq!(c.best_offset(), (1.0, 1.0));
        assert_eq!(c.offsets[2], (0.0, 0.75));
    }

    #[test]
    fn origins_a_whole_number_of_pixels_apart_are_matched_up() {
        let mut ca = Array3::zeros((10, 3, 10));
        ca.slice_mut(s![2..6, .., 2..6]).fill(4);
        // B's grid starts 2 pixels (1 mm) further left and 1 slice earlier;
        // the same block in space.
        let mut cb = Array3::zeros((12, 4, 10));
        cb.slice_mut(s![4..8, 1..4, 2..6]).fill(4);
        let a = stack(ca, [0.0, 10.0, 0.0]);
        let b = stack(cb, [-1.0, 9.0, 0.0]);
        let c = compare(&a, &b, 0).unwrap();
        assert_eq!(c.airway_dice(), 1.0);
        assert_eq!(c.regions[1].region, "air");
        assert_eq!(c.slices.len(), 4);
        assert_eq!(c.slices[0].y_mm, 9.0);
        assert_eq!(c.slices[0].dice(), None);
    }

    #[test]
    fn the_overlay_marks_each_pixel_by_who_holds_it() {
        let mut ca = Array3::zeros((4, 2, 3));
        ca[[0, 1, 0]] = 1;
        ca[[1, 1, 0]] = 1;
        let mut cb = Array3::zeros((4, 2, 3));
        cb[[1, 0, 0]] = 2;
        cb[[2, 0, 0]] = 2;
        // B starts one slice later: its slice 0 is A's slice 1 (y = 1).
        let (a, b) = (stack(ca, [0.0; 3]), stack(cb, [0.0, 1.0, 0.0]));
        let o = overlay_codes(&a, &b, 1.0).unwrap();
        assert_eq!(o.column(0).to_vec(), [1, 3, 2, 0]);
        // y = 2 only B has; y = 0 only A.
        assert_eq!(overlay_codes(&a, &b, 2.0).unwrap().sum(), 0);
        assert_eq!(overlay_codes(&a, &b, 0.0).unwrap().sum(), 0);
    }

    #[test]
    fn grids_that_do_not_match_are_refused() {
        let mut ca = Array3::zeros((4, 2, 4));
        ca[[1, 1, 1]] = 1;
        let a = stack(ca.clone(), [0.0; 3]);
        let mut b = stack(ca.clone(), [0.0; 3]);
        b.pixel_mm = 0.25;
        assert!(matches!(compare(&a, &b, 1), Err(CompareError::Grid { .. })));
        let b = stack(ca.clone(), [0.2, 0.0, 0.0]);
        let e = compare(&a, &b, 1).unwrap_err();
        assert!(e.to_string().contains("not by whole pixels"), "{e}");
        let b = stack(Array3::zeros((4, 2, 4)), [0.0; 3]);
        assert_eq!(compare(&a, &b, 1), Err(CompareError::Empty("B")));
    }
}
