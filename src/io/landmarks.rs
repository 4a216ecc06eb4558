//! Landmark files: 3D Slicer markups (`.mrk.json`, `.fcsv`) and a plain CSV
//! `subject,name,x,y,z,frame`, all read into LPS millimetres
//! ([`LpsPoint`]); writers for `.mrk.json` and the CSV.
//!
//! Coordinate systems are read from the file:
//! * `.mrk.json`: each markup's `coordinateSystem` (`LPS` or `RAS`; absent or
//!   empty = `LPS`, the markups schema default) and `coordinateUnits` (`mm`,
//!   or `um`). Control points whose `positionStatus` is `undefined` are listed
//!   in [`LandmarkSet::undefined`], not as positions.
//! * `.fcsv`: the `# CoordinateSystem = …` comment (`LPS`/`RAS`, or Slicer 4's
//!   numeric codes `0` = RAS, `1` = LPS); absent = RAS (Slicer ≤ 4.10 files had
//!   no such line and were RAS). Columns are found from `# columns = …`, else
//!   Slicer's default order `id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,…`.
//! * CSV: a header with `subject,name,x,y,z` and optionally `frame` (`LPS` or
//!   `RAS` per row, empty = LPS); rows with empty `x,y,z` are undefined.
//!
//! A non-finite coordinate, a malformed number, an unknown coordinate system
//! or a name given twice for one subject is an error naming the file, the
//! point and the problem.

use super::atomic::write_bytes;
use super::error::{FileError, FileResult, Problem};
use crate::frame::{LpsPoint, ras_to_lps};
use nalgebra::Vector3;
use serde::Deserialize;
use std::path::Path;

/// One named landmark in scan space.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmark {
    /// The landmark's name (Slicer `label`).
    pub name: String,
    /// Position, LPS mm.
    pub position: LpsPoint,
}

/// The landmarks of one subject (or of one markups file).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LandmarkSet {
    /// Subject id, when the file names it (CSV); `None` for markups files.
    pub subject: Option<String>,
    /// Landmarks with a position, in file order.
    pub landmarks: Vec<Landmark>,
    /// Names of landmarks present in the file without a position.
    pub undefined: Vec<String>,
}

impl LandmarkSet {
    /// The position of the landmark called `name`.
    pub fn get(&self, name: &str) -> Option<LpsPoint> {
        self.landmarks
            .iter()
            .find(|l| l.name == name)
            .map(|l| l.position)
    }

    fn push(&mut self, name: String, position: Option<LpsPoint>) -> Result<(), Problem> {
        if self.landmarks.iter().any(|l| l.name == name) || self.undefined.contains(&name) {
            let who = self
                .subject
                .as_deref()
                .map(|s| format!(" for subject `{s}`"))
                .unwrap_or_default();
            return Err(Problem::Content(format!(
                "landmark `{name}` is given twice{who}"
            )));
        }
        match position {
            Some(p) => self.landmarks.push(Landmark { name, position: p }),
            None => self.undefined.push(name),
        }
        Ok(())
    }
}

/// A landmark file format, from its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LandmarkFormat {
    /// Slicer markups JSON (`.mrk.json`, `.json`).
    MarkupsJson,
    /// Slicer fiducial CSV (`.fcsv`).
    Fcsv,
    /// Plain CSV `subject,name,x,y,z,frame`.
    Csv,
}

impl LandmarkFormat {
    /// The format a file name implies.
    pub fn from_path(path: &Path) -> Option<Self> {
        let name = path.file_name()?.to_string_lossy().to_ascii_lowercase();
        if name.ends_with(".json") {
            Some(Self::MarkupsJson)
        } else if name.ends_with(".fcsv") {
            Some(Self::Fcsv)
        } else if name.ends_with(".csv") {
            Some(Self::Csv)
        } else {
            None
        }
    }
}

/// Reads any landmark file (format from its name). Markups files give one
/// set; a CSV gives one set per subject, in order of first appearance.
pub fn read_landmarks(path: impl AsRef<Path>) -> FileResult<Vec<LandmarkSet>> {
    let path = path.as_ref();
    match LandmarkFormat::from_path(path) {
        Some(LandmarkFormat::MarkupsJson) => read_markups_json(path).map(|s| vec![s]),
        Some(LandmarkFormat::Fcsv) => read_fcsv(path).map(|s| vec![s]),
        Some(LandmarkFormat::Csv) => read_csv(path),
        None => Err(FileError::new(
            path,
            Problem::Unsupported(
                "file type (landmarks are read from .mrk.json, .fcsv, .csv)".into(),
            ),
        )),
    }
}

fn read_text(path: &Path) -> FileResult<String> {
    let bytes = std::fs::read(path).map_err(|e| FileError::new(path, e))?;
    String::from_utf8(bytes)
        .map_err(|e| FileError::new(path, Problem::Content(format!("not UTF-8 text: {e}"))))
}

/// Coordinate system of a markups file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum System {
    Lps,
    Ras,
}

impl System {
    fn to_lps(self, v: Vector3<f64>) -> LpsPoint {
        LpsPoint::from_vector(match self {
            System::Lps => v,
            System::Ras => ras_to_lps(v),
        })
    }
}

fn finite_point(name: &str, v: [f64; 3]) -> Result<Vector3<f64>, Problem> {
    for (a, c) in v.iter().enumerate() {
        if !c.is_finite() {
            return Err(Problem::Content(format!(
                "landmark `{name}`: coordinate {} is {c} (must be a finite number)",
                ['x', 'y', 'z'][a]
            )));
        }
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

#[derive(Deserialize)]
struct MrkFile {
    markups: Vec<Markup>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct Markup {
    coordinate_system: Option<String>,
    coordinate_units: Option<String>,
    #[serde(default)]
    control_points: Vec<ControlPoint>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct ControlPoint {
    id: Option<String>,
    label: Option<String>,
    position: Option<Vec<f64>>,
    position_status: Option<String>,
}

/// Reads a Slicer markups `.mrk.json` (all markups' control points, in order).
pub fn read_markups_json(path: impl AsRef<Path>) -> FileResult<LandmarkSet> {
    let path = path.as_ref();
    let text = read_text(path)?;
    parse_markups_json(&text).map_err(|p| FileError::new(path, p))
}

fn parse_markups_json(text: &str) -> Result<LandmarkSet, Problem> {
    let file: MrkFile = serde_json::from_str(text).map_err(|e| Problem::Format {
        format: "Slicer markups JSON",
        message: e.to_string(),
    })?;
    let mut set = LandmarkSet::default();
    for (m, markup) in file.markups.iter().enumerate() {
        let system = match markup.coordinate_system.as_deref().map(str::trim) {
            None | Some("") => System::Lps,
            Some(s) if s.eq_ignore_ascii_case("LPS") => System::Lps,
            Some(s) if s.eq_ignore_ascii_case("RAS") => System::Ras,
            Some(other) => {
                return Err(Problem::Field {
                    field: format!("markups[{m}].coordinateSystem"),
                    message: format!("`{other}` (expected `LPS` or `RAS`)"),
                });
            }
        };
        let scale = match markup.coordinate_units.as_deref().map(str::trim) {
            None | Some("") | Some("mm") => 1.0,
            Some("um") => 1e-3,
            Some(other) => {
                return Err(Problem::Field {
                    field: format!("markups[{m}].coordinateUnits"),
                    message: format!("`{other}` (expected `mm` or `um`)"),
                });
            }
        };
        for (k, cp) in markup.control_points.iter().enumerate() {
            let name = cp
                .label
                .clone()
                .filter(|s| !s.is_empty())
                .or_else(|| cp.id.clone().filter(|s| !s.is_empty()))
                .unwrap_or_else(|| format!("{}", set.landmarks.len() + set.undefined.len() + 1));
            let undefined = cp
                .position_status
                .as_deref()
                .is_some_and(|s| s.eq_ignore_ascii_case("undefined"));
            let position = if undefined {
                None
            } else {
                let p = cp.position.as_ref().ok_or_else(|| Problem::Field {
                    field: format!("markups[{m}].controlPoints[{k}].position"),
                    message: format!("landmark `{name}` has no position"),
                })?;
                let p: [f64; 3] = p.as_slice().try_into().map_err(|_| Problem::Field {
                    field: format!("markups[{m}].controlPoints[{k}].position"),
                    message: format!("landmark `{name}`: {} numbers, expected 3", p.len()),
                })?;
                let v = finite_point(&name, p)? * scale;
                Some(system.to_lps(v))
            };
            set.push(name, position)?;
        }
    }
    Ok(set)
}

/// Reads a Slicer fiducial list `.fcsv`.
pub fn read_fcsv(path: impl AsRef<Path>) -> FileResult<LandmarkSet> {
    let path = path.as_ref();
    let text = read_text(path)?;
    parse_fcsv(&text).map_err(|p| FileError::new(path, p))
}

fn parse_fcsv(text: &str) -> Result<LandmarkSet, Problem> {
    let mut system = System::Ras;
    let mut columns: Vec<String> = "id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID"
        .split(',')
        .map(String::from)
        .collect();
    for line in text.lines() {
        let Some(c) = line.trim_start().strip_prefix('#') else {
            continue;
        };
        let Some((key, value)) = c.split_once('=') else {
            continue;
        };
        match key.trim().to_ascii_lowercase().as_str() {
            "coordinatesystem" => {
                system = match value.trim().to_ascii_uppercase().as_str() {
                    "RAS" | "0" => System::Ras,
                    "LPS" | "1" => System::Lps,
                    other => {
                        return Err(Problem::Field {
                            field: "CoordinateSystem".into(),
                            message: format!("`{other}` (expected `LPS` or `RAS`)"),
                        });
                    }
                }
            }
            "columns" => columns = value.split(',').map(|s| s.trim().to_string()).collect(),
            _ => {}
        }
    }
    let col = |name: &str| columns.iter().position(|c| c == name);
    let (xi, yi, zi) = match (col("x"), col("y"), col("z")) {
        (Some(x), Some(y), Some(z)) => (x, y, z),
        _ => {
            return Err(Problem::Field {
                field: "columns".into(),
                message: "no `x`, `y`, `z` columns".into(),
            });
        }
    };
    let li = col("label");
    let di = col("defined");
    let mut set = LandmarkSet::default();
    for (n, text_line) in text.lines().enumerate() {
        let line = n + 1;
        if text_line.trim().is_empty() || text_line.trim_start().starts_with('#') {
            continue;
        }
        let rec = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .from_reader(text_line.as_bytes())
            .records()
            .next()
            .unwrap_or_else(|| Ok(csv::StringRecord::new()))
            .map_err(|e| Problem::Content(format!("line {line}: CSV: {e}")))?;
        if rec.iter().all(|f| f.trim().is_empty()) {
            continue;
        }
        let name = li
            .and_then(|i| rec.get(i))
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(String::from)
            .unwrap_or_else(|| format!("{}", set.landmarks.len() + set.undefined.len() + 1));
        let undefined = di.and_then(|i| rec.get(i)).is_some_and(|s| s.trim() == "0");
        let position = if undefined {
            None
        } else {
            let mut v = [0.0; 3];
            for (a, &i) in [xi, yi, zi].iter().enumerate() {
                let s = rec.get(i).map(str::trim).unwrap_or("");
                v[a] = s.parse::<f64>().map_err(|_| {
                    Problem::Content(format!(
                        "line {line}, landmark `{name}`: {} = `{s}` is not a number",
                        columns[i]
                    ))
                })?;
            }
            Some(system.to_lps(finite_point(&name, v)?))
        };
        set.push(name, position)?;
    }
    Ok(set)
}

/// Reads the plain landmark CSV (`subject,name,x,y,z[,frame]`).
pub fn read_csv(path: impl AsRef<Path>) -> FileResult<Vec<LandmarkSet>> {
    let path = path.as_ref();
    let text = read_text(path)?;
    parse_csv(&text).map_err(|p| FileError::new(path, p))
}

fn parse_csv(text: &str) -> Result<Vec<LandmarkSet>, Problem> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = rdr
        .headers()
        .map_err(|e| Problem::Content(format!("CSV header: {e}")))?
        .clone();
    let col = |name: &str| headers.iter().position(|h| h.eq_ignore_ascii_case(name));
    let mut idx = [0usize; 5];
    for (k, name) in ["subject", "name", "x", "y", "z"].iter().enumerate() {
        idx[k] = col(name).ok_or_else(|| Problem::Field {
            field: (*name).into(),
            message: format!(
                "missing column (the header must hold subject,name,x,y,z[,frame]; found {})",
                headers.iter().collect::<Vec<_>>().join(",")
            ),
        })?;
    }
    let fi = col("frame");
    let mut sets: Vec<LandmarkSet> = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| Problem::Content(format!("CSV: {e}")))?;
        let line = rec.position().map_or(0, |p| p.line());
        let get = |i: usize| rec.get(i).unwrap_or("");
        let subject = get(idx[0]).to_string();
        let name = get(idx[1]).to_string();
        if subject.is_empty() || name.is_empty() {
            return Err(Problem::Content(format!(
                "line {line}: `subject` and `name` must not be empty"
            )));
        }
        let system = match fi.map(get).unwrap_or("") {
            "" => System::Lps,
            s if s.eq_ignore_ascii_case("LPS") => System::Lps,
            s if s.eq_ignore_ascii_case("RAS") => System::Ras,
            other => {
                return Err(Problem::Content(format!(
                    "line {line}: frame `{other}` (expected `LPS` or `RAS`)"
                )));
            }
        };
        let coords = [get(idx[2]), get(idx[3]), get(idx[4])];
        let position = if coords.iter().all(|s| s.is_empty()) {
            None
        } else {
            let mut v = [0.0; 3];
            for a in 0..3 {
                v[a] = coords[a].parse::<f64>().map_err(|_| {
                    Problem::Content(format!(
                        "line {line}, subject `{subject}`, landmark `{name}`: {} = `{}` is not a number",
                        ['x', 'y', 'z'][a],
                        coords[a]
                    ))
                })?;
            }
            let v = finite_point(&name, v)
                .map_err(|p| Problem::Content(format!("line {line}, subject `{subject}`: {p}")))?;
            Some(system.to_lps(v))
        };
        let set = match sets
            .iter_mut()
            .position(|s| s.subject.as_deref() == Some(subject.as_str()))
        {
            Some(i) => &mut sets[i],
            None => {
                sets.push(LandmarkSet {
                    subject: Some(subject.clone()),
                    ..Default::default()
                });
                sets.last_mut().expect("just pushed")
            }
        };
        set.push(name, position)
            .map_err(|p| Problem::Content(format!("line {line}: {p}")))?;
    }
    Ok(sets)
}

/// Slicer markups schema this writer follows.
pub const MARKUPS_SCHEMA: &str = "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#";

/// Encodes a set as Slicer markups JSON (LPS, mm), atomically written by
/// [`write_markups_json`].
pub fn encode_markups_json(set: &LandmarkSet) -> String {
    let mut points = Vec::new();
    let mut k = 0;
    let mut point = |label: &str, pos: [f64; 3], status: &str| {
        k += 1;
        serde_json::json!({
            "id": k.to_string(),
            "label": label,
            "description": "",
            "associatedNodeID": "",
            "position": pos,
            "orientation": [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0],
            "selected": true,
            "locked": false,
            "visibility": true,
            "positionStatus": status,
        })
    };
    for l in &set.landmarks {
        points.push(point(&l.name, l.position.to_array(), "defined"));
    }
    for n in &set.undefined {
        points.push(point(n, [0.0; 3], "undefined"));
    }
    let doc = serde_json::json!({
        "@schema": MARKUPS_SCHEMA,
        "markups": [{
            "type": "Fiducial",
            "coordinateSystem": "LPS",
            "coordinateUnits": "mm",
            "locked": false,
            "fixedNumberOfControlPoints": false,
            "labelFormat": "%N-%d",
            "lastUsedControlPointNumber": points.len(),
            "controlPoints": points,
            "measurements": [],
        }]
    });
    serde_json::to_string_pretty(&doc).expect("a JSON value always serialises")
}

/// Writes a set as Slicer markups JSON (LPS, mm), atomically.
pub fn write_markups_json(path: impl AsRef<Path>, set: &LandmarkSet) -> FileResult<()> {
    let path = path.as_ref();
    write_bytes(path, encode_markups_json(set).as_bytes())
}

/// Encodes sets as the plain CSV `subject,name,x,y,z,frame` (frame `LPS`;
/// undefined landmarks with empty coordinates).
pub fn encode_csv(sets: &[LandmarkSet]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut rows: Vec<[String; 6]> =
        vec![["subject", "name", "x", "y", "z", "frame"].map(String::from)];
    for s in sets {
        let subject = s.subject.clone().unwrap_or_default();
        for l in &s.landmarks {
            let p = l.position.to_array();
            rows.push([
                subject.clone(),
                l.name.clone(),
                p[0].to_string(),
                p[1].to_string(),
                p[2].to_string(),
                "LPS".into(),
            ]);
        }
        for n in &s.undefined {
            rows.push([
                subject.clone(),
                n.clone(),
                String::new(),
                String::new(),
                String::new(),
                "LPS".into(),
            ]);
        }
    }
    for r in rows {
        w.write_record(&r).expect("writing to memory");
    }
    w.into_inner().expect("writing to memory")
}

/// Writes sets as the plain CSV, atomically.
pub fn write_csv(path: impl AsRef<Path>, sets: &[LandmarkSet]) -> FileResult<()> {
    write_bytes(path.as_ref(), &encode_csv(sets))
}
