//! Issue 9: the CFD surface of a slice stack — topology, caps, Taubin
//! volume, the glTF/STL round trip, bad input.
//!
//! The stacks are synthetic tubes: a right (class 1) and a left (class 2)
//! circular passage of radius 3 mm at x = ∓4 mm that open posteriorly into
//! one elliptic nasopharynx (class 3), on the normalised grid of the real
//! stacks (0.25 mm pixels, 1 mm slices).

mod common;

use ndarray::Array3;
use rhinomorph::io::mesh::{MeshReadOptions, read_mesh};
use rhinomorph::mesh::Units;
use rhinomorph::pipeline::export::{ExportOptions, export};
use rhinomorph::slice::SliceStack;
use rhinomorph::surface::{Patch, SurfaceError, SurfaceParams, surface_from_stack};

const PX: f64 = 0.25;
const NX: usize = 81; // x −10 … 10 mm
const NZ: usize = 61; // z −7.5 … 7.5 mm

/// Tubes on slices 0..n; `join` = slices from which the nasopharynx is
/// present (None: never, two separate tubes); `bridge` = slices with a bar
/// joining the two tubes (a handle).
fn tubes(n: usize, join: Option<usize>, bridge: Option<std::ops::Range<usize>>) -> SliceStack {
    let x0 = -10.0;
    let z0 = -7.5;
    let classes = Array3::from_shape_fn((NX, n, NZ), |(ix, iy, iz)| {
        let x = x0 + ix as f64 * PX;
        let z = z0 + iz as f64 * PX;
        if let Some(j) = join
            && iy >= j
            && (x / 7.0).powi(2) + (z / 4.5).powi(2) <= 1.0
        {
            return 3;
        }
        if join.is_none_or(|j| iy < j + 4) {
            if (x + 4.0).powi(2) + z * z <= 9.0 {
                return 1;
            }
            if (x - 4.0).powi(2) + z * z <= 9.0 {
                return 2;
            }
        }
        if let Some(b) = &bridge
            && b.contains(&iy)
            && x.abs() <= 4.0
            && z.abs() <= 1.0
        {
            return 4;
        }
        0
    });
    SliceStack {
        classes,
        origin_mm: [x0, -5.0, z0],
        pixel_mm: PX,
        spacing_mm: 1.0,
        clipped_voxels: 0,
    }
}

#[test]
fn tubes_give_one_closed_outward_genus_0_surface_with_planar_caps() {
    let st = tubes(40, Some(25), None);
    // Shown at AMS–choana 48 mm: true size = 0.8 × normalised.
    let s = surface_from_stack(&st, 48.0, &SurfaceParams::default()).unwrap();
    let r = &s.report;
    assert!(r.defects.is_empty(), "{:?}", r.defects);
    assert!(
        r.topology.closed && r.topology.consistently_oriented,
        "{:?}",
        r.topology
    );
    assert_eq!(r.components, 1);
    assert_eq!(r.genus, Some(0));
    assert_eq!(r.self_intersecting_faces, 0);
    assert!(r.volume_mm3 > 0.0);
    // Taubin: all 10 pairs, volume within 2 % of the unsmoothed surface.
    assert_eq!(r.taubin_iterations, 10);
    assert!(r.volume_change.abs() < 0.02, "{}", r.volume_change);
    // Volume within 3 % of the stack's voxel volume.
    let dv = r.volume_mm3 / r.stack_volume_mm3 - 1.0;
    assert!(
        dv.abs() < 0.03,
        "volume {} vs stack {}",
        r.volume_mm3,
        r.stack_volume_mm3
    );
    // Cut planes: inlet 2 mm behind the first slice (slice 2), outlet 1 mm
    // in front of the last (slice 38).
    let k = 0.8;
    for c in &r.caps {
        assert_eq!(c.slice, if c.patch == Patch::Outlet { 38 } else { 2 });
        assert!(c.planarity_mm < 1e-9, "{:?}", c);
        let d = c.area_mm2 / c.stack_area_mm2 - 1.0;
        assert!(d.abs() < 0.05, "{:?}: {d}", c);
        // And against the analytic disc / ellipse (true size).
        let exact = if c.patch == Patch::Outlet {
            std::f64::consts::PI * 7.0 * 4.5 * k * k
        } else {
            std::f64::consts::PI * 9.0 * k * k
        };
        assert!(
            (c.area_mm2 / exact - 1.0).abs() < 0.05,
            "{:?} vs {exact}",
            c
        );
    }
    // The right inlet is at x < 0 (patient right), the left at x > 0, both
    // on the plane y = (−5 + 2)·0.8 mm.
    for (patch, sign) in [(Patch::InletRight, -1.0), (Patch::InletLeft, 1.0)] {
        let f = s.patch_faces(patch);
        assert!(!f.is_empty());
        for t in &f {
            for &i in t {
                let v = s.mesh.vertices()[i as usize];
                assert!(v[0] * sign > 0.0, "{patch:?} vertex {v:?}");
                assert_eq!(v[1], -3.0 * k);
            }
        }
    }
    // Patches share vertices: every cap's rim vertex is also a wall vertex.
    let wall: std::collections::HashSet<u32> = s
        .patch_faces(Patch::Wall)
        .iter()
        .flatten()
        .copied()
        .collect();
    let outlet: std::collections::HashSet<u32> = s
        .patch_faces(Patch::Outlet)
        .iter()
        .flatten()
        .copied()
        .collect();
    let shared = outlet.intersection(&wall).count();
    assert!(
        shared > 20,
        "only {shared} outlet vertices are wall vertices"
    );
    // The inside point is inside the nasopharynx ellipse and between the caps.
    let p = r.inside_point_mm;
    assert!(
        (p[0] / (7.0 * k)).powi(2) + (p[2] / (4.5 * k)).powi(2) < 1.0,
        "{p:?}"
    );
    assert!(p[1] > -3.0 * k && p[1] < 33.0 * k && r.inside_point_depth_mm > 2.0);
}

#[test]
fn cubes_and_tetrahedra_give_the_same_closed_surface_with_a_third_of_the_triangles() {
    use rhinomorph::surface::Extractor;
    let st = tubes(40, Some(25), Some(8..11));
    let cubes = surface_from_stack(&st, 48.0, &SurfaceParams::default()).unwrap();
    let p: SurfaceParams = toml::from_str("extractor = \"tetrahedra\"").unwrap();
    assert_eq!(p.extractor, Extractor::Tetrahedra);
    let tets = surface_from_stack(&st, 48.0, &p).unwrap();
    for s in [&cubes, &tets] {
        let r = &s.report;
        assert!(r.defects.is_empty(), "{:?}", r.defects);
        assert!(r.topology.closed && r.topology.consistently_oriented);
        assert_eq!(
            (r.components, r.genus, r.self_intersecting_faces),
            (1, Some(1), 0)
        );
    }
    let (c, t) = (&cubes.report, &tets.report);
    let ratio = t.triangles as f64 / c.triangles as f64;
    assert!((2.7..3.5).contains(&ratio), "{ratio}");
    assert!(
        (c.volume_mm3 / t.volume_mm3 - 1.0).abs() < 0.005,
        "{c:?} vs {t:?}"
    );
    for (a, b) in c.caps.iter().zip(&t.caps) {
        assert_eq!(a.patch, b.patch);
        assert!(
            (a.area_mm2 / b.area_mm2 - 1.0).abs() < 0.01,
            "{a:?} vs {b:?}"
        );
    }
}

#[test]
fn a_bridge_between_the_tubes_is_one_handle() {
    let st = tubes(40, Some(25), Some(8..11));
    let s = surface_from_stack(&st, 60.0, &SurfaceParams::default()).unwrap();
    assert!(s.report.defects.is_empty(), "{:?}", s.report.defects);
    assert_eq!(s.report.genus, Some(1));
    assert!(s.report.handles.is_none());
}

#[test]
fn handles_thinner_than_the_limit_are_cut_thicker_ones_kept() {
    // The bar between the tubes is 2 mm thick (z) and 3 slices long (y).
    let st = tubes(40, Some(25), Some(8..11));
    let with = |x: f64| SurfaceParams {
        remove_handles_mm: Some(x),
        ..Default::default()
    };
    let plain = surface_from_stack(&st, 60.0, &SurfaceParams::default()).unwrap();
    // 3 mm: the bar is a handle below the limit, cut; genus 1 → 0.
    let cut = surface_from_stack(&st, 60.0, &with(3.0)).unwrap();
    let h = cut.report.handles.as_ref().unwrap();
    eprintln!("{h:?}");
    assert!(cut.report.defects.is_empty(), "{:?}", cut.report.defects);
    assert_eq!((h.genus_before, h.genus_after), (Some(1), Some(0)));
    assert_eq!(cut.report.genus, Some(0));
    assert_eq!((h.air_bridges, h.tissue_pillars, h.reverted), (1, 0, false));
    // At least the narrowest part of the gap between the tubes (x −1 … 1 mm =
    // 9 pixels, |z| ≤ 0.25 mm = 3 pixels, over the bar's 3 slices) and less
    // than the whole bar between the circles.
    assert!(
        h.voxels_to_tissue >= 9 * 3 * 3 && h.voxels_to_tissue < 3 * 9 * 3 * 9,
        "{h:?}"
    );
    assert_eq!(h.voxels_to_air, 0);
    // The volume falls by about the bar's: 2 × 2 × 3 mm³ = 12 mm³ (± its rounding).
    let dv = plain.report.volume_mm3 - cut.report.volume_mm3;
    assert!(dv > 6.0 && dv < 20.0, "{dv}");
    // 1.5 mm: the bar is thicker, kept; nothing edited.
    let kept = surface_from_stack(&st, 60.0, &with(1.5)).unwrap();
    let h = kept.report.handles.as_ref().unwrap();
    assert_eq!((h.genus_before, h.genus_after), (Some(1), Some(1)));
    assert_eq!(
        (h.air_bridges, h.voxels_to_tissue, h.voxels_to_air),
        (0, 0, 0)
    );
    assert_eq!(kept.report.triangles, plain.report.triangles);
    // Without a bridge, 3 mm changes nothing (the tubes are 6 mm wide).
    let tubes_only = tubes(40, Some(25), None);
    let a = surface_from_stack(&tubes_only, 60.0, &with(3.0)).unwrap();
    let b = surface_from_stack(&tubes_only, 60.0, &SurfaceParams::default()).unwrap();
    let h = a.report.handles.as_ref().unwrap();
    assert_eq!(
        (h.genus_before, h.genus_after, h.air_bridges),
        (Some(0), Some(0), 0)
    );
    assert_eq!(a.report.triangles, b.report.triangles);
    // A bad limit is refused.
    assert!(matches!(
        surface_from_stack(&st, 60.0, &with(-1.0)),
        Err(SurfaceError::Param {
            field: "remove_handles_mm",
            ..
        })
    ));
}

#[test]
fn glb_and_stl_read_back_with_the_same_vertices_bounds_and_triangles() {
    let st = tubes(30, Some(18), None);
    let dir = tempfile::tempdir().unwrap();
    let opts = ExportOptions {
        name: "tubes".into(),
        ..Default::default()
    };
    let o = export(&st, 54.0, &SurfaceParams::default(), dir.path(), &opts).unwrap();
    let m = &o.surface.mesh;
    let meshes = dir.path().join("meshes");
    for f in [
        "tubes.glb",
        "tubes.gltf",
        "tubes_multisolid.stl",
        "tubes.stl",
        "tubes_surface.json",
    ] {
        assert!(meshes.join(f).is_file(), "{f}");
    }
    let (lo, hi) = m.bbox();
    // glTF, read with the gltf crate: nodes named by patch, per-node vertex counts.
    let g = gltf::Gltf::from_slice(&std::fs::read(meshes.join("tubes.glb")).unwrap()).unwrap();
    let blob = g.blob.clone().unwrap();
    let doc = &g.document;
    let mut names: Vec<String> = doc
        .nodes()
        .map(|n| n.name().unwrap_or("").to_string())
        .collect();
    names.sort();
    assert_eq!(names, ["inlet_left", "inlet_right", "outlet", "wall"]);
    let mut glb_lo = [f64::INFINITY; 3];
    let mut glb_hi = [f64::NEG_INFINITY; 3];
    for node in doc.nodes() {
        let patch = Patch::ALL
            .iter()
            .find(|p| Some(p.name()) == node.name())
            .unwrap();
        let faces = o.surface.patch_faces(*patch);
        let mut used: Vec<u32> = faces.iter().flatten().copied().collect();
        used.sort_unstable();
        used.dedup();
        let mesh = node.mesh().unwrap();
        let prim = mesh.primitives().next().unwrap();
        let reader = prim.reader(|_| Some(&blob[..]));
        let pos: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
        let nrm: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
        let idx: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
        assert_eq!(pos.len(), used.len(), "{}", patch.name());
        assert_eq!(nrm.len(), used.len());
        assert_eq!(idx.len(), 3 * faces.len());
        for n in &nrm {
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((l - 1.0).abs() < 1e-5);
        }
        // Cap normals point out of the airway: inlet anterior (+Z), outlet posterior (−Z).
        if *patch != Patch::Wall {
            let mean_z: f32 = nrm.iter().map(|n| n[2]).sum::<f32>() / nrm.len() as f32;
            let want = if *patch == Patch::Outlet { -1.0 } else { 1.0 };
            assert!(
                mean_z * want > 0.5,
                "{} mean normal Z {mean_z}",
                patch.name()
            );
        }
        for p in &pos {
            // glTF (X, Y, Z) = (x, z, −y) / 1000.
            let a = [
                f64::from(p[0]) * 1e3,
                -f64::from(p[2]) * 1e3,
                f64::from(p[1]) * 1e3,
            ];
            for k in 0..3 {
                glb_lo[k] = glb_lo[k].min(a[k]);
                glb_hi[k] = glb_hi[k].max(a[k]);
            }
        }
    }
    for k in 0..3 {
        assert!((glb_lo[k] - lo[k]).abs() < 1e-4 && (glb_hi[k] - hi[k]).abs() < 1e-4);
    }
    // The project's reader (merging the patches' shared rim vertices).
    for f in ["tubes.glb", "tubes.gltf"] {
        let back = read_mesh(meshes.join(f), &MeshReadOptions::default()).unwrap();
        assert_eq!(back.vertices().len(), m.vertices().len(), "{f}");
        assert_eq!(back.faces().len(), m.faces().len(), "{f}");
        let t = back.topology();
        assert!(t.closed && t.consistently_oriented, "{f}: {t:?}");
        assert!((back.signed_volume().0 / m.signed_volume().0 - 1.0).abs() < 1e-5);
    }
    // Binary STL: the same triangles (f32 positions).
    let stl = read_mesh(meshes.join("tubes.stl"), &MeshReadOptions::default()).unwrap();
    assert_eq!(stl.faces().len(), m.faces().len());
    assert_eq!(stl.vertices().len(), m.vertices().len());
    for (a, b) in stl.faces().iter().zip(m.faces()) {
        for k in 0..3 {
            let (p, q) = (stl.vertices()[a[k] as usize], m.vertices()[b[k] as usize]);
            for c in 0..3 {
                assert!((p[c] - q[c]).abs() < 1e-4, "{p:?} vs {q:?}");
            }
        }
    }
    // Multi-solid ASCII STL: four named solids, the whole closed surface.
    let text = std::fs::read_to_string(meshes.join("tubes_multisolid.stl")).unwrap();
    for name in ["wall", "inlet_right", "inlet_left", "outlet"] {
        assert!(
            text.contains(&format!("solid {name}\n"))
                && text.contains(&format!("endsolid {name}\n"))
        );
    }
    let multi = read_mesh(
        meshes.join("tubes_multisolid.stl"),
        &MeshReadOptions::default(),
    )
    .unwrap();
    assert!(multi.topology().closed);
    assert_eq!(multi.faces().len(), m.faces().len());
    // OpenFOAM case: one binary STL per patch in metres, together the closed
    // surface (the rims shared).
    assert!(!o.openfoam.join("constant/triSurface/airway.stl").exists());
    let mut records = Vec::new();
    let mut total = 0;
    for patch in Patch::ALL {
        let path = o
            .openfoam
            .join(format!("constant/triSurface/{}.stl", patch.name()));
        let bytes = std::fs::read(&path).unwrap();
        assert!(!bytes.starts_with(b"solid"), "binary, not ASCII");
        let title = String::from_utf8_lossy(&bytes[..80]).into_owned();
        assert!(
            title.contains(&format!("patch {} (m)", patch.name())),
            "{title}"
        );
        let n = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize;
        assert_eq!(bytes.len(), 84 + 50 * n);
        let f = read_mesh(
            &path,
            &MeshReadOptions {
                units: Some(Units::M),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(f.faces().len(), n);
        assert_eq!(n, o.surface.patch_faces(patch).len());
        total += n;
        records.extend_from_slice(&bytes[84..]);
    }
    assert_eq!(total, m.faces().len());
    let joined = dir.path().join("joined.stl");
    let mut all = vec![b' '; 80];
    all.extend_from_slice(&(total as u32).to_le_bytes());
    all.extend_from_slice(&records);
    std::fs::write(&joined, all).unwrap();
    let f = read_mesh(
        &joined,
        &MeshReadOptions {
            units: Some(Units::M),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(f.topology().closed, "{:?}", f.topology());
    assert_eq!(f.vertices().len(), m.vertices().len());
    assert!((f.extent_mm()[1] - m.extent_mm()[1]).abs() < 1e-3);
    let snappy = std::fs::read_to_string(o.openfoam.join("system/snappyHexMeshDict")).unwrap();
    for patch in Patch::ALL {
        let n = patch.name();
        assert!(snappy.contains(&format!(
            "    {n}.stl\n    {{\n        type triSurfaceMesh;\n        name {n};\n    }}"
        )));
    }
    assert!(o.openfoam.join("system/blockMeshDict").is_file());
}

#[test]
fn stl_in_metres_with_units_m() {
    let st = tubes(20, Some(12), None);
    let dir = tempfile::tempdir().unwrap();
    let opts = ExportOptions {
        name: "m".into(),
        stl_units: Units::M,
        ..Default::default()
    };
    let o = export(&st, 60.0, &SurfaceParams::default(), dir.path(), &opts).unwrap();
    let p = dir.path().join("meshes/m.stl");
    // Read without units: looks like metres and is refused; with units m it matches.
    assert!(read_mesh(&p, &MeshReadOptions::default()).is_err());
    let back = read_mesh(
        &p,
        &MeshReadOptions {
            units: Some(Units::M),
            ..Default::default()
        },
    )
    .unwrap();
    assert!((back.extent_mm()[0] - o.surface.mesh.extent_mm()[0]).abs() < 1e-3);
}

#[test]
fn bad_stacks_are_clear_errors_and_write_nothing() {
    let p = SurfaceParams::default();
    // Empty.
    let mut empty = tubes(20, Some(12), None);
    empty.classes.fill(0);
    assert!(matches!(
        surface_from_stack(&empty, 60.0, &p),
        Err(SurfaceError::EmptyStack { slices: 20 })
    ));
    // Two tubes that never join: two pieces.
    let apart = tubes(20, None, None);
    let e = surface_from_stack(&apart, 60.0, &p).unwrap_err();
    assert!(
        matches!(&e, SurfaceError::Disconnected { volumes_mm3, .. } if volumes_mm3.len() == 2),
        "{e}"
    );
    assert!(e.to_string().contains("2 disconnected pieces"), "{e}");
    // An inlet plane outside the stack (y from −5 to 14 mm).
    let st = tubes(20, Some(12), None);
    let far = SurfaceParams {
        inlet_y_mm: Some(-30.0),
        ..Default::default()
    };
    let e = surface_from_stack(&st, 60.0, &far).unwrap_err();
    assert!(
        matches!(e, SurfaceError::CutOutside { which: "inlet", .. }),
        "{e}"
    );
    assert!(e.to_string().contains("-30.00"), "{e}");
    // An inlet plane behind the outlet.
    let crossed = SurfaceParams {
        inlet_y_mm: Some(13.0),
        ..Default::default()
    };
    assert!(matches!(
        surface_from_stack(&st, 60.0, &crossed),
        Err(SurfaceError::CutOrder { .. })
    ));
    // An inlet plane in the nasopharynx only (slice 16): one side missing.
    let back = SurfaceParams {
        inlet_y_mm: Some(11.0),
        ..Default::default()
    };
    let e = surface_from_stack(&st, 60.0, &back).unwrap_err();
    assert!(
        e.to_string().contains("passage") && e.to_string().contains("slice 16"),
        "{e}"
    );
    // Bad parameters.
    let mu = SurfaceParams {
        taubin_mu: -0.4,
        ..Default::default()
    };
    assert!(matches!(
        surface_from_stack(&st, 60.0, &mu),
        Err(SurfaceError::Param {
            field: "taubin_mu",
            ..
        })
    ));
    // Nothing is written on an error.
    let dir = tempfile::tempdir().unwrap();
    assert!(export(&apart, 60.0, &p, dir.path(), &ExportOptions::default()).is_err());
    assert!(!dir.path().join("meshes").exists());
}

#[test]
fn export_cli_prepares_a_missing_subject_and_refuses_unknown_ones() {
    let Some(p044) = common::shared("data/nasalseg/labels/P044_seg.nrrd") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("s.toml");
    std::fs::write(
        &study,
        format!(
            "name = \"s\"\n[input]\nkind = \"labels\"\nlabels = [3, 4, 5]\n[[subjects]]\nfile = \"{}\"\n",
            p044.display()
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = common::bin()
        .args(["-q", "export"])
        .arg(&study)
        .args(["--subject", "P007", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no subject `P007` (subjects: P044)"));
    let o = common::bin()
        .args(["-q", "export"])
        .arg(&study)
        .args(["--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("average.nrrd does not exist"));
    let t = std::time::Instant::now();
    let o = common::bin()
        .args(["-q", "export"])
        .arg(&study)
        .args(["--subject", "P044", "--json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    eprintln!(
        "P044: {} triangles, genus {}, volume {:.0} mm³ vs stack {:.0}, smoothing {:.4}, {:.1} s",
        r["triangles"],
        r["genus"],
        r["volume_mm3"].as_f64().unwrap(),
        r["stack_volume_mm3"].as_f64().unwrap(),
        r["volume_change"].as_f64().unwrap(),
        t.elapsed().as_secs_f64()
    );
    assert_eq!(r["components"], 1);
    assert_eq!(r["self_intersecting_faces"], 0);
    assert_eq!(r["topology"]["closed"], true);
    assert!(r["volume_change"].as_f64().unwrap().abs() <= 0.02);
    let dv = r["volume_mm3"].as_f64().unwrap() / r["stack_volume_mm3"].as_f64().unwrap() - 1.0;
    assert!(dv.abs() < 0.03, "{dv}");
    for c in r["caps"].as_array().unwrap() {
        let d = c["area_mm2"].as_f64().unwrap() / c["stack_area_mm2"].as_f64().unwrap() - 1.0;
        assert!(d.abs() < 0.05, "{c}");
    }
    assert!(out.join("stacks/subjects/P044.nrrd").is_file());
    assert!(out.join("meshes/P044.glb").is_file());
    assert!(
        out.join("meshes/P044_openfoam/system/snappyHexMeshDict")
            .is_file()
    );
}

/// Distance from `p` to triangle `t` (Ericson, *Real-Time Collision
/// Detection*, 5.1.5: closest point by Voronoi regions).
fn point_triangle_distance(p: [f64; 3], t: [[f64; 3]; 3]) -> f64 {
    use nalgebra::Vector3 as V;
    let (p, a, b, c) = (V::from(p), V::from(t[0]), V::from(t[1]), V::from(t[2]));
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (p - a).norm();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (p - b).norm();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (p - (a + ab * (d1 / (d1 - d3)))).norm();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (p - c).norm();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (p - (a + ac * (d2 / (d2 - d6)))).norm();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return (p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))))).norm();
    }
    let denom = 1.0 / (va + vb + vc);
    (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm()
}

/// (max, mean) over the vertices of `from` of the distance to the surface
/// `to` (triangles binned on a grid of `cell` mm; distances beyond `cell`
/// are reported as `cell`, enough for a bound).
fn one_sided_hausdorff(
    from: &[[f64; 3]],
    to_v: &[[f64; 3]],
    to_f: &[[u32; 3]],
    cell: f64,
) -> (f64, f64) {
    use std::collections::HashMap;
    let key = |p: [f64; 3]| p.map(|c| (c / cell).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (f, t) in to_f.iter().enumerate() {
        let p = t.map(|i| to_v[i as usize]);
        let lo = key([0, 1, 2].map(|a| p[0][a].min(p[1][a]).min(p[2][a])));
        let hi = key([0, 1, 2].map(|a| p[0][a].max(p[1][a]).max(p[2][a])));
        for i in lo[0]..=hi[0] {
            for j in lo[1]..=hi[1] {
                for k in lo[2]..=hi[2] {
                    grid.entry([i, j, k]).or_default().push(f);
                }
            }
        }
    }
    let (mut max, mut sum) = (0.0f64, 0.0);
    for &p in from {
        let c = key(p);
        let mut d = cell;
        for i in -1..=1 {
            for j in -1..=1 {
                for k in -1..=1 {
                    if let Some(list) = grid.get(&[c[0] + i, c[1] + j, c[2] + k]) {
                        for &f in list {
                            let t = to_f[f].map(|x| to_v[x as usize]);
                            d = d.min(point_triangle_distance(p, t));
                        }
                    }
                }
            }
        }
        max = max.max(d);
        sum += d;
    }
    (max, sum / from.len() as f64)
}

#[test]
fn decimation_reaches_the_target_closed_with_planar_shared_caps_volume_and_shape() {
    let st = tubes(40, Some(25), None);
    let full = surface_from_stack(&st, 48.0, &SurfaceParams::default()).unwrap();
    let n = full.report.triangles;
    // ~21 000 triangles from marching cubes (the tetrahedra made ~3× more,
    // with a target of 4000): decimated more than 8-fold either way.
    let target = 2500;
    let t = std::time::Instant::now();
    let s = surface_from_stack(
        &st,
        48.0,
        &SurfaceParams {
            target_triangles: Some(target),
            ..Default::default()
        },
    )
    .unwrap();
    let secs = t.elapsed().as_secs_f64();
    let r = &s.report;
    let d = r.decimation.as_ref().unwrap();
    eprintln!(
        "decimation {n} → {} triangles in {secs:.2} s: {d:?}",
        r.triangles
    );
    assert!(n > 8 * target, "{n}");
    assert_eq!(d.triangles_before, n);
    assert_eq!(d.triangles_after, r.triangles);
    assert!(
        r.triangles <= target && r.triangles as f64 >= 0.97 * target as f64,
        "{} triangles for a target of {target}",
        r.triangles
    );
    // Closed, oriented, one component, genus 0, no intersections.
    assert!(r.defects.is_empty(), "{:?}", r.defects);
    assert!(r.topology.closed && r.topology.consistently_oriented);
    assert_eq!((r.components, r.genus), (1, Some(0)));
    assert_eq!(r.self_intersecting_faces, 0);
    assert_eq!(
        rhinomorph::surface::check::self_intersecting_faces(s.mesh.vertices(), s.mesh.faces()),
        Vec::<usize>::new()
    );
    // Volume within 2 % of the full-resolution surface (in fact far closer).
    let dv = r.volume_mm3 / full.report.volume_mm3 - 1.0;
    assert!(
        dv.abs() < 0.02 && (dv - d.volume_change).abs() < 1e-9,
        "{dv}"
    );
    // Caps exactly on their planes, areas within 3 % of the full surface's.
    for (c, cf) in r.caps.iter().zip(&full.report.caps) {
        assert_eq!(c.patch, cf.patch);
        assert!(c.planarity_mm < 1e-9, "{c:?}");
        assert!(c.triangles < cf.triangles / 2, "{c:?} vs {cf:?}");
        assert!(
            (c.area_mm2 / cf.area_mm2 - 1.0).abs() < 0.03,
            "{c:?} vs {cf:?}"
        );
        for t in s.patch_faces(c.patch) {
            for i in t {
                assert_eq!(s.mesh.vertices()[i as usize][1], c.y_mm);
            }
        }
    }
    // Rims shared: every vertex of a cap's rim is a wall vertex too, and no
    // wall triangle lies flat on a cap plane.
    let wall: std::collections::HashSet<u32> = s
        .patch_faces(Patch::Wall)
        .iter()
        .flatten()
        .copied()
        .collect();
    for patch in [Patch::InletRight, Patch::InletLeft, Patch::Outlet] {
        let cap: std::collections::HashSet<u32> =
            s.patch_faces(patch).iter().flatten().copied().collect();
        assert!(cap.intersection(&wall).count() >= 10, "{patch:?}");
    }
    let planes: Vec<f64> = r.caps.iter().map(|c| c.y_mm).collect();
    for t in s.patch_faces(Patch::Wall) {
        let y = t.map(|i| s.mesh.vertices()[i as usize][1]);
        assert!(
            !(planes.contains(&y[0]) && y[0] == y[1] && y[1] == y[2]),
            "{t:?}"
        );
    }
    // Shape: symmetric Hausdorff (all vertices) to the full-resolution surface.
    let (m1, a1) = one_sided_hausdorff(
        s.mesh.vertices(),
        full.mesh.vertices(),
        full.mesh.faces(),
        1.0,
    );
    let (m2, a2) =
        one_sided_hausdorff(full.mesh.vertices(), s.mesh.vertices(), s.mesh.faces(), 1.0);
    eprintln!(
        "Hausdorff decimated→full max {m1:.4} mean {a1:.4}; full→decimated max {m2:.4} mean {a2:.4} mm"
    );
    assert!(m1.max(m2) < 0.1 && a1.max(a2) < 0.02, "{m1} {a1} {m2} {a2}");
    // Asking for more triangles than there are changes nothing.
    let same = surface_from_stack(
        &st,
        48.0,
        &SurfaceParams {
            target_triangles: Some(10 * n),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(same.report.triangles, n);
    assert!(same.report.decimation.is_none());
}

#[test]
fn export_cli_decimates_and_removes_handles_with_the_numbers_in_json_and_gltf_extras() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let st = tubes(40, Some(25), Some(8..11));
    let stack = out.join("stacks/average.nrrd");
    std::fs::create_dir_all(stack.parent().unwrap()).unwrap();
    rhinomorph::pipeline::prepare::write_stack(&stack, &st, 60.0).unwrap();
    let study = dir.path().join("s.toml");
    std::fs::write(
        &study,
        format!(
            "name = \"s\"\n[input]\nkind = \"labels\"\nlabels = [3, 4, 5]\n[[subjects]]\nfile = \"{}\"\n",
            stack.display()
        ),
    )
    .unwrap();
    let o = common::bin()
        .args(["-q", "export"])
        .arg(&study)
        .args([
            "--target-triangles",
            "3000",
            "--remove-handles-mm",
            "3",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let n = r["triangles"].as_u64().unwrap();
    assert!((2900..=3000).contains(&n), "{n}");
    assert_eq!(r["decimation"]["triangles_after"], n);
    // Marching cubes: ~21 000 (the tetrahedra made > 30 000).
    assert!(r["decimation"]["triangles_before"].as_u64().unwrap() > 18_000);
    assert_eq!(r["handles"]["genus_before"], 1);
    assert_eq!(r["handles"]["genus_after"], 0);
    assert_eq!(r["genus"], 0);
    // The same numbers in the glTF asset extras.
    // (GLB: 12-byte header, then the JSON chunk's length, type and text.)
    let glb = std::fs::read(out.join("meshes/average.glb")).unwrap();
    let len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let doc: serde_json::Value = serde_json::from_slice(&glb[20..20 + len]).unwrap();
    let extras = &doc["asset"]["extras"];
    assert_eq!(extras["genus"], 0);
    assert_eq!(extras["handles"]["genus_before"], 1);
    assert_eq!(extras["decimation"]["triangles_after"], n);
    assert_eq!(extras["params"]["target_triangles"], 3000);
    // The OpenFOAM case holds the four patch STLs of the decimated surface.
    let mut total = 0;
    for p in Patch::ALL {
        let f = out.join(format!(
            "meshes/average_openfoam/constant/triSurface/{}.stl",
            p.name()
        ));
        let bytes = std::fs::read(f).unwrap();
        total += u64::from(u32::from_le_bytes(bytes[80..84].try_into().unwrap()));
    }
    assert_eq!(total, n);
}
