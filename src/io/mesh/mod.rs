//! Surface-mesh readers: STL (ASCII and binary), OBJ, PLY (ASCII and binary),
//! glTF 2.0 (`.gltf` with embedded or adjacent buffers, `.glb`), all into one
//! validated [`TriMesh`] in millimetres.
//!
//! Units: STL, OBJ and PLY do not state units. A mesh whose bounding box is
//! smaller than 1 in every direction is taken to be in metres and **refused**
//! unless [`MeshReadOptions::units`] says what it is (`--units m` on the
//! command line); glTF is metres by its specification. Claimed element counts
//! (STL triangle count, PLY element counts, glTF accessor counts) are checked
//! against the data present and against [`ReadLimits::max_voxels`] before
//! anything is allocated from them.

pub mod gltf;
pub mod obj;
pub mod ply;
pub mod stl;

use super::error::{FileError, FileResult, Problem};
use super::limits::ReadLimits;
use crate::mesh::{TriMesh, Units};
use std::path::Path;

/// How to read a mesh file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MeshReadOptions {
    /// Units of the file's coordinates; `None` = as the format states
    /// (glTF: metres) or, when it states none, millimetres — refusing a mesh
    /// that looks like metres (bounding box < 1).
    pub units: Option<Units>,
    /// Limits on what a file may claim (`max_voxels` bounds the number of
    /// vertices and triangles).
    pub limits: ReadLimits,
}

/// Mesh file formats recognised by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// `.stl`
    Stl,
    /// `.obj`
    Obj,
    /// `.ply`
    Ply,
    /// `.gltf` (JSON)
    Gltf,
    /// `.glb` (binary glTF)
    Glb,
}

impl MeshFormat {
    /// The format a file name implies, if it is a mesh format.
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_string_lossy().to_ascii_lowercase();
        Some(match ext.as_str() {
            "stl" => Self::Stl,
            "obj" => Self::Obj,
            "ply" => Self::Ply,
            "gltf" => Self::Gltf,
            "glb" => Self::Glb,
            _ => return None,
        })
    }

    /// Lower-case name (`stl`, `obj`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::Stl => "stl",
            Self::Obj => "obj",
            Self::Ply => "ply",
            Self::Gltf => "gltf",
            Self::Glb => "glb",
        }
    }
}

/// What a format parser returns: raw coordinates in file units.
#[derive(Debug, Clone, Default)]
pub(crate) struct RawMesh {
    pub vertices: Vec<[f64; 3]>,
    pub faces: Vec<[u32; 3]>,
    /// Units the format itself states (glTF: metres).
    pub units: Option<Units>,
}

/// Checks a claimed element count against the limit.
pub(crate) fn check_count(claimed: u128, limits: &ReadLimits) -> Result<(), Problem> {
    if claimed > u128::from(limits.max_voxels) {
        return Err(Problem::TooLarge {
            claimed,
            limit: limits.max_voxels,
        });
    }
    Ok(())
}

/// Reads a mesh file (format from its extension) into millimetres.
pub fn read_mesh(path: impl AsRef<Path>, options: &MeshReadOptions) -> FileResult<TriMesh> {
    let path = path.as_ref();
    read_inner(path, options).map_err(|p| FileError::new(path, p))
}

fn read_inner(path: &Path, options: &MeshReadOptions) -> Result<TriMesh, Problem> {
    let format = MeshFormat::from_path(path).ok_or_else(|| {
        Problem::Unsupported(
            "file type (meshes are read from .stl, .obj, .ply, .gltf, .glb)".into(),
        )
    })?;
    let bytes = std::fs::read(path)?;
    let raw = match format {
        MeshFormat::Stl => stl::parse(&bytes, &options.limits)?,
        MeshFormat::Obj => obj::parse(&bytes, &options.limits)?,
        MeshFormat::Ply => ply::parse(&bytes, &options.limits)?,
        MeshFormat::Gltf | MeshFormat::Glb => {
            let dir = path.parent().unwrap_or(Path::new("."));
            gltf::parse(&bytes, dir, &options.limits)?
        }
    };
    finish(raw, options.units)
}

/// Validates raw coordinates and applies the units rule.
pub(crate) fn finish(raw: RawMesh, units: Option<Units>) -> Result<TriMesh, Problem> {
    let stated = units.or(raw.units);
    let mesh = TriMesh::from_file_units(raw.vertices, raw.faces, stated.unwrap_or(Units::Mm))
        .map_err(|e| Problem::Content(e.to_string()))?;
    if stated.is_none() {
        let e = mesh.extent_mm();
        if Units::guess(e) == Units::M {
            return Err(Problem::Content(format!(
                "the mesh's bounding box is {:.4} × {:.4} × {:.4}: smaller than 1 in every \
                 direction, so it looks like metres, not millimetres; give `--units m` to read \
                 it as metres (or `--units mm` if it really is that small)",
                e[0], e[1], e[2]
            )));
        }
    }
    Ok(mesh)
}
