//! The CT path of `rhinomorph run` against the label path on the same 9
//! NasalSeg cases: `analyses/nasalseg-ct.toml` vs
//! `analyses/ci/nasalseg-ct9-labels.toml`, Dice of the two averages'
//! median-mask stacks (normalised frame). Measured (session 5, CT study with
//! `ams = "floor"`): Dice 0.486 (was 0.299); the CT average held 941 k
//! airway pixels against 442 k (sinuses and the oral cavity in the CT
//! mask). Session 7, with `drop_sinuses = true`: Dice 0.645, 601 k pixels
//! against 442 k; the 0.85 is still not met and this test fails.
//! What is left: CT AMS (floor surrogate on the tracked cavities) 18 mm
//! posterior and 16 mm low on P044, 11 mm and 5 mm on P074 (AMS–choana 45
//! and 57 mm against 66 and 65 from the labels: air below the palate in the
//! tracked sides), ethmoid cells and small sphenoid sinuses, air beside
//! the nasopharynx (P074). Two full runs (~5–7 min on 2 cores), so ignored by default:
//! `cargo test --release --test run_ct -- --ignored --nocapture`.

mod common;

use rhinomorph::pipeline::prepare::read_stack;
use std::path::Path;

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
    assert!((stacks[0].pixel_mm - stacks[1].pixel_mm).abs() < 1e-9);
    assert!((stacks[0].spacing_mm - stacks[1].spacing_mm).abs() < 1e-9);
    let d = stacks[0].airway_dice(&stacks[1]);
    println!("Dice of the CT and label averages' median masks: {d:.3}");
    assert!(d >= 0.85, "Dice {d:.3}");
}
