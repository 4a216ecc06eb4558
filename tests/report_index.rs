//! The report page (`index.html`, src/report/index.rs) on a small fake study
//! folder: every `href`/`src` resolves to a file of the folder, nothing is
//! loaded from the network, the required sections and tables are there, an
//! unknown figure is still listed; and the snapshot holds only what its page
//! links (src/report/snapshot.rs).

use rhinomorph::report::index::{parse_csv, write_index};
use rhinomorph::report::snapshot::{SnapshotOptions, write_snapshot};
use std::path::{Path, PathBuf};

/// Every value of `attr="..."` in `html` (the page quotes all attributes with `"`).
fn attribute_values(html: &str, attr: &str) -> Vec<String> {
    let pat = format!(" {attr}=\"");
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find(&pat) {
        let after = &rest[i + pat.len()..];
        let end = after.find('"').expect("closing quote");
        out.push(after[..end].replace("&amp;", "&"));
        rest = &after[end..];
    }
    out
}

fn decode(u: &str) -> String {
    let b = u.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() + 1 {
            out.push(u8::from_str_radix(&u[i + 1..i + 3], 16).unwrap());
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).unwrap()
}

/// Checks the links of a page; returns the local files it references.
fn check_links(dir: &Path) -> (String, Vec<PathBuf>) {
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    let lower = html.to_ascii_lowercase();
    assert!(
        !lower.contains("http://") && !lower.contains("https://"),
        "network URL in the page"
    );
    assert!(!lower.contains("<script"), "script in the page");
    assert!(
        !lower.contains("@import") && !lower.contains("url("),
        "CSS loads something"
    );
    let mut files = Vec::new();
    for attr in ["href", "src"] {
        for v in attribute_values(&html, attr) {
            if let Some(id) = v.strip_prefix('#') {
                assert!(
                    html.contains(&format!("id=\"{id}\"")),
                    "anchor {v} has no target"
                );
                continue;
            }
            assert!(
                !v.contains("://") && !v.starts_with('/') && !v.contains(".."),
                "{attr}={v}"
            );
            let p = dir.join(decode(&v));
            assert!(p.is_file(), "{attr}={v} does not resolve to a file");
            files.push(p);
        }
    }
    (html, files)
}

fn write(p: &Path, bytes: &[u8]) {
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, bytes).unwrap();
}

fn fake_study(dir: &Path) {
    write(
        &dir.join("run.json"),
        br#"{"tool":"rhinomorph","version":"0.1.0","command":"demo","seed":2016,
            "params":{"study":"fake","register":{"lambda":10.0}},"inputs":[],
            "timings":[{"stage":"average","seconds":12.5},{"stage":"csa","seconds":3.25}],
            "subjects":[],"threads":2,"warnings":["S003: registration did not converge at y = 12 mm"]}"#,
    );
    write(
        &dir.join("tables/subjects.csv"),
        b"subject,status,reason,ams_choana_mm,scale_factor,group\nS001,ok,,57.0,1.05,A\nS002,ok,,61.0,0.98,B\nS003,failed,\"no choana, label 5 empty\",,,B\n",
    );
    write(&dir.join("tables/subjects.parquet"), b"PAR1");
    write(
        &dir.join("tables/feature_matching.csv"),
        b"subject,side,feature,region,slices,matched_fraction,matched\nS001,right,inferior_concha,turbinate,12,0.9166,true\nS002,left,middle_meatus,turbinate,10,0.4,false\n",
    );
    write(
        &dir.join("tables/feature_matching_summary.csv"),
        b"region,side,feature,subjects,matched\nturbinate,right,inferior_concha,2,1\n",
    );
    write(
        &dir.join("tables/overlap.csv"),
        b"lambda,y_mm,jaccard,dice\n10,0,0.5,0.7\n",
    );
    let svg = br#"<svg xmlns="http://www.w3.org/2000/svg" width="10" height="10"><rect width="10" height="10"/></svg>"#;
    for stem in [
        "overlap",
        "features_matched",
        "csa_total",
        "pca_scatter",
        "average_atlas",
        "my_new_plot",
    ] {
        write(&dir.join(format!("figures/{stem}.svg")), svg);
        write(&dir.join(format!("figures/{stem}.png")), b"\x89PNG");
    }
    // A huge SVG is shown as its PNG.
    write(
        &dir.join("figures/average_sheet.svg"),
        &vec![b' '; (2 << 20) + 1],
    );
    write(&dir.join("figures/average_sheet.png"), b"\x89PNG");
    write(&dir.join("meshes/average.glb"), b"glTF");
    write(
        &dir.join("meshes/average_openfoam/system/snappyHexMeshDict"),
        b"FoamFile {}",
    );
    write(&dir.join("stacks/average.nrrd"), b"NRRD0005");
    write(&dir.join("stacks/subjects/S001.nrrd"), b"NRRD0005");
    write(&dir.join("stacks/.average.nrrd.abc.tmp"), b"half");
}

#[test]
fn every_link_resolves_and_sections_are_there() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("fake");
    fake_study(&dir);
    let page = write_index(&dir).unwrap();
    assert_eq!(page, dir.join("index.html"));
    let (html, files) = check_links(&dir);
    for id in [
        "study",
        "subjects",
        "figures",
        "sections",
        "files",
        "stage-average",
        "stage-csa",
        "stage-shape",
        "stage-other",
    ] {
        assert!(
            html.contains(&format!("id=\"{id}\"")),
            "section {id} missing"
        );
    }
    // Study summary from run.json and subjects.csv.
    assert!(html.contains("rhinomorph report: fake"));
    assert!(html.contains("<th>seed</th><td>2016</td>"));
    assert!(
        html.contains("3 (2 ok, 1 failed, 0 excluded)"),
        "subject counts"
    );
    assert!(html.contains("A: 1, B: 2"), "group counts");
    assert!(
        html.contains("<td>average</td><td class=\"num\">12.5</td>"),
        "timings"
    );
    // Warnings: the failed subject with its (quoted, comma-holding) reason and run.json's.
    assert!(html.contains("<h3>Warnings (2)</h3>"));
    assert!(html.contains("S003 failed: no choana, label 5 empty"));
    assert!(html.contains("<tr class=\"failed\">"));
    // Feature matching rendered as a table, with the histogram.
    assert!(html.contains("<td>middle_meatus</td>"));
    assert!(html.find("fig-features_matched").unwrap() < html.find("middle_meatus").unwrap());
    // Every figure present is shown once as an image; the unknown one too.
    let imgs = attribute_values(&html, "src");
    for stem in [
        "overlap",
        "features_matched",
        "csa_total",
        "pca_scatter",
        "average_atlas",
        "my_new_plot",
    ] {
        assert_eq!(
            imgs.iter()
                .filter(|s| **s == format!("figures/{stem}.svg"))
                .count(),
            1,
            "{stem}"
        );
    }
    assert!(
        imgs.contains(&"figures/average_sheet.png".to_string()),
        "huge SVG shown as PNG"
    );
    assert_eq!(imgs.len(), 7);
    // The cross-section gallery is in its own section, after the figures by stage.
    assert!(html.find("id=\"sections\"").unwrap() < html.find("fig-average_atlas").unwrap());
    // Links to every table and mesh/stack file, none to temporaries.
    for f in [
        "tables/subjects.csv",
        "tables/subjects.parquet",
        "tables/overlap.csv",
        "meshes/average.glb",
        "meshes/average_openfoam/system/snappyHexMeshDict",
        "stacks/average.nrrd",
        "stacks/subjects/S001.nrrd",
        "run.json",
    ] {
        assert!(files.contains(&dir.join(f)), "{f} not linked");
    }
    assert!(!html.contains(".tmp"));
}

#[test]
fn snapshot_links_only_what_it_holds() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("fake");
    fake_study(&dir);
    // A table over the limit is left out.
    write(&dir.join("tables/csa.csv"), &vec![b'1'; 5000]);
    let snap_dir = tmp.path().join("snap");
    write(&snap_dir.join("figures/stale.svg"), b"old");
    write(&snap_dir.join("README.md"), b"kept");
    let s = write_snapshot(
        &dir,
        &snap_dir,
        &SnapshotOptions {
            max_table_bytes: 4000,
            max_svg_bytes: 1 << 20,
        },
    )
    .unwrap();
    assert_eq!(s.left_out, [PathBuf::from("tables/csa.csv")]);
    let (html, files) = check_links(&snap_dir);
    assert!(
        !snap_dir.join("figures/stale.svg").exists(),
        "old figures removed"
    );
    assert!(snap_dir.join("README.md").exists());
    assert!(!snap_dir.join("meshes").exists() && !snap_dir.join("stacks").exists());
    assert!(!snap_dir.join("tables/subjects.parquet").exists());
    // The huge SVG's PNG was taken, the small SVGs as SVG.
    assert!(snap_dir.join("figures/average_sheet.png").is_file());
    assert!(!snap_dir.join("figures/average_sheet.svg").exists());
    assert!(
        snap_dir.join("figures/overlap.svg").is_file()
            && !snap_dir.join("figures/overlap.png").exists()
    );
    assert!(html.contains("also left out for size: tables/csa.csv"));
    assert!(files.contains(&snap_dir.join("tables/subjects.csv")));
    // Every file in the snapshot except the README is linked from the page.
    let mut all = Vec::new();
    let mut todo = vec![snap_dir.clone()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                all.push(p);
            }
        }
    }
    for p in all {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if name == "README.md" || name == "index.html" {
            continue;
        }
        assert!(files.contains(&p), "{} not linked", p.display());
    }
    assert_eq!(
        s.bytes,
        s.files
            .iter()
            .map(|f| std::fs::metadata(snap_dir.join(f)).unwrap().len())
            .sum::<u64>()
    );
    // Tables parse back.
    let t = parse_csv(&std::fs::read_to_string(snap_dir.join("tables/subjects.csv")).unwrap());
    assert_eq!(t.rows.len(), 3);
}

#[test]
fn missing_folder_is_an_error_naming_it() {
    let e = write_index(Path::new("/nonexistent/rhinomorph-study")).unwrap_err();
    assert!(
        e.to_string().contains("/nonexistent/rhinomorph-study"),
        "{e}"
    );
}
