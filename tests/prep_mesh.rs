//! Mesh input: the marching-tetrahedra surface of a real label volume,
//! voxelised back on the label grid, agrees with the label (Dice); the
//! `--kind mesh` commands on a phantom surface; open and metre meshes refused.

mod common;

use rhinomorph::io::{self, ReadLimits, mesh::stl};
use rhinomorph::phantom::{PhantomParams, cohort};
use rhinomorph::prep::voxelize;
use rhinomorph::surface::marching::mask_surface;

fn dice(a: &ndarray::Array3<bool>, b: &ndarray::Array3<bool>) -> f64 {
    let (mut both, mut na, mut nb) = (0usize, 0usize, 0usize);
    for (x, y) in a.iter().zip(b.iter()) {
        both += usize::from(*x && *y);
        na += usize::from(*x);
        nb += usize::from(*y);
    }
    2.0 * both as f64 / (na + nb) as f64
}

#[test]
fn surface_of_a_real_label_voxelises_back_to_the_label() {
    let Some(root) = common::shared("data/nasalseg/labels") else {
        return;
    };
    let labels = io::read_volume(root.join("P001_seg.nrrd"), &ReadLimits::default())
        .unwrap()
        .to_labels()
        .unwrap();
    let airway = labels.data.mapv(|l| (3..=5).contains(&l));
    let t = std::time::Instant::now();
    let mesh = mask_surface(&airway, &labels.geometry).unwrap();
    let topo = mesh.topology();
    eprintln!(
        "P001: {} triangles, closed {}, oriented {}, {:.1} s",
        mesh.faces().len(),
        topo.closed,
        topo.consistently_oriented,
        t.elapsed().as_secs_f64()
    );
    assert!(topo.closed && topo.consistently_oriented);
    let vox_ml = airway.iter().filter(|v| **v).count() as f64 * labels.geometry.voxel_volume().0;
    let mesh_ml = mesh.signed_volume().0;
    eprintln!(
        "P001: voxel volume {:.0} mm³, mesh volume {:.0} mm³",
        vox_ml, mesh_ml
    );
    assert!((mesh_ml - vox_ml).abs() / vox_ml < 0.1);
    let back = voxelize::voxelize(&mesh, &labels.geometry, labels.sizes());
    let d = dice(&back, &airway);
    eprintln!("P001: Dice(voxelised surface, label) = {d:.6}");
    assert!(d >= 0.98, "Dice {d}");
}

fn phantom_stl(dir: &std::path::Path, scale: f64) -> std::path::PathBuf {
    let specs = cohort::plan(Some(1), &[], &PhantomParams::default()).unwrap();
    let s = cohort::generate_one(&specs[0], 5);
    let airway = s.rasters.seg.data.mapv(|v| v != 0);
    let mesh = mask_surface(&airway, &s.rasters.seg.geometry).unwrap();
    let v: Vec<[f64; 3]> = mesh
        .vertices()
        .iter()
        .map(|p| p.map(|x| x * scale))
        .collect();
    let p = dir.join(format!("S01_{scale}.stl"));
    std::fs::write(&p, stl::encode_binary(&v, mesh.faces())).unwrap();
    p
}

#[test]
fn mesh_commands_voxelise_find_landmarks_and_refuse_bad_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let stl_mm = phantom_stl(dir.path(), 1.0);
    let out = dir.path().join("m.nrrd");
    let o = common::bin()
        .args([
            "mask",
            stl_mm.to_str().unwrap(),
            "--kind",
            "mesh",
            "--mesh-spacing",
            "0.6",
        ])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = io::read_volume(&out, &ReadLimits::default())
        .unwrap()
        .to_labels()
        .unwrap();
    assert_eq!(m.geometry.spacing()[0].0, 0.6);
    assert!(m.data.iter().filter(|v| **v == 1).count() > 10_000);
    let o = common::bin()
        .args([
            "landmarks",
            stl_mm.to_str().unwrap(),
            "--kind",
            "mesh",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // In metres: refused without --units m, accepted with it.
    let stl_m = phantom_stl(dir.path(), 0.001);
    let o = common::bin()
        .args([
            "mask",
            stl_m.to_str().unwrap(),
            "--kind",
            "mesh",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--units"), "{err}");
    let o = common::bin()
        .args([
            "mask",
            stl_m.to_str().unwrap(),
            "--kind",
            "mesh",
            "--units",
            "m",
        ])
        .args(["--mesh-spacing", "0.6", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Open: half the triangles.
    let mesh = io::mesh::read_mesh(&stl_mm, &Default::default()).unwrap();
    let n = mesh.faces().len() / 2;
    let open = dir.path().join("open.stl");
    std::fs::write(
        &open,
        stl::encode_binary(mesh.vertices(), &mesh.faces()[..n]),
    )
    .unwrap();
    let o = common::bin()
        .args([
            "mask",
            open.to_str().unwrap(),
            "--kind",
            "mesh",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("not closed") && err.contains("open.stl"),
        "{err}"
    );
}
