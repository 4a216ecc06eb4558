//! Airway masks on the real NasalSeg data: CT external-air removal scored
//! against the labels of the same case, and label maps to masks.

mod common;

use rayon::prelude::*;
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::PrepError;
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::prep::score::{score_ct_case, score_sinus_case};
use rhinomorph::volume::Volume;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[test]
fn ct_outside_air_is_removed_and_the_cavity_kept_on_all_nine_cases() {
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let ids = common::NASALSEG_CT_IDS;
    let params = MaskParams::default();
    let scores: Vec<(String, f64, f64)> = ids
        .par_iter()
        .map(|id| {
            let (ct, labels) = common::nasalseg_ct_case(&root, id);
            let (m, report) = mask::from_ct(&ct, &params).unwrap();
            assert_eq!(
                report.anterior_face,
                (1, false),
                "{id}: anterior is the y = 0 face in these LPS files"
            );
            let s = score_ct_case(&ct, &labels, &m, &params);
            (id.to_string(), s.kept, s.removed)
        })
        .collect();
    for (id, k, r) in &scores {
        eprintln!("{id}: kept {:.3} %, removed {:.3} %", 100.0 * k, 100.0 * r);
        assert!(*k >= 0.97, "{id}: kept {k}");
        assert!(*r >= 0.95, "{id}: removed {r}");
    }
    let kept = median(scores.iter().map(|s| s.1).collect());
    let removed = median(scores.iter().map(|s| s.2).collect());
    eprintln!(
        "median kept {:.3} %, median removed {:.3} %",
        100.0 * kept,
        100.0 * removed
    );
    assert!(
        kept >= 0.99 && removed >= 0.99,
        "medians kept {kept}, removed {removed}"
    );
}

/// Dice of an airway mask with labels 3+4+5 on the native grid.
fn dice_with_airway_labels(m: &mask::AirwayMask, labels: &Volume<i32>) -> f64 {
    let (mut both, mut nm, mut nl) = (0usize, 0usize, 0usize);
    for (&v, &l) in m.classes.data.iter().zip(labels.data.iter()) {
        let (a, b) = (v != 0, (3..=5).contains(&l));
        both += usize::from(a && b);
        nm += usize::from(a);
        nl += usize::from(b);
    }
    2.0 * both as f64 / (nm + nl) as f64
}

/// `drop_sinuses` (issue 5's option, issue 12's CT study): per case the
/// share of label 3+4 air kept, of label 1+2 air removed, and the extra air
/// left (mm³; labels 1/2 and unlabelled air > 2 mm from labels 3–5), and the
/// Dice with labels 3–5 before and after the ethmoid islands
/// ([`rhinomorph::prep::islands`]). Measured (session 7, chambers only):
/// without the option kept 99.3–100 %, removed 0 % (76 % on P074), extra
/// 19.7–77.2 mL (median 50.4); with it kept 98.8–99.9 %, removed 92.8–100 %
/// (median 99.9 %), extra 3.6–30.0 mL (median 9.5). Session 11, with the
/// islands: kept 93.8 % (P044, whose label 3+4 voxels are air at −400 HU
/// for only 73 %) and 97.7–99.9 % on the others (median 98.9 %), extra
/// 1.6–26.5 mL (median 5.1); the islands raise the Dice on every case.
#[test]
fn ct_drop_sinuses_removes_the_maxillary_sinuses_and_keeps_the_cavity() {
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let ids = common::NASALSEG_CT_IDS;
    let params = MaskParams {
        drop_sinuses: true,
        ..Default::default()
    };
    let scores: Vec<(String, f64, f64, f64, f64)> = ids
        .par_iter()
        .map(|id| {
            let (ct, labels) = common::nasalseg_ct_case(&root, id);
            let (m, _) = mask::from_ct(&ct, &params).unwrap();
            let before = score_sinus_case(&ct, &labels, &m, &params);
            let (d, r) = rhinomorph::align::ct::drop_sinuses(&m, &params).unwrap();
            let s = score_sinus_case(&ct, &labels, &d, &params);
            // The chambers alone, for the islands' share.
            let seed = rhinomorph::align::air::plane_and_choana(&m).unwrap().2;
            let (chambers, _) = mask::drop_chambers(&m, seed, &params).unwrap();
            let (d0, d1) = (
                dice_with_airway_labels(&chambers, &labels),
                dice_with_airway_labels(&d, &labels),
            );
            eprintln!(
                "{id}: kept {:.2} % (before {:.2} %), sinus removed {:.2} % (before {:.2} %), extra {:.0} mm³ (before {:.0} mm³); islands {:.2} mL, Dice {d0:.3} -> {d1:.3}",
                100.0 * s.kept,
                100.0 * before.kept,
                100.0 * s.removed_sinus,
                100.0 * before.removed_sinus,
                s.extra_mm3,
                before.extra_mm3,
                r.island_voxels as f64 * ct.geometry.voxel_volume().0 / 1000.0,
            );
            assert!(r.island_voxels > 0, "{id}: no island dropped");
            assert!(d1 > d0 + 0.01, "{id}: islands Dice {d0:.3} -> {d1:.3}");
            (id.to_string(), s.kept, s.removed_sinus, s.extra_mm3, before.extra_mm3)
        })
        .collect();
    for (id, k, r, e, e0) in &scores {
        assert!(*k >= 0.93, "{id}: kept {k}");
        assert!(*r >= 0.90, "{id}: sinus removed {r}");
        assert!(*e <= 0.6 * e0, "{id}: extra {e} mm³ of {e0}");
    }
    let removed = median(scores.iter().map(|s| s.2).collect());
    let extra = median(scores.iter().map(|s| s.3).collect());
    let kept = median(scores.iter().map(|s| s.1).collect());
    eprintln!(
        "median kept {:.2} %, sinus removed {:.2} %, extra {extra:.0} mm³",
        100.0 * kept,
        100.0 * removed
    );
    assert!(kept >= 0.985 && removed >= 0.99, "{kept} {removed}");
    assert!(extra <= 8_000.0, "median extra {extra} mm³");
}

#[test]
fn label_masks_keep_side_identity_and_the_airway_volume() {
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let cases: serde_json::Value =
        serde_json::from_slice(&std::fs::read(root.join("cases.json")).unwrap()).unwrap();
    let cases = cases["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 27);
    cases.par_iter().for_each(|case| {
        let id = case["id"].as_str().unwrap();
        let labels = io::read_volume(
            root.join(format!("labels/{id}_seg.nrrd")),
            &ReadLimits::default(),
        )
        .unwrap()
        .to_labels()
        .unwrap();
        let m = mask::from_labels(&labels, &MaskParams::default()).unwrap();
        let v = &case["volume_ml"];
        let expected = v["nasal_cavity_right"].as_f64().unwrap()
            + v["nasal_cavity_left"].as_f64().unwrap()
            + v["nasopharynx"].as_f64().unwrap();
        let got = m.volume_mm3() / 1000.0;
        // Only stray components below 20 mm³ may go (cases.json rounds to 0.001 mL).
        assert!(
            got <= expected + 2e-3 && got >= expected * 0.99,
            "{id}: mask {got} mL vs labels 3+4+5 {expected} mL"
        );
        // Side identity: right cavity voxels are label 3 in the input.
        for (c, l) in m.classes.data.iter().zip(labels.data.iter()) {
            match *c {
                1 => assert_eq!(*l, 3),
                2 => assert_eq!(*l, 4),
                3 => assert_eq!(*l, 5),
                0 => {}
                other => panic!("{id}: class {other}"),
            }
        }
    });
}

#[test]
fn labels_absent_from_the_file_are_listed() {
    let g = rhinomorph::volume::Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
    let v = Volume::from_file_order([2, 1, 1], vec![1, 2], g).unwrap();
    let e = mask::from_labels(&v, &MaskParams::default()).unwrap_err();
    assert_eq!(
        e,
        PrepError::MissingLabels {
            missing: vec![3, 4, 5],
            present: vec![1, 2]
        }
    );
    assert!(e.to_string().contains("labels present: [1, 2]"));
    let ct = Volume::from_file_order([2, 1, 1], vec![40.0f32, 60.0], g).unwrap();
    let e = mask::from_ct(&ct, &MaskParams::default()).unwrap_err();
    assert!(e.to_string().contains("no air below -400 HU"), "{e}");
}

/// `rhinomorph mask --drop-sinuses` on a real CT: the option reaches the
/// mask (P119: drop_chambers removes 10.2 mL, `examples/ct_extra_air.rs`).
#[test]
fn mask_command_drops_the_sinuses_when_asked() {
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mut ml = Vec::new();
    for drop in [false, true] {
        let out = dir.path().join(format!("m{drop}.nrrd"));
        let mut cmd = common::bin();
        cmd.arg("mask")
            .arg(root.join("ct/P119_img.nrrd"))
            .args(["--kind", "ct", "--out"])
            .arg(&out);
        if drop {
            cmd.arg("--drop-sinuses");
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        ml.push(airway_ml(&out));
    }
    eprintln!(
        "P119 mask {:.2} mL, with --drop-sinuses {:.2} mL",
        ml[0], ml[1]
    );
    let dropped = ml[0] - ml[1];
    // Session 7 (chambers only): 9–11.5 mL; session 11 with the ethmoid
    // islands: 14.47 mL; session 12 with the roof cells and the slits: 14.54 mL;
    // session 20 with the high cells (16 mm above this command's default bone
    // AMS): 15.56 mL.
    assert!((14.8..16.3).contains(&dropped), "dropped {dropped} mL");
}

/// `rhinomorph landmarks --kind ct --drop-sinuses --ams floor` gives the
/// landmarks a CT study with `ams = "floor"` and `drop_sinuses = true`
/// aligns with (`analyses/nasalseg-ct.toml`): the same AMS, choana and plane
/// as the library's `from_ct_with(.., CtAms::Floor)` on the dropped mask,
/// so a user can export them, correct them in 3D Slicer and give them back
/// as `landmarks = FILE`. The default `--ams bone` is another point (P119:
/// 5.1 mm away, session 17).
#[test]
fn landmarks_command_takes_the_study_s_ams_rule() {
    use rhinomorph::align::ct::{self, CtAms};
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let path = root.join("ct/P119_img.nrrd");
    let cli = |ams: &str| -> [f64; 3] {
        let o = common::bin()
            .arg("-q")
            .arg("landmarks")
            .arg(&path)
            .args(["--kind", "ct", "--drop-sinuses", "--json", "--ams", ams])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let a = v["ams"].as_array().unwrap();
        [0, 1, 2].map(|k| a[k].as_f64().unwrap())
    };
    let params = MaskParams::default();
    let img = io::read_volume(&path, &ReadLimits::default())
        .unwrap()
        .to_f32();
    let (m, _) = mask::from_ct(&img, &params).unwrap();
    let (d, _) = ct::drop_sinuses(&m, &params).unwrap();
    let lib = ct::from_ct_with(&img, &d, CtAms::Floor).unwrap();
    let floor = cli("floor");
    for k in 0..3 {
        assert!(
            (floor[k] - lib.ams[k]).abs() < 1e-9,
            "{floor:?} vs {:?}",
            lib.ams
        );
    }
    let bone = cli("bone");
    let apart = (0..3)
        .map(|k| (bone[k] - floor[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(apart > 1.0, "bone and floor AMS only {apart:.2} mm apart");
}

/// The last two steps of the CT study's mask (issue 12), after
/// `drop_sinuses` and the landmarks: the ethmoid cells under the roof
/// ([`rhinomorph::align::ct::drop_roof_cells`]) and the growth into thin
/// slits ([`rhinomorph::prep::slits`]), each scored by the Dice with labels
/// 3–5 on the native grid. Measured (session 12): `drop_sinuses` alone mean
/// 0.817 (0.702–0.904); with the roof 0.837 (P001 0.817 → 0.861, P119
/// 0.845 → 0.883; no case lower by more than 0.001); with the slits 0.847
/// (P044 0.757 → 0.823, P059 0.785 → 0.816; P119 0.883 → 0.854). Then
/// the high cells that are pieces of their own in a coronal plane
/// ([`rhinomorph::align::ct::drop_high_islands`], session 20; the study's
/// floor AMS, which the roof and the slits do not read).
#[test]
fn ct_roof_cells_and_slits_bring_the_mask_nearer_the_labels() {
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let params = MaskParams {
        drop_sinuses: true,
        ..Default::default()
    };
    let scores: Vec<[f64; 4]> = common::NASALSEG_CT_IDS
        .par_iter()
        .map(|id| {
            let (ct, labels) = common::nasalseg_ct_case(&root, id);
            let (m, _) = mask::from_ct(&ct, &params).unwrap();
            let (d, _) = rhinomorph::align::ct::drop_sinuses(&m, &params).unwrap();
            let lm =
                rhinomorph::align::ct::from_ct_with(&ct, &d, rhinomorph::align::ct::CtAms::Floor)
                    .unwrap();
            let (r, n_roof) = rhinomorph::align::ct::drop_roof_cells(&d, &lm);
            let (s, n_slit) = rhinomorph::prep::slits::grow_into_slits(
                &r,
                &ct,
                &rhinomorph::prep::slits::SlitParams::default(),
                rhinomorph::prep::slits::unsided,
            );
            let (h, n_high) = rhinomorph::align::ct::drop_high_islands(&s, &lm);
            let dice = [&d, &r, &s, &h].map(|m| dice_with_airway_labels(m, &labels));
            eprintln!(
                "{id}: Dice {:.3} -> roof {:.3} ({n_roof} voxels) -> slits {:.3} ({n_slit} voxels) -> high cells {:.4} ({n_high} voxels)",
                dice[0], dice[1], dice[2], dice[3]
            );
            assert!(dice[1] >= dice[0] - 0.005, "{id}: roof {dice:?}");
            assert!(dice[2] >= dice[1] - 0.04, "{id}: slits {dice:?}");
            assert!(dice[2] >= 0.69, "{id}: {dice:?}");
            assert!(dice[3] >= dice[2] - 0.003, "{id}: high cells {dice:?}");
            dice
        })
        .collect();
    let mean = |k: usize| scores.iter().map(|d| d[k]).sum::<f64>() / scores.len() as f64;
    eprintln!(
        "mean Dice {:.4} -> roof {:.4} -> slits {:.4} -> high cells {:.4}",
        mean(0),
        mean(1),
        mean(2),
        mean(3)
    );
    assert!(
        mean(3) >= mean(2) + 0.006,
        "high cells: {} -> {}",
        mean(2),
        mean(3)
    );
    assert!(
        mean(1) >= mean(0) + 0.015,
        "roof: {} -> {}",
        mean(0),
        mean(1)
    );
    assert!(
        mean(2) >= mean(1) + 0.006,
        "slits: {} -> {}",
        mean(1),
        mean(2)
    );
    assert!(mean(2) >= 0.84, "final mean {}", mean(2));
}

/// The mouth's air (`prep::oral`, the first of the CT study's mask steps
/// after the landmarks): on the 9 NasalSeg CT cases with the study's
/// landmarks (`drop_sinuses`, `ams = "floor"`) it drops the oral cavity of
/// P074 (open mouth) and nothing of the others, and none of what it drops is
/// labelled airway. Measured (session 18, native grid): P074 9.96 mL
/// dropped, 0.00 mL of it in labels 3–5, Dice with labels 3–5 0.702 → 0.766
/// (of the study's finished mask inside the slicing box: 0.714 → 0.807);
/// the other 8 cases 0 voxels. Session 22, with the lip air below the
/// nostrils (in front of the AMS, > 15 mm below the AMS–choana line): P044
/// loses 1.60 mL (Dice 0.742 -> 0.764), P059 0.09 mL, none of it labelled.
#[test]
fn ct_mouth_air_is_dropped_and_the_nasal_airway_kept() {
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let params = MaskParams {
        drop_sinuses: true,
        ..Default::default()
    };
    common::NASALSEG_CT_IDS.par_iter().for_each(|id| {
        let (ct, labels) = common::nasalseg_ct_case(&root, id);
        let (m, _) = mask::from_ct(&ct, &params).unwrap();
        let (d, _) = rhinomorph::align::ct::drop_sinuses(&m, &params).unwrap();
        let lm =
            rhinomorph::align::ct::from_ct_with(&ct, &d, rhinomorph::align::ct::CtAms::Floor)
                .unwrap();
        let (o, n) = rhinomorph::prep::oral::drop_oral_air(
            &d,
            lm.ams.into(),
            lm.choana.into(),
            lm.midsagittal.normal.into(),
            &rhinomorph::prep::oral::OralParams::default(),
        );
        let vv = ct.geometry.voxel_volume().0 / 1000.0;
        let mut in_labels = 0usize;
        for ((&a, &b), &l) in d.classes.data.iter().zip(o.classes.data.iter()).zip(labels.data.iter())
        {
            if a != 0 && b == 0 && (3..=5).contains(&l) {
                in_labels += 1;
            }
        }
        let (before, after) = (
            dice_with_airway_labels(&d, &labels),
            dice_with_airway_labels(&o, &labels),
        );
        eprintln!(
            "{id}: mouth air {:.2} mL dropped, {:.2} mL of it labelled; Dice {before:.3} -> {after:.3}",
            n as f64 * vv,
            in_labels as f64 * vv
        );
        assert!(in_labels as f64 * vv <= 0.05, "{id}: {in_labels} labelled voxels dropped");
        if *id == "P074" {
            assert!(n as f64 * vv >= 8.0, "{id}: only {:.2} mL dropped", n as f64 * vv);
            assert!(after >= before + 0.04, "{id}: Dice {before} -> {after}");
        } else if *id == "P044" {
            // The lip air below the nostrils (more than 15 mm below the
            // AMS–choana line in front of the AMS).
            let ml = n as f64 * vv;
            assert!((1.0..=2.5).contains(&ml), "{id}: {ml:.2} mL dropped");
            assert!(after > before, "{id}: Dice {before} -> {after}");
        } else {
            // P059: 0.09 mL of lip air (session 22); the others none.
            assert!(n as f64 * vv <= 0.12, "{id}: {:.2} mL dropped", n as f64 * vv);
        }
    });
}

/// The 18 NasalSeg label maps that have no CT: the CT study's atlas references.
fn atlas_references(root: &std::path::Path) -> Vec<std::path::PathBuf> {
    common::label_files(&root.join("labels"))
        .into_iter()
        .filter(|f| {
            let name = f.file_name().unwrap().to_string_lossy();
            !common::NASALSEG_CT_IDS
                .iter()
                .any(|id| name.starts_with(id))
        })
        .collect()
}

/// The airway volume (mL, non-zero voxels) of a mask file the `mask` command wrote.
fn airway_ml(path: &std::path::Path) -> f64 {
    let v = io::read_volume(path, &ReadLimits::default())
        .unwrap()
        .to_labels()
        .unwrap();
    let n = v.data.iter().filter(|x| **x != 0).count();
    n as f64 * v.geometry.voxel_volume().0 / 1000.0
}

/// The occupancy atlas (`align::atlas`, the CT study's last mask step) of
/// the 18 NasalSeg label maps that have no CT, on the 9 that have one
/// (their finished masks, `finish_sinus_drop`): it raises the mean Dice
/// with labels 3–5 and lowers no case by more than 0.003, and little of
/// what it drops is labelled. Measured (session 23, native grid): mean
/// 0.8679 → 0.8769 (P059 0.837 → 0.862, P074 0.798 → 0.816, P044 and P092
/// +0.0001), 0.22–3.56 mL dropped per case, 0.05–0.52 mL of it labelled.
#[test]
fn ct_atlas_of_other_people_brings_the_mask_nearer_the_labels() {
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let refs = atlas_references(&root);
    assert_eq!(refs.len(), 18);
    let atlas = rhinomorph::align::atlas::AirwayAtlas::from_label_files(
        &refs,
        Default::default(),
        &ReadLimits::default(),
    )
    .unwrap();
    assert_eq!(atlas.subjects, 18);
    let params = MaskParams {
        drop_sinuses: true,
        ..Default::default()
    };
    let scores: Vec<[f64; 2]> = common::NASALSEG_CT_IDS
        .par_iter()
        .map(|id| {
            let (ct, labels) = common::nasalseg_ct_case(&root, id);
            let (m, _) = mask::from_ct(&ct, &params).unwrap();
            let (d, _) = rhinomorph::align::ct::drop_sinuses(&m, &params).unwrap();
            let lm =
                rhinomorph::align::ct::from_ct_with(&ct, &d, rhinomorph::align::ct::CtAms::Floor)
                    .unwrap();
            let (f, _) = rhinomorph::align::ct::finish_sinus_drop(&d, &ct, &lm);
            let (a, n) = atlas.drop_rare(&f, &lm, rhinomorph::align::atlas::ATLAS_MIN_SUBJECTS);
            let vv = ct.geometry.voxel_volume().0 / 1000.0;
            let labelled = f
                .classes
                .data
                .iter()
                .zip(a.classes.data.iter())
                .zip(labels.data.iter())
                .filter(|((x, y), l)| **x != 0 && **y == 0 && (3..=5).contains(*l))
                .count();
            let dice = [&f, &a].map(|m| dice_with_airway_labels(m, &labels));
            eprintln!(
                "{id}: atlas drops {:.2} mL, {:.2} mL of it labelled; Dice {:.4} -> {:.4}",
                n as f64 * vv,
                labelled as f64 * vv,
                dice[0],
                dice[1]
            );
            assert!(dice[1] >= dice[0] - 0.003, "{id}: {dice:?}");
            assert!(
                labelled as f64 * vv <= 0.6,
                "{id}: {labelled} labelled voxels dropped"
            );
            dice
        })
        .collect();
    let mean = |k: usize| scores.iter().map(|d| d[k]).sum::<f64>() / scores.len() as f64;
    eprintln!("mean Dice {:.4} -> atlas {:.4}", mean(0), mean(1));
    assert!(mean(1) >= mean(0) + 0.006, "{} -> {}", mean(0), mean(1));
}

/// `rhinomorph mask --drop-sinuses --ams floor --atlas REFS...` is the CT
/// study's mask with its atlas step: on P059 with the 18 label maps without
/// a CT it drops what the library's `AirwayAtlas::drop_rare` drops (3.04 mL,
/// session 23); an impossible `--atlas-min-subjects` is an error that says
/// so, and `--atlas` without `--drop-sinuses` is refused.
#[test]
fn mask_command_applies_the_atlas() {
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let refs = atlas_references(&root);
    let dir = tempfile::tempdir().unwrap();
    let mut ml = Vec::new();
    for with in [false, true] {
        let out = dir.path().join(format!("m{with}.nrrd"));
        let mut cmd = common::bin();
        cmd.arg("mask")
            .arg(root.join("ct/P059_img.nrrd"))
            .args(["--kind", "ct", "--drop-sinuses", "--ams", "floor", "--out"])
            .arg(&out);
        if with {
            cmd.arg("--atlas").args(&refs);
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        ml.push(airway_ml(&out));
    }
    let dropped = ml[0] - ml[1];
    eprintln!("P059: the atlas drops {dropped:.2} mL");
    assert!((2.8..3.3).contains(&dropped), "dropped {dropped} mL");
    let o = common::bin()
        .arg("mask")
        .arg(root.join("ct/P059_img.nrrd"))
        .args([
            "--kind",
            "ct",
            "--drop-sinuses",
            "--ams",
            "floor",
            "--atlas-min-subjects",
            "19",
            "--out",
        ])
        .arg(dir.path().join("x.nrrd"))
        .arg("--atlas")
        .args(&refs)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("between 1 and the 18"),
        "{err}"
    );
    assert!(!dir.path().join("x.nrrd").exists());
    let o = common::bin()
        .arg("mask")
        .arg(root.join("ct/P059_img.nrrd"))
        .args(["--kind", "ct", "--out"])
        .arg(dir.path().join("y.nrrd"))
        .arg("--atlas")
        .arg(&refs[0])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--drop-sinuses"));
}
