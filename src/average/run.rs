//! One averaging pass for one deformation family: register every subject's
//! slices to the template, take the mean control points, warp and count.

use super::warp::{Grid, SliceImage};
use super::{Coverage, backward_map, mean_control};
use crate::register::{Deformation, RegisterParams, Registration, register};
use crate::skeleton::stack::SliceSkeleton;
use crate::slice::SliceStack;
use crate::template::{TemplateSlice, slice_key};
use ndarray::Axis;
use rayon::prelude::*;
use std::collections::{BTreeMap, BTreeSet};

/// Decimated target points of a subject's slices, keyed by slice position.
pub fn targets(
    skeleton: &[SliceSkeleton],
    spacing_mm: f64,
    cell_mm: f64,
) -> BTreeMap<i64, Vec<[f64; 2]>> {
    crate::template::skeleton_points(skeleton, spacing_mm, cell_mm)
}

/// What registration reads of one subject: its decimated target points per
/// slice and the slice positions that hold airway. Computed once per study
/// (it is also the medoid's input), a quarter the size of the skeleton.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SubjectTargets {
    /// Decimated skeleton points, keyed by slice position ([`targets`]).
    pub points: BTreeMap<i64, Vec<[f64; 2]>>,
    /// Keys of the slices with airway pixels.
    pub present: BTreeSet<i64>,
}

impl SubjectTargets {
    /// The targets of a subject's skeleton, decimated to cells of `cell_mm`.
    pub fn of(skeleton: &[SliceSkeleton], spacing_mm: f64, cell_mm: f64) -> Self {
        Self {
            points: targets(skeleton, spacing_mm, cell_mm),
            present: skeleton
                .iter()
                .filter(|s| s.airway_pixels > 0)
                .map(|s| slice_key(s.y_mm, spacing_mm))
                .collect(),
        }
    }
}

/// Registers one subject to every template slice it has (`None` where the
/// subject has no slice at that position).
pub fn register_subject(
    template: &[TemplateSlice],
    subject: &SubjectTargets,
    spacing_mm: f64,
    deformation: Deformation,
    params: &RegisterParams,
) -> Vec<Option<Registration>> {
    template
        .par_iter()
        .map(|ts| {
            let key = slice_key(ts.y_mm, spacing_mm);
            if !subject.present.contains(&key) {
                return None;
            }
            let target = subject.points.get(&key).map(Vec::as_slice).unwrap_or(&[]);
            Some(register(&ts.points, target, deformation, &params.rpm))
        })
        .collect()
}

/// The slice grid of a stack.
pub fn stack_grid(stack: &SliceStack) -> Grid {
    Grid {
        x0_mm: stack.origin_mm[0],
        z0_mm: stack.origin_mm[2],
        pixel_mm: stack.pixel_mm,
        nx: stack.classes.len_of(Axis(0)),
        nz: stack.classes.len_of(Axis(2)),
    }
}

/// Warps one subject into `coverage`: for each template slice `j` with a
/// registration and a mean, its slice image by the backward map `Ȳⱼ → Yₖⱼ`.
/// A registration that failed (or a template slice placed by alignment
/// only) is warped by the identity, so the subject still counts there.
pub fn add_subject(
    coverage: &mut Coverage,
    stack: &SliceStack,
    regs: &[Option<Registration>],
    means: &[Option<Vec<[f64; 2]>>],
    grid_px: usize,
) {
    let grid = stack_grid(stack);
    let spacing = stack.spacing_mm;
    let by_key: BTreeMap<i64, usize> = (0..stack.len())
        .map(|i| (slice_key(stack.y_mm(i), spacing), i))
        .collect();
    let mut images = Vec::with_capacity(coverage.y_mm.len());
    let mut maps = Vec::with_capacity(coverage.y_mm.len());
    for (j, y) in coverage.y_mm.iter().enumerate() {
        let Some(Some(reg)) = regs.get(j) else {
            images.push(None);
            maps.push(None);
            continue;
        };
        let Some(&i) = by_key.get(&slice_key(*y, spacing)) else {
            images.push(None);
            maps.push(None);
            continue;
        };
        images.push(Some(SliceImage {
            classes: stack.classes.index_axis(Axis(1), i),
            grid,
        }));
        let map = match (&means[j], reg.failure.is_none()) {
            // Warped by the family the registration used (a fallback for
            // degenerate or nasopharynx slices).
            (Some(m), true) => backward_map(m, &reg.control, reg.deformation),
            _ => backward_map(&[], &[], Deformation::None),
        };
        maps.push(map);
    }
    coverage.add(&images, &maps, grid_px);
}

/// Registrations of all subjects and their mean control points.
pub struct Pass {
    /// The deformation family.
    pub deformation: Deformation,
    /// `regs[k][j]`.
    pub regs: Vec<Vec<Option<Registration>>>,
    /// `Ȳⱼ`.
    pub means: Vec<Option<Vec<[f64; 2]>>>,
}

/// Registers every subject (parallel over subjects and slices).
pub fn register_all(
    template: &[TemplateSlice],
    subjects: &[SubjectTargets],
    spacing_mm: f64,
    deformation: Deformation,
    params: &RegisterParams,
) -> Pass {
    let regs: Vec<Vec<Option<Registration>>> = subjects
        .par_iter()
        .map(|s| register_subject(template, s, spacing_mm, deformation, params))
        .collect();
    let means = mean_control(&regs, template.len());
    Pass {
        deformation,
        regs,
        means,
    }
}
