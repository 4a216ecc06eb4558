//! Regularised 2-D thin-plate splines (paper, *Thin-plate splines*; Bookstein
//! 1989; Wahba 1990): the map `f(p) = a₀ + A p + Σₖ wₖ U(‖p − cₖ‖)` with
//! `U(r) = r² log r` minimising
//! `E(f) = Σᵢ ‖yᵢ − f(xᵢ)‖² + λ wᵀ Φ w`, `Φₖₗ = U(‖cₖ − cₗ‖)`, under the side
//! conditions `Σ wₖ = 0`, `Σ wₖ cₖ = 0`. `wᵀ Φ w` is the bending energy up to
//! the constant 8π, the convention of Chui & Rangarajan (2003), so λ is the
//! dimensionless stiffness of the paper with coordinates in mm of the
//! normalised frame.
//!
//! Two forms:
//! - [`Tps2::fit`]: centres at the data points, the classical regularised
//!   spline `(Φ + λI) w + P a = y`, `Pᵀ w = 0`. λ = 0 interpolates.
//! - [`ControlBasis`]: a spline *carried by control points* (paper, *Matching
//!   procedure*): the spline is parameterised by the positions `Y` its `K`
//!   control points move to (the interpolating spline through `cₖ → Yₖ`), so
//!   `f(u) = B(u) Y` for a row `B(u)` of cardinal functions and the bending
//!   energy is `Yᵀ 𝔅 Y` with `𝔅` the upper-left K × K block of the inverse
//!   of the interpolation matrix (Bookstein's bending-energy matrix). A
//!   weighted fit of any number of points is then the K × K system
//!   `(Bᵀ W B + λ 𝔅) Y = Bᵀ W V`. Affine maps have zero bending energy, so
//!   they are reproduced exactly at every λ; as λ → ∞ the fit tends to the
//!   weighted least-squares affine map.
//!
//! Array contract: points are `[x, z]` in mm; matrices are nalgebra
//! `DMatrix<f64>` with one point per row.

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

/// A fit that cannot be made.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TpsError {
    /// Fewer than three points, coincident points or all points on a line.
    #[error("thin-plate spline: {0}")]
    Degenerate(String),
    /// Non-finite input.
    #[error("thin-plate spline: non-finite {0}")]
    NonFinite(&'static str),
}

/// The TPS kernel `U(r) = r² log r` from the squared distance (`U(0) = 0`).
#[inline]
pub fn kernel(r2: f64) -> f64 {
    if r2 <= 0.0 { 0.0 } else { 0.5 * r2 * r2.ln() }
}

/// `ln x` for a positive normal `x`, branch-free so that a loop over
/// points vectorises. Textbook range reduction and series: `x = 2ᵉ m` with
/// `√2/2 ≤ m < √2`, `ln m = 2 atanh s = 2 (s + s³/3 + s⁵/5 + …)` with
/// `s = (m − 1)/(m + 1)`, `|s| ≤ 0.1716`, summed to `s²¹/21` (truncation
/// below 1e-18 relative), and `e ln 2` split in two parts (Cody & Waite) so
/// that its high part is exact. Zero, negative, subnormal, infinite and NaN
/// inputs give garbage: callers select them away.
#[inline(always)]
fn ln_positive(x: f64) -> f64 {
    // ln 2 = LN2_HI + LN2_LO, LN2_HI with its low 32 mantissa bits zero.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_0000_0000);
    const LN2_LO: f64 = 4.749_325_039_031_672_6e-7;
    // 2⁵², for the exponent as f64 without an i64 → f64 conversion (AVX2 has none).
    const TWO52: f64 = 4_503_599_627_370_496.0;
    const MANTISSA: u64 = (1 << 52) - 1;
    let bits = x.to_bits();
    let m1 = f64::from_bits((bits & MANTISSA) | 0x3ff0_0000_0000_0000); // [1, 2)
    let biased = f64::from_bits(0x4330_0000_0000_0000 | (bits >> 52)) - TWO52;
    let big = m1 >= std::f64::consts::SQRT_2;
    let m = if big { 0.5 * m1 } else { m1 };
    let e = biased - 1023.0 + if big { 1.0 } else { 0.0 };
    let s = (m - 1.0) / (m + 1.0);
    let z = s * s;
    // 1 + z/3 + z²/5 + … + z¹⁰/21 (Horner).
    let mut p = 1.0 / 21.0;
    for k in (0..10).rev() {
        p = p * z + 1.0 / (2 * k + 1) as f64;
    }
    let ln_m = 2.0 * s * p;
    e * LN2_HI + (e * LN2_LO + ln_m)
}

/// [`kernel`] with [`ln_positive`]: equal to it within an ulp or two.
#[inline(always)]
fn kernel_fast(r2: f64) -> f64 {
    let u = 0.5 * r2 * ln_positive(r2);
    if r2 <= 0.0 { 0.0 } else { u }
}

fn check_points(what: &'static str, p: &[[f64; 2]]) -> Result<(), TpsError> {
    if p.iter().flatten().any(|v| !v.is_finite()) {
        return Err(TpsError::NonFinite(what));
    }
    Ok(())
}

/// Interpolation matrix `L = [[Φ + λI, P], [Pᵀ, 0]]` of centres `c`.
fn system(c: &[[f64; 2]], lambda: f64) -> DMatrix<f64> {
    let k = c.len();
    let mut l = DMatrix::zeros(k + 3, k + 3);
    for a in 0..k {
        for b in 0..k {
            let r2 = (c[a][0] - c[b][0]).powi(2) + (c[a][1] - c[b][1]).powi(2);
            l[(a, b)] = kernel(r2);
        }
        l[(a, a)] += lambda;
        let p = [1.0, c[a][0], c[a][1]];
        for (j, v) in p.iter().enumerate() {
            l[(a, k + j)] = *v;
            l[(k + j, a)] = *v;
        }
    }
    l
}

/// Checks that the centres span the plane (not all on one line), with a
/// tolerance relative to their spread.
fn check_spread(c: &[[f64; 2]]) -> Result<(), TpsError> {
    if c.len() < 3 {
        return Err(TpsError::Degenerate(format!(
            "{} control points (at least 3 not on a line are needed)",
            c.len()
        )));
    }
    let n = c.len() as f64;
    let m = c.iter().fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
    let m = [m[0] / n, m[1] / n];
    let (mut sxx, mut sxz, mut szz) = (0.0, 0.0, 0.0);
    for p in c {
        let (dx, dz) = (p[0] - m[0], p[1] - m[1]);
        sxx += dx * dx;
        sxz += dx * dz;
        szz += dz * dz;
    }
    let tr = sxx + szz;
    let det = sxx * szz - sxz * sxz;
    // Smallest eigenvalue of the scatter relative to the largest.
    let disc = (tr * tr / 4.0 - det).max(0.0).sqrt();
    let (big, small) = (tr / 2.0 + disc, tr / 2.0 - disc);
    if big.is_nan() || big <= 0.0 || small <= 1e-10 * big {
        return Err(TpsError::Degenerate(
            "control points are coincident or collinear".into(),
        ));
    }
    Ok(())
}

/// A fitted 2-D thin-plate spline.
#[derive(Debug, Clone, PartialEq)]
pub struct Tps2 {
    centres: Vec<[f64; 2]>,
    /// Kernel weights, K × 2.
    w: DMatrix<f64>,
    /// Affine part, rows: constant, x, z; 3 × 2.
    a: DMatrix<f64>,
}

impl Tps2 {
    /// Fits the regularised spline from `source[i]` to `target[i]`
    /// (centres at the source points). λ = 0 interpolates exactly.
    pub fn fit(source: &[[f64; 2]], target: &[[f64; 2]], lambda: f64) -> Result<Self, TpsError> {
        if source.len() != target.len() {
            return Err(TpsError::Degenerate(format!(
                "{} source but {} target points",
                source.len(),
                target.len()
            )));
        }
        check_points("source point", source)?;
        check_points("target point", target)?;
        if !(lambda.is_finite() && lambda >= 0.0) {
            return Err(TpsError::NonFinite("λ"));
        }
        check_spread(source)?;
        let k = source.len();
        let l = system(source, lambda);
        let mut rhs = DMatrix::zeros(k + 3, 2);
        for (i, t) in target.iter().enumerate() {
            rhs[(i, 0)] = t[0];
            rhs[(i, 1)] = t[1];
        }
        let sol = l
            .lu()
            .solve(&rhs)
            .filter(|s| s.iter().all(|v| v.is_finite()))
            .ok_or_else(|| TpsError::Degenerate("coincident control points".into()))?;
        Ok(Self {
            centres: source.to_vec(),
            w: sol.rows(0, k).into_owned(),
            a: sol.rows(k, 3).into_owned(),
        })
    }

    /// The affine map `p ↦ a₀ + A p` as a spline without kernel terms.
    pub fn affine(offset: [f64; 2], linear: [[f64; 2]; 2]) -> Self {
        let a = DMatrix::from_row_slice(
            3,
            2,
            &[
                offset[0],
                offset[1],
                linear[0][0],
                linear[1][0],
                linear[0][1],
                linear[1][1],
            ],
        );
        Self {
            centres: Vec::new(),
            w: DMatrix::zeros(0, 2),
            a,
        }
    }

    /// Maps one point.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let a = &self.a;
        let mut x = a[(0, 0)] + a[(1, 0)] * p[0] + a[(2, 0)] * p[1];
        let mut z = a[(0, 1)] + a[(1, 1)] * p[0] + a[(2, 1)] * p[1];
        for (k, c) in self.centres.iter().enumerate() {
            let u = kernel((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2));
            x += self.w[(k, 0)] * u;
            z += self.w[(k, 1)] * u;
        }
        [x, z]
    }

    /// [`Self::apply`] at many points (a dense warp): the same sums in the
    /// same order, blocks of 8 points at a time in a loop the compiler
    /// vectorises (AVX2 when the CPU has it), with the kernel's logarithm
    /// from [`ln_positive`] instead of the C library's (results equal to
    /// [`Self::apply`]'s within about 1e-15 relative).
    pub fn apply_many(&self, points: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let mut out = vec![[0.0; 2]; points.len()];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { self.apply_many_avx2(points, &mut out) };
            return out;
        }
        self.apply_many_into(points, &mut out);
        out
    }

    /// [`Self::apply_many_into`] compiled for AVX2 (no FMA contraction:
    /// Rust never fuses, so the results are those of the plain build).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn apply_many_avx2(&self, points: &[[f64; 2]], out: &mut [[f64; 2]]) {
        self.apply_many_into(points, out)
    }

    #[inline(always)]
    fn apply_many_into(&self, points: &[[f64; 2]], out: &mut [[f64; 2]]) {
        const L: usize = 8;
        let k = self.centres.len();
        let cx: Vec<f64> = self.centres.iter().map(|c| c[0]).collect();
        let cz: Vec<f64> = self.centres.iter().map(|c| c[1]).collect();
        let (wx, wz): (Vec<f64>, Vec<f64>) =
            (0..k).map(|i| (self.w[(i, 0)], self.w[(i, 1)])).unzip();
        let a = &self.a;
        let (a00, a10, a20) = (a[(0, 0)], a[(1, 0)], a[(2, 0)]);
        let (a01, a11, a21) = (a[(0, 1)], a[(1, 1)], a[(2, 1)]);
        for (pc, oc) in points.chunks(L).zip(out.chunks_mut(L)) {
            let (mut px, mut pz) = ([0.0; L], [0.0; L]);
            for (l, p) in pc.iter().enumerate() {
                px[l] = p[0];
                pz[l] = p[1];
            }
            let mut x: [f64; L] = std::array::from_fn(|l| a00 + a10 * px[l] + a20 * pz[l]);
            let mut z: [f64; L] = std::array::from_fn(|l| a01 + a11 * px[l] + a21 * pz[l]);
            for c in 0..k {
                let (cx, cz, wx, wz) = (cx[c], cz[c], wx[c], wz[c]);
                for l in 0..L {
                    let (dx, dz) = (px[l] - cx, pz[l] - cz);
                    let u = kernel_fast(dx * dx + dz * dz);
                    x[l] += wx * u;
                    z[l] += wz * u;
                }
            }
            for (l, o) in oc.iter_mut().enumerate() {
                *o = [x[l], z[l]];
            }
        }
    }

    /// Bending energy `wᵀ Φ w` summed over both coordinates.
    pub fn bending_energy(&self) -> f64 {
        let k = self.centres.len();
        let mut e = 0.0;
        for a in 0..k {
            for b in 0..k {
                let c = (&self.centres[a], &self.centres[b]);
                let u = kernel((c.0[0] - c.1[0]).powi(2) + (c.0[1] - c.1[1]).powi(2));
                e += u * (self.w[(a, 0)] * self.w[(b, 0)] + self.w[(a, 1)] * self.w[(b, 1)]);
            }
        }
        e
    }
}

/// A spline carried by control points: the cardinal basis and the
/// bending-energy matrix of the centres `c` (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ControlBasis {
    centres: Vec<[f64; 2]>,
    /// First K columns of `L⁻¹` (λ = 0): rows 0..K give the kernel weights,
    /// rows K..K+3 the affine part, of the spline interpolating values `Y`.
    inv: DMatrix<f64>,
}

impl ControlBasis {
    /// Prepares the basis of control points `c` (at least three, not on a line).
    pub fn new(c: &[[f64; 2]]) -> Result<Self, TpsError> {
        check_points("control point", c)?;
        check_spread(c)?;
        let k = c.len();
        let l = system(c, 0.0);
        let mut id = DMatrix::zeros(k + 3, k);
        for i in 0..k {
            id[(i, i)] = 1.0;
        }
        let inv = l
            .lu()
            .solve(&id)
            .filter(|s| s.iter().all(|v| v.is_finite()))
            .ok_or_else(|| TpsError::Degenerate("coincident control points".into()))?;
        Ok(Self {
            centres: c.to_vec(),
            inv,
        })
    }

    /// Number of control points K.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// True without control points (never, for a constructed basis).
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// The control points.
    pub fn centres(&self) -> &[[f64; 2]] {
        &self.centres
    }

    /// Bending-energy matrix 𝔅 (K × K, symmetric positive semi-definite,
    /// null space = affine maps).
    pub fn bending(&self) -> DMatrix<f64> {
        let k = self.len();
        self.inv.rows(0, k).into_owned()
    }

    /// The cardinal row `B(u)`: `f(u) = Σₖ B(u)ₖ Yₖ`.
    pub fn row(&self, u: [f64; 2]) -> DVector<f64> {
        let k = self.len();
        let mut phi = DVector::zeros(k + 3);
        for (i, c) in self.centres.iter().enumerate() {
            phi[i] = kernel((u[0] - c[0]).powi(2) + (u[1] - c[1]).powi(2));
        }
        phi[k] = 1.0;
        phi[k + 1] = u[0];
        phi[k + 2] = u[1];
        // B(u) = φ(u)ᵀ L⁻¹[:, :K]
        self.inv.tr_mul(&phi)
    }

    /// The cardinal matrix of many points, N × K.
    pub fn matrix(&self, points: &[[f64; 2]]) -> DMatrix<f64> {
        let k = self.len();
        let mut m = DMatrix::zeros(points.len(), k);
        for (i, p) in points.iter().enumerate() {
            m.row_mut(i).copy_from(&self.row(*p).transpose());
        }
        m
    }

    /// Weighted regularised fit: the control-point positions `Y` (K × 2)
    /// minimising `Σₐ wₐ ‖vₐ − B(uₐ) Y‖² + λ tr(Yᵀ 𝔅 Y)`, with `b` the
    /// cardinal matrix of the points `uₐ` ([`Self::matrix`]). Fails when the
    /// weighted points do not determine an affine map (fewer than three with
    /// weight, or all on a line) and λ cannot make up for it.
    pub fn fit_weighted(
        &self,
        b: &DMatrix<f64>,
        targets: &[[f64; 2]],
        weights: &[f64],
        lambda: f64,
    ) -> Result<DMatrix<f64>, TpsError> {
        let k = self.len();
        let n = targets.len().min(weights.len()).min(b.nrows());
        // Rows scaled by √w: lhs = (√W B)ᵀ(√W B) + λ𝔅, rhs = (√W B)ᵀ(√W V).
        let mut bw = b.rows(0, n).into_owned();
        let mut vw = DMatrix::zeros(n, 2);
        for a in 0..n {
            let s = weights[a].max(0.0).sqrt();
            bw.row_mut(a).scale_mut(s);
            vw[(a, 0)] = s * targets[a][0];
            vw[(a, 1)] = s * targets[a][1];
        }
        // (√W B)ᵀ(√W B) is symmetric: each dot product once, the same bits
        // as `tr_mul` (whose entry (i, j) is column i · column j).
        let mut lhs = DMatrix::zeros(k, k);
        for j in 0..k {
            for i in 0..=j {
                let v = bw.column(i).dot(&bw.column(j));
                lhs[(i, j)] = v;
                lhs[(j, i)] = v;
            }
        }
        if lambda > 0.0 {
            lhs += self.inv.rows(0, k) * lambda;
        }
        let rhs = bw.tr_mul(&vw);
        let y = lhs
            .clone()
            .cholesky()
            .map(|c| c.solve(&rhs))
            .or_else(|| lhs.lu().solve(&rhs))
            .filter(|s| s.iter().all(|v| v.is_finite()))
            .ok_or_else(|| {
                TpsError::Degenerate("the weighted points do not determine the map".into())
            })?;
        Ok(y)
    }

    /// The interpolating spline through `cₖ → Yₖ` as a [`Tps2`].
    pub fn spline(&self, y: &DMatrix<f64>) -> Tps2 {
        let k = self.len();
        let coef = &self.inv * y;
        Tps2 {
            centres: self.centres.clone(),
            w: coef.rows(0, k).into_owned(),
            a: coef.rows(k, 3).into_owned(),
        }
    }
}

/// The smallest principal standard deviation of a point set, mm: how far
/// the points spread across their best-fitting line (0 for collinear points).
pub fn thickness(c: &[[f64; 2]]) -> f64 {
    if c.len() < 2 {
        return 0.0;
    }
    let n = c.len() as f64;
    let m = c
        .iter()
        .fold([0.0, 0.0], |s, p| [s[0] + p[0] / n, s[1] + p[1] / n]);
    let (mut sxx, mut sxz, mut szz) = (0.0, 0.0, 0.0);
    for p in c {
        let (dx, dz) = (p[0] - m[0], p[1] - m[1]);
        sxx += dx * dx / n;
        sxz += dx * dz / n;
        szz += dz * dz / n;
    }
    let tr = sxx + szz;
    let det = sxx * szz - sxz * sxz;
    (tr / 2.0 - (tr * tr / 4.0 - det).max(0.0).sqrt())
        .max(0.0)
        .sqrt()
}

/// Control points as rows of a K × 2 matrix.
pub fn to_matrix(p: &[[f64; 2]]) -> DMatrix<f64> {
    DMatrix::from_fn(p.len(), 2, |i, j| p[i][j])
}

/// Rows of a K × 2 matrix as points.
pub fn to_points(m: &DMatrix<f64>) -> Vec<[f64; 2]> {
    (0..m.nrows()).map(|i| [m[(i, 0)], m[(i, 1)]]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn cloud(n: usize, seed: u64) -> Vec<[f64; 2]> {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| [r.random_range(-20.0..20.0), r.random_range(-30.0..30.0)])
            .collect()
    }
    fn affine(p: [f64; 2]) -> [f64; 2] {
        [
            1.5 + 1.1 * p[0] - 0.3 * p[1],
            -2.0 + 0.2 * p[0] + 0.9 * p[1],
        ]
    }
    fn wobble(p: [f64; 2]) -> [f64; 2] {
        [
            p[0] + 2.0 * (p[1] / 9.0).sin(),
            p[1] + 1.5 * (p[0] / 7.0).cos(),
        ]
    }

    #[test]
    fn lambda_zero_interpolates() {
        let s = cloud(30, 1);
        let t: Vec<_> = s.iter().map(|p| wobble(*p)).collect();
        let f = Tps2::fit(&s, &t, 0.0).unwrap();
        for (a, b) in s.iter().zip(&t) {
            let q = f.apply(*a);
            assert!((q[0] - b[0]).abs() < 1e-9 && (q[1] - b[1]).abs() < 1e-9);
        }
    }

    #[test]
    fn affine_maps_are_reproduced_at_every_lambda() {
        let s = cloud(25, 2);
        let t: Vec<_> = s.iter().map(|p| affine(*p)).collect();
        let probe = cloud(10, 3);
        for lambda in [0.0, 0.01, 1.0, 100.0, 1e6] {
            let f = Tps2::fit(&s, &t, lambda).unwrap();
            for p in &probe {
                let (q, e) = (f.apply(*p), affine(*p));
                assert!((q[0] - e[0]).abs() < 1e-7, "λ={lambda}: {q:?} vs {e:?}");
                assert!((q[1] - e[1]).abs() < 1e-7, "λ={lambda}: {q:?} vs {e:?}");
            }
            assert!(f.bending_energy().abs() < 1e-8);
        }
    }

    /// Weighted least-squares affine fit by the normal equations.
    fn ls_affine(s: &[[f64; 2]], t: &[[f64; 2]]) -> DMatrix<f64> {
        let x = DMatrix::from_fn(s.len(), 3, |i, j| [1.0, s[i][0], s[i][1]][j]);
        let y = to_matrix(t);
        (x.transpose() * &x)
            .lu()
            .solve(&(x.transpose() * y))
            .unwrap()
    }

    #[test]
    fn stiff_limit_is_the_least_squares_affine_fit() {
        let s = cloud(40, 4);
        let t: Vec<_> = s.iter().map(|p| wobble(*p)).collect();
        let a = ls_affine(&s, &t);
        let probe = cloud(10, 5);
        let err = |lambda: f64| {
            let f = Tps2::fit(&s, &t, lambda).unwrap();
            probe
                .iter()
                .map(|p| {
                    let q = f.apply(*p);
                    let e = [
                        a[(0, 0)] + a[(1, 0)] * p[0] + a[(2, 0)] * p[1],
                        a[(0, 1)] + a[(1, 1)] * p[0] + a[(2, 1)] * p[1],
                    ];
                    ((q[0] - e[0]).powi(2) + (q[1] - e[1]).powi(2)).sqrt()
                })
                .fold(0.0, f64::max)
        };
        let (e1, e2, e3) = (err(1.0), err(1e4), err(1e9));
        assert!(e1 > 0.1, "a soft spline must not be affine: {e1}");
        assert!(e2 < e1 && e3 < e2, "{e1} {e2} {e3}");
        assert!(e3 < 1e-4, "λ = 1e9 is affine to {e3} mm");
    }

    #[test]
    fn control_basis_equals_the_classical_spline() {
        // With the data points as control points and unit weights, the
        // weighted fit is the classical regularised spline.
        let s = cloud(20, 6);
        let t: Vec<_> = s.iter().map(|p| wobble(*p)).collect();
        let basis = ControlBasis::new(&s).unwrap();
        let b = basis.matrix(&s);
        for lambda in [0.0, 0.5, 20.0] {
            let y = basis
                .fit_weighted(&b, &t, &vec![1.0; s.len()], lambda)
                .unwrap();
            let f = basis.spline(&y);
            let g = Tps2::fit(&s, &t, lambda).unwrap();
            for p in cloud(10, 7) {
                let (a, c) = (f.apply(p), g.apply(p));
                assert!((a[0] - c[0]).abs() < 1e-6 && (a[1] - c[1]).abs() < 1e-6);
            }
        }
        // Cardinal rows reproduce the interpolant.
        let y = to_matrix(&t);
        let f = basis.spline(&y);
        for p in cloud(5, 8) {
            let r = basis.row(p);
            let q = [r.dot(&y.column(0)), r.dot(&y.column(1))];
            let e = f.apply(p);
            assert!((q[0] - e[0]).abs() < 1e-8 && (q[1] - e[1]).abs() < 1e-8);
        }
    }

    #[test]
    fn degenerate_control_points_are_errors() {
        let line: Vec<_> = (0..5).map(|i| [i as f64, 2.0 * i as f64]).collect();
        assert!(matches!(
            ControlBasis::new(&line),
            Err(TpsError::Degenerate(_))
        ));
        assert!(ControlBasis::new(&[[0.0, 0.0], [1.0, 0.0]]).is_err());
        assert!(matches!(
            Tps2::fit(&[[f64::NAN, 0.0]; 3], &[[0.0, 0.0]; 3], 0.0),
            Err(TpsError::NonFinite(_))
        ));
        let dup = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0]];
        assert!(Tps2::fit(&dup, &dup, 0.0).is_err());
    }

    #[test]
    fn fast_logarithm_matches_the_c_library() {
        let mut r = ChaCha8Rng::seed_from_u64(11);
        let mut worst = 0.0f64;
        let mut xs: Vec<f64> = (0..200_000)
            .map(|_| 10f64.powf(r.random_range(-300.0..300.0)))
            .collect();
        // Near 1 (f tiny), around √2 and its halves (the two formulas), powers of two.
        xs.extend((-2000..2000).map(|i| 1.0 + i as f64 * 1e-9));
        xs.extend((-2000..2000).map(|i| std::f64::consts::SQRT_2 * (1.0 + i as f64 * 1e-6)));
        xs.extend((-2000..2000).map(|i| std::f64::consts::FRAC_1_SQRT_2 * (1.0 + i as f64 * 1e-6)));
        xs.extend((-1000..1000).map(|e| 2f64.powi(e)));
        xs.extend([f64::MIN_POSITIVE, f64::MAX, 1.0, 2.0, 0.5]);
        for x in xs {
            let (a, b) = (ln_positive(x), x.ln());
            let ulp = f64::EPSILON * b.abs().max(f64::MIN_POSITIVE);
            let e = (a - b).abs();
            worst = worst.max(e / ulp);
            assert!(e <= 2.0 * ulp || e < 1e-300, "ln {x}: {a} vs {b}");
        }
        assert_eq!(ln_positive(1.0), 0.0);
        eprintln!("ln_positive: worst {worst:.2} ulp from the C library");
        assert!(worst <= 2.0, "{worst} ulp");
        assert_eq!(kernel_fast(0.0), 0.0);
        assert_eq!(kernel_fast(-0.0), 0.0);
    }

    #[test]
    fn dense_evaluation_equals_apply() {
        let s = cloud(36, 21);
        let t: Vec<_> = s.iter().map(|p| wobble(*p)).collect();
        let mut probes: Vec<[f64; 2]> = cloud(4001, 22);
        // The centres themselves (r = 0) and a grid through the origin.
        probes.extend(&s);
        probes.extend(
            (0..2000).map(|i| [(i % 50) as f64 * 0.25 - 6.0, (i / 50) as f64 * 0.25 - 5.0]),
        );
        for lambda in [0.0, 1.0] {
            let f = Tps2::fit(&s, &t, lambda).unwrap();
            let dense = f.apply_many(&probes);
            let mut plain = vec![[0.0; 2]; probes.len()];
            f.apply_many_into(&probes, &mut plain);
            assert_eq!(dense.len(), probes.len());
            for ((p, q), r) in probes.iter().zip(&dense).zip(&plain) {
                let e = f.apply(*p);
                for d in 0..2 {
                    let tol = 1e-12 * e[d].abs().max(1.0);
                    assert!((q[d] - e[d]).abs() <= tol, "{p:?}: {q:?} vs {e:?}");
                    // The AVX2 build computes exactly what the plain one does.
                    assert_eq!(q[d].to_bits(), r[d].to_bits());
                }
            }
        }
        let a = Tps2::affine([1.0, 2.0], [[1.0, 0.5], [0.0, 2.0]]);
        assert_eq!(
            a.apply_many(&probes[..3]),
            probes[..3].iter().map(|p| a.apply(*p)).collect::<Vec<_>>()
        );
    }
}
