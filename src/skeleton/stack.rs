//! Passage labels of a whole coronal stack ([`crate::slice::SliceStack`]),
//! and the compact labelled skeleton ([`SliceSkeleton`]) that registration,
//! the template and feature matching read of a subject.
//!
//! Each slice becomes a mask [`Image`] in the slice frame of [`super::label`]
//! (`x` patient left, `z` superior, mm of the normalised frame) with the
//! stack's classes beside it as the cavity label image, and is labelled by
//! [`label_slice`]: right / left from the classes (1 right cavity, 2 left
//! cavity, 3 nasopharynx = side `common`, see [`STACK_CAVITY_LABELS`]),
//! unsided air (class 4, CT input) by the mid-sagittal plane `x = 0`.
//!
//! Choice where the paper is silent: a slice at or behind the choana
//! (`y ≥ 60 mm`, the normalised AMS–choana distance) whose airway has no
//! sided class (CT input) is all `common`; with label input the classes
//! decide, so cavity pixels behind the choana keep their side.

use super::label::{CavityLabels, Passage, Side, SliceLabels, label_slice};
use super::{SkeletonError, SkeletonParams};
use crate::slice::SliceStack;
use crate::volume::{Geometry2, Image};
use nalgebra::Vector2;
use ndarray::{ArrayView2, Axis};
use rayon::prelude::*;

/// The cavity label values of a slice stack's classes
/// ([`crate::prep::AirwayClass`]: 1 right, 2 left, 3 nasopharynx).
pub const STACK_CAVITY_LABELS: CavityLabels = CavityLabels {
    right: 1,
    left: 2,
    nasopharynx: 3,
};

/// The slice frame of a stack: pixel `(ix, iz)` at
/// `(x, z) = (x0 + ix·pixel, z0 + iz·pixel)` mm.
pub fn slice_geometry(stack: &SliceStack) -> Geometry2 {
    Geometry2 {
        directions: nalgebra::Matrix2::new(stack.pixel_mm, 0.0, 0.0, stack.pixel_mm),
        origin: nalgebra::Vector2::new(stack.origin_mm[0], stack.origin_mm[2]),
    }
}

/// Slice `i` of `stack` as an airway mask and a cavity label image
/// (values of [`crate::prep::AirwayClass`]), both in the slice frame.
pub fn slice_images(stack: &SliceStack, i: usize) -> (Image<bool>, Image<i32>) {
    let s = stack.slice(i);
    let geometry = slice_geometry(stack);
    (
        Image {
            data: s.mapv(|c| c != 0),
            geometry,
        },
        Image {
            data: s.mapv(i32::from),
            geometry,
        },
    )
}

/// Labels one slice given as classes `[[ix, iz]]` (values of
/// [`crate::prep::AirwayClass`]) on `geometry` at position `y_mm` (see the
/// module docs).
pub fn label_classes_slice(
    classes: ArrayView2<u8>,
    geometry: &Geometry2,
    y_mm: f64,
    params: &SkeletonParams,
) -> Result<SliceLabels, SkeletonError> {
    let mask = Image {
        data: classes.mapv(|c| c != 0),
        geometry: *geometry,
    };
    let cavity = Image {
        data: classes.mapv(i32::from),
        geometry: *geometry,
    };
    let sided = cavity.data.iter().any(|&c| c == 1 || c == 2);
    let nasopharynx = !sided && y_mm >= crate::align::transform::NORMALISED_AMS_CHOANA_MM;
    label_slice(
        &mask,
        Some(&cavity),
        nasopharynx,
        &STACK_CAVITY_LABELS,
        params,
    )
}

/// Labels slice `i` of `stack` (see the module docs).
pub fn label_stack_slice(
    stack: &SliceStack,
    i: usize,
    params: &SkeletonParams,
) -> Result<SliceLabels, SkeletonError> {
    label_classes_slice(
        stack.classes.index_axis(Axis(1), i),
        &slice_geometry(stack),
        stack.y_mm(i),
        params,
    )
}

/// Labels every slice of `stack` (rayon over slices; each slice is serial,
/// so the result does not depend on the thread count).
pub fn label_stack(
    stack: &SliceStack,
    params: &SkeletonParams,
) -> Result<Vec<SliceLabels>, SkeletonError> {
    params.validate()?;
    (0..stack.len())
        .into_par_iter()
        .map(|i| label_stack_slice(stack, i, params))
        .collect()
}

/// One labelled skeleton point.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SkeletonPoint {
    /// `[x, z]`, mm of the normalised frame.
    pub xz: [f64; 2],
    /// Side.
    pub side: Side,
    /// Passage label.
    pub passage: Passage,
}

/// The labelled skeleton of one slice: what registration, the template and
/// feature matching read of a subject (compact: skeleton pixels only).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SliceSkeleton {
    /// Slice position, mm (normalised frame).
    pub y_mm: f64,
    /// Skeleton pixels.
    pub points: Vec<SkeletonPoint>,
    /// Main branch points found, per side, `[x, z]` mm.
    pub branch_points: Vec<(Side, [f64; 2])>,
    /// Airway pixels of the slice.
    pub airway_pixels: usize,
    /// Sides that needed the no-branch-point fallback.
    pub no_branch_point: Vec<Side>,
}

/// The compact skeleton of a labelled slice.
pub fn summarise(labels: &SliceLabels, geometry: &Geometry2, y_mm: f64) -> SliceSkeleton {
    let pos = |p: [usize; 2]| {
        let v = geometry.origin + geometry.directions * Vector2::new(p[0] as f64, p[1] as f64);
        [v[0], v[1]]
    };
    let mut out = SliceSkeleton {
        y_mm,
        points: Vec::new(),
        branch_points: Vec::new(),
        airway_pixels: labels.side.iter().filter(|s| s.is_some()).count(),
        no_branch_point: Vec::new(),
    };
    for s in &labels.sides {
        for ((i, j), &on) in s.skeleton.indexed_iter() {
            if on {
                out.points.push(SkeletonPoint {
                    xz: pos([i, j]),
                    side: s.side,
                    passage: s.passage[[i, j]].unwrap_or(Passage::Common),
                });
            }
        }
        if let Some(b) = s.main_branch_point {
            out.branch_points.push((s.side, pos(b)));
        }
        if s.warning.is_some() && s.side != Side::Common {
            out.no_branch_point.push(s.side);
        }
    }
    out
}

/// Labels one slice (classes `[[ix, iz]]`) and returns its compact skeleton
/// beside the full labels.
pub fn label_classes(
    classes: ArrayView2<u8>,
    geometry: &Geometry2,
    y_mm: f64,
    params: &SkeletonParams,
) -> Result<(SliceSkeleton, SliceLabels), SkeletonError> {
    let labels = label_classes_slice(classes, geometry, y_mm, params)?;
    Ok((summarise(&labels, geometry, y_mm), labels))
}

/// The compact labelled skeleton of every slice of a stack (rayon over
/// slices; each slice is serial, so the result does not depend on threads).
pub fn skeletonise_stack(
    stack: &SliceStack,
    params: &SkeletonParams,
) -> Result<Vec<SliceSkeleton>, SkeletonError> {
    params.validate()?;
    let g = slice_geometry(stack);
    (0..stack.len())
        .into_par_iter()
        .map(|i| {
            label_classes(
                stack.classes.index_axis(Axis(1), i),
                &g,
                stack.y_mm(i),
                params,
            )
            .map(|r| r.0)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Passage, Side};
    use ndarray::Array3;

    /// A stack of two slices: a right-cavity block at x < 0, a left one at
    /// x > 0 and a nasopharynx block behind the choana (unsided air).
    #[test]
    fn sides_come_from_classes_and_the_choana() {
        let (nx, nz) = (21, 11);
        let mut classes = Array3::<u8>::zeros((nx, 2, nz));
        for iz in 3..8 {
            for ix in 2..8 {
                classes[[ix, 0, iz]] = 1;
                classes[[ix, 1, iz]] = 4;
            }
            for ix in 13..19 {
                classes[[ix, 0, iz]] = 2;
                classes[[ix, 1, iz]] = 4;
            }
        }
        let stack = SliceStack {
            classes,
            origin_mm: [-5.0, 59.0, 0.0],
            pixel_mm: 0.5,
            spacing_mm: 1.0,
            clipped_voxels: 0,
        };
        let g = slice_geometry(&stack);
        assert_eq!(g.origin, nalgebra::Vector2::new(-5.0, 0.0));
        let out = label_stack(&stack, &SkeletonParams::default()).unwrap();
        assert_eq!(out.len(), 2);
        // y = 59: sided by class; blocks have no branch point: common passage.
        assert_eq!(out[0].side[[4, 5]], Some(Side::Right));
        assert_eq!(out[0].side[[15, 5]], Some(Side::Left));
        assert_eq!(out[0].passage[[4, 5]], Some(Passage::Common));
        assert_eq!(out[0].warnings.len(), 2);
        assert_eq!(out[0].side[[0, 0]], None);
        // y = 60: unsided air at the choana is the nasopharynx.
        assert_eq!(out[1].side[[4, 5]], Some(Side::Common));
        assert_eq!(out[1].side[[15, 5]], Some(Side::Common));
        assert!(out[1].warnings.is_empty());
    }
}
