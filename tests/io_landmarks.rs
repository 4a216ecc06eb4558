//! Landmark files: Slicer markups (.mrk.json, .fcsv) in LPS and RAS, the plain
//! CSV, round trips through the writers, and bad files.

use rhinomorph::frame::LpsPoint;
use rhinomorph::io::landmarks::{
    LandmarkSet, read_csv, read_fcsv, read_landmarks, read_markups_json, write_csv,
    write_markups_json,
};
use std::path::{Path, PathBuf};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn mrk(system: &str, points: &str) -> String {
    format!(
        r#"{{"@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#",
  "markups": [{{"type": "Fiducial", "coordinateSystem": "{system}", "coordinateUnits": "mm",
    "controlPoints": [{points}], "measurements": [], "display": {{"visibility": true}}}}]}}"#
    )
}

const TWO_POINTS: &str = r#"
  {"id": "1", "label": "AMS", "description": "", "position": [10.5, -20.25, 30.0],
   "orientation": [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0], "selected": true,
   "locked": false, "visibility": true, "positionStatus": "defined"},
  {"id": "2", "label": "choana", "position": [1.0, 2.0, 3.0], "positionStatus": "defined"},
  {"id": "3", "label": "later", "position": [0.0, 0.0, 0.0], "positionStatus": "undefined"}"#;

#[test]
fn markups_json_in_lps_and_ras() {
    let dir = tempfile::tempdir().unwrap();
    let lps = read_markups_json(write(dir.path(), "a.mrk.json", &mrk("LPS", TWO_POINTS))).unwrap();
    assert_eq!(lps.get("AMS"), Some(LpsPoint::new(10.5, -20.25, 30.0)));
    assert_eq!(lps.get("choana"), Some(LpsPoint::new(1.0, 2.0, 3.0)));
    assert_eq!(lps.undefined, vec!["later".to_string()]);
    // The same numbers in RAS: x and y change sign.
    let ras = read_markups_json(write(dir.path(), "r.mrk.json", &mrk("RAS", TWO_POINTS))).unwrap();
    assert_eq!(ras.get("AMS"), Some(LpsPoint::new(-10.5, 20.25, 30.0)));
    assert_eq!(ras.get("choana"), Some(LpsPoint::new(-1.0, -2.0, 3.0)));
    // Micrometres.
    let um = mrk("LPS", TWO_POINTS).replace("\"mm\"", "\"um\"");
    let um = read_markups_json(write(dir.path(), "u.mrk.json", &um)).unwrap();
    assert_eq!(um.get("choana"), Some(LpsPoint::new(0.001, 0.002, 0.003)));
}

#[test]
fn markups_errors_name_file_and_problem() {
    let dir = tempfile::tempdir().unwrap();
    let bad = mrk("IJK", TWO_POINTS);
    let e = read_markups_json(write(dir.path(), "ijk.mrk.json", &bad))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("ijk.mrk.json") && e.contains("coordinateSystem") && e.contains("IJK"),
        "{e}"
    );
    let two = mrk("LPS", r#"{"label": "A", "position": [1.0, 2.0]}"#);
    let e = read_markups_json(write(dir.path(), "two.mrk.json", &two))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2 numbers, expected 3") && e.contains("`A`"),
        "{e}"
    );
    // JSON has no NaN: a NaN written as such is a syntax error with its place.
    let nan = mrk("LPS", r#"{"label": "A", "position": [NaN, 2.0, 3.0]}"#);
    let e = read_markups_json(write(dir.path(), "nan.mrk.json", &nan))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nan.mrk.json") && e.contains("line 3"), "{e}");
    let dup = mrk(
        "LPS",
        r#"{"label": "A", "position": [1, 2, 3]}, {"label": "A", "position": [4, 5, 6]}"#,
    );
    let e = read_markups_json(write(dir.path(), "dup.mrk.json", &dup))
        .unwrap_err()
        .to_string();
    assert!(e.contains("`A` is given twice"), "{e}");
}

#[test]
fn fcsv_reads_its_coordinate_system() {
    let dir = tempfile::tempdir().unwrap();
    let body = "# columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n\
                vtkMRMLMarkupsFiducialNode_0,10.5,-20.25,30,0,0,0,1,1,1,0,AMS,,vtkMRMLScalarVolumeNode1\n\
                vtkMRMLMarkupsFiducialNode_1,1,2,3,0,0,0,1,1,1,0,\"choana, left\",,\n";
    let ras = format!("# Markups fiducial file version = 4.11\n# CoordinateSystem = RAS\n{body}");
    let s = read_fcsv(write(dir.path(), "r.fcsv", &ras)).unwrap();
    assert_eq!(s.get("AMS"), Some(LpsPoint::new(-10.5, 20.25, 30.0)));
    assert_eq!(s.get("choana, left"), Some(LpsPoint::new(-1.0, -2.0, 3.0)));
    let lps = format!("# Markups fiducial file version = 4.11\n# CoordinateSystem = LPS\n{body}");
    let s = read_fcsv(write(dir.path(), "l.fcsv", &lps)).unwrap();
    assert_eq!(s.get("AMS"), Some(LpsPoint::new(10.5, -20.25, 30.0)));
    // Slicer 4 numeric code 1 = LPS; no line at all = RAS.
    let one = format!("# CoordinateSystem = 1\n{body}");
    assert_eq!(
        read_fcsv(write(dir.path(), "1.fcsv", &one))
            .unwrap()
            .get("AMS"),
        Some(LpsPoint::new(10.5, -20.25, 30.0))
    );
    assert_eq!(
        read_fcsv(write(dir.path(), "none.fcsv", body))
            .unwrap()
            .get("AMS"),
        Some(LpsPoint::new(-10.5, 20.25, 30.0))
    );
    let nan = format!("# CoordinateSystem = LPS\n{}", body.replace("10.5", "nan"));
    let e = read_fcsv(write(dir.path(), "nan.fcsv", &nan))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("nan.fcsv") && e.contains("`AMS`") && e.contains("finite"),
        "{e}"
    );
    let word = format!(
        "# CoordinateSystem = LPS\n{}",
        body.replace("-20.25", "abc")
    );
    let e = read_fcsv(write(dir.path(), "w.fcsv", &word))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("y = `abc` is not a number") && e.contains("line 3"),
        "{e}"
    );
}

#[test]
fn plain_csv_groups_by_subject_and_converts_ras() {
    let dir = tempfile::tempdir().unwrap();
    let text = "subject,name,x,y,z,frame\nP001,AMS,1,2,3,LPS\nP001,choana,4,5,6,RAS\n\
                P002,AMS,7,8,9,\nP002,choana,,,,LPS\n";
    let sets = read_csv(write(dir.path(), "lm.csv", text)).unwrap();
    assert_eq!(sets.len(), 2);
    assert_eq!(sets[0].subject.as_deref(), Some("P001"));
    assert_eq!(sets[0].get("AMS"), Some(LpsPoint::new(1.0, 2.0, 3.0)));
    assert_eq!(sets[0].get("choana"), Some(LpsPoint::new(-4.0, -5.0, 6.0)));
    assert_eq!(sets[1].get("AMS"), Some(LpsPoint::new(7.0, 8.0, 9.0)));
    assert_eq!(sets[1].undefined, vec!["choana".to_string()]);
    // Without a frame column (the output contract's landmarks.csv): LPS.
    let s = read_csv(write(
        dir.path(),
        "nf.csv",
        "subject,name,x,y,z\nA,p,1,2,3\n",
    ))
    .unwrap();
    assert_eq!(s[0].get("p"), Some(LpsPoint::new(1.0, 2.0, 3.0)));
    for (name, text, want) in [
        (
            "nan.csv",
            "subject,name,x,y,z\nA,p,1,NaN,3\n",
            "coordinate y is NaN",
        ),
        (
            "inf.csv",
            "subject,name,x,y,z\nA,p,1,2,inf\n",
            "coordinate z is inf",
        ),
        (
            "frame.csv",
            "subject,name,x,y,z,frame\nA,p,1,2,3,IJK\n",
            "frame `IJK`",
        ),
        ("col.csv", "subject,label,x,y,z\nA,p,1,2,3\n", "`name`"),
        (
            "dup.csv",
            "subject,name,x,y,z\nA,p,1,2,3\nA,p,1,2,3\n",
            "line 3",
        ),
    ] {
        let e = read_csv(write(dir.path(), name, text))
            .unwrap_err()
            .to_string();
        assert!(e.contains(name) && e.contains(want), "{name}: {e}");
    }
}

#[test]
fn writers_round_trip_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let set = LandmarkSet {
        subject: Some("P007".into()),
        landmarks: vec![
            rhinomorph::io::landmarks::Landmark {
                name: "AMS".into(),
                position: LpsPoint::new(0.1, -2.0 / 3.0, 1e-17),
            },
            rhinomorph::io::landmarks::Landmark {
                name: "choana, posterior".into(),
                position: LpsPoint::new(-123.456789012345, 60.0, 7.25),
            },
        ],
        undefined: vec!["PNS".into()],
    };
    let j = dir.path().join("out.mrk.json");
    write_markups_json(&j, &set).unwrap();
    let back = read_landmarks(&j).unwrap();
    assert_eq!(back[0].landmarks, set.landmarks);
    assert_eq!(back[0].undefined, set.undefined);
    let c = dir.path().join("out.csv");
    write_csv(&c, std::slice::from_ref(&set)).unwrap();
    let back = read_landmarks(&c).unwrap();
    assert_eq!(back, vec![set]);
}
