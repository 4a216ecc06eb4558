//! `rhinomorph run analyses/nasalseg-dev.toml`, the whole study of the 27
//! real NasalSeg label cases (λ = 0.1, 1, 10, 100, rigid and none; about
//! 2 min 20 s cold on 2 cores): key numbers of the report, then a rerun
//! that computes nothing and gives byte-identical tables, then corrupted
//! cache entries that are detected and recomputed. One cold run serves the
//! three checks (it is the expensive part).

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn run(study: &Path, out: &Path) -> String {
    let o = common::bin()
        .arg("run")
        .arg(study)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "run failed:\n{err}");
    err
}

/// Every file under `dir/tables` with its bytes.
fn tables(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut m = BTreeMap::new();
    for e in std::fs::read_dir(dir.join("tables")).unwrap() {
        let p = e.unwrap().path();
        m.insert(p.clone(), std::fs::read(&p).unwrap());
    }
    m
}

fn csv_rows(p: &Path) -> Vec<BTreeMap<String, String>> {
    let mut r = csv::Reader::from_path(p).unwrap();
    let h = r.headers().unwrap().clone();
    r.records()
        .map(|x| {
            let x = x.unwrap();
            h.iter()
                .zip(x.iter())
                .map(|(a, b)| (a.to_string(), b.to_string()))
                .collect()
        })
        .collect()
}

#[test]
fn run_on_the_27_real_cases_then_rerun_cached_then_corrupt_cache() {
    if common::shared("data/nasalseg/labels/P001_seg.nrrd").is_none() {
        return;
    }
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("analyses/nasalseg-dev.toml");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let t = std::time::Instant::now();
    let cold = run(&study, &out);
    println!("cold run {:.1} s:\n{cold}", t.elapsed().as_secs_f64());
    assert!(
        cold.contains("prepare: 27 subjects: 0 cached, 27 computed"),
        "{cold}"
    );

    // (a) Key numbers. Every subject ok, or failed with a reason.
    let subjects = csv_rows(&out.join("tables/subjects.csv"));
    assert_eq!(subjects.len(), 27);
    for s in &subjects {
        assert!(
            s["status"] == "ok" || (s["status"] == "failed" && !s["reason"].is_empty()),
            "{s:?}"
        );
        if s["status"] == "ok" {
            let d: f64 = s["ams_choana_mm"].parse().unwrap();
            assert!((35.0..90.0).contains(&d), "{s:?}");
        }
    }
    let ok = subjects.iter().filter(|s| s["status"] == "ok").count();
    // All 27 are ok on this code; a new failure is a regression to look at.
    assert!(ok >= 26, "{ok} of 27 ok: {subjects:?}");
    // The average's total CSA inside the population p10–p90 band at ≥ 90 %
    // of the positions of each side.
    let band = csv_rows(&out.join("tables/csa_band.csv"));
    for side in ["right", "left"] {
        let r = band
            .iter()
            .find(|r| r["side"] == side && r["passage"] == "total")
            .unwrap_or_else(|| panic!("no {side} total row in {band:?}"));
        let (n, inside): (f64, f64) = (
            r["positions"].parse().unwrap(),
            r["inside_p10_p90"].parse().unwrap(),
        );
        println!("{side}: average's total CSA inside p10–p90 at {inside}/{n} positions");
        assert!(n >= 40.0 && inside >= 0.9 * n, "{r:?}");
    }
    // Deformation above rigid overlap in the cavity.
    let mut by: BTreeMap<i64, (Option<f64>, Option<f64>)> = BTreeMap::new();
    for r in csv_rows(&out.join("tables/overlap.csv")) {
        let y: f64 = r["y_mm"].parse().unwrap();
        let d: Option<f64> = r["dice"].parse().ok();
        let e = by.entry(y.round() as i64).or_default();
        match r["lambda"].as_str() {
            "10" => e.0 = d,
            "rigid" => e.1 = d,
            _ => {}
        }
    }
    let lambdas: std::collections::BTreeSet<String> = csv_rows(&out.join("tables/overlap.csv"))
        .into_iter()
        .map(|r| r["lambda"].clone())
        .collect();
    for l in ["0.1", "1", "10", "100", "rigid", "none"] {
        assert!(
            lambdas.contains(l),
            "no overlap rows for λ = {l}: {lambdas:?}"
        );
    }
    let cavity: Vec<(f64, f64)> = by
        .iter()
        .filter(|(y, _)| (0..60).contains(*y))
        .filter_map(|(_, (a, b))| a.zip(*b))
        .collect();
    let wins = cavity.iter().filter(|(a, b)| a > b).count();
    let mean = |f: fn(&(f64, f64)) -> f64| cavity.iter().map(f).sum::<f64>() / cavity.len() as f64;
    println!(
        "λ = 10 Dice above rigid at {wins}/{} cavity positions; mean {:.3} vs {:.3}",
        cavity.len(),
        mean(|p| p.0),
        mean(|p| p.1)
    );
    assert!(cavity.len() >= 40 && wins as f64 >= 0.8 * cavity.len() as f64);
    assert!(mean(|p| p.0) > mean(|p| p.1) + 0.02);
    // The output contract.
    for f in [
        "run.json",
        "stacks/average.nrrd",
        "stacks/frequency.nrrd",
        "tables/csa.csv",
        "tables/csa_population.csv",
        "tables/feature_matching.csv",
        "tables/pc_scores.csv",
        "figures/overlap.svg",
        "figures/overlap.png",
        "meshes/average.glb",
        "meshes/average.stl",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let rj: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(rj["inputs"].as_array().unwrap().len(), 27);
    assert_eq!(rj["inputs"][0]["sha256"].as_str().unwrap().len(), 64);
    assert_eq!(rj["seed"], 2016);
    let stages: Vec<&str> = rj["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(stages, ["prepare", "average", "csa", "export", "shape"]);
    assert_eq!(rj["params"]["stages"]["register"]["lambda"], 10.0);

    // `compare` of the real average with itself: every region agrees at 1
    // and moving it along y only lowers the Dice.
    let o = common::bin()
        .args(["compare", "--json"])
        .arg(&out)
        .arg(out.join("stacks/average.nrrd"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for r in c["regions"].as_array().unwrap() {
        assert_eq!(r["dice"].as_f64(), Some(1.0), "{r}");
    }
    assert_eq!(c["best_offset_mm"].as_f64(), Some(0.0));

    // (b) Rerun: nothing computed, every table byte-identical.
    let before = tables(&out);
    let warm = run(&study, &out);
    println!("warm run:\n{warm}");
    assert!(
        warm.contains("prepare: 27 subjects: 27 cached, 0 computed"),
        "{warm}"
    );
    for s in ["average", "csa", "export", "shape"] {
        assert!(warm.contains(&format!("{s}: cached;")), "{s}: {warm}");
    }
    let rj: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    let computed: u64 = rj["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["computed"].as_u64().unwrap())
        .sum();
    assert_eq!(computed, 0);
    assert_eq!(before, tables(&out), "tables differ after a cached rerun");
    assert!(before.len() >= 20, "{} tables", before.len());

    // (c) Corrupt entries: a subject's stack (one byte changed) and the
    // average's overlap table (truncated, as a killed copy would leave it).
    let entry_of = |stage: &str| -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(out.join("cache").join(stage))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with('.'))
            .collect();
        v.sort();
        v
    };
    let stack = entry_of("prepare")[0].join("stack.nrrd");
    let mut b = std::fs::read(&stack).unwrap();
    let k = b.len() - 10;
    b[k] ^= 0xff;
    std::fs::write(&stack, b).unwrap();
    let overlap = entry_of("average")[0].join("tables/overlap.csv");
    let b = std::fs::read(&overlap).unwrap();
    std::fs::write(&overlap, &b[..b.len() / 2]).unwrap();
    let again = run(&study, &out);
    println!("after corruption:\n{again}");
    assert!(
        again.contains("prepare: 27 subjects: 26 cached, 1 computed, 0 failed, 1 corrupt"),
        "{again}"
    );
    assert!(
        again.contains("average: computed (its cache entry was corrupt)"),
        "{again}"
    );
    assert!(again.contains("corrupt"), "{again}");
    // The recomputed subject and average give the same bytes again: the
    // downstream stages are cache hits and every table is as before.
    assert!(again.contains("csa: cached;"), "{again}");
    assert_eq!(
        before,
        tables(&out),
        "tables differ after recomputing corrupt entries"
    );
}
