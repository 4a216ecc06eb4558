//! Export of a slice stack as a CFD-ready surface: builds the surface
//! ([`crate::surface::surface_from_stack`]) and writes, under `OUT/meshes/`,
//!
//! * `NAME.glb` and `NAME.gltf` — glTF 2.0, metres, glTF axes (+X patient
//!   left, +Y superior, +Z anterior), one mesh + node per patch (`wall`,
//!   `inlet_right`, `inlet_left`, `outlet`) with normals; `asset.extras`
//!   holds units, frame and provenance, each node's `extras` its patch data;
//! * `NAME_multisolid.stl` — ASCII, one `solid` per patch, aligned
//!   true-size frame in mm (or metres);
//! * `NAME.stl` — binary STL of the whole closed surface, same frame/units;
//! * `NAME_surface.json` — the [`SurfaceReport`] (checks and measurements);
//! * an OpenFOAM case (default `meshes/NAME_openfoam/`, see
//!   [`crate::io::openfoam`]).
//!
//! A surface with defects (not closed, not outward, several components,
//! self-intersections) is refused with the numbers and nothing is written,
//! unless `allow_defects` is set (then it is written with a warning). Every
//! file is written atomically.

use crate::io::atomic::write_bytes;
use crate::io::mesh::{gltf, stl};
use crate::io::openfoam;
use crate::mesh::Units;
use crate::slice::SliceStack;
use crate::surface::{CfdSurface, Patch, SurfaceParams, SurfaceReport, surface_from_stack};
use anyhow::Context;
use std::path::{Path, PathBuf};

/// How to export.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    /// File stem: `average` or the subject id.
    pub name: String,
    /// Units of the two STL files (the OpenFOAM case is always metres).
    pub stl_units: Units,
    /// Write a surface with defects (with a warning) instead of refusing it.
    pub allow_defects: bool,
    /// Folder of the OpenFOAM case; `None` = `OUT/meshes/NAME_openfoam`.
    pub openfoam: Option<PathBuf>,
    /// Background cell size of the OpenFOAM case, mm.
    pub openfoam_cell_mm: f64,
    /// What the stack is (goes into the glTF extras), e.g. the study and input file.
    pub provenance: serde_json::Value,
}

impl Default for ExportOptions {
    fn default() -> Self {
        Self {
            name: "average".into(),
            stl_units: Units::Mm,
            allow_defects: false,
            openfoam: None,
            openfoam_cell_mm: 1.5,
            provenance: serde_json::Value::Null,
        }
    }
}

/// What was written.
#[derive(Debug, Clone)]
pub struct ExportOutcome {
    /// The surface (mesh, patches, report).
    pub surface: CfdSurface,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The OpenFOAM case folder.
    pub openfoam: PathBuf,
    /// Seconds spent building the surface and writing.
    pub seconds_surface: f64,
    /// Seconds spent writing.
    pub seconds_write: f64,
}

/// The `extras` of the glTF asset.
fn asset_extras(
    report: &SurfaceReport,
    opts: &ExportOptions,
    params: &SurfaceParams,
) -> serde_json::Value {
    serde_json::json!({
        "units": "m",
        "frame": "rhinomorph aligned anatomical frame at true size (origin AMS; aligned +x patient left, +y AMS to choana, +z superior), in glTF axes: +X patient left, +Y superior, +Z anterior (X, Y, Z) = (x, z, -y) / 1000",
        "ams_choana_mm": report.ams_choana_mm,
        "patches": Patch::ALL.iter().map(|p| p.name()).collect::<Vec<_>>(),
        "stack_volume_m3": report.stack_volume_mm3 * 1e-9,
        "volume_m3": report.volume_mm3 * 1e-9,
        "genus": report.genus,
        "decimation": report.decimation,
        "handles": report.handles,
        "caps": report.caps.iter().map(|c| serde_json::json!({
            "patch": c.patch.name(),
            "slice": c.slice,
            "y_normalised_mm": c.y_normalised_mm,
            "plane_z_m": -c.y_mm / 1000.0,
            "area_m2": c.area_mm2 * 1e-6,
            "stack_area_m2": c.stack_area_mm2 * 1e-6,
        })).collect::<Vec<_>>(),
        "inside_point_m": gltf::to_gltf_axes(report.inside_point_mm),
        "params": params,
        "provenance": {
            "generator": format!("rhinomorph {}", env!("CARGO_PKG_VERSION")),
            "name": opts.name,
            "source": opts.provenance,
        },
    })
}

/// Builds the surface of `stack` (true size `ams_choana_mm`) and writes
/// `out/meshes/` (see the module docs).
pub fn export(
    stack: &SliceStack,
    ams_choana_mm: f64,
    params: &SurfaceParams,
    out: &Path,
    opts: &ExportOptions,
) -> anyhow::Result<ExportOutcome> {
    anyhow::ensure!(
        opts.openfoam_cell_mm.is_finite() && opts.openfoam_cell_mm > 0.0,
        "OpenFOAM cell size {} mm must be > 0",
        opts.openfoam_cell_mm
    );
    let t0 = std::time::Instant::now();
    let surface = surface_from_stack(stack, ams_choana_mm, params)
        .with_context(|| format!("surface of `{}`", opts.name))?;
    let seconds_surface = t0.elapsed().as_secs_f64();
    let r = &surface.report;
    if !r.defects.is_empty() {
        let list = r.defects.join("; ");
        if opts.allow_defects {
            tracing::warn!(
                "surface of `{}` has defects ({list}); written anyway (--allow-defects)",
                opts.name
            );
        } else {
            anyhow::bail!(
                "the surface of `{}` fails the CFD checks: {list} ({} vertices, {} triangles); \
                 nothing written (give --allow-defects to write it anyway)",
                opts.name,
                r.vertices,
                r.triangles
            );
        }
    }
    for w in &r.warnings {
        tracing::warn!("{}: {w}", opts.name);
    }
    let t1 = std::time::Instant::now();
    let meshes = out.join("meshes");
    let name = &opts.name;
    let v = surface.mesh.vertices();
    // A patch without triangles (a defect, so only with --allow-defects)
    // cannot be a glTF primitive or an OpenFOAM patch: it is left out.
    let patch_faces: Vec<(Patch, Vec<[u32; 3]>)> = Patch::ALL
        .iter()
        .map(|&p| (p, surface.patch_faces(p)))
        .filter(|(p, f)| {
            if f.is_empty() {
                tracing::warn!("{name}: patch `{}` has no triangle; left out", p.name());
            }
            !f.is_empty()
        })
        .collect();
    let parts: Vec<gltf::GltfPart<'_>> = patch_faces
        .iter()
        .map(|(p, f)| gltf::GltfPart {
            name: p.name(),
            faces: f,
            extras: serde_json::json!({
                "patch": p.name(),
                "type": if *p == Patch::Wall { "wall" } else { "patch" },
                "triangles": f.len(),
            }),
        })
        .collect();
    let extras = asset_extras(r, opts, params);
    let scale = 1.0 / opts.stl_units.to_mm();
    let named: Vec<(&str, Vec<[u32; 3]>)> = patch_faces
        .iter()
        .map(|(p, f)| (p.name(), f.clone()))
        .collect();
    // The encodings are independent: made side by side.
    let encode_gltf = || -> anyhow::Result<(Vec<u8>, Vec<u8>)> {
        let glb = gltf::encode_parts(v, &parts, extras.clone(), true)
            .map_err(|e| anyhow::anyhow!("glTF of `{name}`: {e}"))?;
        let json = gltf::encode_parts(v, &parts, extras.clone(), false)
            .map_err(|e| anyhow::anyhow!("glTF of `{name}`: {e}"))?;
        Ok((glb, json))
    };
    let encode_binary = || {
        let scaled: Vec<[f64; 3]> = v.iter().map(|p| p.map(|c| c * scale)).collect();
        stl::encode_binary(&scaled, surface.mesh.faces())
    };
    // One binary STL per patch (metres) for OpenFOAM: a fifth of the ASCII
    // size (the CT average's wall was 161 MB as ASCII); the patch is named
    // by its `triSurfaceMesh` entry, and in the header.
    let encode_foam = || -> Vec<Vec<u8>> {
        let metres: Vec<[f64; 3]> = v.iter().map(|p| p.map(|c| c * 0.001)).collect();
        named
            .iter()
            .map(|(n, f)| {
                stl::encode_binary_titled(&format!("rhinomorph patch {n} (m)"), &metres, f)
            })
            .collect()
    };
    let (gltfs, (multi, (binary, foam_stls))) = rayon::join(encode_gltf, || {
        rayon::join(
            || stl::encode_multisolid(v, &named, scale),
            || rayon::join(encode_binary, encode_foam),
        )
    });
    let (glb, gltf_json) = gltfs?;
    let report_json = serde_json::to_vec_pretty(r)?;

    // OpenFOAM case (metres, aligned frame).
    let case = opts
        .openfoam
        .clone()
        .unwrap_or_else(|| meshes.join(format!("{name}_openfoam")));
    let (lo, hi) = surface.mesh.bbox();
    let loc = r.inside_point_mm;
    let spec = openfoam::CaseSpec {
        bbox_min_m: lo.map(|c| c / 1000.0),
        bbox_max_m: hi.map(|c| c / 1000.0),
        cell_m: opts.openfoam_cell_mm / 1000.0,
        surface_level: (1, 1),
        // Off the lattice of the background cells by an odd fraction.
        location_m: [
            (loc[0] + 0.0137) / 1000.0,
            (loc[1] + 0.0113) / 1000.0,
            (loc[2] + 0.0171) / 1000.0,
        ],
        patches: patch_faces
            .iter()
            .map(|(p, _)| (p.name().to_string(), *p == Patch::Wall))
            .collect(),
    };

    let mut files = Vec::new();
    let mut put = |path: PathBuf, bytes: &[u8]| -> anyhow::Result<()> {
        write_bytes(&path, bytes)?;
        files.push(path);
        Ok(())
    };
    put(meshes.join(format!("{name}.glb")), &glb)?;
    put(meshes.join(format!("{name}.gltf")), &gltf_json)?;
    put(
        meshes.join(format!("{name}_multisolid.stl")),
        multi.as_bytes(),
    )?;
    put(meshes.join(format!("{name}.stl")), &binary)?;
    put(meshes.join(format!("{name}_surface.json")), &report_json)?;
    for (rel, bytes) in openfoam::case_files(&spec, foam_stls) {
        put(case.join(rel), &bytes)?;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let allrun = case.join("Allrun");
        let _ = std::fs::set_permissions(&allrun, std::fs::Permissions::from_mode(0o755));
    }
    let seconds_write = t1.elapsed().as_secs_f64();
    Ok(ExportOutcome {
        surface,
        files,
        openfoam: case,
        seconds_surface,
        seconds_write,
    })
}

/// One line for the terminal.
pub fn summary(o: &ExportOutcome) -> String {
    let r = &o.surface.report;
    let caps: Vec<String> = r
        .caps
        .iter()
        .map(|c| {
            format!(
                "{} {:.1} mm² (stack {:.1})",
                c.patch.name(),
                c.area_mm2,
                c.stack_area_mm2
            )
        })
        .collect();
    let decimated = r.decimation.as_ref().map_or(String::new(), |d| {
        format!(
            " (decimated from {} triangles, volume {:+.2} %)",
            d.triangles_before,
            100.0 * d.volume_change
        )
    });
    let handles = r.handles.as_ref().map_or(String::new(), |h| {
        format!(
            " (before removing handles < {} mm: {}; {} air bridges and {} tissue pillars cut{})",
            h.max_size_mm,
            h.genus_before.map_or("?".to_string(), |g| g.to_string()),
            h.air_bridges,
            h.tissue_pillars,
            if h.reverted { ", undone" } else { "" }
        )
    });
    format!(
        "surface: {} vertices, {} triangles{decimated}, genus {}{handles}, volume {:.0} mm³ (stack {:.0}, smoothing {:+.2} %, {} Taubin pairs), {} self-intersecting triangles; caps: {}; {:.1} s + {:.1} s writing",
        r.vertices,
        r.triangles,
        r.genus.map_or("?".to_string(), |g| g.to_string()),
        r.volume_mm3,
        r.stack_volume_mm3,
        100.0 * r.volume_change,
        r.taubin_iterations,
        r.self_intersecting_faces,
        caps.join(", "),
        o.seconds_surface,
        o.seconds_write
    )
}
