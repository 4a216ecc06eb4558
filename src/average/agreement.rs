//! The paper's own validation of the average: its key landmarks located
//! on the average geometry against the mean of the individuals'
//! (`landmark_agreement.csv`).
//!
//! - `ams`, `choana`: found on the average's median-mask stack by the
//!   label-map landmark finder (the normalised frame has the orientation of
//!   LPS, so it applies unchanged), against the mean of the same finder run
//!   on every individual's own stack. Like for like: in their scans the
//!   individuals have them at (0, 0, 0) and (0, 60, 0) by construction, but
//!   the AMS surrogate found again on a 1-mm slice stack moves by up to 5 mm
//!   along y (measured on the synthetic cohort), so comparing the average's
//!   stack with the scan-space definition would measure the finder, not the
//!   average.
//! - `branch_right`, `branch_left` per slice: the main branch point of the
//!   average's labelled slice against the mean of the individuals' main
//!   branch points at that position (subjects that have one).

use crate::align::landmarks::from_label_mask;
use crate::prep::AirwayMask;
use crate::skeleton::SkeletonParams;
use crate::skeleton::label::Side;
use crate::skeleton::stack::{SliceSkeleton, label_classes, slice_geometry};
use crate::slice::SliceStack;
use crate::template::slice_key;
use ndarray::Axis;
use rayon::prelude::*;
use std::collections::BTreeMap;

/// One row of `landmark_agreement.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct AgreementRow {
    /// `ams`, `choana`, `branch_right`, `branch_left`.
    pub name: String,
    /// Slice position (mm, normalised), the mean's y for AMS and choana.
    pub y_mm: f64,
    /// On the average: x, y, z (mm, normalised).
    pub average: [f64; 3],
    /// Mean of the individuals: x, y, z.
    pub mean: [f64; 3],
    /// Subjects in the mean.
    pub n: usize,
}

impl AgreementRow {
    /// Euclidean distance, mm.
    pub fn distance_mm(&self) -> f64 {
        (0..3)
            .map(|i| (self.average[i] - self.mean[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    }
}

/// Landmark agreement of an average stack with its subjects.
/// AMS and choana (mm, normalised frame).
pub type AmsChoana = ([f64; 3], [f64; 3]);

/// AMS and choana found on a normalised stack, `None` when the finder fails.
pub fn stack_landmarks(stack: &SliceStack) -> Option<AmsChoana> {
    let mask = AirwayMask {
        classes: stack.to_volume(),
    };
    from_label_mask(&mask).ok().map(|l| (l.ams, l.choana))
}

/// Landmark agreement of an average stack with its subjects: `individual`
/// holds [`stack_landmarks`] of every subject's stack.
pub fn agreement(
    average: &SliceStack,
    subjects: &[&[SliceSkeleton]],
    individual: &[Option<AmsChoana>],
    skeleton: &SkeletonParams,
) -> (Vec<AgreementRow>, Vec<String>) {
    let mut rows = Vec::new();
    let mut warnings = Vec::new();
    let found: Vec<AmsChoana> = individual.iter().flatten().copied().collect();
    // The average's landmarks and its slices' branch points are independent:
    // computed side by side, each slice on its own (rows in slice order).
    let (on_average, branch_rows) = rayon::join(
        || stack_landmarks(average),
        || branch_rows(average, subjects, skeleton),
    );
    match (on_average, found.is_empty()) {
        (Some((ams, choana)), false) => {
            let n = found.len() as f64;
            let mean = |f: fn(&AmsChoana) -> [f64; 3]| {
                found.iter().map(f).fold([0.0; 3], |a, p| {
                    [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n]
                })
            };
            for (name, avg, m) in [
                ("ams", ams, mean(|x| x.0)),
                ("choana", choana, mean(|x| x.1)),
            ] {
                rows.push(AgreementRow {
                    name: name.into(),
                    y_mm: m[1],
                    average: avg,
                    mean: m,
                    n: found.len(),
                });
            }
        }
        (None, _) => warnings.push("average: no AMS/choana found on the average".into()),
        (_, true) => warnings.push("average: no AMS/choana found on any subject's stack".into()),
    }
    rows.extend(branch_rows);
    (rows, warnings)
}

/// The `branch_right` / `branch_left` rows: per slice of the average (in
/// order), its main branch points against the individuals' mean there.
fn branch_rows(
    average: &SliceStack,
    subjects: &[&[SliceSkeleton]],
    skeleton: &SkeletonParams,
) -> Vec<AgreementRow> {
    let g = slice_geometry(average);
    let spacing = average.spacing_mm;
    // Individuals' branch points by (slice, side).
    let mut ind: BTreeMap<(i64, Side), Vec<[f64; 2]>> = BTreeMap::new();
    for s in subjects {
        for sl in s.iter() {
            for (side, b) in &sl.branch_points {
                ind.entry((slice_key(sl.y_mm, spacing), *side))
                    .or_default()
                    .push(*b);
            }
        }
    }
    let per_slice: Vec<Vec<AgreementRow>> = (0..average.len())
        .into_par_iter()
        .map(|j| {
            let y = average.y_mm(j);
            let c = average.classes.index_axis(Axis(1), j);
            match label_classes(c, &g, y, skeleton) {
                Ok((sk, _)) => slice_rows(&sk.branch_points, y, spacing, &ind),
                Err(_) => Vec::new(),
            }
        })
        .collect();
    per_slice.into_iter().flatten().collect()
}

/// The rows of one slice of the average at `y` with `branch_points`.
fn slice_rows(
    branch_points: &[(Side, [f64; 2])],
    y: f64,
    spacing: f64,
    ind: &BTreeMap<(i64, Side), Vec<[f64; 2]>>,
) -> Vec<AgreementRow> {
    branch_points
        .iter()
        .filter_map(|(side, b)| {
            let name = match side {
                Side::Right => "branch_right",
                Side::Left => "branch_left",
                Side::Common => return None,
            };
            let pts = ind.get(&(slice_key(y, spacing), *side))?;
            let n = pts.len();
            let m = pts.iter().fold([0.0, 0.0], |a, p| {
                [a[0] + p[0] / n as f64, a[1] + p[1] / n as f64]
            });
            Some(AgreementRow {
                name: name.into(),
                y_mm: y,
                average: [b[0], y, b[1]],
                mean: [m[0], y, m[1]],
                n,
            })
        })
        .collect()
}
