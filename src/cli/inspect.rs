//! `rhinomorph inspect FILE [--json] [--units mm|m]`: rasters (NRRD, NIfTI)
//! and surface meshes (STL, OBJ, PLY, glTF/GLB), chosen by file extension.

use super::GlobalArgs;
use crate::io::mesh::{MeshFormat, MeshReadOptions, read_mesh};
use crate::mesh::Units;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// A volume or image (.nrrd, .nhdr, .seg.nrrd, .nii, .nii.gz) or a
    /// surface mesh (.stl, .obj, .ply, .gltf, .glb).
    pub file: PathBuf,
    /// Print one JSON document on stdout instead of text.
    #[arg(long)]
    pub json: bool,
    /// Units of a mesh file's coordinates (`mm` or `m`). Without it a mesh
    /// whose bounding box is below 1 in every direction (metres) is refused.
    #[arg(long, value_name = "mm|m")]
    pub units: Option<Units>,
}

/// Runs `inspect`.
pub fn run(global: &GlobalArgs, args: InspectArgs) -> anyhow::Result<()> {
    if let Some(format) = MeshFormat::from_path(&args.file) {
        let options = MeshReadOptions {
            units: args.units,
            limits: global.limits(),
        };
        let mesh = read_mesh(&args.file, &options)?;
        let summary = mesh.summary(&args.file.display().to_string(), format.name());
        if args.json {
            println!("{}", serde_json::to_string_pretty(&summary)?);
        } else {
            print!("{}", summary.to_text());
        }
        return Ok(());
    }
    if args.units.is_some() {
        anyhow::bail!(
            "{}: --units applies to mesh files (.stl, .obj, .ply, .gltf, .glb) only",
            args.file.display()
        );
    }
    let summary = crate::inspect::inspect_raster(&args.file, &global.limits())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", summary.to_text());
    }
    Ok(())
}
