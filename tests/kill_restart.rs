//! Fault recovery and reproducibility of `rhinomorph run` (issue 14) on a
//! small synthetic study (4 phantom subjects, coarse slices, one λ):
//!
//! - a run killed with SIGKILL at several moments (20, 40, 60 and 80 % of
//!   the uninterrupted wall time, and as soon as the average's cache entry
//!   appears) and then restarted completes with `tables/`, `meshes/` and
//!   `stacks/` byte-identical to the uninterrupted run; every output file a
//!   killed run leaves is already whole (identical to the final one), and
//!   after the restart no temporary file or folder is left anywhere in the
//!   output folder (cache included);
//! - `--threads 1` and `--threads 2` give byte-identical tables, meshes and
//!   stacks;
//! - output files have the mode of ordinary files (not tempfile's 0600);
//! - with `RHINOMORPH_CHECK_FINITE` set, no table or mesh write meets a NaN
//!   or an infinity (the runs would fail).

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// The folders compared byte for byte.
const COMPARED: &[&str] = &["tables", "meshes", "stacks"];

/// Scratch space: /dev/shm when present (the runs write ~100 MB each and
/// fsync every file; on a disk shared with builders that dominates).
fn scratch() -> tempfile::TempDir {
    let shm = Path::new("/dev/shm");
    if shm.is_dir() {
        tempfile::Builder::new()
            .prefix("rhinomorph-kill-")
            .tempdir_in(shm)
            .unwrap()
    } else {
        tempfile::tempdir().unwrap()
    }
}

fn start(study: &Path, out: &Path, threads: usize) -> Child {
    common::bin()
        .args(["-q", "run"])
        .arg(study)
        // Every table and mesh write refuses NaN/∞ (io::finite).
        .env("RHINOMORPH_CHECK_FINITE", "1")
        .arg("--threads")
        .arg(threads.to_string())
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn run_to_end(study: &Path, out: &Path, threads: usize) -> Duration {
    let t = Instant::now();
    let o = start(study, out, threads).wait_with_output().unwrap();
    assert!(
        o.status.success(),
        "run failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    t.elapsed()
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd {
        let p = e.unwrap().path();
        out.push(p.clone());
        if p.is_dir() {
            walk(&p, out);
        }
    }
}

/// SHA-256 of every file under the compared folders, by relative path.
fn digests(out: &Path) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    for sub in COMPARED {
        let mut all = Vec::new();
        walk(&out.join(sub), &mut all);
        for p in all {
            if p.is_file() && !is_temporary(&p) {
                let rel = p.strip_prefix(out).unwrap().to_string_lossy().to_string();
                let bytes = std::fs::read(&p).unwrap();
                m.insert(rel, rhinomorph::pipeline::cache::sha256_hex(&bytes));
            }
        }
    }
    m
}

/// Temporary names of the atomic writers (`.NAME.XXXX.tmp`, NIfTI's
/// `.rhinomorph-XXXX.nii`) and of the cache (`.tmp-KEY-XXXX`).
fn is_temporary(p: &Path) -> bool {
    let n = p.file_name().unwrap().to_string_lossy();
    n.starts_with('.') || n.ends_with(".tmp")
}

fn temporaries(out: &Path) -> Vec<PathBuf> {
    let mut all = Vec::new();
    walk(out, &mut all);
    all.into_iter().filter(|p| is_temporary(p)).collect()
}

fn differences(a: &BTreeMap<String, String>, b: &BTreeMap<String, String>) -> Vec<String> {
    let mut d = Vec::new();
    for (k, v) in a {
        match b.get(k) {
            None => d.push(format!("{k}: missing")),
            Some(w) if w != v => d.push(format!("{k}: differs")),
            _ => {}
        }
    }
    for k in b.keys() {
        if !a.contains_key(k) {
            d.push(format!("{k}: extra"));
        }
    }
    d
}

/// The average's cache entry exists (a whole entry, not its temporary folder).
fn average_entry_exists(out: &Path) -> bool {
    std::fs::read_dir(out.join("cache/average")).is_ok_and(|rd| {
        rd.filter_map(Result::ok)
            .any(|e| !e.file_name().to_string_lossy().starts_with('.'))
    })
}

#[test]
fn killed_runs_restart_to_identical_outputs_and_threads_do_not_matter() {
    let dir = scratch();
    let study = common::small_phantom_study(dir.path(), "kill");

    // The uninterrupted reference, 2 threads.
    let reference = dir.path().join("ref");
    let wall = run_to_end(&study, &reference, 2);
    let want = digests(&reference);
    eprintln!(
        "uninterrupted run: {:.1} s, {} files compared",
        wall.as_secs_f64(),
        want.len()
    );
    for sub in COMPARED {
        assert!(
            want.keys().any(|k| k.starts_with(sub)),
            "no output in {sub}/"
        );
    }
    assert!(want.contains_key("tables/csa.csv") && want.contains_key("meshes/average.glb"));
    assert!(temporaries(&reference).is_empty());

    // Output files are readable like ordinary files (0666 less the umask).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let plain = dir.path().join("plain");
        std::fs::write(&plain, b"x").unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        for f in [
            "tables/csa.csv",
            "meshes/average.glb",
            "stacks/average.nrrd",
            "run.json",
        ] {
            assert_eq!(mode(&reference.join(f)), mode(&plain), "{f}");
        }
    }

    // 1 thread: the same bytes.
    let one = dir.path().join("one");
    let wall1 = run_to_end(&study, &one, 1);
    let d = differences(&want, &digests(&one));
    eprintln!(
        "--threads 1: {:.1} s, {} differences",
        wall1.as_secs_f64(),
        d.len()
    );
    assert!(d.is_empty(), "--threads 1 vs 2:\n{}", d.join("\n"));

    // Killed at fractions of the wall time, and when the average's entry appears.
    let mut points: Vec<(String, Option<f64>)> = [0.2, 0.4, 0.6, 0.8]
        .iter()
        .map(|&f| (format!("{:.0} %", f * 100.0), Some(f)))
        .collect();
    points.push(("average entry stored".into(), None));
    for (k, (label, fraction)) in points.iter().enumerate() {
        let out = dir.path().join(format!("kill{k}"));
        let mut child = start(&study, &out, 2);
        let t = Instant::now();
        match fraction {
            Some(f) => std::thread::sleep(wall.mul_f64(*f)),
            None => {
                while !average_entry_exists(&out) && t.elapsed() < wall * 2 {
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
        }
        let finished_first = child.try_wait().unwrap().is_some();
        child.kill().unwrap();
        child.wait().unwrap();
        let killed_at = t.elapsed();
        // Whatever the killed run left in the compared folders is whole.
        let partial = digests(&out);
        let torn: Vec<String> = partial
            .iter()
            .filter(|(k, v)| want.get(*k).is_some_and(|w| w != *v))
            .map(|(k, _)| k.clone())
            .collect();
        let left = temporaries(&out).len();
        let restart = run_to_end(&study, &out, 2);
        let d = differences(&want, &digests(&out));
        let temps = temporaries(&out);
        eprintln!(
            "kill at {label}: SIGKILL after {:.1} s{}, {} of {} outputs already there \
             ({} torn), {left} temporaries left; restart {:.1} s; {} differences, \
             {} temporaries after",
            killed_at.as_secs_f64(),
            if finished_first {
                " (had already finished)"
            } else {
                ""
            },
            partial.len(),
            want.len(),
            torn.len(),
            restart.as_secs_f64(),
            d.len(),
            temps.len()
        );
        assert!(torn.is_empty(), "{label}: half-written outputs {torn:?}");
        assert!(d.is_empty(), "{label}: restart differs:\n{}", d.join("\n"));
        assert!(temps.is_empty(), "{label}: temporaries left {temps:?}");
        let _ = std::fs::remove_dir_all(&out);
    }
}
