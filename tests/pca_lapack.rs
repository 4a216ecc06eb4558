//! With `--features lapack` the PCA's eigen-decomposition runs on the system
//! LAPACK (OpenBLAS `dsyevd`); it must agree with the default pure-Rust
//! solver (nalgebra `SymmetricEigen`) to 1e-10: eigenvalues (relative),
//! sign-normalised loadings and scores (absolute), on plethodon (n = 40 >
//! p·k = 24: the covariance route) and on a nasal configuration (n = 20 <
//! p·k: the Gram route). CI runs it once (`.ci/steps/lapack.sh`).
#![cfg(feature = "lapack")]

mod common;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rhinomorph::shape::Config;
use rhinomorph::shape::data::{self, Sliders};
use rhinomorph::shape::gpa::{self, GpaParams};
use rhinomorph::shape::nasal::{NasalParams, RegisteredPoint, TemplatePoint, nasal_configurations};
use rhinomorph::shape::pca::{Eigen, PcaParams, pca_with};
use std::collections::BTreeMap;

/// Largest differences (eigenvalues relative, loadings, scores) of the two solvers.
fn compare(coords: &[Config]) -> (usize, [f64; 3]) {
    let a = pca_with(coords, &PcaParams::default(), Eigen::Native).unwrap();
    let b = pca_with(coords, &PcaParams::default(), Eigen::Lapack).unwrap();
    assert_eq!(a.components(), b.components());
    let ev = a
        .eigenvalues
        .iter()
        .zip(&b.eigenvalues)
        .map(|(x, y)| (x - y).abs() / a.eigenvalues[0])
        .fold(0.0, f64::max);
    let ld = (&a.loadings - &b.loadings).amax();
    let sc = (&a.scores - &b.scores).amax();
    (a.components(), [ev, ld, sc])
}

#[test]
fn plethodon_pca_agrees_with_the_pure_rust_solver() {
    let Some(p) = common::shared("reference-data/geomorph/plethodon_landmarks.csv") else {
        return;
    };
    let set = data::read_landmarks(&p).unwrap();
    let r = gpa::gpa(&set, &Sliders::default(), &GpaParams::default()).unwrap();
    let (m, [ev, ld, sc]) = compare(&r.coords);
    eprintln!(
        "plethodon: {m} PCs, max diff eigenvalues {ev:.1e} (relative), loadings {ld:.1e}, scores {sc:.1e}"
    );
    assert_eq!(m, 20);
    assert!(ev < 1e-10 && ld < 1e-10 && sc < 1e-10, "{ev} {ld} {sc}");
}

#[test]
fn nasal_configuration_pca_agrees_with_the_pure_rust_solver() {
    // 30 slices of a symmetric 18-point template (two arcs and two midline
    // points), 20 subjects with independent point noise and a width mode
    let mut template = Vec::new();
    for j in 0..30 {
        for k in 0..18 {
            let (side, x, z) = match k {
                0..8 => (
                    "right",
                    -(3.0 + 2.0 * (k as f64 * 0.4).sin()),
                    k as f64 * 2.0 - 8.0,
                ),
                8..16 => (
                    "left",
                    3.0 + 2.0 * ((k - 8) as f64 * 0.4).sin(),
                    (k - 8) as f64 * 2.0 - 8.0,
                ),
                16 => ("common", 0.0, -10.0),
                _ => ("common", 0.0, 10.0),
            };
            let slides = matches!(k, 1..7 | 9..15);
            template.push(TemplatePoint {
                y_mm: j as f64 * 2.0,
                point: k + 1,
                side: side.into(),
                passage: "common".into(),
                x,
                z,
                before: slides.then_some(k),
                after: slides.then_some(k + 2),
            });
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut reg = Vec::new();
    let mut d = BTreeMap::new();
    for i in 0..20 {
        let s = format!("S{i:02}");
        let w = 1.0 + 0.1 * (rng.random::<f64>() - 0.5);
        for t in &template {
            reg.push(RegisteredPoint {
                subject: s.clone(),
                y_mm: t.y_mm,
                point: t.point,
                x: t.x * w + 0.2 * (rng.random::<f64>() - 0.5),
                z: t.z + 0.2 * (rng.random::<f64>() - 0.5),
            });
        }
        d.insert(s, 55.0 + 10.0 * rng.random::<f64>());
    }
    let n = nasal_configurations(&template, &reg, &d, &NasalParams::default()).unwrap();
    let r = gpa::gpa(&n.set, &n.sliders, &GpaParams::default()).unwrap();
    let (m, [ev, ld, sc]) = compare(&r.coords);
    eprintln!(
        "nasal: {m} PCs, max diff eigenvalues {ev:.1e} (relative), loadings {ld:.1e}, scores {sc:.1e}"
    );
    assert_eq!(m, 19);
    assert!(ev < 1e-10 && ld < 1e-10 && sc < 1e-10, "{ev} {ld} {sc}");
}
