//! Residual randomisation in a permutation procedure (RRPP; Collyer, Sekora
//! & Adams 2015; R package RRPP `lm.rrpp`, as geomorph `procD.lm` uses it)
//! for the sequential (type I) Procrustes ANOVA of [`super::anova`].
//!
//! For term `j`, the reduced model holds the intercept and the terms before
//! it. In permutation `b` (b = 0 is the identity, the observed data) the
//! reduced model's residuals are permuted by rows and added to its fitted
//! values, `Y*ⱼ = Ŷ_red + E_red[π_b]`, with the **same** row permutation
//! `π_b` for every term. Then `SSⱼ = ‖Q_jᵀ Y*ⱼ‖²` (the term's orthonormal
//! block), `RSSⱼ = ‖Y*ⱼ‖² − ‖Q_allᵀ Y*ⱼ‖²` (the residual SS of the complete
//! model fitted to that term's permuted data) and
//! `Fⱼ = (SSⱼ / dfⱼ) / (RSSⱼ / df_resid)`.
//!
//! - **P** = #{b : F_b ≥ F_0} / (permutations + 1), the observed counted
//!   among them.
//! - **Z** (RRPP's `effect.size`): the F values are Box–Cox transformed with
//!   the λ that maximises the Box–Cox profile log-likelihood of the random F
//!   (observed excluded; values scaled by their geometric mean; λ searched on
//!   [−5, 5] by golden-section/parabolic search to 1e-5; λ = 0 — the log —
//!   when |λ| < 0.001), and `Z = (t_0 − mean t) / sd t` over all values,
//!   observed included, population sd.
//!
//! Every statistic is a squared norm of a linear combination of the rows of
//! `Y`, so when `Y` has more columns than rows it is replaced by the n × n
//! matrix `Rᵀ` of the QR decomposition `Yᵀ = Q R` (`‖A Y‖ = ‖A Rᵀ‖` for any
//! A): the same SS with n instead of p·k columns.
//!
//! Permutations are Fisher–Yates shuffles from a ChaCha8 stream seeded by
//! `seed`, so runs are reproducible; they are not R's Mersenne-Twister
//! stream, so P and Z agree with geomorph's in distribution, not digit for
//! digit.

use super::anova::{Design, block_ss};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Fitted values of `y` on the orthonormal columns `q`.
fn fitted(y: &DMatrix<f64>, q: &[&DVector<f64>]) -> DMatrix<f64> {
    let mut f = DMatrix::zeros(y.nrows(), y.ncols());
    for c in q {
        let coef = y.tr_mul(c); // p × 1
        f += *c * coef.transpose();
    }
    f
}

/// The row permutations: index 0 is the identity.
pub fn permutations(n: usize, count: usize, seed: u64) -> Vec<Vec<usize>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = vec![(0..n).collect::<Vec<_>>()];
    for _ in 0..count {
        let mut p: Vec<usize> = (0..n).collect();
        p.shuffle(&mut rng);
        out.push(p);
    }
    out
}

/// F of every term in every permutation: `f[b][j]`.
pub fn permuted_f(y: &DMatrix<f64>, d: &Design, perms: &[Vec<usize>]) -> Vec<Vec<f64>> {
    let df_res = d.df_residual(y.nrows()) as f64;
    permuted_ss(y, d, perms)
        .into_iter()
        .map(|row| {
            row.into_iter()
                .enumerate()
                .map(|(j, (ss, rss))| (ss / d.df(j) as f64) / (rss.max(0.0) / df_res))
                .collect()
        })
        .collect()
}

/// The term's SS and the complete model's residual SS of every term in
/// every permutation, `ss[b][j] = (SSⱼ, RSSⱼ)`, each computed on that
/// term's RRPP data `Y*ⱼ` (see the module docs). For F ratios against
/// another term's mean square (RRPP `anova(..., error = ...)`), divide by
/// that term's SS of the same permutation.
pub fn permuted_ss(y: &DMatrix<f64>, d: &Design, perms: &[Vec<usize>]) -> Vec<Vec<(f64, f64)>> {
    let reduced;
    let y = if y.ncols() > y.nrows() {
        reduced = y.transpose().qr().r().transpose();
        &reduced
    } else {
        y
    };
    let terms = d.labels.len();
    // Reduced-model fits and residuals per term.
    let red: Vec<(DMatrix<f64>, DMatrix<f64>)> = (0..terms)
        .map(|j| {
            let q: Vec<&DVector<f64>> = d.blocks[..=j].iter().flatten().collect();
            let f = fitted(y, &q);
            let e = y - &f;
            (f, e)
        })
        .collect();
    let all: Vec<DVector<f64>> = d.blocks.iter().flatten().cloned().collect();
    perms
        .par_iter()
        .map(|p| {
            (0..terms)
                .map(|j| {
                    let (f, e) = &red[j];
                    let mut ys = f.clone();
                    for (r, &src) in p.iter().enumerate() {
                        let mut row = ys.row_mut(r);
                        row += e.row(src);
                    }
                    let ss = block_ss(&ys, &d.blocks[j + 1]);
                    let rss = ys.norm_squared() - block_ss(&ys, &all);
                    (ss, rss)
                })
                .collect()
        })
        .collect()
}

/// Box–Cox profile log-likelihood of `y` (already scaled by its geometric mean).
fn boxcox_llik(logy: &[f64], lambda: f64) -> f64 {
    let n = logy.len() as f64;
    let z: Vec<f64> = if lambda.abs() < 1e-12 {
        logy.to_vec()
    } else {
        logy.iter()
            .map(|l| ((lambda * l).exp() - 1.0) / lambda)
            .collect()
    };
    let m = z.iter().sum::<f64>() / n;
    let s2 = z.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
    -0.5 * n * s2.ln()
}

/// The Box–Cox λ maximising the profile log-likelihood of `values` (> 0) on
/// [−5, 5] (golden-section search; the likelihood is unimodal in practice).
pub fn boxcox_lambda(values: &[f64]) -> f64 {
    let logs: Vec<f64> = values.iter().map(|v| v.ln()).collect();
    let g = logs.iter().sum::<f64>() / logs.len() as f64;
    let logy: Vec<f64> = logs.iter().map(|l| l - g).collect();
    let f = |l: f64| -boxcox_llik(&logy, l);
    let (mut a, mut b) = (-5.0f64, 5.0f64);
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > 1e-5 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    let l = 0.5 * (a + b);
    if l.abs() < 0.001 { 0.0 } else { l }
}

/// RRPP effect size of the observed `stat[0]` among `stat` (see the module docs).
pub fn effect_size(stat: &[f64]) -> Option<f64> {
    if stat.len() < 3 || stat.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return None;
    }
    let lambda = boxcox_lambda(&stat[1..]);
    let t: Vec<f64> = stat
        .iter()
        .map(|v| {
            if lambda == 0.0 {
                v.ln()
            } else {
                (v.powf(lambda) - 1.0) / lambda
            }
        })
        .collect();
    let n = t.len() as f64;
    let m = t.iter().sum::<f64>() / n;
    let sd = (t.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt();
    (sd > 0.0).then(|| (t[0] - m) / sd)
}

/// Z and P of every term from `permutations` random permutations.
pub fn rrpp(
    y: &DMatrix<f64>,
    d: &Design,
    permutations: usize,
    seed: u64,
) -> Vec<(Option<f64>, f64)> {
    let perms = self::permutations(y.nrows(), permutations, seed);
    let f = permuted_f(y, d, &perms);
    (0..d.labels.len())
        .map(|j| {
            let col: Vec<f64> = f.iter().map(|r| r[j]).collect();
            (effect_size(&col), p_value(&col))
        })
        .collect()
}

/// Permutation P-value of `stat[0]` among `stat` (the observed counted):
/// #{b : stat_b ≥ stat_0} / len, with a relative tolerance of 1e-12 for
/// ties of the observed value with itself.
pub fn p_value(stat: &[f64]) -> f64 {
    let ge = stat
        .iter()
        .filter(|v| **v >= stat[0] * (1.0 - 1e-12))
        .count();
    ge as f64 / stat.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxcox_of_lognormal_values_is_the_log() {
        // exp of a symmetric sample: the log makes it symmetric, λ ≈ 0.
        let v: Vec<f64> = (1..200)
            .map(|i| ((i as f64 - 100.0) / 30.0).exp())
            .collect();
        assert!(boxcox_lambda(&v).abs() < 0.01, "{}", boxcox_lambda(&v));
        // Squares of a normal sample far from 0: λ ≈ 0.5 brings them back.
        use rand::RngExt;
        let mut r = ChaCha8Rng::seed_from_u64(5);
        let v: Vec<f64> = (0..4000)
            .map(|_| {
                let (u1, u2): (f64, f64) = (r.random_range(1e-12..1.0), r.random());
                let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                (20.0 + z).powi(2)
            })
            .collect();
        assert!(
            (boxcox_lambda(&v) - 0.5).abs() < 0.3,
            "{}",
            boxcox_lambda(&v)
        );
    }

    #[test]
    fn the_qr_reduction_keeps_every_sum_of_squares() {
        use rand::RngExt;
        let mut r = ChaCha8Rng::seed_from_u64(2);
        let n = 8;
        let y: DMatrix<f64> = DMatrix::from_fn(n, 30, |_, _| r.random_range(-1.0..1.0));
        let small = y.transpose().qr().r().transpose();
        assert_eq!(small.shape(), (n, n));
        let a: DMatrix<f64> = DMatrix::from_fn(3, n, |_, _| r.random_range(-1.0..1.0));
        assert!(((&a * &y).norm_squared() - (&a * &small).norm_squared()).abs() < 1e-12);
    }

    #[test]
    fn permutation_zero_is_the_identity_and_seeds_repeat() {
        let a = permutations(10, 5, 3);
        assert_eq!(a[0], (0..10).collect::<Vec<_>>());
        assert_eq!(a, permutations(10, 5, 3));
        assert_ne!(a, permutations(10, 5, 4));
    }
}
