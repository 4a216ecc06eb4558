//! Ground truth of one phantom subject, defined as the stages define their
//! outputs (issues 5 and 6; `PAPER.md`, *3D mesh model alignment* and
//! *Per-passage CSA calculation*).
//!
//! * **AMS** — the anterior end of the nasal floor on the septum plane: the
//!   model's floor is straight from y = 0 to the choana and steps down 6 mm
//!   (65°) anteriorly into the vestibule; AMS is the top of the step, at x = 0
//!   between the two cavity floors: aligned (0, 0, 0).
//! * **Choana** — the centroid of the cavity/nasopharynx interface. The label
//!   changes from 3/4 to 5 at the plane y = L and the nasopharynx covers the
//!   last cavity section, so the interface is that section; its centroid
//!   (sampled on a 0.05 mm grid) is aligned (0, L, 0) by construction of the
//!   floor slope ([`super::model`]).
//! * **Mid-sagittal plane** — the septum plane x = 0: point AMS, normal the
//!   aligned +x axis (patient left), both in LPS.
//! * **Passage labels** (`<id>_passages.nrrd`, codes in
//!   [`super::raster::passage_code`]). The paper labels a section from its
//!   skeleton: find the main branch point (where the middle meatus leaves
//!   the main passage), cut its three branches at r = 3 mm, call the branch
//!   with the most negative minimum z *inferior*, the most lateral of the
//!   others *middle* (the third is *superior*), give every other curve the
//!   label of the labelled curve nearest to its end point, then grow the
//!   labels over the mask pixel by pixel, nearest first. On the model's own
//!   analytic section the skeleton is the union of the tube centrelines, the
//!   branch point is the root of the middle-meatus tube, and the three
//!   branches are the lower septal strip (which reaches the floor: inferior),
//!   the middle meatus (lateral: middle) and the upper septal strip
//!   (superior); floor and inferior arm hang off the inferior branch, the
//!   superior and supreme meatus off the superior one
//!   ([`super::model::Role::passage`]; a unit test checks the rules give
//!   these roles in every section). Growth from the labelled centrelines
//!   inside a union of tubes reaches a point first from the centreline of the
//!   tube it lies deepest in, so a voxel's label is the role of the tube
//!   attaining the smallest signed distance — which, unlike nearest-centreline
//!   labelling, gives a thin tube's pixels to the thin tube next to a thick
//!   one. Within 3 mm of the branch point (where the paper's cut removes the
//!   skeleton) the same rule splits the junction between its three tubes.
//!   Sections without a branch point (vestibule, valve, choanal region, where
//!   the middle meatus is shorter than 4 mm or absent) are `common` on that
//!   side (the documented fallback of issue 6); the nasopharynx (y ≥ L) is
//!   side `common`, passage `common`.

use super::model::{Congestion, Model, Role, Side, slot};
use super::raster::{PASSAGE_CODES, passage_name};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A plane by a point and its unit normal (LPS mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// A point of the plane.
    pub point: [f64; 3],
    /// Unit normal, pointing to patient left.
    pub normal: [f64; 3],
}

/// The scan pose as written: LPS = rotation · aligned + translation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    /// Rotation matrix, rows.
    pub rotation: [[f64; 3]; 3],
    /// Translation (LPS mm) = AMS.
    pub translation: [f64; 3],
    /// Rotation angle (degrees).
    pub angle_deg: f64,
    /// Rotation axis (unit, LPS).
    pub axis: [f64; 3],
}

/// A congestion as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CongestionRecord {
    /// `none`, `narrowed` or `broken`.
    pub kind: String,
    /// `right` or `left` (absent for `none`).
    pub side: Option<String>,
    /// Aligned y range (mm, true size).
    pub y_range_mm: Option<[f64; 2]>,
    /// Radius factor (narrowed only).
    pub factor: Option<f64>,
}

/// Which features the subject has.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Features {
    /// 3 or 4 conchae.
    pub conchae: u8,
    /// Peak septal displacement (mm, + = towards patient left).
    pub septal_deviation_mm: f64,
    /// Nasal-cycle asymmetry (thinner side's radii × (1 − a)).
    pub nasal_cycle_asymmetry: f64,
    /// The side the nasal cycle makes thinner.
    pub nasal_cycle_thinner_side: String,
    /// Scale of every passage radius.
    pub passage_width_scale: f64,
    /// Congestion.
    pub congestion: CongestionRecord,
    /// Per side (`right`, `left`): aligned y range (mm) of the sections that
    /// have the main branch point (inferior/middle/superior labels).
    pub branch_y_mm: BTreeMap<String, [f64; 2]>,
    /// Aligned y range (mm) where the superior meatus exists.
    pub superior_meatus_y_mm: Option<[f64; 2]>,
    /// Aligned y range (mm) where the supreme meatus exists (4 conchae only).
    pub supreme_meatus_y_mm: Option<[f64; 2]>,
    /// Aligned y of the nasal valve (narrowest anterior section).
    pub nasal_valve_y_mm: f64,
    /// Aligned y range of the vestibule in front of AMS.
    pub vestibule_y_mm: [f64; 2],
    /// The nasopharynx ends in a flat crop plane (as in NasalSeg).
    pub nasopharynx_touches_crop: bool,
    /// Air outside the face is present (label phantoms: never).
    pub external_air: bool,
}

/// The `<id>_truth.json` document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Subject id.
    pub subject: String,
    /// Group name.
    pub group: String,
    /// Frame of every position: `LPS mm`.
    pub space: String,
    /// AMS (LPS mm).
    pub ams: [f64; 3],
    /// Choana (LPS mm).
    pub choana: [f64; 3],
    /// |choana − AMS| (mm).
    pub ams_choana_mm: f64,
    /// 60 / ams_choana_mm (true size → normalised frame).
    pub scale_factor: f64,
    /// The septum plane.
    pub midsagittal: Plane,
    /// Scan pose.
    pub pose: PoseRecord,
    /// Features present.
    pub features: Features,
    /// Passage-label file name and codes.
    pub passage_file: String,
    /// Passage code → `side passage`.
    pub passage_codes: BTreeMap<String, String>,
    /// How the passage labels are defined.
    pub passage_rule: String,
    /// The aligned frame, in words.
    pub aligned_frame: String,
}

fn arr(v: Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn side_name(s: Side) -> String {
    match s {
        Side::Right => "right".into(),
        Side::Left => "left".into(),
    }
}

fn y_range(model: &Model, pred: impl Fn(usize) -> bool) -> Option<[f64; 2]> {
    let ys: Vec<f64> = (0..model.sections.len())
        .filter(|&k| pred(k))
        .map(|k| model.sections[k].y)
        .collect();
    Some([*ys.first()?, *ys.last()?])
}

/// The ground truth of a built model.
pub fn truth(model: &Model, subject: &str, group: &str) -> Truth {
    let sp = &model.subject;
    let pose = &sp.pose;
    let l = model.length();
    let ams = pose.to_lps(Vector3::zeros());
    let k_l = model.nearest_section(l);
    let (c, _) = model.sections[k_l].cavity_centroid(0.05);
    let choana = pose.to_lps(Vector3::new(c[0], model.sections[k_l].y, c[1]));
    let normal = pose.rotation * Vector3::x();
    let congestion = match sp.congestion {
        Congestion::None => CongestionRecord {
            kind: "none".into(),
            side: None,
            y_range_mm: None,
            factor: None,
        },
        Congestion::Narrowed {
            side,
            y0_mm,
            y1_mm,
            factor,
        } => CongestionRecord {
            kind: "narrowed".into(),
            side: Some(side_name(side)),
            y_range_mm: Some([y0_mm, y1_mm]),
            factor: Some(factor),
        },
        Congestion::Broken { side, y0_mm, y1_mm } => CongestionRecord {
            kind: "broken".into(),
            side: Some(side_name(side)),
            y_range_mm: Some([y0_mm, y1_mm]),
            factor: None,
        },
    };
    let mut branch_y_mm = BTreeMap::new();
    for side in Side::BOTH {
        if let Some(r) = y_range(model, |k| model.sections[k].branch[side.index()]) {
            branch_y_mm.insert(side_name(side), r);
        }
    }
    let has = |role: Role| {
        y_range(model, |k| {
            model.sections[k].tubes[slot(Side::Right, role)].is_some()
        })
    };
    let mut rot = [[0.0; 3]; 3];
    for (r, row) in rot.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = pose.rotation[(r, c)];
        }
    }
    Truth {
        subject: subject.to_string(),
        group: group.to_string(),
        space: "LPS mm".into(),
        ams: arr(ams),
        choana: arr(choana),
        ams_choana_mm: (choana - ams).norm(),
        scale_factor: 60.0 / (choana - ams).norm(),
        midsagittal: Plane {
            point: arr(ams),
            normal: arr(normal),
        },
        pose: PoseRecord {
            rotation: rot,
            translation: arr(pose.translation),
            angle_deg: pose.angle_deg,
            axis: arr(pose.axis),
        },
        features: Features {
            conchae: sp.conchae,
            septal_deviation_mm: sp.septal_deviation_mm,
            nasal_cycle_asymmetry: sp.nasal_cycle_asymmetry,
            nasal_cycle_thinner_side: side_name(sp.thinner_side),
            passage_width_scale: sp.passage_width_scale,
            congestion,
            branch_y_mm,
            superior_meatus_y_mm: has(Role::Superior),
            supreme_meatus_y_mm: has(Role::Supreme),
            nasal_valve_y_mm: 0.12 * l,
            vestibule_y_mm: [model.y0, 0.0],
            nasopharynx_touches_crop: true,
            external_air: false,
        },
        passage_file: format!("{subject}_passages.nrrd"),
        passage_codes: PASSAGE_CODES
            .iter()
            .map(|c| (c.to_string(), passage_name(*c).unwrap_or("").to_string()))
            .collect(),
        passage_rule: "10*side + passage; side 1 right, 2 left, 3 common (nasopharynx); \
            passage 1 inferior, 2 middle, 3 superior, 4 common. Per coronal section of the \
            aligned frame: the paper's skeleton rules applied to the model's analytic \
            skeleton (tube centrelines; branch point = root of the middle meatus), pixels \
            labelled by the tube they lie deepest in (smallest signed distance); sections \
            without a main branch point are common"
            .into(),
        aligned_frame: format!(
            "origin AMS, +y AMS->choana, +z superior, +x patient left, true size; \
             LPS = rotation * aligned + translation; normalised = aligned * {:.6}",
            60.0 / l
        ),
    }
}
