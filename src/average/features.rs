//! Feature matching (paper, *Geometry results*, Table 1, Fig. 17): whether
//! the registration carried the template's features onto the same features
//! of each subject.
//!
//! Per subject, side (right, left) and template slice, four features:
//! - `branch_point`: the template's main (inferior/middle) branch point,
//!   moved by the subject's registered map, lies within
//!   `branch_tolerance_mm` of the subject's own main branch point;
//! - `inferior_meatus`, `middle_meatus`, `superior` (the passage above the
//!   middle meatus, superior meatus included): at least `curve_share` of the
//!   template's control points of that passage, moved, lie within
//!   `curve_tolerance_mm` of subject skeleton pixels of the same side and
//!   passage label.
//!
//! A feature is evaluated in a slice only where both the template and the
//! subject have it (a subject slice without that passage or branch point,
//! such as the anterior slices of a subject whose meatuses start later,
//! says nothing about the registration). Its
//! `matched_fraction` in a region is the share of the region's evaluated
//! slices where it matched; it is `matched` when that share is ≥ ½. The
//! labels of the subject are its own labelling (real data) or, when given,
//! ground-truth labels (synthetic cohort).

use crate::register::{Registration, Tps2};
use crate::skeleton::label::{Passage, Side};
use crate::skeleton::stack::SliceSkeleton;
use crate::template::{TemplateSlice, slice_key};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Parameters of feature matching (`[average.features]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureParams {
    /// A curve control point is on the feature within this distance, mm.
    pub curve_tolerance_mm: f64,
    /// Share of a curve's control points that must be on the feature.
    pub curve_share: f64,
    /// A branch point matches within this distance, mm.
    pub branch_tolerance_mm: f64,
    /// Regions by y (mm, normalised frame): name and `[start, end)`.
    pub regions: Vec<(String, [f64; 2])>,
}

impl Default for FeatureParams {
    fn default() -> Self {
        Self {
            curve_tolerance_mm: 1.0,
            curve_share: 0.8,
            branch_tolerance_mm: 1.5,
            regions: vec![
                ("nasal_valve".into(), [-20.0, 15.0]),
                ("turbinate_anterior".into(), [15.0, 35.0]),
                ("turbinate_posterior".into(), [35.0, 60.0]),
                ("nasopharynx".into(), [60.0, 200.0]),
            ],
        }
    }
}

/// The four features of a side.
pub const FEATURES: [&str; 4] = [
    "branch_point",
    "inferior_meatus",
    "middle_meatus",
    "superior",
];

fn passage_of(feature: &str) -> Option<Passage> {
    match feature {
        "inferior_meatus" => Some(Passage::Inferior),
        "middle_meatus" => Some(Passage::Middle),
        "superior" => Some(Passage::Superior),
        _ => None,
    }
}

/// One row of `feature_matching.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureRow {
    /// Subject.
    pub subject: String,
    /// Side.
    pub side: Side,
    /// Feature name.
    pub feature: &'static str,
    /// Region name.
    pub region: String,
    /// Slices where the feature was evaluated.
    pub slices: usize,
    /// Share of them where it matched.
    pub matched_fraction: f64,
}

impl FeatureRow {
    /// Matched in the region (fraction ≥ ½).
    pub fn matched(&self) -> bool {
        self.matched_fraction >= 0.5
    }
}

/// The map carrying template points to the subject in one slice.
fn forward_map(t: &TemplateSlice, r: &Registration) -> Option<Tps2> {
    if r.failure.is_some() {
        return None;
    }
    let c: Vec<[f64; 2]> = t.control.iter().map(|c| c.xz).collect();
    match (&t.points.spline, r.deformation) {
        (Ok((basis, _)), crate::register::Deformation::Tps { .. }) => {
            Some(basis.spline(&crate::register::tps::to_matrix(&r.control)))
        }
        _ => super::warp::rigid(&c, &r.control).map(|(rot, tr)| Tps2::affine(tr, rot)),
    }
}

/// Whether each feature matched in each slice: `(side, feature, y) → matched`.
fn slice_matches(
    template: &[TemplateSlice],
    regs: &[Option<Registration>],
    subject: &[SliceSkeleton],
    spacing_mm: f64,
    p: &FeatureParams,
) -> Vec<(Side, &'static str, f64, bool)> {
    let by_key: BTreeMap<i64, &SliceSkeleton> = subject
        .iter()
        .map(|s| (slice_key(s.y_mm, spacing_mm), s))
        .collect();
    let mut out = Vec::new();
    for (t, r) in template.iter().zip(regs) {
        let (Some(r), Some(s)) = (r, by_key.get(&slice_key(t.y_mm, spacing_mm))) else {
            continue;
        };
        let map = forward_map(t, r);
        for side in [Side::Right, Side::Left] {
            // Branch point.
            let subject_has_branch = s.branch_points.iter().any(|(sd, _)| *sd == side);
            if let Some((_, b)) = t.skeleton.branch_points.iter().find(|(sd, _)| *sd == side)
                && subject_has_branch
            {
                let ok = map.as_ref().is_some_and(|m| {
                    let q = m.apply(*b);
                    s.branch_points.iter().any(|(sd, sb)| {
                        *sd == side && (q[0] - sb[0]).hypot(q[1] - sb[1]) <= p.branch_tolerance_mm
                    })
                });
                out.push((side, FEATURES[0], t.y_mm, ok));
            }
            // Curves.
            for f in &FEATURES[1..] {
                let pas = passage_of(f).expect("curve feature");
                let idx: Vec<usize> = t
                    .control
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| c.side == side && c.passage == pas)
                    .map(|(i, _)| i)
                    .collect();
                let subject_has = s.points.iter().any(|q| q.side == side && q.passage == pas);
                if idx.is_empty() || !subject_has {
                    continue;
                }
                let ok = r.failure.is_none() && {
                    let on = idx
                        .iter()
                        .filter(|&&i| {
                            let y = r.control[i];
                            s.points.iter().any(|q| {
                                q.side == side
                                    && q.passage == pas
                                    && (q.xz[0] - y[0]).hypot(q.xz[1] - y[1])
                                        <= p.curve_tolerance_mm
                            })
                        })
                        .count();
                    on as f64 >= p.curve_share * idx.len() as f64
                };
                out.push((side, f, t.y_mm, ok));
            }
        }
    }
    out
}

/// Feature matching of one subject, per side, feature and region.
pub fn match_subject(
    id: &str,
    template: &[TemplateSlice],
    regs: &[Option<Registration>],
    subject: &[SliceSkeleton],
    spacing_mm: f64,
    p: &FeatureParams,
) -> Vec<FeatureRow> {
    let m = slice_matches(template, regs, subject, spacing_mm, p);
    let mut rows = Vec::new();
    for side in [Side::Right, Side::Left] {
        for f in FEATURES {
            for (name, [a, b]) in &p.regions {
                let sel: Vec<bool> = m
                    .iter()
                    .filter(|(sd, ff, y, _)| *sd == side && *ff == f && *y >= *a && *y < *b)
                    .map(|x| x.3)
                    .collect();
                if sel.is_empty() {
                    continue;
                }
                rows.push(FeatureRow {
                    subject: id.to_string(),
                    side,
                    feature: f,
                    region: name.clone(),
                    slices: sel.len(),
                    matched_fraction: sel.iter().filter(|b| **b).count() as f64 / sel.len() as f64,
                });
            }
        }
    }
    rows
}

/// Per subject: how many of the 8 features (4 × 2 sides) matched over all
/// regions together (matched fraction ≥ ½ over every evaluated slice).
pub fn features_matched_per_subject(rows: &[FeatureRow]) -> BTreeMap<String, usize> {
    let mut acc: BTreeMap<(String, Side, &str), (f64, usize)> = BTreeMap::new();
    for r in rows {
        let e = acc
            .entry((r.subject.clone(), r.side, r.feature))
            .or_insert((0.0, 0));
        e.0 += r.matched_fraction * r.slices as f64;
        e.1 += r.slices;
    }
    let mut out: BTreeMap<String, usize> = BTreeMap::new();
    for ((s, _, _), (m, n)) in acc {
        let c = out.entry(s).or_insert(0);
        if n > 0 && m / n as f64 >= 0.5 {
            *c += 1;
        }
    }
    out
}
