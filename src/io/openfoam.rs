//! An OpenFOAM case for meshing a closed, patched surface with
//! `snappyHexMesh` (written, not run): `constant/triSurface/NAME.stl`, one
//! binary STL in metres per patch (`wall.stl`, `inlet_right.stl`,
//! `inlet_left.stl`, `outlet.stl`; together the closed surface, sharing
//! their rim vertices), `system/blockMeshDict` (a background box around
//! the surface), `system/snappyHexMeshDict` (castellation + snapping, no
//! layers; each STL is one `triSurfaceMesh` geometry of the patch's name
//! and becomes a patch of that name, `wall` of type `wall`, the others
//! `patch`; `locationInMesh` a point inside the airway),
//! `system/controlDict`, `fvSchemes`, `fvSolution`, and `Allrun` with the
//! commands. The dictionaries follow the OpenFOAM v1912 (ESI) tutorials
//! (`incompressible/simpleFoam/motorBike`), which is what Debian ships.

/// What the case needs to know.
#[derive(Debug, Clone)]
pub struct CaseSpec {
    /// Bounding box of the surface, metres.
    pub bbox_min_m: [f64; 3],
    /// Bounding box of the surface, metres.
    pub bbox_max_m: [f64; 3],
    /// Background cell size, metres.
    pub cell_m: f64,
    /// Refinement level (min, max) at the surface.
    pub surface_level: (u32, u32),
    /// A point inside the region to keep, metres.
    pub location_m: [f64; 3],
    /// Patch names (one `constant/triSurface/NAME.stl` each) and whether each is a wall.
    pub patches: Vec<(String, bool)>,
}

fn header(class: &str, object: &str, location: &str) -> String {
    format!(
        "/*--------------------------------*- C++ -*----------------------------------*\\\n\
         | Written by rhinomorph {}                                                 |\n\
         \\*---------------------------------------------------------------------------*/\n\
         FoamFile\n{{\n    version     2.0;\n    format      ascii;\n    class       {class};\n    \
         location    \"{location}\";\n    object      {object};\n}}\n\n",
        env!("CARGO_PKG_VERSION")
    )
}

/// The case's files: (path relative to the case folder, contents).
/// `patch_stls` holds one STL in metres per patch of `spec.patches` (in the
/// same order; binary, which OpenFOAM's `triSurfaceMesh` reads as well as
/// ASCII), written as `constant/triSurface/NAME.stl`.
pub fn case_files(spec: &CaseSpec, patch_stls: Vec<Vec<u8>>) -> Vec<(String, Vec<u8>)> {
    assert_eq!(
        patch_stls.len(),
        spec.patches.len(),
        "one STL per patch of the case"
    );
    let margin = 2.0 * spec.cell_m;
    let lo = spec.bbox_min_m.map(|c| c - margin);
    let hi0 = spec.bbox_max_m.map(|c| c + margin);
    let n = [0, 1, 2].map(|a| ((hi0[a] - lo[a]) / spec.cell_m).ceil().max(1.0) as usize);
    let hi = [0, 1, 2].map(|a| lo[a] + n[a] as f64 * spec.cell_m);
    let v = |x: f64, y: f64, z: f64| format!("    ({x:.9} {y:.9} {z:.9})\n");
    let mut block = header("dictionary", "blockMeshDict", "system");
    block.push_str("convertToMeters 1;\n\nvertices\n(\n");
    for (x, y, z) in [
        (lo[0], lo[1], lo[2]),
        (hi[0], lo[1], lo[2]),
        (hi[0], hi[1], lo[2]),
        (lo[0], hi[1], lo[2]),
        (lo[0], lo[1], hi[2]),
        (hi[0], lo[1], hi[2]),
        (hi[0], hi[1], hi[2]),
        (lo[0], hi[1], hi[2]),
    ] {
        block.push_str(&v(x, y, z));
    }
    block.push_str(&format!(
        ");\n\nblocks\n(\n    hex (0 1 2 3 4 5 6 7) ({} {} {}) simpleGrading (1 1 1)\n);\n\n\
         edges\n(\n);\n\nboundary\n(\n    background\n    {{\n        type patch;\n        faces\n        (\n            \
         (3 7 6 2)\n            (0 4 7 3)\n            (2 6 5 1)\n            (1 5 4 0)\n            \
         (0 3 2 1)\n            (4 5 6 7)\n        );\n    }}\n);\n\nmergePatchPairs\n(\n);\n",
        n[0], n[1], n[2]
    ));

    let mut geometry = String::new();
    let mut refine = String::new();
    for (name, wall) in &spec.patches {
        geometry.push_str(&format!(
            "    {name}.stl\n    {{\n        type triSurfaceMesh;\n        name {name};\n    }}\n"
        ));
        refine.push_str(&format!(
            "        {name}\n        {{\n            level ({} {});\n            \
             patchInfo {{ type {}; }}\n        }}\n",
            spec.surface_level.0,
            spec.surface_level.1,
            if *wall { "wall" } else { "patch" }
        ));
    }
    let l = spec.location_m;
    let mut snappy = header("dictionary", "snappyHexMeshDict", "system");
    snappy.push_str(&format!(
        "castellatedMesh true;\nsnap            true;\naddLayers       false;\n\n\
geometry\n{{\n{geometry}}}\n\n\
castellatedMeshControls\n{{\n    maxLocalCells 2000000;\n    maxGlobalCells 4000000;\n    minRefinementCells 0;\n    maxLoadUnbalance 0.10;\n    nCellsBetweenLevels 2;\n\n    features\n    (\n    );\n\n    \
refinementSurfaces\n    {{\n{refine}    }}\n\n    \
resolveFeatureAngle 30;\n\n    refinementRegions\n    {{\n    }}\n\n    locationInMesh ({lx:.9} {ly:.9} {lz:.9});\n    allowFreeStandingZoneFaces true;\n}}\n\n\
snapControls\n{{\n    nSmoothPatch 3;\n    tolerance 2.0;\n    nSolveIter 30;\n    nRelaxIter 5;\n    nFeatureSnapIter 10;\n    implicitFeatureSnap true;\n    explicitFeatureSnap false;\n    multiRegionFeatureSnap false;\n}}\n\n\
addLayersControls\n{{\n    relativeSizes true;\n    layers\n    {{\n    }}\n    expansionRatio 1.0;\n    finalLayerThickness 0.3;\n    minThickness 0.1;\n    nGrow 0;\n    featureAngle 60;\n    slipFeatureAngle 30;\n    nRelaxIter 3;\n    nSmoothSurfaceNormals 1;\n    nSmoothNormals 3;\n    nSmoothThickness 10;\n    maxFaceThicknessRatio 0.5;\n    maxThicknessToMedialRatio 0.3;\n    minMedialAxisAngle 90;\n    nBufferCellsNoExtrude 0;\n    nLayerIter 50;\n}}\n\n\
meshQualityControls\n{{\n    maxNonOrtho 65;\n    maxBoundarySkewness 4;\n    maxInternalSkewness 3.5;\n    maxConcave 80;\n    minVol 1e-18;\n    minTetQuality 1e-15;\n    minArea -1;\n    minTwist 0.02;\n    minDeterminant 0.001;\n    minFaceWeight 0.05;\n    minVolRatio 0.01;\n    minTriangleTwist -1;\n    nSmoothScale 4;\n    errorReduction 0.75;\n    relaxed\n    {{\n        maxNonOrtho 75;\n    }}\n}}\n\n\
mergeTolerance 1e-6;\n",
        lx = l[0],
        ly = l[1],
        lz = l[2],
    ));

    let mut control = header("dictionary", "controlDict", "system");
    control.push_str(
        "application     simpleFoam;\nstartFrom       startTime;\nstartTime       0;\nstopAt          endTime;\n\
endTime         500;\ndeltaT          1;\nwriteControl    timeStep;\nwriteInterval   100;\npurgeWrite      0;\n\
writeFormat     ascii;\nwritePrecision  8;\nwriteCompression off;\ntimeFormat      general;\ntimePrecision   6;\n\
runTimeModifiable true;\n",
    );
    let mut schemes = header("dictionary", "fvSchemes", "system");
    schemes.push_str(
        "ddtSchemes\n{\n    default steadyState;\n}\n\ngradSchemes\n{\n    default Gauss linear;\n}\n\n\
divSchemes\n{\n    default none;\n}\n\nlaplacianSchemes\n{\n    default Gauss linear corrected;\n}\n\n\
interpolationSchemes\n{\n    default linear;\n}\n\nsnGradSchemes\n{\n    default corrected;\n}\n",
    );
    let mut solution = header("dictionary", "fvSolution", "system");
    solution.push_str("solvers\n{\n}\n\nSIMPLE\n{\n}\n");
    let allrun = "#!/bin/bash\n\
# Meshes the airway surface (constant/triSurface/*.stl, one per patch, metres) with OpenFOAM:\n\
# a background box, castellation and snapping to the surface, then the mesh check.\n\
# Patches: inlet_right, inlet_left, outlet (type patch) and wall (type wall).\n\
# Debian: apt-get install openfoam puts the commands on PATH; their environment\n\
# comes from /usr/share/openfoam/etc/bashrc (sourced here when not yet set).\n\
if [ -z \"$WM_PROJECT_DIR\" ] && [ -f /usr/share/openfoam/etc/bashrc ]; then\n\
    . /usr/share/openfoam/etc/bashrc\n\
fi\n\
cd \"$(dirname \"$0\")\" || exit 1\n\
blockMesh > log.blockMesh 2>&1 || { echo 'blockMesh failed (log.blockMesh)'; exit 1; }\n\
snappyHexMesh -overwrite > log.snappyHexMesh 2>&1 || { echo 'snappyHexMesh failed (log.snappyHexMesh)'; exit 1; }\n\
checkMesh > log.checkMesh 2>&1\n\
grep -q 'Mesh OK.' log.checkMesh && echo 'Mesh OK.' || { echo 'checkMesh found problems (log.checkMesh)'; exit 1; }\n"
        .to_string();
    let mut files: Vec<(String, Vec<u8>)> = spec
        .patches
        .iter()
        .zip(patch_stls)
        .map(|((name, _), stl)| (format!("constant/triSurface/{name}.stl"), stl))
        .collect();
    files.extend(
        [
            ("system/blockMeshDict", block),
            ("system/snappyHexMeshDict", snappy),
            ("system/controlDict", control),
            ("system/fvSchemes", schemes),
            ("system/fvSolution", solution),
            ("Allrun", allrun),
        ]
        .map(|(path, text)| (path.to_string(), text.into_bytes())),
    );
    files
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_background_box_covers_the_surface_with_whole_cells() {
        let spec = CaseSpec {
            bbox_min_m: [-0.02, 0.0, -0.03],
            bbox_max_m: [0.02, 0.07, 0.03],
            cell_m: 0.0015,
            surface_level: (1, 1),
            location_m: [0.0, 0.03, 0.0],
            patches: vec![("wall".into(), true), ("outlet".into(), false)],
        };
        let files = case_files(
            &spec,
            vec![b"wall bytes".to_vec(), b"outlet bytes".to_vec()],
        );
        assert_eq!(files[0].0, "constant/triSurface/wall.stl");
        assert_eq!(files[1].0, "constant/triSurface/outlet.stl");
        assert_eq!(files[0].1, b"wall bytes");
        let text = |i: usize| String::from_utf8(files[i].1.clone()).unwrap();
        let block = &text(2);
        // x: (0.04 + 4·0.0015) / 0.0015 = 30.67 → 31 cells; y: 50.67 → 51; z: 44.
        assert!(
            block.contains("hex (0 1 2 3 4 5 6 7) (31 51 44)"),
            "{block}"
        );
        let snappy = &text(3);
        assert!(
            snappy
                .contains("    wall.stl\n    {\n        type triSurfaceMesh;\n        name wall;")
        );
        assert!(
            snappy.contains(
                "    outlet.stl\n    {\n        type triSurfaceMesh;\n        name outlet;"
            )
        );
        assert!(!snappy.contains("airway.stl") && !snappy.contains("        regions\n"));
        assert!(snappy.contains("patchInfo { type wall; }"));
        assert!(snappy.contains("patchInfo { type patch; }"));
        assert!(snappy.contains("locationInMesh (0.000000000 0.030000000 0.000000000);"));
    }
}
