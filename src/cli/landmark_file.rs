//! Landmarks ↔ landmark files for the single-subject commands.
//!
//! Names written and read (case-insensitive on read), all LPS mm:
//! * `AMS`, `choana` — the two alignment landmarks;
//! * `midsagittal` — a point on the mid-sagittal (septum) plane, and
//!   `midsagittal_left` — that point moved 10 mm along the plane's normal
//!   (towards patient left), so the normal is stored as a position that can
//!   be edited in 3D Slicer like any other point.
//!
//! A user file needs `AMS` and `choana`; when the two plane points are absent
//! the plane is computed from the scan as without a file.

use crate::align::{Landmarks, Plane};
use crate::frame::LpsPoint;
use crate::io::landmarks::{self as lmio, Landmark, LandmarkFormat, LandmarkSet};
use anyhow::Context;
use nalgebra::Vector3;
use std::path::Path;

/// Offset of the `midsagittal_left` point along the normal (mm).
pub const NORMAL_POINT_MM: f64 = 10.0;

/// The subject id of an input file: its name up to the first `_` or `.`.
pub fn subject_id(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    name.split(['_', '.']).next().unwrap_or("").to_string()
}

/// The landmarks as a named set.
pub fn to_set(lm: &Landmarks, subject: &str) -> LandmarkSet {
    let p = |name: &str, v: [f64; 3]| Landmark {
        name: name.to_string(),
        position: LpsPoint::new(v[0], v[1], v[2]),
    };
    let m = lm.midsagittal;
    let tip = Vector3::from(m.point) + Vector3::from(m.normal) * NORMAL_POINT_MM;
    LandmarkSet {
        subject: Some(subject.to_string()),
        landmarks: vec![
            p("AMS", lm.ams),
            p("choana", lm.choana),
            p("midsagittal", m.point),
            p("midsagittal_left", [tip.x, tip.y, tip.z]),
        ],
        undefined: Vec::new(),
    }
}

/// Writes the landmarks as `.mrk.json` (Slicer markups) or `.csv`
/// (`subject,name,x,y,z,frame`), by the file name.
pub fn write(path: &Path, lm: &Landmarks, subject: &str) -> anyhow::Result<()> {
    let set = to_set(lm, subject);
    match LandmarkFormat::from_path(path) {
        Some(LandmarkFormat::MarkupsJson) => lmio::write_markups_json(path, &set)?,
        Some(LandmarkFormat::Csv) => lmio::write_csv(path, &[set])?,
        _ => anyhow::bail!(
            "{}: landmarks are written as .mrk.json (3D Slicer) or .csv",
            path.display()
        ),
    }
    Ok(())
}

/// A user's landmark file, read for one subject: AMS, choana and, when
/// both plane points are given, the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UserLandmarks {
    /// AMS, LPS mm.
    pub ams: [f64; 3],
    /// Choana, LPS mm.
    pub choana: [f64; 3],
    /// The plane, if the file has it.
    pub plane: Option<Plane>,
}

impl UserLandmarks {
    /// Completes the landmarks with a computed plane when the file has none.
    pub fn with_plane(
        self,
        computed: impl FnOnce() -> anyhow::Result<Plane>,
    ) -> anyhow::Result<Landmarks> {
        let midsagittal = match self.plane {
            Some(p) => p,
            None => computed()?,
        };
        Ok(Landmarks {
            ams: self.ams,
            choana: self.choana,
            midsagittal,
        })
    }
}

/// Reads a user landmark file (`.mrk.json`, `.fcsv`, `.csv`); a CSV holding
/// several subjects must have a row set for `subject`.
pub fn read_user(path: &Path, subject: &str) -> anyhow::Result<UserLandmarks> {
    let sets = lmio::read_landmarks(path)?;
    let set = if sets.len() == 1 {
        &sets[0]
    } else {
        sets.iter()
            .find(|s| s.subject.as_deref() == Some(subject))
            .with_context(|| {
                format!(
                    "{}: no landmarks for subject `{subject}` (subjects in the file: {})",
                    path.display(),
                    sets.iter()
                        .filter_map(|s| s.subject.clone())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })?
    };
    let get = |name: &str| {
        set.landmarks
            .iter()
            .find(|l| l.name.eq_ignore_ascii_case(name))
            .map(|l| l.position.to_array())
    };
    let names: Vec<&str> = set.landmarks.iter().map(|l| l.name.as_str()).collect();
    let need = |name: &str| {
        get(name).with_context(|| {
            format!(
                "{}: landmark `{name}` is missing (names found: {})",
                path.display(),
                names.join(", ")
            )
        })
    };
    let ams = need("AMS")?;
    let choana = need("choana")?;
    let plane = match (get("midsagittal"), get("midsagittal_left")) {
        (Some(p), Some(q)) => {
            let n = Vector3::from(q) - Vector3::from(p);
            if n.norm() < 1e-6 {
                anyhow::bail!(
                    "{}: `midsagittal` and `midsagittal_left` coincide; they must differ along the plane's normal",
                    path.display()
                );
            }
            let n = n.normalize();
            Some(Plane {
                point: p,
                normal: [n.x, n.y, n.z],
            })
        }
        _ => None,
    };
    Ok(UserLandmarks { ams, choana, plane })
}
