//! Reader robustness: random byte mutations and truncations of valid NRRD,
//! NIfTI, STL, OBJ, PLY, glTF, landmark and study files are fed to the
//! readers. Every case must return (Ok or a clear error): no panic, no hang
//! (each case runs on its own thread with a deadline), and no allocation
//! beyond a budget (a counting global allocator tracks the reader thread's
//! peak heap use).
//!
//! Cases per format: `RHINOMORPH_FUZZ_CASES` (or `PROPTEST_CASES`), default
//! 2000. Crashing inputs found here are kept under `tests/regressions/`
//! (replayed by `regressions_replay`); a new one is also written to
//! `target/robustness-crashes/` when it is found.

mod common;

use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence};
use rhinomorph::io::ReadLimits;
use rhinomorph::io::mesh::{MeshReadOptions, gltf, ply, read_mesh, stl};
use rhinomorph::mesh::Units;
use rhinomorph::volume::Raster;
use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

// ------------------------------------------------------------ allocation budget

/// Heap budget of one reader call (bytes). The inputs are a few kB and the
/// limits below cap what a header may claim at 2^20 samples.
const BUDGET: usize = 64 << 20;

#[path = "common/heap.rs"]
mod heap;

// Refuse outright what could never fit the budget.
#[global_allocator]
static ALLOC: heap::Counting<{ 16 * BUDGET }> = heap::Counting;

// ------------------------------------------------------------ formats

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Nrrd,
    Nifti,
    Stl,
    Obj,
    Ply,
    Gltf,
    Markups,
    Study,
}

fn limits() -> ReadLimits {
    ReadLimits {
        max_voxels: 1 << 20,
        max_header_bytes: 1 << 16,
    }
}

/// Runs the reader for `path`'s type; returns whether it succeeded.
fn read_any(path: &Path) -> bool {
    let name = path
        .file_name()
        .unwrap()
        .to_string_lossy()
        .to_ascii_lowercase();
    if name.ends_with(".nrrd") || name.ends_with(".nhdr") {
        rhinomorph::io::nrrd::read(path, &limits()).is_ok()
    } else if name.ends_with(".nii") || name.ends_with(".nii.gz") {
        rhinomorph::io::nifti::read(path, &limits()).is_ok()
    } else if name.ends_with(".pbm") {
        rhinomorph::io::pbm::read(path, &limits()).is_ok()
    } else if name.ends_with(".toml") {
        rhinomorph::study::Study::from_file(path).is_ok()
    } else if name.ends_with(".json") || name.ends_with(".fcsv") || name.ends_with(".csv") {
        rhinomorph::io::landmarks::read_landmarks(path).is_ok()
    } else {
        // Meshes: metres allowed so that the units rule does not hide parsing.
        let o = MeshReadOptions {
            units: Some(Units::Mm),
            limits: limits(),
        };
        read_mesh(path, &o).is_ok()
    }
}

struct Outcome {
    ok: bool,
    peak: usize,
}

/// Reads `path` on a fresh thread with a deadline, tracking its heap peak.
fn guarded_read(path: &Path) -> Result<Outcome, String> {
    let (tx, rx) = mpsc::channel();
    let p = path.to_path_buf();
    std::thread::spawn(move || {
        let (r, peak) = heap::tracked(|| std::panic::catch_unwind(|| read_any(&p)));
        let _ = tx.send(r.map(|ok| Outcome { ok, peak }).map_err(|e| {
            e.downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".into())
        }));
    });
    match rx.recv_timeout(Duration::from_secs(20)) {
        Ok(Ok(o)) => Ok(o),
        Ok(Err(msg)) => Err(format!("panicked: {msg}")),
        Err(mpsc::RecvTimeoutError::Timeout) => Err("hung (no answer in 20 s)".into()),
        Err(mpsc::RecvTimeoutError::Disconnected) => Err("reader thread died".into()),
    }
}

// ------------------------------------------------------------ seed files

/// (file name, bytes) seeds of one format.
fn seeds(format: Format, dir: &Path) -> Vec<(&'static str, Vec<u8>)> {
    let (v, f) = common::cuboid(10.0, 20.0, 30.0, [0.0; 3]);
    match format {
        Format::Nrrd => {
            let r = Raster::Volume(common::small_volume());
            let gz = rhinomorph::io::nrrd::encode(&r, &Default::default()).unwrap();
            let raw = rhinomorph::io::nrrd::encode(
                &r,
                &rhinomorph::io::nrrd::WriteOptions {
                    raw: true,
                    ..Default::default()
                },
            )
            .unwrap();
            let ascii = b"NRRD0004\ntype: short\ndimension: 3\nspace: right-anterior-superior\n\
                sizes: 2 2 2\nspace directions: (1,0,0) (0,1.5,0) (0,0,2)\nkinds: domain domain domain\n\
                space origin: (1,2,3)\nencoding: ascii\n\n1 2 3 4\n5 6 7 8\n"
                .to_vec();
            vec![("case.nrrd", gz), ("case.nrrd", raw), ("case.nrrd", ascii)]
        }
        Format::Nifti => {
            let vol = common::small_volume();
            let mut out = Vec::new();
            for name in ["seed.nii", "seed.nii.gz"] {
                let p = dir.join(name);
                rhinomorph::io::nifti::write(&p, &vol).unwrap();
                out.push(if name.ends_with(".gz") {
                    ("case.nii.gz", std::fs::read(&p).unwrap())
                } else {
                    ("case.nii", std::fs::read(&p).unwrap())
                });
            }
            out
        }
        Format::Stl => vec![
            ("case.stl", stl::encode_binary(&v, &f)),
            (
                "case.stl",
                stl::encode_ascii("box", &v, &f[..4]).into_bytes(),
            ),
        ],
        Format::Obj => {
            let mut s = String::from("o box\nv 0 0 0\nv 10 0 0\nv 10 20 0\nv 0 20 0\n");
            s += "v 0 0 30\nv 10 0 30\nv 10 20 30\nv 0 20 30\nvn 0 0 1\nvt 0.5 0.5\n";
            s += "g a\nf 1/1/1 4/1/1 3/1/1 2/1/1\nf 1 2 6 5\nf 1 5 8 4\ng b\nf -4 -3 -2 -1\nf 3 4 8 7\nf 2 3 7 6\nl 1 2\n";
            vec![("case.obj", s.into_bytes())]
        }
        Format::Ply => vec![
            ("case.ply", ply::encode(&v, &f[..6], false)),
            ("case.ply", ply::encode(&v, &f[..6], true)),
        ],
        Format::Gltf => vec![
            ("case.glb", gltf::encode(&v, &f, true, None).0),
            ("case.gltf", gltf::encode(&v[..4], &f[..2], false, None).0),
        ],
        Format::Markups => {
            let set = rhinomorph::io::landmarks::LandmarkSet {
                subject: Some("P1".into()),
                landmarks: vec![rhinomorph::io::landmarks::Landmark {
                    name: "AMS".into(),
                    position: rhinomorph::frame::LpsPoint::new(1.5, -2.0, 3.25),
                }],
                undefined: vec!["PNS".into()],
            };
            let mrk = rhinomorph::io::landmarks::encode_markups_json(&set)
                .replace("\"LPS\"", "\"RAS\"")
                .into_bytes();
            let fcsv = b"# Markups fiducial file version = 4.11\n# CoordinateSystem = LPS\n\
                # columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n\
                vtkMRMLMarkupsFiducialNode_0,10.5,-20.25,30,0,0,0,1,1,1,0,AMS,,\n"
                .to_vec();
            let csv = rhinomorph::io::landmarks::encode_csv(&[set]);
            vec![
                ("case.mrk.json", mrk),
                ("case.fcsv", fcsv),
                ("case.csv", csv),
            ]
        }
        Format::Study => {
            std::fs::create_dir_all(dir.join("data")).unwrap();
            std::fs::write(dir.join("data/P001_seg.nrrd"), b"x").unwrap();
            std::fs::write(dir.join("data/P001.fcsv"), b"x").unwrap();
            std::fs::write(dir.join("groups.csv"), b"subject,group\nP001,a\nP2,b\n").unwrap();
            let toml = "name = \"s\"\nseed = 7\ngroups = \"groups.csv\"\n[input]\nkind = \"labels\"\n\
                labels = [3, 4, 5]\n[[subjects]]\nfile = \"data/P001_seg.nrrd\"\n\
                landmarks = \"data/P001.fcsv\"\ncovariates = { sex = \"F\", age = 40 }\n\
                [[subjects]]\nid = \"P2\"\nfiles = [\"data/P001_seg.nrrd\"]\n[prep]\nopening_radius_mm = 9.5\n\
                [register]\nlambdas = [0.1, 1]\n[shape]\ncompat = \"geomorph\"\nformula = \"shape ~ group\"\n";
            vec![("case.toml", toml.as_bytes().to_vec())]
        }
    }
}

// ------------------------------------------------------------ mutations

const TOKENS: &[&str] = &[
    "0",
    "-1",
    "1",
    "2",
    "3",
    "255",
    "65535",
    "65536",
    "2147483647",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999999",
    "1e308",
    "-1e308",
    "1e-320",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "\n",
    "\r\n",
    " ",
    "\t",
    "\0",
    "{",
    "}",
    "[",
    "]",
    "(",
    ")",
    "\"",
    ",",
    "=",
    ":",
    "#",
    ";",
    "solid ",
    "endsolid",
    "facet normal 0 0 0",
    "vertex 1 2 3",
    "element vertex 1000000\n",
    "property float x\n",
    "property list uchar int vertex_indices\n",
    "f 0 0 0\n",
    "f -9 1 2\n",
    "v 1 2 3\n",
    "sizes: 1000000 1000000 1000000\n",
    "encoding: gzip\n",
    "dimension: 9\n",
    "data file: LIST\n",
    "space directions: none (0,0,0) (nan,0,0)\n",
    "\"byteStride\":1,",
    "\"count\":4294967295,",
    "\"byteOffset\":4294967290,",
    "\"uri\":\"../x.bin\",",
    "\u{feff}",
    "\u{1F600}",
    "[[subjects]]\n",
    "labels = [1,2]\n",
    "kind = \"ct\"\n",
    "x = 1\n",
];

#[derive(Debug, Clone)]
enum Mutation {
    Flip(prop::sample::Index, u8),
    Set(prop::sample::Index, u8),
    U32(prop::sample::Index, u32),
    Insert(prop::sample::Index, Vec<u8>),
    Token(prop::sample::Index, prop::sample::Index, bool),
    Delete(prop::sample::Index, usize),
    Duplicate(prop::sample::Index, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let idx = any::<prop::sample::Index>;
    prop_oneof![
        (idx(), 0u8..8).prop_map(|(i, b)| Mutation::Flip(i, b)),
        (idx(), any::<u8>()).prop_map(|(i, b)| Mutation::Set(i, b)),
        (
            idx(),
            prop_oneof![
                Just(0u32),
                Just(1),
                Just(u32::MAX),
                Just(0x7fff_ffff),
                Just(0x8000_0000),
                Just(65536),
                Just(1 << 20),
                any::<u32>()
            ]
        )
            .prop_map(|(i, v)| Mutation::U32(i, v)),
        (idx(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, b)| Mutation::Insert(i, b)),
        (idx(), idx(), any::<bool>()).prop_map(|(i, t, r)| Mutation::Token(i, t, r)),
        (idx(), 1usize..64).prop_map(|(i, n)| Mutation::Delete(i, n)),
        (idx(), 1usize..256).prop_map(|(i, n)| Mutation::Duplicate(i, n)),
    ]
}

fn apply(mut b: Vec<u8>, muts: &[Mutation], truncate: Option<prop::sample::Index>) -> Vec<u8> {
    for m in muts {
        let n = b.len();
        let at = |i: &prop::sample::Index| if n == 0 { 0 } else { i.index(n) };
        match m {
            Mutation::Flip(i, bit) if n > 0 => b[at(i)] ^= 1 << bit,
            Mutation::Set(i, v) if n > 0 => b[at(i)] = *v,
            Mutation::U32(i, v) if n >= 4 => {
                let p = at(i).min(n - 4);
                b[p..p + 4].copy_from_slice(&v.to_le_bytes());
            }
            Mutation::Insert(i, bytes) => {
                let p = at(i);
                b.splice(p..p, bytes.iter().copied());
            }
            Mutation::Token(i, t, replace) => {
                let tok = TOKENS[t.index(TOKENS.len())].as_bytes();
                let p = at(i);
                let end = if *replace {
                    // Replace the word at p (up to the next separator).
                    let mut e = p;
                    while e < n && !b" \t\n,:=()[]{}\"".contains(&b[e]) {
                        e += 1;
                    }
                    e
                } else {
                    p
                };
                b.splice(p..end, tok.iter().copied());
            }
            Mutation::Delete(i, len) if n > 0 => {
                let p = at(i);
                b.drain(p..(p + len).min(n));
            }
            Mutation::Duplicate(i, len) if n > 0 => {
                let p = at(i);
                let chunk: Vec<u8> = b[p..(p + len).min(n)].to_vec();
                b.splice(p..p, chunk);
            }
            _ => {}
        }
    }
    if let Some(t) = truncate {
        let n = b.len();
        b.truncate(t.index(n + 1));
    }
    b
}

fn cases() -> u32 {
    std::env::var("RHINOMORPH_FUZZ_CASES")
        .or_else(|_| std::env::var("PROPTEST_CASES"))
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000)
}

fn config() -> Config {
    Config {
        cases: cases(),
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "tests/regressions/proptest-seeds.txt",
        ))),
        max_shrink_iters: 2000,
        ..Config::default()
    }
}

fn save_crash(format: Format, name: &str, bytes: &[u8]) -> PathBuf {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    bytes.hash(&mut h);
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("robustness-crashes");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("{format:?}-{:016x}-{name}", h.finish()));
    std::fs::write(&p, bytes).unwrap();
    p
}

fn fuzz(format: Format) {
    let dir = tempfile::tempdir().unwrap();
    let seeds = seeds(format, dir.path());
    // Every seed must be read successfully: mutations start from valid files.
    for (name, bytes) in &seeds {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let o = guarded_read(&p).unwrap();
        assert!(o.ok, "{format:?} seed {name} does not read");
    }
    let started = Instant::now();
    let mut runner = proptest::test_runner::TestRunner::new(config());
    let strategy = (
        0..seeds.len(),
        prop::collection::vec(mutation(), 0..6),
        prop::option::weighted(0.3, any::<prop::sample::Index>()),
    );
    let (ok, total, max_peak) = (Cell::new(0u64), Cell::new(0u64), Cell::new(0usize));
    let result = runner.run(&strategy, |(s, muts, trunc)| {
        let (name, seed) = &seeds[s];
        let bytes = apply(seed.clone(), &muts, trunc);
        let p = dir.path().join(name);
        std::fs::write(&p, &bytes).unwrap();
        match guarded_read(&p) {
            Ok(o) => {
                total.set(total.get() + 1);
                ok.set(ok.get() + u64::from(o.ok));
                max_peak.set(max_peak.get().max(o.peak));
                if o.peak > BUDGET {
                    let c = save_crash(format, name, &bytes);
                    return Err(TestCaseError::fail(format!(
                        "allocated {} bytes (budget {BUDGET}); input saved to {}",
                        o.peak,
                        c.display()
                    )));
                }
                Ok(())
            }
            Err(what) => {
                let c = save_crash(format, name, &bytes);
                Err(TestCaseError::fail(format!(
                    "{what}; input saved to {}",
                    c.display()
                )))
            }
        }
    });
    eprintln!(
        "robustness {format:?}: {} cases ({} reads incl. shrinking), {} read OK, \
         peak heap {:.2} MiB, {:.1} s",
        cases(),
        total.get(),
        ok.get(),
        max_peak.get() as f64 / (1 << 20) as f64,
        started.elapsed().as_secs_f64()
    );
    if let Err(e) = result {
        panic!("{format:?}: {e}");
    }
}

#[test]
fn fuzz_nrrd() {
    fuzz(Format::Nrrd);
}
#[test]
fn fuzz_nifti() {
    fuzz(Format::Nifti);
}
#[test]
fn fuzz_stl() {
    fuzz(Format::Stl);
}
#[test]
fn fuzz_obj() {
    fuzz(Format::Obj);
}
#[test]
fn fuzz_ply() {
    fuzz(Format::Ply);
}
#[test]
fn fuzz_gltf() {
    fuzz(Format::Gltf);
}
#[test]
fn fuzz_markups() {
    fuzz(Format::Markups);
}
#[test]
fn fuzz_study() {
    fuzz(Format::Study);
}

/// Every input that once crashed a reader, kept under `tests/regressions/`
/// (file name = the format's own extension), must now read without panic.
#[test]
fn regressions_replay() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/regressions");
    let mut n = 0;
    let dir = tempfile::tempdir().unwrap();
    for e in std::fs::read_dir(&root).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if name.ends_with(".txt") || name.ends_with(".md") {
            continue;
        }
        // Strip the `NNN-` prefix so the reader sees the real extension.
        let real = name.split_once('-').map_or(name.as_str(), |(_, r)| r);
        let q = dir.path().join(real);
        std::fs::copy(&p, &q).unwrap();
        if let Err(what) = guarded_read(&q) {
            panic!("regression {name}: {what}");
        }
        n += 1;
    }
    eprintln!("replayed {n} regression inputs");
}
