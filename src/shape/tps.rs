//! Thin-plate splines (Bookstein 1989) in 2-D (kernel `r² log r`) and 3-D
//! (kernel `r`): the interpolating map from a source configuration to a
//! target, used to draw deformation grids (geomorph `tps2d3d`,
//! `plotRefToTarget(method = "TPS")`).

use super::sliding::{tps_kernel, tps_system};
use super::{Config, ShapeError, ShapeResult};
use nalgebra::DMatrix;

/// A fitted thin-plate spline.
#[derive(Debug, Clone, PartialEq)]
pub struct Tps {
    source: Config,
    /// (p + k + 1) × k coefficients: p kernel weights, then constant and linear terms.
    coef: DMatrix<f64>,
}

impl Tps {
    /// Fits the spline mapping every `source` point exactly onto `target`.
    pub fn fit(source: &Config, target: &Config) -> ShapeResult<Self> {
        if source.shape() != target.shape() {
            return Err(ShapeError::Params(format!(
                "TPS source is {:?} but target is {:?}",
                source.shape(),
                target.shape()
            )));
        }
        let (p, k) = source.shape();
        let l = tps_system(source);
        let mut rhs = DMatrix::zeros(p + k + 1, k);
        rhs.view_mut((0, 0), (p, k)).copy_from(target);
        let coef = l.lu().solve(&rhs).ok_or_else(|| {
            ShapeError::Singular("thin-plate spline: coincident or collinear source points".into())
        })?;
        Ok(Self {
            source: source.clone(),
            coef,
        })
    }

    /// Maps points (rows of `pts`, k columns).
    pub fn apply(&self, pts: &DMatrix<f64>) -> DMatrix<f64> {
        let (p, k) = self.source.shape();
        DMatrix::from_fn(pts.nrows(), k, |i, d| {
            let x = pts.row(i);
            let mut v = self.coef[(p, d)];
            for j in 0..k {
                v += self.coef[(p + 1 + j, d)] * x[j];
            }
            for s in 0..p {
                let r = (x - self.source.row(s)).norm();
                v += self.coef[(s, d)] * tps_kernel(r, k);
            }
            v
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_landmarks_and_reproduces_affine_maps() {
        let src = Config::from_row_slice(5, 2, &[0., 0., 1., 0., 1., 1., 0., 1., 0.4, 0.6]);
        let mut tgt = src.clone();
        tgt[(4, 0)] += 0.1;
        let t = Tps::fit(&src, &tgt).unwrap();
        assert!((t.apply(&src) - &tgt).amax() < 1e-12);
        let aff = src.map(|v| 2.0 * v + 1.0);
        let t = Tps::fit(&src, &aff).unwrap();
        let q = DMatrix::from_row_slice(2, 2, &[0.3, 0.9, -1.0, 2.0]);
        assert!((t.apply(&q) - q.map(|v| 2.0 * v + 1.0)).amax() < 1e-10);
    }

    #[test]
    fn works_in_3d() {
        let src = Config::from_row_slice(
            5,
            3,
            &[0., 0., 0., 1., 0., 0., 0., 1., 0., 0., 0., 1., 1., 1., 1.],
        );
        let mut tgt = src.clone();
        tgt[(4, 2)] = 1.3;
        let t = Tps::fit(&src, &tgt).unwrap();
        assert!((t.apply(&src) - &tgt).amax() < 1e-12);
    }
}
