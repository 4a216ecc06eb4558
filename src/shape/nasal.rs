//! The nasal configuration: each subject's registered control points of the
//! template slices as one 3-D landmark configuration (issue 11, "The nasal
//! configuration"), with sliders from the template's control-point curves
//! and left/right pairs from the symmetric template.
//!
//! **Points, in this order** (stable for a given template):
//! 1. with `fixed_landmarks`, AMS at (0, 0, 0) and the choana at
//!    (0, d, 0) (d = the subject's AMS–choana distance): in the aligned frame
//!    every subject has them there by construction, so they carry no
//!    variation of their own, but they keep the position of the airway
//!    relative to the AMS–choana axis (e.g. a cavity lying higher above the
//!    axis) in the shape after the GPA re-fits the frame;
//! 2. the template's control points, slice by slice in increasing y, within
//!    a slice in the template's point order (`template_control_points.csv`
//!    `point`): point k of subject i at slice j is its registered control
//!    point Y(i, k, j).
//!
//! **Frame**: the true-size aligned frame (AMS origin, +y to the choana, +z
//! superior, +x patient left), mm: the averaging stage writes control points
//! in the *normalised* frame, which is the true-size frame scaled uniformly
//! by 60 / d, so every coordinate (x, y_mm, z) is multiplied by s = d / 60.
//! (Only the centroid sizes depend on this: the GPA removes scale.)
//!
//! **Sliders**: a control point with both a `before` and an `after`
//! neighbour on its template curve is a semilandmark sliding along the
//! tangent from `before` to `after`; end points and junctions are fixed.
//! Both neighbours lie on the point's slice, so it slides within its slice
//! plane, and the bending energy is computed per slice in 2-D
//! ([`Sliders::planes`], one group per slice): the cost stays linear in the
//! number of slices.
//!
//! **Missing slices** ([`MissingSlices`]): a subject whose registration of a
//! template slice is absent (the averaging stage failed or skipped it, or
//! the subject's airway does not reach that far) cannot be placed point for
//! point. `DropSlice` (default) removes such slices from every subject — on
//! the real and the synthetic cohorts they are the first and last slices,
//! outside some subjects' airways (27 real cases: 5 of 83 slices, which
//! would otherwise cost 10 subjects); `DropSubject` keeps every slice and
//! drops the subjects instead. Either way every drop is listed with its
//! reason.
//!
//! **Left/right pairs** (for [`super::symmetry`]): the template is left–right
//! symmetric (`template::symmetrise`; the mirrored side's control points are
//! the kept side's with x → −x, in the same order), so on each slice a right
//! point pairs with the left point at (−x, z). Common (nasopharynx) points
//! on the midline (|x| < 1e-6 mm) pair with themselves; other common points
//! pair with the common point at (−x, z) when there is one. Common points
//! without a mirror partner (RDP of a symmetric skeleton need not keep
//! symmetric vertices) are left out of the asymmetry analysis
//! ([`NasalDataset::symmetric_part`]).

use super::data::{LandmarkSet, Slider, Sliders};
use super::{Config, ShapeError, ShapeResult};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One row of the template's control points (`template_control_points.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct TemplatePoint {
    /// Slice position, mm of the normalised frame.
    pub y_mm: f64,
    /// 1-based point number within the slice.
    pub point: usize,
    /// `right`, `left` or `common`.
    pub side: String,
    /// Passage label.
    pub passage: String,
    /// x, mm of the normalised frame.
    pub x: f64,
    /// z, mm of the normalised frame.
    pub z: f64,
    /// 1-based previous point on the curve (interior points).
    pub before: Option<usize>,
    /// 1-based next point on the curve.
    pub after: Option<usize>,
}

/// One registered control point of a subject (`control_points.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct RegisteredPoint {
    /// Subject id.
    pub subject: String,
    /// Slice position, mm of the normalised frame.
    pub y_mm: f64,
    /// 1-based template point number.
    pub point: usize,
    /// x, mm of the normalised frame.
    pub x: f64,
    /// z, mm of the normalised frame.
    pub z: f64,
}

/// What to do with a slice some subject has no registration for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingSlices {
    /// Drop the slice from every subject (default).
    #[default]
    DropSlice,
    /// Drop the subject.
    DropSubject,
}

/// Parameters of the nasal configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NasalParams {
    /// Add AMS and the choana as fixed landmarks.
    pub fixed_landmarks: bool,
    /// Missing-slice policy.
    pub missing: MissingSlices,
    /// Tolerance for mirror partners, mm of the normalised frame.
    pub mirror_tol_mm: f64,
}

impl Default for NasalParams {
    fn default() -> Self {
        Self {
            fixed_landmarks: true,
            missing: MissingSlices::DropSlice,
            mirror_tol_mm: 1e-6,
        }
    }
}

impl NasalParams {
    /// Checks the values.
    pub fn validate(&self) -> ShapeResult<()> {
        if !(self.mirror_tol_mm.is_finite() && self.mirror_tol_mm >= 0.0) {
            return Err(ShapeError::Params(format!(
                "mirror_tol_mm must be ≥ 0, got {}",
                self.mirror_tol_mm
            )));
        }
        Ok(())
    }
}

/// What a point of the configuration is.
#[derive(Debug, Clone, PartialEq)]
pub struct PointInfo {
    /// `AMS`, `choana`, or `control`.
    pub kind: &'static str,
    /// Slice position (normalised mm) of a control point.
    pub y_mm: Option<f64>,
    /// Template point number within its slice.
    pub template_point: Option<usize>,
    /// Side (`right`, `left`, `common`; `common` for AMS and choana).
    pub side: String,
    /// Passage.
    pub passage: String,
}

/// The nasal configurations of a study.
#[derive(Debug, Clone)]
pub struct NasalDataset {
    /// One configuration per kept subject, true-size aligned frame, mm.
    pub set: LandmarkSet,
    /// Curve sliders and per-slice planar groups.
    pub sliders: Sliders,
    /// Left/right pairs (0-based point indices).
    pub pairs: Vec<(usize, usize)>,
    /// Points on the midline (their own mirror image).
    pub midline: Vec<usize>,
    /// Per point, what it is.
    pub points: Vec<PointInfo>,
    /// Per kept subject, the scale s = d / 60 from the normalised to the
    /// true-size frame.
    pub scale: Vec<f64>,
    /// Subjects left out, with the reason.
    pub dropped_subjects: Vec<(String, String)>,
    /// Slices left out (normalised y, mm) with the subjects missing them.
    pub dropped_slices: Vec<(f64, Vec<String>)>,
}

fn key(y: f64) -> i64 {
    (y * 1000.0).round() as i64
}

/// Builds the nasal configurations (see the module docs). `ams_choana_mm`
/// gives each subject's true AMS–choana distance; subjects in `registered`
/// without one are dropped.
pub fn nasal_configurations(
    template: &[TemplatePoint],
    registered: &[RegisteredPoint],
    ams_choana_mm: &BTreeMap<String, f64>,
    params: &NasalParams,
) -> ShapeResult<NasalDataset> {
    params.validate()?;
    // template slices, sorted, points in order
    let mut slices: BTreeMap<i64, Vec<&TemplatePoint>> = BTreeMap::new();
    for t in template {
        slices.entry(key(t.y_mm)).or_default().push(t);
    }
    for (k, pts) in slices.iter_mut() {
        pts.sort_by_key(|t| t.point);
        for (i, t) in pts.iter().enumerate() {
            if t.point != i + 1 {
                return Err(ShapeError::Params(format!(
                    "template slice y = {} mm: points are not numbered 1..{}",
                    *k as f64 / 1000.0,
                    pts.len()
                )));
            }
        }
    }
    if slices.is_empty() {
        return Err(ShapeError::Params(
            "the template has no control points".into(),
        ));
    }
    // registered points per subject and slice
    let mut subj: BTreeMap<&str, BTreeMap<i64, BTreeMap<usize, [f64; 2]>>> = BTreeMap::new();
    for r in registered {
        subj.entry(r.subject.as_str())
            .or_default()
            .entry(key(r.y_mm))
            .or_default()
            .insert(r.point, [r.x, r.z]);
    }
    let mut dropped_subjects = Vec::new();
    let mut candidates: Vec<&str> = Vec::new();
    for s in subj.keys() {
        match ams_choana_mm.get(*s) {
            Some(d) if d.is_finite() && *d > 0.0 => candidates.push(s),
            _ => dropped_subjects.push((
                s.to_string(),
                "no AMS–choana distance for the subject".to_string(),
            )),
        }
    }
    let complete = |s: &str, k: i64| -> bool {
        let n = slices[&k].len();
        subj[s]
            .get(&k)
            .is_some_and(|m| (1..=n).all(|p| m.contains_key(&p)))
    };
    let mut kept_slices: Vec<i64> = slices.keys().copied().collect();
    let mut dropped_slices = Vec::new();
    match params.missing {
        MissingSlices::DropSlice => {
            kept_slices.retain(|&k| {
                let missing: Vec<String> = candidates
                    .iter()
                    .filter(|s| !complete(s, k))
                    .map(|s| s.to_string())
                    .collect();
                if missing.is_empty() {
                    true
                } else {
                    dropped_slices.push((k as f64 / 1000.0, missing));
                    false
                }
            });
        }
        MissingSlices::DropSubject => {
            candidates.retain(|s| {
                let missing: Vec<String> = kept_slices
                    .iter()
                    .filter(|&&k| !complete(s, k))
                    .map(|&k| format!("{}", k as f64 / 1000.0))
                    .collect();
                if missing.is_empty() {
                    true
                } else {
                    dropped_subjects.push((
                        s.to_string(),
                        format!(
                            "no registration of template slice(s) y = {} mm",
                            missing.join(", ")
                        ),
                    ));
                    false
                }
            });
        }
    }
    if kept_slices.is_empty() {
        return Err(ShapeError::Params(
            "no template slice is registered in every subject".into(),
        ));
    }
    // point layout
    let mut points = Vec::new();
    if params.fixed_landmarks {
        for kind in ["AMS", "choana"] {
            points.push(PointInfo {
                kind,
                y_mm: None,
                template_point: None,
                side: "common".into(),
                passage: "common".into(),
            });
        }
    }
    let mut curves = Vec::new();
    let mut planes = Vec::new();
    let mut pairs = Vec::new();
    let mut midline: Vec<usize> = if params.fixed_landmarks {
        vec![0, 1]
    } else {
        vec![]
    };
    for &k in &kept_slices {
        let pts = &slices[&k];
        let base = points.len();
        planes.push((base..base + pts.len()).collect::<Vec<_>>());
        for t in pts {
            points.push(PointInfo {
                kind: "control",
                y_mm: Some(t.y_mm),
                template_point: Some(t.point),
                side: t.side.clone(),
                passage: t.passage.clone(),
            });
            if let (Some(b), Some(a)) = (t.before, t.after)
                && b >= 1
                && a >= 1
                && b <= pts.len()
                && a <= pts.len()
                && a != b
                && b != t.point
                && a != t.point
            {
                curves.push(Slider {
                    before: base + b - 1,
                    slide: base + t.point - 1,
                    after: base + a - 1,
                });
            }
        }
        // mirror partners within the slice
        let tol = params.mirror_tol_mm;
        for (i, t) in pts.iter().enumerate() {
            if t.side == "common" && t.x.abs() <= tol {
                midline.push(base + i);
                continue;
            }
            let want = match t.side.as_str() {
                "right" => "left",
                "left" => "right",
                _ => "common",
            };
            if let Some(j) = pts.iter().position(|u| {
                u.side == want && (u.x + t.x).abs() <= tol && (u.z - t.z).abs() <= tol
            }) && i < j
            {
                pairs.push((base + i, base + j));
            }
        }
    }
    let s = |subject: &str| ams_choana_mm[subject] / 60.0;
    let mut configs = Vec::with_capacity(candidates.len());
    for subject in &candidates {
        let sc = s(subject);
        let mut c = Config::zeros(points.len(), 3);
        let mut row = 0;
        if params.fixed_landmarks {
            row = 2;
            c[(1, 1)] = ams_choana_mm[*subject];
        }
        for &k in &kept_slices {
            let y = k as f64 / 1000.0;
            let m = &subj[*subject][&k];
            for p in 1..=slices[&k].len() {
                let [x, z] = m[&p];
                c[(row, 0)] = x * sc;
                c[(row, 1)] = y * sc;
                c[(row, 2)] = z * sc;
                row += 1;
            }
        }
        configs.push(c);
    }
    let names: Vec<String> = candidates.iter().map(|s| s.to_string()).collect();
    let scale: Vec<f64> = candidates.iter().map(|c| s(c)).collect();
    let set = LandmarkSet::new(names.clone(), names, configs)?;
    let sliders = Sliders {
        curves,
        surfaces: vec![],
        planes,
    };
    sliders.validate(set.p(), 3)?;
    Ok(NasalDataset {
        set,
        sliders,
        pairs,
        midline,
        points,
        scale,
        dropped_subjects,
        dropped_slices,
    })
}

/// The mirrored part of a configuration: landmarks, sliders, pairs.
pub type SymmetricPart = (LandmarkSet, Sliders, Vec<(usize, usize)>);

impl NasalDataset {
    /// The mean configuration in the normalised frame (each subject's
    /// configuration divided by its scale, averaged): where the average's
    /// control points are.
    pub fn mean_normalised(&self) -> Config {
        let mut m = Config::zeros(self.set.p(), 3);
        for (c, s) in self.set.configs.iter().zip(&self.scale) {
            m += c / *s;
        }
        m / self.set.n() as f64
    }

    /// The part of the configuration with a mirror image — paired and
    /// midline points, in their order — with its sliders (those whose three
    /// points are all kept), planar groups and pairs re-indexed: the input of
    /// [`super::symmetry::bilat_symmetry`].
    pub fn symmetric_part(&self) -> ShapeResult<SymmetricPart> {
        let mut keep: Vec<usize> = self
            .pairs
            .iter()
            .flat_map(|&(a, b)| [a, b])
            .chain(self.midline.iter().copied())
            .collect();
        keep.sort_unstable();
        keep.dedup();
        let mut new = vec![usize::MAX; self.set.p()];
        for (i, &k) in keep.iter().enumerate() {
            new[k] = i;
        }
        let set = self.set.select(&keep)?;
        let curves = self
            .sliders
            .curves
            .iter()
            .filter(|s| {
                new[s.before] != usize::MAX
                    && new[s.slide] != usize::MAX
                    && new[s.after] != usize::MAX
            })
            .map(|s| Slider {
                before: new[s.before],
                slide: new[s.slide],
                after: new[s.after],
            })
            .collect();
        let planes = self
            .sliders
            .planes
            .iter()
            .map(|g| {
                g.iter()
                    .filter(|&&p| new[p] != usize::MAX)
                    .map(|&p| new[p])
                    .collect::<Vec<_>>()
            })
            .filter(|g| !g.is_empty())
            .collect();
        let pairs = self.pairs.iter().map(|&(a, b)| (new[a], new[b])).collect();
        Ok((
            set,
            Sliders {
                curves,
                surfaces: vec![],
                planes,
            },
            pairs,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-slice template: right and left arcs of three points (the
    /// middle one slides) and one midline point.
    fn template() -> Vec<TemplatePoint> {
        let mut t = Vec::new();
        for y in [0.0, 1.0] {
            let arc = [(-3.0, 0.0), (-4.0, 1.0), (-3.0, 2.0)];
            let mut push = |point, side: &str, x, z, b, a| {
                t.push(TemplatePoint {
                    y_mm: y,
                    point,
                    side: side.into(),
                    passage: "common".into(),
                    x,
                    z,
                    before: b,
                    after: a,
                })
            };
            for (i, (x, z)) in arc.iter().enumerate() {
                let (b, a) = if i == 1 {
                    (Some(1), Some(3))
                } else {
                    (None, None)
                };
                push(i + 1, "right", *x, *z, b, a);
            }
            for (i, (x, z)) in arc.iter().enumerate() {
                let (b, a) = if i == 1 {
                    (Some(4), Some(6))
                } else {
                    (None, None)
                };
                push(i + 4, "left", -*x, *z, b, a);
            }
            push(7, "common", 0.0, 3.0, None, None);
        }
        t
    }

    fn registered(subject: &str, skip_slice: Option<f64>, dx: f64) -> Vec<RegisteredPoint> {
        template()
            .iter()
            .filter(|t| Some(t.y_mm) != skip_slice)
            .map(|t| RegisteredPoint {
                subject: subject.into(),
                y_mm: t.y_mm,
                point: t.point,
                x: t.x + dx,
                z: t.z,
            })
            .collect()
    }

    #[test]
    fn configurations_are_placed_in_true_size_with_sliders_and_pairs() {
        let mut reg = registered("A", None, 0.0);
        reg.extend(registered("B", None, 0.5));
        let d: BTreeMap<String, f64> = [("A".to_string(), 60.0), ("B".to_string(), 30.0)].into();
        let n = nasal_configurations(&template(), &reg, &d, &NasalParams::default()).unwrap();
        assert_eq!(n.set.n(), 2);
        assert_eq!(n.set.p(), 2 + 14);
        // B is at half size: choana at 30 mm, its second slice at y = 0.5 mm
        let b = &n.set.configs[1];
        assert_eq!(b[(1, 1)], 30.0);
        assert_eq!(b[(2 + 7, 1)], 0.5);
        assert!((b[(2, 0)] - (-3.0 + 0.5) * 0.5).abs() < 1e-12);
        // one slider per arc middle point, per slice, in its slice's group
        assert_eq!(n.sliders.curves.len(), 4);
        assert_eq!(
            n.sliders.curves[0],
            Slider {
                before: 2,
                slide: 3,
                after: 4
            }
        );
        assert_eq!(
            n.sliders.planes,
            vec![(2..9).collect::<Vec<_>>(), (9..16).collect()]
        );
        // right point k pairs with left point k; the midline point and the
        // landmarks are their own mirror
        assert_eq!(n.pairs[..3], [(2, 5), (3, 6), (4, 7)]);
        assert_eq!(n.midline, vec![0, 1, 8, 15]);
        let (s, sl, p) = n.symmetric_part().unwrap();
        assert_eq!(s.p(), 16);
        assert_eq!(sl.curves.len(), 4);
        assert_eq!(p.len(), 6);
    }

    #[test]
    fn missing_slices_drop_the_slice_or_the_subject() {
        let mut reg = registered("A", None, 0.0);
        reg.extend(registered("B", Some(1.0), 0.0));
        reg.extend(registered("C", None, 0.0));
        let d: BTreeMap<String, f64> = [("A".to_string(), 60.0), ("B".to_string(), 60.0)].into();
        let n = nasal_configurations(&template(), &reg, &d, &NasalParams::default()).unwrap();
        assert_eq!(n.set.names, vec!["A", "B"]);
        assert_eq!(n.set.p(), 2 + 7);
        assert_eq!(n.dropped_slices, vec![(1.0, vec!["B".to_string()])]);
        assert_eq!(n.dropped_subjects.len(), 1);
        assert!(n.dropped_subjects[0].0 == "C" && n.dropped_subjects[0].1.contains("AMS"));
        let p = NasalParams {
            missing: MissingSlices::DropSubject,
            ..Default::default()
        };
        let e = nasal_configurations(&template(), &reg, &d, &p).unwrap();
        assert_eq!(e.set.names, vec!["A"]);
        assert_eq!(e.set.p(), 16);
        assert!(
            e.dropped_subjects
                .iter()
                .any(|(s, r)| s == "B" && r.contains("y = 1 mm"))
        );
    }
}
