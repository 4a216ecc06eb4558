//! Bad inputs of the catalogue in docs/bad-input.md that are detected here
//! (issue 14): NaN/∞ in float volumes, duplicate subjects, swapped right/left
//! cavity labels (warned with the evidence; `--fix-sides` swaps them back),
//! an empty label and a subject without a nasopharynx label.

mod common;

use rhinomorph::io::ReadLimits;
use rhinomorph::prep::mask::LabelSpec;
use rhinomorph::volume::{AnyVolume, Geometry, Volume};
use std::path::Path;

fn float_volume(nan_at: usize, value: f32) -> AnyVolume {
    let g = Geometry::from_spacing([1.0, 1.0, 1.0], [0.0, 0.0, 0.0]).unwrap();
    let mut s: Vec<f32> = (0..4 * 3 * 2).map(|i| i as f32 - 1000.0).collect();
    s[nan_at] = value;
    AnyVolume::F32(Volume::from_file_order([4, 3, 2], s, g).unwrap())
}

#[test]
fn nan_and_infinity_in_float_volumes_are_refused_naming_the_file_and_voxel() {
    let dir = tempfile::tempdir().unwrap();
    for (name, value) in [
        ("nan.nrrd", f32::NAN),
        ("inf.nii", f32::INFINITY),
        ("ninf.nii.gz", f32::NEG_INFINITY),
    ] {
        let p = dir.path().join(name);
        // Sample 13 in file order = index (1, 0, 1).
        rhinomorph::io::write_volume(&p, &float_volume(13, value)).unwrap();
        let e = rhinomorph::io::read_volume(&p, &ReadLimits::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains(name), "{e}");
        assert!(
            e.contains("1 float sample(s) are NaN or infinite") && e.contains("[1, 0, 1]"),
            "{e}"
        );
    }
    // Finite floats read.
    let p = dir.path().join("ok.nrrd");
    rhinomorph::io::write_volume(&p, &float_volume(13, 0.5)).unwrap();
    assert!(rhinomorph::io::read_volume(&p, &ReadLimits::default()).is_ok());
}

fn labels(path: &Path) -> Volume<i32> {
    rhinomorph::io::read_volume(path, &ReadLimits::default())
        .unwrap()
        .to_labels()
        .unwrap()
}

fn swap_sides(v: &Volume<i32>) -> Volume<i32> {
    let mut w = v.clone();
    w.data.mapv_inplace(|x| match x {
        3 => 4,
        4 => 3,
        o => o,
    });
    w
}

#[test]
fn side_check_finds_swapped_cavity_labels_from_the_anatomy() {
    let dir = tempfile::tempdir().unwrap();
    let data = common::phantom(dir.path(), 1);
    let v = labels(&data.join("S001_seg.nrrd"));
    let spec = LabelSpec::default();
    let c = rhinomorph::pipeline::prepare::side_check(&v, &spec).unwrap();
    // LPS: the right cavity has the smaller x (+x is the patient's left).
    assert!(!c.swapped(), "{c:?}");
    assert!(c.left_x_mm - c.right_x_mm > 5.0, "{c:?}");
    let s = rhinomorph::pipeline::prepare::side_check(&swap_sides(&v), &spec).unwrap();
    assert!(s.swapped());
    assert_eq!(s.right_x_mm, c.left_x_mm);
    assert_eq!(s.left_x_mm, c.right_x_mm);
    let m = s.message(&spec, false);
    assert!(m.contains("label 3") && m.contains("--fix-sides"), "{m}");
    // No cavity: no evidence either way.
    let mut empty = v.clone();
    empty.data.fill(0);
    assert!(rhinomorph::pipeline::prepare::side_check(&empty, &spec).is_none());
}

#[test]
fn run_excludes_duplicate_subjects_and_fixes_swapped_sides() {
    let dir = tempfile::tempdir().unwrap();
    let data = common::phantom(dir.path(), 3);
    // S009: the bytes of S001 under another id; S004: S002 with 3 ↔ 4.
    std::fs::copy(data.join("S001_seg.nrrd"), data.join("S009_seg.nrrd")).unwrap();
    let swapped = swap_sides(&labels(&data.join("S002_seg.nrrd")));
    rhinomorph::io::write_volume(data.join("S004_seg.nrrd"), &AnyVolume::I32(swapped)).unwrap();
    let mut toml = String::from(
        "name = \"dup\"\nseed = 3\n[input]\nkind = \"labels\"\n\
         [register]\nlambda = 10.0\nlambdas = [10.0]\n\
         [slice]\nspacing_mm = 3.0\npixel_mm = 0.5\n[surface]\nfield_step = 3\n",
    );
    for id in ["S001", "S002", "S003", "S009", "S004"] {
        toml += &format!("[[subjects]]\nfile = \"data/{id}_seg.nrrd\"\n");
    }
    let study = dir.path().join("dup.toml");
    std::fs::write(&study, toml).unwrap();
    let out = dir.path().join("out");
    let o = common::bin()
        .arg("run")
        .arg(&study)
        .args(["--fix-sides", "--threads", "2", "--out"])
        .env("RHINOMORPH_CHECK_FINITE", "1")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("(1 of them duplicates)"), "{err}");
    let warn = err
        .lines()
        .find(|l| l.contains("S004: right and left cavity labels look swapped"))
        .unwrap_or_else(|| panic!("no side warning:\n{err}"));
    assert!(warn.contains("Swapped back (--fix-sides)"), "{warn}");
    assert!(
        !err.lines()
            .any(|l| l.contains("look swapped") && !l.contains("S004")),
        "{err}"
    );
    let mut r = csv::Reader::from_path(out.join("tables/subjects.csv")).unwrap();
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    let row = |id: &str| rows.iter().find(|x| &x[0] == id).unwrap().clone();
    assert_eq!(&row("S009")[1], "excluded");
    assert!(
        row("S009")[2].starts_with("duplicate: ") && row("S009")[2].contains("subject S001"),
        "{:?}",
        row("S009")
    );
    // Swapped back, S004 is S002 again: the same AMS–choana distance.
    assert_eq!(&row("S004")[1], "ok");
    assert_eq!(&row("S004")[3], &row("S002")[3]);
    let reg = std::fs::read_to_string(out.join("tables/registration.csv")).unwrap();
    assert!(!reg.contains("S009") && reg.contains("S004"));
    // The subject's warning reaches run.json and the report, not only the log.
    let warnings = common::run_warnings(&out);
    let listed = warnings
        .iter()
        .filter(|w| w.starts_with("S004: right and left cavity labels look swapped"))
        .count();
    assert_eq!(listed, 1, "{warnings:?}");
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("S004: right and left cavity labels look swapped"));
}

/// Output into a closed pipe (`rhinomorph map --list-subjects S | head -0`)
/// ends the command the Unix way, by SIGPIPE, without a panic message.
#[cfg(unix)]
#[test]
fn a_closed_stdout_ends_the_command_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    let mut toml = String::from("name = \"pipe\"\n[input]\nkind = \"labels\"\n");
    for i in 0..2000 {
        std::fs::write(dir.path().join(format!("S{i:04}.nrrd")), b"").unwrap();
        toml += &format!("[[subjects]]\nfile = \"S{i:04}.nrrd\"\n");
    }
    let study = dir.path().join("pipe.toml");
    std::fs::write(&study, toml).unwrap();
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = common::bin()
        .arg("map")
        .arg("--list-subjects")
        .arg(&study)
        .stdout(writer)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        o.status.signal(),
        Some(libc_sigpipe()),
        "{:?} {err}",
        o.status
    );
}

/// SIGPIPE's number on Linux and the BSDs.
#[cfg(unix)]
fn libc_sigpipe() -> i32 {
    13
}

#[test]
fn empty_and_missing_labels_are_listed() {
    use rhinomorph::prep::mask::{MaskParams, from_labels};
    let dir = tempfile::tempdir().unwrap();
    let data = common::phantom(dir.path(), 1);
    let v = labels(&data.join("S001_seg.nrrd"));
    let p = MaskParams::default();
    assert!(from_labels(&v, &p).is_ok());
    // No nasopharynx label (5).
    let mut no_np = v.clone();
    no_np.data.mapv_inplace(|x| if x == 5 { 0 } else { x });
    // The mask is made (its cavities are there), the landmarks are not:
    // the choana is the cavities' interface with the nasopharynx.
    let m = from_labels(&no_np, &p).unwrap();
    let e = rhinomorph::align::landmarks::from_label_mask(&m)
        .unwrap_err()
        .to_string();
    assert!(e.contains("the mask has no nasopharynx"), "{e}");
    // An empty label map.
    let mut empty = v;
    empty.data.fill(0);
    let e = from_labels(&empty, &p).unwrap_err().to_string();
    assert!(e.contains("labels [3, 4, 5] are not in the volume"), "{e}");
}

/// A 20 × 4 × 4 label map (1 mm voxels, LPS x = index): right cavity at
/// x 6–8, left at 11–13, right sinus at 1–3, left at 16–18 — then relabelled.
fn four_labels(map: [i32; 4]) -> Volume<i32> {
    let g = Geometry::from_spacing([1.0, 1.0, 1.0], [0.0, 0.0, 0.0]).unwrap();
    let mut s = vec![0i32; 20 * 4 * 4];
    for k in 0..4 {
        for j in 0..4 {
            for i in 0..20 {
                let v = match i {
                    6..=8 => map[0],
                    11..=13 => map[1],
                    1..=3 => map[2],
                    16..=18 => map[3],
                    _ => 0,
                };
                s[i + 20 * (j + 4 * k)] = v;
            }
        }
    }
    Volume::from_file_order([20, 4, 4], s, g).unwrap()
}

#[test]
fn sinus_labels_tell_swapped_cavity_labels_from_a_mirrored_scan() {
    use rhinomorph::pipeline::prepare::{SideVerdict, side_check};
    let spec = LabelSpec {
        sinuses: Some([1, 2]),
        ..LabelSpec::default()
    };
    // [label at right cavity, left cavity, right sinus, left sinus].
    for (map, verdict, swapped, words) in [
        (
            [3, 4, 1, 2],
            SideVerdict::Consistent,
            false,
            "sides consistent",
        ),
        (
            [4, 3, 1, 2],
            SideVerdict::CavitiesSwapped,
            true,
            "sinuses are on their sides",
        ),
        ([4, 3, 2, 1], SideVerdict::ScanMirrored, false, "mirrored"),
        (
            [3, 4, 2, 1],
            SideVerdict::SinusesSwapped,
            false,
            "sinus labels look swapped",
        ),
    ] {
        let c = side_check(&four_labels(map), &spec).unwrap();
        assert_eq!(c.verdict(), verdict, "{map:?}: {c:?}");
        assert_eq!(c.swapped(), swapped, "{map:?}");
        let m = c.message(&spec, false);
        assert!(m.contains(words) && m.contains("label 1"), "{map:?}: {m}");
        // Centroids: x = 7 and 12 (cavities), 2 and 17 (sinuses), as labelled.
        let rc = if map[0] == 3 { 7.0 } else { 12.0 };
        assert!((c.right_x_mm - rc).abs() < 1e-9, "{c:?}");
    }
    // Without sinus labels asked for, a mirrored scan reads as swapped cavities.
    let c = side_check(&four_labels([4, 3, 2, 1]), &LabelSpec::default()).unwrap();
    assert_eq!(c.sinus_x_mm, None);
    assert_eq!(c.verdict(), SideVerdict::CavitiesSwapped);
    assert!(c.message(&LabelSpec::default(), false).contains("LPS/RAS"));
    // Sinus labels asked for but absent: the cavities decide.
    let c = side_check(&four_labels([4, 3, 0, 0]), &spec).unwrap();
    assert_eq!(c.sinus_x_mm, None);
    assert!(c.swapped());
}

#[test]
fn all_27_nasalseg_cases_have_cavities_and_sinuses_on_their_sides() {
    let Some(dir) = common::shared("data/nasalseg/labels") else {
        return;
    };
    let spec = LabelSpec {
        sinuses: Some([1, 2]),
        ..LabelSpec::default()
    };
    let files = common::label_files(&dir);
    assert_eq!(files.len(), 27);
    let mut with_sinuses = 0;
    for f in &files {
        let c = rhinomorph::pipeline::prepare::side_check(&labels(f), &spec).unwrap();
        assert_eq!(
            c.verdict(),
            rhinomorph::pipeline::prepare::SideVerdict::Consistent,
            "{}: {c:?}",
            f.display()
        );
        if let Some([r, l]) = c.sinus_x_mm {
            // Each sinus lateral of its cavity.
            assert!(
                r < c.right_x_mm && l > c.left_x_mm,
                "{}: {c:?}",
                f.display()
            );
            with_sinuses += 1;
        }
    }
    eprintln!("27 NasalSeg cases consistent, {with_sinuses} with both sinuses labelled");
    assert_eq!(with_sinuses, 27);
    // P001 mirrored by its header (x axis flipped: LPS read as RAS), and with
    // only its cavity labels swapped.
    use rhinomorph::pipeline::prepare::SideVerdict;
    let v = labels(&files[0]);
    let mut mirrored = v.clone();
    mirrored.geometry.directions.column_mut(0).neg_mut();
    mirrored.geometry.origin.x = -mirrored.geometry.origin.x;
    let c = rhinomorph::pipeline::prepare::side_check(&mirrored, &spec).unwrap();
    assert_eq!(c.verdict(), SideVerdict::ScanMirrored, "{c:?}");
    let c = rhinomorph::pipeline::prepare::side_check(&swap_sides(&v), &spec).unwrap();
    assert_eq!(c.verdict(), SideVerdict::CavitiesSwapped, "{c:?}");
}

#[test]
fn landmarks_command_warns_of_swapped_sides_and_fix_sides_undoes_them() {
    let dir = tempfile::tempdir().unwrap();
    let data = common::phantom(dir.path(), 1);
    let good = data.join("S001_seg.nrrd");
    let bad = data.join("S001_swapped.nrrd");
    rhinomorph::io::write_volume(&bad, &AnyVolume::I32(swap_sides(&labels(&good)))).unwrap();
    let landmarks = |input: &Path, extra: &[&str]| {
        let o = common::bin()
            .arg("landmarks")
            .arg(input)
            .arg("--json")
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (
            String::from_utf8_lossy(&o.stdout).to_string(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let (want, quiet) = landmarks(&good, &[]);
    assert!(!quiet.contains("swapped"), "{quiet}");
    let (_, warned) = landmarks(&bad, &[]);
    assert!(
        warned.contains("S001_swapped.nrrd") && warned.contains("look swapped"),
        "{warned}"
    );
    // With --fix-sides the swapped file gives the landmarks of the good one.
    let (fixed, err) = landmarks(&bad, &["--fix-sides"]);
    assert!(err.contains("Swapped back (--fix-sides)"), "{err}");
    assert_eq!(fixed, want);
}
