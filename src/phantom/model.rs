//! The parametric airway: analytic coronal cross-sections in the aligned frame.
//!
//! Frame (ARCHITECTURE.md): origin at AMS, +y from AMS to the choana, +z
//! superior, +x patient left, true size (mm). The model is built directly in
//! this frame, so the stages' aligned coronal planes are the model's own
//! sections: AMS is (0, 0, 0) on the septum plane x = 0, the choana is
//! (0, L, 0) with L the AMS–choana distance.
//!
//! ## One cross-section (plane of constant y)
//! Each side is a union of *tubes*: polylines with a radius per vertex (a
//! thick curve; its centreline is the section's analytic skeleton). Heights
//! `h` are measured from the nasal floor `z_f(y)`; `u` is the distance from
//! the midline towards the side's lateral wall; `x = σ u` with σ = −1 right,
//! +1 left. Lengths below are for L = 60 mm; along y they scale with
//! L / 60, within a cross-section with √(L / 60) (so cavity volume grows as
//! L^1.5, keeping the cohort in the real 15–30 mL); radii (passage
//! thicknesses) do not scale.
//!
//! * **septal strip** (common meatus): along the septum from the floor to the
//!   roof `H(t)` (t = y / L), medial edge at the septum (half thickness 1.2),
//!   radius 1.9 below the middle-meatus root `h_m` = 21 and 1.0 above; split at
//!   `h_m` into a lower tube (role inferior) and an upper tube (superior);
//! * **floor** (inferior meatus, bottom): from the septal strip to the
//!   lateral wall at `W_f` ≈ 14 along the floor;
//! * **inferior-meatus arm**: up the lateral wall to h ≈ 13, hooking medially
//!   over the inferior concha (t ∈ [0.18, 0.96]);
//! * **middle meatus**: leaves the septal strip at `h_m` (the paper's main
//!   branch point), runs laterally under the middle concha to `W_m` = 12 and
//!   up its lateral side (t ∈ [0.26, 0.92]);
//! * **superior meatus** (t ∈ [0.45, 0.9]) and, with 4 conchae, **supreme
//!   meatus** (t ∈ [0.55, 0.88]): short branches of the upper septal strip;
//! * the **nasal valve**: all radii × `valve_factor` around t = 0.12;
//! * anterior (vestibule, t ∈ [−0.2, 0]): the floor steps down 6 mm at 65°
//!   anteriorly and is then level to the nostrils, so AMS is the anterior
//!   end of the nasal floor (the top of the step) on the septum plane;
//! * posterior (t ∈ [0.85, 1]): the conchae end, the tubes fatten into one
//!   blob per side; every asymmetric effect fades out before t = 0.95, so the
//!   section at the choana is mirror-symmetric (its centroid is on x = 0);
//! * **nasopharynx** (y ∈ [L, L + 32 s]): one horizontal capsule joining the
//!   sides, descending 20 s mm, ending in a flat crop plane (as NasalSeg).
//!
//! The floor descends posteriorly, `z_f(y) = −h̄ y / L`, where h̄ is the
//! centroid height of the choanal section, so the centroid of the
//! cavity/nasopharynx interface (the section at y = L) is exactly (0, L, 0).
//!
//! ## Per-subject variation
//! Size (L), septal deviation (the septal strips of both sides move by
//! `x_s(y, h)`, a plateau of height D over t ∈ [0.35, 0.6] and h ∈ [0.3, 0.7] H;
//! the lateral ends of the meatus stay at the lateral wall), congestion
//! (narrowed: one side's radii × factor over a y range; broken: the lower
//! septal strip is cut so the inferior meatus is a separate piece), nasal-cycle
//! asymmetry, 3 or 4 conchae, passage width scale, pose.

use super::{Dist, PhantomParams};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Right or left passage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Patient right (x < 0 in the aligned frame).
    Right,
    /// Patient left (x > 0).
    Left,
}

impl Side {
    /// Sign of x on this side.
    pub fn sigma(self) -> f64 {
        match self {
            Self::Right => -1.0,
            Self::Left => 1.0,
        }
    }
    /// 0 for right, 1 for left.
    pub fn index(self) -> usize {
        match self {
            Self::Right => 0,
            Self::Left => 1,
        }
    }
    /// Both sides, right first.
    pub const BOTH: [Side; 2] = [Side::Right, Side::Left];
}

/// The paper's passages (*Per-passage CSA calculation*).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Passage {
    /// Inferior meatus and the main passage below the branch point.
    Inferior,
    /// Middle meatus.
    Middle,
    /// Everything above the middle meatus, superior (and supreme) meatus included.
    Superior,
    /// No branch point in this section (valve, vestibule, choanal region) or nasopharynx.
    Common,
}

/// What a tube is, anatomically.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Septal strip from the floor to the break (or to the branch point).
    SeptalLowerA,
    /// Septal strip above a congestion break up to the branch point.
    SeptalLowerB,
    /// Septal strip above the branch point.
    SeptalUpper,
    /// Floor of the inferior meatus.
    Floor,
    /// Lateral arm of the inferior meatus.
    InferiorArm,
    /// Middle meatus.
    Middle,
    /// Superior meatus.
    Superior,
    /// Supreme meatus (4 conchae).
    Supreme,
}

impl Role {
    /// All roles in slot order.
    pub const ALL: [Role; 8] = [
        Role::SeptalLowerA,
        Role::SeptalLowerB,
        Role::SeptalUpper,
        Role::Floor,
        Role::InferiorArm,
        Role::Middle,
        Role::Superior,
        Role::Supreme,
    ];
    /// The passage of this tube in a section that has the main branch point:
    /// the three branches from it are the lower septal strip (it reaches the
    /// floor: most negative minimum in z → inferior), the middle meatus (the
    /// more lateral of the other two → middle) and the upper septal strip
    /// (superior); floor and arm hang off the inferior branch, the superior
    /// and supreme meatus off the superior one.
    pub fn passage(self) -> Passage {
        match self {
            Self::SeptalLowerA | Self::SeptalLowerB | Self::Floor | Self::InferiorArm => {
                Passage::Inferior
            }
            Self::Middle => Passage::Middle,
            Self::SeptalUpper | Self::Superior | Self::Supreme => Passage::Superior,
        }
    }
}

/// Tube slots per side.
pub const ROLES_PER_SIDE: usize = 8;
/// Slot of the nasopharynx tube.
pub const NP_SLOT: usize = 2 * ROLES_PER_SIDE;
/// Number of slots in a section.
pub const N_SLOTS: usize = NP_SLOT + 1;
/// Signed distance used for an absent tube (mm).
pub const FAR: f64 = 1.0e3;

/// A thick polyline in the (x, z) plane of a section.
#[derive(Debug, Clone, PartialEq)]
pub struct Tube {
    /// Centreline vertices (x, z), aligned frame, mm.
    pub pts: Vec<[f64; 2]>,
    /// Radius at each vertex (mm), linear along each segment.
    pub radii: Vec<f64>,
    /// Bounding box of the tube [xmin, xmax, zmin, zmax].
    pub bbox: [f64; 4],
}

impl Tube {
    fn new(pts: Vec<[f64; 2]>, radii: Vec<f64>) -> Self {
        debug_assert_eq!(pts.len(), radii.len());
        let mut bbox = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for (p, r) in pts.iter().zip(&radii) {
            bbox[0] = bbox[0].min(p[0] - r);
            bbox[1] = bbox[1].max(p[0] + r);
            bbox[2] = bbox[2].min(p[1] - r);
            bbox[3] = bbox[3].max(p[1] + r);
        }
        Self { pts, radii, bbox }
    }

    /// Signed distance (approximate for varying radius) of (x, z): negative inside.
    pub fn sdf(&self, x: f64, z: f64) -> f64 {
        if self.pts.len() == 1 {
            return (x - self.pts[0][0]).hypot(z - self.pts[0][1]) - self.radii[0];
        }
        let mut best = f64::INFINITY;
        for i in 0..self.pts.len() - 1 {
            let [ax, az] = self.pts[i];
            let [bx, bz] = self.pts[i + 1];
            let (dx, dz) = (bx - ax, bz - az);
            let len2 = dx * dx + dz * dz;
            let tau = if len2 > 0.0 {
                (((x - ax) * dx + (z - az) * dz) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (px, pz) = (ax + tau * dx, az + tau * dz);
            let r = self.radii[i] + tau * (self.radii[i + 1] - self.radii[i]);
            best = best.min((x - px).hypot(z - pz) - r);
        }
        best
    }

    /// Length of the centreline (mm).
    pub fn length(&self) -> f64 {
        self.pts
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum()
    }
}

/// One analytic coronal cross-section.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// Position along the aligned y axis (mm, true size).
    pub y: f64,
    /// Tubes by slot: right roles 0..8, left roles 8..16, nasopharynx 16.
    pub tubes: Vec<Option<Tube>>,
    /// Per side (right, left): whether the section has the main branch point
    /// (middle meatus long enough to be a branch), i.e. whether its pixels get
    /// inferior/middle/superior labels rather than `common`.
    pub branch: [bool; 2],
    /// Per side: the main branch point (x, z), when `branch`.
    pub branch_point: [Option<[f64; 2]>; 2],
    /// Union bounding box [xmin, xmax, zmin, zmax].
    pub bbox: [f64; 4],
}

impl Section {
    fn new(y: f64, tubes: Vec<Option<Tube>>, branch: [bool; 2], bp: [Option<[f64; 2]>; 2]) -> Self {
        let mut bbox = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for t in tubes.iter().flatten() {
            bbox[0] = bbox[0].min(t.bbox[0]);
            bbox[1] = bbox[1].max(t.bbox[1]);
            bbox[2] = bbox[2].min(t.bbox[2]);
            bbox[3] = bbox[3].max(t.bbox[3]);
        }
        Self {
            y,
            tubes,
            branch,
            branch_point: bp,
            bbox,
        }
    }

    /// Signed distance of slot `slot` at (x, z); [`FAR`] when absent or far.
    #[inline]
    pub fn slot_sdf(&self, slot: usize, x: f64, z: f64) -> f64 {
        match &self.tubes[slot] {
            Some(t) => {
                let m = 3.0;
                if x < t.bbox[0] - m || x > t.bbox[1] + m || z < t.bbox[2] - m || z > t.bbox[3] + m
                {
                    FAR
                } else {
                    t.sdf(x, z)
                }
            }
            None => FAR,
        }
    }

    /// Whether (x, z) is inside the union.
    pub fn contains(&self, x: f64, z: f64) -> bool {
        (0..N_SLOTS).any(|s| self.slot_sdf(s, x, z) < 0.0)
    }

    /// Centroid (x, z) and area (mm²) of the cavity tubes (slots of both
    /// sides, not the nasopharynx), by sampling a grid of `step` mm that is
    /// symmetric about x = 0.
    pub fn cavity_centroid(&self, step: f64) -> ([f64; 2], f64) {
        let b = self.bbox;
        let xmax = b[0].abs().max(b[1].abs());
        let nx = (xmax / step).ceil() as i64;
        let (z0, z1) = (b[2], b[3]);
        let nz = ((z1 - z0) / step).ceil() as i64;
        let (mut sx, mut sz, mut n) = (0.0, 0.0, 0u64);
        for iz in 0..=nz {
            let z = z0 + (iz as f64 + 0.5) * step;
            for ix in -nx..nx {
                let x = (ix as f64 + 0.5) * step;
                if (0..NP_SLOT).any(|s| self.slot_sdf(s, x, z) < 0.0) {
                    sx += x;
                    sz += z;
                    n += 1;
                }
            }
        }
        let n_f = n.max(1) as f64;
        ([sx / n_f, sz / n_f], n as f64 * step * step)
    }
}

/// Slot index of a side's role.
pub fn slot(side: Side, role: Role) -> usize {
    side.index() * ROLES_PER_SIDE + Role::ALL.iter().position(|r| *r == role).expect("role")
}

/// Side and role of a cavity slot (`None` for the nasopharynx slot).
pub fn slot_role(slot: usize) -> Option<(Side, Role)> {
    if slot >= NP_SLOT {
        return None;
    }
    let side = if slot < ROLES_PER_SIDE {
        Side::Right
    } else {
        Side::Left
    };
    Some((side, Role::ALL[slot % ROLES_PER_SIDE]))
}

/// A congested passage.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Congestion {
    /// No congestion.
    None,
    /// One side's radii × `factor` for aligned y in [y0, y1] (mm, true size).
    Narrowed {
        /// Congested side.
        side: Side,
        /// Start (mm, aligned y).
        y0_mm: f64,
        /// End (mm).
        y1_mm: f64,
        /// Radius factor.
        factor: f64,
    },
    /// The lower septal strip of one side is cut for y in [y0, y1]: the
    /// inferior meatus is a separate piece in those sections.
    Broken {
        /// Congested side.
        side: Side,
        /// Start (mm, aligned y).
        y0_mm: f64,
        /// End (mm).
        y1_mm: f64,
    },
}

/// The scan pose: LPS = R · aligned + T.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation aligned → LPS.
    pub rotation: Matrix3<f64>,
    /// LPS position of AMS (mm).
    pub translation: Vector3<f64>,
    /// Rotation angle (degrees).
    pub angle_deg: f64,
    /// Rotation axis (unit, LPS).
    pub axis: Vector3<f64>,
}

impl Pose {
    /// No rotation, AMS at the LPS origin.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
            angle_deg: 0.0,
            axis: Vector3::z(),
        }
    }
    /// Aligned → LPS.
    pub fn to_lps(&self, a: Vector3<f64>) -> Vector3<f64> {
        self.rotation * a + self.translation
    }
    /// LPS → aligned.
    pub fn to_aligned(&self, p: Vector3<f64>) -> Vector3<f64> {
        self.rotation.transpose() * (p - self.translation)
    }
}

/// The drawn parameters of one subject.
#[derive(Debug, Clone, PartialEq)]
pub struct SubjectParams {
    /// AMS–choana distance L (mm).
    pub ams_choana_mm: f64,
    /// Peak septal displacement D (mm, + = towards patient left).
    pub septal_deviation_mm: f64,
    /// Nasal-cycle asymmetry a.
    pub nasal_cycle_asymmetry: f64,
    /// The side made thinner by the nasal cycle.
    pub thinner_side: Side,
    /// Scale of every passage radius.
    pub passage_width_scale: f64,
    /// 3 or 4 conchae.
    pub conchae: u8,
    /// Congestion.
    pub congestion: Congestion,
    /// Valve radius factor.
    pub valve_factor: f64,
    /// Scan pose.
    pub pose: Pose,
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller; 1 − u keeps the logarithm finite.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn draw_dist(d: &Dist, rng: &mut ChaCha8Rng) -> f64 {
    if d.sd == 0.0 {
        return d.mean;
    }
    for _ in 0..1000 {
        let v = d.mean + d.sd * normal(rng);
        if (d.min..=d.max).contains(&v) {
            return v;
        }
    }
    d.mean.clamp(d.min, d.max)
}

impl SubjectParams {
    /// Draws one subject. The order of draws is fixed, so a seed gives the
    /// same subject on any machine and thread count.
    pub fn draw(p: &PhantomParams, rng: &mut ChaCha8Rng) -> Self {
        let ams_choana_mm = draw_dist(&p.ams_choana_mm, rng);
        let septal_deviation_mm = draw_dist(&p.septal_deviation_mm, rng);
        let nasal_cycle_asymmetry = draw_dist(&p.nasal_cycle_asymmetry, rng);
        let thinner_side = if rng.random::<bool>() {
            Side::Left
        } else {
            Side::Right
        };
        let passage_width_scale = draw_dist(&p.passage_width_scale, rng);
        let conchae = if rng.random::<f64>() < p.p_four_conchae {
            4
        } else {
            3
        };
        let congested = rng.random::<f64>() < p.p_congestion;
        let broken = rng.random::<f64>() < p.p_broken_given_congestion;
        let side = if rng.random::<bool>() {
            Side::Left
        } else {
            Side::Right
        };
        let t0: f64 = rng.random_range(0.38..0.5);
        let len: f64 = rng.random_range(0.15..0.22);
        let l = ams_choana_mm;
        let congestion = match (congested, broken) {
            (false, _) => Congestion::None,
            (true, true) => Congestion::Broken {
                side,
                y0_mm: t0 * l,
                y1_mm: (t0 + len) * l,
            },
            (true, false) => Congestion::Narrowed {
                side,
                y0_mm: t0 * l,
                y1_mm: (t0 + len) * l,
                factor: p.congestion_factor,
            },
        };
        // Pose: uniform axis on the sphere, angle uniform in [0, max].
        let zc: f64 = rng.random_range(-1.0..1.0);
        let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let rxy = (1.0 - zc * zc).sqrt();
        let axis = Vector3::new(rxy * phi.cos(), rxy * phi.sin(), zc);
        let angle_deg = rng.random::<f64>() * p.max_rotation_deg;
        let mut t = Vector3::zeros();
        for k in 0..3 {
            t[k] = (2.0 * rng.random::<f64>() - 1.0) * p.max_translation_mm;
        }
        let rotation =
            *Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle_deg.to_radians())
                .matrix();
        Self {
            ams_choana_mm,
            septal_deviation_mm,
            nasal_cycle_asymmetry,
            thinner_side,
            passage_width_scale,
            conchae,
            congestion,
            valve_factor: p.valve_factor,
            pose: Pose {
                rotation,
                translation: t,
                angle_deg,
                axis,
            },
        }
    }
}

/// Piecewise-linear profile through knots (t, value), constant outside.
fn pl(t: f64, knots: &[(f64, f64)]) -> f64 {
    if t <= knots[0].0 {
        return knots[0].1;
    }
    for w in knots.windows(2) {
        let ((t0, v0), (t1, v1)) = (w[0], w[1]);
        if t <= t1 {
            return v0 + (v1 - v0) * (t - t0) / (t1 - t0);
        }
    }
    knots[knots.len() - 1].1
}

/// 0 below `a`, 1 above `b`, smooth (cubic) between.
fn smoothstep(t: f64, a: f64, b: f64) -> f64 {
    let x = ((t - a) / (b - a)).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Smallest radius of any tube (mm): passages at least 1.5 mm across.
pub const MIN_RADIUS_MM: f64 = 0.75;
/// Septum half thickness at L = 60 mm.
const SEPTUM_HALF_MM: f64 = 1.2;
/// Height of the middle-meatus root (the main branch point) above the floor.
const H_MIDDLE_MM: f64 = 21.0;
/// Length of the nasopharynx at L = 60 mm.
pub const NASOPHARYNX_MM: f64 = 32.0;
/// Length of the vestibule in front of AMS at L = 60 mm.
pub const VESTIBULE_MM: f64 = 12.0;
/// The step down from the nasal floor into the vestibule: its slope
/// (descending anteriorly, degrees) and its drop at L = 60 mm; in front of it
/// the vestibule floor is level to the nostrils. The real label floors look
/// like this in the head frame (`examples/floor_profile.rs`: a trough under
/// the vestibule 5–9 mm below the nasal floor, reached over a few mm).
const VESTIBULE_STEP_DEG: f64 = 65.0;
const VESTIBULE_DROP_MM: f64 = 6.0;

/// Profiles along t = y / L (knots (t, mm) at L = 60 mm), tuned against the
/// coronal slices of NasalSeg P001 (see `examples/contact_sheet.rs`).
/// Lower septal strip radius.
const R_SEPTAL_LOWER: [(f64, f64); 7] = [
    (-0.2, 1.8),
    (0.0, 1.53),
    (0.3, 1.71),
    (0.4, 1.89),
    (0.8, 1.89),
    (0.92, 3.06),
    (1.0, 4.32),
];
/// Upper septal strip radius.
const R_SEPTAL_UPPER: [(f64, f64); 6] = [
    (-0.2, 1.44),
    (0.0, 1.26),
    (0.3, 1.08),
    (0.8, 1.03),
    (0.92, 2.25),
    (1.0, 3.87),
];
/// Floor (inferior meatus) radius.
const R_FLOOR: [(f64, f64); 8] = [
    (-0.2, 2.25),
    (-0.1, 3.15),
    (0.0, 2.88),
    (0.15, 1.8),
    (0.3, 1.26),
    (0.8, 1.26),
    (0.92, 2.25),
    (1.0, 3.87),
];
/// Lateral end of the floor (distance of the lateral wall from the midline).
const W_FLOOR: [(f64, f64); 8] = [
    (-0.2, 4.0),
    (-0.1, 7.0),
    (0.0, 8.0),
    (0.2, 9.0),
    (0.3, 13.0),
    (0.8, 14.0),
    (0.95, 12.0),
    (1.0, 11.0),
];
/// Roof height above the floor.
const ROOF: [(f64, f64); 9] = [
    (-0.2, 9.0),
    (-0.1, 16.0),
    (0.0, 24.0),
    (0.15, 34.0),
    (0.3, 41.0),
    (0.5, 44.0),
    (0.75, 44.0),
    (0.88, 38.0),
    (1.0, 26.0),
];

/// One subject's airway model: its sections and pose.
#[derive(Debug, Clone)]
pub struct Model {
    /// The subject.
    pub subject: SubjectParams,
    /// Sections at `y0 + k · dy`.
    pub sections: Vec<Section>,
    /// y of the first section (mm, negative: the vestibule).
    pub y0: f64,
    /// Section spacing (mm); y = 0 and y = L fall on sections.
    pub dy: f64,
    /// Centroid height h̄ of the choanal section above its floor (mm).
    pub choana_height_mm: f64,
}

impl Model {
    /// Builds the sections of a subject.
    pub fn build(subject: SubjectParams, step_mm: f64) -> Self {
        let l = subject.ams_choana_mm;
        let s = l / 60.0;
        let n_cav = (l / step_mm).round().max(1.0) as i64;
        let dy = l / n_cav as f64;
        let k_front = (VESTIBULE_MM * s / dy).round() as i64;
        let k_back = (NASOPHARYNX_MM * s / dy).round() as i64;
        let mut m = Self {
            subject,
            sections: Vec::new(),
            y0: -(k_front as f64) * dy,
            dy,
            choana_height_mm: 0.0,
        };
        // h̄ from the choanal section with the floor at 0.
        let choanal = m.cavity_section(l, 0.0);
        m.choana_height_mm = choanal.cavity_centroid(0.05).0[1];
        let at_l = m.cavity_section(l, m.floor_z(l));
        for k in -k_front..=(n_cav + k_back) {
            let y = k as f64 * dy;
            let sec = if k <= n_cav {
                m.cavity_section(y, m.floor_z(y))
            } else {
                m.nasopharynx_section(y, &at_l)
            };
            m.sections.push(sec);
        }
        m
    }

    /// AMS–choana distance L (mm).
    pub fn length(&self) -> f64 {
        self.subject.ams_choana_mm
    }

    /// Aligned z of the nasal floor at y (mm).
    pub fn floor_z(&self, y: f64) -> f64 {
        let l = self.length();
        if y < 0.0 {
            let tan = VESTIBULE_STEP_DEG.to_radians().tan();
            -(-y * tan).min(VESTIBULE_DROP_MM * l / 60.0)
        } else {
            -self.choana_height_mm * y.min(l) / l
        }
    }

    /// Septal displacement x_s at y and height h above the floor, given the
    /// local roof height `roof`.
    pub fn septal_shift(&self, y: f64, h: f64, roof: f64) -> f64 {
        let t = y / self.length();
        let fy = smoothstep(t, 0.1, 0.35) * (1.0 - smoothstep(t, 0.6, 0.85));
        let q = h / roof.max(1e-9);
        let gh = smoothstep(q, 0.05, 0.3) * (1.0 - smoothstep(q, 0.7, 0.95));
        self.subject.septal_deviation_mm * fy * gh
    }

    /// Radius factor of one side at y: nasal cycle × congestion narrowing.
    fn side_factor(&self, side: Side, y: f64) -> f64 {
        let sp = &self.subject;
        let t = y / self.length();
        let s = self.length() / 60.0;
        let fade = 1.0 - smoothstep(t, 0.8, 0.95);
        let a = sp.nasal_cycle_asymmetry * fade;
        let mut k = if side == sp.thinner_side {
            1.0 - a
        } else {
            1.0 + 0.5 * a
        };
        let window = |y0: f64, y1: f64| {
            smoothstep(y, y0, y0 + 2.0 * s) * (1.0 - smoothstep(y, y1 - 2.0 * s, y1))
        };
        match sp.congestion {
            Congestion::Narrowed {
                side: cs,
                y0_mm,
                y1_mm,
                factor,
            } if cs == side => k *= 1.0 - (1.0 - factor) * window(y0_mm, y1_mm),
            Congestion::Broken {
                side: cs,
                y0_mm,
                y1_mm,
            } if cs == side => k *= 1.0 - 0.15 * window(y0_mm, y1_mm),
            _ => {}
        }
        k
    }

    fn broken_at(&self, side: Side, y: f64) -> bool {
        matches!(self.subject.congestion,
            Congestion::Broken { side: cs, y0_mm, y1_mm } if cs == side && y >= y0_mm && y <= y1_mm)
    }

    /// Roof height H above the floor at y (mm).
    pub fn roof_height(&self, y: f64) -> f64 {
        let t = y / self.length();
        let s = (self.length() / 60.0).sqrt();
        s * pl(t, &ROOF)
    }

    /// The cavity section at y with its floor at `zf`.
    pub fn cavity_section(&self, y: f64, zf: f64) -> Section {
        let l = self.length();
        // Cross-section dimensions scale as √(L / 60) (lengths along y as L / 60).
        let s = (l / 60.0).sqrt();
        let t = y / l;
        let sp = &self.subject;
        let mut tubes: Vec<Option<Tube>> = vec![None; N_SLOTS];
        let mut branch = [false; 2];
        let mut bps = [None, None];
        let roof = self.roof_height(y);
        let valve = 1.0 - (1.0 - sp.valve_factor) * (1.0 - ((t - 0.12) / 0.12).powi(2)).max(0.0);
        let ts2 = SEPTUM_HALF_MM * s;
        let h_m = H_MIDDLE_MM * s;
        for side in Side::BOTH {
            let sg = side.sigma();
            let kf = self.side_factor(side, y) * sp.passage_width_scale * valve;
            // Passage (mucosal gap) thickness does not scale with the head: cavity
            // volume grows as s², keeping the cohort within the real 15–30 mL.
            let rad = |base: f64| (base * kf).max(MIN_RADIUS_MM);
            let r_sl = rad(pl(t, &R_SEPTAL_LOWER));
            let r_su = rad(pl(t, &R_SEPTAL_UPPER));
            let r_f = rad(pl(t, &R_FLOOR));
            let w_f = s * pl(t, &W_FLOOR);
            // Septal strip radius at height h (2 mm transition around h_m).
            let r_at = |h: f64| {
                let q = smoothstep(h, h_m - 2.0 * s, h_m + 2.0 * s);
                r_sl + (r_su - r_sl) * q
            };
            // Septal strip centre x at height h: medial edge at the septum.
            let xc = |h: f64| sg * (ts2 + r_at(h)) + self.septal_shift(y, h, roof);
            let pt = |x: f64, h: f64| [x, zf + h];
            let strip = |h0: f64, h1: f64, n: usize| {
                let hs: Vec<f64> = (0..=n)
                    .map(|i| h0 + (h1 - h0) * i as f64 / n as f64)
                    .collect();
                Tube::new(
                    hs.iter().map(|&h| pt(xc(h), h)).collect(),
                    hs.iter().map(|&h| r_at(h)).collect(),
                )
            };
            let h_bot = r_sl;
            let top = (roof - r_su).max(h_bot);
            let split = h_m.min(top);
            // Lower septal strip, optionally broken.
            if self.broken_at(side, y) && split - h_bot > 2.0 * r_sl + 5.0 * s {
                let h_a = h_bot + 2.0 * s;
                let h_b = h_a + 2.0 * r_sl + 3.0 * s;
                tubes[slot(side, Role::SeptalLowerA)] = Some(strip(h_bot, h_a, 1));
                tubes[slot(side, Role::SeptalLowerB)] = Some(strip(h_b, split, 3));
            } else {
                tubes[slot(side, Role::SeptalLowerA)] = Some(strip(h_bot, split, 6));
            }
            if top > split + 0.5 * s {
                tubes[slot(side, Role::SeptalUpper)] = Some(strip(split, top, 6));
            }
            // Floor of the inferior meatus.
            tubes[slot(side, Role::Floor)] = Some(Tube::new(
                // Medial end inside the septal strip but never across the septum.
                vec![
                    pt(
                        sg * (ts2 + r_f.max(r_at(r_f))) + self.septal_shift(y, r_f, roof),
                        r_f,
                    ),
                    pt(sg * w_f, r_f),
                ],
                vec![r_f, r_f],
            ));
            // Lateral arm of the inferior meatus.
            let a_i = smoothstep(t, 0.18, 0.32) * (1.0 - smoothstep(t, 0.86, 0.96));
            if a_i > 0.02 {
                let r = rad(1.1 * a_i.powf(0.3));
                tubes[slot(side, Role::InferiorArm)] = Some(Tube::new(
                    vec![
                        pt(sg * w_f, r_f),
                        pt(sg * (w_f + 0.8 * s * a_i), r_f + (13.0 * s - r_f) * a_i),
                        pt(sg * (w_f - 2.0 * s * a_i), r_f + (14.5 * s - r_f) * a_i),
                    ],
                    vec![r_f.min(r), r, r],
                ));
            }
            // Middle meatus: the main branch.
            let m = smoothstep(t, 0.26, 0.36) * (1.0 - smoothstep(t, 0.82, 0.92));
            let upper_len = top - split;
            if m > 0.02 && top > h_m {
                let r = rad(1.1 * m.powf(0.3));
                let root = [xc(h_m), h_m];
                let w_m = 12.0 * s;
                let x1 = root[0] + (sg * w_m - root[0]) * m;
                let h1 = h_m - 1.0 * s * m;
                let tube = Tube::new(
                    vec![
                        pt(root[0], root[1]),
                        pt(x1, h1),
                        pt(x1 + sg * 0.3 * s * m, h_m + 6.0 * s * m),
                        pt(x1 - sg * 2.5 * s * m, h_m + 9.0 * s * m),
                    ],
                    vec![r, r, r, r],
                );
                if (x1 - root[0]).abs() >= 4.0 * s && upper_len >= 4.0 * s {
                    branch[side.index()] = true;
                    bps[side.index()] = Some(pt(root[0], root[1]));
                }
                tubes[slot(side, Role::Middle)] = Some(tube);
            }
            // Superior and supreme meatus: short branches of the upper strip.
            let small = |t0: f64, t1: f64, t2: f64, t3: f64, h: f64, du: f64, dh: f64, r0: f64| {
                let ms = smoothstep(t, t0, t1) * (1.0 - smoothstep(t, t2, t3));
                if ms <= 0.02 || h + dh + r0 * s > top {
                    return None;
                }
                let r = rad(r0 * ms.powf(0.3));
                let x0 = xc(h);
                Some(Tube::new(
                    vec![pt(x0, h), pt(x0 + sg * du * ms, h + dh * ms)],
                    vec![r, r],
                ))
            };
            tubes[slot(side, Role::Superior)] =
                small(0.45, 0.55, 0.82, 0.9, 32.0 * s, 4.5 * s, 2.5 * s, 0.95);
            if sp.conchae == 4 {
                tubes[slot(side, Role::Supreme)] =
                    small(0.55, 0.65, 0.8, 0.88, 37.5 * s, 3.5 * s, 2.5 * s, 0.9);
            }
        }
        Section::new(y, tubes, branch, bps)
    }

    /// A nasopharynx section at y > L: one horizontal capsule joining the
    /// sides; just behind the choana the choanal section is kept in the union
    /// so the interface is exactly the cavity's last section.
    fn nasopharynx_section(&self, y: f64, at_l: &Section) -> Section {
        let l = self.length();
        let s = l / 60.0;
        let tau = ((y - l) / (NASOPHARYNX_MM * s)).clamp(0.0, 1.0);
        let sc = s.sqrt();
        let r = sc * pl(tau, &[(0.0, 13.0), (0.15, 10.5), (1.0, 7.0)]);
        let hl = sc * pl(tau, &[(0.0, 6.0), (1.0, 4.0)]);
        let zc = self.floor_z(l) + sc * (13.0 - 20.0 * tau * tau);
        let mut tubes: Vec<Option<Tube>> = if y - l <= 1.5 * s {
            at_l.tubes.clone()
        } else {
            vec![None; N_SLOTS]
        };
        tubes[NP_SLOT] = Some(Tube::new(vec![[-hl, zc], [hl, zc]], vec![r, r]));
        Section::new(y, tubes, [false; 2], [None, None])
    }

    /// Index of the section nearest to y (clamped).
    pub fn nearest_section(&self, y: f64) -> usize {
        let k = ((y - self.y0) / self.dy).round();
        k.clamp(0.0, (self.sections.len() - 1) as f64) as usize
    }

    /// Evaluates the airway at an aligned point: the smallest signed distance
    /// (interpolated linearly in y between the two neighbouring sections) and
    /// the slot that attains it; `None` outside the sections' y range or far
    /// from every tube.
    pub fn eval(&self, a: Vector3<f64>) -> Option<(f64, usize)> {
        let fk = (a.y - self.y0) / self.dy;
        if fk < 0.0 || fk > (self.sections.len() - 1) as f64 {
            return None;
        }
        let k = (fk.floor() as usize).min(self.sections.len() - 2);
        let w = fk - k as f64;
        let (s0, s1) = (&self.sections[k], &self.sections[k + 1]);
        let m = 3.0;
        let out =
            |b: &[f64; 4]| a.x < b[0] - m || a.x > b[1] + m || a.z < b[2] - m || a.z > b[3] + m;
        if out(&s0.bbox) && out(&s1.bbox) {
            return None;
        }
        let mut best = (FAR, usize::MAX);
        for slot in 0..N_SLOTS {
            let d0 = s0.slot_sdf(slot, a.x, a.z);
            let d1 = s1.slot_sdf(slot, a.x, a.z);
            if d0 >= FAR && d1 >= FAR {
                continue;
            }
            let d = d0 + w * (d1 - d0);
            if d < best.0 {
                best = (d, slot);
            }
        }
        (best.1 != usize::MAX).then_some(best)
    }

    /// Aligned bounding box of all sections: ([xmin, ymin, zmin], [xmax, ymax, zmax]).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for s in &self.sections {
            lo[0] = lo[0].min(s.bbox[0]);
            hi[0] = hi[0].max(s.bbox[1]);
            lo[2] = lo[2].min(s.bbox[2]);
            hi[2] = hi[2].max(s.bbox[3]);
        }
        lo[1] = self.y0;
        hi[1] = self.y0 + self.dy * (self.sections.len() - 1) as f64;
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn plain(l: f64) -> SubjectParams {
        SubjectParams {
            ams_choana_mm: l,
            septal_deviation_mm: 0.0,
            nasal_cycle_asymmetry: 0.0,
            thinner_side: Side::Left,
            passage_width_scale: 1.0,
            conchae: 3,
            congestion: Congestion::None,
            valve_factor: 0.6,
            pose: Pose::identity(),
        }
    }

    #[test]
    fn choanal_section_centroid_is_on_the_aligned_axis() {
        let mut sp = plain(63.0);
        sp.nasal_cycle_asymmetry = 0.3;
        sp.septal_deviation_mm = 4.0;
        let m = Model::build(sp, 0.25);
        let k = m.nearest_section(63.0);
        assert!((m.sections[k].y - 63.0).abs() < 1e-9);
        let (c, area) = m.sections[k].cavity_centroid(0.05);
        assert!(c[0].abs() < 0.03 && c[1].abs() < 0.03, "centroid {c:?}");
        assert!(area > 200.0, "choanal area {area}");
        // AMS: y = 0 is a section and the floor is at z = 0 there.
        assert!(m.sections[m.nearest_section(0.0)].y.abs() < 1e-9);
        assert_eq!(m.floor_z(0.0), 0.0);
    }

    #[test]
    fn branch_rules_hold_on_the_analytic_skeleton() {
        // In every section with a branch point, the inferior branch has the
        // lowest minimum z and the middle branch is more lateral than the
        // superior one — the paper's rules give back the model's roles.
        let m = Model::build(plain(60.0), 0.5);
        let mut with_branch = 0;
        for sec in &m.sections {
            for side in Side::BOTH {
                if !sec.branch[side.index()] {
                    continue;
                }
                with_branch += 1;
                let lo = sec.tubes[slot(side, Role::SeptalLowerA)].as_ref().unwrap();
                let mid = sec.tubes[slot(side, Role::Middle)].as_ref().unwrap();
                let up = sec.tubes[slot(side, Role::SeptalUpper)].as_ref().unwrap();
                let zmin = |t: &Tube| t.pts.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
                let lat = |t: &Tube| {
                    t.pts
                        .iter()
                        .map(|p| side.sigma() * p[0])
                        .fold(f64::NEG_INFINITY, f64::max)
                };
                assert!(zmin(lo) < zmin(mid) && zmin(lo) < zmin(up));
                assert!(lat(mid) > lat(up));
                assert!(mid.length() > 6.0);
            }
        }
        assert!(with_branch > 100, "{with_branch}");
    }

    #[test]
    fn draws_are_reproducible_and_in_range() {
        let p = PhantomParams::default();
        let a = SubjectParams::draw(&p, &mut ChaCha8Rng::seed_from_u64(7));
        let b = SubjectParams::draw(&p, &mut ChaCha8Rng::seed_from_u64(7));
        assert_eq!(a, b);
        for seed in 0..50 {
            let s = SubjectParams::draw(&p, &mut ChaCha8Rng::seed_from_u64(seed));
            assert!((50.0..=70.0).contains(&s.ams_choana_mm));
            assert!(s.pose.angle_deg <= 15.0);
            let r = s.pose.rotation;
            assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
        }
    }
}
