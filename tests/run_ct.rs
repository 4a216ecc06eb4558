//! The CT path of `rhinomorph run` against the label path on the same 9
//! NasalSeg cases: `analyses/nasalseg-ct.toml` vs
//! `analyses/ci/nasalseg-ct9-labels.toml`, Dice of the two averages'
//! median-mask stacks (normalised frame). Measured (session 5, CT study with
//! `ams = "floor"`): Dice 0.486 (was 0.299); the CT average holds 941 k
//! airway pixels against 442 k (sinuses and the oral cavity stay in the CT
//! mask: `drop_sinuses` is not built), so the 0.85 is not met and
//! this test fails. Two full runs (~5–7 min on 2 cores), so ignored by default:
//! `cargo test --release --test run_ct -- --ignored --nocapture`.

mod common;

use rhinomorph::pipeline::prepare::read_stack;
use rhinomorph::slice::SliceStack;
use std::path::Path;

/// Dice of the airway (class ≠ 0) of two stacks in the normalised frame:
/// every pixel of `a` is compared with the nearest pixel of `b` (the grids
/// share pixel size and spacing; their origins may differ).
fn dice(a: &SliceStack, b: &SliceStack) -> f64 {
    assert!((a.pixel_mm - b.pixel_mm).abs() < 1e-9 && (a.spacing_mm - b.spacing_mm).abs() < 1e-9);
    let (na, nb) = (
        a.classes.iter().filter(|c| **c != 0).count(),
        b.classes.iter().filter(|c| **c != 0).count(),
    );
    let mut both = 0usize;
    for ((ix, iy, iz), c) in a.classes.indexed_iter() {
        if *c == 0 {
            continue;
        }
        let x = a.origin_mm[0] + ix as f64 * a.pixel_mm;
        let y = a.origin_mm[1] + iy as f64 * a.spacing_mm;
        let z = a.origin_mm[2] + iz as f64 * a.pixel_mm;
        let jx = ((x - b.origin_mm[0]) / b.pixel_mm).round();
        let jy = ((y - b.origin_mm[1]) / b.spacing_mm).round();
        let jz = ((z - b.origin_mm[2]) / b.pixel_mm).round();
        if jx < 0.0 || jy < 0.0 || jz < 0.0 {
            continue;
        }
        if let Some(v) = b.classes.get([jx as usize, jy as usize, jz as usize]) {
            both += usize::from(*v != 0);
        }
    }
    2.0 * both as f64 / (na + nb) as f64
}

#[test]
#[ignore = "two full studies (~3–4 min); run with --ignored"]
fn ct_average_agrees_with_the_label_average_of_the_same_cases() {
    if common::shared("data/nasalseg/ct/P001_img.nrrd").is_none() {
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let mut stacks = Vec::new();
    for (study, name) in [
        ("analyses/nasalseg-ct.toml", "ct"),
        ("analyses/ci/nasalseg-ct9-labels.toml", "labels"),
    ] {
        let out = dir.path().join(name);
        let o = common::bin()
            .arg("run")
            .arg(root.join(study))
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        println!("{study}:\n{err}");
        assert!(o.status.success(), "{err}");
        println!(
            "{}",
            std::fs::read_to_string(out.join("tables/subjects.csv")).unwrap()
        );
        stacks.push(read_stack(&out.join("stacks/average.nrrd")).unwrap());
    }
    let d = dice(&stacks[0], &stacks[1]);
    println!("Dice of the CT and label averages' median masks: {d:.3}");
    assert!(d >= 0.85, "Dice {d:.3}");
}
