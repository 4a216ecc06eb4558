//! Stage `slice`: coronal cross-sections of the normalised frame (paper,
//! *Anatomical description*): planes of constant y at a fixed spacing over the
//! airway's extent, on one fixed pixel grid for every subject.
//!
//! Each pixel is sampled by trilinear interpolation of the per-class
//! indicator functions of the scan-grid mask; a pixel is airway when the
//! interpolated airway fraction is ≥ 0.5 and takes the class with the largest
//! interpolated weight, so thin passages do not vanish between voxels and
//! side identity is kept.
//!
//! Array contract of a [`SliceStack`]: `classes[[ix, iy, iz]]` with `ix` along
//! +x (patient left), `iy` the slice index along +y, `iz` along +z (superior);
//! pixel centres at `x = x0 + ix·pixel_mm`, `y = y0 + iy·spacing_mm`,
//! `z = z0 + iz·pixel_mm`, all in mm of the normalised frame.

use crate::align::Alignment;
use crate::frame::{Normalised, Point};
use crate::prep::AirwayMask;
use ndarray::{Array2, Array3, Axis};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of the `slice` stage.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SliceError {
    /// A parameter is out of range.
    #[error("parameter `{field}`: {message}")]
    Param {
        /// Parameter name.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The mask is empty.
    #[error("the airway mask is empty")]
    Empty,
}

/// Parameters of the slicing (the paper does not give them; these are ours).
/// The default grid covers the airway of all 27 NasalSeg cases in the
/// normalised frame (measured with the step-top AMS of [`crate::align::ams`]:
/// z −73.9…51.4 mm, x −25.5…28.4 mm, the x extremes 353 voxels of P016's
/// and 3 of two others') with a margin in z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SliceParams {
    /// Distance between coronal planes, mm of the normalised frame.
    pub spacing_mm: f64,
    /// Pixel size, mm of the normalised frame.
    pub pixel_mm: f64,
    /// Lateral extent [min, max] of the pixel grid (x, mm).
    pub x_range_mm: [f64; 2],
    /// Vertical extent [min, max] of the pixel grid (z, mm).
    pub z_range_mm: [f64; 2],
    /// Airway pieces of the stack (6-connected in 3-D, all classes together)
    /// smaller than this (mm³ of the normalised frame) are removed, the
    /// largest always kept. Resampling a thin oblique structure onto the
    /// slice grid splits off slivers joined to the rest by an edge or a
    /// corner only (NasalSeg P044: 6 pixels, one slice); the surface export
    /// drops them as separate pieces while a marching-cubes surface of the
    /// stack keeps them. The same size as the mask's
    /// [`crate::prep::MaskParams::min_component_mm3`] default. 0 keeps all.
    pub min_island_mm3: f64,
}

impl Default for SliceParams {
    fn default() -> Self {
        Self {
            spacing_mm: 1.0,
            pixel_mm: 0.25,
            x_range_mm: [-25.0, 25.0],
            z_range_mm: [-76.0, 54.0],
            min_island_mm3: 20.0,
        }
    }
}

impl SliceParams {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), SliceError> {
        let bad = |field, message: String| Err(SliceError::Param { field, message });
        if !(self.spacing_mm.is_finite() && self.spacing_mm > 0.0) {
            return bad("spacing_mm", format!("{} must be > 0", self.spacing_mm));
        }
        if !(self.pixel_mm.is_finite() && self.pixel_mm > 0.0) {
            return bad("pixel_mm", format!("{} must be > 0", self.pixel_mm));
        }
        if !(self.min_island_mm3.is_finite() && self.min_island_mm3 >= 0.0) {
            return bad(
                "min_island_mm3",
                format!("{} must be ≥ 0", self.min_island_mm3),
            );
        }
        for (f, r) in [
            ("x_range_mm", self.x_range_mm),
            ("z_range_mm", self.z_range_mm),
        ] {
            if !(r[0].is_finite() && r[1].is_finite() && r[1] > r[0]) {
                return bad(f, format!("{r:?} must be [min, max] with max > min"));
            }
            if (r[1] - r[0]) / self.pixel_mm > 8192.0 {
                return bad(
                    f,
                    format!(
                        "{r:?} at {} mm pixels is more than 8192 pixels",
                        self.pixel_mm
                    ),
                );
            }
        }
        Ok(())
    }
    fn nx(&self) -> usize {
        ((self.x_range_mm[1] - self.x_range_mm[0]) / self.pixel_mm).round() as usize + 1
    }
    fn nz(&self) -> usize {
        ((self.z_range_mm[1] - self.z_range_mm[0]) / self.pixel_mm).round() as usize + 1
    }
}

/// A stack of coronal cross-sections in the normalised frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SliceStack {
    /// Airway class per pixel (values of [`crate::prep::AirwayClass`]).
    pub classes: Array3<u8>,
    /// Position of the first pixel centre (x0, y0, z0), mm.
    pub origin_mm: [f64; 3],
    /// Pixel size, mm.
    pub pixel_mm: f64,
    /// Slice spacing, mm.
    pub spacing_mm: f64,
    /// Pixels of airway that fell outside the x/z grid (should be 0).
    pub clipped_voxels: usize,
}

impl SliceStack {
    /// Dice of the airway (class ≠ 0) of two stacks in the normalised frame:
    /// every airway pixel of `self` is compared with the nearest pixel of
    /// `other` (same pixel size and spacing; the origins may differ).
    pub fn airway_dice(&self, other: &SliceStack) -> f64 {
        let (a, b) = (self, other);
        let (na, nb) = (
            a.classes.iter().filter(|c| **c != 0).count(),
            b.classes.iter().filter(|c| **c != 0).count(),
        );
        let mut both = 0usize;
        for ((ix, iy, iz), c) in a.classes.indexed_iter() {
            if *c == 0 {
                continue;
            }
            let x = a.origin_mm[0] + ix as f64 * a.pixel_mm;
            let y = a.origin_mm[1] + iy as f64 * a.spacing_mm;
            let z = a.origin_mm[2] + iz as f64 * a.pixel_mm;
            let j = [
                ((x - b.origin_mm[0]) / b.pixel_mm).round(),
                ((y - b.origin_mm[1]) / b.spacing_mm).round(),
                ((z - b.origin_mm[2]) / b.pixel_mm).round(),
            ];
            if j.iter().any(|v| *v < 0.0) {
                continue;
            }
            if let Some(v) = b.classes.get([j[0] as usize, j[1] as usize, j[2] as usize]) {
                both += usize::from(*v != 0);
            }
        }
        2.0 * both as f64 / (na + nb) as f64
    }
    /// Number of slices.
    pub fn len(&self) -> usize {
        self.classes.shape()[1]
    }
    /// True when there are no slices.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// y (mm, normalised) of slice `i`.
    pub fn y_mm(&self, i: usize) -> f64 {
        self.origin_mm[1] + i as f64 * self.spacing_mm
    }
    /// Slice `i` as a 2-D array `[[ix, iz]]`.
    pub fn slice(&self, i: usize) -> Array2<u8> {
        self.classes.index_axis(Axis(1), i).to_owned()
    }
    /// Airway area of slice `i` in mm² of the normalised frame.
    pub fn area_mm2(&self, i: usize) -> f64 {
        self.classes
            .index_axis(Axis(1), i)
            .iter()
            .filter(|c| **c != 0)
            .count() as f64
            * self.pixel_mm
            * self.pixel_mm
    }
    /// The stack as a volume with its geometry (normalised frame, mm): written
    /// as NRRD with the frame named in a key/value.
    pub fn to_volume(&self) -> crate::volume::Volume<u8> {
        let g = crate::volume::Geometry::new(
            nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(
                self.pixel_mm,
                self.spacing_mm,
                self.pixel_mm,
            )),
            nalgebra::Vector3::from(self.origin_mm),
        )
        .expect("positive spacings");
        crate::volume::Volume {
            data: self.classes.clone(),
            geometry: g,
        }
    }
}

/// Slices `mask` (on its scan grid) in the normalised frame of `alignment`.
pub fn slice(
    mask: &AirwayMask,
    alignment: &Alignment,
    params: &SliceParams,
) -> Result<SliceStack, SliceError> {
    params.validate()?;
    let g = mask.classes.geometry;
    let data = &mask.classes.data;
    // Extent along y of the airway (voxel centres, normalised).
    let (mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut clipped, nx, nz) = (0usize, params.nx(), params.nz());
    for (idx, &c) in data.indexed_iter() {
        if c == 0 {
            continue;
        }
        let p = alignment.to_normalised(&g.index_to_world(nalgebra::Vector3::new(
            idx.0 as f64,
            idx.1 as f64,
            idx.2 as f64,
        )));
        ymin = ymin.min(p.mm.y);
        ymax = ymax.max(p.mm.y);
        let [xr, zr] = [params.x_range_mm, params.z_range_mm];
        if p.mm.x < xr[0] || p.mm.x > xr[1] || p.mm.z < zr[0] || p.mm.z > zr[1] {
            clipped += 1;
        }
    }
    if !ymin.is_finite() {
        return Err(SliceError::Empty);
    }
    if clipped > 0 {
        tracing::warn!(
            "{clipped} airway voxels lie outside the slice grid x {:?}, z {:?} mm",
            params.x_range_mm,
            params.z_range_mm
        );
    }
    // Slices on the lattice y = k·spacing covering the extent.
    let k0 = (ymin / params.spacing_mm).floor() as i64;
    let k1 = (ymax / params.spacing_mm).ceil() as i64;
    let ny = (k1 - k0 + 1) as usize;
    let y0 = k0 as f64 * params.spacing_mm;
    let inv = g.directions.try_inverse().expect("geometry is invertible");
    let dims = data.dim();
    let slices: Vec<Array2<u8>> = (0..ny)
        .into_par_iter()
        .map(|iy| {
            let y = y0 + iy as f64 * params.spacing_mm;
            let mut img = Array2::<u8>::zeros((nx, nz));
            for ix in 0..nx {
                for iz in 0..nz {
                    let p = Point::<Normalised>::new(
                        params.x_range_mm[0] + ix as f64 * params.pixel_mm,
                        y,
                        params.z_range_mm[0] + iz as f64 * params.pixel_mm,
                    );
                    let w = alignment.normalised_to_lps(&p);
                    let f = inv * (w.mm - g.origin);
                    img[[ix, iz]] = sample_class(data, dims, [f.x, f.y, f.z]);
                }
            }
            img
        })
        .collect();
    let mut classes = Array3::<u8>::zeros((nx, ny, nz));
    for (iy, s) in slices.into_iter().enumerate() {
        classes.index_axis_mut(Axis(1), iy).assign(&s);
    }
    let removed = remove_islands(&mut classes, params);
    if removed > 0 {
        tracing::debug!("{removed} pixels of small airway pieces removed from the stack");
    }
    Ok(SliceStack {
        classes,
        origin_mm: [params.x_range_mm[0], y0, params.z_range_mm[0]],
        pixel_mm: params.pixel_mm,
        spacing_mm: params.spacing_mm,
        clipped_voxels: clipped,
    })
}

/// Removes the 6-connected airway pieces of `classes` smaller than
/// [`SliceParams::min_island_mm3`] (the largest piece always stays);
/// returns the number of pixels removed.
fn remove_islands(classes: &mut Array3<u8>, params: &SliceParams) -> usize {
    use crate::prep::components::{Connectivity, label};
    if params.min_island_mm3 <= 0.0 {
        return 0;
    }
    let comps = label(&classes.mapv(|c| c != 0), Connectivity::Six);
    let Some(largest) = comps.largest() else {
        return 0;
    };
    let voxel_mm3 = params.pixel_mm * params.pixel_mm * params.spacing_mm;
    let small: Vec<bool> = (0..comps.sizes.len())
        .map(|i| {
            i as u32 + 1 != largest && comps.sizes[i] as f64 * voxel_mm3 < params.min_island_mm3
        })
        .collect();
    let mut removed = 0;
    for (c, &l) in classes.iter_mut().zip(comps.labels.iter()) {
        if l > 0 && small[l as usize - 1] {
            *c = 0;
            removed += 1;
        }
    }
    removed
}

/// Samples a code volume (e.g. the phantom's per-voxel passage codes) on the
/// pixel grid of `stack` (same slices, same pixels), through `alignment`.
///
/// Codes are categories, not numbers, so they are not interpolated: each
/// pixel takes the non-zero code with the largest trilinear weight among
/// the eight voxels around it (a weighted majority vote, ties to the lower
/// code) when the non-zero codes together weigh ≥ 0.5 — the rule the stack's
/// own classes follow — and 0 otherwise. A code volume that is non-zero
/// exactly where the mask is airway therefore gives a code at every airway
/// pixel of a stack sliced from that mask.
///
/// Array contract: `codes` is on its scan grid (any geometry); the result is
/// `[[ix, iy, iz]]` with the shape of `stack.classes`.
pub fn sample_codes(
    codes: &crate::volume::Volume<u8>,
    alignment: &Alignment,
    stack: &SliceStack,
) -> Array3<u8> {
    let g = codes.geometry;
    let inv = g.directions.try_inverse().expect("geometry is invertible");
    let (nx, ny, nz) = stack.classes.dim();
    let dims = codes.data.dim();
    let slices: Vec<Array2<u8>> = (0..ny)
        .into_par_iter()
        .map(|iy| {
            let mut img = Array2::<u8>::zeros((nx, nz));
            for ix in 0..nx {
                for iz in 0..nz {
                    let p = Point::<Normalised>::new(
                        stack.origin_mm[0] + ix as f64 * stack.pixel_mm,
                        stack.y_mm(iy),
                        stack.origin_mm[2] + iz as f64 * stack.pixel_mm,
                    );
                    let w = alignment.normalised_to_lps(&p);
                    let f = inv * (w.mm - g.origin);
                    img[[ix, iz]] = sample_vote(&codes.data, dims, [f.x, f.y, f.z]);
                }
            }
            img
        })
        .collect();
    let mut out = Array3::<u8>::zeros((nx, ny, nz));
    for (iy, s) in slices.into_iter().enumerate() {
        out.index_axis_mut(Axis(1), iy).assign(&s);
    }
    out
}

/// Weighted majority of the non-zero codes of the eight voxels around the
/// continuous index `f` (see [`sample_codes`]).
fn sample_vote(data: &Array3<u8>, dims: (usize, usize, usize), f: [f64; 3]) -> u8 {
    let base = f.map(|v| v.floor());
    let n = [dims.0 as f64, dims.1 as f64, dims.2 as f64];
    if (0..3).any(|a| base[a] < -1.0 || base[a] >= n[a]) {
        return 0;
    }
    let t = [f[0] - base[0], f[1] - base[1], f[2] - base[2]];
    let mut votes: [(u8, f64); 8] = [(0, 0.0); 8];
    let mut used = 0;
    let mut total = 0.0;
    for c in 0..8 {
        let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
        let idx = [
            base[0] + o[0] as f64,
            base[1] + o[1] as f64,
            base[2] + o[2] as f64,
        ];
        if (0..3).any(|a| idx[a] < 0.0 || idx[a] >= n[a]) {
            continue;
        }
        let v = data[[idx[0] as usize, idx[1] as usize, idx[2] as usize]];
        if v == 0 {
            continue;
        }
        let weight = (0..3)
            .map(|a| if o[a] == 1 { t[a] } else { 1.0 - t[a] })
            .product::<f64>();
        total += weight;
        match votes[..used].iter_mut().find(|(code, _)| *code == v) {
            Some(e) => e.1 += weight,
            None => {
                votes[used] = (v, weight);
                used += 1;
            }
        }
    }
    if total < 0.5 {
        return 0;
    }
    votes[..used]
        .iter()
        .copied()
        .fold((0u8, f64::NEG_INFINITY), |best, (code, w)| {
            if w > best.1 || (w == best.1 && code < best.0) {
                (code, w)
            } else {
                best
            }
        })
        .0
}

/// Trilinear interpolation of the class indicators at continuous index `f`.
fn sample_class(data: &Array3<u8>, dims: (usize, usize, usize), f: [f64; 3]) -> u8 {
    let base = f.map(|v| v.floor());
    let n = [dims.0 as f64, dims.1 as f64, dims.2 as f64];
    if (0..3).any(|a| base[a] < -1.0 || base[a] >= n[a]) {
        return 0;
    }
    let t = [f[0] - base[0], f[1] - base[1], f[2] - base[2]];
    let mut w = [0.0f64; 8]; // weight per class value 0..=7
    for c in 0..8 {
        let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
        let idx = [
            base[0] + o[0] as f64,
            base[1] + o[1] as f64,
            base[2] + o[2] as f64,
        ];
        if (0..3).any(|a| idx[a] < 0.0 || idx[a] >= n[a]) {
            continue;
        }
        let weight = (0..3)
            .map(|a| if o[a] == 1 { t[a] } else { 1.0 - t[a] })
            .product::<f64>();
        let v = data[[idx[0] as usize, idx[1] as usize, idx[2] as usize]] as usize;
        w[v.min(7)] += weight;
    }
    let airway: f64 = w[1..].iter().sum();
    if airway < 0.5 {
        return 0;
    }
    let mut best = 1;
    for c in 2..8 {
        if w[c] > w[best] {
            best = c;
        }
    }
    best as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::align::{Landmarks, Plane};
    use crate::volume::{Geometry, Volume};

    /// An unscaled alignment (AMS at the LPS origin, choana 60 mm posterior)
    /// and a block mask whose code volume has two codes split at z = 4.5.
    #[test]
    fn codes_are_sampled_where_the_mask_is_airway() {
        let lm = Landmarks {
            ams: [0.0, 0.0, 0.0],
            choana: [0.0, 60.0, 0.0],
            midsagittal: Plane {
                point: [0.0, 0.0, 0.0],
                normal: [1.0, 0.0, 0.0],
            },
        };
        let a = Alignment::from_landmarks(&lm, 60.0).unwrap();
        let g = Geometry::from_spacing([1.0, 1.0, 1.0], [-5.0, 0.0, 0.0]).unwrap();
        let dims = (11, 20, 10);
        let classes = Array3::from_shape_fn(dims, |(i, j, k)| {
            u8::from((2..=8).contains(&i) && (3..=15).contains(&j) && (1..=8).contains(&k))
        });
        let codes = Array3::from_shape_fn(dims, |(i, j, k)| {
            if classes[[i, j, k]] == 0 {
                0
            } else if k <= 4 {
                11
            } else {
                13
            }
        });
        let mask = AirwayMask {
            classes: Volume {
                data: classes,
                geometry: g,
            },
        };
        let params = SliceParams {
            spacing_mm: 1.0,
            pixel_mm: 0.5,
            x_range_mm: [-6.0, 6.0],
            z_range_mm: [-1.0, 10.0],
            min_island_mm3: 0.0,
        };
        let stack = slice(&mask, &a, &params).unwrap();
        let sampled = sample_codes(
            &Volume {
                data: codes,
                geometry: g,
            },
            &a,
            &stack,
        );
        assert_eq!(sampled.dim(), stack.classes.dim());
        let mut n = [0usize; 2];
        for ((ix, iy, iz), &c) in sampled.indexed_iter() {
            assert_eq!(c != 0, stack.classes[[ix, iy, iz]] != 0, "({ix},{iy},{iz})");
            let z = stack.origin_mm[2] + iz as f64 * stack.pixel_mm;
            if c != 0 {
                // Majority: below the split plane 11, above it 13; on it (z = 4.5) a tie, the lower code.
                let want = if z <= 4.5 { 11 } else { 13 };
                assert_eq!(c, want, "z = {z}");
                n[(c == 13) as usize] += 1;
            }
        }
        assert!(n[0] > 100 && n[1] > 100, "{n:?}");
    }

    #[test]
    fn islands_joined_by_a_corner_only_are_removed_and_the_largest_kept() {
        use ndarray::s;
        // A 10 × 10 × 10 block and a 2-pixel sliver touching it at a corner.
        let mut classes = Array3::<u8>::zeros((14, 14, 14));
        classes.slice_mut(s![0..10, 0..10, 0..10]).fill(1);
        classes[[10, 10, 10]] = 2;
        classes[[11, 10, 10]] = 2;
        let p = SliceParams {
            pixel_mm: 1.0,
            spacing_mm: 1.0,
            min_island_mm3: 3.0,
            ..Default::default()
        };
        let mut c = classes.clone();
        assert_eq!(remove_islands(&mut c, &p), 2);
        assert_eq!(c.iter().filter(|&&v| v != 0).count(), 1000);
        // At exactly 2 mm³ the sliver is not smaller than the limit.
        let mut c = classes.clone();
        let p2 = SliceParams {
            min_island_mm3: 2.0,
            ..p.clone()
        };
        assert_eq!(remove_islands(&mut c, &p2), 0);
        // 0 keeps all; a lone piece is the largest and stays.
        let mut c = classes.clone();
        let p0 = SliceParams {
            min_island_mm3: 0.0,
            ..p.clone()
        };
        assert_eq!(remove_islands(&mut c, &p0), 0);
        let mut lone = Array3::<u8>::zeros((3, 3, 3));
        lone[[1, 1, 1]] = 1;
        assert_eq!(remove_islands(&mut lone, &p), 0);
    }
}
