//! Group comparisons after a Procrustes ANOVA: pairwise distances between
//! group means (RRPP `pairwise`, test type `"dist"`) and morphological
//! disparity per group (geomorph `morphol.disparity`).
//!
//! Both take the n × (p·k) matrix of Procrustes coordinates `y` and one group
//! level per row, and use the row permutations of [`super::rrpp::permutations`]
//! (permutation 0 = the observed data) — with the same seed and n, the same
//! permutations as the ANOVA's.
//!
//! **Pairwise** (Collyer & Adams 2018, RRPP 2.1 `pairwise(fit, groups)`):
//! the full model is `shape ~ group`, the null model `shape ~ 1`. In
//! permutation b the null model's residuals are permuted,
//! `Y*_b = Ŷ_null + E_null[π_b]` (for an intercept-only null: the rows of `y`
//! permuted), the full model is refitted and its least-squares means — here
//! the group means — give the distances `d_ab = ‖ȳ_a − ȳ_b‖` (the Procrustes
//! distance between the mean shapes in the tangent space). `P = #{b : d_b ≥
//! d_0} / (permutations + 1)` and `Z` is RRPP's effect size of `d`
//! ([`super::rrpp::effect_size`], Box–Cox then standardised).
//!
//! **Disparity** (Zelditch et al. 2012; geomorph 4.0.8 `morphol.disparity(f1
//! = coords ~ 1, groups = ~ group)`): the Procrustes variance of a group is
//! `Σ_{i in group} ‖r_i‖² / n_group`, with `r_i` the residuals of the model
//! `shape ~ 1` (about the grand mean, geomorph's default formula). The
//! absolute differences of Procrustes variances between groups are tested by
//! permuting the residuals among specimens (groups fixed): `P = #{b : |ΔPV|_b
//! ≥ |ΔPV|_0} / (permutations + 1)`.

use super::rrpp::{effect_size, p_value, permutations};
use nalgebra::DMatrix;

/// One pair of groups: the distance between their mean shapes.
#[derive(Debug, Clone, PartialEq)]
pub struct PairwiseRow {
    /// First level (sorted order).
    pub group_a: String,
    /// Second level.
    pub group_b: String,
    /// Observed distance between the group means (Procrustes units).
    pub distance: f64,
    /// RRPP effect size (None when the permutation distribution is degenerate).
    pub z: Option<f64>,
    /// Permutation P-value (None without permutations).
    pub p: Option<f64>,
}

/// Procrustes variance of one group.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupDisparity {
    /// The level.
    pub group: String,
    /// Specimens in the group.
    pub n: usize,
    /// Procrustes variance about the grand mean.
    pub procrustes_variance: f64,
}

/// One pair of groups: absolute difference of their Procrustes variances.
#[derive(Debug, Clone, PartialEq)]
pub struct DisparityPair {
    /// First level (sorted order).
    pub group_a: String,
    /// Second level.
    pub group_b: String,
    /// |PV_a − PV_b|.
    pub difference: f64,
    /// Permutation P-value (None without permutations).
    pub p: Option<f64>,
}

/// Result of [`disparity`].
#[derive(Debug, Clone, PartialEq)]
pub struct Disparity {
    /// Per group, in sorted level order.
    pub groups: Vec<GroupDisparity>,
    /// Every pair of groups.
    pub pairs: Vec<DisparityPair>,
}

/// Sorted distinct levels and the member rows of each.
fn members(levels: &[String]) -> (Vec<String>, Vec<Vec<usize>>) {
    let mut l: Vec<String> = levels.to_vec();
    l.sort();
    l.dedup();
    let idx = l
        .iter()
        .map(|v| (0..levels.len()).filter(|&i| &levels[i] == v).collect())
        .collect();
    (l, idx)
}

/// Mean of the rows `rows[π[i]]` for i in `group` (the data seen through the
/// permutation π).
fn permuted_mean(y: &DMatrix<f64>, perm: &[usize], group: &[usize]) -> Vec<f64> {
    let mut m = vec![0.0; y.ncols()];
    for &i in group {
        for (j, v) in m.iter_mut().enumerate() {
            *v += y[(perm[i], j)];
        }
    }
    let n = group.len() as f64;
    m.iter_mut().for_each(|v| *v /= n);
    m
}

/// Pairwise distances between group means with RRPP Z and P (see the module
/// docs). `perms` permutations, seeded; rows of `y` in the order of `levels`.
pub fn pairwise(y: &DMatrix<f64>, levels: &[String], perms: usize, seed: u64) -> Vec<PairwiseRow> {
    let (names, groups) = members(levels);
    let ps = permutations(y.nrows(), perms, seed);
    // d[pair][b]
    let g = names.len();
    let mut d: Vec<Vec<f64>> = vec![Vec::with_capacity(ps.len()); g * (g.max(1) - 1) / 2];
    for p in &ps {
        let means: Vec<Vec<f64>> = groups.iter().map(|m| permuted_mean(y, p, m)).collect();
        let mut k = 0;
        for a in 0..g {
            for b in (a + 1)..g {
                let dist = means[a]
                    .iter()
                    .zip(&means[b])
                    .map(|(u, v)| (u - v).powi(2))
                    .sum::<f64>()
                    .sqrt();
                d[k].push(dist);
                k += 1;
            }
        }
    }
    let mut out = Vec::new();
    let mut k = 0;
    for a in 0..g {
        for b in (a + 1)..g {
            let s = &d[k];
            out.push(PairwiseRow {
                group_a: names[a].clone(),
                group_b: names[b].clone(),
                distance: s[0],
                z: if perms > 0 { effect_size(s) } else { None },
                p: (perms > 0).then(|| p_value(s)),
            });
            k += 1;
        }
    }
    out
}

/// Morphological disparity per group and pairwise tests (see the module docs).
pub fn disparity(y: &DMatrix<f64>, levels: &[String], perms: usize, seed: u64) -> Disparity {
    let (names, groups) = members(levels);
    let n = y.nrows();
    let mean = y.row_mean();
    // squared norm of every residual row about the grand mean
    let r2: Vec<f64> = (0..n).map(|i| (y.row(i) - &mean).norm_squared()).collect();
    let pv = |perm: &[usize]| -> Vec<f64> {
        groups
            .iter()
            .map(|m| m.iter().map(|&i| r2[perm[i]]).sum::<f64>() / m.len() as f64)
            .collect()
    };
    let ps = permutations(n, perms, seed);
    let all: Vec<Vec<f64>> = ps.iter().map(|p| pv(p)).collect();
    let observed = &all[0];
    let g = names.len();
    let mut pairs = Vec::new();
    for a in 0..g {
        for b in (a + 1)..g {
            let s: Vec<f64> = all.iter().map(|v| (v[a] - v[b]).abs()).collect();
            pairs.push(DisparityPair {
                group_a: names[a].clone(),
                group_b: names[b].clone(),
                difference: s[0],
                p: (perms > 0).then(|| p_value(&s)),
            });
        }
    }
    Disparity {
        groups: names
            .iter()
            .zip(&groups)
            .zip(observed)
            .map(|((name, m), &v)| GroupDisparity {
                group: name.clone(),
                n: m.len(),
                procrustes_variance: v,
            })
            .collect(),
        pairs,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lv(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn pairwise_distance_is_the_distance_between_group_means() {
        // 1-D: group a = {0, 2} (mean 1), b = {5, 7} (mean 6), c = {1, 1} (mean 1)
        let y = DMatrix::from_column_slice(6, 1, &[0., 2., 5., 7., 1., 1.]);
        let r = pairwise(&y, &lv(&["a", "a", "b", "b", "c", "c"]), 0, 1);
        assert_eq!(r.len(), 3);
        assert_eq!((r[0].group_a.as_str(), r[0].group_b.as_str()), ("a", "b"));
        assert!((r[0].distance - 5.0).abs() < 1e-12);
        assert!(r[1].distance.abs() < 1e-12); // a–c
        assert!((r[2].distance - 5.0).abs() < 1e-12); // b–c
        assert!(r[0].p.is_none());
    }

    #[test]
    fn separated_groups_are_significant_and_identical_ones_are_not() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let n = 30;
        let y = DMatrix::from_fn(n, 4, |i, _| {
            rng.random_range(-1.0..1.0) + if i < 10 { 3.0 } else { 0.0 }
        });
        let levels: Vec<String> = (0..n)
            .map(|i| ["a", "b", "c"][i / 10].to_string())
            .collect();
        let r = pairwise(&y, &levels, 199, 7);
        // a differs from b and c; b and c are the same population
        assert!(r[0].p.unwrap() <= 0.01 && r[1].p.unwrap() <= 0.01, "{r:?}");
        assert!(r[2].p.unwrap() > 0.05, "{r:?}");
        assert!(r[0].z.unwrap() > 3.0);
        // same seed, same answer
        assert_eq!(r, pairwise(&y, &levels, 199, 7));
    }

    #[test]
    fn disparity_is_the_mean_squared_residual_per_group() {
        // grand mean 0: a = {-1, 1} → PV 1; b = {-3, 3} → PV 9
        let y = DMatrix::from_column_slice(4, 1, &[-1., 1., -3., 3.]);
        let d = disparity(&y, &lv(&["a", "a", "b", "b"]), 0, 1);
        assert!((d.groups[0].procrustes_variance - 1.0).abs() < 1e-12);
        assert!((d.groups[1].procrustes_variance - 9.0).abs() < 1e-12);
        assert!((d.pairs[0].difference - 8.0).abs() < 1e-12);
        // a spread group vs a tight group, many specimens: significant
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let y = DMatrix::from_fn(40, 3, |i, _| {
            rng.random_range(-1.0..1.0) * if i < 20 { 3.0 } else { 1.0 }
        });
        let levels: Vec<String> = (0..40).map(|i| (i / 20).to_string()).collect();
        let d = disparity(&y, &levels, 199, 2);
        assert!(d.pairs[0].p.unwrap() <= 0.01, "{d:?}");
    }
}
