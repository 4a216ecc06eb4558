//! CSA on the 27 real NasalSeg label cases (issue 8 acceptance), through
//! `rhinomorph csa analyses/nasalseg.toml` as a user runs it (it runs the
//! average first): the average's total CSA per side lies in the subjects'
//! p10–p90 band at ≥ 90 % of positions and has the real shape — a rise to
//! an anterior peak, a notch around the nasal valve, a plateau; passages
//! add up to the side total exactly.

mod common;

use std::collections::BTreeMap;

#[test]
fn csa_of_the_27_real_cases_has_the_real_shape_and_the_average_is_in_the_band() {
    if common::shared("data/nasalseg/labels/P001_seg.nrrd").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let study = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("analyses/nasalseg.toml");
    let st = common::bin()
        .args(["-q", "csa"])
        .arg(&study)
        .arg("--out")
        .arg(dir.path())
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .status()
        .unwrap();
    assert!(st.success());
    let read = |name: &str| -> Vec<csv::StringRecord> {
        csv::Reader::from_path(dir.path().join("tables").join(name))
            .unwrap()
            .records()
            .map(Result::unwrap)
            .collect()
    };
    // Band check per side.
    for r in read("csa_band.csv") {
        if &r[1] == "total" && &r[0] != "common" {
            let (n, inside): (f64, f64) = (r[2].parse().unwrap(), r[3].parse().unwrap());
            eprintln!("{} total: {inside}/{n} positions in p10–p90", &r[0]);
            assert!(n >= 60.0 && inside / n >= 0.9, "{r:?}");
        }
    }
    // The average's total CSA per side: peak, notch, plateau.
    let mut avg: BTreeMap<(String, i64), f64> = BTreeMap::new();
    for r in read("csa_population.csv") {
        if &r[1] == "total" && !r[8].is_empty() {
            let y: f64 = r[2].parse().unwrap();
            avg.insert((r[0].to_string(), y.round() as i64), r[8].parse().unwrap());
        }
    }
    for side in ["right", "left"] {
        let a = |lo: i64, hi: i64| -> Vec<(i64, f64)> {
            avg.iter()
                .filter(|((s, y), _)| s == side && (lo..=hi).contains(y))
                .map(|((_, y), v)| (*y, *v))
                .collect()
        };
        let curve: Vec<String> = a(-40, 60)
            .iter()
            .map(|(y, v)| format!("{y}:{v:.0}"))
            .collect();
        eprintln!("{side} average total CSA (y: mm²): {}", curve.join(" "));
        // The vestibule lies in front of AMS (the top of the step down into
        // it): the peak at y = −4 on the right (session 10).
        let (yp, peak) = a(-20, 12)
            .into_iter()
            .fold((0, 0.0), |b, p| if p.1 > b.1 { p } else { b });
        let notch = a(yp, 25).iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let plateau: Vec<f64> = a(30, 58).iter().map(|p| p.1).collect();
        let mean = plateau.iter().sum::<f64>() / plateau.len() as f64;
        let sd =
            (plateau.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / plateau.len() as f64).sqrt();
        eprintln!(
            "{side}: anterior peak {peak:.0} mm² at y = {yp}, notch {notch:.0} mm², plateau {mean:.0} ± {sd:.0} mm²"
        );
        assert!(
            notch < 0.97 * peak,
            "{side}: no notch after the anterior peak"
        );
        assert!(mean > 1.25 * notch, "{side}: no plateau above the notch");
        assert!(sd / mean < 0.1, "{side}: the plateau is not flat");
        assert!((120.0..300.0).contains(&mean), "{side}: plateau {mean} mm²");
    }
    // Passages add up to the side total in every slice, in pixels.
    let mut sums: BTreeMap<(String, String, String), (i64, i64)> = BTreeMap::new();
    for r in read("csa.csv") {
        let px: i64 = r[7].parse().unwrap();
        let e = sums
            .entry((r[0].to_string(), r[1].to_string(), r[3].to_string()))
            .or_default();
        if &r[2] == "total" {
            e.1 += px;
        } else {
            e.0 += px;
        }
    }
    let subjects: std::collections::BTreeSet<&str> = sums.keys().map(|k| k.0.as_str()).collect();
    assert_eq!(subjects.len(), 28, "27 subjects and the average");
    assert!(sums.values().all(|(p, t)| p == t));
}
