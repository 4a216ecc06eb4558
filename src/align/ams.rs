//! The AMS surrogate of a label mask, and the in-plane axes of the
//! mid-sagittal plane shared by the landmark finders.
//!
//! **AMS** (surrogate; the paper places it by hand on the bone): on the
//! mid-sagittal plane, at the anterior end of the nasal floor. Per side, in
//! the plane's in-plane coordinates (anteriority `a`, height `h` along LPS +z
//! projected on the plane): the floor height is the 5th percentile of the
//! heights of the side's voxels in the anterior third of the cavity; the
//! anterior end is the most anterior 1 mm bin of `a` (from the 2nd-percentile
//! front of the side) whose lowest voxel lies within 1.5 mm of that floor
//! height — in front of it the vestibule floor rises. Both are averaged over
//! the two sides and put on the plane.
//!
//! **Head frame** ([`floor_end_head_frame`], used by the label path): "flat"
//! and "anterior" measured along scanner +z and its in-plane normal make the
//! point depend on the head's pitch (on the demo cohort the AMS y error
//! followed the pitch, correlation −0.98, and was the shape analysis's PC1).
//! So the rule is rerun with "anterior" along the choana → AMS line until
//! AMS settles. On the posed phantom (`tests/align_phantom.rs`, 12 subjects,
//! seed 7) AMS is then within 0.8–3.1 mm of the truth (11 of 12 within
//! 2 mm; the scanner frame reached 5.6 mm): the 1.5 mm height tolerance,
//! needed because NasalSeg slices are 1.5 mm thick, still lets the point
//! slide up the phantom's 20° vestibule floor.
//!
//! The real labels do not look like the phantom here (`examples/floor_profile.rs`,
//! 8 cases): the front 8–16 mm of the label floor is a trough 2–6 mm *below*
//! the nasal floor, which then steps up 5–10 mm over a few mm; this rule
//! puts AMS in that trough (4–7 mm behind the label front), 6–18 mm in
//! front of the bone AMS of the CT of the same case (`tests/align_ct.rs`).

use crate::prep::{AirwayClass, AirwayMask};
use nalgebra::Vector3;

/// Orthonormal in-plane axes of the mid-sagittal plane.
#[derive(Debug, Clone, Copy)]
pub struct PlaneAxes {
    /// A point on the plane (LPS mm).
    pub point: Vector3<f64>,
    /// Unit normal (patient left).
    pub normal: Vector3<f64>,
    /// Superior in-plane axis.
    pub sup: Vector3<f64>,
    /// Anterior in-plane axis.
    pub ant: Vector3<f64>,
}

impl PlaneAxes {
    /// In-plane axes from a point and normal: superior = LPS +z projected,
    /// anterior = normal × superior, pointing to −y.
    pub fn new(point: Vector3<f64>, normal: Vector3<f64>) -> Self {
        let proj = |v: Vector3<f64>| (v - normal * normal.dot(&v)).normalize();
        let sup = proj(Vector3::z());
        let ant = normal.cross(&sup).normalize();
        let ant = if ant.y > 0.0 { -ant } else { ant };
        Self {
            point,
            normal,
            sup,
            ant,
        }
    }
    /// The LPS point with in-plane coordinates (a, h) and lateral offset u.
    pub fn at(&self, a: f64, h: f64, u: f64) -> Vector3<f64> {
        self.normal * (self.normal.dot(&self.point) + u) + self.sup * h + self.ant * a
    }
}

/// Trilinear interpolation of the indicator `data == class` at LPS point `p`
/// (0 outside the array).
pub fn indicator_at(mask: &AirwayMask, class: u8, p: &Vector3<f64>) -> f64 {
    let g = &mask.classes.geometry;
    let d = &mask.classes.data;
    let f = g.world_to_index(&crate::frame::LpsPoint::from_vector(*p));
    let (n0, n1, n2) = d.dim();
    let n = [n0 as isize, n1 as isize, n2 as isize];
    let b = [f.x.floor(), f.y.floor(), f.z.floor()];
    let t = [f.x - b[0], f.y - b[1], f.z - b[2]];
    let bi = [b[0] as isize, b[1] as isize, b[2] as isize];
    let mut s = 0.0;
    for c in 0..8usize {
        let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
        let idx = [
            bi[0] + o[0] as isize,
            bi[1] + o[1] as isize,
            bi[2] + o[2] as isize,
        ];
        if (0..3).any(|k| idx[k] < 0 || idx[k] >= n[k]) {
            continue;
        }
        if d[[idx[0] as usize, idx[1] as usize, idx[2] as usize]] != class {
            continue;
        }
        let mut w = 1.0;
        for k in 0..3 {
            w *= if o[k] == 1 { t[k] } else { 1.0 - t[k] };
        }
        s += w;
    }
    s
}

/// Iterations of [`floor_end_head_frame`] at most, and the move (mm) below
/// which it stops.
const HEAD_FRAME_ITERATIONS: usize = 4;
const HEAD_FRAME_TOLERANCE_MM: f64 = 0.05;

/// The AMS surrogate measured in the head's own frame: [`floor_end`] with
/// "anterior" along the current choana → AMS direction (on the plane) and
/// "height" across it, iterated from the scanner-z frame of `axes` until
/// AMS moves less than 0.05 mm (at most 4 times). In the scanner frame the
/// "flat floor" depends on the head's pitch: on the demo cohort (posed
/// phantoms, pitch up to 15°) the AMS y error then followed the pitch
/// (correlation −0.98, −7.6…+5.3 mm) and was the first principal component
/// of the shape analysis.
pub fn floor_end_head_frame(
    mask: &AirwayMask,
    axes: &PlaneAxes,
    choana: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let sides = SideVoxels::of(mask);
    let mut ams = sides.floor_end(axes)?;
    for _ in 0..HEAD_FRAME_ITERATIONS {
        let v = ams - choana;
        let ant = (v - axes.normal * axes.normal.dot(&v)).try_normalize(1e-9)?;
        let mut sup = axes.normal.cross(&ant).normalize();
        if sup.z < 0.0 {
            sup = -sup;
        }
        let head = PlaneAxes {
            point: axes.point,
            normal: axes.normal,
            sup,
            ant,
        };
        let next = sides.floor_end(&head)?;
        let moved = (next - ams).norm();
        ams = next;
        if moved < HEAD_FRAME_TOLERANCE_MM {
            break;
        }
    }
    Some(ams)
}

/// The AMS surrogate (see the module docs), LPS mm; `None` when a side is empty.
pub fn floor_end(mask: &AirwayMask, axes: &PlaneAxes) -> Option<Vector3<f64>> {
    SideVoxels::of(mask).floor_end(axes)
}

/// The LPS positions (mm) of the right and left cavity voxels of a mask, in
/// array order: gathered once for the repeated [`floor_end`] of the head
/// frame (on a 1-mm normalised stack of 10 M voxels the scan was most of
/// its cost).
struct SideVoxels([Vec<Vector3<f64>>; 2]);

impl SideVoxels {
    fn of(mask: &AirwayMask) -> Self {
        let g = mask.classes.geometry;
        let mut sides = [Vec::new(), Vec::new()];
        for (idx, &v) in mask.classes.data.indexed_iter() {
            let s = match v {
                x if x == AirwayClass::Right as u8 => 0,
                x if x == AirwayClass::Left as u8 => 1,
                _ => continue,
            };
            sides[s].push(
                g.index_to_world(Vector3::new(idx.0 as f64, idx.1 as f64, idx.2 as f64))
                    .mm,
            );
        }
        Self(sides)
    }

    /// [`floor_end`] from the gathered voxels.
    fn floor_end(&self, axes: &PlaneAxes) -> Option<Vector3<f64>> {
        let (sup, ant) = (axes.sup, axes.ant);
        let mut fronts = Vec::new();
        let mut heights = Vec::new();
        for side in &self.0 {
            let hs: Vec<(f64, f64)> = side.iter().map(|p| (sup.dot(p), ant.dot(p))).collect(); // (height, anteriority)
            if hs.len() < 50 {
                return None;
            }
            let mut a: Vec<f64> = hs.iter().map(|h| h.1).collect();
            a.sort_unstable_by(|x, y| y.total_cmp(x)); // most anterior first
            let front = a[(a.len() as f64 * 0.02) as usize];
            let back = a[(a.len() as f64 * 0.98) as usize];
            let third = front - (front - back) / 3.0;
            let mut z: Vec<f64> = hs.iter().filter(|h| h.1 >= third).map(|h| h.0).collect();
            z.sort_unstable_by(f64::total_cmp);
            let floor = z[(z.len() as f64 * 0.05) as usize];
            // The anterior end of the floor: the most anterior 1 mm bin whose lowest
            // voxel is within 1.5 mm of the floor height (the vestibule rises in front).
            let nbins = ((front - back).max(1.0)).ceil() as usize + 1;
            let mut low = vec![f64::INFINITY; nbins];
            for h in &hs {
                if h.1 <= front && h.1 >= back {
                    let b = ((front - h.1).floor() as usize).min(nbins - 1);
                    low[b] = low[b].min(h.0);
                }
            }
            let b = low.iter().position(|&l| l <= floor + 1.5).unwrap_or(0);
            fronts.push(front - b as f64 - 0.5);
            heights.push(floor);
        }
        let front = 0.5 * (fronts[0] + fronts[1]);
        let height = 0.5 * (heights[0] + heights[1]);
        Some(axes.at(front, height, 0.0))
    }
}
