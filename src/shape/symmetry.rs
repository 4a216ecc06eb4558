//! Bilateral asymmetry of objects that are themselves symmetric (object
//! symmetry; Mardia, Bookstein & Moreton 2000; Klingenberg, Barluenga & Meyer
//! 2002), as geomorph 4.0.8 `bilat.symmetry(..., object.sym = TRUE)`:
//!
//! 1. every configuration is **reflected** (x → −x) and **relabelled** (the
//!    two landmarks of each left/right pair swap rows; midline landmarks,
//!    those in no pair, keep theirs), so the copy is the configuration's
//!    mirror image in the original's landmark order;
//! 2. one GPA of the 2n configurations (originals and copies; sliders slide
//!    in both);
//! 3. the **symmetric component** of individual i is the mean of its aligned
//!    original and copy, `S_i = (Y_i + Y'_i) / 2`, the **asymmetric
//!    component** is the original's deviation from it, `A_i = (Y_i − Y'_i) /
//!    2` (Procrustes units; geomorph adds the consensus to it for plotting);
//!    a perfectly symmetric configuration has `A_i = 0`;
//! 4. a type I Procrustes ANOVA of the 2n aligned configurations with
//!    individual (`ind`) and side (original / copy) as factors, as geomorph
//!    fits it without replicates: `shape ~ ind + side`, whose residuals
//!    *are* the individual × side interaction. `ind` is variation among
//!    individuals, `side` is **directional asymmetry** (a mean difference
//!    between left and right shared by the population, e.g. a septum
//!    deviated to the same side in most subjects), and the residual row,
//!    labelled `ind:side`, is **fluctuating asymmetry** (individual
//!    asymmetries about the mean one); `ind` and `side` are tested against
//!    it, F = MS_term / MS_ind:side, with Z and P from RRPP
//!    ([`super::rrpp`], reduced models: intercept for `ind`, `ind` for
//!    `side`). With a single configuration per individual fluctuating
//!    asymmetry has no error term of its own (geomorph tests it only with
//!    replicate digitisations, which this module does not take).
//!
//! Calibration (`tests/shape_calibration.rs`): on 1 000 null cohorts of a
//! symmetric 2-D object (20 individuals, 99 permutations) the `side` test
//! rejects at α = 0.05 in 3.3 % — somewhat conservative, since the
//! residuals of `ind` come in ± pairs that a free permutation separates.
//!
//! Unlike geomorph, whose object-symmetry GPA drops the `curves` argument,
//! semilandmarks slide in this GPA too (they are part of how the nasal
//! configuration is defined).

use super::anova::{AnovaRow, anova_type1};
use super::data::{Groups, LandmarkSet, Sliders};
use super::gpa::{self, GpaParams, GpaResult};
use super::pca::two_d_array;
use super::{Config, ShapeError, ShapeResult};
use serde::{Deserialize, Serialize};

/// Parameters of the asymmetry analysis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SymmetryParams {
    /// GPA of originals and reflected copies.
    pub gpa: GpaParams,
    /// RRPP permutations (0 = none).
    pub permutations: usize,
    /// Seed of the permutations.
    pub seed: u64,
}

impl Default for SymmetryParams {
    fn default() -> Self {
        Self {
            gpa: GpaParams::default(),
            permutations: 999,
            seed: 1,
        }
    }
}

/// Result of [`bilat_symmetry`].
#[derive(Debug, Clone)]
pub struct Symmetry {
    /// `ind`, `side`, `ind:side` (the residuals), `Total`.
    pub anova: Vec<AnovaRow>,
    /// Symmetric component per individual (aligned, Procrustes units).
    pub symmetric: Vec<Config>,
    /// Asymmetric component per individual (`original − symmetric`).
    pub asymmetric: Vec<Config>,
    /// The GPA of the 2n configurations (originals first).
    pub gpa: GpaResult,
}

impl Symmetry {
    /// Magnitude of each individual's asymmetry, `‖A_i‖` (Procrustes units).
    pub fn asymmetry_magnitude(&self) -> Vec<f64> {
        self.asymmetric.iter().map(|a| a.norm()).collect()
    }
}

/// Checks left/right pairs against p landmarks (0-based; no landmark twice,
/// no pair of a landmark with itself) and returns the relabelling map.
pub fn pair_map(pairs: &[(usize, usize)], p: usize) -> ShapeResult<Vec<usize>> {
    let mut map: Vec<usize> = (0..p).collect();
    let mut used = vec![false; p];
    for (row, &(a, b)) in pairs.iter().enumerate() {
        let bad = |m: String| ShapeError::Params(format!("landmark pair {}: {m}", row + 1));
        if a >= p || b >= p {
            return Err(bad(format!("landmark out of range (p = {p})")));
        }
        if a == b {
            return Err(bad(format!("landmark {} paired with itself", a + 1)));
        }
        for l in [a, b] {
            if used[l] {
                return Err(bad(format!("landmark {} is in two pairs", l + 1)));
            }
            used[l] = true;
        }
        map[a] = b;
        map[b] = a;
    }
    Ok(map)
}

/// The mirror image of `c` (x → −x) with paired landmarks swapped:
/// row i of the result is the reflection of row `map[i]` of `c`.
pub fn reflect_relabel(c: &Config, map: &[usize]) -> Config {
    Config::from_fn(c.nrows(), c.ncols(), |i, d| {
        let v = c[(map[i], d)];
        if d == 0 { -v } else { v }
    })
}

/// Object-symmetry analysis of `data` with left/right `pairs` (0-based
/// landmark indices; see the module docs).
pub fn bilat_symmetry(
    data: &LandmarkSet,
    sliders: &Sliders,
    pairs: &[(usize, usize)],
    params: &SymmetryParams,
) -> ShapeResult<Symmetry> {
    params.gpa.validate()?;
    let n = data.n();
    if n < 2 {
        return Err(ShapeError::TooFewSpecimens {
            what: "an asymmetry analysis",
            needed: 2,
            found: n,
        });
    }
    if pairs.is_empty() {
        return Err(ShapeError::Params(
            "an asymmetry analysis needs at least one left/right landmark pair".into(),
        ));
    }
    let map = pair_map(pairs, data.p())?;
    let mut configs = data.configs.clone();
    configs.extend(data.configs.iter().map(|c| reflect_relabel(c, &map)));
    let mut keys: Vec<String> = data.specimens.iter().map(|s| format!("{s}/o")).collect();
    keys.extend(data.specimens.iter().map(|s| format!("{s}/m")));
    let mut names = data.names.clone();
    names.extend(data.names.iter().map(|s| format!("{s} (mirror)")));
    let both = LandmarkSet::new(keys.clone(), names.clone(), configs)?;
    let g = gpa::gpa(&both, sliders, &params.gpa)?;
    let symmetric: Vec<Config> = (0..n)
        .map(|i| (&g.coords[i] + &g.coords[n + i]) / 2.0)
        .collect();
    let asymmetric: Vec<Config> = (0..n)
        .map(|i| (&g.coords[i] - &g.coords[n + i]) / 2.0)
        .collect();

    // ind, side as a groups table over the 2n rows
    let mut rows = std::collections::HashMap::new();
    for (i, k) in keys.iter().enumerate() {
        let ind = format!("ind{}", i % n);
        let side = if i < n { "original" } else { "mirror" };
        rows.insert(k.clone(), vec![ind, side.to_string()]);
    }
    let groups = Groups {
        columns: vec!["ind".into(), "side".into()],
        rows,
    };
    let formula = super::formula::parse("shape ~ ind + side")?;
    let mut table = anova_type1(
        &two_d_array(&g.coords),
        &formula,
        &groups,
        &keys,
        &names,
        params.permutations,
        params.seed,
    )?;
    table[2].term = "ind:side".into();
    Ok(Symmetry {
        anova: table,
        symmetric,
        asymmetric,
        gpa: g,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A symmetric 2-D base: 4 pairs (x = ±a) and 3 midline points.
    fn base() -> (Config, Vec<(usize, usize)>) {
        let c = Config::from_row_slice(
            11,
            2,
            &[
                -1.0, 0.0, 1.0, 0.0, // pair 0–1
                -1.5, 1.0, 1.5, 1.0, // pair 2–3
                -0.8, 2.0, 0.8, 2.0, // pair 4–5
                -0.3, 3.0, 0.3, 3.0, // pair 6–7
                0.0, -0.5, 0.0, 1.5, 0.0, 3.5, // midline
            ],
        );
        (c, vec![(0, 1), (2, 3), (4, 5), (6, 7)])
    }

    /// n individuals: symmetric individual variation, fluctuating asymmetry
    /// of sd `fa`, and a directional asymmetry `da` (the left points of pair
    /// 2–3 and 4–5 pushed outwards by `da`).
    fn cohort(n: usize, fa: f64, da: f64, seed: u64) -> LandmarkSet {
        let (b, pairs) = base();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut normal = move || {
            let (u1, u2): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let configs: Vec<Config> = (0..n)
            .map(|_| {
                let mut c = b.clone();
                // symmetric variation: same change on both members of a pair
                for &(l, r) in &pairs {
                    let (dx, dy) = (0.05 * normal(), 0.05 * normal());
                    c[(l, 0)] -= dx;
                    c[(r, 0)] += dx;
                    c[(l, 1)] += dy;
                    c[(r, 1)] += dy;
                }
                for v in c.iter_mut() {
                    *v += fa * normal();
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
    fn a_symmetric_configuration_has_no_asymmetric_component() {
        let (b, pairs) = base();
        // two symmetric individuals of different shape, rotated and shifted
        let mut b2 = b.clone();
        b2[(2, 0)] = -1.8;
        b2[(3, 0)] = 1.8;
        let rot = nalgebra::Matrix2::new(0.8f64.cos(), -0.8f64.sin(), 0.8f64.sin(), 0.8f64.cos());
        let b2 = Config::from_iterator(11, 2, (&b2 * rot.transpose()).iter().copied());
        let set = LandmarkSet::new(
            vec!["a".into(), "b".into()],
            vec!["a".into(), "b".into()],
            vec![b.clone(), b2 * 3.0],
        )
        .unwrap();
        let s = bilat_symmetry(
            &set,
            &Sliders::default(),
            &pairs,
            &SymmetryParams {
                permutations: 0,
                ..Default::default()
            },
        )
        .unwrap();
        for a in &s.asymmetric {
            assert!(a.amax() < 1e-10, "{}", a.amax());
        }
        // the symmetric component differs between the two individuals
        assert!((&s.symmetric[0] - &s.symmetric[1]).norm() > 0.05);
        assert!(s.anova[1].ss < 1e-20 && s.anova[2].ss < 1e-20);
        // and an asymmetric one does not
        let mut c = b.clone();
        c[(0, 1)] += 0.2;
        let one = LandmarkSet::new(
            vec!["a".into(), "b".into()],
            vec!["a".into(), "b".into()],
            vec![b, c],
        )
        .unwrap();
        let s = bilat_symmetry(
            &one,
            &Sliders::default(),
            &pairs,
            &SymmetryParams {
                permutations: 0,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(s.asymmetric[0].amax() < 1e-10 && s.asymmetric[1].amax() > 0.01);
    }

    #[test]
    fn reflect_relabel_swaps_pairs_and_mirrors() {
        let (b, pairs) = base();
        let map = pair_map(&pairs, 11).unwrap();
        // the base is symmetric: its mirror image in its own labels is itself
        assert!((reflect_relabel(&b, &map) - &b).amax() < 1e-15);
        assert!(pair_map(&[(0, 1), (1, 2)], 11).is_err());
        assert!(pair_map(&[(0, 0)], 11).is_err());
        assert!(pair_map(&[(0, 11)], 11).is_err());
    }

    #[test]
    fn directional_asymmetry_is_detected_and_its_absence_is_not() {
        let params = SymmetryParams {
            permutations: 199,
            ..Default::default()
        };
        let (_, pairs) = base();
        let with = bilat_symmetry(
            &cohort(20, 0.02, 0.05, 1),
            &Sliders::default(),
            &pairs,
            &params,
        )
        .unwrap();
        let side = &with.anova[1];
        assert_eq!(side.term, "side");
        assert!(side.p.unwrap() < 0.01, "{:?}", with.anova);
        // ind:side is the residual term (no replicates)
        assert!(with.anova[2].f.is_none() && with.anova.len() == 4);
        assert_eq!(with.anova[2].df, 19);
        let mut calm = 0;
        let mut ps = Vec::new();
        for seed in 1..=10 {
            let s = bilat_symmetry(
                &cohort(20, 0.02, 0.0, 100 + seed),
                &Sliders::default(),
                &pairs,
                &SymmetryParams {
                    seed,
                    ..params.clone()
                },
            )
            .unwrap();
            let p = s.anova[1].p.unwrap();
            ps.push(p);
            calm += usize::from(p > 0.05);
        }
        eprintln!(
            "side P without directional asymmetry: {ps:?}; with: {:?}",
            side.p
        );
        assert!(calm >= 8, "side P without directional asymmetry: {ps:?}");
    }
}
