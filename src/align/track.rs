//! The two nasal cavities and the nasopharynx of an **unsided** air mask
//! (CT, voxelised mesh), found by tracking them plane by plane through the
//! coronal planes of the scan grid.
//!
//! Between the nostrils and the choanae the septum divides the airway: in a
//! coronal plane the right and the left cavity are different 2-D
//! components, and behind the posterior end of the septum (the choanae) they
//! open into one, the nasopharynx. So:
//!
//! 1. **Start plane**: from the coronal plane at the 30th percentile of the
//!    air's LPS y outwards (to the 15th and 50th percentiles), the first plane
//!    whose largest 2-D air component right of the mid-sagittal plane and the
//!    largest left of it each hold at least 10 mm². These two are the seeds.
//! 2. **Tracking**: plane by plane, posteriorly and anteriorly, a side keeps
//!    every 2-D component of the next plane that overlaps (same in-plane
//!    pixel) what it held in the previous one. Air that never overlaps — the
//!    oral cavity under the palate, residue of the air in front of the lip,
//!    sinus chambers that join the cavity only through their ostium in a
//!    plane not yet reached — is not tracked. Anteriorly (where the septum
//!    divides the airway up to the nostrils) each side keeps only the pixels
//!    on its half of the mid-sagittal plane, and a side that vanishes for
//!    more than 5 planes (a nasal valve closed at the threshold) is looked
//!    for again in the air on its half within 5 mm of its last pixels. On
//!    NasalSeg P044 the left side was lost at the valve and the right one
//!    took both vestibules through air under the nostrils (AMS–choana 45 mm
//!    against 66 mm from the labels; 68 mm with the rule).
//! 3. **Join**: going posteriorly, the first plane where one component
//!    overlaps both sides (near the floor, beyond one- or two-pixel bridges).
//! 4. **Nasopharynx**: from that plane on, posteriorly, what overlaps the
//!    merged component.
//! 5. **Choana**: the first plane from the join on where the septum divides
//!    less than half of the airway's height ([`super::septum_share`]; the
//!    vomer's free edge still divides the upper airway for a few mm behind
//!    the join). The choana is the centroid of the tracked air in the plane
//!    before it, half a plane behind — the counterpart of the label path's
//!    interface between the cavity labels and the nasopharynx label, whose
//!    cut the NasalSeg annotators put about there. On the 9 NasalSeg CT
//!    cases it lies −1.8…+0.6 mm along y from the label choana (mean
//!    |Δy| 0.53 mm; the join: −5.3…0.0, 1.58 mm), and the CT study's
//!    average agrees with the label study's at Dice 0.8419 (0.8292 with the
//!    join; session 21).
//!
//! The tracked classes (right, left, nasopharynx; 0 elsewhere) serve the
//! landmarks (the AMS surrogate's floor is then the cavity's, not the
//! mouth's). Known limitation:
//! a sinus whose ostium lies in a tracked plane is tracked from there on, in
//! the direction of the march (measured in the closing notes of issue 5).

use super::AlignError;
use super::ams::PlaneAxes;
use super::septum_share::septum_share;
use crate::prep::{AirwayClass, AirwayMask};
use crate::volume::Geometry;
use nalgebra::Vector3;
use ndarray::{Array2, Array3, Axis};

/// Planes a side may vanish for (after the erosion) before the tracking fails.
const GAP_PLANES: usize = 5;

/// In-plane reach (mm) of the search for a side lost in the anterior march.
const REACQUIRE_MM: f64 = 5.0;

/// Height above the sides' floor within which the choanae must join them
/// (mm). Above the band the sides may meet through the sphenoethmoidal
/// recess before the septum ends at the floor. With 12 mm the CT choana lay
/// 1.3–5.4 mm in front of the label choana (the interface of labels 3/4 and
/// 5) on the 9 NasalSeg CT cases, with 9 mm 0.1–5.3 mm (7 of 9 within 2
/// mm), with 6 mm 0.7–5.3 mm and up to 4.1 mm behind it
/// (`examples/ct_vs_labels.rs`, session 11).
const JOIN_BAND_MM: f64 = 9.0;

/// Height of the choanae above the floor (mm; adult choanae are about 25 mm high).
const CHOANA_HEIGHT_MM: f64 = 25.0;

/// The choana plane is the first from the join on where the septum divides
/// less than this share of the height ([`septum_share`]): on the 9
/// NasalSeg CT cases 0.4 / 0.5 / 0.6 put it 1.04 / 0.46 / 1.24 mm (mean)
/// from the label cut along y (the join: 1.58 mm).
pub const CHOANA_SEPTUM_SHARE: f64 = 0.5;

/// How far behind the join (mm) the choana plane is looked for; beyond, the
/// join's plane is kept (the 9 CT cases: 0–4.1 mm).
const CHOANA_SEARCH_MM: f64 = 10.0;

/// What the tracking found.
#[derive(Debug, Clone)]
pub struct Tracked {
    /// Per voxel: [`AirwayClass::Right`], `Left`, `Nasopharynx` or 0.
    pub classes: Array3<u8>,
    /// The choana (LPS mm).
    pub choana: Vector3<f64>,
}

/// The array axis whose step is most nearly along LPS y, and the sign of
/// that step's y (+1: the index grows posteriorly).
pub(crate) fn ap_axis(g: &Geometry) -> (usize, f64) {
    g.axis_along(nalgebra::Vector3::y())
}

/// 4-connected components of a 2-D boolean plane: labels (0 = none) and sizes.
fn components(air: &Array2<bool>) -> (Array2<u32>, Vec<usize>) {
    let (n0, n1) = air.dim();
    let mut lab = Array2::<u32>::zeros((n0, n1));
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for i in 0..n0 {
        for j in 0..n1 {
            if !air[[i, j]] || lab[[i, j]] != 0 {
                continue;
            }
            let id = sizes.len() as u32 + 1;
            lab[[i, j]] = id;
            stack.push((i, j));
            let mut n = 0;
            while let Some((a, b)) = stack.pop() {
                n += 1;
                let mut visit = |x: usize, y: usize| {
                    if air[[x, y]] && lab[[x, y]] == 0 {
                        lab[[x, y]] = id;
                        stack.push((x, y));
                    }
                };
                if a > 0 {
                    visit(a - 1, b);
                }
                if a + 1 < n0 {
                    visit(a + 1, b);
                }
                if b > 0 {
                    visit(a, b - 1);
                }
                if b + 1 < n1 {
                    visit(a, b + 1);
                }
            }
            sizes.push(n);
        }
    }
    (lab, sizes)
}

/// Erosion by the 3 × 3 box: bridges one or two pixels thick (a septum
/// thinned by partial volume, a slit between two ethmoid cells) no longer
/// join the two sides.
fn erode(air: &Array2<bool>) -> Array2<bool> {
    let (n0, n1) = air.dim();
    let mut out = Array2::from_elem((n0, n1), false);
    for i in 1..n0.saturating_sub(1) {
        for j in 1..n1.saturating_sub(1) {
            out[[i, j]] = (i - 1..=i + 1).all(|a| (j - 1..=j + 1).all(|b| air[[a, b]]));
        }
    }
    out
}

/// Whether the component `joint`, which overlaps both sides' previous
/// pixels `rp` and `lp`, still joins them after an erosion by the 3 × 3 box:
/// the choanae do, a one- or two-pixel bridge (a septum thinned by partial
/// volume, a slit between ethmoid cells) does not.
fn joined_beyond_bridges(joint: &Array2<bool>, rp: &Array2<bool>, lp: &Array2<bool>) -> bool {
    let e = erode(joint);
    let (lab, sizes) = components(&e);
    let hr = overlapping(&lab, sizes.len(), rp);
    let hl = overlapping(&lab, sizes.len(), lp);
    hr.iter().zip(&hl).any(|(a, b)| *a && *b)
}

/// The index triple of in-plane pixel (i, j) of plane `p` along axis `ax`.
fn index3(ax: usize, p: usize, i: usize, j: usize) -> [usize; 3] {
    match ax {
        0 => [p, i, j],
        1 => [i, p, j],
        _ => [i, j, p],
    }
}

/// The components of `lab` that overlap `prev` (true pixels), as a mask, and
/// for each component id whether it does.
fn overlapping(lab: &Array2<u32>, n: usize, prev: &Array2<bool>) -> Vec<bool> {
    let mut hit = vec![false; n + 1];
    for (l, p) in lab.iter().zip(prev.iter()) {
        if *p && *l != 0 {
            hit[*l as usize] = true;
        }
    }
    hit
}

/// The components of `lab` with a pixel in the bounding box of `prev`
/// (true pixels) grown by `reach_mm` (pixel sizes `px_mm` along the two
/// array axes), and for each component id whether it has one.
fn near_box(
    lab: &Array2<u32>,
    n: usize,
    prev: &Array2<bool>,
    px_mm: [f64; 2],
    reach_mm: f64,
) -> Vec<bool> {
    let mut hit = vec![false; n + 1];
    let (mut lo, mut hi) = ([usize::MAX; 2], [0usize; 2]);
    for ((i, j), &v) in prev.indexed_iter() {
        if v {
            lo = [lo[0].min(i), lo[1].min(j)];
            hi = [hi[0].max(i), hi[1].max(j)];
        }
    }
    if lo[0] == usize::MAX {
        return hit;
    }
    let grow = [0, 1].map(|k| (reach_mm / px_mm[k]).ceil() as usize);
    for ((i, j), &l) in lab.indexed_iter() {
        if l != 0
            && i + grow[0] >= lo[0]
            && i <= hi[0] + grow[0]
            && j + grow[1] >= lo[1]
            && j <= hi[1] + grow[1]
        {
            hit[l as usize] = true;
        }
    }
    hit
}

fn select(lab: &Array2<u32>, ids: &[bool]) -> Array2<bool> {
    lab.mapv(|l| l != 0 && ids[l as usize])
}

/// Tracks the cavities and the nasopharynx (see the module docs).
pub fn track(mask: &AirwayMask, axes: &PlaneAxes) -> Result<Tracked, AlignError> {
    track_with(mask, axes, CHOANA_SEPTUM_SHARE)
}

/// [`track`] with the choana plane the first from the join on whose septum
/// share is below `septum_share_below` (above 1: the join itself).
pub fn track_with(
    mask: &AirwayMask,
    axes: &PlaneAxes,
    septum_share_below: f64,
) -> Result<Tracked, AlignError> {
    let g = mask.classes.geometry;
    let data = &mask.classes.data;
    let (ax, sign) = ap_axis(&g);
    let np = data.len_of(Axis(ax));
    let air_of = |p: usize| data.index_axis(Axis(ax), p).mapv(|v| v != 0);
    let world = |ax: usize, p: usize, i: usize, j: usize| {
        let [a, b, c] = index3(ax, p, i, j);
        g.index_to_world(Vector3::new(a as f64, b as f64, c as f64))
            .mm
    };
    // Planes ordered anterior → posterior.
    let order: Vec<usize> = if sign > 0.0 {
        (0..np).collect()
    } else {
        (0..np).rev().collect()
    };
    let counts: Vec<usize> = order
        .iter()
        .map(|&p| air_of(p).iter().filter(|v| **v).count())
        .collect();
    let total: usize = counts.iter().sum();
    if total == 0 {
        return Err(AlignError::NoInterface);
    }
    let rank_of = |q: f64| {
        let mut acc = 0usize;
        for (r, c) in counts.iter().enumerate() {
            acc += c;
            if acc as f64 >= q * total as f64 {
                return r;
            }
        }
        counts.len() - 1
    };
    let (r15, r30, r50) = (rank_of(0.15), rank_of(0.30), rank_of(0.50));
    let g2 = g.spacing();
    let in_plane: Vec<usize> = (0..3).filter(|k| *k != ax).collect();
    let px_mm2 = g2[in_plane[0]].0 * g2[in_plane[1]].0;
    let min_px = (10.0 / px_mm2).ceil() as usize;
    // 1. Start plane and seeds.
    let mut candidates: Vec<usize> = (r30..=r50).collect();
    candidates.extend((r15..r30).rev());
    let mut start = None;
    for r in candidates {
        let p = order[r];
        let air = air_of(p);
        let (lab, sizes) = components(&air);
        let mut side_best = [(0usize, 0u32); 2]; // (size, id) right, left
        let mut sum_u = vec![0.0; sizes.len() + 1];
        for ((i, j), &l) in lab.indexed_iter() {
            if l != 0 {
                sum_u[l as usize] += axes.normal.dot(&(world(ax, p, i, j) - axes.point));
            }
        }
        for (c, &n) in sizes.iter().enumerate() {
            let id = c as u32 + 1;
            let s = usize::from(sum_u[id as usize] / n as f64 >= 0.0);
            if n > side_best[s].0 {
                side_best[s] = (n, id);
            }
        }
        if side_best.iter().all(|(n, _)| *n >= min_px) {
            let r_seed = lab.mapv(|l| l == side_best[0].1);
            let l_seed = lab.mapv(|l| l == side_best[1].1);
            start = Some((r, r_seed, l_seed));
            break;
        }
    }
    let (r0, r_seed, l_seed) = start.ok_or(AlignError::Missing(
        "two separate nasal cavities in the coronal planes between the nostrils and the choanae",
    ))?;
    let mut classes = Array3::<u8>::zeros(data.dim());
    let put = |p: usize, m: &Array2<bool>, class: AirwayClass, classes: &mut Array3<u8>| {
        for ((i, j), &v) in m.indexed_iter() {
            if v {
                classes[index3(ax, p, i, j)] = class as u8;
            }
        }
    };
    put(order[r0], &r_seed, AirwayClass::Right, &mut classes);
    put(order[r0], &l_seed, AirwayClass::Left, &mut classes);
    // 2. Anteriorly: each side on its own half of the mid-sagittal plane.
    // The septum divides the airway up to the nostrils, so air across the
    // plane (a septal perforation, the two nostrils joined by air left in
    // front of the face) is split by it and one side cannot take the other's
    // vestibule. A side may vanish for `GAP_PLANES`; a side lost for longer
    // (a nasal valve closed at the threshold) is looked for again near its
    // last pixels: the air on its half within `REACQUIRE_MM` (in-plane
    // bounding box) of them.
    let (si, sj) = (g2[in_plane[0]].0, g2[in_plane[1]].0);
    let (mut rp, mut lp) = (r_seed.clone(), l_seed.clone());
    let (mut r_gap, mut l_gap) = (0usize, 0usize);
    for r in (0..r0).rev() {
        let p = order[r];
        let (lab, sizes) = components(&air_of(p));
        let right_half = Array2::from_shape_fn(lab.dim(), |(i, j)| {
            axes.normal.dot(&(world(ax, p, i, j) - axes.point)) < 0.0
        });
        let side_new = |prev: &Array2<bool>, gap: usize, right: bool| {
            let ids = if gap > GAP_PLANES {
                near_box(&lab, sizes.len(), prev, [si, sj], REACQUIRE_MM)
            } else {
                overlapping(&lab, sizes.len(), prev)
            };
            let mut m = select(&lab, &ids);
            m.zip_mut_with(&right_half, |v, &h| *v &= h == right);
            m
        };
        let rn = side_new(&rp, r_gap, true);
        let ln = side_new(&lp, l_gap, false);
        for (new, prev, gap) in [(rn, &mut rp, &mut r_gap), (ln, &mut lp, &mut l_gap)] {
            if new.iter().any(|v| *v) {
                *prev = new;
                *gap = 0;
            } else {
                *gap += 1;
            }
        }
        if r_gap > GAP_PLANES && l_gap > GAP_PLANES {
            break;
        }
        if r_gap == 0 {
            put(p, &rp, AirwayClass::Right, &mut classes);
        }
        if l_gap == 0 {
            put(p, &lp, AirwayClass::Left, &mut classes);
        }
    }
    // 3. Posteriorly until the two sides meet. A side whose tracked pixels
    // vanish for a few planes (a passage thinner than the erosion) is
    // looked for again with its last pixels, for up to `GAP_PLANES`.
    let (mut rp, mut lp) = (r_seed, l_seed);
    let (mut r_gap, mut l_gap) = (0usize, 0usize);
    let mut merged = None;
    for (r, &p) in order.iter().enumerate().skip(r0 + 1) {
        let (lab, sizes) = components(&air_of(p));
        let hr = overlapping(&lab, sizes.len(), &rp);
        let hl = overlapping(&lab, sizes.len(), &lp);
        let both: Vec<bool> = hr.iter().zip(&hl).map(|(a, b)| *a && *b).collect();
        let (mut rn, mut ln) = (select(&lab, &hr), select(&lab, &hl));
        if both.iter().any(|b| *b) {
            let joint = select(&lab, &both);
            // Only a join near the floor counts: above, the two sides may
            // meet through the sphenoid sinus or ethmoid cells.
            let mut floor = f64::INFINITY;
            for ((i, j), v) in (&rp | &lp).indexed_iter() {
                if *v {
                    floor = floor.min(axes.sup.dot(&world(ax, p, i, j)));
                }
            }
            let mut low = joint.clone();
            for ((i, j), v) in low.indexed_iter_mut() {
                if *v && axes.sup.dot(&world(ax, p, i, j)) > floor + JOIN_BAND_MM {
                    *v = false;
                }
            }
            if joined_beyond_bridges(&low, &rp, &lp) {
                let ids: Vec<bool> = hr.iter().zip(&hl).map(|(a, b)| *a || *b).collect();
                merged = Some((r, select(&lab, &ids)));
                break;
            }
            // A bridge: the joint component is split by the mid-sagittal plane.
            for ((i, j), v) in joint.indexed_iter() {
                if *v {
                    let right = axes.normal.dot(&(world(ax, p, i, j) - axes.point)) < 0.0;
                    rn[[i, j]] = right;
                    ln[[i, j]] = !right;
                }
            }
        }
        for (new, prev, gap) in [(rn, &mut rp, &mut r_gap), (ln, &mut lp, &mut l_gap)] {
            if new.iter().any(|v| *v) {
                *prev = new;
                *gap = 0;
            } else {
                *gap += 1;
            }
        }
        if r_gap > GAP_PLANES || l_gap > GAP_PLANES {
            return Err(AlignError::Missing(
                "the choanae: a nasal cavity ends before the two sides meet",
            ));
        }
        if r_gap == 0 {
            put(p, &rp, AirwayClass::Right, &mut classes);
        }
        if l_gap == 0 {
            put(p, &lp, AirwayClass::Left, &mut classes);
        }
    }
    let (rm, np_plane) = merged.ok_or(AlignError::Missing(
        "the choanae: the two nasal cavities never meet behind the septum",
    ))?;
    // 4. Nasopharynx, and the choana plane: the first plane from the join on
    // where the septum divides less than half of the height
    // ([`septum_share`]), within `CHOANA_SEARCH_MM` of the join.
    let step_mm = g2[ax].0;
    let search = (CHOANA_SEARCH_MM / step_mm).floor() as usize;
    let share_of =
        |p: usize, m: &Array2<bool>| septum_share(m, |i, j| world(ax, p, i, j), [si, sj], axes);
    let sides = &rp | &lp;
    let mut npp = np_plane;
    put(order[rm], &npp, AirwayClass::Nasopharynx, &mut classes);
    let mut choana_at =
        (share_of(order[rm], &npp) < septum_share_below).then(|| (rm, sides.clone()));
    for (r, &p) in order.iter().enumerate().skip(rm + 1) {
        let (lab, sizes) = components(&air_of(p));
        let h = overlapping(&lab, sizes.len(), &npp);
        let next = select(&lab, &h);
        if !next.iter().any(|v| *v) {
            break;
        }
        put(p, &next, AirwayClass::Nasopharynx, &mut classes);
        if choana_at.is_none() && r - rm <= search && share_of(p, &next) < septum_share_below {
            choana_at = Some((r, npp.clone()));
        }
        npp = next;
    }
    let (rc, front_tracked) = choana_at.unwrap_or((rm, sides));
    // Choana: half a plane behind the plane before the choana plane, at the
    // centroid of that plane's (uneroded) air components holding what was
    // tracked there.
    let (p_front, p_back) = (order[rc - 1], order[rc]);
    let full = data.index_axis(Axis(ax), p_front).mapv(|v| v != 0);
    let (flab, fsizes) = components(&full);
    let ids = overlapping(&flab, fsizes.len(), &front_tracked);
    let mut pts = Vec::new();
    for ((i, j), &l) in flab.indexed_iter() {
        if l != 0 && ids[l as usize] {
            pts.push(0.5 * (world(ax, p_front, i, j) + world(ax, p_back, i, j)));
        }
    }
    // Up to the choanae's height above the floor (air above it: the
    // sphenoethmoidal recesses, not the choanae).
    let floor = pts
        .iter()
        .map(|q| axes.sup.dot(q))
        .fold(f64::INFINITY, f64::min);
    let (mut s, mut n) = (Vector3::zeros(), 0.0);
    for q in pts
        .iter()
        .filter(|q| axes.sup.dot(q) <= floor + CHOANA_HEIGHT_MM)
    {
        s += q;
        n += 1.0;
    }
    let choana = s / n;
    Ok(Tracked { classes, choana })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Geometry;
    use ndarray::s;

    /// Two cavities (x 10–14 right, 18–22 left; 1 mm voxels, y posterior)
    /// from y = 5 to the nasopharynx at y = 60–80. The left one is closed
    /// at y = 20–27 (8 planes, more than `GAP_PLANES`: a nasal valve shut
    /// at the threshold), and at y = 5–9 a band of air under both nostrils
    /// (air left in front of the face) joins the two vestibules.
    #[test]
    fn a_side_lost_at_the_valve_is_found_again_and_keeps_its_half() {
        let mut air = Array3::from_elem((32, 90, 40), false);
        air.slice_mut(s![10..15, 5..61, 10..31]).fill(true);
        air.slice_mut(s![18..23, 5..61, 10..31]).fill(true);
        air.slice_mut(s![18..23, 20..28, 10..31]).fill(false);
        air.slice_mut(s![10..23, 5..10, 6..10]).fill(true);
        air.slice_mut(s![10..23, 60..81, 10..31]).fill(true);
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let mask = AirwayMask::unsided(&air, g);
        let axes = PlaneAxes::new(Vector3::new(16.0, 40.0, 20.0), Vector3::x());
        let t = track(&mask, &axes).unwrap();
        let c = |i, j, k| t.classes[[i, j, k]];
        let (r, l) = (AirwayClass::Right as u8, AirwayClass::Left as u8);
        // Behind the valve, in front of it, and in the joining band.
        assert_eq!((c(12, 40, 20), c(20, 40, 20)), (r, l));
        assert_eq!(
            (c(12, 12, 20), c(20, 12, 20)),
            (r, l),
            "left vestibule found again"
        );
        assert_eq!(
            (c(12, 7, 8), c(20, 7, 8)),
            (r, l),
            "band split by the plane"
        );
        assert!((t.choana.y - 60.0).abs() < 1.0, "{:?}", t.choana);
    }

    /// Two cavities (x 10–14 and 18–22, z 10–30; 1 mm voxels) whose septum
    /// (x 15–17) slants like the vomer's free edge: at y = 60 + k it still
    /// divides the rows z ≥ 10 + 2k. The tracker joins the sides at y = 62
    /// (4 open rows, more than a bridge); the septum's share of the 21 rows
    /// first drops below half at y = 66 (9 of 21). The choana is there, not
    /// at the join.
    #[test]
    fn the_choana_is_where_the_septum_divides_less_than_half_the_height() {
        let mut air = Array3::from_elem((32, 100, 40), false);
        air.slice_mut(s![10..23, 5..90, 10..31]).fill(true);
        for y in 5..90usize {
            let top_open = if y < 60 { 10 } else { 10 + 2 * (y - 60) };
            for z in top_open.min(31)..31 {
                air.slice_mut(s![15..18, y, z]).fill(false);
            }
        }
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let mask = AirwayMask::unsided(&air, g);
        let axes = PlaneAxes::new(Vector3::new(16.0, 40.0, 20.0), Vector3::x());
        let t = track(&mask, &axes).unwrap();
        // Half a plane in front of y = 66.
        assert!((t.choana.y - 65.5).abs() < 1e-9, "{:?}", t.choana);
        // The nasopharynx still starts at the join.
        assert_eq!(t.classes[[12, 62, 12]], AirwayClass::Nasopharynx as u8);
        assert_eq!(t.classes[[12, 61, 12]], AirwayClass::Right as u8);
    }
}
