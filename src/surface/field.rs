//! A smooth scalar field from a stack of coronal cross-sections: the
//! per-slice **signed distance** of the airway, linearly interpolated between
//! slices by the iso-surface extractor.
//!
//! Shape-based interpolation (Raya & Udupa, "Shape-based interpolation of
//! multidimensional objects", IEEE Trans. Med. Imaging 9:32, 1990): each slice
//! is replaced by its signed distance map, so that the iso-surface between
//! two slices moves smoothly from one contour to the next instead of the
//! half-way staircase of a binary mask.
//!
//! Array contract: the output `values[[ix, iy, iz]]` has the stack's shape
//! restricted to the slices asked for, in **true-size mm**: inside pixels
//! (class ≠ 0) hold `+ (distance to the nearest outside pixel centre − p/2)`,
//! outside pixels `− (distance to the nearest inside pixel centre − p/2)`,
//! with `p` the true-size pixel, so the zero level passes half way between
//! an inside and an outside pixel centre (as the 0.5 level of a binary mask
//! does) and no sample is exactly zero. Values are clamped to `±clamp_mm`
//! (an empty slice is `−clamp_mm` everywhere). Distances are the exact 2-D
//! EDT ([`crate::prep::edt`]). Parallel over slices (rayon), serial inside.

use crate::prep::edt::squared_edt;
use crate::slice::SliceStack;
use ndarray::{Array3, Axis, s};
use rayon::prelude::*;

/// Signed distance (true-size mm) of slices `first..=last` of `stack`;
/// `scale` = true mm per normalised mm (AMS–choana / 60).
pub fn signed_distance(
    stack: &SliceStack,
    first: usize,
    last: usize,
    scale: f64,
    clamp_mm: f64,
) -> Array3<f64> {
    let (nx, _, nz) = stack.classes.dim();
    let p = stack.pixel_mm * scale;
    let slices: Vec<ndarray::Array2<f64>> = (first..=last)
        .into_par_iter()
        .map(|iy| {
            let sl = stack.classes.index_axis(Axis(1), iy);
            let inside = sl.mapv(|c| c != 0).insert_axis(Axis(1));
            let outside = inside.mapv(|b| !b);
            let any_in = inside.iter().any(|&b| b);
            let any_out = outside.iter().any(|&b| b);
            let d_to_out = squared_edt(&outside, [p, 1.0, p]);
            let d_to_in = squared_edt(&inside, [p, 1.0, p]);
            let mut out = ndarray::Array2::from_elem((nx, nz), -clamp_mm);
            if !any_in {
                return out;
            }
            for ((ix, _, iz), &b) in inside.indexed_iter() {
                let v = if b {
                    if any_out {
                        d_to_out[[ix, 0, iz]].sqrt() - 0.5 * p
                    } else {
                        clamp_mm
                    }
                } else {
                    -(d_to_in[[ix, 0, iz]].sqrt() - 0.5 * p)
                };
                out[[ix, iz]] = v.clamp(-clamp_mm, clamp_mm);
            }
            out
        })
        .collect();
    let mut values = Array3::zeros((nx, last + 1 - first, nz));
    for (k, sl) in slices.into_iter().enumerate() {
        values.slice_mut(s![.., k, ..]).assign(&sl);
    }
    values
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_distance_is_half_a_pixel_at_the_border_and_grows_inside() {
        // One slice: a 5-pixel-wide bar (ix 2..=6) in a 9 × 1 × 3 grid.
        let mut classes = Array3::zeros((9, 1, 3));
        for ix in 2..=6 {
            for iz in 0..3 {
                classes[[ix, 0, iz]] = 1u8;
            }
        }
        let st = SliceStack {
            classes,
            origin_mm: [0.0; 3],
            pixel_mm: 1.0,
            spacing_mm: 1.0,
            clipped_voxels: 0,
        };
        let d = signed_distance(&st, 0, 0, 2.0, 100.0);
        // True pixel = 2 mm: border pixels are 2 mm from the outside, so +1.
        assert!((d[[2, 0, 1]] - 1.0).abs() < 1e-12);
        assert!((d[[4, 0, 1]] - 5.0).abs() < 1e-12);
        assert!((d[[1, 0, 1]] + 1.0).abs() < 1e-12);
        assert!((d[[0, 0, 1]] + 3.0).abs() < 1e-12);
        // Clamped.
        let c = signed_distance(&st, 0, 0, 2.0, 2.5);
        assert_eq!(c[[4, 0, 1]], 2.5);
    }
}
