//! The AMS surrogate of a label mask, and the in-plane axes of the
//! mid-sagittal plane shared by the landmark finders.
//!
//! **AMS** (surrogate; the paper places it by hand on the bone): on the
//! mid-sagittal plane, at the anterior end of the nasal floor, where the
//! floor steps down into the vestibule. Per side, in the plane's in-plane
//! coordinates (anteriority `a`, height `h`): the floor profile is the mean
//! height of the lowest voxels per 1 mm bin of `a`; its ridge is the highest
//! point in the front half (behind the nostril edge); the vestibule is the
//! part in front of the ridge more than 2 mm below it, its length counted
//! softly; AMS lies that far behind the side's front, at the ridge's height.
//! Both sides are averaged and put on the plane (`side_floor_end`).
//!
//! **Head frame** ([`floor_end_head_frame`], used by the label path): "up"
//! and "anterior" measured along scanner +z and its in-plane normal make the
//! point depend on the head's pitch (on the demo cohort the AMS y error
//! followed the pitch, correlation −0.98, and was the shape analysis's PC1).
//! So the rule is rerun with "anterior" along the choana → AMS line until
//! AMS settles.
//!
//! **Measured.** Posed phantom (`tests/align_phantom.rs`, 12 subjects, seed
//! 7, rotations up to 15°, 0.6 × 0.6 × 1.5 mm voxels): AMS within 1.43 mm of
//! the truth (102 subjects over 4 seeds: 1.60 mm), about 1 mm in front of the
//! step's top (the 2 mm level on its 65° slope). The 27 real label cases
//! (`tests/align_landmarks.rs`): resampled to 0.8 mm isotropic AMS moves by
//! at most 1.0 mm. In the head frame the real label floors rise from the
//! choana to a ridge and drop 5–9 mm into a trough under the vestibule
//! (`examples/floor_profile.rs`); on 5 of the 9 cases with a CT the bone AMS
//! of the CT lies within 3 mm (along `a`) of this point (6 within 4 mm, the
//! others 6–10 mm), mostly 4–7 mm below it (the earlier rule, the front end
//! of the trough, [`trough_front`], lay 6–18 mm in front of the bone).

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
    floor_end_head_frame_with(mask, axes, choana, &StepRule::LABELS)
}

/// [`floor_end_head_frame`] with the ridge looked for as `rule` says.
pub fn floor_end_head_frame_with(
    mask: &AirwayMask,
    axes: &PlaneAxes,
    choana: &Vector3<f64>,
    rule: &StepRule,
) -> Option<Vector3<f64>> {
    let sides = SideVoxels::of(mask);
    let mut ams = sides.floor_end(axes, rule)?;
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
        let next = sides.floor_end(&head, rule)?;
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
    floor_end_with(mask, axes, &StepRule::LABELS)
}

/// [`floor_end`] with the ridge looked for as `rule` says.
pub fn floor_end_with(
    mask: &AirwayMask,
    axes: &PlaneAxes,
    rule: &StepRule,
) -> Option<Vector3<f64>> {
    SideVoxels::of(mask).floor_end(axes, rule)
}

/// The anterior end of the trough's floor under the vestibule, LPS mm
/// (`None` when a side is empty): per side, the most anterior 1 mm bin of
/// anteriority (from the 2nd-percentile front) whose lowest voxel lies
/// within 1.5 mm of the 5th-percentile height of the anterior third's
/// voxels, at that height; the sides averaged. This was the AMS surrogate
/// until the step rule ([`floor_end`]); it stays as the anchor of the CT's
/// bone search ([`super::ct`]), whose window was measured around it (the
/// bone AMS lies 6–18 mm behind it on the 9 NasalSeg CTs).
pub fn trough_front(mask: &AirwayMask, axes: &PlaneAxes) -> Option<Vector3<f64>> {
    SideVoxels::of(mask).on_plane(axes, |side| {
        let third = side.front - (side.front - side.back) / 3.0;
        let mut z: Vec<f64> = side
            .ha
            .iter()
            .filter(|h| h.1 >= third)
            .map(|h| h.0)
            .collect();
        z.sort_unstable_by(f64::total_cmp);
        let floor = z[(z.len() as f64 * 0.05) as usize];
        let b = side
            .bins()
            .iter()
            .position(|v| v.iter().fold(f64::INFINITY, |m, &h| m.min(h)) <= floor + 1.5)
            .unwrap_or(0);
        Some((side.front - b as f64 - 0.5, floor))
    })
}

/// The LPS positions (mm) of the right and left cavity voxels of a mask, in
/// array order, and the volume of one voxel: gathered once for the repeated
/// [`floor_end`] of the head frame (on a 1-mm normalised stack of 10 M
/// voxels the scan was most of its cost).
struct SideVoxels {
    sides: [Vec<Vector3<f64>>; 2],
    voxel_mm3: f64,
}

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
        Self {
            sides,
            voxel_mm3: g.directions.determinant().abs(),
        }
    }

    /// [`floor_end`] from the gathered voxels.
    fn floor_end(&self, axes: &PlaneAxes, rule: &StepRule) -> Option<Vector3<f64>> {
        let floor_voxels = ((FLOOR_LAYER_MM3 / self.voxel_mm3).round() as usize).max(1);
        self.on_plane(axes, |side| side_floor_end(side, floor_voxels, rule))
    }

    /// A per-side point (anteriority, height) in the plane's axes, averaged
    /// over the two sides and put on the plane; `None` when a side has
    /// fewer than 50 voxels or `rule` finds nothing.
    fn on_plane(
        &self,
        axes: &PlaneAxes,
        rule: impl Fn(&SideProfile) -> Option<(f64, f64)>,
    ) -> Option<Vector3<f64>> {
        let mut sum = (0.0, 0.0);
        for side in &self.sides {
            let (a, h) = rule(&SideProfile::of(side, axes)?)?;
            sum = (sum.0 + a, sum.1 + h);
        }
        Some(axes.at(0.5 * sum.0, 0.5 * sum.1, 0.0))
    }
}

/// One side's voxels in the plane's axes: (height, anteriority) each, and
/// the side's front and back (2nd and 98th percentiles of anteriority).
struct SideProfile {
    ha: Vec<(f64, f64)>,
    front: f64,
    back: f64,
}

impl SideProfile {
    fn of(side: &[Vector3<f64>], axes: &PlaneAxes) -> Option<Self> {
        if side.len() < 50 {
            return None;
        }
        let ha: Vec<(f64, f64)> = side
            .iter()
            .map(|p| (axes.sup.dot(p), axes.ant.dot(p)))
            .collect();
        let mut a: Vec<f64> = ha.iter().map(|h| h.1).collect();
        a.sort_unstable_by(|x, y| y.total_cmp(x)); // most anterior first
        let front = a[(a.len() as f64 * 0.02) as usize];
        let back = a[(a.len() as f64 * 0.98) as usize];
        Some(Self { ha, front, back })
    }

    /// The heights of the voxels between front and back per 1 mm bin of
    /// anteriority, bin 0 at the front.
    fn bins(&self) -> Vec<Vec<f64>> {
        let nbins = (self.front - self.back).max(1.0).ceil() as usize + 1;
        let mut per_bin = vec![Vec::new(); nbins];
        for &(h, x) in &self.ha {
            if x <= self.front && x >= self.back {
                let b = ((self.front - x).floor() as usize).min(nbins - 1);
                per_bin[b].push(h);
            }
        }
        per_bin
    }
}

/// The volume (mm³) of the lowest voxels of a 1 mm bin whose mean height is
/// the bin's floor height: on a 0.6 × 0.6 × 1.5 mm grid 30 voxels. One
/// voxel's height is quantised by the 1.5 mm slices and moved by 0.75 mm by
/// resampling; the mean over a floor layer is not (on the 27 real cases, 0.8
/// mm isotropic resampling moved AMS by up to 1.0 mm with it, 1.7 mm without).
const FLOOR_LAYER_MM3: f64 = 16.0;
/// Where the step rule looks for the ridge (the top of the nasal floor before
/// the step down into the vestibule): the part of a side's front-to-back
/// extent, as fractions from its front.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRule {
    /// [from, to] fractions of the extent from the front.
    pub ridge_window: [f64; 2],
}

impl StepRule {
    /// Label masks: behind the nostril edge, in front of the middle of the
    /// cavity (10–45 %).
    pub const LABELS: Self = Self {
        ridge_window: [0.1, 0.45],
    };
    /// CT air masks (`ams = "floor"`, [`super::ct`]): 10–25 %. Where the
    /// inferior meatus is shut by mucosa the CT's air floor rises 8–25 mm
    /// above the palate bone while the labels follow the mucosa 1–5 mm above
    /// it (NasalSeg P001, P044, P059, P092, `examples/ct_floor_debug.rs`);
    /// those stretches begin 4–17 mm behind the label AMS, within 45 % of
    /// the extent, and the highest of them became the ridge (CT AMS 6–23 mm
    /// from the label AMS on 5 of the 9 CT cases). With 25 % (and the
    /// ethmoid cells dropped, [`crate::prep::islands`]) it is 0.9–6.3 mm
    /// from it, within 3 mm on 6 (`examples/ct_vs_labels.rs`, head frame as
    /// for the labels). On the 27 label cases a 25 % window would move the
    /// label AMS by up to 6.3 mm (P074; 35 %: ≤ 0.53 mm), so the labels
    /// keep 45 %.
    pub const CT: Self = Self {
        ridge_window: [0.1, 0.25],
    };
}
/// How far below the ridge (mm) the floor counts as the vestibule (the real
/// steps drop 5–9 mm, the phantom's 6 mm).
const VESTIBULE_DROP_MM: f64 = 2.0;
/// Width (mm) of the soft count of the bins below ridge − drop.
const SOFT_MM: f64 = 2.0;

/// One side's anterior end of the nasal floor, as (anteriority, height) in
/// the plane's axes.
/// * The floor profile: per 1 mm bin of anteriority (from the side's
///   2nd-percentile front), the mean height of its lowest voxels
///   ([`FLOOR_LAYER_MM3`]).
/// * The ridge: the highest point in the rule's `ridge_window` ([`StepRule`]) of the profile
///   smoothed by a 3-bin running mean; AMS gets its height.
/// * The vestibule's length: how many bins in front of the ridge lie more
///   than [`VESTIBULE_DROP_MM`] below it, each counted softly (fully at
///   1 mm further down, not at all at 1 mm less), so the point moves
///   continuously with the profile rather than jumping between noisy
///   crossings. AMS lies that far behind the front; without a step it is at
///   the front.
fn side_floor_end(side: &SideProfile, floor_voxels: usize, rule: &StepRule) -> Option<(f64, f64)> {
    let len = (side.front - side.back).max(1.0);
    let per_bin = side.bins();
    let nbins = per_bin.len();
    let low: Vec<f64> = per_bin
        .into_iter()
        .map(|mut v| {
            if v.is_empty() {
                return f64::NAN;
            }
            let k = floor_voxels.min(v.len());
            v.select_nth_unstable_by(k - 1, f64::total_cmp);
            v[..k].iter().sum::<f64>() / k as f64
        })
        .collect();
    let smooth: Vec<f64> = (0..nbins)
        .map(|b| {
            let near: Vec<f64> = (b.saturating_sub(1)..(b + 2).min(nbins))
                .map(|c| low[c])
                .filter(|h| h.is_finite())
                .collect();
            near.iter().sum::<f64>() / near.len() as f64
        })
        .collect();
    let (w0, w1) = (
        (rule.ridge_window[0] * len) as usize,
        ((rule.ridge_window[1] * len) as usize).min(nbins - 1),
    );
    let (ridge_bin, ridge) = (w0..=w1)
        .filter(|&b| smooth[b].is_finite())
        .map(|b| (b, smooth[b]))
        .fold(None, |best: Option<(usize, f64)>, (b, h)| match best {
            Some((_, bh)) if bh >= h => best,
            _ => Some((b, h)),
        })?;
    let level = ridge - VESTIBULE_DROP_MM;
    let depth: f64 = low[..ridge_bin]
        .iter()
        .filter(|h| h.is_finite())
        .map(|h| ((level - h) / SOFT_MM + 0.5).clamp(0.0, 1.0))
        .sum();
    Some((side.front - depth, ridge))
}
