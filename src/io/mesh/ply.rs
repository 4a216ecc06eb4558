//! PLY (ASCII, binary little- and big-endian) with `ply-rs`.
//!
//! Reads the `vertex` element's `x y z` (any numeric type) and the `face`
//! element's `vertex_indices` (or `vertex_index`) lists, fan-triangulating
//! polygons; other elements and properties are read and ignored. The header
//! is read first and its element counts are checked against the bytes (or
//! lines) that follow before any element is read, so a lying count is an
//! error, not a long loop.

use super::{RawMesh, check_count};
use crate::io::error::Problem;
use crate::io::limits::ReadLimits;
use ply_rs::parser::Parser;
use ply_rs::ply::{ElementDef, Encoding, Property, PropertyAccess, PropertyType, ScalarType};
use std::io::{BufRead, BufReader, Cursor};

fn format(message: impl Into<String>) -> Problem {
    Problem::Format {
        format: "PLY",
        message: message.into(),
    }
}

/// One element as rhinomorph keeps it: a position and/or an index list.
#[derive(Debug, Default)]
struct Elem {
    xyz: [Option<f64>; 3],
    indices: Option<Vec<i64>>,
}

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => f64::from(v),
        Property::UChar(v) => f64::from(v),
        Property::Short(v) => f64::from(v),
        Property::UShort(v) => f64::from(v),
        Property::Int(v) => f64::from(v),
        Property::UInt(v) => f64::from(v),
        Property::Float(v) => f64::from(v),
        Property::Double(v) => v,
        _ => return None,
    })
}

fn list(p: Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
        Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
        Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
        // Float index lists are not indices.
        _ => return None,
    })
}

impl PropertyAccess for Elem {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: String, property: Property) {
        match name.as_str() {
            "x" => self.xyz[0] = scalar(&property),
            "y" => self.xyz[1] = scalar(&property),
            "z" => self.xyz[2] = scalar(&property),
            "vertex_indices" | "vertex_index" => self.indices = list(property),
            _ => {}
        }
    }
}

fn scalar_size(t: &ScalarType) -> u64 {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

/// Fewest bytes one element can take in a binary payload.
fn min_binary_size(e: &ElementDef) -> u64 {
    e.properties
        .values()
        .map(|p| match &p.data_type {
            PropertyType::Scalar(t) => scalar_size(t),
            PropertyType::List(index, _) => scalar_size(index),
        })
        .sum()
}

/// Parses PLY bytes (coordinates in file units).
pub(crate) fn parse(bytes: &[u8], limits: &ReadLimits) -> Result<RawMesh, Problem> {
    check_header_numbers(bytes)?;
    let mut reader = BufReader::new(Cursor::new(bytes));
    let parser = Parser::<Elem>::new();
    let header = parser
        .read_header(&mut reader)
        .map_err(|e| format(format!("header: {e}")))?;
    let header_len = bytes.len() as u64 - remaining(&mut reader)?;
    let payload = &bytes[header_len as usize..];
    // Check every claimed count against the data before reading any.
    let mut need: u128 = 0;
    let lines = payload.iter().filter(|&&b| b == b'\n').count() as u128 + 1;
    let mut claimed_lines: u128 = 0;
    for e in header.elements.values() {
        let count = e.count as u128;
        check_count(count, limits)?;
        if count > 0 && e.properties.is_empty() {
            return Err(format(format!(
                "element `{}` claims {} entries but has no properties",
                e.name, e.count
            )));
        }
        need += count * u128::from(min_binary_size(e));
        claimed_lines += count;
    }
    match header.encoding {
        Encoding::Ascii if claimed_lines > lines => {
            return Err(Problem::Content(format!(
                "the header claims {claimed_lines} element lines, only {lines} lines follow"
            )));
        }
        Encoding::BinaryBigEndian | Encoding::BinaryLittleEndian
            if need > payload.len() as u128 =>
        {
            return Err(Problem::Truncated {
                expected: need.min(u128::from(u64::MAX)) as u64,
                actual: payload.len() as u64,
            });
        }
        _ => {}
    }
    let mut out = RawMesh::default();
    let mut have_vertices = false;
    for e in header.elements.values() {
        let elems = parser
            .read_payload_for_element(&mut reader, e, &header)
            .map_err(|err| format(format!("element `{}`: {err}", e.name)))?;
        match e.name.as_str() {
            "vertex" => {
                have_vertices = true;
                for n in ["x", "y", "z"] {
                    if !e.properties.contains_key(n) {
                        return Err(format(format!("element `vertex` has no property `{n}`")));
                    }
                }
                out.vertices.reserve(elems.len());
                for (i, el) in elems.iter().enumerate() {
                    match el.xyz {
                        [Some(x), Some(y), Some(z)] => out.vertices.push([x, y, z]),
                        _ => {
                            return Err(format(format!(
                                "vertex {i}: `x`, `y`, `z` must be numbers, not lists"
                            )));
                        }
                    }
                }
            }
            "face" => {
                for (i, el) in elems.into_iter().enumerate() {
                    let Some(idx) = el.indices else {
                        return Err(format(format!(
                            "face {i}: no integer `vertex_indices` list"
                        )));
                    };
                    if idx.len() < 3 {
                        return Err(format(format!(
                            "face {i} has {} vertices (at least 3 needed)",
                            idx.len()
                        )));
                    }
                    let idx: Vec<u32> = idx
                        .iter()
                        .map(|&k| {
                            u32::try_from(k)
                                .map_err(|_| format(format!("face {i}: vertex index {k}")))
                        })
                        .collect::<Result<_, _>>()?;
                    for k in 1..idx.len() - 1 {
                        out.faces.push([idx[0], idx[k], idx[k + 1]]);
                    }
                }
            }
            _ => {}
        }
    }
    if !have_vertices {
        return Err(format("no `vertex` element"));
    }
    Ok(out)
}

/// ply-rs 0.1.3's header grammar unwraps `u64` parses of the numbers in
/// `format` and `element` lines (a panic on 20+ digit numbers:
/// tests/regressions/): check them first.
fn check_header_numbers(bytes: &[u8]) -> Result<(), Problem> {
    for (n, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let t = line.trim_ascii_start();
        if t.starts_with(b"end_header") {
            break;
        }
        if !(t.starts_with(b"format") || t.starts_with(b"element")) {
            continue;
        }
        for run in t.split(|b| !b.is_ascii_digit()).filter(|r| !r.is_empty()) {
            let ok = std::str::from_utf8(run).is_ok_and(|s| s.parse::<u64>().is_ok());
            if !ok {
                return Err(format(format!(
                    "header line {}: number `{}` is too large",
                    n + 1,
                    String::from_utf8_lossy(run)
                )));
            }
        }
    }
    Ok(())
}

/// Bytes left unread in the buffered reader.
fn remaining(reader: &mut BufReader<Cursor<&[u8]>>) -> Result<u64, Problem> {
    let buffered = reader.fill_buf()?.len() as u64;
    let inner = reader.get_ref();
    Ok(inner.get_ref().len() as u64 - inner.position() + buffered)
}

/// Encodes a mesh as PLY, ASCII or binary little-endian (for tests and exports).
pub fn encode(vertices: &[[f64; 3]], faces: &[[u32; 3]], binary: bool) -> Vec<u8> {
    crate::io::finite::check_mesh("PLY", vertices);
    use std::io::Write;
    let mut out = Vec::new();
    let fmt = if binary {
        "binary_little_endian"
    } else {
        "ascii"
    };
    let _ = write!(
        out,
        "ply\nformat {fmt} 1.0\ncomment rhinomorph\nelement vertex {}\nproperty double x\n\
         property double y\nproperty double z\nelement face {}\n\
         property list uchar int vertex_indices\nend_header\n",
        vertices.len(),
        faces.len()
    );
    for v in vertices {
        if binary {
            for c in v {
                out.extend_from_slice(&c.to_le_bytes());
            }
        } else {
            let _ = writeln!(out, "{} {} {}", v[0], v[1], v[2]);
        }
    }
    for t in faces {
        if binary {
            out.push(3);
            for i in t {
                out.extend_from_slice(&(*i as i32).to_le_bytes());
            }
        } else {
            let _ = writeln!(out, "3 {} {} {}", t[0], t[1], t[2]);
        }
    }
    out
}
