//! Principal component analysis of Procrustes shape variables, as
//! `geomorph::gm.prcomp` (via `RRPP::ordinate`): the n × (p·k) matrix of
//! aligned coordinates (variables in geomorph's `two.d.array` order
//! x1, y1(, z1), x2, …) is centred by its column means; eigenvalues are
//! variances with denominator n − 1; components whose standard deviation is
//! at most `sqrt(ε) · sdev₁` are dropped; proportions are fractions of the
//! total variance. Loadings have unit length and are **sign-normalised**
//! (the element of largest magnitude is positive, the first such on ties);
//! scores use the same signs. geomorph itself leaves signs to LAPACK.
//!
//! When n < p·k (the usual case in morphometrics) the decomposition works on
//! the n × n Gram matrix `X Xᵀ` instead of the (p·k)² covariance matrix:
//! `X Xᵀ u = d² u`, loadings `v = Xᵀ u / d`, scores `X v = d u`.
//!
//! The symmetric eigen-decomposition is nalgebra's pure-Rust
//! `SymmetricEigen` by default, LAPACK `dsyevd` on the system OpenBLAS with
//! the `lapack` feature ([`super::lapack`]); [`pca_with`] picks one
//! explicitly ([`Eigen`]).

use super::{Config, ShapeError, ShapeResult};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// Parameters of the PCA.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PcaParams {
    /// Relative tolerance on the standard deviation below which components
    /// are dropped (geomorph / `prcomp`: `sqrt(.Machine$double.eps)`).
    pub tol: f64,
}

impl Default for PcaParams {
    fn default() -> Self {
        Self {
            tol: f64::EPSILON.sqrt(),
        }
    }
}

impl PcaParams {
    /// Checks the values.
    pub fn validate(&self) -> ShapeResult<()> {
        if !(self.tol.is_finite() && self.tol >= 0.0 && self.tol < 1.0) {
            return Err(ShapeError::Params(format!(
                "PCA tol must be in [0, 1), got {}",
                self.tol
            )));
        }
        Ok(())
    }
}

/// Result of the PCA.
#[derive(Debug, Clone, PartialEq)]
pub struct Pca {
    /// Variances of the components (denominator n − 1), decreasing.
    pub eigenvalues: Vec<f64>,
    /// Fractions of the total variance.
    pub proportions: Vec<f64>,
    /// Total variance (trace of the covariance matrix).
    pub total_variance: f64,
    /// Loadings, (p·k) × components, unit columns, sign-normalised.
    pub loadings: DMatrix<f64>,
    /// Scores, n × components.
    pub scores: DMatrix<f64>,
    /// Column means (the mean shape as a p·k vector).
    pub mean: DVector<f64>,
    /// Landmarks and dimensions of the shapes.
    pub p: usize,
    /// Dimensions.
    pub k: usize,
}

/// The n × (p·k) matrix of configurations in geomorph's variable order.
pub fn two_d_array(configs: &[Config]) -> DMatrix<f64> {
    let (p, k) = configs[0].shape();
    DMatrix::from_fn(configs.len(), p * k, |i, j| configs[i][(j / k, j % k)])
}

/// Which symmetric eigen-solver the PCA uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Eigen {
    /// nalgebra's `SymmetricEigen` (pure Rust).
    Native,
    /// LAPACK `dsyevd` on the system OpenBLAS.
    #[cfg(feature = "lapack")]
    Lapack,
}

impl Default for Eigen {
    /// LAPACK with the `lapack` feature, else the pure-Rust solver.
    fn default() -> Self {
        #[cfg(feature = "lapack")]
        return Self::Lapack;
        #[cfg(not(feature = "lapack"))]
        Self::Native
    }
}

/// Eigenvalues and eigenvectors (columns) of a symmetric matrix, in the
/// solver's order.
fn symmetric_eigen(m: DMatrix<f64>, solver: Eigen) -> ShapeResult<(DVector<f64>, DMatrix<f64>)> {
    match solver {
        Eigen::Native => {
            let e = SymmetricEigen::new(m);
            Ok((e.eigenvalues, e.eigenvectors))
        }
        #[cfg(feature = "lapack")]
        Eigen::Lapack => super::lapack::symmetric_eigen(m)
            .map_err(|e| ShapeError::Params(format!("PCA eigen-decomposition: {e}"))),
    }
}

/// PCA of aligned configurations (see the module docs), with the default
/// eigen-solver ([`Eigen::default`]).
pub fn pca(configs: &[Config], params: &PcaParams) -> ShapeResult<Pca> {
    pca_with(configs, params, Eigen::default())
}

/// PCA of aligned configurations with the given eigen-solver.
pub fn pca_with(configs: &[Config], params: &PcaParams, solver: Eigen) -> ShapeResult<Pca> {
    params.validate()?;
    let n = configs.len();
    if n < 2 {
        return Err(ShapeError::TooFewSpecimens {
            what: "a PCA",
            needed: 2,
            found: n,
        });
    }
    let (p, k) = configs[0].shape();
    let mut x = two_d_array(configs);
    let mean = x.row_mean().transpose();
    for mut r in x.row_iter_mut() {
        r -= &mean.transpose();
    }
    let q = p * k;
    let denom = (n - 1) as f64;
    let total_variance = x.norm_squared() / denom;
    // eigenpairs (d², vectors) of the smaller cross-product matrix, decreasing
    let gram = n <= q;
    let cross = if gram {
        &x * x.transpose()
    } else {
        x.transpose() * &x
    };
    let (eigenvalues_all, eigenvectors) = symmetric_eigen(cross, solver)?;
    let mut order: Vec<usize> = (0..eigenvalues_all.len()).collect();
    order.sort_by(|&a, &b| eigenvalues_all[b].total_cmp(&eigenvalues_all[a]));
    let d1 = eigenvalues_all[order[0]].max(0.0).sqrt();
    let keep: Vec<usize> = order
        .into_iter()
        .filter(|&i| {
            let d = eigenvalues_all[i].max(0.0).sqrt();
            d > params.tol * d1 && d > 0.0
        })
        .collect();
    let m = keep.len();
    let mut loadings = DMatrix::zeros(q, m);
    let mut eigenvalues = Vec::with_capacity(m);
    for (c, &i) in keep.iter().enumerate() {
        let d2 = eigenvalues_all[i];
        let u = eigenvectors.column(i);
        let mut v = if gram {
            (x.transpose() * u) / d2.sqrt()
        } else {
            u.into_owned()
        };
        let nv = v.norm();
        v /= nv;
        // sign: largest |loading| positive (first on ties)
        let mut best = 0;
        for j in 1..q {
            if v[j].abs() > v[best].abs() {
                best = j;
            }
        }
        if v[best] < 0.0 {
            v = -v;
        }
        loadings.set_column(c, &v);
        eigenvalues.push(d2 / denom);
    }
    let scores = &x * &loadings;
    let proportions = eigenvalues.iter().map(|e| e / total_variance).collect();
    Ok(Pca {
        eigenvalues,
        proportions,
        total_variance,
        loadings,
        scores,
        mean,
        p,
        k,
    })
}

impl Pca {
    /// Number of components kept.
    pub fn components(&self) -> usize {
        self.eigenvalues.len()
    }

    /// The shape `k_sd` standard deviations along component `pc` (0-based)
    /// from the mean, as a p × k configuration.
    pub fn shape_at(&self, pc: usize, k_sd: f64) -> Config {
        let sd = self.eigenvalues.get(pc).copied().unwrap_or(0.0).sqrt();
        let v = if pc < self.components() {
            &self.mean + self.loadings.column(pc) * (k_sd * sd)
        } else {
            self.mean.clone()
        };
        Config::from_fn(self.p, self.k, |i, d| v[i * self.k + d])
    }

    /// The mean shape as a p × k configuration.
    pub fn mean_shape(&self) -> Config {
        Config::from_fn(self.p, self.k, |i, d| self.mean[i * self.k + d])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn configs(n: usize, p: usize) -> Vec<Config> {
        // deterministic pseudo-random data
        let mut s = 12345u64;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        (0..n).map(|_| Config::from_fn(p, 2, |_, _| r())).collect()
    }

    #[test]
    fn gram_and_covariance_routes_agree() {
        // n < q uses the Gram matrix; compare with the covariance eigenvalues
        let c = configs(6, 8);
        let a = pca(&c, &PcaParams::default()).unwrap();
        let mut x = two_d_array(&c);
        let mean = x.row_mean();
        for mut r in x.row_iter_mut() {
            r -= &mean;
        }
        let cov = x.transpose() * &x / 5.0;
        let mut ev: Vec<f64> = SymmetricEigen::new(cov)
            .eigenvalues
            .iter()
            .copied()
            .collect();
        ev.sort_by(|a, b| b.total_cmp(a));
        assert_eq!(a.components(), 5);
        for (i, e) in a.eigenvalues.iter().enumerate() {
            assert!((e - ev[i]).abs() < 1e-13, "{e} vs {}", ev[i]);
        }
        let total: f64 = a.proportions.iter().sum();
        assert!((total - 1.0).abs() < 1e-12);
        // scores have the eigenvalues as variances and reconstruct the data
        for j in 0..a.components() {
            let v = a.scores.column(j).norm_squared() / 5.0;
            assert!((v - a.eigenvalues[j]).abs() < 1e-13);
        }
        let recon = &a.scores * a.loadings.transpose();
        assert!((recon - x).amax() < 1e-12);
    }

    #[test]
    fn covariance_route_when_n_exceeds_variables() {
        let c = configs(30, 3);
        let a = pca(&c, &PcaParams::default()).unwrap();
        assert_eq!(a.components(), 6);
        let v = a.loadings.column(0);
        let imax = v.iamax();
        assert!(v[imax] > 0.0);
        let s = a.shape_at(0, 2.0) - a.mean_shape();
        assert!((s.norm() - 2.0 * a.eigenvalues[0].sqrt()).abs() < 1e-12);
    }
}
