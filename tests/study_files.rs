//! Study files: a full file parses to the documented values; unknown keys,
//! missing files, bad label lists and other mistakes are errors naming the
//! file, the line and the problem; the quick form from a glob.

use rhinomorph::align::ct::CtAms;
use rhinomorph::study::{Covariate, InputKind, LabelNumbers, QuickStudy, Study};
use std::path::{Path, PathBuf};

struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        for f in [
            "data/P001_seg.nrrd",
            "data/P002_seg.nrrd",
            "data/P001.mrk.json",
            "data/P003_ct.nii.gz",
            "m/S1_surf.stl",
        ] {
            let p = dir.path().join(f);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, b"x").unwrap();
        }
        Self { dir }
    }
    fn path(&self, rel: &str) -> PathBuf {
        self.dir.path().join(rel)
    }
    fn study(&self, name: &str, text: &str) -> (PathBuf, Result<Study, String>) {
        let p = self.path(name);
        std::fs::write(&p, text).unwrap();
        let r = Study::from_file(&p).map_err(|e| e.to_string());
        (p, r)
    }
}

const FULL: &str = r#"# a study
name = "septum"
seed = 42
groups = "groups.csv"

[input]
kind = "labels"
labels = [13, 14, 15]

[[subjects]]
file = "data/P001_seg.nrrd"
landmarks = "data/P001.mrk.json"
covariates = { group = "deviated", age = 34 }

[[subjects]]
id = "second"
files = ["data/P002_seg.nrrd"]

[prep]
opening_radius_mm = 8.0

[register]
lambdas = [0.5, 5.0]

[shape]
compat = "geomorph"
formula = "shape ~ group"
"#;

#[test]
fn a_full_study_file_parses() {
    let fx = Fixture::new();
    std::fs::write(
        fx.path("groups.csv"),
        "subject,sex,group\nP001,F,deviated\nsecond,M,straight\n",
    )
    .unwrap();
    let (_, s) = fx.study("s.toml", FULL);
    let s = s.unwrap();
    assert_eq!(s.name, "septum");
    assert_eq!(s.seed, 42);
    assert_eq!(
        s.input,
        InputKind::Labels {
            labels: LabelNumbers {
                right: 13,
                left: 14,
                nasopharynx: 15,
                sinuses: None,
            }
        }
    );
    assert_eq!(s.subjects.len(), 2);
    assert_eq!(s.subjects[0].id, "P001");
    assert_eq!(s.subjects[0].files, vec![fx.path("data/P001_seg.nrrd")]);
    assert_eq!(s.subjects[0].landmarks, Some(fx.path("data/P001.mrk.json")));
    assert_eq!(s.subjects[0].covariates["age"], Covariate::Number(34.0));
    assert_eq!(s.subjects[0].covariates["sex"], Covariate::Text("F".into()));
    assert_eq!(s.subjects[1].id, "second");
    assert_eq!(
        s.subjects[1].covariates["group"],
        Covariate::Text("straight".into())
    );
    assert_eq!(s.params.prep.opening_radius_mm, 8.0);
    assert_eq!(
        s.params.prep.erosion_mm, 2.0,
        "untouched keys keep the default"
    );
    assert_eq!(s.params.register.lambdas, vec![0.5, 5.0]);
    assert_eq!(s.params.align.ams_choana_mm, 60.0);
    assert_eq!(
        s.params.skeleton.method,
        rhinomorph::skeleton::Method::Skimage
    );
    assert_eq!(s.params.shape.formula.as_deref(), Some("shape ~ group"));
}

fn expect_err(text: &str, wants: &[&str]) {
    let fx = Fixture::new();
    let (p, r) = fx.study("bad.toml", text);
    let e = r.expect_err("should fail");
    assert!(e.contains(&p.display().to_string()), "names the file: {e}");
    for w in wants {
        assert!(e.contains(w), "want `{w}` in: {e}");
    }
}

const MINI: &str =
    "name = \"s\"\n[input]\nkind = \"labels\"\n[[subjects]]\nfile = \"data/P001_seg.nrrd\"\n";

#[test]
fn unknown_keys_name_the_key_and_its_line() {
    expect_err(
        &format!("{MINI}colour = \"red\"\n"),
        &["line 6", "unknown field `colour`"],
    );
    expect_err(
        &MINI.replace("kind = \"labels\"", "kind = \"labels\"\nlabes = [3,4,5]"),
        &["line 4", "`labes`"],
    );
    expect_err(
        &format!("{MINI}[prep]\nopening_radius = 10\n"),
        &["line 7", "`opening_radius`", "opening_radius_mm"],
    );
    expect_err(&format!("{MINI}[regster]\n"), &["line 6", "`regster`"]);
    expect_err(&format!("{MINI}[csa]\nfoo = 1\n"), &["line 7", "`foo`"]);
    expect_err(&MINI.replace("file = ", "flie = "), &["line 5", "`flie`"]);
}

#[test]
fn a_missing_subject_file_is_named() {
    expect_err(
        &MINI.replace("P001_seg", "P009_seg"),
        &[
            "line 5",
            "subject `P009`",
            "P009_seg.nrrd",
            "does not exist",
        ],
    );
    expect_err(
        &format!("{MINI}landmarks = \"nowhere.fcsv\"\n"),
        &["line 6", "landmark file", "nowhere.fcsv", "does not exist"],
    );
}

#[test]
fn five_labels_add_the_sinuses() {
    let fx = Fixture::new();
    let t = MINI.replace(
        "kind = \"labels\"",
        "kind = \"labels\"\nlabels = [3, 4, 5, 1, 2]",
    );
    let (_, r) = fx.study("five.toml", &t);
    let s = r.unwrap();
    assert_eq!(
        s.input,
        InputKind::Labels {
            labels: LabelNumbers {
                right: 3,
                left: 4,
                nasopharynx: 5,
                sinuses: Some([1, 2]),
            }
        }
    );
}

#[test]
fn label_lists_must_be_three_numbers() {
    for (labels, want) in [
        ("[3, 4]", "three numbers"),
        ("[3, 4, 5, 6]", "three numbers"),
        ("[3, 4, \"x\"]", "expected i64"),
        ("[3, 4, 5.5]", "`5.5`"),
        ("[3, 3, 5]", "differ"),
        ("[3, 4, 5, 1, 3]", "differ"),
        ("[3, 4, 5, 1, 2, 6]", "or five"),
        ("[0, 4, 5]", "background"),
        ("3", "sequence"),
    ] {
        let t = MINI.replace(
            "kind = \"labels\"",
            &format!("kind = \"labels\"\nlabels = {labels}"),
        );
        expect_err(&t, &["line 4", want]);
    }
}

#[test]
fn other_mistakes_are_named() {
    expect_err(&MINI.replace("\"labels\"", "\"xray\""), &["line 3", "xray"]);
    expect_err(
        &MINI.replace("kind = \"labels\"", "kind = \"ct\"\nlabels = [3,4,5]"),
        &["line 4", "only for `kind = \"labels\"`"],
    );
    expect_err(
        &format!("{MINI}[[subjects]]\nfile = \"data/P001_seg.nrrd\"\n"),
        &["line 7", "`P001` is used twice", "line 5"],
    );
    expect_err(
        &MINI.replace("data/P001_seg.nrrd", "m/S1_surf.stl"),
        &["line 5", "not a volume file"],
    );
    expect_err(
        &format!("{MINI}[average]\nmedian_fraction = 1.5\n"),
        &["line 6", "median_fraction", "(0, 1]"],
    );
    expect_err(
        &format!("{MINI}[register]\nlambdas = []\n"),
        &["line 6", "at least one"],
    );
    expect_err(
        &format!("{MINI}[shape]\ncompat = \"morphoj\"\n"),
        &["line 7", "morphoj"],
    );
    expect_err(
        "name = \"s\"\n[input]\nkind = \"labels\"\n",
        &["missing field `subjects`"],
    );
    expect_err(&format!("{MINI}seed = -1\n"), &["line 6"]);
}

#[test]
fn ct_threshold_is_given_once() {
    let fx = Fixture::new();
    let ct = "name = \"c\"\n[input]\nkind = \"ct\"\nhu_threshold = -300\n[[subjects]]\nfile = \"data/P003_ct.nii.gz\"\n";
    let (_, s) = fx.study("c.toml", ct);
    let s = s.unwrap();
    assert_eq!(
        s.input,
        InputKind::Ct {
            hu_threshold: -300.0,
            ams: CtAms::Bone,
            drop_sinuses: false,
            atlas: None,
        }
    );
    assert_eq!(s.params.prep.hu_threshold, -300.0);
    assert_eq!(s.subjects[0].id, "P003");
    let (_, r) = fx.study("c2.toml", &format!("{ct}[prep]\nhu_threshold = -500\n"));
    assert!(r.unwrap_err().contains("disagrees"));
    let (_, s) = fx.study("c3.toml", &ct.replace("hu_threshold = -300\n", ""));
    assert_eq!(
        s.unwrap().input,
        InputKind::Ct {
            hu_threshold: -400.0,
            ams: CtAms::Bone,
            drop_sinuses: false,
            atlas: None,
        }
    );
    let (_, s) = fx.study(
        "c4.toml",
        &ct.replace("hu_threshold = -300\n", "ams = \"floor\"\n"),
    );
    assert_eq!(
        s.unwrap().input,
        InputKind::Ct {
            hu_threshold: -400.0,
            ams: CtAms::Floor,
            drop_sinuses: false,
            atlas: None,
        }
    );
    let (_, r) = fx.study(
        "c5.toml",
        &ct.replace("hu_threshold = -300\n", "ams = \"nose\"\n"),
    );
    assert!(r.is_err());
    let lab = "name = \"l\"\n[input]\nkind = \"labels\"\nams = \"floor\"\n[[subjects]]\nfile = \"data/P003_seg.nrrd\"\n";
    let (_, r) = fx.study("c6.toml", lab);
    assert!(r.unwrap_err().contains("only for `kind = \"ct\"`"));
    let (_, s) = fx.study(
        "c7.toml",
        &ct.replace("hu_threshold = -300\n", "drop_sinuses = true\n"),
    );
    assert_eq!(
        s.unwrap().input,
        InputKind::Ct {
            hu_threshold: -400.0,
            ams: CtAms::Bone,
            drop_sinuses: true,
            atlas: None,
        }
    );
    let (_, r) = fx.study(
        "c8.toml",
        &lab.replace("ams = \"floor\"\n", "drop_sinuses = true\n"),
    );
    assert!(r.unwrap_err().contains("only for `kind = \"ct\"`"));
}

/// `[input] atlas` (align::atlas): resolved reference files and the
/// default of 3 references; each misuse an error naming the problem.
#[test]
fn ct_atlas_references_are_checked() {
    let fx = Fixture::new();
    let ct = "name = \"c\"\n[input]\nkind = \"ct\"\ndrop_sinuses = true\nATLAS[[subjects]]\nfile = \"data/P003_ct.nii.gz\"\n";
    let with = |a: &str| ct.replace("ATLAS", a);
    let refs = "atlas = [\"data/P001_seg.nrrd\", \"data/P002_seg.nrrd\", \"data/P001_seg.nrrd\"]\n";
    let (_, s) = fx.study("a1.toml", &with(refs));
    match s.unwrap().input {
        InputKind::Ct {
            atlas: Some(a),
            drop_sinuses: true,
            ..
        } => {
            assert_eq!(a.min_subjects, 3);
            assert_eq!(a.files.len(), 3);
            assert_eq!(a.files[1], fx.path("data/P002_seg.nrrd"));
        }
        other => panic!("{other:?}"),
    }
    let (_, s) = fx.study("a2.toml", &with(&format!("{refs}atlas_min_subjects = 1\n")));
    assert!(
        matches!(s.unwrap().input, InputKind::Ct { atlas: Some(a), .. } if a.min_subjects == 1)
    );
    for (name, text, want) in [
        (
            "a3.toml",
            with(&format!("{refs}atlas_min_subjects = 4\n")),
            "between 1 and the 3",
        ),
        (
            "a4.toml",
            with(&format!("{refs}atlas_min_subjects = 0\n")),
            "between 1 and the 3",
        ),
        ("a5.toml", with("atlas = []\n"), "`atlas` is empty"),
        (
            "a6.toml",
            with("atlas = [\"data/P009_seg.nrrd\"]\n"),
            "P009_seg.nrrd does not exist",
        ),
        ("a7.toml", with("atlas_min_subjects = 2\n"), "needs `atlas`"),
        (
            "a8.toml",
            with(refs).replace("drop_sinuses = true\n", ""),
            "set it",
        ),
        (
            "a9.toml",
            with(refs)
                .replace("\"ct\"", "\"labels\"")
                .replace("drop_sinuses = true\n", "")
                .replace("P003_ct.nii.gz", "P001_seg.nrrd"),
            "only for `kind = \"ct\"`",
        ),
    ] {
        let (p, r) = fx.study(name, &text);
        let e = r.expect_err(name);
        assert!(e.contains(want), "{name}: want `{want}` in: {e}");
        assert!(
            e.contains(&p.display().to_string()),
            "{name} names the file: {e}"
        );
    }
}

#[test]
fn quick_form_from_a_glob() {
    let fx = Fixture::new();
    let pattern = format!("{}/data/*_seg.nrrd", fx.dir.path().display());
    std::fs::write(
        fx.path("g.csv"),
        "subject,group,age\nP001,a,30\nP002,b,41.5\n",
    )
    .unwrap();
    let g = fx.path("g.csv");
    let q = QuickStudy {
        inputs: &pattern,
        kind: "labels",
        labels: Some("3,4,5"),
        groups: Some(&g),
        ..Default::default()
    };
    let s = Study::quick(&q).unwrap();
    let ids: Vec<_> = s.subjects.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids, ["P001", "P002"]);
    assert_eq!(s.subjects[1].covariates["age"], Covariate::Number(41.5));
    assert_eq!(
        s.input,
        InputKind::Labels {
            labels: LabelNumbers::default()
        }
    );

    let e = Study::quick(&QuickStudy {
        labels: Some("3,4"),
        ..q.clone()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("--labels") && e.contains("three numbers"), "{e}");
    let e = Study::quick(&QuickStudy {
        kind: "mri",
        ..q.clone()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("--kind") && e.contains("mri"), "{e}");
    let none = format!("{}/nothing/*.nrrd", fx.dir.path().display());
    let e = Study::quick(&QuickStudy {
        inputs: &none,
        ..q.clone()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("no file matches"), "{e}");
    std::fs::write(fx.path("g2.csv"), "subject,group\nP001,a\n").unwrap();
    let g2 = fx.path("g2.csv");
    let e = Study::quick(&QuickStudy {
        groups: Some(&g2),
        ..q.clone()
    })
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("g2.csv") && e.contains("no row for subject `P002`"),
        "{e}"
    );
    std::fs::write(fx.path("g3.csv"), "id,group\nP001,a\n").unwrap();
    let g3 = fx.path("g3.csv");
    let e = Study::quick(&QuickStudy {
        groups: Some(&g3),
        ..q
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("no `subject` column"), "{e}");
    let _ = Path::new("");
}

#[test]
fn a_covariate_named_like_a_subjects_csv_column_is_refused() {
    // In the study file.
    expect_err(
        &format!("{MINI}covariates = {{ ams_choana_mm = 55.0 }}\n"),
        &["subject `P001`", "covariate `ams_choana_mm`", "rename it"],
    );
    // In a groups CSV.
    let fx = Fixture::new();
    std::fs::write(fx.path("g.csv"), "subject,status\nP001,patient\n").unwrap();
    let (_, r) = fx.study("s.toml", &format!("groups = \"g.csv\"\n{MINI}"));
    let e = r.expect_err("should fail");
    assert!(e.contains("g.csv"), "names the CSV: {e}");
    assert!(
        e.contains("column `status`") && e.contains("rename it"),
        "{e}"
    );
}

#[test]
fn the_demo_study_file_explains_that_only_demo_reads_a_generator() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let p = root.join("analyses/demo.toml");
    let e = Study::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("demo.toml") && e.contains("line 13"), "{e}");
    assert!(
        e.contains("rhinomorph demo") && e.contains("rhinomorph phantom"),
        "{e}"
    );
}

#[test]
fn the_phantom_groups_table_can_be_a_studys_groups_file() {
    // `rhinomorph phantom` writes groups.csv with `subject`, `group` and
    // these columns; none may be one a run writes itself.
    for c in rhinomorph::phantom::cohort::COVARIATES {
        assert!(
            !rhinomorph::study::RESERVED_COLUMNS.contains(&c),
            "phantom column `{c}`"
        );
    }
}
