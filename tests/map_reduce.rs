//! `rhinomorph map` / `reduce` (issue 13, beyond one machine) on a small
//! synthetic study (4 phantom subjects, coarse slices, one λ):
//!
//! - `map --list-subjects` prints the ids, one per line;
//! - `map` with an unknown id fails, listing the valid ids;
//! - a reduce whose inputs are not cached fails, naming the missing
//!   subjects (or stage) and the command that makes them, and computes
//!   nothing;
//! - after every map and reduce into one folder, `run` into that folder
//!   takes every stage from the cache, and `tables/`, `meshes/` and
//!   `stacks/` are byte-identical to a fresh `run` in another folder (and
//!   to what `reduce report` wrote); `run.json` agrees but for the command,
//!   timings, thread count and cache use.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

fn scratch() -> tempfile::TempDir {
    let shm = Path::new("/dev/shm");
    let b = tempfile::Builder::new()
        .prefix("rhinomorph-mr-")
        .tempdir_in(if shm.is_dir() {
            shm.to_path_buf()
        } else {
            std::env::temp_dir()
        });
    b.unwrap()
}

/// `rhinomorph ARGS` (the study file and `--out` appended when given).
fn call(args: &[&str], study: &Path, out: Option<&Path>) -> Output {
    let mut c = common::bin();
    c.args(args).arg(study);
    if let Some(o) = out {
        c.arg("--out").arg(o);
    }
    c.output().unwrap()
}

fn ok(o: Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{what} failed: {err}");
    err
}

fn failed(o: Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "{what} should fail: {err}");
    err
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd {
        let p = e.unwrap().path();
        if p.is_dir() {
            walk(&p, out);
        } else {
            out.push(p);
        }
    }
}

/// SHA-256 of every file under tables/, meshes/ and stacks/.
fn digests(out: &Path) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    for sub in ["tables", "meshes", "stacks"] {
        let mut all = Vec::new();
        walk(&out.join(sub), &mut all);
        for p in all {
            let rel = p.strip_prefix(out).unwrap().to_string_lossy().to_string();
            let bytes = std::fs::read(&p).unwrap();
            m.insert(rel, rhinomorph::pipeline::cache::sha256_hex(&bytes));
        }
    }
    m
}

/// run.json without what differs between two runs of the same study.
fn run_json(out: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    let o = v.as_object_mut().unwrap();
    for k in ["command", "timings", "threads", "stages"] {
        assert!(o.remove(k).is_some(), "run.json has no {k}");
    }
    v
}

fn entries(out: &Path, stage: &str) -> usize {
    std::fs::read_dir(out.join("cache").join(stage))
        .map(|d| {
            d.flatten()
                .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                .count()
        })
        .unwrap_or(0)
}

#[test]
fn list_subjects_prints_the_ids_and_an_unknown_id_is_refused_with_the_valid_ones() {
    let dir = scratch();
    let study = common::small_phantom_study(dir.path(), "mr");
    let out = dir.path().join("out");
    // The ids, one per line, for a Snakefile.
    let o = common::bin()
        .args(["map", "--list-subjects"])
        .arg(&study)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        "S001\nS002\nS003\nS004\n"
    );
    // An unknown id: the error lists the valid ones, nothing is computed.
    let err = failed(
        call(&["map", "prepare", "--subject", "S009"], &study, Some(&out)),
        "map S009",
    );
    assert!(err.contains("study `mr` has no subject `S009`"), "{err}");
    assert!(
        err.contains("its 4 subject ids are: S001, S002, S003, S004"),
        "{err}"
    );
    assert_eq!(entries(&out, "prepare"), 0);
    assert!(!out.join("cache/done").exists());
}

#[test]
fn map_reduce_then_run_is_all_cached_and_identical_to_a_plain_run() {
    let dir = scratch();
    let study = common::small_phantom_study(dir.path(), "mr");
    let mr = dir.path().join("mr");
    let plain = dir.path().join("plain");

    // Three of four maps: the average refuses, naming S003 and its map.
    for id in ["S001", "S002", "S004"] {
        ok(
            call(
                &["-q", "map", "prepare", "--subject", id],
                &study,
                Some(&mr),
            ),
            id,
        );
        let marker = mr.join(format!("cache/done/prepare/{id}.json"));
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&marker).unwrap()).unwrap();
        assert_eq!(m["subjects"][0]["subject"], id);
        assert_eq!(m["subjects"][0]["status"], "ok");
    }
    assert_eq!(entries(&mr, "prepare"), 3);
    let err = failed(call(&["reduce", "average"], &study, Some(&mr)), "average");
    assert!(
        err.contains("1 of 4 subjects have no prepare entry") && err.contains(": S003;"),
        "{err}"
    );
    assert!(
        err.contains("rhinomorph map prepare --subject S003 "),
        "{err}"
    );
    assert!(!err.contains("--subject S001"), "{err}");
    assert_eq!(entries(&mr, "average"), 0, "the failed reduce computed");
    assert_eq!(entries(&mr, "prepare"), 3, "the failed reduce computed");

    ok(
        call(
            &["-q", "map", "prepare", "--subject", "S003"],
            &study,
            Some(&mr),
        ),
        "S003",
    );
    // csa before average: names the average and its reduce.
    let err = failed(call(&["reduce", "csa"], &study, Some(&mr)), "csa");
    assert!(
        err.contains("needs the average stage") && err.contains("rhinomorph reduce average "),
        "{err}"
    );
    assert_eq!(entries(&mr, "csa"), 0);
    for stage in ["average", "export", "csa", "shape", "report"] {
        let err = ok(call(&["reduce", stage], &study, Some(&mr)), stage);
        // Upstream stages come from the cache, the stage itself is computed.
        assert!(
            err.contains("prepare: 4 subjects: 4 cached, 0 computed"),
            "{err}"
        );
        if stage != "report" {
            assert!(err.contains(&format!("{stage}: computed;")), "{err}");
            assert!(mr.join(format!("cache/done/{stage}.json")).is_file());
        }
    }
    for stage in ["average", "csa", "export", "shape"] {
        assert_eq!(entries(&mr, stage), 1, "{stage}");
    }
    let reported = digests(&mr);
    let reported_json = run_json(&mr);
    assert!(
        reported.contains_key("tables/csa.csv") && reported.contains_key("tables/pc_scores.csv")
    );

    // run into the same folder: nothing computed, nothing changed.
    let err = ok(call(&["run"], &study, Some(&mr)), "run after map/reduce");
    assert!(
        err.contains("prepare: 4 subjects: 4 cached, 0 computed"),
        "{err}"
    );
    for stage in ["average", "csa", "export", "shape"] {
        assert!(err.contains(&format!("{stage}: cached;")), "{stage}: {err}");
    }
    assert!(!err.contains("computed;"), "{err}");
    assert_eq!(digests(&mr), reported);

    // A plain run elsewhere: the same bytes.
    ok(call(&["-q", "run"], &study, Some(&plain)), "plain run");
    let fresh = digests(&plain);
    assert_eq!(fresh.len(), reported.len());
    for (k, v) in &fresh {
        assert_eq!(reported.get(k), Some(v), "{k} differs");
    }
    assert_eq!(reported_json, run_json(&plain));
    assert_eq!(run_json(&mr), run_json(&plain));
}
