//! Side split and the paper's per-passage labelling of a coronal slice.
//!
//! Paper, *Per-passage CSA calculation*: "After localization of the main branch
//! point (the point where the middle turbinate branches from the main
//! passage), the three skeletal branches from this point are cut off at
//! distance r = 3 mm …, and then the 'inferior' branch is taken to be the
//! branch with most negative minimum in the top-bottom direction. The 'middle'
//! branch … with the most negative minimum in the left-right direction
//! (assuming the right passageway; for the left passageway this is reversed)."
//! Then every other curve takes the label of the labelled curve closest to one
//! of its end points, and finally every mask pixel is labelled by growth.
//!
//! # Slice frame
//! A coronal slice is an [`Image`] whose [`Geometry2`] maps pixel `(i, j)` to
//! `(x, z) = origin + D · (i, j)` in mm: `x` is patient-left positive (the
//! mid-sagittal plane is `x = 0`, so the right passage lies at `x < 0`) and
//! `z` is superior positive. "Top–bottom" is `z`, "left–right" is `x`; for
//! the right passage lateral is `-x`, for the left `+x`. Any spacing, sign or
//! obliqueness of `D` is honoured; distances are Euclidean in mm.
//!
//! # Choices where the paper is silent
//! - **Main branch point**: among branch points with at least three curves,
//!   the one whose *third-largest arm* is longest (an arm is all skeleton
//!   reachable through one of its curves without passing the point): the
//!   junction that is most genuinely three-way. Spur junctions have one short
//!   arm and lose. Curves of the point that lead into one skeleton loop share
//!   that arm's length, so a junction on a loop around a detached turbinate
//!   does not count the loop twice. A junction whose lowest branch loops
//!   back into another of its three branches (the inferior meatus around an
//!   inferior turbinate that is detached from the wall in this slice: both
//!   curves are one passage) is passed over for the next best; the best is
//!   used when every junction is such. Only junctions with three arms that reach farther from the
//!   point than its distance to the airway wall plus
//!   [`SkeletonParams::branch_min_excess_mm`] compete: a bulge of a single
//!   passage leaves a spur that ends at the wall, and on real scans such
//!   spurs (longer than the pruning length) otherwise made a slit's bulge or
//!   a floor corner the "main branch point" and mislabelled the side. Its
//!   three branches are its curves with the three largest arms; further
//!   curves there are labelled like any other curve.
//! - **Cut**: a branch keeps its pixels farther than `branch_cut_mm` from the
//!   branch point; a branch with no pixel that far is used uncut. Skeleton
//!   pixels within the cut radius are labelled by the pixel growth.
//! - **Left passage**: labelled as the mirror image (x → −x) of a right
//!   passage and mapped back, which is the paper's "reversed for the left"
//!   and makes mirror images get exactly mirrored skeletons and labels
//!   (two-subiteration thinning itself is not mirror-symmetric).
//! - **Detached lower component**: a skeleton component that is not
//!   connected to the main branch point and reaches lower (most negative
//!   z) than everything that is, is `inferior` — the paper's criterion for
//!   the inferior branch applied to a meatus that a congested turbinate cut
//!   off within the slice (on the phantom, the nearest-curve rule gave such a
//!   floor to the middle meatus). Other detached components go by the
//!   nearest-curve rule.
//! - **Junctions of labelled curves**: a curve whose end is a junction where
//!   curves of different passages meet (a skeleton loop, e.g. a middle
//!   meatus that rejoins the septal passage higher up) takes the label of
//!   the curve it continues most straightly, rather than the junction
//!   pixel's first label. Curves attached to the labelled skeleton are
//!   labelled before detached ones, inferior before superior before middle,
//!   so that where a middle and a superior path meet beyond a loop, the
//!   passage beyond is superior (the passage above the middle meatus). A
//!   curve *bridging* passages (both ends at labelled
//!   curves of different passages: the closing side of a loop) is labelled
//!   only after every other curve, so that the label of a loop's side
//!   cannot leak past the loop into the passage beyond it.
//! - **Middle / superior**: the middle branch is chosen among the two that are
//!   not inferior; the remaining one is *superior* (the passage above the
//!   middle meatus, paper Fig. 14, blue).
//! - **No branch point** (anterior slices, a single passage, or a skeleton
//!   without a three-way junction): every pixel of that side is `common` and
//!   the result carries [`LabelWarning::NoBranchPoint`].
//! - **Growth**: exact "closest unlabelled pixel to the labelled set" by a
//!   priority queue of (unlabelled, labelled) pixel pairs. Every mask
//!   component holds labelled pixels, so the closest pair is never farther
//!   apart than one diagonal pixel step `d`; each newly labelled pixel pushes
//!   its unlabelled mask pixels within `d`. A mask component without any
//!   labelled pixel (possible with `zhang-suen`, which can erase 2×2 blocks)
//!   is reached by an exhaustive search for the closest pair. On a pixel
//!   grid nearly every step is a tie (many pixels at one pixel step from the
//!   labelled set); ties go first-come first-served (the queue is FIFO among
//!   equal distances), so the labels grow as simultaneous wavefronts through
//!   the mask, i.e. by geodesic distance inside the airway — this is what
//!   keeps a thick passage from being claimed across a wall by a thin one.
//!   The seeds enter the queue in passage order (inferior, middle, superior),
//!   which decides pixels reached in the same wave and keeps mirror images
//!   mirrored.

use super::graph::{NodeKind, SkeletonGraph, pixel_distance_mm, prune_spurs};
use super::{SkeletonError, SkeletonParams, thin};
use crate::volume::{Geometry2, Image};
use ndarray::Array2;
use serde::{Deserialize, Serialize};
use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

/// Which nasal cavity a pixel belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Patient right (`x < 0`).
    Right,
    /// Patient left (`x > 0`).
    Left,
    /// Nasopharynx (both sides joined), or pixels exactly on `x = 0`.
    Common,
}

/// Passage label of a cavity pixel (the `passage` column of `csa.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Passage {
    /// Inferior meatus (paper Fig. 14, black).
    Inferior,
    /// Middle meatus (green).
    Middle,
    /// The passage above the middle meatus, superior meatus included (blue).
    Superior,
    /// Not split: nasopharynx, or a slice without a main branch point.
    Common,
}

impl Side {
    /// Name as written in tables (`right`, `left`, `common`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Right => "right",
            Self::Left => "left",
            Self::Common => "common",
        }
    }
}

impl Passage {
    /// Name as written in tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::Inferior => "inferior",
            Self::Middle => "middle",
            Self::Superior => "superior",
            Self::Common => "common",
        }
    }
}

/// A labelling that needed a fallback.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "warning", rename_all = "snake_case")]
pub enum LabelWarning {
    /// The side's skeleton has no three-way branch point: all its pixels are `common`.
    NoBranchPoint {
        /// Which side.
        side: Side,
    },
}

/// Label values of a NasalSeg-style cavity label map (`labels/P###_seg.nrrd`:
/// 3 right nasal cavity, 4 left nasal cavity, 5 nasopharynx).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CavityLabels {
    /// Right nasal cavity.
    pub right: i32,
    /// Left nasal cavity.
    pub left: i32,
    /// Nasopharynx.
    pub nasopharynx: i32,
}

impl Default for CavityLabels {
    fn default() -> Self {
        Self {
            right: 3,
            left: 4,
            nasopharynx: 5,
        }
    }
}

/// Labels of one side of a slice.
#[derive(Debug, Clone, PartialEq)]
pub struct SideLabels {
    /// Which side.
    pub side: Side,
    /// Passage of every pixel of this side's mask; `None` off it.
    pub passage: Array2<Option<Passage>>,
    /// The (pruned) skeleton of this side's mask.
    pub skeleton: Array2<bool>,
    /// Its graph.
    pub graph: SkeletonGraph,
    /// The main branch point, when one was found.
    pub main_branch_point: Option<[usize; 2]>,
    /// Set when a fallback was used.
    pub warning: Option<LabelWarning>,
}

/// Labels of a whole slice.
#[derive(Debug, Clone, PartialEq)]
pub struct SliceLabels {
    /// Side of every mask pixel; `None` off the mask.
    pub side: Array2<Option<Side>>,
    /// Passage of every mask pixel; `None` off the mask.
    pub passage: Array2<Option<Passage>>,
    /// Per-side details, in the order right, left, common (sides with pixels only).
    pub sides: Vec<SideLabels>,
    /// Fallbacks used.
    pub warnings: Vec<LabelWarning>,
}

fn position(g: &Geometry2, p: [usize; 2]) -> [f64; 2] {
    let v = g.origin + g.directions * nalgebra::Vector2::new(p[0] as f64, p[1] as f64);
    [v[0], v[1]]
}

fn check_geometry(g: &Geometry2) -> Result<(), SkeletonError> {
    let det = g.directions.determinant();
    if !det.is_finite() || det == 0.0 || g.origin.iter().any(|v| !v.is_finite()) {
        return Err(SkeletonError::Geometry(
            "pixel directions must be finite and independent".into(),
        ));
    }
    Ok(())
}

/// Splits a slice mask into right, left and common masks.
///
/// - `nasopharynx = true` (the slice lies behind the choana): every pixel is `common`.
/// - With a cavity label image (same grid): pixels labelled `right` / `left` /
///   `nasopharynx` get that side; other mask pixels fall back to the plane rule.
/// - Plane rule: `x < 0` right, `x > 0` left, `x = 0` common.
pub fn split_sides(
    mask: &Image<bool>,
    cavity: Option<&Image<i32>>,
    nasopharynx: bool,
    labels: &CavityLabels,
) -> Result<Array2<Option<Side>>, SkeletonError> {
    check_geometry(&mask.geometry)?;
    let shape = mask.data.dim();
    if let Some(c) = cavity {
        if c.data.dim() != shape {
            return Err(SkeletonError::ShapeMismatch {
                what: "cavity label image",
                expected: [shape.0, shape.1],
                actual: [c.data.dim().0, c.data.dim().1],
            });
        }
    }
    Ok(Array2::from_shape_fn(shape, |(i, j)| {
        if !mask.data[[i, j]] {
            return None;
        }
        if nasopharynx {
            return Some(Side::Common);
        }
        if let Some(c) = cavity {
            let l = c.data[[i, j]];
            if l == labels.right {
                return Some(Side::Right);
            } else if l == labels.left {
                return Some(Side::Left);
            } else if l == labels.nasopharynx {
                return Some(Side::Common);
            }
        }
        let x = position(&mask.geometry, [i, j])[0];
        Some(if x < 0.0 {
            Side::Right
        } else if x > 0.0 {
            Side::Left
        } else {
            Side::Common
        })
    }))
}

/// Splits a slice into sides and labels the passages of each.
pub fn label_slice(
    mask: &Image<bool>,
    cavity: Option<&Image<i32>>,
    nasopharynx: bool,
    labels: &CavityLabels,
    params: &SkeletonParams,
) -> Result<SliceLabels, SkeletonError> {
    params.validate()?;
    let side = split_sides(mask, cavity, nasopharynx, labels)?;
    let shape = mask.data.dim();
    let mut passage = Array2::from_elem(shape, None);
    let mut sides = Vec::new();
    let mut warnings = Vec::new();
    for s in [Side::Right, Side::Left, Side::Common] {
        let data = side.mapv(|v| v == Some(s));
        if !data.iter().any(|&b| b) {
            continue;
        }
        let sub = Image {
            data,
            geometry: mask.geometry,
        };
        let r = label_passages(&sub, s, params)?;
        for (p, l) in passage.iter_mut().zip(r.passage.iter()) {
            if l.is_some() {
                *p = *l;
            }
        }
        warnings.extend(r.warning);
        sides.push(r);
    }
    Ok(SliceLabels {
        side,
        passage,
        sides,
        warnings,
    })
}

/// Labels the passages of one side's mask (paper rules, see the module docs).
/// `Side::Common` labels every pixel `common`.
pub fn label_passages(
    mask: &Image<bool>,
    side: Side,
    params: &SkeletonParams,
) -> Result<SideLabels, SkeletonError> {
    params.validate()?;
    check_geometry(&mask.geometry)?;
    if side == Side::Left {
        // The left passage is labelled as the mirror image of a right one
        // (x -> -x, columns reversed) and mapped back, so that mirror images
        // get exactly mirrored skeletons and labels.
        let flipped = mirror_image(mask);
        let r = label_passages(&flipped, Side::Right, params)?;
        let n0 = mask.data.dim().0;
        let flip = |a: &Array2<Option<Passage>>| mirror_array(a);
        let skeleton = mirror_array(&r.skeleton);
        let graph = SkeletonGraph::build(skeleton.view(), &mask.geometry);
        return Ok(SideLabels {
            side,
            passage: flip(&r.passage),
            graph,
            skeleton,
            main_branch_point: r.main_branch_point.map(|p| [n0 - 1 - p[0], p[1]]),
            warning: r.warning.map(|_| LabelWarning::NoBranchPoint { side }),
        });
    }
    let g = &mask.geometry;
    let shape = mask.data.dim();
    let raw = thin(mask.data.view(), params.method);
    let (skeleton, graph) = prune_spurs(raw.view(), g, params.prune_spur_mm);
    let all_common = |warning| {
        Ok(SideLabels {
            side,
            passage: mask.data.mapv(|b| b.then_some(Passage::Common)),
            skeleton: skeleton.clone(),
            graph: graph.clone(),
            main_branch_point: None,
            warning,
        })
    };
    if side == Side::Common || !mask.data.iter().any(|&b| b) {
        return all_common(None);
    }
    let candidates = branch_point_candidates(&graph, mask, params.branch_min_excess_mm);
    let r = params.branch_cut_mm;
    // The best-scored candidate whose inferior branch does not loop back
    // into another of its branches; the best-scored one if none qualifies.
    let mut evaluated = candidates.iter().map(|&n| {
        let (incident, branches) = three_branches(&graph, g, n, r);
        let inferior = lowest_branch(g, &branches);
        (n, incident, branches, inferior)
    });
    let Some(top) = evaluated.next() else {
        return all_common(Some(LabelWarning::NoBranchPoint { side }));
    };
    let loops_back =
        |(n, incident, _, inferior): &(usize, Vec<(usize, f64)>, Vec<Branch>, usize)| {
            inferior_loops_back(&graph, *n, incident, *inferior)
        };
    let (main, incident, branches, inferior) = if loops_back(&top) {
        evaluated.find(|e| !loops_back(e)).unwrap_or(top)
    } else {
        top
    };
    let centre = graph.nodes[main].pixel;
    let rest: Vec<usize> = (0..3).filter(|&b| b != inferior).collect();
    // Right passage: most negative minimum x; left: most positive maximum x.
    let lateral_sign = if side == Side::Left { -1.0 } else { 1.0 };
    let middle = pick_extreme(g, &branches, &rest, 0, lateral_sign);
    let superior = *rest.iter().find(|&&b| b != middle).expect("two remain");

    let mut skel_label: Array2<Option<Passage>> = Array2::from_elem(shape, None);
    let mut labelled: Vec<([usize; 2], Passage)> = Vec::new();
    let mut curve_label: Vec<Option<Passage>> = vec![None; graph.curves.len()];
    for (b, lab) in [
        (inferior, Passage::Inferior),
        (middle, Passage::Middle),
        (superior, Passage::Superior),
    ] {
        curve_label[incident[b].0] = Some(lab);
        for &p in &branches[b] {
            if skel_label[p].is_none() {
                skel_label[p] = Some(lab);
                labelled.push((p, lab));
            }
        }
    }

    // A skeleton component apart from the main branch point's that reaches
    // lower than all of it is inferior: the paper's own criterion for the
    // inferior branch (the most negative minimum in the top–bottom
    // direction), applied to a meatus a congested turbinate has cut off from
    // the rest of the side. Other detached components go by nearness below.
    let (attached_low, detached) = components_by_lowest_z(&graph, g, main);
    for (comp, low) in detached {
        if low < attached_low {
            for &c in &comp {
                curve_label[c] = Some(Passage::Inferior);
                for &p in &graph.curves[c].pixels {
                    if skel_label[p].is_none() {
                        skel_label[p] = Some(Passage::Inferior);
                        labelled.push((p, Passage::Inferior));
                    }
                }
            }
        }
    }

    // Curve by curve: the unlabelled curve with an end point closest to a
    // labelled pixel takes that pixel's label.
    let ends = |c: usize| -> Vec<[usize; 2]> {
        let px = &graph.curves[c].pixels;
        if graph.curves[c].start.is_none() {
            px.clone()
        } else {
            vec![px[0], px[px.len() - 1]]
        }
    };
    let mut best: Vec<(f64, Passage)> = vec![(f64::INFINITY, Passage::Common); graph.curves.len()];
    let update = |best: &mut [(f64, Passage)],
                  curve_label: &[Option<Passage>],
                  new: &[([usize; 2], Passage)]| {
        for c in 0..graph.curves.len() {
            if curve_label[c].is_some() {
                continue;
            }
            for e in ends(c) {
                for &(p, lab) in new {
                    let d = pixel_distance_mm(g, e, p);
                    if d < best[c].0 || (d == best[c].0 && lab < best[c].1) {
                        best[c] = (d, lab);
                    }
                }
            }
        }
    };
    update(&mut best, &curve_label, &labelled);
    // Curves attached to the labelled skeleton (an end within `join_mm`) go
    // first, inferior before superior before middle: where a middle and a
    // superior path meet at a junction beyond a loop, the passage beyond is
    // the one above the middle meatus (paper Fig. 14). Then by distance.
    let join = join_mm(g);
    let rank = |l: Passage| match l {
        Passage::Inferior => 0,
        Passage::Superior => 1,
        Passage::Middle => 2,
        Passage::Common => 3,
    };
    loop {
        let mut ready: Vec<usize> = (0..graph.curves.len())
            .filter(|&c| curve_label[c].is_none() && best[c].0.is_finite())
            .collect();
        let key = |c: usize| {
            let attached = best[c].0 <= join;
            (!attached, if attached { rank(best[c].1) } else { 0 })
        };
        ready.sort_by(|&a, &b| {
            key(a)
                .cmp(&key(b))
                .then(best[a].0.total_cmp(&best[b].0))
                .then(rank(best[a].1).cmp(&rank(best[b].1)))
                .then(a.cmp(&b))
        });
        // Bridges between passages wait until every other curve is labelled.
        let Some(c) = ready
            .iter()
            .copied()
            .find(|&c| !is_bridge(&graph, g, c, &curve_label))
            .or(ready.first().copied())
        else {
            break;
        };
        let mut lab = best[c].1;
        if best[c].0 <= join {
            if let Some(l) = straightest_continuation(&graph, g, c, &curve_label) {
                lab = l;
            }
        }
        curve_label[c] = Some(lab);
        let mut new = Vec::new();
        for &p in &graph.curves[c].pixels {
            if skel_label[p].is_none() && pixel_distance_mm(g, p, centre) > r {
                skel_label[p] = Some(lab);
                new.push((p, lab));
            }
        }
        labelled.extend_from_slice(&new);
        update(&mut best, &curve_label, &new);
    }

    let passage = grow(mask, &labelled);
    Ok(SideLabels {
        side,
        passage,
        skeleton,
        graph,
        main_branch_point: Some(centre),
        warning: None,
    })
}

/// A branch's skeleton pixels.
type Branch = Vec<[usize; 2]>;

/// The three branches of node `n`: its curves with the largest arms (in
/// that order, as `(curve, arm length)`), and each one's pixels farther than
/// `r` from the node — all its pixels off the node when none is that far.
fn three_branches(
    graph: &SkeletonGraph,
    g: &Geometry2,
    n: usize,
    r: f64,
) -> (Vec<(usize, f64)>, Vec<Branch>) {
    let centre = graph.nodes[n].pixel;
    let mut incident: Vec<(usize, f64)> = graph.nodes[n]
        .curves
        .iter()
        .map(|&c| (c, arm_length(graph, n, c)))
        .collect();
    incident.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    incident.truncate(3);
    let branches = incident
        .iter()
        .map(|&(c, _)| {
            let all: Vec<[usize; 2]> = graph.curves[c]
                .pixels
                .iter()
                .copied()
                .filter(|p| !graph.nodes[n].pixels.contains(p))
                .collect();
            let cut: Vec<[usize; 2]> = all
                .iter()
                .copied()
                .filter(|&p| pixel_distance_mm(g, p, centre) > r)
                .collect();
            if !cut.is_empty() {
                cut
            } else if !all.is_empty() {
                all
            } else {
                graph.curves[c].pixels.clone()
            }
        })
        .collect();
    (incident, branches)
}

/// Among `candidates` (indices into `branches`), the branch whose smallest
/// `sign · coordinate[axis]` is smallest (ties: lowest index): axis 1, sign
/// +1 is the paper's "most negative minimum in the top–bottom direction".
fn pick_extreme(
    g: &Geometry2,
    branches: &[Vec<[usize; 2]>],
    candidates: &[usize],
    axis: usize,
    sign: f64,
) -> usize {
    let extreme = |pixels: &[[usize; 2]]| {
        pixels
            .iter()
            .map(|&p| sign * position(g, p)[axis])
            .fold(f64::INFINITY, f64::min)
    };
    *candidates
        .iter()
        .min_by(|&&a, &&b| {
            extreme(&branches[a])
                .total_cmp(&extreme(&branches[b]))
                .then(a.cmp(&b))
        })
        .expect("three branches")
}

/// The inferior branch (index into `branches`): the lowest.
fn lowest_branch(g: &Geometry2, branches: &[Vec<[usize; 2]>]) -> usize {
    pick_extreme(g, branches, &[0, 1, 2], 1, 1.0)
}

/// Whether the inferior branch of node `n` leads into the same skeleton
/// loop as another of its three branches: then the node is a junction of
/// the inferior meatus around a detached inferior turbinate (both curves are
/// one passage), not the point where the middle turbinate branches off.
fn inferior_loops_back(
    graph: &SkeletonGraph,
    n: usize,
    incident: &[(usize, f64)],
    inferior: usize,
) -> bool {
    let arm = arm_curves(graph, n, incident[inferior].0);
    incident
        .iter()
        .enumerate()
        .any(|(b, &(c, _))| b != inferior && arm.contains(&c))
}

fn mirror_array<T: Clone>(a: &Array2<T>) -> Array2<T> {
    let n0 = a.dim().0;
    Array2::from_shape_fn(a.dim(), |(i, j)| a[[n0 - 1 - i, j]].clone())
}

/// The mask with columns reversed and the plane mirrored (x -> -x): pixel
/// `(i, j)` of the result is pixel `(n0 - 1 - i, j)` of `mask`, at the
/// mirrored position.
fn mirror_image(mask: &Image<bool>) -> Image<bool> {
    let n0 = mask.data.dim().0;
    let g = &mask.geometry;
    let m = nalgebra::Matrix2::new(-1.0, 0.0, 0.0, 1.0);
    let directions = m * g.directions * m;
    let origin = m * (g.origin + g.directions * nalgebra::Vector2::new((n0 - 1) as f64, 0.0));
    Image {
        data: mirror_array(&mask.data),
        geometry: Geometry2 { directions, origin },
    }
}

/// Branch points with three *genuine* arms — arms that reach farther from
/// the point than the distance from the point to the airway wall plus
/// `min_excess_mm` (see [`SkeletonParams::branch_min_excess_mm`]) — best
/// first: by the length of the third-largest arm (ties: lowest index).
fn branch_point_candidates(
    graph: &SkeletonGraph,
    mask: &Image<bool>,
    min_excess_mm: f64,
) -> Vec<usize> {
    let mut scored: Vec<(f64, usize)> = Vec::new();
    for (n, node) in graph.nodes_of(NodeKind::Branch) {
        if node.curves.len() < 3 {
            continue;
        }
        let wall = wall_distance_mm(mask, node.pixel);
        let mut arms: Vec<f64> = node
            .curves
            .iter()
            .filter(|&&c| arm_reach_mm(graph, &mask.geometry, n, c) > wall + min_excess_mm)
            .map(|&c| arm_length(graph, n, c))
            .collect();
        if arms.len() < 3 {
            continue;
        }
        arms.sort_by(|a, b| b.total_cmp(a));
        scored.push((arms[2], n));
    }
    scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    scored.into_iter().map(|(_, n)| n).collect()
}

/// Distance (mm) from pixel `p` to the nearest background pixel of `mask`
/// (pixels outside the image are background): the local half-width of the
/// airway. Searched in square rings of growing size around `p`.
fn wall_distance_mm(mask: &Image<bool>, p: [usize; 2]) -> f64 {
    let g = &mask.geometry;
    let (n0, n1) = mask.data.dim();
    let smallest = g
        .directions
        .singular_values()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let mut best = f64::INFINITY;
    let mut k: isize = 1;
    while (k as f64 - 1.0) * smallest <= best {
        for dj in -k..=k {
            for di in -k..=k {
                if di.abs() != k && dj.abs() != k {
                    continue;
                }
                let (a, b) = (p[0] as isize + di, p[1] as isize + dj);
                let outside = a < 0 || b < 0 || a as usize >= n0 || b as usize >= n1;
                if outside || !mask.data[[a as usize, b as usize]] {
                    let d = (g.directions * nalgebra::Vector2::new(di as f64, dj as f64)).norm();
                    best = best.min(d);
                }
            }
        }
        k += 1;
    }
    best
}

/// Curve ends this close count as one junction: 1 mm, or 1.5 diagonal
/// pixel steps on coarse grids.
fn join_mm(g: &Geometry2) -> f64 {
    let diagonal = (g.directions * nalgebra::Vector2::new(1.0, 1.0))
        .norm()
        .max((g.directions * nalgebra::Vector2::new(1.0, -1.0)).norm());
    (1.5 * diagonal).max(1.0)
}

/// When an end of unlabelled curve `c` is a junction where labelled curves
/// of different passages meet (ends within [`join_mm`]; a loop of the skeleton: a middle meatus
/// that rejoins the septal passage), the label of the one that `c`
/// continues most straightly — smallest turn between the directions over
/// the last 2 mm of each curve at the junction; `None` when no such choice
/// arises. Without it the junction pixel's first label (passage order) would
/// decide, which on the phantom gave the superior passage above such a loop
/// to the middle meatus.
fn straightest_continuation(
    graph: &SkeletonGraph,
    g: &Geometry2,
    c: usize,
    curve_label: &[Option<Passage>],
) -> Option<Passage> {
    let step = g
        .directions
        .column(0)
        .norm()
        .min(g.directions.column(1).norm());
    let k = ((2.0 / step).ceil() as usize).max(1);
    // Direction along `pixels` away from its end nearest to `e`, when that
    // end is within `join_mm` of `e` (a junction can be a cluster of nodes).
    let inward = |pixels: &[[usize; 2]], e: [usize; 2]| -> Option<[f64; 2]> {
        let n = pixels.len();
        let (d0, d1) = (
            pixel_distance_mm(g, pixels[0], e),
            pixel_distance_mm(g, pixels[n - 1], e),
        );
        let (end, inner) = if d0 <= d1 {
            (pixels[0], pixels[k.min(n - 1)])
        } else {
            (pixels[n - 1], pixels[n - 1 - k.min(n - 1)])
        };
        if d0.min(d1) > join_mm(g) {
            return None;
        }
        let (a, b) = (position(g, inner), position(g, end));
        let d = [a[0] - b[0], a[1] - b[1]];
        let len = d[0].hypot(d[1]);
        (len > 0.0).then(|| [d[0] / len, d[1] / len])
    };
    let own = &graph.curves[c].pixels;
    let mut best: Option<(f64, Passage)> = None;
    let mut labels = std::collections::BTreeSet::new();
    for e in [own[0], own[own.len() - 1]] {
        let Some(out_of_c) = inward(own, e).map(|d| [-d[0], -d[1]]) else {
            continue;
        };
        for (l, curve) in graph.curves.iter().enumerate() {
            let Some(lab) = curve_label[l] else { continue };
            if l == c {
                continue;
            }
            let Some(into_l) = inward(&curve.pixels, e) else {
                continue;
            };
            labels.insert(lab);
            let straight = out_of_c[0] * into_l[0] + out_of_c[1] * into_l[1];
            if best.is_none_or(|b| straight > b.0 || (straight == b.0 && lab < b.1)) {
                best = Some((straight, lab));
            }
        }
    }
    (labels.len() > 1).then_some(best?.1)
}

/// Whether both ends of curve `c` meet labelled curves (ends within
/// [`join_mm`]) and the labels there are not all one passage: the curve
/// bridges two passages (a skeleton loop closing, e.g. the lateral side of a
/// middle meatus that rejoins the septal passage). Such a curve is labelled
/// after all others, so that its label cannot leak past the loop into the
/// curves beyond it.
fn is_bridge(
    graph: &SkeletonGraph,
    g: &Geometry2,
    c: usize,
    curve_label: &[Option<Passage>],
) -> bool {
    let own = &graph.curves[c].pixels;
    if graph.curves[c].start.is_none() {
        return false;
    }
    let join = join_mm(g);
    let at = |e: [usize; 2]| -> Vec<Passage> {
        graph
            .curves
            .iter()
            .enumerate()
            .filter(|&(l, _)| l != c)
            .filter_map(|(l, curve)| {
                let lab = curve_label[l]?;
                let px = &curve.pixels;
                let near = pixel_distance_mm(g, px[0], e) <= join
                    || pixel_distance_mm(g, px[px.len() - 1], e) <= join;
                near.then_some(lab)
            })
            .collect()
    };
    let (a, b) = (at(own[0]), at(own[own.len() - 1]));
    !a.is_empty() && !b.is_empty() && a.iter().chain(&b).any(|&l| l != a[0])
}

/// The lowest z (mm) of the skeleton component holding node `main`, and
/// every other component as its curves (ascending) with its lowest z.
fn components_by_lowest_z(
    graph: &SkeletonGraph,
    g: &Geometry2,
    main: usize,
) -> (f64, Vec<(Vec<usize>, f64)>) {
    let own = graph.nodes[main]
        .curves
        .first()
        .map(|&c| graph.curves[c].component);
    let mut by: std::collections::BTreeMap<usize, (Vec<usize>, f64)> = Default::default();
    for (c, curve) in graph.curves.iter().enumerate() {
        let low = curve
            .pixels
            .iter()
            .map(|&p| position(g, p)[1])
            .fold(f64::INFINITY, f64::min);
        let e = by
            .entry(curve.component)
            .or_insert((Vec::new(), f64::INFINITY));
        e.0.push(c);
        e.1 = e.1.min(low);
    }
    let attached_low = own
        .and_then(|o| by.remove(&o))
        .map_or(f64::INFINITY, |e| e.1);
    (attached_low, by.into_values().collect())
}

/// Largest distance (mm) from node `n`'s pixel to a pixel of the arm through
/// curve `c` (all skeleton reachable through `c` without passing `n`).
fn arm_reach_mm(graph: &SkeletonGraph, g: &Geometry2, n: usize, c: usize) -> f64 {
    let centre = graph.nodes[n].pixel;
    arm_curves(graph, n, c)
        .iter()
        .flat_map(|&d| graph.curves[d].pixels.iter())
        .map(|&q| pixel_distance_mm(g, q, centre))
        .fold(0.0, f64::max)
}

/// Curves of the arm of node `n` through curve `c`.
fn arm_curves(graph: &SkeletonGraph, n: usize, c: usize) -> Vec<usize> {
    let mut seen_curve = vec![false; graph.curves.len()];
    let mut seen_node = vec![false; graph.nodes.len()];
    seen_node[n] = true;
    seen_curve[c] = true;
    let mut out = vec![c];
    let mut stack: Vec<usize> = [graph.curves[c].start, graph.curves[c].end]
        .into_iter()
        .flatten()
        .filter(|&m| m != n)
        .collect();
    while let Some(m) = stack.pop() {
        if seen_node[m] {
            continue;
        }
        seen_node[m] = true;
        for &d in &graph.nodes[m].curves {
            if seen_curve[d] {
                continue;
            }
            seen_curve[d] = true;
            out.push(d);
            for k in [graph.curves[d].start, graph.curves[d].end]
                .into_iter()
                .flatten()
            {
                if !seen_node[k] {
                    stack.push(k);
                }
            }
        }
    }
    out
}

/// Length (mm) of the arm of node `n` through curve `c`: the total length of
/// the skeleton reachable through `c` without passing `n` again, divided
/// among the curves of `n` that reach the same skeleton. In a tree each
/// curve has its own arm and the division changes nothing; at a junction on
/// a skeleton loop (a meatus around a turbinate that is cut off from the
/// wall in this slice) the two curves of the loop lead to one arm and share
/// its length, so a loop's junction does not count its loop twice and lose
/// the main branch point to it.
fn arm_length(graph: &SkeletonGraph, n: usize, c: usize) -> f64 {
    let arm = arm_curves(graph, n, c);
    let length: f64 = arm.iter().map(|&d| graph.curves[d].length_mm).sum();
    let sharing = graph.nodes[n]
        .curves
        .iter()
        .filter(|&&d| arm.contains(&d))
        .count()
        .max(1);
    length / sharing as f64
}

#[derive(PartialEq)]
struct Entry {
    dist: f64,
    label: Passage,
    seq: u64,
    pixel: [usize; 2],
}
impl Eq for Entry {}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        self.dist.total_cmp(&o.dist).then(self.seq.cmp(&o.seq))
    }
}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// Labels every mask pixel: repeatedly the unlabelled pixel closest to the
/// labelled set takes the label of its nearest labelled pixel.
fn grow(mask: &Image<bool>, seeds: &[([usize; 2], Passage)]) -> Array2<Option<Passage>> {
    let g = &mask.geometry;
    let shape = mask.data.dim();
    let mut out: Array2<Option<Passage>> = Array2::from_elem(shape, None);
    if seeds.is_empty() {
        return out;
    }
    // Offsets within one diagonal step.
    let step =
        |di: isize, dj: isize| (g.directions * nalgebra::Vector2::new(di as f64, dj as f64)).norm();
    let reach = [(1, 0), (0, 1), (1, 1), (1, -1)]
        .iter()
        .map(|&(a, b)| step(a, b))
        .fold(0.0, f64::max);
    let smallest = g
        .directions
        .singular_values()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let k = ((reach / smallest).ceil() as isize).max(1);
    let mut offsets = Vec::new();
    for dj in -k..=k {
        for di in -k..=k {
            let d = step(di, dj);
            if (di, dj) != (0, 0) && d <= reach * (1.0 + 1e-12) {
                offsets.push((di, dj, d));
            }
        }
    }
    let mut heap: BinaryHeap<Reverse<Entry>> = BinaryHeap::new();
    let mut seq = 0u64;
    let mut remaining = mask.data.iter().filter(|&&b| b).count();
    let push_from = |p: [usize; 2],
                     lab: Passage,
                     out: &Array2<Option<Passage>>,
                     heap: &mut BinaryHeap<Reverse<Entry>>,
                     seq: &mut u64| {
        for &(di, dj, d) in &offsets {
            let a = p[0] as isize + di;
            let b = p[1] as isize + dj;
            if a < 0 || b < 0 || a as usize >= shape.0 || b as usize >= shape.1 {
                continue;
            }
            let q = [a as usize, b as usize];
            if mask.data[q] && out[q].is_none() {
                heap.push(Reverse(Entry {
                    dist: d,
                    label: lab,
                    seq: *seq,
                    pixel: q,
                }));
                *seq += 1;
            }
        }
    };
    for &(p, lab) in seeds {
        if mask.data[p] && out[p].is_none() {
            out[p] = Some(lab);
            remaining -= 1;
        }
    }
    // Seeds push in passage order, so that among pixels reached at the same
    // distance in the same wave the earlier passage wins (mirror-invariant).
    let mut ordered: Vec<([usize; 2], Passage)> = seeds.to_vec();
    ordered.sort_by_key(|&(_, l)| l);
    for &(p, lab) in &ordered {
        push_from(p, lab, &out, &mut heap, &mut seq);
    }
    while remaining > 0 {
        while let Some(Reverse(e)) = heap.pop() {
            if out[e.pixel].is_some() {
                continue;
            }
            out[e.pixel] = Some(e.label);
            remaining -= 1;
            push_from(e.pixel, e.label, &out, &mut heap, &mut seq);
        }
        if remaining == 0 {
            break;
        }
        // Mask components without a labelled pixel: the globally closest
        // (unlabelled, labelled) pair by exhaustive search (only reached when
        // thinning erased a whole component, e.g. a 2x2 block under
        // zhang-suen, so the search runs once per such component).
        let labelled: Vec<([f64; 2], Passage)> = out
            .indexed_iter()
            .filter_map(|((i, j), l)| l.map(|l| (position(g, [i, j]), l)))
            .collect();
        let mut best: Option<(f64, Passage, [usize; 2])> = None;
        for ((i, j), &m) in mask.data.indexed_iter() {
            if !m || out[[i, j]].is_some() {
                continue;
            }
            let q = position(g, [i, j]);
            for &(p, l) in &labelled {
                let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                if best.is_none_or(|b| (d, l) < (b.0, b.1)) {
                    best = Some((d, l, [i, j]));
                }
            }
        }
        let (_, lab, p) = best.expect("an unlabelled pixel remains");
        out[p] = Some(lab);
        remaining -= 1;
        push_from(p, lab, &out, &mut heap, &mut seq);
    }
    out
}
