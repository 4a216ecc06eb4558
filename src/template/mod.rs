//! Stage `template`: the reference skeleton every subject is registered to,
//! and its control points (paper, *Matching procedure*, Figs. 11–12).
//!
//! The paper's Carleton-Civic template is not public, so the template is
//! built from the data:
//! 1. **Medoid**: the subject whose labelled skeleton stack is closest to all
//!    others ([`medoid`]): the distance between two stacks is the mean, over
//!    the slice positions either has, of the symmetric mean nearest-point
//!    (chamfer) distance between their skeleton points, a position only one
//!    of them has counting `missing_slice_penalty_mm`.
//! 2. **Left–right symmetric** ([`symmetrise`]): one side (`mirror_side`,
//!    default right) is mirrored across the mid-sagittal plane `x = 0`, so
//!    that left and right control points are paired (point `i` of the left
//!    side is the mirror of point `i` of the right side).
//! 3. **Control points** ([`TemplateSlice::build`]): the labelled skeleton of
//!    each symmetric slice (the `skeleton` stage), every curve simplified by
//!    Ramer–Douglas–Peucker with tolerance `rdp_epsilon_mm` ([`rdp`]); the
//!    kept vertices, merged when closer than `merge_mm`, are the control
//!    points. Each carries its side, passage label, curve and its neighbours
//!    along the curve (`before`, `after`; end vertices have none and are
//!    fixed landmarks), which become semilandmarks in the shape analysis.
//!    Nasopharynx slices (only the common side) are placed by the alignment
//!    only (see [`TemplateSlice::build`]).
//! 4. **Extent** ([`Extent`], `extent`): by default the template covers the
//!    slice positions where at least half of the subjects have airway
//!    ([`population_range`]), not the template subject's own: its slices
//!    outside are dropped, and positions inside that it lacks get a slice
//!    made the same way from the subjects' aligned median
//!    (`pipeline::average`). So the average's extent is the population's,
//!    not an accident of which subject won the medoid.
//! 5. The paper's step 5 (the skeleton of the median mask becomes the next
//!    template) is run by the `average` stage `iterations − 1` times; the
//!    median mask is made symmetric the same way.

pub mod rdp;

use crate::register::{TemplatePoints, decimate};
use crate::skeleton::label::{Passage, Side};
use crate::skeleton::stack::{SkeletonPoint, SliceSkeleton, label_classes};
use crate::skeleton::{SkeletonError, SkeletonParams};
use crate::study::ParamError;
use crate::volume::Geometry2;
use ndarray::{Array2, ArrayView2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use thiserror::Error;

/// Errors of the template stage.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TemplateError {
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The slice grid is not symmetric about x = 0.
    #[error("the slice grid x range {0:?} is not symmetric about x = 0; cannot mirror")]
    Asymmetric([f64; 2]),
    /// No subjects.
    #[error("no subject to build a template from")]
    NoSubjects,
    /// Skeleton stage failure.
    #[error(transparent)]
    Skeleton(#[from] SkeletonError),
}

/// Parameters of the template (`[template]` in a study file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TemplateParams {
    /// RDP tolerance, mm of the normalised frame (the paper's "ε = 1", units unstated).
    pub rdp_epsilon_mm: f64,
    /// Template builds (paper step 5): 1 = the medoid only.
    pub iterations: u32,
    /// The side mirrored onto the other to make the template symmetric.
    pub mirror_side: Side,
    /// Distance charged for a slice position only one of two subjects has (medoid).
    pub missing_slice_penalty_mm: f64,
    /// Control points of one side closer than this are merged.
    pub merge_mm: f64,
    /// The template's subject, by id, instead of the medoid: two studies of
    /// the same subjects (say CT and labels) then share one template, so
    /// their averages differ only by what the pipelines see.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subject: Option<String>,
    /// Which slice positions the template, and so the average, covers.
    pub extent: Extent,
}

/// The slice positions of the template (`[template] extent`).
///
/// The paper registers every subject to the slices of one template subject,
/// so the average ends where that subject's airway ends. With a template
/// chosen from the data that extent is an accident of the choice: the
/// 27-case NasalSeg study on its medoid P055 and on the runner-up P127
/// (0.4 % apart, three iterations) has 95 and 109 slices, and the two
/// averages agree at Dice 0.917 (nasopharynx 0.83); over the population's
/// extent both have 107 slices and agree at 0.972 (nasopharynx 0.993).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Extent {
    /// The positions where at least half of the subjects have airway
    /// ([`population_range`]): the template subject's slices there, and
    /// where it has none, the symmetric aligned median of the subjects
    /// present (the median an average by alignment alone would give).
    #[default]
    Population,
    /// The template subject's own slices (the paper).
    Template,
}

/// The first and last slice key at which at least half of the `n`
/// subjects have airway (`present[k]`: subject k's keys with airway);
/// `None` when there is no such key. Keys between them where fewer do are
/// inside the range: the range is the median subject's extent, not a
/// vote per slice.
pub fn population_range<'a, I>(present: I, n: usize) -> Option<(i64, i64)>
where
    I: IntoIterator<Item = &'a std::collections::BTreeSet<i64>>,
{
    let mut count: BTreeMap<i64, usize> = BTreeMap::new();
    for keys in present {
        for &k in keys {
            *count.entry(k).or_default() += 1;
        }
    }
    let mut held = count.iter().filter(|(_, c)| 2 * **c >= n).map(|(k, _)| *k);
    let first = held.next()?;
    Some((first, held.next_back().unwrap_or(first)))
}

impl Default for TemplateParams {
    fn default() -> Self {
        Self {
            rdp_epsilon_mm: 0.5,
            iterations: 1,
            mirror_side: Side::Right,
            missing_slice_penalty_mm: 5.0,
            merge_mm: 0.5,
            subject: None,
            extent: Extent::Population,
        }
    }
}

impl TemplateParams {
    /// Checks every field; the error names it.
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |field, message: String| {
            Err(ParamError {
                section: "template",
                field,
                message,
            })
        };
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.rdp_epsilon_mm) {
            return bad(
                "rdp_epsilon_mm",
                format!("{} must be a positive length", self.rdp_epsilon_mm),
            );
        }
        if self.iterations == 0 {
            return bad("iterations", "must be ≥ 1".into());
        }
        if self.mirror_side == Side::Common {
            return bad("mirror_side", "must be `right` or `left`".into());
        }
        if !pos(self.missing_slice_penalty_mm) {
            return bad(
                "missing_slice_penalty_mm",
                format!("{} must be > 0", self.missing_slice_penalty_mm),
            );
        }
        if !(self.merge_mm.is_finite() && self.merge_mm >= 0.0) {
            return bad("merge_mm", format!("{} must be ≥ 0", self.merge_mm));
        }
        if self.subject.as_deref().is_some_and(|s| s.trim().is_empty()) {
            return bad("subject", "must name a subject id, not be empty".into());
        }
        Ok(())
    }
}

/// A control point of a template slice.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ControlPoint {
    /// `[x, z]`, mm of the normalised frame.
    pub xz: [f64; 2],
    /// Side.
    pub side: Side,
    /// Passage label of its skeleton pixel.
    pub passage: Passage,
    /// Curve of the slice's skeleton it was taken from (first one, for shared nodes).
    pub curve: usize,
    /// Previous control point along the curve (interior points only).
    pub before: Option<usize>,
    /// Next control point along the curve (interior points only).
    pub after: Option<usize>,
}

/// One slice of the template.
#[derive(Debug, Clone)]
pub struct TemplateSlice {
    /// Slice position, mm.
    pub y_mm: f64,
    /// The (symmetric) slice classes the skeleton came from, `[[ix, iz]]`.
    pub classes: Array2<u8>,
    /// Labelled skeleton.
    pub skeleton: SliceSkeleton,
    /// Control points.
    pub control: Vec<ControlPoint>,
    /// Prepared for registration (slices whose control points cannot
    /// carry a spline are registered rigidly).
    pub points: TemplatePoints,
}

/// Mirrors `mirror_side` of a slice (`classes[[ix, iz]]`, x grid symmetric
/// about 0 with the centre column at x = 0) onto the other side. Pixels of
/// the other cavity that cross the midline on the kept half are dropped;
/// the centre column keeps only nasopharynx / side-less air.
pub fn symmetrise(classes: ArrayView2<u8>, mirror_side: Side) -> Array2<u8> {
    let (nx, nz) = classes.dim();
    let mut out = Array2::<u8>::zeros((nx, nz));
    let (keep, other) = match mirror_side {
        Side::Left => (2u8, 1u8),
        _ => (1u8, 2u8),
    };
    let mid = nx / 2;
    for ix in 0..nx {
        let on_kept_half = match mirror_side {
            Side::Left => ix > mid,
            _ => ix < mid,
        };
        for iz in 0..nz {
            let c = classes[[ix, iz]];
            if ix == mid {
                if c == 3 || c == 4 {
                    out[[ix, iz]] = c;
                }
                continue;
            }
            if !on_kept_half || c == 0 || c == other {
                continue;
            }
            out[[ix, iz]] = c;
            out[[nx - 1 - ix, iz]] = if c == keep { other } else { c };
        }
    }
    out
}

/// Checks that a slice grid can be mirrored: odd width, centre column at x = 0.
pub fn check_symmetric_grid(x0_mm: f64, pixel_mm: f64, nx: usize) -> Result<(), TemplateError> {
    let x1 = x0_mm + (nx as f64 - 1.0) * pixel_mm;
    if nx % 2 == 0 || (x0_mm + x1).abs() > 1e-6 * pixel_mm.max(1.0) {
        return Err(TemplateError::Asymmetric([x0_mm, x1]));
    }
    Ok(())
}

impl TemplateSlice {
    /// Builds a template slice from (already symmetric) classes: labelled
    /// skeleton, control points by RDP, registration points decimated to
    /// `point_spacing_mm`.
    pub fn build(
        classes: Array2<u8>,
        geometry: &Geometry2,
        y_mm: f64,
        skeleton: &SkeletonParams,
        params: &TemplateParams,
        point_spacing_mm: f64,
        min_thickness_mm: f64,
    ) -> Result<Self, TemplateError> {
        let (sk, labels) = label_classes(classes.view(), geometry, y_mm, skeleton)?;
        let pos = |p: [usize; 2]| {
            let v = geometry.origin
                + geometry.directions * nalgebra::Vector2::new(p[0] as f64, p[1] as f64);
            [v[0], v[1]]
        };
        let mut control: Vec<ControlPoint> = Vec::new();
        let mut curve_id = 0;
        // Control points of the mirrored side and the common side; the other
        // side is their mirror image (its skeleton is exactly mirrored).
        let mirrored = params.mirror_side;
        for s in labels
            .sides
            .iter()
            .filter(|s| s.side == mirrored || s.side == Side::Common)
        {
            let side_start = control.len();
            let mut by_pixel: BTreeMap<[usize; 2], usize> = BTreeMap::new();
            for curve in &s.graph.curves {
                let mut px = curve.pixels.clone();
                let closed = curve.start.is_none() && px.len() > 2;
                if closed {
                    px.push(px[0]);
                }
                let line: Vec<[f64; 2]> = px.iter().map(|p| pos(*p)).collect();
                let mut kept = rdp::simplify(&line, params.rdp_epsilon_mm);
                if closed {
                    kept.pop();
                }
                let mut ids: Vec<usize> = Vec::with_capacity(kept.len());
                for &k in &kept {
                    let p = px[k];
                    let xz = line[k];
                    let id = by_pixel.get(&p).copied().or_else(|| {
                        control[side_start..]
                            .iter()
                            .position(|c| {
                                ((c.xz[0] - xz[0]).powi(2) + (c.xz[1] - xz[1]).powi(2)).sqrt()
                                    < params.merge_mm
                            })
                            .map(|i| i + side_start)
                    });
                    let id = id.unwrap_or_else(|| {
                        control.push(ControlPoint {
                            xz,
                            side: s.side,
                            passage: s.passage[p].unwrap_or(Passage::Common),
                            curve: curve_id,
                            before: None,
                            after: None,
                        });
                        control.len() - 1
                    });
                    by_pixel.insert(p, id);
                    if ids.last() != Some(&id) {
                        ids.push(id);
                    }
                }
                let n = ids.len();
                for w in 1..n.saturating_sub(1) {
                    let c = &mut control[ids[w]];
                    if c.before.is_none() && c.curve == curve_id && ids[w - 1] != ids[w + 1] {
                        c.before = Some(ids[w - 1]);
                        c.after = Some(ids[w + 1]);
                    }
                }
                curve_id += 1;
            }
        }
        // Mirror the mirrored side's points onto the other side, same order.
        let other = if mirrored == Side::Right {
            Side::Left
        } else {
            Side::Right
        };
        let src: Vec<(usize, ControlPoint)> = control
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, c)| c.side == mirrored)
            .collect();
        let offset: BTreeMap<usize, usize> = src
            .iter()
            .enumerate()
            .map(|(k, (i, _))| (*i, control.len() + k))
            .collect();
        for (_, c) in &src {
            control.push(ControlPoint {
                xz: [-c.xz[0], c.xz[1]],
                side: other,
                before: c.before.and_then(|b| offset.get(&b).copied()),
                after: c.after.and_then(|b| offset.get(&b).copied()),
                curve: c.curve + curve_id,
                ..*c
            });
        }
        let pts: Vec<([f64; 2], ())> = sk.points.iter().map(|p| (p.xz, ())).collect();
        let reg_points: Vec<[f64; 2]> = decimate(&pts, point_spacing_mm)
            .into_iter()
            .map(|p| p.0)
            .collect();
        let xz: Vec<[f64; 2]> = control.iter().map(|c| c.xz).collect();
        let mut points = TemplatePoints::new(&xz, reg_points, min_thickness_mm);
        if !control.is_empty() && control.iter().all(|c| c.side == Side::Common) {
            // A nasopharynx slice: its skeleton is the medial axis of one
            // convex blob, and a spline through it does not keep the blob's
            // extent (on the 20-subject synthetic cohort the median mask fell
            // below the population's p10 area at 22 of 26 nasopharynx
            // positions, pooled Dice 0.78 against 0.81 rigid and 0.88 with
            // the alignment only): it is placed by the alignment only.
            points.spline = Err(crate::register::TpsError::Degenerate(
                "nasopharynx slice (one blob)".into(),
            ));
            points.fallback = crate::register::Deformation::None;
        }
        Ok(Self {
            y_mm,
            classes,
            skeleton: sk,
            control,
            points,
        })
    }
}

/// Slice position key: the index of `y` on the lattice `k · spacing`.
pub fn slice_key(y_mm: f64, spacing_mm: f64) -> i64 {
    (y_mm / spacing_mm).round() as i64
}

fn chamfer(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let one = |from: &[[f64; 2]], to: &[[f64; 2]]| {
        from.iter()
            .map(|p| {
                to.iter()
                    .map(|q| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))
                    .fold(f64::INFINITY, f64::min)
                    .sqrt()
            })
            .sum::<f64>()
            / from.len() as f64
    };
    0.5 * (one(a, b) + one(b, a))
}

/// Decimated skeleton points of a subject's slices, keyed by slice position.
pub fn skeleton_points(
    stack: &[SliceSkeleton],
    spacing_mm: f64,
    cell_mm: f64,
) -> BTreeMap<i64, Vec<[f64; 2]>> {
    stack
        .iter()
        .filter(|s| !s.points.is_empty())
        .map(|s| {
            let p: Vec<([f64; 2], ())> = s.points.iter().map(|p| (p.xz, ())).collect();
            (
                slice_key(s.y_mm, spacing_mm),
                decimate(&p, cell_mm).into_iter().map(|p| p.0).collect(),
            )
        })
        .collect()
}

/// Distance between two subjects' skeleton stacks (see the module docs).
pub fn stack_distance(
    a: &BTreeMap<i64, Vec<[f64; 2]>>,
    b: &BTreeMap<i64, Vec<[f64; 2]>>,
    penalty_mm: f64,
) -> f64 {
    let keys: std::collections::BTreeSet<i64> = a.keys().chain(b.keys()).copied().collect();
    if keys.is_empty() {
        return penalty_mm;
    }
    let total: f64 = keys
        .iter()
        .map(|k| match (a.get(k), b.get(k)) {
            (Some(p), Some(q)) => chamfer(p, q),
            _ => penalty_mm,
        })
        .sum();
    total / keys.len() as f64
}

/// The medoid: index of the subject with the smallest summed distance to
/// all others (first on ties), and every subject's sum.
pub fn medoid<S>(subjects: &[S], penalty_mm: f64) -> Result<(usize, Vec<f64>), TemplateError>
where
    S: std::borrow::Borrow<BTreeMap<i64, Vec<[f64; 2]>>> + Sync,
{
    let n = subjects.len();
    if n == 0 {
        return Err(TemplateError::NoSubjects);
    }
    let pairs: Vec<(usize, usize)> = (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .collect();
    let d: Vec<f64> = pairs
        .par_iter()
        .map(|&(i, j)| stack_distance(subjects[i].borrow(), subjects[j].borrow(), penalty_mm))
        .collect();
    let mut sums = vec![0.0; n];
    for (&(i, j), v) in pairs.iter().zip(&d) {
        sums[i] += v;
        sums[j] += v;
    }
    let best = (0..n)
        .min_by(|&a, &b| sums[a].total_cmp(&sums[b]).then(a.cmp(&b)))
        .expect("n > 0");
    Ok((best, sums))
}

/// Convenience for tests and callers: the skeleton points of a template slice.
pub fn template_points(s: &TemplateSlice) -> &[SkeletonPoint] {
    &s.skeleton.points
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    #[test]
    fn the_population_range_is_where_half_the_subjects_have_airway() {
        let keys = |a: i64, b: i64| (a..=b).collect::<std::collections::BTreeSet<i64>>();
        let four = [keys(0, 10), keys(2, 12), keys(-3, 8), keys(5, 20)];
        // −3…−1: one subject; 0: two; 12: two (2nd, 4th); 13…20: one.
        assert_eq!(population_range(&four, 4), Some((0, 12)));
        // Three of five must hold a key: 2…10.
        let five = [
            keys(0, 10),
            keys(2, 12),
            keys(-3, 8),
            keys(5, 20),
            keys(30, 31),
        ];
        assert_eq!(population_range(&five, 5), Some((2, 10)));
        assert_eq!(population_range(&four[..1], 1), Some((0, 10)));
        assert_eq!(population_range(&[], 0), None);
        let apart = [keys(0, 1), keys(5, 6), keys(9, 9)];
        assert_eq!(population_range(&apart, 3), None);
    }

    #[test]
    fn symmetrise_mirrors_the_right_side() {
        // 5 columns: x = -2..2; right cavity at ix 0..1, a stray left pixel at ix 1.
        let mut c = Array2::<u8>::zeros((5, 3));
        c[[0, 0]] = 1;
        c[[1, 1]] = 1;
        c[[1, 2]] = 2; // left cavity crossing the midline: dropped
        c[[2, 0]] = 3; // nasopharynx on the midline: kept
        c[[3, 1]] = 2; // original left side: replaced by the mirror
        let s = symmetrise(c.view(), Side::Right);
        assert_eq!(s[[0, 0]], 1);
        assert_eq!(s[[4, 0]], 2);
        assert_eq!(s[[1, 1]], 1);
        assert_eq!(s[[3, 1]], 2);
        assert_eq!(s[[1, 2]], 0);
        assert_eq!(s[[3, 2]], 0);
        assert_eq!(s[[2, 0]], 3);
        for ix in 0..5 {
            for iz in 0..3 {
                let (a, b) = (s[[ix, iz]], s[[4 - ix, iz]]);
                let m = match a {
                    1 => 2,
                    2 => 1,
                    v => v,
                };
                assert_eq!(m, b, "not mirror symmetric at {ix},{iz}");
            }
        }
    }

    #[test]
    fn an_empty_template_subject_is_refused() {
        let p = TemplateParams {
            subject: Some(" ".into()),
            ..Default::default()
        };
        let e = p.validate().unwrap_err();
        assert!(e.to_string().contains("subject"), "{e}");
        assert!(
            TemplateParams {
                subject: Some("P044".into()),
                ..Default::default()
            }
            .validate()
            .is_ok()
        );
    }

    #[test]
    fn grid_symmetry_is_checked() {
        assert!(check_symmetric_grid(-25.0, 0.25, 201).is_ok());
        assert!(check_symmetric_grid(-25.0, 0.25, 200).is_err());
        assert!(check_symmetric_grid(-20.0, 0.25, 201).is_err());
    }

    #[test]
    fn medoid_of_shifted_copies_is_the_middle_one() {
        let line = |dx: f64| -> BTreeMap<i64, Vec<[f64; 2]>> {
            (0..5)
                .map(|k| {
                    (
                        k,
                        (0..10).map(|i| [dx + i as f64 * 0.1, k as f64]).collect(),
                    )
                })
                .collect()
        };
        let subjects = vec![line(0.0), line(5.0), line(1.5)];
        let (m, sums) = medoid(&subjects, 5.0).unwrap();
        assert_eq!(m, 2, "{sums:?}");
        // A subject missing slices is farther.
        let mut short = line(1.0);
        short.remove(&4);
        assert!(stack_distance(&line(1.0), &short, 5.0) > 0.9);
    }
}
