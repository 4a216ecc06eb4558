//! The labelled skeleton of every slice of a [`SliceStack`]: what
//! registration, the template and feature matching read of a subject.
//!
//! Each slice is split into sides by its cavity classes (right 1, left 2,
//! nasopharynx 3 = common; class 4, side unknown, by the mid-sagittal plane)
//! and labelled with [`label_slice`]; its skeleton pixels are kept as points
//! `[x, z]` in mm of the normalised frame with their side and passage.

use super::label::{CavityLabels, Passage, Side, label_slice};
use super::{SkeletonError, SkeletonParams};
use crate::slice::SliceStack;
use crate::volume::{Geometry2, Image};
use nalgebra::{Matrix2, Vector2};
use ndarray::{Array2, ArrayView2};
use rayon::prelude::*;

/// One labelled skeleton point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkeletonPoint {
    /// `[x, z]`, mm of the normalised frame.
    pub xz: [f64; 2],
    /// Side.
    pub side: Side,
    /// Passage label.
    pub passage: Passage,
}

/// The labelled skeleton of one slice.
#[derive(Debug, Clone, PartialEq)]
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

/// Geometry of slice pixels `(ix, iz)` of a stack: `(x, z)` in mm.
pub fn slice_geometry(stack: &SliceStack) -> Geometry2 {
    Geometry2 {
        directions: Matrix2::from_diagonal(&Vector2::new(stack.pixel_mm, stack.pixel_mm)),
        origin: Vector2::new(stack.origin_mm[0], stack.origin_mm[2]),
    }
}

/// Labels of the stack's cavity classes as [`CavityLabels`].
pub const STACK_CLASSES: CavityLabels = CavityLabels {
    right: 1,
    left: 2,
    nasopharynx: 3,
};

/// Labels one slice (`classes[[ix, iz]]`, values of `AirwayClass`).
pub fn label_classes(
    classes: ArrayView2<u8>,
    geometry: &Geometry2,
    y_mm: f64,
    params: &SkeletonParams,
) -> Result<(SliceSkeleton, super::label::SliceLabels), SkeletonError> {
    let mask = Image {
        data: classes.mapv(|c| c != 0),
        geometry: *geometry,
    };
    let cavity = Image {
        data: classes.mapv(i32::from),
        geometry: *geometry,
    };
    let airway_pixels = mask.data.iter().filter(|b| **b).count();
    let mut out = SliceSkeleton {
        y_mm,
        points: Vec::new(),
        branch_points: Vec::new(),
        airway_pixels,
        no_branch_point: Vec::new(),
    };
    let labels = label_slice(&mask, Some(&cavity), false, &STACK_CLASSES, params)?;
    let pos = |p: [usize; 2]| {
        let v = geometry.origin + geometry.directions * Vector2::new(p[0] as f64, p[1] as f64);
        [v[0], v[1]]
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
    Ok((out, labels))
}

/// Labels every slice of a stack (in parallel over slices; each slice is
/// labelled by the serial kernel, so the result does not depend on threads).
pub fn skeletonise_stack(
    stack: &SliceStack,
    params: &SkeletonParams,
) -> Result<Vec<SliceSkeleton>, SkeletonError> {
    let g = slice_geometry(stack);
    (0..stack.len())
        .into_par_iter()
        .map(|i| {
            let c: Array2<u8> = stack.slice(i);
            label_classes(c.view(), &g, stack.y_mm(i), params).map(|r| r.0)
        })
        .collect()
}
