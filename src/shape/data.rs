//! Landmark data in the long CSV layout of geomorph's example datasets
//! (`../shared/reference-data/geomorph/README.md`):
//!
//! - landmarks: `specimen, specimen_name, landmark, x, y[, z]`, one row per
//!   specimen and landmark, 1-based landmark numbers (`specimen_name` optional);
//! - sliders (curves): `before, slide, after`, one row per sliding
//!   semilandmark, whose tangent runs from `before` to `after` (geomorph's
//!   `curves` matrix);
//! - surfaces: one column `landmark` listing surface semilandmarks;
//! - groups: a `specimen` (or `subject`) column plus any number of factor /
//!   covariate columns.
//!
//! Parsers take text (plus the file name for messages); [`read_landmarks`] and
//! friends are the thin file-reading wrappers. Errors name the file, the row
//! or specimen, and the problem.

use super::{Config, ShapeError, ShapeResult};
use crate::io::{FileError, FileResult, Problem};
use std::collections::HashMap;
use std::path::Path;

/// Configurations of n specimens, each p landmarks × k coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkSet {
    /// Specimen keys as written in the file (`specimen` column), used to join
    /// the groups table.
    pub specimens: Vec<String>,
    /// Display names (`specimen_name` when present, else the key).
    pub names: Vec<String>,
    /// The configurations (rows = landmarks, columns = x, y(, z)).
    pub configs: Vec<Config>,
}

impl LandmarkSet {
    /// Validated constructor: equal p and k for every specimen, k ∈ {2, 3},
    /// finite coordinates, at least one specimen.
    pub fn new(
        specimens: Vec<String>,
        names: Vec<String>,
        configs: Vec<Config>,
    ) -> ShapeResult<Self> {
        if configs.is_empty() {
            return Err(ShapeError::TooFewSpecimens {
                what: "a landmark set",
                needed: 1,
                found: 0,
            });
        }
        if specimens.len() != configs.len() || names.len() != configs.len() {
            return Err(ShapeError::Params(
                "specimen keys, names and configurations differ in number".into(),
            ));
        }
        let (p, k) = configs[0].shape();
        if k != 2 && k != 3 {
            return Err(ShapeError::Dimension(k));
        }
        for (c, name) in configs.iter().zip(&names) {
            if c.shape() != (p, k) {
                return Err(ShapeError::PointCount {
                    specimen: name.clone(),
                    found_p: c.nrows(),
                    found_k: c.ncols(),
                    p,
                    k,
                });
            }
            for (j, row) in c.row_iter().enumerate() {
                if row.iter().any(|v| !v.is_finite()) {
                    return Err(ShapeError::NonFinite {
                        specimen: name.clone(),
                        landmark: j + 1,
                    });
                }
            }
        }
        Ok(Self {
            specimens,
            names,
            configs,
        })
    }

    /// Number of specimens.
    pub fn n(&self) -> usize {
        self.configs.len()
    }
    /// Number of landmarks.
    pub fn p(&self) -> usize {
        self.configs[0].nrows()
    }
    /// Number of dimensions (2 or 3).
    pub fn k(&self) -> usize {
        self.configs[0].ncols()
    }

    /// The sub-configurations of the given 0-based landmarks.
    pub fn select(&self, landmarks: &[usize]) -> ShapeResult<Self> {
        let p = self.p();
        if let Some(&bad) = landmarks.iter().find(|&&l| l >= p) {
            return Err(ShapeError::Params(format!(
                "landmark {} does not exist (p = {p})",
                bad + 1
            )));
        }
        let configs = self
            .configs
            .iter()
            .map(|c| c.select_rows(landmarks.iter()))
            .collect();
        Self::new(self.specimens.clone(), self.names.clone(), configs)
    }
}

/// One sliding semilandmark: 0-based indices of the point that slides and of
/// the two points defining its tangent (from `before` to `after`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slider {
    /// Tangent start.
    pub before: usize,
    /// The sliding point.
    pub slide: usize,
    /// Tangent end.
    pub after: usize,
}

/// Semilandmark definitions: curve sliders and surface points (0-based).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Sliders {
    /// Curve sliders (geomorph `curves`).
    pub curves: Vec<Slider>,
    /// Surface semilandmarks (geomorph `surfaces`), 3-D only.
    pub surfaces: Vec<usize>,
    /// Planar groups (3-D only; empty = one bending energy of the whole
    /// configuration). When given, the bending energy is the sum over the
    /// groups of the 2-D thin-plate-spline energy over each group's (x, z)
    /// reference positions — the per-slice energy of the nasal
    /// configuration, whose points lie in coronal planes y = const — and
    /// every sliding point must belong to one group
    /// ([`crate::shape::sliding`]).
    pub planes: Vec<Vec<usize>>,
}

impl Sliders {
    /// True when nothing slides.
    pub fn is_empty(&self) -> bool {
        self.curves.is_empty() && self.surfaces.is_empty()
    }

    /// Checks every index against p landmarks and k dimensions: indices exist,
    /// a slider differs from its tangent points, no point slides twice along a
    /// curve, surfaces only in 3-D.
    pub fn validate(&self, p: usize, k: usize) -> ShapeResult<()> {
        let mut seen: HashMap<usize, usize> = HashMap::new();
        for (i, s) in self.curves.iter().enumerate() {
            let row = i + 1;
            for (what, l) in [("before", s.before), ("slide", s.slide), ("after", s.after)] {
                if l >= p {
                    return Err(ShapeError::Slider {
                        row,
                        message: format!(
                            "`{what}` names landmark {}, but the configurations have {p} landmarks",
                            l + 1
                        ),
                    });
                }
            }
            if s.before == s.after {
                return Err(ShapeError::Slider {
                    row,
                    message: format!(
                        "`before` and `after` are the same landmark {}; the tangent is undefined",
                        s.before + 1
                    ),
                });
            }
            if s.slide == s.before || s.slide == s.after {
                return Err(ShapeError::Slider {
                    row,
                    message: format!(
                        "landmark {} slides along a tangent through itself",
                        s.slide + 1
                    ),
                });
            }
            if let Some(prev) = seen.insert(s.slide, row) {
                return Err(ShapeError::Slider {
                    row,
                    message: format!("landmark {} already slides in row {prev}", s.slide + 1),
                });
            }
        }
        if !self.planes.is_empty() {
            if k != 3 {
                return Err(ShapeError::Params(
                    "planar bending-energy groups need 3-D coordinates".into(),
                ));
            }
            let mut group = vec![usize::MAX; p];
            for (g, pts) in self.planes.iter().enumerate() {
                for &l in pts {
                    if l >= p || group[l] != usize::MAX {
                        return Err(ShapeError::Params(format!(
                            "planar group {}: landmark {} is out of range or in two groups",
                            g + 1,
                            l + 1
                        )));
                    }
                    group[l] = g;
                }
            }
            if !self.surfaces.is_empty() {
                return Err(ShapeError::Params(
                    "planar groups slide along curves only, not on surfaces".into(),
                ));
            }
            for (i, s) in self.curves.iter().enumerate() {
                let g = group[s.slide];
                if g == usize::MAX || group[s.before] != g || group[s.after] != g {
                    return Err(ShapeError::Slider {
                        row: i + 1,
                        message: format!(
                            "landmark {} and its tangent points must lie in one planar group",
                            s.slide + 1
                        ),
                    });
                }
            }
        }
        if !self.surfaces.is_empty() && k != 3 {
            return Err(ShapeError::Params(
                "surface semilandmarks need 3-D coordinates".into(),
            ));
        }
        for (i, &l) in self.surfaces.iter().enumerate() {
            if l >= p {
                return Err(ShapeError::Slider {
                    row: i + 1,
                    message: format!(
                        "surface point names landmark {}, but the configurations have {p} landmarks",
                        l + 1
                    ),
                });
            }
        }
        Ok(())
    }
}

/// A table of per-specimen variables keyed by specimen (text values; numeric
/// columns are recognised where needed).
#[derive(Debug, Clone, PartialEq)]
pub struct Groups {
    /// Column names other than `specimen`, in file order.
    pub columns: Vec<String>,
    /// Specimen key → values (same order as `columns`).
    pub rows: HashMap<String, Vec<String>>,
}

impl Groups {
    /// The values of `column` for the given specimens, in their order.
    pub fn column_for(&self, column: &str, specimens: &[String]) -> ShapeResult<Vec<String>> {
        let j = self
            .columns
            .iter()
            .position(|c| c == column)
            .ok_or_else(|| ShapeError::UnknownTerm {
                term: column.to_string(),
                columns: self.columns.join(", "),
            })?;
        specimens
            .iter()
            .map(|s| {
                self.rows
                    .get(s)
                    .map(|r| r[j].clone())
                    .ok_or_else(|| ShapeError::MissingGroup(s.clone()))
            })
            .collect()
    }
}

/// Splits one CSV line (commas; double-quoted fields with `""` escapes).
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur).trim().to_string()),
            _ => cur.push(c),
        }
    }
    out.push(cur.trim().to_string());
    out
}

/// A parsed CSV: header and (1-based line number, fields) rows.
pub type Csv = (Vec<String>, Vec<(usize, Vec<String>)>);

/// A specimen's rows while parsing: display name and (landmark, line, coordinates).
type SpecimenRows = (String, Vec<(usize, usize, Vec<f64>)>);

/// Header + rows of a CSV text; blank lines skipped; every row must have as
/// many fields as the header.
pub fn parse_csv(text: &str, path: &Path) -> FileResult<Csv> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, head) = lines
        .next()
        .ok_or_else(|| FileError::new(path, Problem::Content("the file is empty".into())))?;
    let header: Vec<String> = split_csv(head.trim_start_matches('\u{feff}'));
    let mut rows = Vec::new();
    for (i, l) in lines {
        let f = split_csv(l);
        if f.len() != header.len() {
            return Err(FileError::new(
                path,
                Problem::Content(format!(
                    "line {}: {} fields, the header has {}",
                    i + 1,
                    f.len(),
                    header.len()
                )),
            ));
        }
        rows.push((i + 1, f));
    }
    Ok((header, rows))
}

fn column(header: &[String], name: &str, path: &Path) -> FileResult<usize> {
    header.iter().position(|h| h == name).ok_or_else(|| {
        FileError::new(
            path,
            Problem::Field {
                field: name.into(),
                message: format!("missing column (header: {})", header.join(",")),
            },
        )
    })
}

fn content(path: &Path, line: usize, msg: String) -> FileError {
    FileError::new(path, Problem::Content(format!("line {line}: {msg}")))
}

fn parse_index(s: &str, what: &str, path: &Path, line: usize) -> FileResult<usize> {
    match s.parse::<f64>() {
        Ok(v) if v >= 1.0 && v.fract() == 0.0 && v < 1e9 => Ok(v as usize),
        _ => Err(content(
            path,
            line,
            format!("`{what}` must be a landmark number ≥ 1, got `{s}`"),
        )),
    }
}

/// Parses a landmark table (see the module docs). Specimens keep their order
/// of first appearance; within a specimen, landmarks are ordered by number and
/// must be exactly 1..p.
pub fn parse_landmarks(text: &str, path: &Path) -> FileResult<LandmarkSet> {
    let (header, rows) = parse_csv(text, path)?;
    let c_spec = column(&header, "specimen", path)?;
    let c_name = header.iter().position(|h| h == "specimen_name");
    let c_lm = column(&header, "landmark", path)?;
    let c_x = column(&header, "x", path)?;
    let c_y = column(&header, "y", path)?;
    let c_z = header.iter().position(|h| h == "z");
    let k = if c_z.is_some() { 3 } else { 2 };
    let coord_cols: Vec<usize> = [Some(c_x), Some(c_y), c_z].into_iter().flatten().collect();

    let mut order: Vec<String> = Vec::new();
    let mut by_spec: HashMap<String, SpecimenRows> = HashMap::new();
    for (line, f) in &rows {
        let key = f[c_spec].clone();
        if key.is_empty() {
            return Err(content(path, *line, "empty `specimen`".into()));
        }
        let name = c_name.map_or_else(|| key.clone(), |c| f[c].clone());
        let lm = parse_index(&f[c_lm], "landmark", path, *line)?;
        let mut xyz = Vec::with_capacity(k);
        for (&c, axis) in coord_cols.iter().zip(["x", "y", "z"]) {
            let v: f64 = f[c].parse().unwrap_or(f64::NAN);
            if !v.is_finite() {
                return Err(content(
                    path,
                    *line,
                    format!(
                        "specimen `{key}`, landmark {lm}: `{axis}` is `{}`, not a finite number \
                         (missing landmarks must be estimated before the analysis)",
                        f[c]
                    ),
                ));
            }
            xyz.push(v);
        }
        let entry = by_spec.entry(key.clone()).or_insert_with(|| {
            order.push(key.clone());
            (name, Vec::new())
        });
        entry.1.push((lm, *line, xyz));
    }
    if order.is_empty() {
        return Err(FileError::new(
            path,
            Problem::Content("no landmark rows".into()),
        ));
    }
    let mut configs = Vec::with_capacity(order.len());
    let mut names = Vec::with_capacity(order.len());
    let mut first_p = None;
    for key in &order {
        let (name, mut pts) = by_spec.remove(key).expect("key recorded");
        pts.sort_by_key(|(lm, line, _)| (*lm, *line));
        for (j, (lm, line, _)) in pts.iter().enumerate() {
            if *lm != j + 1 {
                let msg = if *lm < j + 1 {
                    format!("specimen `{key}` lists landmark {lm} twice")
                } else {
                    format!("specimen `{key}` has no landmark {}", j + 1)
                };
                return Err(content(path, *line, msg));
            }
        }
        let p = pts.len();
        match first_p {
            None => first_p = Some((p, key.clone())),
            Some((p0, ref k0)) if p0 != p => {
                return Err(FileError::new(
                    path,
                    Problem::Content(format!(
                        "specimen `{key}` has {p} landmarks but specimen `{k0}` has {p0}; \
                         every configuration needs the same landmarks"
                    )),
                ));
            }
            _ => {}
        }
        let m = Config::from_fn(p, k, |i, d| pts[i].2[d]);
        configs.push(m);
        names.push(name);
    }
    LandmarkSet::new(order, names, configs)
        .map_err(|e| FileError::new(path, Problem::Content(e.to_string())))
}

/// Parses a slider table `before, slide, after` (1-based) into 0-based curve
/// sliders. Index checks against the landmarks are [`Sliders::validate`]'s job.
pub fn parse_curves(text: &str, path: &Path) -> FileResult<Vec<Slider>> {
    let (header, rows) = parse_csv(text, path)?;
    let cb = column(&header, "before", path)?;
    let cs = column(&header, "slide", path)?;
    let ca = column(&header, "after", path)?;
    rows.iter()
        .map(|(line, f)| {
            Ok(Slider {
                before: parse_index(&f[cb], "before", path, *line)? - 1,
                slide: parse_index(&f[cs], "slide", path, *line)? - 1,
                after: parse_index(&f[ca], "after", path, *line)? - 1,
            })
        })
        .collect()
}

/// Parses a surface table (one column `landmark`, 1-based) into 0-based indices.
pub fn parse_surfaces(text: &str, path: &Path) -> FileResult<Vec<usize>> {
    let (header, rows) = parse_csv(text, path)?;
    let c = column(&header, "landmark", path)?;
    rows.iter()
        .map(|(line, f)| Ok(parse_index(&f[c], "landmark", path, *line)? - 1))
        .collect()
}

/// Parses a groups table keyed by `specimen`.
pub fn parse_groups(text: &str, path: &Path) -> FileResult<Groups> {
    let (header, rows) = parse_csv(text, path)?;
    // `specimen` (geomorph layout) or `subject` (the output contract's
    // subjects.csv)
    let c_spec = column(&header, "specimen", path)
        .or_else(|e| header.iter().position(|h| h == "subject").ok_or(e))?;
    let columns: Vec<String> = header
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != c_spec)
        .map(|(_, h)| h.clone())
        .collect();
    let mut map = HashMap::new();
    for (line, f) in rows {
        let key = f[c_spec].clone();
        let vals: Vec<String> = f
            .iter()
            .enumerate()
            .filter(|&(i, _)| i != c_spec)
            .map(|(_, v)| v.clone())
            .collect();
        if map.insert(key.clone(), vals).is_some() {
            return Err(content(
                path,
                line,
                format!("specimen `{key}` appears twice"),
            ));
        }
    }
    Ok(Groups { columns, rows: map })
}

fn read_text(path: &Path) -> FileResult<String> {
    std::fs::read_to_string(path).map_err(|e| FileError::new(path, Problem::Io(e)))
}

/// Reads a landmark CSV file.
pub fn read_landmarks(path: &Path) -> FileResult<LandmarkSet> {
    parse_landmarks(&read_text(path)?, path)
}
/// Reads a slider (curves) CSV file.
pub fn read_curves(path: &Path) -> FileResult<Vec<Slider>> {
    parse_curves(&read_text(path)?, path)
}
/// Reads a surface semilandmark CSV file.
pub fn read_surfaces(path: &Path) -> FileResult<Vec<usize>> {
    parse_surfaces(&read_text(path)?, path)
}
/// Reads a groups CSV file.
pub fn read_groups(path: &Path) -> FileResult<Groups> {
    parse_groups(&read_text(path)?, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("t.csv")
    }

    #[test]
    fn parses_2d_and_3d_and_orders_landmarks() {
        let t = "specimen,specimen_name,landmark,x,y\n1,a,2,3,4\n1,a,1,1,2\n2,b,1,5,6\n2,b,2,7,8\n";
        let s = parse_landmarks(t, p()).unwrap();
        assert_eq!((s.n(), s.p(), s.k()), (2, 2, 2));
        assert_eq!(s.configs[0][(0, 0)], 1.0);
        assert_eq!(s.configs[0][(1, 1)], 4.0);
        assert_eq!(s.names, vec!["a", "b"]);
        let t3 = "specimen,landmark,x,y,z\n7,1,1,2,3\n7,2,4,5,6\n";
        let s3 = parse_landmarks(t3, p()).unwrap();
        assert_eq!((s3.p(), s3.k()), (2, 3));
        assert_eq!(s3.names, vec!["7"]);
    }

    #[test]
    fn unequal_point_counts_nan_and_gaps_are_errors_naming_the_file() {
        let t = "specimen,landmark,x,y\n1,1,0,0\n1,2,1,0\n2,1,0,0\n";
        let e = parse_landmarks(t, p()).unwrap_err().to_string();
        assert!(
            e.contains("t.csv") && e.contains("specimen `2` has 1 landmarks"),
            "{e}"
        );
        let t = "specimen,landmark,x,y\n1,1,0,NA\n";
        let e = parse_landmarks(t, p()).unwrap_err().to_string();
        assert!(e.contains("`y` is `NA`"), "{e}");
        let t = "specimen,landmark,x,y\n1,1,0,0\n1,3,1,0\n";
        let e = parse_landmarks(t, p()).unwrap_err().to_string();
        assert!(e.contains("no landmark 2"), "{e}");
    }

    #[test]
    fn sliders_naming_missing_landmarks_are_rejected() {
        let c = parse_curves("before,slide,after\n1,2,3\n2,3,9\n", p()).unwrap();
        let s = Sliders {
            curves: c,
            surfaces: vec![],
            planes: vec![],
        };
        let e = s.validate(5, 2).unwrap_err().to_string();
        assert!(e.contains("row 2") && e.contains("landmark 9"), "{e}");
        assert!(s.validate(9, 2).is_ok());
    }

    #[test]
    fn groups_join_by_specimen() {
        let g = parse_groups("specimen,species\n1,A\n2,B\n", p()).unwrap();
        let v = g.column_for("species", &["2".into(), "1".into()]).unwrap();
        assert_eq!(v, vec!["B", "A"]);
        assert!(matches!(
            g.column_for("site", &["1".into()]),
            Err(ShapeError::UnknownTerm { .. })
        ));
        assert!(matches!(
            g.column_for("species", &["3".into()]),
            Err(ShapeError::MissingGroup(_))
        ));
    }
}
