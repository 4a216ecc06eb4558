//! Wavefront OBJ with `tobj`: `v` and `f` records of every object and group
//! (polygons are fan-triangulated, points and lines ignored, materials not
//! loaded). Groups are merged into one mesh; coincident vertices are joined by
//! [`crate::mesh::TriMesh`]'s validation.

use super::stl::append;
use super::{RawMesh, check_count};
use crate::io::error::Problem;
use crate::io::limits::ReadLimits;
use std::io::Cursor;

fn format(message: impl Into<String>) -> Problem {
    Problem::Format {
        format: "OBJ",
        message: message.into(),
    }
}

/// Parses OBJ bytes (coordinates in file units).
pub(crate) fn parse(bytes: &[u8], limits: &ReadLimits) -> Result<RawMesh, Problem> {
    // Each `v` record and each polygon corner takes at least two bytes, so
    // the file length bounds what can be claimed.
    check_count(bytes.len() as u128 / 2, limits)?;
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _materials) = tobj::load_obj_buf(&mut Cursor::new(bytes), &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| format(format!("{e}")))?;
    let mut out = RawMesh::default();
    for m in models {
        let p = &m.mesh.positions;
        if p.len() % 3 != 0 {
            return Err(format(format!(
                "object `{}`: positions not in triples",
                m.name
            )));
        }
        if m.mesh.indices.len() % 3 != 0 {
            return Err(format(format!(
                "object `{}`: {} face corners after triangulation, not a multiple of 3",
                m.name,
                m.mesh.indices.len()
            )));
        }
        let vertices = p
            .chunks_exact(3)
            .map(|c| [f64::from(c[0]), f64::from(c[1]), f64::from(c[2])])
            .collect();
        let faces = m
            .mesh
            .indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        append(
            &mut out,
            RawMesh {
                vertices,
                faces,
                units: None,
            },
        )?;
    }
    Ok(out)
}
