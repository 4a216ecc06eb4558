//! Calibration of the Procrustes ANOVA's RRPP P-values (issue 11,
//! acceptance): 1 000 null datasets, each tested with 99 permutations,
//! reject at α = 0.05 at a rate inside the binomial 99 % interval of 5 %
//! for 1 000 trials, [3.2 %, 6.8 %]; and a true group effect gives p < 0.01.
//!
//! Null datasets are phantom configurations: 20 specimens of 8 landmarks in
//! 2-D, an irregular octagon with independent Gaussian jitter (sd 0.05 of a
//! unit-size shape), randomly rotated, scaled and shifted, in two groups of
//! ten; each dataset goes through the converged GPA and `shape ~ group`.
//! Small configurations keep the 1 000 × 100 tests fast (about 1–2 s in
//! release on 2 cores).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use rhinomorph::shape::data::{Groups, LandmarkSet, Sliders};
use rhinomorph::shape::{Config, GpaParams, anova, formula, gpa, pca};

fn normal(r: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = r.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = r.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// One dataset; group B's landmark 1 moves by `effect` along x.
fn dataset(seed: u64, effect: f64) -> (LandmarkSet, Groups) {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let base: Vec<(f64, f64)> = (0..8)
        .map(|i| {
            let t = std::f64::consts::TAU * i as f64 / 8.0;
            let rad = 1.0 + 0.2 * ((3 * i) % 5) as f64 / 5.0;
            (rad * t.cos(), rad * t.sin())
        })
        .collect();
    let n = 20;
    let mut configs = Vec::with_capacity(n);
    let mut rows = std::collections::HashMap::new();
    let names: Vec<String> = (1..=n).map(|i| format!("S{i:02}")).collect();
    for (i, name) in names.iter().enumerate() {
        let group = if i < n / 2 { "A" } else { "B" };
        let a = r.random::<f64>() * std::f64::consts::TAU;
        let s = 5.0 + 5.0 * r.random::<f64>();
        let (tx, ty) = (normal(&mut r), normal(&mut r));
        let mut c = Config::zeros(8, 2);
        for (k, &(x, y)) in base.iter().enumerate() {
            let mut x = x + 0.15 * normal(&mut r);
            let y = y + 0.15 * normal(&mut r);
            if k == 1 && group == "B" {
                x += effect;
            }
            c[(k, 0)] = s * (x * a.cos() - y * a.sin()) + tx;
            c[(k, 1)] = s * (x * a.sin() + y * a.cos()) + ty;
        }
        configs.push(c);
        rows.insert(name.clone(), vec![group.to_string()]);
    }
    (
        LandmarkSet::new(names.clone(), names, configs).unwrap(),
        Groups {
            columns: vec!["group".into()],
            rows,
        },
    )
}

fn p_value(seed: u64, effect: f64, permutations: usize) -> f64 {
    let (set, groups) = dataset(seed, effect);
    let g = gpa::gpa(&set, &Sliders::default(), &GpaParams::default()).unwrap();
    let f = formula::parse("shape ~ group").unwrap();
    let rows = anova::anova_type1(
        &pca::two_d_array(&g.coords),
        &f,
        &groups,
        &set.specimens,
        &set.names,
        permutations,
        seed ^ 0x5eed,
    )
    .unwrap();
    rows[0].p.unwrap()
}

#[test]
fn null_rejection_rate_is_within_its_binomial_interval() {
    let t = std::time::Instant::now();
    let ps: Vec<f64> = (0..1000u64)
        .into_par_iter()
        .map(|s| p_value(s, 0.0, 99))
        .collect();
    let rejected = ps.iter().filter(|&&p| p <= 0.05).count();
    let rate = rejected as f64 / ps.len() as f64;
    eprintln!(
        "null rejection rate at 0.05: {rejected}/1000 = {:.1} % ({:.2} s); at 0.10: {}",
        100.0 * rate,
        t.elapsed().as_secs_f64(),
        ps.iter().filter(|&&p| p <= 0.10).count()
    );
    assert!((0.032..=0.068).contains(&rate), "rejection rate {rate}");
    // P-values of a permutation test are uniform on {1/100, …, 1}: the
    // median is near 0.5
    let mut s = ps.clone();
    s.sort_by(f64::total_cmp);
    assert!((s[500] - 0.5).abs() < 0.06, "median p {}", s[500]);
}

#[test]
fn a_true_group_effect_is_detected() {
    // landmark 1 shifted by 0.6 (4 × the jitter) in group B
    let ps: Vec<f64> = (0..10u64).map(|s| p_value(s, 0.6, 999)).collect();
    eprintln!("p under a true effect: {ps:?}");
    assert!(ps.iter().all(|&p| p < 0.01), "{ps:?}");
}

/// A symmetric 2-D object (4 left/right pairs, 3 midline points) with
/// symmetric individual variation and independent (fluctuating) jitter,
/// optionally a directional asymmetry (two left points pushed out).
fn symmetric_cohort(seed: u64, da: f64) -> LandmarkSet {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let base = [
        (-1.0, 0.0),
        (1.0, 0.0),
        (-1.5, 1.0),
        (1.5, 1.0),
        (-0.8, 2.0),
        (0.8, 2.0),
        (-0.3, 3.0),
        (0.3, 3.0),
        (0.0, -0.5),
        (0.0, 1.5),
        (0.0, 3.5),
    ];
    let n = 20;
    let configs: Vec<Config> = (0..n)
        .map(|_| {
            let mut c = Config::from_fn(11, 2, |i, d| [base[i].0, base[i].1][d]);
            for pair in 0..4 {
                let (dx, dy) = (0.05 * normal(&mut r), 0.05 * normal(&mut r));
                c[(2 * pair, 0)] -= dx;
                c[(2 * pair + 1, 0)] += dx;
                c[(2 * pair, 1)] += dy;
                c[(2 * pair + 1, 1)] += dy;
            }
            for v in c.iter_mut() {
                *v += 0.02 * normal(&mut r);
            }
            c[(2, 0)] -= da;
            c[(4, 0)] -= da;
            c
        })
        .collect();
    let names: Vec<String> = (1..=n).map(|i| format!("S{i:02}")).collect();
    LandmarkSet::new(names.clone(), names, configs).unwrap()
}

#[test]
fn directional_asymmetry_test_is_calibrated() {
    use rhinomorph::shape::symmetry::{SymmetryParams, bilat_symmetry};
    let pairs = [(0, 1), (2, 3), (4, 5), (6, 7)];
    let side_p = |seed: u64, da: f64, permutations: usize| {
        let s = bilat_symmetry(
            &symmetric_cohort(seed, da),
            &Sliders::default(),
            &pairs,
            &SymmetryParams {
                permutations,
                seed,
                ..Default::default()
            },
        )
        .unwrap();
        s.anova[1].p.unwrap()
    };
    let t = std::time::Instant::now();
    let ps: Vec<f64> = (0..1000u64)
        .into_par_iter()
        .map(|s| side_p(s, 0.0, 99))
        .collect();
    let rejected = ps.iter().filter(|&&p| p <= 0.05).count();
    eprintln!(
        "side (directional asymmetry) null rejection at 0.05: {rejected}/1000 ({:.2} s)",
        t.elapsed().as_secs_f64()
    );
    // RRPP of the side term is somewhat conservative here (residuals of
    // `ind` come in ± pairs that a free permutation separates): measured
    // 3.3 % on these 1 000 datasets, at the lower edge of the binomial 99 %
    // interval [3.2 %, 6.8 %]; the test bounds it within [1 %, 6.8 %]
    assert!((10..=68).contains(&rejected), "{rejected}/1000");
    let power: Vec<f64> = (0..10u64).map(|s| side_p(1000 + s, 0.05, 999)).collect();
    eprintln!("side P with a directional asymmetry of 0.05: {power:?}");
    assert!(power.iter().all(|&p| p < 0.01), "{power:?}");
}
