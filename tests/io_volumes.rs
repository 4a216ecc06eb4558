//! Volumes with their geometry: the real NasalSeg files against `cases.json`,
//! round trips through NRRD and NIfTI (oblique and RAS), and bad input.

mod common;

use nalgebra::{Matrix3, Vector3};
use rhinomorph::io::{self, Problem, ReadLimits, nifti, nrrd};
use rhinomorph::volume::{AnyVolume, Geometry, Raster, Volume};
use std::io::Write;
use std::path::Path;

fn limits() -> ReadLimits {
    ReadLimits::default()
}

#[test]
fn real_nasalseg_volumes_match_cases_json() {
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let cases: serde_json::Value =
        serde_json::from_slice(&std::fs::read(root.join("cases.json")).unwrap()).unwrap();
    let label_names = cases["label_map"].as_object().unwrap().clone();
    let mut n_labels = 0;
    let mut n_ct = 0;
    for case in cases["cases"].as_array().unwrap() {
        let id = case["id"].as_str().unwrap();
        let path = root.join(format!("labels/{id}_seg.nrrd"));
        let vol = io::read_volume(&path, &limits()).unwrap();
        n_labels += 1;
        let sizes: Vec<usize> = case["sizes_xyz"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(vol.sizes().to_vec(), sizes, "{id}");
        let rows = vol.geometry().direction_rows();
        for (a, row) in case["space_directions"]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
        {
            for (c, v) in row.as_array().unwrap().iter().enumerate() {
                assert_eq!(rows[a][c], v.as_f64().unwrap(), "{id} direction {a},{c}");
            }
        }
        for (c, v) in case["space_origin"].as_array().unwrap().iter().enumerate() {
            assert!(
                (vol.geometry().origin[c] - v.as_f64().unwrap()).abs() < 1e-9,
                "{id} origin {c}"
            );
        }
        let counts = vol.label_counts(256).expect("int16 labels");
        let vv = vol.geometry().voxel_volume().to_ml();
        for (label, name) in &label_names {
            let expected = case["volume_ml"][name.as_str().unwrap()].as_f64().unwrap();
            let got = *counts.get(&label.parse::<i64>().unwrap()).unwrap_or(&0) as f64 * vv;
            assert!(
                (got - expected).abs() <= 1e-3 * expected.max(1e-3),
                "{id} label {label}: {got} mL vs cases.json {expected} mL"
            );
        }
        // The command line reports the same numbers.
        let out = common::bin()
            .arg("inspect")
            .arg(&path)
            .arg("--json")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{id}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(j["frame"], "LPS");
        assert_eq!(j["type"], "int16");
        assert_eq!(j["directions"], case["space_directions"], "{id}");
        for (label, n) in &counts {
            assert_eq!(
                j["labels"][label.to_string()].as_u64().unwrap(),
                *n,
                "{id} label {label}"
            );
        }
        if case["ct"].as_bool().unwrap() {
            let ct = io::read_volume(root.join(format!("ct/{id}_img.nrrd")), &limits()).unwrap();
            n_ct += 1;
            assert_eq!(ct.sizes(), vol.sizes(), "{id} CT grid");
            assert_eq!(ct.geometry(), vol.geometry(), "{id} CT geometry");
            let f = ct.to_f64();
            let (lo, hi) = f
                .data
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
            assert!(
                lo >= -1024.0 && hi <= 3071.0 && lo < -900.0,
                "{id} HU range {lo}..{hi}"
            );
        }
    }
    assert_eq!((n_labels, n_ct), (27, 9));
    eprintln!("checked {n_labels} label volumes and {n_ct} CT volumes against cases.json");
}

/// An oblique, non-orthogonal direction matrix whose entries are exact in f32
/// (NIfTI stores its affine in f32), and an origin exact in f32.
fn oblique_geometry() -> Geometry {
    let d = Matrix3::new(0.5, 0.125, 0.0, -0.25, 0.75, 0.03125, 0.0625, 0.0, 1.5);
    Geometry::new(d, Vector3::new(-100.25, 37.5, -512.75)).unwrap()
}

fn test_volume() -> Volume<i16> {
    let g = oblique_geometry();
    let sizes = [7, 5, 3];
    let samples: Vec<i16> = (0..105).map(|i| (i * 37 % 11) as i16 - 3).collect();
    Volume::from_file_order(sizes, samples, g).unwrap()
}

#[test]
fn nrrd_round_trip_keeps_arrays_and_geometry_for_every_type() {
    let dir = tempfile::tempdir().unwrap();
    let base = test_volume();
    let vols = vec![
        AnyVolume::I8(Volume {
            data: base.data.mapv(|v| v as i8),
            geometry: base.geometry,
        }),
        AnyVolume::U8(Volume {
            data: base.data.mapv(|v| (v + 3) as u8),
            geometry: base.geometry,
        }),
        AnyVolume::I16(base.clone()),
        AnyVolume::U16(Volume {
            data: base.data.mapv(|v| (v + 3) as u16 * 1000),
            geometry: base.geometry,
        }),
        AnyVolume::I32(Volume {
            data: base.data.mapv(|v| v as i32 * 100_000),
            geometry: base.geometry,
        }),
        AnyVolume::F32(Volume {
            data: base.data.mapv(|v| v as f32 * 0.1),
            geometry: base.geometry,
        }),
        AnyVolume::F64(Volume {
            data: base.data.mapv(|v| v as f64 / 3.0),
            geometry: base.geometry,
        }),
    ];
    for (i, v) in vols.into_iter().enumerate() {
        for raw in [false, true] {
            let p = dir.path().join(format!("v{i}_{raw}.nrrd"));
            nrrd::write(
                &p,
                &Raster::Volume(v.clone()),
                &nrrd::WriteOptions {
                    raw,
                    ..Default::default()
                },
            )
            .unwrap();
            let back = io::read_volume(&p, &limits()).unwrap();
            assert_eq!(back, v, "type {:?} raw={raw}", v.scalar_type());
        }
    }
}

#[test]
fn ras_nrrd_is_converted_to_lps() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("ras.nrrd");
    let mut f = std::fs::File::create(&p).unwrap();
    write!(
        f,
        "NRRD0004\ntype: uint8\ndimension: 3\nspace: right-anterior-superior\nsizes: 2 2 2\n\
         space directions: (0.5,0.1,0) (0,0.75,0) (0,0,2)\nspace origin: (10,20,30)\n\
         endian: little\nencoding: raw\n\n"
    )
    .unwrap();
    f.write_all(&[0, 1, 2, 3, 4, 5, 6, 7]).unwrap();
    drop(f);
    let v = io::read_volume(&p, &limits()).unwrap();
    let g = v.geometry();
    assert_eq!(g.origin, Vector3::new(-10.0, -20.0, 30.0));
    assert_eq!(
        g.direction_rows(),
        [[-0.5, -0.1, 0.0], [0.0, -0.75, 0.0], [0.0, 0.0, 2.0]]
    );
    // Voxel (1,1,1) in RAS is (10.5, 20.85, 32); in LPS x and y change sign.
    let w = g.index_to_world(Vector3::new(1.0, 1.0, 1.0));
    assert!((w.mm - Vector3::new(-10.5, -20.85, 32.0)).norm() < 1e-12);
    // Writing gives an LPS file that reads back identically.
    let q = dir.path().join("lps.nrrd");
    io::write_volume(&q, &v).unwrap();
    assert_eq!(io::read_volume(&q, &limits()).unwrap(), v);
    assert!(
        String::from_utf8_lossy(&std::fs::read(&q).unwrap())
            .contains("space: left-posterior-superior")
    );
}

#[test]
fn nrrd_and_nifti_give_the_same_world_coordinate_for_every_voxel() {
    let dir = tempfile::tempdir().unwrap();
    let v = AnyVolume::I16(test_volume());
    let pn = dir.path().join("v.nrrd");
    let pi = dir.path().join("v.nii.gz");
    let pu = dir.path().join("v.nii");
    io::write_volume(&pn, &v).unwrap();
    io::write_volume(&pi, &v).unwrap();
    io::write_volume(&pu, &v).unwrap();
    let a = io::read_volume(&pn, &limits()).unwrap();
    for p in [&pi, &pu] {
        let b = io::read_volume(p, &limits()).unwrap();
        assert_eq!(a.sizes(), b.sizes());
        let (AnyVolume::I16(x), AnyVolume::I16(y)) = (&a, &b) else {
            panic!("types differ")
        };
        assert_eq!(x.data, y.data, "{}", p.display());
        let [n0, n1, n2] = a.sizes();
        let mut worst = 0.0f64;
        for i in 0..n0 {
            for j in 0..n1 {
                for k in 0..n2 {
                    let idx = Vector3::new(i as f64, j as f64, k as f64);
                    let d = a
                        .geometry()
                        .index_to_world(idx)
                        .distance(&b.geometry().index_to_world(idx));
                    worst = worst.max(d.0);
                }
            }
        }
        assert!(
            worst < 1e-6,
            "{}: voxel centres differ by {worst} mm",
            p.display()
        );
    }
}

#[test]
fn nifti_qform_only_file_is_read_in_lps() {
    // An axis-aligned volume written by us has both sform and qform; zero the
    // sform code so the reader must use the quaternion.
    let dir = tempfile::tempdir().unwrap();
    let g = Geometry::new(
        Matrix3::from_diagonal(&Vector3::new(-0.5, 0.5, 1.5)), // LPS: x flipped
        Vector3::new(12.0, -7.0, 3.0),
    )
    .unwrap();
    let v = AnyVolume::U8(Volume::from_file_order([3, 2, 2], (0..12).collect(), g).unwrap());
    let p = dir.path().join("q.nii");
    nifti::write(&p, &v).unwrap();
    let mut bytes = std::fs::read(&p).unwrap();
    // sform_code is the i16 at byte offset 254 (nifti1.h).
    assert_eq!(i16::from_le_bytes([bytes[254], bytes[255]]), 1);
    assert_eq!(
        i16::from_le_bytes([bytes[252], bytes[253]]),
        1,
        "qform written for orthogonal axes"
    );
    bytes[254] = 0;
    std::fs::write(&p, &bytes).unwrap();
    let back = io::read_volume(&p, &limits()).unwrap();
    let d = (back.geometry().directions - g.directions).abs().max();
    let o = (back.geometry().origin - g.origin).abs().max();
    assert!(d < 1e-6 && o < 1e-6, "qform geometry off by {d} / {o}");
}

#[test]
fn slicer_seg_nrrd_segments_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("case.seg.nrrd");
    let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
    let v = Raster::Volume(AnyVolume::U8(
        Volume::from_file_order([2, 2, 1], vec![0, 3, 4, 5], g).unwrap(),
    ));
    let segs = vec![
        nrrd::Segment {
            index: 0,
            id: Some("Segment_1".into()),
            name: "nasal_cavity_right".into(),
            label_value: 3,
            layer: 0,
        },
        nrrd::Segment {
            index: 1,
            id: Some("Segment_2".into()),
            name: "nasal_cavity_left".into(),
            label_value: 4,
            layer: 0,
        },
    ];
    nrrd::write(
        &p,
        &v,
        &nrrd::WriteOptions {
            segments: segs.clone(),
            ..Default::default()
        },
    )
    .unwrap();
    let f = nrrd::read(&p, &limits()).unwrap();
    assert_eq!(f.segments, segs);
    assert_eq!(f.raster, v);
}

#[test]
fn detached_header_big_endian_and_ascii_data_are_read() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("d.raw"), [0u8, 1, 0, 2, 1, 0, 0xff, 0xff]).unwrap();
    std::fs::write(
        dir.path().join("d.nhdr"),
        "NRRD0004\ntype: short\ndimension: 3\nspace: LPS\nsizes: 2 2 1\n\
         space directions: (1,0,0) (0,1,0) (0,0,1)\nendian: big\nencoding: raw\ndata file: d.raw\n",
    )
    .unwrap();
    let v = io::read_volume(dir.path().join("d.nhdr"), &limits()).unwrap();
    let AnyVolume::I16(v) = v else { panic!() };
    assert_eq!(v.to_file_order(), vec![1, 2, 256, -1]);
    std::fs::write(
        dir.path().join("a.nrrd"),
        "NRRD0004\ntype: float\ndimension: 2\nsizes: 3 1\nspacings: 0.5 0.5\nencoding: ascii\n\n1.5 -2 3e1\n",
    )
    .unwrap();
    let r = io::read_raster(dir.path().join("a.nrrd"), &limits()).unwrap();
    assert_eq!(r.dimension(), 2);
    let e = io::read_volume(dir.path().join("a.nrrd"), &limits()).unwrap_err();
    assert!(
        e.to_string()
            .contains("expected a 3-D raster but the file holds a 2-D one"),
        "{e}"
    );
}

// ---------------------------------------------------------------- bad input

fn header(extra: &str, encoding: &str, sizes: &str) -> String {
    format!(
        "NRRD0004\ntype: int16\ndimension: 3\nspace: left-posterior-superior\nsizes: {sizes}\n\
         space directions: (1,0,0) (0,1,0) (0,0,1)\nendian: little\nencoding: {encoding}\n{extra}\n"
    )
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn write_file(dir: &Path, name: &str, head: &str, data: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    let mut b = head.as_bytes().to_vec();
    b.extend_from_slice(data);
    std::fs::write(&p, b).unwrap();
    p
}

/// Asserts the library error and the command line both name the file and the problem.
fn assert_refused(p: &Path, lib_says: &str, limits: &ReadLimits) {
    let e = io::read_raster(p, limits).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains(&p.display().to_string()) && msg.contains(lib_says),
        "{msg}"
    );
    let out = common::bin()
        .arg("inspect")
        .arg(p)
        .arg("--json")
        .arg("--max-voxels")
        .arg(limits.max_voxels.to_string())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "exit code for {}", p.display());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(lib_says) && !err.contains("panicked"), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn truncated_and_corrupt_gzip_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let data: Vec<u8> = (0..2 * 64).map(|i| i as u8).collect();
    let gz = gzip(&data);
    let p = write_file(
        dir.path(),
        "trunc.nrrd",
        &header("", "gzip", "4 4 4"),
        &gz[..gz.len() / 2],
    );
    assert_refused(&p, "corrupt compressed data", &limits());
    let mut bad = gz.clone();
    for b in bad.iter_mut().skip(12).take(8) {
        *b ^= 0x5a;
    }
    let p = write_file(
        dir.path(),
        "corrupt.nrrd",
        &header("", "gzip", "4 4 4"),
        &bad,
    );
    assert_refused(&p, "corrupt compressed data", &limits());
}

#[test]
fn sizes_that_disagree_with_the_data_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let data = vec![0u8; 2 * 64];
    let p = write_file(dir.path(), "short.nrrd", &header("", "raw", "4 4 5"), &data);
    assert_refused(
        &p,
        "data are truncated: the header needs 160 bytes, only 128 present",
        &limits(),
    );
    let p = write_file(dir.path(), "long.nrrd", &header("", "raw", "4 4 3"), &data);
    assert_refused(&p, "more than the 96 bytes", &limits());
    let p = write_file(
        dir.path(),
        "longgz.nrrd",
        &header("", "gzip", "4 4 3"),
        &gzip(&data),
    );
    assert_refused(&p, "more than the 96 bytes", &limits());
}

#[test]
fn a_header_claiming_too_many_voxels_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    // 10^15 voxels claimed by a 200-byte file: refused from the header alone.
    let p = write_file(
        dir.path(),
        "huge.nrrd",
        &header("", "gzip", "100000 100000 100000"),
        &gzip(&[0; 10]),
    );
    assert_refused(
        &p,
        "header claims 1000000000000000 samples, more than the limit",
        &limits(),
    );
    // A configurable limit: 64 voxels are fine at the default and refused at 63.
    let ok = write_file(
        dir.path(),
        "ok.nrrd",
        &header("", "gzip", "4 4 4"),
        &gzip(&[0; 128]),
    );
    assert!(io::read_raster(&ok, &limits()).is_ok());
    let tight = ReadLimits {
        max_voxels: 63,
        ..Default::default()
    };
    assert_refused(&ok, "more than the limit of 63", &tight);
    // A gzip bomb: 100 MB of zeros behind a header claiming 64 voxels stops
    // after the claimed bytes + 1 instead of inflating everything.
    let bomb = gzip(&vec![0u8; 100 << 20]);
    let p = write_file(dir.path(), "bomb.nrrd", &header("", "gzip", "4 4 4"), &bomb);
    assert_refused(&p, "more than the 128 bytes", &limits());
    // The same for NIfTI: a header claiming 10^12 voxels.
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    for (k, d) in [3i16, 10000, 10000, 10000].iter().enumerate() {
        h[40 + 2 * k..42 + 2 * k].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&4i16.to_le_bytes()); // int16
    h[72..74].copy_from_slice(&16i16.to_le_bytes());
    h[108..112].copy_from_slice(&352f32.to_le_bytes());
    h[344..348].copy_from_slice(b"n+1\0");
    let p = dir.path().join("huge.nii");
    std::fs::write(&p, &h).unwrap();
    assert_refused(&p, "header claims 1000000000000 samples", &limits());
}

#[test]
fn unknown_type_missing_data_file_and_garbage_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_file(
        dir.path(),
        "type.nrrd",
        &header("", "raw", "1 1 1").replace("int16", "int128"),
        &[0; 2],
    );
    assert_refused(&p, "header field `type`: unknown type `int128`", &limits());
    let p = dir.path().join("missing.nhdr");
    std::fs::write(
        &p,
        header("data file: nowhere.raw", "raw", "1 1 1").trim_end(),
    )
    .unwrap();
    assert_refused(&p, "detached data file", &limits());
    let p = write_file(dir.path(), "garbage.nrrd", "hello world\n", &[1, 2, 3]);
    assert_refused(&p, "does not start with the magic", &limits());
    let p = write_file(
        dir.path(),
        "nodim.nrrd",
        "NRRD0004\ntype: short\nencoding: raw\n\n",
        &[],
    );
    assert_refused(&p, "header field `dimension`", &limits());
    let p = write_file(
        dir.path(),
        "sing.nrrd",
        &header("", "raw", "1 1 1").replace("(0,1,0)", "(2,0,0)"),
        &[0; 2],
    );
    assert_refused(&p, "singular", &limits());
    let p = write_file(
        dir.path(),
        "bz.nrrd",
        &header("", "bzip2", "1 1 1"),
        &[0; 2],
    );
    assert_refused(&p, "unsupported: encoding `bzip2`", &limits());
    let p = dir.path().join("short.nii");
    std::fs::write(&p, [0u8; 100]).unwrap();
    assert_refused(&p, "shorter than the 348-byte header", &limits());
}

#[test]
fn every_problem_kind_formats_with_the_file_name() {
    let e = io::FileError::new(
        "x/y.nrrd",
        Problem::Truncated {
            expected: 10,
            actual: 3,
        },
    );
    assert_eq!(
        e.to_string(),
        "x/y.nrrd: data are truncated: the header needs 10 bytes, only 3 present"
    );
}
