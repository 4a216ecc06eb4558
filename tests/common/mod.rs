//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// The `../shared` folder beside the repository (or `$RHINOMORPH_SHARED`).
pub fn shared_root() -> PathBuf {
    match std::env::var_os("RHINOMORPH_SHARED") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"),
    }
}

/// A path under `../shared`, or `None` (with a printed reason) when it is
/// absent. Under CI (`CI=true`) absent data is a test failure, not a skip.
pub fn shared(rel: &str) -> Option<PathBuf> {
    let p = shared_root().join(rel);
    if p.exists() {
        return Some(p);
    }
    if std::env::var("CI").is_ok_and(|v| v == "true" || v == "1") {
        panic!(
            "CI=true but the shared test data {} is missing",
            p.display()
        );
    }
    eprintln!("SKIPPED: shared test data {} is absent", p.display());
    None
}

/// The NasalSeg label maps (`*_seg.nrrd`) in `dir`, sorted by name.
pub fn label_files(dir: &std::path::Path) -> Vec<PathBuf> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with("_seg.nrrd"))
        .collect();
    files.sort();
    files
}

/// The built `rhinomorph` binary (integration tests run it as a user would).
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_rhinomorph"))
}

/// The warnings a run wrote to `out/run.json`.
pub fn run_warnings(out: &std::path::Path) -> Vec<String> {
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    run["warnings"]
        .as_array()
        .expect("run.json lists the warnings")
        .iter()
        .filter_map(|w| w.as_str().map(String::from))
        .collect()
}

/// `n` phantom subjects S001… (seed 5, 1 × 1 × 2 mm voxels) in `dir/data`
/// (returned), their parameters in `dir/phantom.toml`.
pub fn phantom(dir: &std::path::Path, n: usize) -> PathBuf {
    let data = dir.join("data");
    std::fs::write(dir.join("phantom.toml"), "spacing_mm = [1.0, 1.0, 2.0]\n").unwrap();
    let st = bin()
        .args([
            "-q",
            "phantom",
            "--n",
            &n.to_string(),
            "--seed",
            "5",
            "--params",
        ])
        .arg(dir.join("phantom.toml"))
        .arg("--out")
        .arg(&data)
        .status()
        .unwrap();
    assert!(st.success());
    data
}

/// A small synthetic study in `dir`: 4 phantom subjects S001–S004 (seed 5,
/// 1 × 1 × 2 mm voxels) in `dir/data`, coarse slices (3 mm, 0.5 mm
/// pixels), one λ and a coarse surface; the study file `dir/NAME.toml`.
pub fn small_phantom_study(dir: &std::path::Path, name: &str) -> PathBuf {
    phantom(dir, 4);
    let mut toml = format!(
        "name = \"{name}\"\nseed = 3\n[input]\nkind = \"labels\"\n\
         [register]\nlambda = 10.0\nlambdas = [10.0]\n\
         [slice]\nspacing_mm = 3.0\npixel_mm = 0.5\n[surface]\nfield_step = 2\n",
    );
    for id in ["S001", "S002", "S003", "S004"] {
        toml += &format!("[[subjects]]\nfile = \"data/{id}_seg.nrrd\"\n");
    }
    let study = dir.join(format!("{name}.toml"));
    std::fs::write(&study, toml).unwrap();
    study
}

/// The 9 NasalSeg cases of `../shared/data/nasalseg` that have a CT.
pub const NASALSEG_CT_IDS: [&str; 9] = [
    "P001", "P016", "P029", "P044", "P059", "P074", "P092", "P105", "P119",
];

/// NasalSeg case `id` under `root` (`data/nasalseg`): its CT in HU (f32)
/// and its label map, on the same grid.
pub fn nasalseg_ct_case(
    root: &std::path::Path,
    id: &str,
) -> (
    rhinomorph::volume::Volume<f32>,
    rhinomorph::volume::Volume<i32>,
) {
    use rhinomorph::io::{self, ReadLimits};
    let ct = io::read_volume(
        root.join(format!("ct/{id}_img.nrrd")),
        &ReadLimits::default(),
    )
    .unwrap()
    .to_f32();
    let labels = io::read_volume(
        root.join(format!("labels/{id}_seg.nrrd")),
        &ReadLimits::default(),
    )
    .unwrap()
    .to_labels()
    .unwrap();
    (ct, labels)
}

/// Box [0,a]×[0,b]×[0,c] offset by `o`, outward triangles.
pub fn cuboid(a: f64, b: f64, c: f64, o: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let v = [
        [0.0, 0.0, 0.0],
        [a, 0.0, 0.0],
        [a, b, 0.0],
        [0.0, b, 0.0],
        [0.0, 0.0, c],
        [a, 0.0, c],
        [a, b, c],
        [0.0, b, c],
    ]
    .iter()
    .map(|p| [p[0] + o[0], p[1] + o[1], p[2] + o[2]])
    .collect();
    let f = vec![
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [2, 3, 7],
        [2, 7, 6],
        [1, 2, 6],
        [1, 6, 5],
        [0, 4, 7],
        [0, 7, 3],
    ];
    (v, f)
}

/// A 4 × 3 × 2 int16 volume with anisotropic spacing and an offset origin
/// (the seed of the reader robustness tests).
pub fn small_volume() -> rhinomorph::volume::AnyVolume {
    use rhinomorph::volume::{AnyVolume, Geometry, Volume};
    let g = Geometry::from_spacing([0.5, 0.75, 1.25], [-10.0, 20.0, 5.5]).unwrap();
    let samples: Vec<i16> = (0..4 * 3 * 2).map(|i| (i * 37 % 11) as i16 - 3).collect();
    AnyVolume::I16(Volume::from_file_order([4, 3, 2], samples, g).unwrap())
}
