//! `rhinomorph fix-headers` on a real NasalSeg pair: P074 (one of the cases
//! whose original label header was wrong) with a deliberately broken header
//! (z flipped, 1.0 mm slices, origin moved) written to a temporary folder,
//! beside P016 re-written unchanged; the fixed file has the CT's geometry and
//! byte-equal voxels.

mod common;
use common::{bin, shared};
use nalgebra::Vector3;
use rhinomorph::io::{self, ReadLimits, nrrd};
use rhinomorph::volume::{AnyVolume, Geometry, Raster};

fn voxel_bytes(v: &AnyVolume) -> Vec<u8> {
    match v {
        AnyVolume::I16(x) => x
            .to_file_order()
            .iter()
            .flat_map(|s| s.to_le_bytes())
            .collect(),
        other => panic!("NasalSeg labels are int16, got {:?}", other.scalar_type()),
    }
}

#[test]
fn broken_label_header_gets_the_ct_geometry() {
    let Some(root) = shared("data/nasalseg") else {
        return;
    };
    let lim = ReadLimits::default();
    let tmp = tempfile::tempdir().unwrap();
    let labels = tmp.path().join("labels");
    std::fs::create_dir_all(&labels).unwrap();
    // P074 broken: the slice axis flipped, 1.0 mm instead of 1.5, origin moved 7 mm.
    let orig = nrrd::read(root.join("labels/P074_seg.nrrd"), &lim).unwrap();
    let mut vol = orig.raster.clone().into_volume().unwrap();
    let good = *vol.geometry();
    let mut d = good.directions;
    let z = d.column(2).into_owned();
    d.set_column(2, &(-z / z.norm()));
    let broken = Geometry::new(d, good.origin + Vector3::new(0.0, 0.0, 7.0)).unwrap();
    match &mut vol {
        AnyVolume::I16(x) => x.geometry = broken,
        _ => panic!("int16 expected"),
    }
    let opts = nrrd::WriteOptions {
        key_values: orig.key_values.clone(),
        ..Default::default()
    };
    nrrd::write(
        labels.join("P074_seg.nrrd"),
        &Raster::Volume(vol.clone()),
        &opts,
    )
    .unwrap();
    std::fs::copy(
        root.join("labels/P016_seg.nrrd"),
        labels.join("P016_seg.nrrd"),
    )
    .unwrap();
    std::fs::copy(
        root.join("labels/P007_seg.nrrd"),
        labels.join("P007_seg.nrrd"),
    )
    .unwrap();
    let before = std::fs::read(labels.join("P074_seg.nrrd")).unwrap();

    // Dry run: a report, no file.
    let o = bin()
        .args(["-q", "fix-headers"])
        .arg(&labels)
        .arg("--like")
        .arg(root.join("ct"))
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let status: Vec<(&str, &str)> = r
        .as_array()
        .unwrap()
        .iter()
        .map(|x| (x["id"].as_str().unwrap(), x["status"].as_str().unwrap()))
        .collect();
    assert_eq!(
        status,
        [
            ("P007", "no_image"),
            ("P016", "consistent"),
            ("P074", "fixed")
        ]
    );
    let diffs = r[2]["differences"].as_array().unwrap();
    assert_eq!(diffs.len(), 3, "{diffs:?}");
    assert!(diffs[0].as_str().unwrap().starts_with("spacing"));
    assert!(
        diffs[1]
            .as_str()
            .unwrap()
            .starts_with("direction of axis 3")
    );
    assert!(diffs[2].as_str().unwrap().starts_with("origin"));
    assert!(r[2]["written"].is_null());

    // --out: only P074 written; the input untouched.
    let out = tmp.path().join("fixed");
    let o = bin()
        .args(["-q", "fix-headers"])
        .arg(&labels)
        .arg("--like")
        .arg(root.join("ct"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("P074_seg.nrrd\tfixed"), "{text}");
    assert!(text.contains("P016_seg.nrrd\talready consistent"), "{text}");
    assert_eq!(std::fs::read(labels.join("P074_seg.nrrd")).unwrap(), before);
    let names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["P074_seg.nrrd"]);
    let fixed = nrrd::read(out.join("P074_seg.nrrd"), &lim).unwrap();
    let fixed_vol = fixed.raster.into_volume().unwrap();
    let ct = io::read_volume(root.join("ct/P074_img.nrrd"), &lim).unwrap();
    assert_eq!(fixed_vol.sizes(), ct.sizes());
    let (gf, gc) = (fixed_vol.geometry(), ct.geometry());
    assert!(
        (gf.directions - gc.directions).abs().max() < 1e-12,
        "{gf:?} vs {gc:?}"
    );
    assert!((gf.origin - gc.origin).abs().max() < 1e-12);
    // The broken file's directions really were different (z: -1.0 vs +1.5 mm).
    assert!((broken.directions - gc.directions).abs().max() > 2.0);
    assert_eq!(
        voxel_bytes(&fixed_vol),
        voxel_bytes(&vol),
        "voxel data changed"
    );
    assert_eq!(fixed.key_values, orig.key_values);

    // --in-place rewrites the input itself; a second pass finds it consistent.
    let o = bin()
        .args(["-q", "fix-headers"])
        .arg(labels.join("P074_seg.nrrd"))
        .arg("--like")
        .arg(root.join("ct/P074_img.nrrd"))
        .arg("--in-place")
        .output()
        .unwrap();
    assert!(o.status.success());
    let o = bin()
        .args(["-q", "fix-headers"])
        .arg(labels.join("P074_seg.nrrd"))
        .arg("--like")
        .arg(root.join("ct"))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("already consistent"));

    // Sizes that differ: an error naming both files.
    let o = bin()
        .args(["-q", "fix-headers"])
        .arg(root.join("labels/P001_seg.nrrd"))
        .arg("--like")
        .arg(root.join("ct/P016_img.nrrd"))
        .arg("--out")
        .arg(tmp.path().join("never"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("P001_seg.nrrd") && err.contains("P016_img.nrrd") && err.contains("sizes"),
        "{err}"
    );
    assert!(!tmp.path().join("never").exists());
}
