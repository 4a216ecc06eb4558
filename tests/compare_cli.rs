//! `rhinomorph compare`: the numbers on two stacks one can count by hand,
//! the files it writes, and the errors for inputs it cannot compare.

mod common;

use ndarray::{Array3, s};
use rhinomorph::pipeline::prepare::write_stack;
use rhinomorph::slice::SliceStack;
use std::path::Path;

fn stack(classes: Array3<u8>, origin_mm: [f64; 3], pixel_mm: f64) -> SliceStack {
    SliceStack {
        classes,
        origin_mm,
        pixel_mm,
        spacing_mm: 1.0,
        clipped_voxels: 0,
    }
}

/// A: a 20 × 6 × 20 pixel block of right cavity over slices 2–7 and, on
/// slices 8–9, a 20 × 2 × 20 block of nasopharynx. B: the same, one slice
/// further on (slices 3–8, 9–10), written as a study's output folder.
fn two_studies(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let block = |first: usize| {
        let mut c = Array3::zeros((40, 14, 40));
        c.slice_mut(s![10..30, first..first + 6, 10..30]).fill(1);
        c.slice_mut(s![10..30, first + 6..first + 8, 10..30])
            .fill(3);
        c
    };
    let a = dir.join("a.nrrd");
    write_stack(&a, &stack(block(2), [-10.0, -5.0, -10.0], 0.5), 55.0).unwrap();
    let b = dir.join("study_b");
    std::fs::create_dir_all(b.join("stacks")).unwrap();
    write_stack(
        &b.join("stacks/average.nrrd"),
        &stack(block(3), [-10.0, -5.0, -10.0], 0.5),
        58.0,
    )
    .unwrap();
    (a, b)
}

fn csv(p: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

#[test]
fn two_blocks_one_slice_apart() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = two_studies(dir.path());
    let out = dir.path().join("cmp");
    let o = common::bin()
        .args(["compare", "--json", "--out"])
        .arg(&out)
        .arg(&a)
        .arg(&b)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // 8 slices × 400 pixels each; 7 slices overlap: Dice 7/8.
    let airway = &j["regions"][0];
    assert_eq!(airway["region"], "airway");
    assert_eq!(airway["dice"].as_f64().unwrap(), 2.0 * 2800.0 / 6400.0);
    assert_eq!(airway["volume_a_mm3"].as_f64().unwrap(), 3200.0 * 0.25);
    // Right: 6 slices each, 5 overlap; nasopharynx: 2 each, 1 overlaps.
    assert_eq!(j["regions"][1]["region"], "right");
    assert_eq!(j["regions"][1]["dice"].as_f64().unwrap(), 5.0 / 6.0);
    assert_eq!(j["regions"][2]["region"], "nasopharynx");
    assert_eq!(j["regions"][2]["dice"].as_f64().unwrap(), 0.5);
    // B read one slice on matches A exactly.
    assert_eq!(j["best_offset_mm"].as_f64().unwrap(), 1.0);
    assert_eq!(j["dice_at_best_offset"].as_f64().unwrap(), 1.0);
    assert_eq!(j["names"][0], "a");
    assert_eq!(j["names"][1], "study_b");
    assert_eq!(j["slices"], serde_json::json!([14, 14]));

    let t = csv(&out.join("tables/agreement.csv"));
    assert_eq!(
        t[0],
        [
            "region",
            "volume_a_mm3",
            "volume_b_mm3",
            "volume_both_mm3",
            "dice",
            "jaccard"
        ]
    );
    assert_eq!(t.len(), 4, "{t:?}");
    let by = csv(&out.join("tables/agreement_by_slice.csv"));
    assert_eq!(
        by[0],
        ["y_mm", "area_a_mm2", "area_b_mm2", "area_both_mm2", "dice"]
    );
    // 14 positions (y −5 … 8); y −5 is empty in both (no Dice), y −3 only A.
    assert_eq!(by.len(), 15);
    assert_eq!(by[1], ["-5.0", "0.0", "0.0", "0.0", ""]);
    assert_eq!(by[3], ["-3.0", "100.0", "0.0", "0.0", "0.0"]);
    assert_eq!(by[4][4], "1.0");
    let off = csv(&out.join("tables/agreement_offsets.csv"));
    assert_eq!(off.len(), 12); // −5 … 5 slices
    for f in [
        "tables/agreement.parquet",
        "tables/agreement_by_slice.parquet",
        "tables/agreement_offsets.parquet",
        "figures/agreement.svg",
        "figures/agreement_sections.svg",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let img = image::open(out.join("figures/agreement.png")).unwrap();
    assert_eq!((img.width(), img.height()), (1000, 900));
    // 8 sections, 4 per row, of the 36 × 36 pixel box around the blocks
    // (8 pixels of margin) drawn at twice the size.
    let img = image::open(out.join("figures/agreement_sections.png")).unwrap();
    assert_eq!(
        (img.width(), img.height()),
        (4 * (72 + 16) + 20, 2 * (72 + 34) + 120)
    );
}

#[test]
fn inputs_that_cannot_be_compared_are_named_in_the_error() {
    let dir = tempfile::tempdir().unwrap();
    let (a, _) = two_studies(dir.path());
    let err = |args: &[&Path]| {
        let o = common::bin().arg("compare").args(args).output().unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // A folder that is not a run's output.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = err(&[&a, &empty]);
    assert!(
        e.contains("empty") && e.contains("stacks/average.nrrd"),
        "{e}"
    );
    // Another pixel size.
    let fine = dir.path().join("fine.nrrd");
    let mut c = Array3::zeros((8, 4, 8));
    c[[3, 2, 3]] = 1;
    write_stack(&fine, &stack(c, [-10.0, -5.0, -10.0], 0.25), 60.0).unwrap();
    let e = err(&[&a, &fine]);
    assert!(
        e.contains("fine.nrrd") && e.contains("the grids differ"),
        "{e}"
    );
    // A NRRD that is not a slice stack.
    let plain = dir.path().join("plain.nrrd");
    std::fs::write(
        &plain,
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n\0\0\0\0\0\0\0\0",
    )
    .unwrap();
    let e = err(&[&plain, &a]);
    assert!(
        e.contains("plain.nrrd") && e.contains("not a rhinomorph slice stack"),
        "{e}"
    );
}
