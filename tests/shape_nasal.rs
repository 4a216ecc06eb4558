//! The study-level shape statistics (`pipeline::shape::run` and `rhinomorph
//! shape --study-out`) on a synthetic study folder laid out as the averaging
//! stage writes it: a symmetric template of 12 coronal slices (right arc of
//! 8 control points, its mirror on the left, 2 midline points), 16 subjects
//! in two groups whose right cavity differs in width, a septum deviated to
//! the same side in every subject, and one subject missing the last slice.

mod common;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rhinomorph::pipeline::shape::{ShapeStudyParams, run};
use std::fmt::Write;
use std::path::Path;

const SLICES: usize = 12;

/// A template point: side, x, z, before, after (1-based neighbours).
type Point = (&'static str, f64, f64, Option<usize>, Option<usize>);

/// Template points of one slice.
fn slice_points() -> Vec<Point> {
    let mut v = Vec::new();
    for (side, sign, off) in [("right", -1.0, 0), ("left", 1.0, 8)] {
        for i in 0..8 {
            let t = std::f64::consts::PI * i as f64 / 7.0;
            let nb = (i > 0 && i < 7).then_some((off + i, off + i + 2));
            v.push((
                side,
                sign * (3.0 + 2.0 * t.sin()),
                -8.0 + 16.0 * i as f64 / 7.0,
                nb.map(|n| n.0),
                nb.map(|n| n.1),
            ));
        }
    }
    v.push(("common", 0.0, -10.0, None, None));
    v.push(("common", 0.0, 10.0, None, None));
    v
}

/// Writes the three tables; `group_effect` widens group B's right cavity,
/// `deviation` shifts every subject's midline-adjacent points to the left.
fn write_study(dir: &Path, group_effect: f64, deviation: f64, seed: u64) {
    let t = dir.join("tables");
    std::fs::create_dir_all(&t).unwrap();
    let pts = slice_points();
    let mut tmpl = String::from("y_mm,point,side,passage,x,z,before,after\n");
    for j in 0..SLICES {
        for (k, (side, x, z, b, a)) in pts.iter().enumerate() {
            let o = |v: &Option<usize>| v.map(|n| n.to_string()).unwrap_or_default();
            writeln!(
                tmpl,
                "{}.0,{},{side},common,{x},{z},{},{}",
                j * 5,
                k + 1,
                o(b),
                o(a)
            )
            .unwrap();
        }
    }
    std::fs::write(t.join("template_control_points.csv"), tmpl).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cp = String::from("subject,y_mm,point,x,z\n");
    let mut subj = String::from("subject,status,reason,ams_choana_mm,scale_factor,group\n");
    for s in 0..16 {
        let id = format!("S{:03}", s + 1);
        let group = if s < 8 { "A" } else { "B" };
        let d = 55.0 + 10.0 * rng.random::<f64>();
        writeln!(subj, "{id},ok,,{d},{},{group}", 60.0 / d).unwrap();
        let widen = 1.0 + 0.1 * (rng.random::<f64>() - 0.5);
        for j in 0..SLICES {
            if s == 3 && j == SLICES - 1 {
                continue; // S004 has no registration of the last slice
            }
            for (k, (side, x, z, _, _)) in pts.iter().enumerate() {
                let mut x = x * widen;
                if *side == "right" && group == "B" {
                    x -= group_effect;
                }
                // septal deviation: the medial points (|x| ≈ 3) move left
                if x.abs() < 3.6 && *side != "common" {
                    x += deviation;
                }
                let x = x + 0.08 * (rng.random::<f64>() - 0.5);
                let z = z + 0.08 * (rng.random::<f64>() - 0.5);
                writeln!(cp, "{id},{}.0,{},{x},{z}", j * 5, k + 1).unwrap();
            }
        }
    }
    std::fs::write(t.join("control_points.csv"), cp).unwrap();
    std::fs::write(t.join("subjects.csv"), subj).unwrap();
    // an "average" stack: per slice two cavities around the arcs
    let (nx, nz) = (41, 49);
    let classes = ndarray::Array3::from_shape_fn((nx, SLICES, nz), |(ix, _, iz)| {
        let (x, z) = (-10.0 + 0.5 * ix as f64, -12.0 + 0.5 * iz as f64);
        if x.abs() > 2.0 && x.abs() < 4.5 && z.abs() < 7.5 {
            if x < 0.0 { 1 } else { 2 }
        } else {
            0
        }
    });
    let stack = rhinomorph::slice::SliceStack {
        classes,
        origin_mm: [-10.0, 0.0, -12.0],
        pixel_mm: 0.5,
        spacing_mm: 5.0,
        clipped_voxels: 0,
    };
    std::fs::create_dir_all(dir.join("stacks")).unwrap();
    rhinomorph::pipeline::prepare::write_stack(&dir.join("stacks/average.nrrd"), &stack, 60.0)
        .unwrap();
}

fn column(path: &Path, name: &str) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let h: Vec<&str> = lines.next().unwrap().split(',').collect();
    let j = h.iter().position(|c| *c == name).unwrap();
    lines
        .map(|l| l.split(',').nth(j).unwrap().to_string())
        .collect()
}

#[test]
fn group_effect_and_directional_asymmetry_are_found() {
    let dir = tempfile::tempdir().unwrap();
    write_study(dir.path(), 0.4, 0.3, 1);
    let params = ShapeStudyParams {
        analysis: rhinomorph::shape::analysis::AnalysisParams {
            permutations: 199,
            ..Default::default()
        },
        ..Default::default()
    };
    let o = run(dir.path(), None, &params).unwrap();
    // the last slice is dropped (S004 lacks it), every subject kept
    assert_eq!(o.dataset.set.n(), 16);
    assert_eq!(o.dataset.set.p(), 2 + (SLICES - 1) * 18);
    assert_eq!(o.dataset.dropped_slices.len(), 1);
    assert_eq!(o.formula.as_deref(), Some("shape ~ group"));
    let a = o.analysis.anova.as_ref().unwrap();
    assert_eq!(a[0].term, "group");
    assert!(a[0].p.unwrap() < 0.01, "{a:?}");
    let pw = o.analysis.pairwise.as_ref().unwrap();
    assert_eq!((pw[0].group_a.as_str(), pw[0].group_b.as_str()), ("A", "B"));
    assert!(pw[0].p.unwrap() < 0.01);
    let sym = o.symmetry.as_ref().unwrap();
    assert_eq!(sym.anova[1].term, "side");
    assert!(sym.anova[1].p.unwrap() < 0.01, "{:?}", sym.anova);
    // the written tables
    let t = dir.path().join("tables");
    assert_eq!(column(&t.join("pairwise.csv"), "group_a"), vec!["A"]);
    let q = column(&t.join("model_quality.csv"), "modes");
    assert_eq!(q[0], "1");
    let ex = column(&t.join("shape_exclusions.csv"), "what");
    assert_eq!(ex, vec!["slice"]);
    let kinds = column(&t.join("shape_points.csv"), "kind");
    assert_eq!(&kinds[..3], &["AMS", "choana", "control"]);
    for f in [
        "anova",
        "allometry",
        "asymmetry",
        "disparity",
        "asymmetry_scores",
    ] {
        assert!(t.join(format!("{f}.csv")).exists(), "{f}");
    }
    assert!(dir.path().join("figures/model_quality.png").exists());
    // ±2 SD stacks: PC1 (the group's widening of the right cavity) moves
    // right-cavity pixels, the mean shape (0 SD) almost none
    assert_eq!(o.pc_stacks.len(), 6);
    let read = |p: &Path| {
        rhinomorph::pipeline::prepare::read_stack(p)
            .unwrap()
            .classes
    };
    let avg = read(&dir.path().join("stacks/average.nrrd"));
    let differ = |a: &ndarray::Array3<u8>, b: &ndarray::Array3<u8>| {
        a.iter().zip(b.iter()).filter(|(x, y)| x != y).count()
    };
    let minus = read(&dir.path().join("stacks/shape_pc1_minus2sd.nrrd"));
    let plus = read(&dir.path().join("stacks/shape_pc1_plus2sd.nrrd"));
    assert_eq!(minus.shape(), avg.shape());
    let moved = differ(&minus, &plus);
    let zero = rhinomorph::pipeline::shape::pc_extreme_stack(
        &rhinomorph::pipeline::prepare::read_stack(&dir.path().join("stacks/average.nrrd"))
            .unwrap(),
        &o.dataset,
        &o.analysis,
        0,
        0.0,
    )
    .unwrap();
    let still = differ(&zero.classes, &avg);
    let cavity = avg.iter().filter(|&&c| c > 0).count();
    eprintln!(
        "PC1 ±2 SD stacks differ in {moved} pixels, the 0 SD stack in {still}, of {cavity} cavity pixels"
    );
    assert!(moved > cavity / 50, "{moved} of {cavity}");
    assert!(still * 10 < moved, "{still} vs {moved}");
}

#[test]
fn without_effects_nothing_is_significant_and_the_cli_runs() {
    let dir = tempfile::tempdir().unwrap();
    write_study(dir.path(), 0.0, 0.0, 2);
    let out = common::bin()
        .args(["--quiet", "shape", "--study-out"])
        .arg(dir.path())
        .args(["--permutations", "199", "--missing", "drop-subject"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let t = dir.path().join("tables");
    let p = column(&t.join("anova.csv"), "p");
    assert!(p[0].parse::<f64>().unwrap() > 0.05, "{p:?}");
    // drop-subject: S004 is excluded, every slice kept
    let ex = column(&t.join("shape_exclusions.csv"), "id");
    assert_eq!(ex, vec!["S004"]);
    assert_eq!(column(&t.join("centroid_size.csv"), "subject").len(), 15);
    let side = column(&t.join("asymmetry.csv"), "p");
    assert!(side[1].parse::<f64>().unwrap() > 0.01, "{side:?}");
    assert!(dir.path().join("shape_run.json").exists());
    // a covariate from the GPA in the formula
    let out = common::bin()
        .args(["--quiet", "shape", "--study-out"])
        .arg(dir.path())
        .args([
            "--permutations",
            "99",
            "--formula",
            "shape ~ log(csize) + group",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        column(&t.join("anova.csv"), "term"),
        vec!["log(csize)", "group", "Residuals", "Total"]
    );
}
