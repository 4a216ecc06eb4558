//! Benchmarks of the shape engine on synthetic data (seeded): GPA with
//! bending-energy sliding for 50 specimens × 500 semilandmarks (2-D), the
//! PCA of the aligned coordinates (n = 50 ≪ p·k = 1000: Gram route), and on
//! a synthetic nasal configuration of the real cohort's size (27 subjects,
//! 80 coronal slices of 26 control points + AMS and choana = 2 082 points in
//! 3-D, 1 920 sliding within their slices): the GPA with per-slice
//! bending-energy sliding, and the Procrustes ANOVA `shape ~ group` with 999
//! RRPP permutations.
//!
//! Run with `cargo bench --bench shape -- --noplot` (or, reusing the release
//! build, `cargo test --release --bench shape -- --bench --noplot`); criterion's
//! own plots need system fonts.

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rhinomorph::shape::data::{Groups, LandmarkSet, Slider, Sliders};
use rhinomorph::shape::nasal::{NasalParams, RegisteredPoint, TemplatePoint, nasal_configurations};
use rhinomorph::shape::{Config, GpaParams, PcaParams, anova, formula, gpa, pca};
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
            planes: vec![],
        },
    )
}

/// side, x, z, before, after.
type TemplateRow = (String, f64, f64, Option<usize>, Option<usize>);

/// A nasal-like cohort: 80 slices, each a right arc of 12 control points
/// (10 sliding), its mirror on the left and 2 midline points; subjects
/// differ by smooth random widenings and a group shift.
fn nasal() -> (LandmarkSet, Sliders, Groups) {
    let mut template = Vec::new();
    for j in 0..80 {
        let y = j as f64;
        let mut pts: Vec<TemplateRow> = Vec::new();
        for (side, sign, off) in [("right", -1.0, 0), ("left", 1.0, 12)] {
            for i in 0..12 {
                let t = std::f64::consts::PI * i as f64 / 11.0;
                let (x, z) = (sign * (3.0 + 2.0 * t.sin()), -10.0 + 20.0 * i as f64 / 11.0);
                let nb = (i > 0 && i < 11).then_some((off + i, off + i + 2));
                pts.push((side.into(), x, z, nb.map(|v| v.0), nb.map(|v| v.1)));
            }
        }
        pts.push(("common".into(), 0.0, -12.0, None, None));
        pts.push(("common".into(), 0.0, 12.0, None, None));
        for (k, (side, x, z, b, a)) in pts.into_iter().enumerate() {
            template.push(TemplatePoint {
                y_mm: y,
                point: k + 1,
                side,
                passage: "common".into(),
                x,
                z,
                before: b,
                after: a,
            });
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(27);
    let mut reg = Vec::new();
    let mut d = std::collections::BTreeMap::new();
    let mut rows = std::collections::HashMap::new();
    for s in 0..27 {
        let id = format!("P{s:03}");
        let (w, ph) = (0.5 * rng.random::<f64>(), rng.random::<f64>() * 6.0);
        let shift = if s % 2 == 0 { 0.3 } else { 0.0 };
        for t in &template {
            let widen = 1.0 + w * (t.y_mm / 15.0 + ph).sin() * 0.1;
            reg.push(RegisteredPoint {
                subject: id.clone(),
                y_mm: t.y_mm,
                point: t.point,
                x: t.x * widen + shift * t.x.signum() + 0.1 * (rng.random::<f64>() - 0.5),
                z: t.z + 0.1 * (rng.random::<f64>() - 0.5),
            });
        }
        d.insert(id.clone(), 55.0 + 10.0 * rng.random::<f64>());
        rows.insert(id, vec![(s % 2).to_string()]);
    }
    let n = nasal_configurations(&template, &reg, &d, &NasalParams::default()).unwrap();
    (
        n.set,
        n.sliders,
        Groups {
            columns: vec!["group".into()],
            rows,
        },
    )
}

fn nasal_benches(c: &mut Criterion) {
    let (set, sliders, groups) = nasal();
    let mut g = c.benchmark_group("shape_nasal");
    g.sample_size(10);
    g.bench_function("gpa_plane_sliding_27x2082_3d", |b| {
        b.iter(|| gpa::gpa(black_box(&set), &sliders, &GpaParams::default()).unwrap())
    });
    let aligned = gpa::gpa(&set, &sliders, &GpaParams::default()).unwrap();
    let y = pca::two_d_array(&aligned.coords);
    let f = formula::parse("shape ~ group").unwrap();
    g.bench_function("anova_rrpp_999_27x6246", |b| {
        b.iter(|| {
            anova::anova_type1(
                black_box(&y),
                &f,
                &groups,
                &set.specimens,
                &set.names,
                999,
                1,
            )
            .unwrap()
        })
    });
    g.finish();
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

criterion_group!(shape, benches, nasal_benches);
criterion_main!(shape);
