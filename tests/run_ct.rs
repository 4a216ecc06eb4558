//! The CT path of `rhinomorph run` against the label path on the same 9
//! NasalSeg cases: `analyses/nasalseg-ct.toml` vs
//! `analyses/ci/nasalseg-ct9-labels.toml`, Dice of the two averages'
//! median-mask stacks (normalised frame). Measured (session 5, CT study with
//! `ams = "floor"`): Dice 0.486 (was 0.299); the CT average held 941 k
//! airway pixels against 442 k (sinuses and the oral cavity in the CT
//! mask). Session 7, with `drop_sinuses = true`: Dice 0.645, 601 k pixels
//! against 442 k. Session 8 (CT landmarks: anterior tracking split by the
//! mid-sagittal plane and a lost side found again, the head-frame AMS kept
//! within 5 mm of the scanner-frame one, the floor rule blind to air that
//! sees the outside straight ahead; CT AMS 0.5–6.2 mm from the label AMS on
//! all 9 cases, was 0.6–24.8): Dice 0.705, 566 k pixels against 442 k; the
//! issue's 0.85 is still not met and this test fails. What is left
//! (`examples/ct_vs_labels.rs`): with the *label* landmarks the CT masks'
//! aligned median agrees with the labels' at Dice 0.84 only, so the masks
//! differ as much as the landmarks did — 5–27 % of the label 3–5 voxels
//! are not in the CT mask, nearly all above −400 HU (no one threshold
//! fits all cases: `examples/ct_threshold_dice.rs`), the CT mask holds
//! ethmoid cells, small sphenoid sinuses and (P074) the oral cavity joined
//! behind the soft palate; the CT choana lies 1.2–4.7 mm anterior of the
//! label choana, so the CT AMS–choana is 1–4 mm short on 8 of 9 cases.
//! Session 10's step-top AMS put the CT AMS 20–23 mm off on P059 and P092
//! (the ridge found on air floors raised by a shut inferior meatus): Dice
//! 0.524. Session 11: the CT ridge window 10–25 % (`ams::StepRule::CT`),
//! the ethmoid cells dropped with the sinuses (`prep::islands`), the
//! choanae joined within 9 mm of the floor (CT AMS 0.9–6.3 mm and choana
//! 0.1–5.3 mm from the label ones): Dice 0.700 with the window alone, 0.768
//! with the islands, 0.780 with the choana rule; the proxy of
//! `examples/ct_vs_labels.rs` is 0.784 (0.855 with the label landmarks).
//! Session 12: the cells under the roof dropped and the mask grown into thin
//! slits after the landmarks (`align::ct::finish_sinus_drop`; mean native
//! Dice with labels 3–5 0.817 → 0.846): Dice 0.802, 893 k pixels against
//! 783 k. With the label landmarks as landmark files and the label study's
//! template (`[template] subject = "P044"`): 0.848, so the CT landmarks are
//! now the larger part of the gap; with the CT landmarks and template P044:
//! 0.784 (before this session's mask steps: 0.765).
//! Session 16: `rhinomorph compare` of the two gives airway 0.8018, right
//! 0.755, left 0.737, nasopharynx 0.861, and 0.8144 with the label average
//! read 1 mm earlier (both CT landmarks lie in front of the label ones).
//! Session 18: the mouth's air dropped after the landmarks (`prep::oral`;
//! P074 only, 9.96 mL): airway 0.8090 (right 0.766, left 0.749, nasopharynx
//! 0.860; 0.8233 read 1 mm earlier). With the label masks themselves and the
//! CT landmarks the aligned-median proxy is 0.809 only (CT masks: 0.789;
//! label landmarks on the CT masks: 0.881; Python, 0.5 mm grid), so what is
//! left is the landmarks.
//! Session 19: both studies with `[template] iterations = 3` (the paper's
//! step 5; the medoid is a near-tie and one pass leaves the average tied to
//! it): airway 0.8167 (right 0.772, left 0.771, nasopharynx 0.857; 0.8261
//! read 1 mm earlier). The label landmarks then no longer help (0.8147), so
//! what is left is the masks: 57.9 mL against 49.5 mL.
//! Session 20: both averages over the population's extent (`[template]
//! extent`, the default: where at least half of the subjects have airway,
//! y −20…89 and −21…88 mm, 110 slices each, where the templates gave 107 and
//! 104): airway 0.8205 (right 0.772, left 0.771, nasopharynx 0.866; 0.8274
//! read 1 mm earlier). With the high ethmoid cells dropped from the CT masks
//! (`prep::islands::drop_high_islands`): 0.8292 (right 0.781, left 0.787;
//! 0.8353 read 1 mm earlier). Session 21, the CT choana where the septum
//! divides less than half of the height (`align::septum_share`; was the
//! join, 0.0–5.3 mm in front of the label cut): 0.8419 (right 0.795, left
//! 0.801, nasopharynx 0.878), best read at offset 0; 0.8497 over y ≤ 82 mm
//! (the CT average ends 2 mm earlier, at 86 against 88 mm). Oracles on the
//! masks: without the CT air more than 2 mm from the labels 0.858, with the
//! label AMS 0.841 (no gain).
//! Session 22, the lip air below the nostrils dropped with the mouth's
//! (`prep::oral`: in front of the AMS, > 15 mm below the AMS–choana line;
//! P044 1.60 mL): 0.8428 (right 0.797, left 0.802, nasopharynx 0.878).
//! Oracles: the label mid-sagittal plane 0.840 (no gain); the CT air more
//! than 2 mm from the labels taken out of one case at a time: P059 0.849,
//! P044 0.845, P074 0.843, all 9 0.858.
//! Session 23, the occupancy atlas of the 18 NasalSeg label maps without a
//! CT (`align::atlas`; in front of the choana and above the AMS, air where
//! fewer than 3 of them hold airway dropped; other people than these 9, so
//! the agreement stays a test): **0.8507** (right 0.815, left 0.806,
//! nasopharynx 0.878; 51.9 vs 51.0 mL); at least 2 / 4 / 5 of 18: 0.8490 /
//! 0.8504 / 0.8518. 1 and 2 threads give identical tables. Oracles
//! on the masks: the label AMS and choana together 0.862 (the template then
//! P044, as in the label study), one case at a time 0.828–0.850 (the
//! template flips between P092 and P029 with them).
//!
//! Two full runs (about 3 min on 2 cores). CI runs them and holds the
//! agreement at the 0.85.

mod common;

use std::path::Path;

/// Runs the CT study and the label study of the same 9 cases into a
/// temporary folder and returns `rhinomorph compare`'s JSON of their
/// averages (`None` without `../shared`).
fn ct_and_label_studies_compared() -> Option<serde_json::Value> {
    common::shared("data/nasalseg/ct/P001_img.nrrd")?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let mut outs = Vec::new();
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
        let subjects = std::fs::read_to_string(out.join("tables/subjects.csv")).unwrap();
        println!("{subjects}");
        // 9 subjects, every one ok.
        assert_eq!(subjects.lines().count(), 10, "{subjects}");
        assert_eq!(subjects.matches(",ok,").count(), 9, "{subjects}");
        if name == "ct" {
            // P074's open mouth and P044's lip air are told (prep::oral),
            // and no other subject's.
            let mut mouths: Vec<String> = common::run_warnings(&out)
                .into_iter()
                .filter(|w| w.contains("air in the mouth"))
                .collect();
            mouths.sort();
            assert_eq!(mouths.len(), 2, "{mouths:?}");
            assert!(mouths[0].starts_with("P044: 1.6 mL"), "{mouths:?}");
            assert!(mouths[1].starts_with("P074: 10.0 mL"), "{mouths:?}");
        }
        outs.push(out);
    }
    let o = common::bin()
        .args(["compare", "--json"])
        .args(&outs)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    println!("{}", serde_json::to_string_pretty(&c).unwrap());
    Some(c)
}

fn airway_dice(c: &serde_json::Value) -> f64 {
    assert_eq!(c["regions"][0]["region"], "airway");
    c["regions"][0]["dice"].as_f64().unwrap()
}

#[test]
fn ct_average_agrees_with_the_label_average_of_the_same_cases() {
    let Some(c) = ct_and_label_studies_compared() else {
        return;
    };
    let d = airway_dice(&c);
    println!("Dice of the CT and label averages' median masks: {d:.4} (the issue's target 0.85)");
    assert!(
        d >= 0.85,
        "Dice {d:.4} is below the issue's 0.85 (0.8507 in session 23)"
    );
    // The studies' landmarks differ by about a slice along y, no more.
    assert!(c["best_offset_mm"].as_f64().unwrap().abs() <= 2.0, "{c}");
}
