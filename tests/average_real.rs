//! The deformable-template average on real NasalSeg label cases (a subset
//! of 6 of the 27, to fit CI; the full run is `rhinomorph average
//! analyses/nasalseg.toml`, numbers in the issue notes). Through the
//! `average` command, as a user runs it.

mod common;

#[test]
fn average_of_six_real_cases_completes_and_deformation_beats_rigid() {
    let ids = ["P001", "P007", "P029", "P044", "P096", "P127"];
    let mut files = Vec::new();
    for id in ids {
        let Some(p) = common::shared(&format!("data/nasalseg/labels/{id}_seg.nrrd")) else {
            return;
        };
        files.push(p);
    }
    let dir = tempfile::tempdir().unwrap();
    let mut toml = String::from(
        "name = \"real6\"\nseed = 1\n[input]\nkind = \"labels\"\nlabels = [3, 4, 5]\n\
         [register]\nlambda = 10.0\nlambdas = [10.0]\n",
    );
    for f in &files {
        toml += &format!("[[subjects]]\nfile = \"{}\"\n", f.display());
    }
    let study = dir.path().join("real6.toml");
    std::fs::write(&study, toml).unwrap();
    let out = dir.path().join("out");
    let st = common::bin()
        .args(["-q", "average"])
        .arg(&study)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    let subjects = run["subjects"].as_array().unwrap();
    assert_eq!(subjects.len(), 6);
    assert!(subjects.iter().all(|s| s["status"] == "ok"), "{subjects:?}");
    // Overlap: deformation above rigid at most cavity positions.
    let mut rdr = csv::Reader::from_path(out.join("tables/overlap.csv")).unwrap();
    let mut by: std::collections::BTreeMap<i64, (Option<f64>, Option<f64>)> = Default::default();
    for r in rdr.records() {
        let r = r.unwrap();
        let y: f64 = r[1].parse().unwrap();
        let dice: Option<f64> = r[3].parse().ok();
        let e = by.entry(y.round() as i64).or_default();
        match &r[0] {
            "10" => e.0 = dice,
            "rigid" => e.1 = dice,
            _ => {}
        }
    }
    let cavity: Vec<_> = by
        .iter()
        .filter(|(y, _)| (0..60).contains(*y))
        .filter_map(|(_, (a, b))| a.zip(*b))
        .collect();
    let wins = cavity.iter().filter(|(a, b)| a > b).count();
    let mean = |f: fn(&(f64, f64)) -> f64| cavity.iter().map(f).sum::<f64>() / cavity.len() as f64;
    println!(
        "6 real cases, cavity y 0–60 mm: λ = 10 Dice above rigid at {wins} of {} positions; \
         mean Dice {:.3} vs rigid {:.3}",
        cavity.len(),
        mean(|p| p.0),
        mean(|p| p.1)
    );
    assert!(wins as f64 >= 0.8 * cavity.len() as f64);
    for f in ["average_sheet.png", "overlap.png", "features_matched.png"] {
        assert!(out.join("figures").join(f).exists(), "{f}");
    }
}
