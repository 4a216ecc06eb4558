//! Benchmarks of the shape engine on synthetic data (seeded): GPA with
//! bending-energy sliding for 50 specimens × 500 semilandmarks (2-D), and the
//! PCA of the aligned coordinates (n = 50 ≪ p·k = 1000: Gram route).
//!
//! Run with `cargo bench --bench shape -- --noplot` (or, reusing the release
//! build, `cargo test --release --bench shape -- --bench --noplot`); criterion's
//! own plots need system fonts.

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rhinomorph::shape::data::{LandmarkSet, Slider, Sliders};
use rhinomorph::shape::{Config, GpaParams, PcaParams, gpa, pca};
use std::hint::black_box;

const N: usize = 50;
const P: usize = 500;

/// Closed outlines: a wobbly ellipse with 4 fixed landmarks (every 125th
/// point) and 496 curve sliders, randomly rotated, scaled, shifted and jittered.
fn synthetic() -> (LandmarkSet, Sliders) {
    let mut rng = ChaCha8Rng::seed_from_u64(2016);
    let mut configs = Vec::with_capacity(N);
    for _ in 0..N {
        let a: f64 = rng.random::<f64>() * 6.0;
        let s = 10.0 + 5.0 * rng.random::<f64>();
        let wob = 0.1 * (rng.random::<f64>() - 0.5);
        let phase = 0.05 * (rng.random::<f64>() - 0.5);
        configs.push(Config::from_fn(P, 2, |i, d| {
            let t = std::f64::consts::TAU * (i as f64 / P as f64 + phase);
            let r = 1.0 + wob * (3.0 * t).cos();
            let (x, y) = (2.0 * r * t.cos(), r * t.sin());
            let (xr, yr) = (x * a.cos() - y * a.sin(), x * a.sin() + y * a.cos());
            s * [xr, yr][d] + [3.0, -1.0][d]
        }));
    }
    let names: Vec<String> = (1..=N).map(|i| i.to_string()).collect();
    let set = LandmarkSet::new(names.clone(), names, configs).unwrap();
    let curves = (0..P)
        .filter(|i| i % 125 != 0)
        .map(|i| Slider {
            before: (i + P - 1) % P,
            slide: i,
            after: (i + 1) % P,
        })
        .collect();
    (
        set,
        Sliders {
            curves,
            surfaces: vec![],
        },
    )
}

fn benches(c: &mut Criterion) {
    let (set, sliders) = synthetic();
    let mut g = c.benchmark_group("shape");
    g.sample_size(10);
    // geomorph-compatible BE sliding, 2 sliding passes (max.iter = 3)
    let params = GpaParams {
        max_iter: 3,
        ..GpaParams::geomorph()
    };
    g.bench_function("gpa_be_sliding_50x500_2d_2passes", |b| {
        b.iter(|| gpa::gpa(black_box(&set), &sliders, &params).unwrap())
    });
    let aligned = gpa::gpa(&set, &Sliders::default(), &GpaParams::default()).unwrap();
    g.bench_function("gpa_fixed_50x500_2d_converged", |b| {
        b.iter(|| gpa::gpa(black_box(&set), &Sliders::default(), &GpaParams::default()).unwrap())
    });
    g.bench_function("pca_50x1000", |b| {
        b.iter(|| pca::pca(black_box(&aligned.coords), &PcaParams::default()).unwrap())
    });
    g.finish();
}

criterion_group!(shape, benches);
criterion_main!(shape);
