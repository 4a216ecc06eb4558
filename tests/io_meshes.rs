//! Mesh readers on small files the tests write: every format agrees on a
//! known closed box (10 × 20 × 30 mm, volume 6000 mm³), and bad files are
//! clear errors naming the file.

mod common;

use rhinomorph::io::mesh::{MeshReadOptions, gltf, ply, read_mesh, stl};
use rhinomorph::mesh::{TriMesh, Units};
use std::path::{Path, PathBuf};

fn obj_text(v: &[[f64; 3]], f: &[[u32; 3]]) -> String {
    let mut s = String::from("# box\no box\n");
    for p in v {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    // Quads where possible (exercises triangulation): pairs of triangles.
    for t in f {
        s += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    s
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn mm() -> MeshReadOptions {
    MeshReadOptions::default()
}

fn check_box(m: &TriMesh, offset: [f64; 3], tol: f64) {
    assert_eq!(m.vertices().len(), 8, "welded vertices");
    assert_eq!(m.faces().len(), 12);
    let t = m.topology();
    assert!(t.closed && t.consistently_oriented, "{t:?}");
    let (lo, hi) = m.bbox();
    for a in 0..3 {
        assert!((lo[a] - offset[a]).abs() < tol, "{lo:?}");
    }
    assert!((hi[0] - lo[0] - 10.0).abs() < tol && (hi[1] - lo[1] - 20.0).abs() < tol);
    assert!((hi[2] - lo[2] - 30.0).abs() < tol);
    let v = m.signed_volume().0;
    assert!((v - 6000.0).abs() < 6000.0 * 1e-5, "volume {v}");
}

#[test]
fn every_format_reads_the_same_closed_box() {
    let dir = tempfile::tempdir().unwrap();
    let o = [-12.5, 3.0, 100.0];
    let (v, f) = common::cuboid(10.0, 20.0, 30.0, o);
    let files = [
        write(dir.path(), "b.stl", &stl::encode_binary(&v, &f)),
        write(
            dir.path(),
            "a.stl",
            stl::encode_ascii("box", &v, &f).as_bytes(),
        ),
        write(dir.path(), "a.obj", obj_text(&v, &f).as_bytes()),
        write(dir.path(), "a.ply", &ply::encode(&v, &f, false)),
        write(dir.path(), "b.ply", &ply::encode(&v, &f, true)),
        write(dir.path(), "a.glb", &gltf::encode(&v, &f, true, None).0),
        write(dir.path(), "a.gltf", &gltf::encode(&v, &f, false, None).0),
    ];
    for p in &files {
        let m = read_mesh(p, &mm()).unwrap_or_else(|e| panic!("{e}"));
        // glTF stores f32 metres: ~1e-5 mm; STL stores f32 mm.
        check_box(&m, o, 1e-4);
    }
    // glTF with an adjacent buffer file.
    let (json, bin) = gltf::encode(&v, &f, false, Some("box.bin"));
    write(dir.path(), "box.bin", &bin);
    let p = write(dir.path(), "ext.gltf", &json);
    check_box(&read_mesh(&p, &mm()).unwrap(), o, 1e-4);
    // … and a missing one is an error naming it.
    std::fs::remove_file(dir.path().join("box.bin")).unwrap();
    let e = read_mesh(&p, &mm()).unwrap_err().to_string();
    assert!(e.contains("ext.gltf") && e.contains("box.bin"), "{e}");
}

#[test]
fn binary_stl_starting_with_solid_is_still_binary() {
    let dir = tempfile::tempdir().unwrap();
    let (v, f) = common::cuboid(10.0, 20.0, 30.0, [0.0; 3]);
    let mut b = stl::encode_binary(&v, &f);
    b[..6].copy_from_slice(b"solid ");
    let p = write(dir.path(), "s.stl", &b);
    check_box(&read_mesh(&p, &mm()).unwrap(), [0.0; 3], 1e-9);
}

#[test]
fn multi_solid_ascii_stl_reads_every_solid() {
    let dir = tempfile::tempdir().unwrap();
    let (v, f) = common::cuboid(10.0, 20.0, 30.0, [0.0; 3]);
    let text = stl::encode_ascii("lower", &v, &f[..6]) + &stl::encode_ascii("upper", &v, &f[6..]);
    let p = write(dir.path(), "multi.stl", text.as_bytes());
    check_box(&read_mesh(&p, &mm()).unwrap(), [0.0; 3], 1e-9);
}

#[test]
fn binary_stl_with_a_lying_triangle_count_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (v, f) = common::cuboid(10.0, 20.0, 30.0, [0.0; 3]);
    let mut b = stl::encode_binary(&v, &f);
    b[80..84].copy_from_slice(&13u32.to_le_bytes());
    let p = write(dir.path(), "lie.stl", &b);
    let e = read_mesh(&p, &mm()).unwrap_err().to_string();
    assert!(e.contains("lie.stl"), "{e}");
    assert!(e.contains("13 triangles") && e.contains("684 bytes"), "{e}");
    // Truncated by one byte: also refused.
    let b = stl::encode_binary(&v, &f);
    let p = write(dir.path(), "cut.stl", &b[..b.len() - 1]);
    let e = read_mesh(&p, &mm()).unwrap_err().to_string();
    assert!(e.contains("12 triangles"), "{e}");
}

#[test]
fn a_nan_coordinate_is_an_error_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let (mut v, f) = common::cuboid(10.0, 20.0, 30.0, [0.0; 3]);
    v[6][1] = f64::NAN;
    let files = [
        write(dir.path(), "n.stl", &stl::encode_binary(&v, &f)),
        write(
            dir.path(),
            "na.stl",
            stl::encode_ascii("x", &v, &f).as_bytes(),
        ),
        write(dir.path(), "n.obj", obj_text(&v, &f).as_bytes()),
        write(dir.path(), "n.ply", &ply::encode(&v, &f, false)),
        write(dir.path(), "nb.ply", &ply::encode(&v, &f, true)),
        write(dir.path(), "n.glb", &gltf::encode(&v, &f, true, None).0),
    ];
    for p in &files {
        let e = read_mesh(p, &mm()).unwrap_err().to_string();
        let name = p.file_name().unwrap().to_string_lossy();
        assert!(e.contains(&*name), "{e}");
        assert!(
            e.contains("non-finite") || e.contains("finite") || e.to_lowercase().contains("nan"),
            "{name}: {e}"
        );
    }
}

#[test]
fn an_empty_mesh_is_an_error_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let files = [
        write(dir.path(), "e.stl", &stl::encode_binary(&[], &[])),
        write(dir.path(), "ea.stl", b"solid empty\nendsolid empty\n"),
        write(dir.path(), "e.obj", b"# nothing\n"),
        write(dir.path(), "e.ply", &ply::encode(&[], &[], false)),
        write(
            dir.path(),
            "eb.ply",
            &ply::encode(&[[1.0, 2.0, 3.0]], &[], true),
        ),
    ];
    for p in &files {
        let e = read_mesh(p, &mm()).unwrap_err().to_string();
        assert!(e.contains("empty"), "{}: {e}", p.display());
    }
}

#[test]
fn a_mesh_in_metres_is_recognised_and_refused_unless_units_are_given() {
    let dir = tempfile::tempdir().unwrap();
    // A 0.04 × 0.09 × 0.05 m box: a nasal airway's size in metres.
    let (v, f) = common::cuboid(0.04, 0.09, 0.05, [0.0; 3]);
    let p = write(dir.path(), "m.stl", &stl::encode_binary(&v, &f));
    let e = read_mesh(&p, &mm()).unwrap_err().to_string();
    assert!(
        e.contains("m.stl") && e.contains("metres") && e.contains("--units m"),
        "{e}"
    );
    let m = read_mesh(
        &p,
        &MeshReadOptions {
            units: Some(Units::M),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(m.source_units(), Units::M);
    let ext = m.extent_mm();
    assert!((ext[1] - 90.0).abs() < 1e-3, "{ext:?}");
    assert!((m.enclosed_volume().unwrap().0 - 180_000.0).abs() < 1.0);

    // The command line: refused with a message, accepted with --units m.
    let out = common::bin()
        .args(["inspect", "--json"])
        .arg(&p)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--units m"), "{err}");
    let out = common::bin()
        .args(["inspect", "--json", "--units", "m"])
        .arg(&p)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["units"], "m");
    assert_eq!(j["units_guess"], "m");
    assert!((j["bbox_size_mm"][1].as_f64().unwrap() - 90.0).abs() < 1e-3);
}

#[test]
fn inspect_json_reports_counts_topology_and_volume() {
    let dir = tempfile::tempdir().unwrap();
    let (v, f) = common::cuboid(10.0, 20.0, 30.0, [5.0, 6.0, 7.0]);
    let p = write(dir.path(), "box.ply", &ply::encode(&v, &f, true));
    let out = common::bin()
        .args(["inspect", "--json"])
        .arg(&p)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["format"], "ply");
    assert_eq!(j["vertices"], 8);
    assert_eq!(j["faces"], 12);
    assert_eq!(j["closed"], true);
    assert_eq!(j["consistently_oriented"], true);
    assert_eq!(j["normals_outward"], true);
    assert_eq!(j["units_guess"], "mm");
    assert_eq!(j["bbox_min_mm"], serde_json::json!([5.0, 6.0, 7.0]));
    assert_eq!(j["bbox_max_mm"], serde_json::json!([15.0, 26.0, 37.0]));
    assert!((j["enclosed_volume_mm3"].as_f64().unwrap() - 6000.0).abs() < 1e-9);

    // An open box: not closed, no volume.
    let p = write(dir.path(), "open.obj", obj_text(&v, &f[..11]).as_bytes());
    let out = common::bin()
        .args(["inspect", "--json"])
        .arg(&p)
        .output()
        .unwrap();
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["closed"], false);
    assert_eq!(j["boundary_edges"], 3);
    assert!(j["enclosed_volume_mm3"].is_null());
}

#[test]
fn obj_polygons_and_groups_are_triangulated_and_merged() {
    let dir = tempfile::tempdir().unwrap();
    // The box as six quads split over two groups sharing vertices by position.
    let text = "v 0 0 0\nv 10 0 0\nv 10 20 0\nv 0 20 0\nv 0 0 30\nv 10 0 30\nv 10 20 30\nv 0 20 30\n\
                g lower\nf 1 4 3 2\nf 1 2 6 5\nf 1 5 8 4\n\
                g upper\nf 5 6 7 8\nf 3 4 8 7\nf 2 3 7 6\n";
    let p = write(dir.path(), "quads.obj", text.as_bytes());
    let m = read_mesh(&p, &mm()).unwrap();
    check_box(&m, [0.0; 3], 1e-9);
}

#[test]
fn ply_with_a_lying_count_or_bad_index_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (v, f) = common::cuboid(10.0, 20.0, 30.0, [0.0; 3]);
    let good = String::from_utf8(ply::encode(&v, &f, false)).unwrap();
    let lie = good.replace("element face 12", "element face 40000");
    let p = write(dir.path(), "lie.ply", lie.as_bytes());
    let e = read_mesh(&p, &mm()).unwrap_err().to_string();
    assert!(e.contains("lie.ply") && e.contains("40008"), "{e}");
    let bad = good.replace("3 0 2 1\n", "3 0 2 99\n");
    let p = write(dir.path(), "idx.ply", bad.as_bytes());
    let e = read_mesh(&p, &mm()).unwrap_err().to_string();
    assert!(e.contains("vertex 99"), "{e}");
}

#[test]
fn unsupported_extension_is_named() {
    let e = read_mesh("mesh.vtk", &mm()).unwrap_err().to_string();
    assert!(e.contains("mesh.vtk") && e.contains(".stl"), "{e}");
}
