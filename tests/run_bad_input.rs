//! `rhinomorph run` on bad input: a study whose subjects are all invalid
//! is an error naming each subject and its reason; a subject that fails
//! among good ones is marked in `subjects.csv`, left out of the average
//! and counted in the summary.

mod common;

use std::path::Path;

/// A tiny int16 label map (raw NRRD, LPS, 1 mm voxels) with `value` in a
/// 2×2×2 cube in the middle of a 6³ grid (`value` 0: empty).
fn write_labels(path: &Path, value: i16) {
    let n = 6;
    let mut data = vec![0i16; n * n * n];
    for k in 2..4 {
        for j in 2..4 {
            for i in 2..4 {
                data[i + n * (j + n * k)] = value;
            }
        }
    }
    let mut bytes = format!(
        "NRRD0004\ntype: short\ndimension: 3\nspace: left-posterior-superior\nsizes: {n} {n} {n}\n\
         space directions: (1,0,0) (0,1,0) (0,0,1)\nspace origin: (0,0,0)\nencoding: raw\nendian: little\n\n"
    )
    .into_bytes();
    for v in data {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(path, bytes).unwrap();
}

/// Three phantom label maps (S001–S003, seed 5) in `dir/data`.
fn phantom_data(dir: &Path) -> std::path::PathBuf {
    let data = dir.join("data");
    let st = common::bin()
        .args(["-q", "phantom", "--n", "3", "--seed", "5", "--out"])
        .arg(&data)
        .status()
        .unwrap();
    assert!(st.success());
    data
}

#[test]
fn all_invalid_subjects_is_an_error_naming_each_reason() {
    let dir = tempfile::tempdir().unwrap();
    write_labels(&dir.path().join("EMPTY_seg.nrrd"), 0);
    write_labels(&dir.path().join("OTHER_seg.nrrd"), 7);
    write_labels(&dir.path().join("CUBE_seg.nrrd"), 3);
    let study = dir.path().join("bad.toml");
    std::fs::write(
        &study,
        "name = \"bad\"\n[input]\nkind = \"labels\"\n\
         [[subjects]]\nfile = \"EMPTY_seg.nrrd\"\n\
         [[subjects]]\nfile = \"OTHER_seg.nrrd\"\n\
         [[subjects]]\nfile = \"CUBE_seg.nrrd\"\n",
    )
    .unwrap();
    let o = common::bin()
        .arg("run")
        .arg(&study)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    assert!(!o.status.success());
    assert!(err.contains("3 of 3 did not"), "{err}");
    for id in ["EMPTY", "OTHER", "CUBE"] {
        let line = err
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{id}: prepare: ")))
            .unwrap_or_else(|| panic!("no reason for {id}:\n{err}"));
        // A reason, not only the subject's name.
        assert!(line.len() > id.len() + 20, "{line}");
    }
    // The failures were cached with their reasons: the rerun says the same
    // and computes nothing.
    let o2 = common::bin()
        .arg("run")
        .arg(&study)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let err2 = String::from_utf8_lossy(&o2.stderr);
    assert!(!o2.status.success());
    assert!(
        err2.contains("prepare: 3 subjects: 3 cached, 0 computed, 3 failed"),
        "{err2}"
    );
}

#[test]
fn a_failing_subject_is_marked_excluded_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let data = phantom_data(dir.path());
    write_labels(&data.join("Z999_seg.nrrd"), 0);
    let out = dir.path().join("out");
    // One λ and a coarse surface keep this short.
    let mut toml = String::from(
        "name = \"mixed\"\nseed = 3\n[input]\nkind = \"labels\"\n\
         [register]\nlambda = 10.0\nlambdas = [10.0]\n[surface]\nfield_step = 2\n",
    );
    for id in ["S001", "S002", "S003", "Z999"] {
        toml += &format!("[[subjects]]\nfile = \"data/{id}_seg.nrrd\"\n");
    }
    let study = dir.path().join("mixed.toml");
    std::fs::write(&study, toml).unwrap();
    let o = common::bin()
        .arg("run")
        .arg(&study)
        .args(["--threads", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("prepare: 4 subjects: 0 cached, 4 computed, 1 failed"),
        "{err}"
    );
    assert!(err.contains("average: computed; 3 subjects"), "{err}");
    let mut r = csv::Reader::from_path(out.join("tables/subjects.csv")).unwrap();
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len(), 4);
    let z = rows.iter().find(|x| &x[0] == "Z999").unwrap();
    assert_eq!(&z[1], "failed");
    assert!(z[2].starts_with("prepare: "), "{z:?}");
    assert!(z[3].is_empty(), "no AMS–choana for a failed subject: {z:?}");
    assert_eq!(rows.iter().filter(|x| &x[1] == "ok").count(), 3);
    // Left out downstream: the average's registrations name only the 3.
    let reg = std::fs::read_to_string(out.join("tables/registration.csv")).unwrap();
    assert!(!reg.contains("Z999") && reg.contains("S001"));
    let rj: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(rj["threads"], 2);
    let z = rj["subjects"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["subject"] == "Z999")
        .unwrap();
    assert_eq!(z["status"], "failed");
}

/// The `[surface]` table of the phantom studies below (a coarse field).
const COARSE_SURFACE: &str = "[surface]\nfield_step = 2\n";

/// Writes `dir/NAME.toml` (the phantom subjects `ids` of `dir/data`,
/// λ = 10 only, then the TOML tables `extra`), runs it into `dir/NAME` and
/// returns the command's output and that folder.
fn run_phantom_study(
    dir: &Path,
    name: &str,
    extra: &str,
    ids: &[&str],
) -> (std::process::Output, std::path::PathBuf) {
    let mut toml = format!(
        "name = \"{name}\"\nseed = 3\n[input]\nkind = \"labels\"\n\
         [register]\nlambda = 10.0\nlambdas = [10.0]\n{extra}"
    );
    for id in ids {
        toml += &format!("[[subjects]]\nfile = \"data/{id}_seg.nrrd\"\n");
    }
    let study = dir.join(format!("{name}.toml"));
    std::fs::write(&study, toml).unwrap();
    let out = dir.join(name);
    let o = common::bin()
        .arg("run")
        .arg(&study)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    (o, out)
}

/// `[template] subject = ID` makes that subject the template (the summary
/// says "chosen"); an id not among the subjects is an error listing them.
#[test]
fn a_chosen_template_subject_is_used_and_an_unknown_one_named() {
    let dir = tempfile::tempdir().unwrap();
    phantom_data(dir.path());
    let mut outs = Vec::new();
    for (k, subject) in ["S003", "S009"].iter().enumerate() {
        let extra = format!("[template]\nsubject = \"{subject}\"\n{COARSE_SURFACE}");
        let (o, _) = run_phantom_study(
            dir.path(),
            &format!("out{k}"),
            &extra,
            &["S001", "S002", "S003"],
        );
        outs.push((
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        ));
    }
    let (ok, err) = &outs[0];
    assert!(ok, "{err}");
    assert!(err.contains("template = symmetric chosen S003"), "{err}");
    // The medoid's distance sums are still tabled, with the chosen template marked.
    let csv = std::fs::read_to_string(dir.path().join("out0/tables/template_choice.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("subject,distance_sum_mm,rank,template"),
        "{csv}"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3, "{csv}");
    let chosen: Vec<&str> = rows
        .iter()
        .filter(|r| r[3] == "true")
        .map(|r| r[0])
        .collect();
    assert_eq!(chosen, ["S003"], "{csv}");
    let mut by_rank: Vec<(i64, f64)> = rows
        .iter()
        .map(|r| (r[2].parse().unwrap(), r[1].parse().unwrap()))
        .collect();
    by_rank.sort_by_key(|r| r.0);
    assert_eq!(
        by_rank.iter().map(|r| r.0).collect::<Vec<_>>(),
        [1, 2, 3],
        "{csv}"
    );
    assert!(
        by_rank[0].1 > 0.0 && by_rank.windows(2).all(|w| w[0].1 <= w[1].1),
        "ranks follow the sums: {csv}"
    );
    let (ok, err) = &outs[1];
    assert!(!ok, "{err}");
    assert!(
        err.contains("[template] subject = \"S009\"") && err.contains("S001, S002, S003"),
        "{err}"
    );
}

/// A population stage that fails (here the export: an inlet plane the user
/// set behind the average) is reported and the run goes on, writing the
/// report, but the command exits with an error naming the stage.
#[test]
fn a_failed_population_stage_writes_the_report_and_exits_with_an_error() {
    let dir = tempfile::tempdir().unwrap();
    phantom_data(dir.path());
    let extra = format!("{COARSE_SURFACE}inlet_y_mm = 500.0\n");
    let (o, out) = run_phantom_study(dir.path(), "out", &extra, &["S001", "S002", "S003"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("1 stage(s) failed") && err.contains("export: FAILED"),
        "{err}"
    );
    assert!(err.contains("inlet"), "the reason is given: {err}");
    for f in [
        "index.html",
        "run.json",
        "tables/csa.csv",
        "stacks/average.nrrd",
    ] {
        assert!(
            out.join(f).is_file(),
            "{f} written despite the failed export"
        );
    }
    assert!(
        !out.join("meshes/average.stl").exists(),
        "no mesh from a failed export"
    );
}

/// With two subjects the medoid is a tie (each one's summed distance is
/// their one distance): the warning reaches `run.json` and the report.
/// (Two subjects are also too few for the shape stage, which fails alone.)
#[test]
fn a_tied_medoid_is_warned_of_and_too_few_subjects_skip_the_shape_stage() {
    let dir = tempfile::tempdir().unwrap();
    phantom_data(dir.path());
    let (o, out) = run_phantom_study(dir.path(), "out", COARSE_SURFACE, &["S001", "S002"]);
    // Two subjects are too few for the shape statistics: that stage is
    // skipped with its reason (a warning), and the run succeeds.
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    let warnings: Vec<&str> = run["warnings"]
        .as_array()
        .expect("run.json lists the warnings")
        .iter()
        .filter_map(|w| w.as_str())
        .collect();
    let warning = |what: &str, is: &dyn Fn(&str) -> bool| -> String {
        let found = warnings.iter().find(|w| is(w));
        found
            .unwrap_or_else(|| panic!("no {what} warning in {warnings:?}"))
            .to_string()
    };
    let tie = warning("near-tie", &|w| {
        w.contains("template: the medoid S001") && w.contains("leads S002")
    });
    assert!(tie.contains("by only 0.0 %"), "{tie}");
    let skip = warning("skipped-shape", &|w| w.starts_with("shape: skipped"));
    assert!(skip.contains("at least 3 specimens, got 2"), "{skip}");
    let shape = run["stages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["stage"] == "shape")
        .expect("run.json records the shape stage");
    assert_eq!(shape["failed"], 0, "{shape}");
    assert!(!out.join("tables/anova.csv").exists());
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("leads S002"), "the report shows the warning");
    assert!(html.contains("shape: skipped"), "the report shows the skip");
}
