//! `rhinomorph landmarks --out` and `--landmarks FILE`: a Slicer markups /
//! CSV round trip through the command line on a phantom label map, and the
//! refusals of bad user landmarks with the values shown.

mod common;

use rhinomorph::io::{self, landmarks as lmio};
use rhinomorph::phantom::{PhantomParams, cohort};
use rhinomorph::volume::{AnyVolume, Volume};
use std::path::Path;

fn run(args: &[&str]) -> std::process::Output {
    common::bin().args(args).output().expect("binary runs")
}

fn json_of(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn arr(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [0, 1, 2].map(|i| a[i].as_f64().unwrap())
}

fn write_phantom(dir: &Path) -> std::path::PathBuf {
    let specs = cohort::plan(Some(1), &[], &PhantomParams::default()).unwrap();
    let s = cohort::generate_one(&specs[0], 3);
    let p = dir.join("S01_seg.nrrd");
    let v = Volume {
        data: s.rasters.seg.data.mapv(i16::from),
        geometry: s.rasters.seg.geometry,
    };
    io::write_volume(&p, &AnyVolume::I16(v)).unwrap();
    p
}

fn csv_with(path: &Path, rows: &[(&str, [f64; 3])]) {
    let mut s = String::from("subject,name,x,y,z\n");
    for (n, p) in rows {
        s.push_str(&format!("S01,{n},{},{},{}\n", p[0], p[1], p[2]));
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn landmarks_round_trip_through_slicer_and_csv_files() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_phantom(dir.path());
    let inp = input.to_str().unwrap();
    let mrk = dir.path().join("S01.mrk.json");
    let csv = dir.path().join("S01.csv");
    let auto = json_of(&run(&[
        "landmarks",
        inp,
        "--json",
        "--out",
        mrk.to_str().unwrap(),
    ]));
    run(&["landmarks", inp, "--out", csv.to_str().unwrap()]);
    let ams = arr(&auto["ams"]);
    let choana = arr(&auto["choana"]);
    let normal = arr(&auto["midsagittal"]["normal"]);
    // Files hold the same points (LPS mm), names as documented.
    let set = lmio::read_markups_json(&mrk).unwrap();
    // (serde_json parses floats to within an ulp.)
    let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-9);
    assert!(close(set.get("AMS").unwrap().to_array(), ams));
    assert!(close(set.get("choana").unwrap().to_array(), choana));
    let tip = set.get("midsagittal_left").unwrap().mm - set.get("midsagittal").unwrap().mm;
    assert!((tip.norm() - 10.0).abs() < 1e-9);
    assert!((tip / 10.0 - nalgebra::Vector3::from(normal)).norm() < 1e-9);
    let sets = lmio::read_csv(&csv).unwrap();
    assert_eq!(sets[0].subject.as_deref(), Some("S01"));
    assert!(close(sets[0].get("AMS").unwrap().to_array(), ams));
    // Reading them back gives the same landmarks.
    for f in [&mrk, &csv] {
        let back = json_of(&run(&[
            "landmarks",
            inp,
            "--json",
            "--landmarks",
            f.to_str().unwrap(),
        ]));
        for k in ["ams", "choana"] {
            let (a, b) = (arr(&back[k]), arr(&auto[k]));
            assert!(
                (0..3).all(|i| (a[i] - b[i]).abs() < 1e-9),
                "{k}: {a:?} {b:?}"
            );
        }
        let n = arr(&back["midsagittal"]["normal"]);
        assert!((0..3).all(|i| (n[i] - normal[i]).abs() < 1e-9));
    }
    // A corrected file (AMS moved 3 mm to anterior, no plane points: the
    // plane is computed) changes the slice stack's scale.
    let moved = [ams[0], ams[1] - 3.0, ams[2]];
    let user = dir.path().join("user.csv");
    csv_with(&user, &[("AMS", moved), ("choana", choana)]);
    let stack = dir.path().join("stack.nrrd");
    let out = run(&[
        "slice",
        inp,
        "--landmarks",
        user.to_str().unwrap(),
        "--out",
        stack.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read(&stack).unwrap();
    let header = String::from_utf8_lossy(&text[..text.len().min(4000)]).to_string();
    let d_user = (0..3)
        .map(|i| (choana[i] - moved[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    let line = header
        .lines()
        .find(|l| l.starts_with("rhinomorph_ams_choana_mm:="))
        .unwrap();
    let d: f64 = line.split(":=").nth(1).unwrap().parse().unwrap();
    assert!((d - d_user).abs() < 1e-6, "{d} vs {d_user}");
}

#[test]
fn bad_user_landmarks_are_refused_with_the_values() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_phantom(dir.path());
    let inp = input.to_str().unwrap();
    let auto = json_of(&run(&["landmarks", inp, "--json"]));
    let ams = arr(&auto["ams"]);
    let choana = arr(&auto["choana"]);
    type Case<'a> = (&'a str, [f64; 3], [f64; 3], &'a [&'a str]);
    let cases: [Case; 3] = [
        (
            "outside",
            [ams[0], ams[1] - 500.0, ams[2]],
            choana,
            &["outside the volume", "AMS"],
        ),
        (
            "posterior",
            [ams[0], choana[1] + 25.0, ams[2]],
            choana,
            &["posterior of the choana"],
        ),
        (
            "close",
            [choana[0], choana[1] - 10.0, choana[2]],
            choana,
            &["< 20 mm", "10.0 mm apart"],
        ),
    ];
    for (what, a, c, needles) in cases {
        let f = dir.path().join(format!("{what}.csv"));
        csv_with(&f, &[("AMS", a), ("choana", c)]);
        for cmd in ["landmarks", "slice"] {
            let stack = dir.path().join("s.nrrd");
            let mut args = vec![cmd, inp, "--landmarks", f.to_str().unwrap()];
            if cmd == "slice" {
                args.extend(["--out", stack.to_str().unwrap()]);
            }
            let out = run(&args);
            assert!(!out.status.success(), "{what} {cmd} accepted");
            let err = String::from_utf8_lossy(&out.stderr);
            for n in needles {
                assert!(err.contains(n), "{what} {cmd}: `{n}` not in {err}");
            }
            // The values are shown.
            let shown = format!("{}", a[1].trunc() as i64);
            assert!(err.contains(&shown), "{shown} not in {err}");
        }
    }
    // A missing name is an error listing the names found.
    let f = dir.path().join("noams.csv");
    csv_with(&f, &[("nasion", ams), ("choana", choana)]);
    let out = run(&["landmarks", inp, "--landmarks", f.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("`AMS` is missing") && err.contains("nasion"),
        "{err}"
    );
}

/// The study's per-subject `landmarks = FILE` is what `run` (here its
/// per-subject stage, `map prepare`) aligns with: the automatic landmarks
/// written with `landmarks --out`, AMS moved 4 mm posterior as a user
/// correcting it in Slicer would, give the stack the corrected AMS–choana
/// distance; without the file, the automatic one.
#[test]
fn a_studys_landmark_file_replaces_the_automatic_landmarks() {
    let dir = tempfile::tempdir().unwrap();
    let data = common::phantom(dir.path(), 2);
    let seg = data.join("S001_seg.nrrd");
    let mrk = dir.path().join("S001.mrk.json");
    let auto = json_of(&run(&["landmarks", seg.to_str().unwrap(), "--json"]));
    let (ams, choana) = (arr(&auto["ams"]), arr(&auto["choana"]));
    let out = run(&[
        "-q",
        "landmarks",
        seg.to_str().unwrap(),
        "--out",
        mrk.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut set = lmio::read_markups_json(&mrk).unwrap();
    for l in &mut set.landmarks {
        if l.name == "AMS" {
            l.position = rhinomorph::frame::LpsPoint::new(ams[0], ams[1] + 4.0, ams[2]);
        }
    }
    lmio::write_markups_json(&mrk, &set).unwrap();
    let dist = |a: [f64; 3]| {
        ((a[0] - choana[0]).powi(2) + (a[1] - choana[1]).powi(2) + (a[2] - choana[2]).powi(2))
            .sqrt()
    };
    for (name, with_file, want) in [
        ("auto", false, dist(ams)),
        ("user", true, dist([ams[0], ams[1] + 4.0, ams[2]])),
    ] {
        let mut toml = format!("name = \"{name}\"\n[input]\nkind = \"labels\"\n");
        toml += "[[subjects]]\nfile = \"data/S001_seg.nrrd\"\n";
        if with_file {
            toml += "landmarks = \"S001.mrk.json\"\n";
        }
        toml += "[[subjects]]\nfile = \"data/S002_seg.nrrd\"\n";
        let study = dir.path().join(format!("{name}.toml"));
        std::fs::write(&study, toml).unwrap();
        let o = dir.path().join(format!("out-{name}"));
        let st = common::bin()
            .args(["-q", "map", "prepare", "--subject", "S001"])
            .arg(&study)
            .arg("--out")
            .arg(&o)
            .output()
            .unwrap();
        assert!(
            st.status.success(),
            "{}",
            String::from_utf8_lossy(&st.stderr)
        );
        let (_, got) =
            rhinomorph::pipeline::prepare::read_stack_scaled(&o.join("stacks/subjects/S001.nrrd"))
                .unwrap();
        assert!(
            (got - want).abs() < 1e-6,
            "{name}: AMS–choana {got} mm, want {want} mm"
        );
    }
    assert!(dist([ams[0], ams[1] + 4.0, ams[2]]) < dist(ams) - 3.0);
}
