//! Study files (`analyses/*.toml`) and the quick study built from a glob.
//!
//! A study names its subjects (one scan, label map or mesh each, an optional
//! landmark file, covariates), says what kind of input they are, and may
//! override any stage's parameters; everything not given takes the paper's
//! defaults (ARCHITECTURE.md, *Parameters have the paper's defaults*).
//!
//! ```toml
//! name = "septum"
//! seed = 42
//! groups = "groups.csv"          # optional: `subject` column + one column per covariate
//!
//! [input]
//! kind = "labels"                # labels | ct | mesh
//! labels = [3, 4, 5]             # right cavity, left cavity, nasopharynx (kind = labels)
//! # hu_threshold = -400          # kind = ct
//! # ams = "bone"                 # kind = ct: AMS from bone (default) or "floor" (the label surrogate)
//! # drop_sinuses = false         # kind = ct: true drops the paranasal sinuses from the mask
//! # atlas = ["ref/P007_seg.nrrd"] # kind = ct, drop_sinuses: reference label maps of other people;
//! # atlas_min_subjects = 3        #   air where fewer of them reach is dropped (align::atlas)
//!
//! [[subjects]]
//! file = "data/P001_seg.nrrd"    # id = file name up to its first `_` or `.` → P001
//! landmarks = "data/P001.mrk.json"
//! covariates = { group = "deviated", sex = "F", age = 34 }
//!
//! [[subjects]]
//! id = "P002"
//! files = ["data/P002_ct.nii.gz"]
//!
//! [register]
//! lambdas = [0.1, 1.0, 10.0]
//! ```
//!
//! Parsing is strict: an unknown key anywhere is an error naming the key and
//! its line; a missing subject file, a label list that is not three distinct
//! positive numbers, an option of another input kind, a duplicate subject id
//! or an out-of-range parameter are errors naming the study file, the line and
//! the problem. Relative paths are relative to the study file's folder.
//!
//! The per-stage tables below hold the parameters ARCHITECTURE.md names; each
//! stage module will own its `Params` (these structs are the study-file
//! schema until then, and the stage owners extend them).

use crate::io::RasterFormat;
use crate::io::error::{FileError, Problem};
use crate::io::mesh::MeshFormat;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use thiserror::Error;
use toml::Spanned;

/// Why a study could not be built.
#[derive(Debug, Error)]
pub enum StudyError {
    /// A problem in the study file, a groups file or a subject file (named).
    #[error(transparent)]
    File(#[from] FileError),
    /// A problem with a command-line option of the quick form.
    #[error("{option}: {message}")]
    Argument {
        /// The option, e.g. `--labels`.
        option: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// A parameter out of range (returned by every `validate()`).
#[derive(Debug, Clone, PartialEq, Error)]
#[error("`{section}.{field}`: {message}")]
pub struct ParamError {
    /// Study-file section, e.g. `prep`.
    pub section: &'static str,
    /// Field name.
    pub field: &'static str,
    /// What was expected.
    pub message: String,
}

fn check(
    ok: bool,
    section: &'static str,
    field: &'static str,
    msg: &str,
) -> Result<(), ParamError> {
    if ok {
        Ok(())
    } else {
        Err(ParamError {
            section,
            field,
            message: msg.to_string(),
        })
    }
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// Label numbers of a label map: right cavity, left cavity, nasopharynx,
/// and optionally the right and left maxillary sinus (evidence for the side
/// check only; `labels = [3, 4, 5, 1, 2]` for NasalSeg).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct LabelNumbers {
    /// Right nasal cavity.
    pub right: i32,
    /// Left nasal cavity.
    pub left: i32,
    /// Nasopharynx.
    pub nasopharynx: i32,
    /// Right and left maxillary sinus, when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sinuses: Option<[i32; 2]>,
}

impl Default for LabelNumbers {
    /// NasalSeg's numbering: 3, 4, 5.
    fn default() -> Self {
        Self {
            right: 3,
            left: 4,
            nasopharynx: 5,
            sinuses: None,
        }
    }
}

impl LabelNumbers {
    /// From a list, which must hold three (or five, with the sinuses)
    /// distinct positive integers.
    pub fn from_list(v: &[i64]) -> Result<Self, String> {
        if v.len() != 3 && v.len() != 5 {
            return Err(format!(
                "the label list must be three numbers (right cavity, left cavity, nasopharynx), or five with the right and left maxillary sinus, got {} ({:?})",
                v.len(),
                v
            ));
        }
        for &x in v {
            if x < 1 || x > i64::from(i32::MAX) {
                return Err(format!(
                    "label {x} out of range (labels are positive integers; 0 is background)"
                ));
            }
        }
        for (i, a) in v.iter().enumerate() {
            if v[..i].contains(a) {
                return Err(format!("the labels must differ, got {v:?}"));
            }
        }
        Ok(Self {
            right: v[0] as i32,
            left: v[1] as i32,
            nasopharynx: v[2] as i32,
            sinuses: (v.len() == 5).then(|| [v[3] as i32, v[4] as i32]),
        })
    }

    /// Parses `"3,4,5"` (the `--labels` option).
    pub fn parse(s: &str) -> Result<Self, String> {
        let v = s
            .split(',')
            .map(|t| {
                t.trim().parse::<i64>().map_err(|_| {
                    format!(
                        "`{}` is not an integer label (expected e.g. 3,4,5)",
                        t.trim()
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Self::from_list(&v)
    }
}

/// Default HU threshold separating air from tissue in CT.
pub const DEFAULT_HU_THRESHOLD: f64 = -400.0;

/// What the subjects' files are.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum InputKind {
    /// Label maps with these label numbers.
    Labels {
        /// Right, left, nasopharynx label numbers.
        labels: LabelNumbers,
    },
    /// CT volumes in HU, air below the threshold.
    Ct {
        /// Air/tissue threshold in HU.
        hu_threshold: f64,
        /// Where the AMS comes from (`ams = "bone"` default, or `"floor"`).
        ams: crate::align::ct::CtAms,
        /// `drop_sinuses = true`: drop the paranasal sinuses from the mask
        /// ([`crate::prep::mask::drop_chambers`]); default false (the
        /// paper's mask, sinuses with open ostia stay in). Not serialised
        /// when false, so the cache keys of existing CT studies stay.
        #[serde(skip_serializing_if = "std::ops::Not::not")]
        drop_sinuses: bool,
        /// `atlas = [...]`: the occupancy atlas of these reference label
        /// maps limits the mask ([`crate::align::atlas`]); not serialised
        /// when absent, so the cache keys of other CT studies stay.
        #[serde(skip_serializing_if = "Option::is_none")]
        atlas: Option<AtlasSpec>,
    },
    /// Surface meshes of the airway.
    Mesh,
}

/// The reference label maps of a CT study's occupancy atlas
/// ([`crate::align::atlas`]) and how many of them must reach a place for
/// the CT's air there to stay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AtlasSpec {
    /// Reference label maps (labels 3, 4, 5: NasalSeg's numbering), resolved.
    pub files: Vec<PathBuf>,
    /// Fewest references that must hold airway in a bin
    /// (default [`crate::align::atlas::ATLAS_MIN_SUBJECTS`]).
    pub min_subjects: u16,
}

/// The input kind's name (the `kind` key and `--kind` option).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KindName {
    /// `labels`
    Labels,
    /// `ct`
    Ct,
    /// `mesh`
    Mesh,
}

impl std::str::FromStr for KindName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "labels" => Ok(Self::Labels),
            "ct" => Ok(Self::Ct),
            "mesh" => Ok(Self::Mesh),
            o => Err(format!(
                "unknown input kind `{o}` (expected labels, ct or mesh)"
            )),
        }
    }
}

/// A covariate value: a number or a text (factor level).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Covariate {
    /// A number (age, …).
    Number(f64),
    /// A factor level (group, sex, …).
    Text(String),
}

impl Covariate {
    /// From a CSV cell: a finite number if it parses as one, else text.
    pub fn from_cell(s: &str) -> Self {
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() => Self::Number(v),
            _ => Self::Text(s.to_string()),
        }
    }
}

/// One subject of a study.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Subject {
    /// Subject id (given, or the first file's name up to its first `_` or `.`).
    pub id: String,
    /// The subject's input files (resolved paths).
    pub files: Vec<PathBuf>,
    /// Landmark file, if any (resolved path).
    pub landmarks: Option<PathBuf>,
    /// Covariates by name.
    pub covariates: BTreeMap<String, Covariate>,
}

/// `[prep]`: airway masks from CT or labels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PrepParams {
    /// Radius of the morphological opening that separates external air, mm (paper: r = 10 mm).
    pub opening_radius_mm: f64,
    /// Erosion before the opening, mm.
    pub erosion_mm: f64,
    /// CT air/tissue threshold, HU (the same value as `[input] hu_threshold`).
    pub hu_threshold: f64,
}
impl Default for PrepParams {
    fn default() -> Self {
        Self {
            opening_radius_mm: 10.0,
            erosion_mm: 2.0,
            hu_threshold: DEFAULT_HU_THRESHOLD,
        }
    }
}
impl PrepParams {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), ParamError> {
        check(
            positive(self.opening_radius_mm),
            "prep",
            "opening_radius_mm",
            "must be a positive length",
        )?;
        check(
            self.erosion_mm.is_finite() && self.erosion_mm >= 0.0,
            "prep",
            "erosion_mm",
            "must be ≥ 0",
        )?;
        check(
            self.hu_threshold.is_finite(),
            "prep",
            "hu_threshold",
            "must be a finite HU value",
        )
    }
}

/// `[align]`: the AMS–choana frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AlignParams {
    /// AMS–choana distance of the normalised frame, mm (paper: 60 mm).
    pub ams_choana_mm: f64,
}
impl Default for AlignParams {
    fn default() -> Self {
        Self {
            ams_choana_mm: 60.0,
        }
    }
}
impl AlignParams {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), ParamError> {
        check(
            positive(self.ams_choana_mm),
            "align",
            "ams_choana_mm",
            "must be a positive length",
        )
    }
}

pub use crate::average::AverageParams;
pub use crate::register::RegisterParams;
pub use crate::skeleton::SkeletonParams;
pub use crate::slice::SliceParams;
pub use crate::template::TemplateParams;

/// Compatibility modes of the shape statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapeCompat {
    /// Reproduce geomorph's defaults exactly.
    Geomorph,
}

/// `[shape]`: Procrustes statistics.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShapeParams {
    /// `geomorph` to reproduce geomorph's defaults; absent = fully converged.
    pub compat: Option<ShapeCompat>,
    /// Model formula, e.g. `shape ~ group * sex`.
    pub formula: Option<String>,
}
impl ShapeParams {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), ParamError> {
        match &self.formula {
            Some(f) => check(
                f.contains('~'),
                "shape",
                "formula",
                "must look like `shape ~ term + …`",
            ),
            None => Ok(()),
        }
    }
}

/// `[csa]`: the CSA stage.
pub use crate::csa::CsaParams;

/// `[surface]`: the CFD surface (cut planes, smoothing).
pub use crate::surface::SurfaceParams;

/// Every stage's parameters.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StageParams {
    /// `[prep]`
    pub prep: PrepParams,
    /// `[align]`
    pub align: AlignParams,
    /// `[slice]`
    pub slice: SliceParams,
    /// `[skeleton]`
    pub skeleton: SkeletonParams,
    /// `[template]`
    pub template: TemplateParams,
    /// `[register]`
    pub register: RegisterParams,
    /// `[average]`
    pub average: AverageParams,
    /// `[shape]`
    pub shape: ShapeParams,
    /// `[csa]`
    pub csa: CsaParams,
    /// `[surface]`
    pub surface: SurfaceParams,
}

impl StageParams {
    /// Validates every section.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.prep.validate()?;
        self.align.validate()?;
        self.slice.validate().map_err(|e| match e {
            crate::slice::SliceError::Param { field, message } => ParamError {
                section: "slice",
                field,
                message,
            },
            other => ParamError {
                section: "slice",
                field: "",
                message: other.to_string(),
            },
        })?;
        self.skeleton.validate().map_err(|e| match e {
            crate::skeleton::SkeletonError::InvalidParam { field, message } => ParamError {
                section: "skeleton",
                field,
                message,
            },
            other => ParamError {
                section: "skeleton",
                field: "",
                message: other.to_string(),
            },
        })?;
        self.template.validate()?;
        self.register.validate()?;
        self.average.validate()?;
        self.csa.validate().map_err(|e| match e {
            crate::csa::CsaError::Param { field, problem } => ParamError {
                section: "csa",
                field,
                message: problem,
            },
            other => ParamError {
                section: "csa",
                field: "",
                message: other.to_string(),
            },
        })?;
        self.shape.validate()?;
        self.surface.validate().map_err(|e| match e {
            crate::surface::SurfaceError::Param { field, message } => ParamError {
                section: "surface",
                field,
                message,
            },
            other => ParamError {
                section: "surface",
                field: "",
                message: other.to_string(),
            },
        })
    }
}

/// A study: subjects, their input kind, the parameters of every stage.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Study {
    /// Study name (the output goes to `reports/<name>/`).
    pub name: String,
    /// Seed of every random step.
    pub seed: u64,
    /// The study file, when there is one.
    pub source: Option<PathBuf>,
    /// What the subjects' files are.
    pub input: InputKind,
    /// The subjects, in file order.
    pub subjects: Vec<Subject>,
    /// Every stage's parameters.
    pub params: StageParams,
}

// ---------------------------------------------------------------- the file schema

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyToml {
    name: Spanned<String>,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    description: Option<String>,
    groups: Option<Spanned<String>>,
    input: Spanned<InputToml>,
    subjects: Spanned<Vec<Spanned<SubjectToml>>>,
    prep: Option<Spanned<PrepParams>>,
    align: Option<Spanned<AlignParams>>,
    slice: Option<Spanned<SliceParams>>,
    skeleton: Option<Spanned<SkeletonParams>>,
    template: Option<Spanned<TemplateParams>>,
    register: Option<Spanned<RegisterParams>>,
    average: Option<Spanned<AverageParams>>,
    shape: Option<Spanned<ShapeParams>>,
    csa: Option<Spanned<CsaParams>>,
    surface: Option<Spanned<SurfaceParams>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InputToml {
    kind: KindName,
    labels: Option<Spanned<Vec<i64>>>,
    hu_threshold: Option<Spanned<f64>>,
    ams: Option<Spanned<crate::align::ct::CtAms>>,
    drop_sinuses: Option<Spanned<bool>>,
    atlas: Option<Spanned<Vec<String>>>,
    atlas_min_subjects: Option<Spanned<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SubjectToml {
    id: Option<Spanned<String>>,
    file: Option<Spanned<String>>,
    files: Option<Spanned<Vec<String>>>,
    landmarks: Option<Spanned<String>>,
    #[serde(default)]
    covariates: BTreeMap<String, Covariate>,
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text.as_bytes()[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let col = offset
        - before
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |p| p + 1)
        + 1;
    (line, col)
}

struct Ctx<'a> {
    path: &'a Path,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, span: Range<usize>, message: impl std::fmt::Display) -> StudyError {
        let (line, col) = line_col(self.text, span.start);
        StudyError::File(FileError::new(
            self.path,
            Problem::Content(format!("line {line}, column {col}: {message}")),
        ))
    }
}

/// The subject id a file name implies: up to its first `_` or `.`.
pub fn subject_id_from_path(path: &Path) -> Option<String> {
    let name = path.file_name()?.to_string_lossy();
    let id = name.split(['_', '.']).next().unwrap_or("");
    (!id.is_empty()).then(|| id.to_string())
}

fn check_kind(kind: KindName, file: &Path) -> Result<(), String> {
    let ok = match kind {
        KindName::Labels | KindName::Ct => RasterFormat::from_path(file).is_some(),
        KindName::Mesh => MeshFormat::from_path(file).is_some(),
    };
    if ok {
        return Ok(());
    }
    Err(match kind {
        KindName::Mesh => format!(
            "`{}` is not a mesh file (.stl, .obj, .ply, .gltf, .glb) but the input kind is mesh",
            file.display()
        ),
        _ => format!(
            "`{}` is not a volume file (.nrrd, .nhdr, .nii, .nii.gz) but the input kind is {}",
            file.display(),
            if kind == KindName::Ct { "ct" } else { "labels" }
        ),
    })
}

impl Study {
    /// Reads and validates a study file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, StudyError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| FileError::new(path, e))?;
        let base = path.parent().unwrap_or(Path::new(""));
        Self::from_toml(&text, path, base)
    }

    /// Parses study-file text; `path` names it in errors, relative paths are
    /// resolved against `base`.
    pub fn from_toml(text: &str, path: &Path, base: &Path) -> Result<Self, StudyError> {
        let cx = Ctx { path, text };
        if let Ok(table) = toml::from_str::<toml::Table>(text)
            && table.contains_key("generator")
        {
            let at = text.find("[generator]").unwrap_or(0);
            return Err(cx.err(
                at..at + "[generator]".len(),
                "`[generator]` (a synthetic cohort made on the fly) is read only by \
                 `rhinomorph demo`, which embeds analyses/demo.toml; for `run`, `export` \
                 and the other study commands write the cohort with `rhinomorph phantom \
                 --out DIR --groups SPEC` and run `rhinomorph run --inputs 'DIR/*_seg.nrrd' \
                 --kind labels --groups DIR/groups.csv`, or list the files as [[subjects]]",
            ));
        }
        let doc: StudyToml = toml::from_str(text).map_err(|e| {
            let msg = e.message().trim().to_string();
            match e.span() {
                Some(s) => cx.err(s, msg),
                None => StudyError::File(FileError::new(path, Problem::Content(msg))),
            }
        })?;
        let _ = &doc.description;
        if doc.name.get_ref().trim().is_empty() {
            return Err(cx.err(doc.name.span(), "`name` must not be empty"));
        }
        let resolve = |p: &str| {
            let p = Path::new(p);
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                base.join(p)
            }
        };

        // Parameters.
        let mut params = StageParams::default();
        macro_rules! take {
            ($f:ident) => {
                if let Some(s) = doc.$f {
                    let span = s.span();
                    params.$f = s.into_inner();
                    params.$f.validate().map_err(|e| cx.err(span, e))?;
                }
            };
        }
        let prep_span = doc.prep.as_ref().map(|s| s.span());
        take!(prep);
        take!(align);
        take!(slice);
        take!(skeleton);
        take!(template);
        take!(register);
        take!(average);
        take!(shape);
        if let Some(s) = doc.csa {
            params.csa = s.into_inner();
        }
        if let Some(s) = doc.surface {
            params.surface = s.into_inner();
        }

        // Input kind.

        let input = doc.input.into_inner();
        if input.kind != KindName::Labels {
            if let Some(l) = &input.labels {
                return Err(cx.err(l.span(), "`labels` is only for `kind = \"labels\"`"));
            }
        }
        if input.kind != KindName::Ct {
            if let Some(h) = &input.hu_threshold {
                return Err(cx.err(h.span(), "`hu_threshold` is only for `kind = \"ct\"`"));
            }
            if let Some(a) = &input.ams {
                return Err(cx.err(a.span(), "`ams` is only for `kind = \"ct\"`"));
            }
            if let Some(d) = &input.drop_sinuses {
                return Err(cx.err(d.span(), "`drop_sinuses` is only for `kind = \"ct\"`"));
            }
            if let Some(a) = &input.atlas {
                return Err(cx.err(a.span(), "`atlas` is only for `kind = \"ct\"`"));
            }
        }
        if let (Some(m), None) = (&input.atlas_min_subjects, &input.atlas) {
            return Err(cx.err(m.span(), "`atlas_min_subjects` needs `atlas`"));
        }
        let prep_hu_given = prep_span.is_some()
            && text
                .parse::<toml::Table>()
                .ok()
                .and_then(|t| t.get("prep").and_then(|p| p.get("hu_threshold")).cloned())
                .is_some();
        let kind = match input.kind {
            KindName::Labels => InputKind::Labels {
                labels: match &input.labels {
                    Some(l) => {
                        LabelNumbers::from_list(l.get_ref()).map_err(|m| cx.err(l.span(), m))?
                    }
                    None => LabelNumbers::default(),
                },
            },
            KindName::Ct => {
                let hu = match &input.hu_threshold {
                    Some(h) => {
                        let v = *h.get_ref();
                        if !v.is_finite() {
                            return Err(
                                cx.err(h.span(), "`hu_threshold` must be a finite HU value")
                            );
                        }
                        if prep_hu_given && params.prep.hu_threshold != v {
                            return Err(cx.err(
                                h.span(),
                                format!(
                                    "`hu_threshold` = {v} disagrees with `[prep] hu_threshold` = {}; give it once",
                                    params.prep.hu_threshold
                                ),
                            ));
                        }
                        v
                    }
                    None => params.prep.hu_threshold,
                };
                params.prep.hu_threshold = hu;
                InputKind::Ct {
                    hu_threshold: hu,
                    ams: input.ams.as_ref().map(|a| *a.get_ref()).unwrap_or_default(),
                    drop_sinuses: input.drop_sinuses.as_ref().is_some_and(|d| *d.get_ref()),
                    atlas: match &input.atlas {
                        None => None,
                        Some(a) => {
                            if !input.drop_sinuses.as_ref().is_some_and(|d| *d.get_ref()) {
                                return Err(cx.err(
                                    a.span(),
                                    "`atlas` limits the mask of `drop_sinuses = true`; set it",
                                ));
                            }
                            let files: Vec<PathBuf> =
                                a.get_ref().iter().map(|f| resolve(f)).collect();
                            if files.is_empty() {
                                return Err(cx.err(a.span(), "`atlas` is empty"));
                            }
                            if let Some(f) = files.iter().find(|f| !f.is_file()) {
                                return Err(cx.err(
                                    a.span(),
                                    format!("atlas reference {} does not exist", f.display()),
                                ));
                            }
                            let min = match &input.atlas_min_subjects {
                                None => crate::align::atlas::ATLAS_MIN_SUBJECTS as i64,
                                Some(m) => *m.get_ref(),
                            };
                            if min < 1 || min as usize > files.len() {
                                let span = input
                                    .atlas_min_subjects
                                    .as_ref()
                                    .map_or(a.span(), |m| m.span());
                                return Err(cx.err(
                                    span,
                                    format!(
                                        "`atlas_min_subjects` = {min} must be between 1 and the {} atlas references",
                                        files.len()
                                    ),
                                ));
                            }
                            Some(AtlasSpec {
                                files,
                                min_subjects: min as u16,
                            })
                        }
                    },
                }
            }
            KindName::Mesh => InputKind::Mesh,
        };

        // Subjects.
        let subjects_span = doc.subjects.span();
        let list = doc.subjects.into_inner();
        if list.is_empty() {
            return Err(cx.err(subjects_span, "the study has no subjects"));
        }
        let mut subjects: Vec<Subject> = Vec::with_capacity(list.len());
        let mut id_spans: Vec<Range<usize>> = Vec::new();
        for s in list {
            let span = s.span();
            let s = s.into_inner();
            let (files, fspan): (Vec<String>, Range<usize>) = match (&s.file, &s.files) {
                (Some(f), None) => (vec![f.get_ref().clone()], f.span()),
                (None, Some(f)) if !f.get_ref().is_empty() => (f.get_ref().clone(), f.span()),
                (None, Some(f)) => return Err(cx.err(f.span(), "`files` is empty")),
                (Some(f), Some(_)) => {
                    return Err(cx.err(f.span(), "give either `file` or `files`, not both"));
                }
                (None, None) => {
                    return Err(cx.err(span, "subject without `file` (or `files`)"));
                }
            };
            let files: Vec<PathBuf> = files.iter().map(|f| resolve(f)).collect();
            let (id, ispan) = match &s.id {
                Some(i) if i.get_ref().trim().is_empty() => {
                    return Err(cx.err(i.span(), "`id` must not be empty"));
                }
                Some(i) => (i.get_ref().trim().to_string(), i.span()),
                None => (
                    subject_id_from_path(&files[0]).ok_or_else(|| {
                        cx.err(
                            fspan.clone(),
                            "cannot take a subject id from this file name; give `id`",
                        )
                    })?,
                    fspan.clone(),
                ),
            };
            for f in &files {
                check_kind(input.kind, f)
                    .map_err(|m| cx.err(fspan.clone(), format!("subject `{id}`: {m}")))?;
                if !f.is_file() {
                    return Err(cx.err(
                        fspan.clone(),
                        format!("subject `{id}`: file `{}` does not exist", f.display()),
                    ));
                }
            }
            let landmarks = match &s.landmarks {
                Some(l) => {
                    let p = resolve(l.get_ref());
                    if !p.is_file() {
                        return Err(cx.err(
                            l.span(),
                            format!(
                                "subject `{id}`: landmark file `{}` does not exist",
                                p.display()
                            ),
                        ));
                    }
                    Some(p)
                }
                None => None,
            };
            if let Some(k) = subjects.iter().position(|o| o.id == id) {
                let (line, _) = line_col(text, id_spans[k].start);
                return Err(cx.err(
                    ispan,
                    format!("subject id `{id}` is used twice (first on line {line})"),
                ));
            }
            if let Some(k) = s.covariates.keys().find(|k| is_reserved_column(k)) {
                return Err(cx.err(
                    ispan,
                    format!("subject `{id}`: {}", reserved_column_message(k)),
                ));
            }
            id_spans.push(ispan);
            subjects.push(Subject {
                id,
                files,
                landmarks,
                covariates: s.covariates,
            });
        }
        if let Some(g) = &doc.groups {
            let gpath = resolve(g.get_ref());
            if !gpath.is_file() {
                return Err(cx.err(
                    g.span(),
                    format!("groups file `{}` does not exist", gpath.display()),
                ));
            }
            apply_groups(&mut subjects, &gpath)?;
        }
        Ok(Study {
            name: doc.name.into_inner().trim().to_string(),
            seed: doc.seed,
            source: Some(path.to_path_buf()),
            input: kind,
            subjects,
            params,
        })
    }

    /// The quick form `--inputs 'GLOB' --kind labels|ct|mesh [--labels 3,4,5]
    /// [--groups FILE.csv]`: one subject per matching file (sorted by path),
    /// ids from the file names, default parameters.
    pub fn quick(q: &QuickStudy<'_>) -> Result<Self, StudyError> {
        let arg = |option, message: String| StudyError::Argument { option, message };
        let kind: KindName = q.kind.parse().map_err(|m| arg("--kind", m))?;
        let params = StageParams::default();
        if q.labels.is_some() && kind != KindName::Labels {
            return Err(arg("--labels", "only for --kind labels".into()));
        }
        let input = match kind {
            KindName::Labels => InputKind::Labels {
                labels: match q.labels {
                    Some(s) => LabelNumbers::parse(s).map_err(|m| arg("--labels", m))?,
                    None => LabelNumbers::default(),
                },
            },
            KindName::Ct => InputKind::Ct {
                hu_threshold: params.prep.hu_threshold,
                ams: Default::default(),
                drop_sinuses: false,
                atlas: None,
            },
            KindName::Mesh => InputKind::Mesh,
        };
        let paths = glob::glob(q.inputs)
            .map_err(|e| arg("--inputs", format!("bad pattern `{}`: {e}", q.inputs)))?;
        let mut files: Vec<PathBuf> = Vec::new();
        for p in paths {
            let p = p.map_err(|e| arg("--inputs", e.to_string()))?;
            if p.is_file() {
                files.push(p);
            }
        }
        files.sort();
        if files.is_empty() {
            return Err(arg("--inputs", format!("no file matches `{}`", q.inputs)));
        }
        let mut subjects: Vec<Subject> = Vec::new();
        for f in files {
            check_kind(kind, &f).map_err(|m| arg("--inputs", m))?;
            let id = subject_id_from_path(&f).ok_or_else(|| {
                arg(
                    "--inputs",
                    format!("cannot take a subject id from `{}`", f.display()),
                )
            })?;
            if let Some(o) = subjects.iter().find(|s| s.id == id) {
                return Err(arg(
                    "--inputs",
                    format!(
                        "`{}` and `{}` both give subject id `{id}`; use a study file to name them",
                        o.files[0].display(),
                        f.display()
                    ),
                ));
            }
            subjects.push(Subject {
                id,
                files: vec![f],
                landmarks: None,
                covariates: BTreeMap::new(),
            });
        }
        if let Some(g) = q.groups {
            apply_groups(&mut subjects, g)?;
        }
        params
            .validate()
            .map_err(|e| arg("--params", e.to_string()))?;
        Ok(Study {
            name: q.name.unwrap_or("study").to_string(),
            seed: q.seed,
            source: None,
            input,
            subjects,
            params,
        })
    }
}

/// Options of the quick form (see [`Study::quick`]).
#[derive(Debug, Clone, Default)]
pub struct QuickStudy<'a> {
    /// Glob of the input files (`--inputs`).
    pub inputs: &'a str,
    /// `labels`, `ct` or `mesh` (`--kind`).
    pub kind: &'a str,
    /// `--labels 3,4,5`.
    pub labels: Option<&'a str>,
    /// `--groups FILE.csv`.
    pub groups: Option<&'a Path>,
    /// Study name (default `study`).
    pub name: Option<&'a str>,
    /// Seed (default 0).
    pub seed: u64,
}

/// Columns of `tables/subjects.csv` that a run fills itself: a covariate
/// of the same name would give the table two columns of that name.
pub const RESERVED_COLUMNS: [&str; 5] = [
    "subject",
    "status",
    "reason",
    "ams_choana_mm",
    "scale_factor",
];

fn is_reserved_column(name: &str) -> bool {
    RESERVED_COLUMNS.contains(&name)
}

fn reserved_column_message(name: &str) -> String {
    format!(
        "covariate `{name}` has the name of a column a run writes itself \
         (`tables/subjects.csv`: {}); rename it",
        RESERVED_COLUMNS.join(", ")
    )
}

/// Reads a groups CSV: a `subject` column and one column per covariate
/// (numbers where every cell parses as one, empty cells = missing).
pub fn read_groups_csv(
    path: &Path,
) -> Result<BTreeMap<String, BTreeMap<String, Covariate>>, FileError> {
    let fe = |m: String| FileError::new(path, Problem::Content(m));
    let bytes = std::fs::read(path).map_err(|e| FileError::new(path, e))?;
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(bytes.as_slice());
    let headers = rdr
        .headers()
        .map_err(|e| fe(format!("CSV header: {e}")))?
        .clone();
    let si = headers.iter().position(|h| h == "subject").ok_or_else(|| {
        fe(format!(
            "no `subject` column (found {})",
            headers.iter().collect::<Vec<_>>().join(",")
        ))
    })?;
    if let Some(h) = headers
        .iter()
        .enumerate()
        .find(|&(k, h)| k != si && is_reserved_column(h))
        .map(|(_, h)| h)
    {
        return Err(fe(format!("column `{h}`: {}", reserved_column_message(h))));
    }
    let mut out: BTreeMap<String, BTreeMap<String, Covariate>> = BTreeMap::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| fe(format!("CSV: {e}")))?;
        let line = rec.position().map_or(0, |p| p.line());
        let id = rec.get(si).unwrap_or("").to_string();
        if id.is_empty() {
            return Err(fe(format!("line {line}: empty `subject`")));
        }
        let mut cov = BTreeMap::new();
        for (k, h) in headers.iter().enumerate() {
            if k == si {
                continue;
            }
            if let Some(v) = rec.get(k).filter(|v| !v.is_empty()) {
                cov.insert(h.to_string(), Covariate::from_cell(v));
            }
        }
        if out.insert(id.clone(), cov).is_some() {
            return Err(fe(format!("line {line}: subject `{id}` appears twice")));
        }
    }
    Ok(out)
}

fn apply_groups(subjects: &mut [Subject], path: &Path) -> Result<(), StudyError> {
    let groups = read_groups_csv(path)?;
    for s in subjects.iter_mut() {
        let cov = groups.get(&s.id).ok_or_else(|| {
            FileError::new(
                path,
                Problem::Content(format!("no row for subject `{}`", s.id)),
            )
        })?;
        for (k, v) in cov {
            match s.covariates.get(k) {
                Some(old) if old != v => {
                    return Err(FileError::new(
                        path,
                        Problem::Content(format!(
                            "subject `{}`: `{k}` = {v:?} disagrees with the study file's {old:?}",
                            s.id
                        )),
                    )
                    .into());
                }
                _ => {
                    s.covariates.insert(k.clone(), v.clone());
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_follow_the_output_contract() {
        assert_eq!(
            subject_id_from_path(Path::new("a/P001_seg.nrrd")).as_deref(),
            Some("P001")
        );
        assert_eq!(
            subject_id_from_path(Path::new("P002.nii.gz")).as_deref(),
            Some("P002")
        );
        assert_eq!(subject_id_from_path(Path::new("_x.nrrd")), None);
    }

    #[test]
    fn label_lists() {
        assert_eq!(
            LabelNumbers::parse("3, 4,5").unwrap(),
            LabelNumbers::default()
        );
        assert!(
            LabelNumbers::parse("3,4")
                .unwrap_err()
                .contains("three numbers")
        );
        assert!(LabelNumbers::parse("3,4,x").unwrap_err().contains("`x`"));
        assert!(LabelNumbers::parse("3,3,5").unwrap_err().contains("differ"));
        assert!(
            LabelNumbers::parse("0,4,5")
                .unwrap_err()
                .contains("background")
        );
    }

    #[test]
    fn defaults_are_the_papers_and_validate() {
        let p = StageParams::default();
        p.validate().unwrap();
        assert_eq!(p.prep.opening_radius_mm, 10.0);
        assert_eq!(p.align.ams_choana_mm, 60.0);
        assert_eq!(p.skeleton.branch_cut_mm, 3.0);
        assert_eq!(p.average.median_fraction, 0.5);
        let bad = AverageParams {
            median_fraction: 0.0,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "median_fraction");
    }

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("ab\ncd", 0), (1, 1));
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
    }
}
