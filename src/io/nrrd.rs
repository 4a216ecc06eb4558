//! NRRD (teem's "nearly raw raster data", format spec NRRD0001–NRRD0005,
//! <http://teem.sourceforge.net/nrrd/format.html>) read and write.
//!
//! Reads attached (`.nrrd`) and detached (`.nhdr` + one data file) headers,
//! `raw`, `gzip` and `ascii` encodings, both byte orders, the integer and
//! floating types of [`ScalarType`], 2-D images and 3-D volumes. Geometry comes
//! from `space directions` + `space origin` (or `spacings` when there is no
//! space) and is converted to LPS: `right-anterior-superior` flips x and y,
//! `left-anterior-superior` flips y. 3D Slicer's `.seg.nrrd` segment names and
//! label values (`SegmentN_Name`, `SegmentN_LabelValue`) are returned as
//! [`Segment`]s.
//!
//! No code of teem or pynrrd was used; the parser follows the format text.

use super::error::{FileError, FileResult, Problem};
use super::limits::ReadLimits;
use crate::volume::{
    AnyImage, AnyVolume, Geometry, Geometry2, Image, Raster, Scalar, ScalarType, Volume,
};
use flate2::read::MultiGzDecoder;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// One segment of a 3D Slicer `.seg.nrrd`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Segment {
    /// Index `N` of `SegmentN_*`.
    pub index: usize,
    /// `SegmentN_ID`.
    pub id: Option<String>,
    /// `SegmentN_Name`.
    pub name: String,
    /// `SegmentN_LabelValue` (Slicer's default is `N + 1`).
    pub label_value: i64,
    /// `SegmentN_Layer` (0 when absent).
    pub layer: usize,
}

/// Sample encoding of the data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// Uncompressed bytes.
    Raw,
    /// gzip-compressed bytes.
    Gzip,
    /// Whitespace-separated decimal text.
    Ascii,
}

/// A NRRD file read into memory.
#[derive(Debug, Clone, PartialEq)]
pub struct NrrdFile {
    /// The image or volume, geometry in LPS mm.
    pub raster: Raster,
    /// The `space` field as written (`None` when absent).
    pub space: Option<String>,
    /// Encoding of the data.
    pub encoding: Encoding,
    /// Slicer segments, empty when the file is not a `.seg.nrrd`.
    pub segments: Vec<Segment>,
    /// All `key:=value` pairs.
    pub key_values: BTreeMap<String, String>,
}

/// Reads a `.nrrd` or `.nhdr` file.
pub fn read(path: impl AsRef<Path>, limits: &ReadLimits) -> FileResult<NrrdFile> {
    let path = path.as_ref();
    let file = File::open(path).map_err(|e| FileError::new(path, e))?;
    let mut reader = BufReader::new(file);
    let header = Header::parse(&mut reader, limits).map_err(|p| FileError::new(path, p))?;
    let claimed = header.sizes.iter().map(|&s| s as u128).product::<u128>();
    if claimed > limits.max_voxels as u128 {
        return Err(FileError::new(
            path,
            Problem::TooLarge {
                claimed,
                limit: limits.max_voxels,
            },
        ));
    }
    let n = claimed as usize;
    match &header.data_file {
        None => decode(&header, &mut reader, n).map_err(|p| FileError::new(path, p)),
        Some(name) => {
            let data_path = resolve_data_file(path, name);
            let f = File::open(&data_path).map_err(|e| {
                FileError::new(
                    path,
                    Problem::Content(format!(
                        "detached data file {} cannot be opened: {e}",
                        data_path.display()
                    )),
                )
            })?;
            decode(&header, &mut BufReader::new(f), n).map_err(|p| FileError::new(&data_path, p))
        }
    }
    .and_then(|(raster, encoding)| {
        super::check_finite(&raster).map_err(|p| FileError::new(path, p))?;
        Ok(NrrdFile {
            raster,
            space: header.space.clone(),
            encoding,
            segments: header.segments().map_err(|p| FileError::new(path, p))?,
            key_values: header.key_values.clone(),
        })
    })
}

fn resolve_data_file(header_path: &Path, name: &str) -> PathBuf {
    let p = Path::new(name);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        header_path.parent().unwrap_or(Path::new(".")).join(p)
    }
}

/// Parsed header fields rhinomorph uses.
#[derive(Debug, Default)]
struct Header {
    scalar: Option<ScalarType>,
    dimension: usize,
    sizes: Vec<usize>,
    encoding: Option<Encoding>,
    little_endian: bool,
    space: Option<String>,
    space_dimension: Option<usize>,
    directions: Option<Vec<Option<Vec<f64>>>>,
    origin: Option<Vec<f64>>,
    spacings: Option<Vec<f64>>,
    kinds: Option<Vec<String>>,
    data_file: Option<String>,
    line_skip: usize,
    byte_skip: i64,
    key_values: BTreeMap<String, String>,
}

fn field(name: &str, message: impl Into<String>) -> Problem {
    Problem::Field {
        field: name.to_string(),
        message: message.into(),
    }
}

impl Header {
    fn parse<R: BufRead>(r: &mut R, limits: &ReadLimits) -> Result<Self, Problem> {
        let mut consumed = 0usize;
        let mut line = Vec::new();
        let mut read_line = |r: &mut R, line: &mut Vec<u8>| -> Result<bool, Problem> {
            line.clear();
            let remaining = limits.max_header_bytes.saturating_sub(consumed) as u64 + 1;
            let n = r.take(remaining).read_until(b'\n', line)?;
            consumed += n;
            if consumed > limits.max_header_bytes {
                return Err(Problem::Format {
                    format: "NRRD",
                    message: format!("no end of header within {} bytes", limits.max_header_bytes),
                });
            }
            Ok(n > 0)
        };
        if !read_line(r, &mut line)? || !line.starts_with(b"NRRD000") {
            return Err(Problem::Format {
                format: "NRRD",
                message: "the file does not start with the magic `NRRD000X`".into(),
            });
        }
        let mut h = Header {
            little_endian: true,
            ..Default::default()
        };
        let mut seen_end = false;
        while read_line(r, &mut line)? {
            let text = String::from_utf8_lossy(&line);
            let text = text.trim_end_matches(['\n', '\r']);
            if text.is_empty() {
                seen_end = true;
                break;
            }
            if text.starts_with('#') {
                continue;
            }
            if let Some((k, v)) = text.split_once(":=") {
                if !k.contains(": ") {
                    h.key_values.insert(k.to_string(), v.to_string());
                    continue;
                }
            }
            let Some((k, v)) = text.split_once(": ") else {
                return Err(Problem::Format {
                    format: "NRRD",
                    message: format!(
                        "header line `{text}` is neither `field: value` nor `key:=value`"
                    ),
                });
            };
            h.set(&k.trim().to_ascii_lowercase(), v.trim())?;
        }
        if !seen_end && h.data_file.is_none() {
            return Err(Problem::Format {
                format: "NRRD",
                message: "the header has no blank line before the data".into(),
            });
        }
        h.check()?;
        Ok(h)
    }

    fn set(&mut self, k: &str, v: &str) -> Result<(), Problem> {
        match k {
            "type" => {
                self.scalar = Some(
                    parse_type(v).ok_or_else(|| field("type", format!("unknown type `{v}`")))?,
                )
            }
            "dimension" => {
                self.dimension = v
                    .parse()
                    .map_err(|_| field("dimension", format!("`{v}` is not a number")))?
            }
            "sizes" => {
                self.sizes = v
                    .split_whitespace()
                    .map(|s| s.parse::<usize>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| {
                        field(
                            "sizes",
                            format!("`{v}` is not a list of non-negative integers"),
                        )
                    })?
            }
            "encoding" => {
                self.encoding = Some(match v {
                    "raw" => Encoding::Raw,
                    "gzip" | "gz" => Encoding::Gzip,
                    "ascii" | "text" | "txt" => Encoding::Ascii,
                    "bzip2" | "bz2" | "hex" | "zrl" => {
                        return Err(Problem::Unsupported(format!(
                            "encoding `{v}` (rhinomorph reads raw, gzip and ascii)"
                        )));
                    }
                    _ => return Err(field("encoding", format!("unknown encoding `{v}`"))),
                })
            }
            "endian" => {
                self.little_endian = match v {
                    "little" => true,
                    "big" => false,
                    _ => return Err(field("endian", format!("`{v}` is neither little nor big"))),
                }
            }
            "space" => self.space = Some(v.to_string()),
            "space dimension" => {
                self.space_dimension = Some(
                    v.parse()
                        .map_err(|_| field("space dimension", format!("`{v}` is not a number")))?,
                )
            }
            "space directions" => self.directions = Some(parse_directions(v)?),
            "space origin" => {
                self.origin = Some(parse_vector(v).ok_or_else(|| {
                    field("space origin", format!("`{v}` is not a vector `(x,y,z)`"))
                })?)
            }
            "spacings" => {
                self.spacings = Some(
                    v.split_whitespace()
                        .map(|s| {
                            if s == "nan" || s == "NaN" {
                                Ok(f64::NAN)
                            } else {
                                s.parse::<f64>()
                            }
                        })
                        .collect::<Result<_, _>>()
                        .map_err(|_| {
                            field("spacings", format!("`{v}` is not a list of numbers"))
                        })?,
                )
            }
            "kinds" => self.kinds = Some(v.split_whitespace().map(str::to_string).collect()),
            "data file" | "datafile" => {
                if v.starts_with("LIST") || v.split_whitespace().count() > 1 {
                    return Err(Problem::Unsupported(format!(
                        "multi-file data (`data file: {v}`); give one data file"
                    )));
                }
                self.data_file = Some(v.to_string())
            }
            "line skip" | "lineskip" => {
                self.line_skip = v
                    .parse()
                    .map_err(|_| field("line skip", format!("`{v}` is not a number")))?
            }
            "byte skip" | "byteskip" => {
                self.byte_skip = v
                    .parse()
                    .map_err(|_| field("byte skip", format!("`{v}` is not a number")))?
            }
            // Fields that do not change the samples or their geometry.
            _ => {}
        }
        Ok(())
    }

    fn check(&self) -> Result<(), Problem> {
        if self.scalar.is_none() {
            return Err(field("type", "missing"));
        }
        if self.encoding.is_none() {
            return Err(field("encoding", "missing"));
        }
        if self.dimension == 0 {
            return Err(field("dimension", "missing or zero"));
        }
        if self.sizes.len() != self.dimension {
            return Err(field(
                "sizes",
                format!(
                    "{} sizes given for dimension {}",
                    self.sizes.len(),
                    self.dimension
                ),
            ));
        }
        if self.sizes.contains(&0) {
            return Err(field("sizes", "an axis has size 0"));
        }
        if self.byte_skip < -1 {
            return Err(field("byte skip", "must be -1 or non-negative"));
        }
        Ok(())
    }

    /// Indices of the spatial (domain) axes and the size of a leading list axis.
    fn spatial_axes(&self) -> Result<Vec<usize>, Problem> {
        let axes: Vec<usize> = match &self.directions {
            Some(d) => (0..self.dimension)
                .filter(|&a| d.get(a).is_some_and(|x| x.is_some()))
                .collect(),
            None => (0..self.dimension).collect(),
        };
        // A non-spatial axis of size 1 (a one-layer segmentation) is harmless.
        for a in 0..self.dimension {
            if !axes.contains(&a) && self.sizes[a] != 1 {
                return Err(Problem::Unsupported(format!(
                    "axis {a} is not spatial and has {} entries (a multi-layer segmentation or a \
                     vector image); export a single-layer label map",
                    self.sizes[a]
                )));
            }
        }
        Ok(axes)
    }

    /// Geometry in LPS for the spatial axes.
    fn geometry(&self, axes: &[usize]) -> Result<(Vec<Vec<f64>>, Vec<f64>), Problem> {
        let sdim = axes.len();
        let (mut dirs, mut origin) = match &self.directions {
            Some(d) => {
                let dirs: Vec<Vec<f64>> = axes.iter().map(|&a| d[a].clone().unwrap()).collect();
                let sd = self.space_dim()?.unwrap_or(dirs[0].len());
                if dirs.iter().any(|v| v.len() != sd) {
                    return Err(field(
                        "space directions",
                        format!("vectors must have {sd} components"),
                    ));
                }
                let origin = self.origin.clone().unwrap_or_else(|| vec![0.0; sd]);
                if origin.len() != sd {
                    return Err(field("space origin", format!("must have {sd} components")));
                }
                (dirs, origin)
            }
            None => {
                let sp = self
                    .spacings
                    .clone()
                    .unwrap_or_else(|| vec![1.0; self.dimension]);
                if sp.len() != self.dimension {
                    return Err(field(
                        "spacings",
                        format!("{} values for dimension {}", sp.len(), self.dimension),
                    ));
                }
                let mut dirs = vec![vec![0.0; sdim]; sdim];
                for (i, &a) in axes.iter().enumerate() {
                    dirs[i][i] = if sp[a].is_nan() { 1.0 } else { sp[a] };
                }
                let origin = self.origin.clone().unwrap_or_else(|| vec![0.0; sdim]);
                if origin.len() != sdim {
                    return Err(field(
                        "space origin",
                        format!(
                            "must have {sdim} components (one per spatial axis), has {}",
                            origin.len()
                        ),
                    ));
                }
                (dirs, origin)
            }
        };
        if dirs
            .iter()
            .flatten()
            .chain(origin.iter())
            .any(|v| !v.is_finite())
        {
            return Err(field("space directions", "contains a non-finite number"));
        }
        // Convert the space to LPS.
        let flip: [f64; 3] = match self.space.as_deref() {
            None => [1.0; 3],
            Some(s) => match s.to_ascii_lowercase().as_str() {
                "left-posterior-superior" | "lps" | "left-posterior-superior-time" | "lpst" => {
                    [1.0, 1.0, 1.0]
                }
                "right-anterior-superior" | "ras" | "right-anterior-superior-time" | "rast" => {
                    [-1.0, -1.0, 1.0]
                }
                "left-anterior-superior" | "las" | "left-anterior-superior-time" | "last" => {
                    [1.0, -1.0, 1.0]
                }
                other => {
                    return Err(Problem::Unsupported(format!(
                        "space `{other}` has no anatomical orientation; rhinomorph needs \
                         left-posterior-superior, right-anterior-superior or left-anterior-superior"
                    )));
                }
            },
        };
        for v in dirs.iter_mut().chain(std::iter::once(&mut origin)) {
            for (c, f) in v.iter_mut().zip(flip) {
                *c *= f;
            }
        }
        Ok((dirs, origin))
    }

    fn space_dim(&self) -> Result<Option<usize>, Problem> {
        let from_space = self.space.as_deref().map(|s| {
            if s.to_ascii_lowercase().ends_with("time")
                || s.to_ascii_lowercase().ends_with('t') && s.len() == 4
            {
                4
            } else {
                3
            }
        });
        match (self.space_dimension, from_space) {
            (Some(a), Some(b)) if a != b => Err(field(
                "space dimension",
                format!("{a} disagrees with space (dimension {b})"),
            )),
            (a, b) => Ok(a.or(b)),
        }
    }

    fn segments(&self) -> Result<Vec<Segment>, Problem> {
        let mut out = Vec::new();
        for index in 0.. {
            let key = |f: &str| format!("Segment{index}_{f}");
            let Some(name) = self.key_values.get(&key("Name")) else {
                if self.key_values.contains_key(&key("ID")) {
                    return Err(Problem::Content(format!(
                        "segment {index} has an ID but no name"
                    )));
                }
                break;
            };
            let label_value = match self.key_values.get(&key("LabelValue")) {
                Some(v) => v
                    .trim()
                    .parse()
                    .map_err(|_| field(&key("LabelValue"), format!("`{v}` is not an integer")))?,
                None => index as i64 + 1,
            };
            let layer = match self.key_values.get(&key("Layer")) {
                Some(v) => v
                    .trim()
                    .parse()
                    .map_err(|_| field(&key("Layer"), format!("`{v}` is not an integer")))?,
                None => 0,
            };
            out.push(Segment {
                index,
                id: self.key_values.get(&key("ID")).cloned(),
                name: name.clone(),
                label_value,
                layer,
            });
        }
        Ok(out)
    }
}

fn parse_type(v: &str) -> Option<ScalarType> {
    Some(match v {
        "signed char" | "int8" | "int8_t" => ScalarType::Int8,
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => ScalarType::Uint8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            ScalarType::Int16
        }
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => {
            ScalarType::Uint16
        }
        "int" | "signed int" | "int32" | "int32_t" => ScalarType::Int32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => ScalarType::Uint32,
        "float" => ScalarType::Float32,
        "double" => ScalarType::Float64,
        _ => return None,
    })
}

fn parse_vector(s: &str) -> Option<Vec<f64>> {
    let s = s.trim();
    let inner = s.strip_prefix('(')?.strip_suffix(')')?;
    let v: Option<Vec<f64>> = inner
        .split(',')
        .map(|c| c.trim().parse::<f64>().ok())
        .collect();
    v.filter(|v| !v.is_empty())
}

fn parse_directions(v: &str) -> Result<Vec<Option<Vec<f64>>>, Problem> {
    v.split_whitespace()
        .collect::<Vec<_>>()
        .join("")
        .replace(")(", ") (")
        .replace("none(", "none (")
        .replace(")none", ") none")
        .split(' ')
        .map(|tok| {
            if tok == "none" {
                Ok(None)
            } else {
                parse_vector(tok).map(Some).ok_or_else(|| {
                    field(
                        "space directions",
                        format!("`{tok}` is not a vector `(x,y,z)` or `none`"),
                    )
                })
            }
        })
        .collect()
}

/// Reads the data section and builds the raster.
fn decode<R: BufRead>(h: &Header, r: &mut R, n: usize) -> Result<(Raster, Encoding), Problem> {
    let scalar = h.scalar.expect("checked");
    let encoding = h.encoding.expect("checked");
    for _ in 0..h.line_skip {
        let mut skip = Vec::new();
        r.take(1 << 20).read_until(b'\n', &mut skip)?;
    }
    let expected = (n as u64) * scalar.size() as u64;
    let bytes: Vec<u8> = match encoding {
        Encoding::Raw => {
            if h.byte_skip == -1 {
                let mut all = Vec::new();
                r.take(expected + (1 << 30)).read_to_end(&mut all)?;
                if (all.len() as u64) < expected {
                    return Err(Problem::Truncated {
                        expected,
                        actual: all.len() as u64,
                    });
                }
                all.split_off(all.len() - expected as usize)
            } else {
                std::io::copy(&mut r.take(h.byte_skip as u64), &mut std::io::sink())?;
                read_exact_bounded(r, expected)?
            }
        }
        Encoding::Gzip => {
            let mut gz = MultiGzDecoder::new(r);
            if h.byte_skip > 0 {
                std::io::copy(
                    &mut (&mut gz).take(h.byte_skip as u64),
                    &mut std::io::sink(),
                )
                .map_err(|e| Problem::Compression(e.to_string()))?;
            }
            read_exact_bounded(&mut gz, expected).map_err(|p| match p {
                Problem::Io(e) => Problem::Compression(e.to_string()),
                other => other,
            })?
        }
        Encoding::Ascii => return decode_ascii(h, r, n).map(|raster| (raster, encoding)),
    };
    let raster = build_raster(h, scalar, &bytes, n)?;
    Ok((raster, encoding))
}

/// Reads exactly `expected` bytes and checks nothing follows; never reads more
/// than `expected + 1` bytes, so a lying header cannot make it allocate more.
fn read_exact_bounded<R: Read>(r: &mut R, expected: u64) -> Result<Vec<u8>, Problem> {
    let buf = super::limits::read_at_most(r, expected + 1)?;
    match (buf.len() as u64).cmp(&expected) {
        std::cmp::Ordering::Less => Err(Problem::Truncated {
            expected,
            actual: buf.len() as u64,
        }),
        std::cmp::Ordering::Greater => Err(Problem::TooMuchData { expected }),
        std::cmp::Ordering::Equal => Ok(buf),
    }
}

fn decode_ascii<R: BufRead>(h: &Header, r: &mut R, n: usize) -> Result<Raster, Problem> {
    let scalar = h.scalar.expect("checked");
    let mut text = String::new();
    // At most ~32 characters per sample.
    r.take(n as u64 * 32 + 1024)
        .read_to_string(&mut text)
        .map_err(|e| Problem::Content(format!("ascii data: {e}")))?;
    let values: Vec<f64> = text
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| Problem::Content(format!("ascii data: `{t}` is not a number")))
        })
        .collect::<Result<_, _>>()?;
    if values.len() < n {
        return Err(Problem::Truncated {
            expected: n as u64,
            actual: values.len() as u64,
        });
    }
    if values.len() > n {
        return Err(Problem::TooMuchData { expected: n as u64 });
    }
    let mut bytes = Vec::with_capacity(n * scalar.size());
    for v in values {
        match scalar {
            ScalarType::Int8 => (v as i8).write_le(&mut bytes),
            ScalarType::Uint8 => (v as u8).write_le(&mut bytes),
            ScalarType::Int16 => (v as i16).write_le(&mut bytes),
            ScalarType::Uint16 => (v as u16).write_le(&mut bytes),
            ScalarType::Int32 => (v as i32).write_le(&mut bytes),
            ScalarType::Uint32 => (v as u32).write_le(&mut bytes),
            ScalarType::Float32 => (v as f32).write_le(&mut bytes),
            ScalarType::Float64 => v.write_le(&mut bytes),
        }
    }
    let mut h2 = Header {
        little_endian: true,
        ..Default::default()
    };
    h2.dimension = h.dimension;
    h2.sizes = h.sizes.clone();
    h2.directions = h.directions.clone();
    h2.origin = h.origin.clone();
    h2.spacings = h.spacings.clone();
    h2.space = h.space.clone();
    h2.space_dimension = h.space_dimension;
    build_raster(&h2, scalar, &bytes, n)
}

fn samples<T: Scalar>(bytes: &[u8], little_endian: bool) -> Vec<T> {
    bytes
        .chunks_exact(std::mem::size_of::<T>())
        .map(|c| T::from_bytes(c, little_endian))
        .collect()
}

fn build_raster(h: &Header, scalar: ScalarType, bytes: &[u8], n: usize) -> Result<Raster, Problem> {
    debug_assert_eq!(bytes.len(), n * scalar.size());
    let axes = h.spatial_axes()?;
    let (dirs, origin) = h.geometry(&axes)?;
    let sizes: Vec<usize> = axes.iter().map(|&a| h.sizes[a]).collect();
    let le = h.little_endian;
    macro_rules! typed {
        ($t:ty, $variant:ident) => {{
            let s: Vec<$t> = samples(bytes, le);
            match sizes.len() {
                3 => {
                    if dirs[0].len() != 3 {
                        return Err(field(
                            "space directions",
                            "a 3-D volume needs 3-component directions",
                        ));
                    }
                    let d = Matrix3::from_fn(|r, c| dirs[c][r]);
                    let g = Geometry::new(d, Vector3::new(origin[0], origin[1], origin[2]))?;
                    Raster::Volume(AnyVolume::$variant(Volume::from_file_order(
                        [sizes[0], sizes[1], sizes[2]],
                        s,
                        g,
                    )?))
                }
                2 => {
                    // A 2-D image may live in a 2-D or a 3-D space; keep its in-plane geometry.
                    let g = if dirs[0].len() == 2 {
                        Geometry2 {
                            directions: Matrix2::from_fn(|r, c| dirs[c][r]),
                            origin: Vector2::new(origin[0], origin[1]),
                        }
                    } else {
                        Geometry2 {
                            directions: Matrix2::new(
                                nalgebra::Vector3::from_column_slice(&dirs[0]).norm(),
                                0.0,
                                0.0,
                                nalgebra::Vector3::from_column_slice(&dirs[1]).norm(),
                            ),
                            origin: Vector2::zeros(),
                        }
                    };
                    Raster::Image(AnyImage::$variant(Image::from_file_order(
                        [sizes[0], sizes[1]],
                        s,
                        g,
                    )?))
                }
                d => {
                    return Err(Problem::Unsupported(format!(
                        "{d}-D rasters (rhinomorph reads 2-D images and 3-D volumes)"
                    )));
                }
            }
        }};
    }
    Ok(match scalar {
        ScalarType::Int8 => typed!(i8, I8),
        ScalarType::Uint8 => typed!(u8, U8),
        ScalarType::Int16 => typed!(i16, I16),
        ScalarType::Uint16 => typed!(u16, U16),
        ScalarType::Int32 => typed!(i32, I32),
        ScalarType::Uint32 => typed!(u32, U32),
        ScalarType::Float32 => typed!(f32, F32),
        ScalarType::Float64 => typed!(f64, F64),
    })
}

/// How [`write`] stores the samples.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WriteOptions {
    /// gzip (default) or raw.
    pub raw: bool,
    /// Slicer segments to record (written as `SegmentN_*` key/values).
    pub segments: Vec<Segment>,
    /// Extra `key:=value` pairs.
    pub key_values: BTreeMap<String, String>,
}

/// Writes a 3-D volume or 2-D image as an attached NRRD (LPS), atomically.
pub fn write(path: impl AsRef<Path>, raster: &Raster, options: &WriteOptions) -> FileResult<()> {
    let path = path.as_ref();
    let bytes = encode(raster, options).map_err(|p| FileError::new(path, p))?;
    super::atomic::write_bytes(path, &bytes)
}

/// Encodes a raster as the bytes of an attached NRRD file.
pub fn encode(raster: &Raster, options: &WriteOptions) -> Result<Vec<u8>, Problem> {
    use std::fmt::Write as _;
    let mut head = String::from("NRRD0005\n# written by rhinomorph\n");
    let (scalar, sizes, data): (ScalarType, Vec<usize>, Vec<u8>) = match raster {
        Raster::Volume(v) => {
            let mut out = Vec::new();
            crate::dispatch_scalar!(AnyVolume, v, x => for s in x.to_file_order() { s.write_le(&mut out) });
            (v.scalar_type(), v.sizes().to_vec(), out)
        }
        Raster::Image(v) => {
            let mut out = Vec::new();
            crate::dispatch_scalar!(AnyImage, v, x => for s in x.to_file_order() { s.write_le(&mut out) });
            (v.scalar_type(), v.sizes().to_vec(), out)
        }
    };
    let _ = writeln!(head, "type: {}", scalar.nrrd_name());
    let _ = writeln!(head, "dimension: {}", sizes.len());
    let fmt_vec = |v: &[f64]| {
        format!(
            "({})",
            v.iter()
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(",")
        )
    };
    match raster {
        Raster::Volume(v) => {
            let g = v.geometry();
            let _ = writeln!(head, "space: left-posterior-superior");
            let _ = writeln!(head, "sizes: {} {} {}", sizes[0], sizes[1], sizes[2]);
            let rows = g.direction_rows();
            let _ = writeln!(
                head,
                "space directions: {} {} {}",
                fmt_vec(&rows[0]),
                fmt_vec(&rows[1]),
                fmt_vec(&rows[2])
            );
            let _ = writeln!(head, "kinds: domain domain domain");
            let _ = writeln!(head, "space origin: {}", fmt_vec(g.origin.as_slice()));
        }
        Raster::Image(v) => {
            let g = v.geometry();
            let _ = writeln!(head, "space dimension: 2");
            let _ = writeln!(head, "sizes: {} {}", sizes[0], sizes[1]);
            let c0 = g.directions.column(0);
            let c1 = g.directions.column(1);
            let _ = writeln!(
                head,
                "space directions: {} {}",
                fmt_vec(&[c0[0], c0[1]]),
                fmt_vec(&[c1[0], c1[1]])
            );
            let _ = writeln!(head, "kinds: domain domain");
            let _ = writeln!(head, "space origin: {}", fmt_vec(g.origin.as_slice()));
        }
    }
    let _ = writeln!(head, "endian: little");
    let _ = writeln!(
        head,
        "encoding: {}",
        if options.raw { "raw" } else { "gzip" }
    );
    for s in &options.segments {
        if let Some(id) = &s.id {
            let _ = writeln!(head, "Segment{}_ID:={}", s.index, id);
        }
        let _ = writeln!(head, "Segment{}_Name:={}", s.index, s.name);
        let _ = writeln!(head, "Segment{}_LabelValue:={}", s.index, s.label_value);
        let _ = writeln!(head, "Segment{}_Layer:={}", s.index, s.layer);
    }
    for (k, v) in &options.key_values {
        if k.contains(":=") || k.contains('\n') || v.contains('\n') {
            return Err(Problem::Content(format!(
                "key/value `{k}` cannot be written in a NRRD header"
            )));
        }
        let _ = writeln!(head, "{k}:={v}");
    }
    head.push('\n');
    let mut out = head.into_bytes();
    if options.raw {
        out.extend_from_slice(&data);
    } else {
        use std::io::Write as _;
        let mut enc = flate2::write::GzEncoder::new(out, flate2::Compression::new(6));
        enc.write_all(&data)?;
        out = enc.finish()?;
    }
    Ok(out)
}
