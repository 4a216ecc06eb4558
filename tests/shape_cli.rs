//! `rhinomorph shape` end to end: every geomorph example dataset runs (2-D and
//! 3-D, with curves and surfaces), outputs follow the contract, 1 and 2
//! threads give identical tables, and bad input gives clear errors.

mod common;

use rhinomorph::shape::analysis::{AnalysisParams, analyse};
use rhinomorph::shape::data::{self, Sliders};
use std::path::{Path, PathBuf};

fn geo(name: &str) -> Option<PathBuf> {
    common::shared(&format!("reference-data/geomorph/{name}"))
}

fn run_shape(args: &[&str], out: &Path) -> std::process::Output {
    common::bin()
        .arg("shape")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn ok(o: &std::process::Output) {
    assert!(
        o.status.success(),
        "stdout: {}\nstderr: {}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn fail(o: &std::process::Output) -> String {
    assert!(!o.status.success(), "expected failure");
    let e = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!e.contains("panicked"), "{e}");
    e
}

#[test]
fn plethodon_with_groups_and_formula_writes_the_contract() {
    let (Some(l), Some(g)) = (
        geo("plethodon_landmarks.csv"),
        geo("plethodon_specimens.csv"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let o = run_shape(
        &[
            "--landmarks",
            l.to_str().unwrap(),
            "--groups",
            g.to_str().unwrap(),
            "--formula",
            "shape ~ species * site",
            "--compat",
            "geomorph",
        ],
        dir.path(),
    );
    ok(&o);
    let t = dir.path().join("tables");
    let head = |n: &str| {
        let s = std::fs::read_to_string(t.join(n)).unwrap();
        s.lines().next().unwrap().to_string()
    };
    assert_eq!(head("centroid_size.csv"), "subject,centroid_size");
    assert_eq!(head("procrustes_coords.csv"), "subject,point,x,y,z");
    assert_eq!(head("pca_eigenvalues.csv"), "pc,eigenvalue,proportion");
    assert_eq!(head("pc_scores.csv"), "subject,pc,score");
    assert_eq!(head("anova.csv"), "term,df,ss,ms,rsq,f,z,p");
    let anova = std::fs::read_to_string(t.join("anova.csv")).unwrap();
    let terms: Vec<&str> = anova
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(
        terms,
        vec!["species", "site", "species:site", "Residuals", "Total"]
    );
    // group comparisons over the 4 species:site groups, and allometry
    assert_eq!(head("pairwise.csv"), "group_a,group_b,distance,z,p");
    let pw = std::fs::read_to_string(t.join("pairwise.csv")).unwrap();
    assert_eq!(pw.lines().count(), 1 + 6);
    assert!(
        pw.lines()
            .nth(1)
            .unwrap()
            .starts_with("Jord:Allo,Jord:Symp,"),
        "{pw}"
    );
    assert_eq!(head("disparity.csv"), "group,n,procrustes_variance");
    assert_eq!(
        head("disparity_pairwise.csv"),
        "group_a,group_b,difference,p"
    );
    let al = std::fs::read_to_string(t.join("allometry.csv")).unwrap();
    let terms: Vec<&str> = al
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(terms, vec!["log(csize)", "Residuals", "Total"]);
    let coords = std::fs::read_to_string(t.join("procrustes_coords.csv")).unwrap();
    assert_eq!(coords.lines().count(), 1 + 40 * 12);
    assert!(
        coords.lines().nth(1).unwrap().ends_with(','),
        "z is empty in 2-D"
    );
    for f in ["pca_scatter", "scree", "mean_shape_pc1", "tps_grid"] {
        for ext in ["svg", "png"] {
            let p = dir.path().join("figures").join(format!("{f}.{ext}"));
            assert!(
                std::fs::metadata(&p).unwrap().len() > 1000,
                "{}",
                p.display()
            );
        }
    }
    let tps = std::fs::read_to_string(dir.path().join("aligned.tps")).unwrap();
    assert_eq!(tps.matches("LM=12").count(), 40);
    assert_eq!(tps.matches("ID=").count(), 40);
    assert!(dir.path().join("run.json").exists());
}

#[test]
fn every_geomorph_dataset_runs_2d_and_3d() {
    let cases: [(&str, Option<&str>, Option<&str>, bool); 12] = [
        ("plethodon_landmarks.csv", None, None, false),
        (
            "hummingbirds_landmarks.csv",
            Some("hummingbirds_curves.csv"),
            None,
            false,
        ),
        (
            "scallops_landmarks.csv",
            Some("scallops_curves.csv"),
            None,
            false,
        ),
        (
            "scallops_landmarks.csv",
            Some("scallops_curves.csv"),
            Some("scallops_surfaces.csv"),
            false,
        ),
        ("pupfish_landmarks.csv", None, None, true),
        ("plethspecies_landmarks.csv", None, None, false),
        ("plethShapeFood_landmarks.csv", None, None, false),
        ("mosquito_landmarks.csv", None, None, false),
        ("lizards_landmarks.csv", None, None, false),
        ("ratland_landmarks.csv", None, None, false),
        (
            "larvalMorph_head_landmarks.csv",
            Some("larvalMorph_head_curves.csv"),
            None,
            false,
        ),
        (
            "larvalMorph_tail_landmarks.csv",
            Some("larvalMorph_tail_curves.csv"),
            None,
            false,
        ),
    ];
    for (lm, curves, surf, aligned) in cases {
        let Some(l) = geo(lm) else { return };
        let set = data::read_landmarks(&l).unwrap();
        let mut s = Sliders::default();
        if let Some(c) = curves {
            s.curves = data::read_curves(&geo(c).unwrap()).unwrap();
        }
        if let Some(c) = surf {
            s.surfaces = data::read_surfaces(&geo(c).unwrap()).unwrap();
        }
        for compat in [false, true] {
            let mut params = AnalysisParams {
                aligned,
                ..AnalysisParams::default()
            };
            if compat {
                params.gpa = rhinomorph::shape::GpaParams::geomorph();
            }
            let t = std::time::Instant::now();
            let a = analyse(&set, &s, None, None, &params)
                .unwrap_or_else(|e| panic!("{lm} curves {curves:?} surfaces {surf:?}: {e}"));
            eprintln!(
                "{lm} ({} × {} × {}) curves {:?} surfaces {:?} compat {compat}: {} GPA passes, {} sliding, converged {}, {} PCs, PC1 {:.1} % ({:.2} s)",
                set.p(),
                set.k(),
                set.n(),
                curves,
                surf,
                a.gpa.iterations,
                a.gpa.sliding_passes,
                a.gpa.converged,
                a.pca.components(),
                100.0 * a.pca.proportions[0],
                t.elapsed().as_secs_f64()
            );
            assert!(a.pca.components() >= 1);
            let total: f64 = a.pca.proportions.iter().sum();
            assert!((total - 1.0).abs() < 1e-9, "{lm}: {total}");
            assert!(a.gpa.coords.iter().flatten().all(|v| v.is_finite()));
            if aligned {
                break;
            }
        }
    }
}

#[test]
fn scallops_3d_cli_with_curves_and_surfaces() {
    let (Some(l), Some(c), Some(s)) = (
        geo("scallops_landmarks.csv"),
        geo("scallops_curves.csv"),
        geo("scallops_surfaces.csv"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let o = run_shape(
        &[
            "--landmarks",
            l.to_str().unwrap(),
            "--curves",
            c.to_str().unwrap(),
            "--surfaces",
            s.to_str().unwrap(),
        ],
        dir.path(),
    );
    ok(&o);
    let coords = std::fs::read_to_string(dir.path().join("tables/procrustes_coords.csv")).unwrap();
    let row = coords.lines().nth(1).unwrap();
    assert_eq!(row.split(',').filter(|f| !f.is_empty()).count(), 5, "{row}");
    let tps = std::fs::read_to_string(dir.path().join("aligned.tps")).unwrap();
    assert_eq!(tps.matches("LM3=46").count(), 5);
}

#[test]
fn one_and_two_threads_give_identical_tables() {
    let Some(l) = geo("hummingbirds_landmarks.csv") else {
        return;
    };
    let set = data::read_landmarks(&l).unwrap();
    let s = Sliders {
        curves: data::read_curves(&geo("hummingbirds_curves.csv").unwrap()).unwrap(),
        surfaces: vec![],
        planes: vec![],
    };
    let tables = |threads: usize| -> Vec<(String, Vec<u8>)> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let a = pool
            .install(|| analyse(&set, &s, None, None, &AnalysisParams::default()))
            .unwrap();
        let dir = tempfile::tempdir().unwrap();
        a.tables()
            .iter()
            .map(|t| {
                let [csv, _] = t.write(dir.path()).unwrap();
                (t.name.clone(), std::fs::read(csv).unwrap())
            })
            .collect()
    };
    let (a, b) = (tables(1), tables(2));
    assert_eq!(a.len(), 5); // with allometry
    for ((na, ta), (nb, tb)) in a.iter().zip(&b) {
        assert_eq!(na, nb);
        assert!(ta == tb, "table {na} differs between 1 and 2 threads");
    }
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// Four specimens of a 5-point 2-D configuration (synthetic).
fn synthetic_landmarks() -> String {
    let mut s = String::from("specimen,specimen_name,landmark,x,y\n");
    let base = [(0.0, 0.0), (2.0, 0.1), (2.1, 1.0), (1.0, 1.6), (-0.1, 1.0)];
    for i in 1..=4 {
        for (j, (x, y)) in base.iter().enumerate() {
            let w = 0.05 * ((i * 7 + j * 3) % 5) as f64;
            s.push_str(&format!("{i},s{i},{},{},{}\n", j + 1, x + w, y - w / 2.0));
        }
    }
    s
}

#[test]
fn bad_input_gives_clear_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("out");
    let good = write(d, "good.csv", &synthetic_landmarks());

    // different numbers of points
    let mut short = synthetic_landmarks();
    let last = short.trim_end().rfind('\n').unwrap();
    short.truncate(last + 1);
    let f = write(d, "short.csv", &short);
    let e = fail(&run_shape(&["--landmarks", &f], &out));
    assert!(
        e.contains("short.csv") && e.contains("specimen `4` has 4 landmarks"),
        "{e}"
    );

    // NaN coordinate
    let nan = synthetic_landmarks().replacen("2,s2,3,", "2,s2,3,NaN,", 1);
    let nan = nan.replacen("NaN,2.1", "NaN", 1);
    let f = write(d, "nan.csv", &nan);
    let e = fail(&run_shape(&["--landmarks", &f], &out));
    assert!(
        e.contains("nan.csv") && e.contains("not a finite number"),
        "{e}"
    );

    // sliders naming a missing landmark
    let c = write(d, "curves.csv", "before,slide,after\n1,2,3\n4,5,9\n");
    let e = fail(&run_shape(&["--landmarks", &good, "--curves", &c], &out));
    assert!(
        e.contains("curves.csv") && e.contains("row 2") && e.contains("landmark 9"),
        "{e}"
    );

    // formula term that is not a column
    let g = write(d, "groups.csv", "specimen,sex\n1,F\n2,F\n3,M\n4,M\n");
    let e = fail(&run_shape(
        &[
            "--landmarks",
            &good,
            "--groups",
            &g,
            "--formula",
            "shape ~ sex * habitat",
        ],
        &out,
    ));
    assert!(e.contains("`habitat`") && e.contains("columns: sex"), "{e}");

    // a group with one specimen
    let g1 = write(d, "groups1.csv", "specimen,sex\n1,F\n2,F\n3,F\n4,M\n");
    let e = fail(&run_shape(
        &[
            "--landmarks",
            &good,
            "--groups",
            &g1,
            "--formula",
            "shape ~ sex",
        ],
        &out,
    ));
    assert!(
        e.contains("group `M`") && e.contains("only one specimen (s4)"),
        "{e}"
    );

    // formula without groups, unparsable formula
    let e = fail(&run_shape(
        &["--landmarks", &good, "--formula", "shape ~ sex"],
        &out,
    ));
    assert!(e.contains("--groups"), "{e}");
    let e = fail(&run_shape(
        &[
            "--landmarks",
            &good,
            "--groups",
            &g,
            "--formula",
            "shape sex",
        ],
        &out,
    ));
    assert!(e.contains("formula"), "{e}");

    // and the good file works
    ok(&run_shape(&["--landmarks", &good, "--groups", &g], &out));
}
