//! STL, ASCII and binary, with `stl_io`.
//!
//! Detection does not trust the leading `solid` (many binary exporters start
//! their 80-byte header with it): a file whose length is exactly
//! 84 + 50 × (the triangle count at byte 80) is binary; otherwise a file
//! beginning with `solid` is ASCII; anything else is binary whose count
//! disagrees with its length, which is an error. ASCII files may hold several
//! `solid … endsolid` blocks (multi-solid STL, as rhinomorph's own export
//! writes); all are read.

use super::{RawMesh, check_count};
use crate::io::error::Problem;
use crate::io::limits::ReadLimits;
use rayon::prelude::*;
use std::io::Cursor;

fn format(message: impl Into<String>) -> Problem {
    Problem::Format {
        format: "STL",
        message: message.into(),
    }
}

/// Parses STL bytes (coordinates in file units).
pub(crate) fn parse(bytes: &[u8], limits: &ReadLimits) -> Result<RawMesh, Problem> {
    let binary_count = (bytes.len() >= 84)
        .then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]));
    let exact_binary = binary_count.is_some_and(|n| 84 + 50 * u64::from(n) == bytes.len() as u64);
    let looks_ascii = {
        let start = bytes
            .iter()
            .position(|b| !b.is_ascii_whitespace())
            .unwrap_or(bytes.len());
        bytes[start..].starts_with(b"solid")
    };
    if exact_binary {
        let n = binary_count.unwrap_or(0);
        check_count(u128::from(n) * 3, limits)?;
        return read_binary(bytes);
    }
    if looks_ascii {
        return read_ascii(bytes, limits);
    }
    match binary_count {
        Some(n) => Err(format(format!(
            "binary STL header says {n} triangles, which need {} bytes, but the file has {} bytes",
            84 + 50 * u64::from(n),
            bytes.len()
        ))),
        None => Err(format(format!(
            "{} bytes: too short for a binary STL (84-byte header) and not ASCII (`solid …`)",
            bytes.len()
        ))),
    }
}

fn read_binary(bytes: &[u8]) -> Result<RawMesh, Problem> {
    // stl_io probes for ASCII first; a binary header that starts with `solid`
    // is masked so that the probe fails (the header carries no data).
    let mut owned;
    let data: &[u8] = if bytes.starts_with(b"solid") {
        owned = bytes.to_vec();
        owned[..5].copy_from_slice(b"SOLID");
        &owned
    } else {
        bytes
    };
    let mesh = stl_io::read_stl(&mut Cursor::new(data)).map_err(|e| format(e.to_string()))?;
    convert(mesh)
}

fn read_ascii(bytes: &[u8], limits: &ReadLimits) -> Result<RawMesh, Problem> {
    let text = std::str::from_utf8(bytes)
        .map_err(|e| format(format!("ASCII STL is not valid UTF-8 text: {e}")))?;
    // Split into `solid` blocks at lines starting with `solid`.
    let mut blocks: Vec<String> = Vec::new();
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("solid") && (t.len() == 5 || t[5..].starts_with(char::is_whitespace)) {
            // stl_io wants `solid ` with a space (a name may be empty).
            blocks.push(format!("solid {}\n", t[5..].trim()));
        } else if let Some(b) = blocks.last_mut() {
            b.push_str(line);
            b.push('\n');
        } else if !t.is_empty() {
            return Err(format("text before the first `solid` line"));
        }
    }
    let facets = text.matches("facet").count() as u128 / 2;
    check_count(facets * 3, limits)?;
    let mut out = RawMesh::default();
    for (k, block) in blocks.iter().enumerate() {
        let mesh = stl_io::read_stl(&mut Cursor::new(block.as_bytes()))
            .map_err(|e| format(format!("solid block {}: {e}", k + 1)))?;
        append(&mut out, convert(mesh)?)?;
    }
    if blocks.is_empty() {
        return Err(format("no `solid` block"));
    }
    Ok(out)
}

fn convert(mesh: stl_io::IndexedMesh) -> Result<RawMesh, Problem> {
    let vertices = mesh
        .vertices
        .iter()
        .map(|v| [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])])
        .collect();
    let faces = mesh
        .faces
        .iter()
        .map(|f| {
            let t = f.vertices;
            Ok([to_u32(t[0])?, to_u32(t[1])?, to_u32(t[2])?])
        })
        .collect::<Result<_, Problem>>()?;
    Ok(RawMesh {
        vertices,
        faces,
        units: None,
    })
}

fn to_u32(i: usize) -> Result<u32, Problem> {
    u32::try_from(i).map_err(|_| format("more vertices than a u32 index can address"))
}

/// Appends `b` to `a`, offsetting `b`'s indices.
pub(crate) fn append(a: &mut RawMesh, b: RawMesh) -> Result<(), Problem> {
    let off = to_u32(a.vertices.len())?;
    a.vertices.extend(b.vertices);
    to_u32(a.vertices.len())?;
    a.faces
        .extend(b.faces.into_iter().map(|t| t.map(|i| i + off)));
    Ok(())
}

/// Encodes triangles as binary STL (for tests and exports): 80-byte header,
/// little-endian count, 50 bytes per triangle with its unit normal.
pub fn encode_binary(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Vec<u8> {
    encode_binary_titled("rhinomorph binary STL", vertices, faces)
}

/// [`encode_binary`] with `title` in the header (cut to 80 bytes; a title
/// starting with `solid` is prefixed, since readers take that for ASCII).
pub fn encode_binary_titled(title: &str, vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Vec<u8> {
    crate::io::finite::check_mesh("binary STL", vertices);
    let mut out = Vec::with_capacity(84 + 50 * faces.len());
    let mut header = [b' '; 80];
    let title = if title.starts_with("solid") {
        format!("binary {title}")
    } else {
        title.to_string()
    };
    let t = &title.as_bytes()[..title.len().min(80)];
    header[..t.len()].copy_from_slice(t);
    out.extend_from_slice(&header);
    out.extend_from_slice(&(faces.len() as u32).to_le_bytes());
    for t in faces {
        let p = t.map(|i| vertices[i as usize]);
        let n = unit_normal(p);
        for c in n.iter().chain(p.iter().flatten()) {
            out.extend_from_slice(&(*c as f32).to_le_bytes());
        }
        out.extend_from_slice(&[0, 0]);
    }
    out
}

/// Encodes triangles as one ASCII STL solid.
pub fn encode_ascii(name: &str, vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> String {
    crate::io::finite::check_mesh("ASCII STL", vertices);
    use std::fmt::Write;
    let mut s = format!("solid {name}\n");
    for t in faces {
        let p = t.map(|i| vertices[i as usize]);
        let n = unit_normal(p);
        let _ = writeln!(s, "  facet normal {} {} {}", n[0], n[1], n[2]);
        s.push_str("    outer loop\n");
        for v in p {
            let _ = writeln!(s, "      vertex {} {} {}", v[0], v[1], v[2]);
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    let _ = writeln!(s, "endsolid {name}");
    s
}

fn unit_normal(p: [[f64; 3]; 3]) -> [f64; 3] {
    let u = [0, 1, 2].map(|a| p[1][a] - p[0][a]);
    let w = [0, 1, 2].map(|a| p[2][a] - p[0][a]);
    let n = [
        u[1] * w[2] - u[2] * w[1],
        u[2] * w[0] - u[0] * w[2],
        u[0] * w[1] - u[1] * w[0],
    ];
    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if l > 0.0 && l.is_finite() {
        n.map(|c| c / l)
    } else {
        [0.0; 3]
    }
}

/// Encodes named parts as one multi-solid ASCII STL (`solid NAME …
/// endsolid NAME` per part, in order), coordinates multiplied by `scale`
/// (1 for mm, 0.001 for metres).
/// Numbers are written with a fixed number of decimals: 6 in mm
/// (`scale` = 1, i.e. 1 nm), 9 in metres.
pub fn encode_multisolid(
    vertices: &[[f64; 3]],
    parts: &[(&str, Vec<[u32; 3]>)],
    scale: f64,
) -> String {
    crate::io::finite::check_mesh("multi-solid STL", vertices);
    use std::fmt::Write;
    let d = (6.0 - scale.log10()).round().clamp(0.0, 15.0) as usize;
    let v: Vec<[f64; 3]> = vertices.iter().map(|p| p.map(|c| c * scale)).collect();
    // Facets are formatted in chunks side by side (the text is the same as
    // one pass in order: most of the export's time was this formatting).
    let facets = |faces: &[[u32; 3]]| {
        let mut s = String::with_capacity(faces.len() * 260);
        for t in faces {
            let p = t.map(|i| v[i as usize]);
            let n = unit_normal(p);
            let _ = writeln!(s, "  facet normal {:.6} {:.6} {:.6}", n[0], n[1], n[2]);
            s.push_str("    outer loop\n");
            for q in p {
                let _ = writeln!(s, "      vertex {:.d$} {:.d$} {:.d$}", q[0], q[1], q[2]);
            }
            s.push_str("    endloop\n  endfacet\n");
        }
        s
    };
    let mut s = String::new();
    for (name, faces) in parts {
        let _ = writeln!(s, "solid {name}");
        let chunks: Vec<String> = faces.par_chunks(FACET_CHUNK).map(facets).collect();
        s.reserve(chunks.iter().map(String::len).sum());
        for c in &chunks {
            s.push_str(c);
        }
        let _ = writeln!(s, "endsolid {name}");
    }
    s
}

/// Facets per chunk of the ASCII STL writer.
const FACET_CHUNK: usize = 8192;
