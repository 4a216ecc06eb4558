//! TPS-RPM: robust point matching with a thin-plate spline carried by
//! control points (Chui & Rangarajan, *A new point matching algorithm for
//! non-rigid registration*, CVIU 89:114–141, 2003; paper, *Matching
//! procedure*).
//!
//! Template points `uₐ` (the template slice's skeleton, subsampled) are moved
//! by `f(u) = B(u) Y`, the spline through the template's control points `cₖ`
//! moved to `Yₖ` ([`super::tps::ControlBasis`]); target points `vᵢ` are the
//! subject slice's skeleton. Alternating, at a temperature `T` (mm²):
//! 1. **Softassign**: `mₐᵢ = exp(−‖vᵢ − f(uₐ)‖² / 2T)`, with an outlier column
//!    and row of constant `κ = exp(−s² / 2)` (a point with no counterpart
//!    nearer than `s·√T` prefers the outlier class); **Sinkhorn**:
//!    rows `a` and columns `i` normalised in turn, the outlier row and column
//!    not themselves normalised.
//! 2. **Spline update**: each template point gets the virtual target
//!    `v̂ₐ = Σᵢ mₐᵢ vᵢ / Σᵢ mₐᵢ` with weight `Σᵢ mₐᵢ`, and `Y` is the
//!    weighted regularised fit at `λ(T) = λ · T / T_final` — λ is annealed
//!    alongside `T` and the λ given is the final one.
//!
//! `T` falls geometrically from `t_init_mm2` to `t_final_mm2`. Choices where
//! the paper and Chui–Rangarajan leave room: the outlier weight is expressed
//! in units of σ = √T (`outlier_sigmas`); the affine part is not regularised
//! separately (the spline's affine part is free); at `T_final` the updates
//! repeat until no control point moves by more than `tolerance_mm`
//! (converged) or `final_iterations` pass (not converged, reported).
//!
//! Baselines for the overlap study (paper Fig. 16): [`Deformation::Rigid`]
//! runs the same softassign with a weighted rigid (rotation + translation)
//! fit; [`Deformation::None`] leaves the template where the alignment put it.

use super::tps::{ControlBasis, TpsError};
use nalgebra::{DMatrix, Matrix2, Vector2};
use serde::{Deserialize, Serialize};

/// Parameters of TPS-RPM (mm of the normalised frame; T in mm²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RpmParams {
    /// Starting temperature, mm²: about the square of the largest
    /// misplacement expected after the landmark alignment (4 mm).
    pub t_init_mm2: f64,
    /// Final temperature, mm²: σ = √T of a quarter-millimetre pixel.
    pub t_final_mm2: f64,
    /// Factor of `T` per annealing step (Chui & Rangarajan: 0.93 with five
    /// updates per temperature; 0.8 with one update reaches the same fits on
    /// the synthetic warps of the tests at a fifth of the cost).
    pub anneal_rate: f64,
    /// Softassign + spline updates per temperature.
    pub iterations_per_t: usize,
    /// Sinkhorn normalisation sweeps per softassign.
    pub sinkhorn_iterations: usize,
    /// A point farther than this many σ = √T from every counterpart prefers
    /// the outlier class: the outlier entries are the constant
    /// `κ = exp(−s²/2)`, so the outlier distance shrinks with the temperature
    /// (as the constant outlier entries of Chui & Rangarajan do).
    pub outlier_sigmas: f64,
    /// At `T_final`, converged when no control point moves by more than this.
    pub tolerance_mm: f64,
    /// At most this many updates at `T_final`.
    pub final_iterations: usize,
}

impl Default for RpmParams {
    fn default() -> Self {
        Self {
            t_init_mm2: 16.0,
            t_final_mm2: 0.0625,
            anneal_rate: 0.8,
            iterations_per_t: 1,
            sinkhorn_iterations: 5,
            outlier_sigmas: 2.5,
            tolerance_mm: 0.02,
            final_iterations: 15,
        }
    }
}

impl RpmParams {
    /// Checks every field; the message names it.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.t_init_mm2) || !pos(self.t_final_mm2) || self.t_final_mm2 > self.t_init_mm2 {
            return Err(format!(
                "t_init_mm2 = {} and t_final_mm2 = {} must be > 0 with t_final ≤ t_init",
                self.t_init_mm2, self.t_final_mm2
            ));
        }
        if !(self.anneal_rate > 0.0 && self.anneal_rate < 1.0) {
            return Err(format!(
                "anneal_rate = {} must be in (0, 1)",
                self.anneal_rate
            ));
        }
        if self.iterations_per_t == 0 || self.sinkhorn_iterations == 0 {
            return Err("iterations_per_t and sinkhorn_iterations must be ≥ 1".into());
        }
        if !pos(self.outlier_sigmas) || !pos(self.tolerance_mm) {
            return Err("outlier_sigmas and tolerance_mm must be > 0".into());
        }
        Ok(())
    }
}

/// The transformation family of a registration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "kind")]
pub enum Deformation {
    /// Thin-plate spline with final stiffness λ.
    Tps {
        /// Final λ of the annealing.
        lambda: f64,
    },
    /// Rotation + translation of the control points, no deformation.
    Rigid,
    /// Alignment only: the control points stay where they are.
    None,
}

impl Deformation {
    /// The `lambda` column of `overlap.csv` / `registration.csv`: the number,
    /// `rigid` or `none`.
    pub fn label(&self) -> String {
        match self {
            Self::Tps { lambda } => format!("{lambda}"),
            Self::Rigid => "rigid".into(),
            Self::None => "none".into(),
        }
    }
}

/// One template slice prepared for registration.
#[derive(Debug, Clone)]
pub struct TemplatePoints {
    /// Control points `cₖ`.
    pub control: Vec<[f64; 2]>,
    /// Template skeleton points `uₐ`.
    pub points: Vec<[f64; 2]>,
    /// Spline basis of the control points and the cardinal matrix of
    /// `points` (N × K), or why there is none (fewer than three control
    /// points, or all on a line): such a slice is registered rigidly.
    pub spline: Result<(ControlBasis, DMatrix<f64>), TpsError>,
    /// What a spline registration of this slice falls back to when there is
    /// no spline: `Rigid` (default) or `None` (alignment only).
    pub fallback: Deformation,
}

impl TemplatePoints {
    /// Prepares control points and template points. Control points that
    /// spread less than `min_thickness_mm` across their best-fitting line
    /// (for example the single curve of a nasopharynx slice) do not get a
    /// spline: its affine part across the line would be barely determined
    /// and its extrapolation to the airway around the line wild.
    pub fn new(control: &[[f64; 2]], points: Vec<[f64; 2]>, min_thickness_mm: f64) -> Self {
        let th = super::tps::thickness(control);
        let spline = if th < min_thickness_mm {
            Err(TpsError::Degenerate(format!(
                "control points spread {th:.2} mm across their line (< {min_thickness_mm} mm)"
            )))
        } else {
            ControlBasis::new(control)
        }
        .map(|basis| {
            let b = basis.matrix(&points);
            (basis, b)
        });
        Self {
            control: control.to_vec(),
            points,
            spline,
            fallback: Deformation::Rigid,
        }
    }
}

/// Result of one registration. Never panics: a failure is a value.
#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    /// Deformed control points `Y` (K, mm).
    pub control: Vec<[f64; 2]>,
    /// Final correspondence: for each template point, the target point with
    /// the largest match weight, or `None` when the outlier class wins
    /// (`u32`: one is kept per template point of every slice of every
    /// subject, so its size is part of the average's per-subject memory).
    pub correspondence: Vec<Option<u32>>,
    /// Mean distance from each deformed template point to the nearest target point, mm.
    pub mean_dist_mm: f64,
    /// Mean distance from each target point to the nearest deformed template point, mm.
    pub mean_dist_back_mm: f64,
    /// True when the final updates settled (see the module docs).
    pub converged: bool,
    /// Spline / rigid updates made.
    pub iterations: usize,
    /// Why the registration did not run or failed, when it did not.
    pub failure: Option<String>,
    /// Set when a spline registration fell back to the template slice's
    /// fallback (degenerate control points, nasopharynx): why.
    pub fallback: Option<String>,
    /// The transformation family actually used (the one asked for, or the fallback).
    pub deformation: Deformation,
}

fn nearest_mean(from: &[[f64; 2]], to: &[[f64; 2]]) -> f64 {
    if from.is_empty() || to.is_empty() {
        return f64::NAN;
    }
    let s: f64 = from
        .iter()
        .map(|p| {
            to.iter()
                .map(|q| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))
                .fold(f64::INFINITY, f64::min)
                .sqrt()
        })
        .sum();
    s / from.len() as f64
}

/// Applies `Y` to the template points: `f(U) = B Y`.
fn warp(b: &DMatrix<f64>, y: &DMatrix<f64>) -> Vec<[f64; 2]> {
    let w = b * y;
    (0..w.nrows()).map(|i| [w[(i, 0)], w[(i, 1)]]).collect()
}

/// A sparse match matrix: per template point (row) the target points with
/// a non-negligible weight (entries below `exp(−18)` of the nearest scale
/// are dropped; at the low temperatures where most updates happen, a row
/// holds a few neighbours only).
struct Matches {
    start: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
}

impl Matches {
    fn row(&self, a: usize) -> (&[u32], &[f64]) {
        let r = self.start[a]..self.start[a + 1];
        (&self.col[r.clone()], &self.val[r])
    }
}

/// Softassign with outliers and Sinkhorn normalisation (see the module docs);
/// `band` is [`Band::new`] of `target`, built once per registration.
fn softassign(
    moved: &[[f64; 2]],
    target: &[[f64; 2]],
    band: &Band,
    t: f64,
    p: &RpmParams,
) -> Matches {
    let (n, m) = (moved.len(), target.len());
    let cut = 2.0 * t * 18.0;
    let mut mm = Matches {
        start: Vec::with_capacity(n + 1),
        col: Vec::new(),
        val: Vec::new(),
    };
    mm.start.push(0);
    let mut near = Vec::new();
    for u in moved {
        let mut push = |i: usize| {
            let v = target[i];
            let d2 = (u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2);
            if d2 < cut {
                mm.col.push(i as u32);
                mm.val.push((-d2 / (2.0 * t)).exp());
            }
        };
        if band.candidates(u, cut, &mut near) {
            near.iter().for_each(|&i| push(i as usize));
        } else {
            (0..m).for_each(&mut push);
        }
        mm.start.push(mm.col.len());
    }
    let kappa = (-(p.outlier_sigmas.powi(2)) / 2.0).exp();
    let mut out_col = vec![kappa; n]; // m_{a, M+1}
    let mut out_row = vec![kappa; m]; // m_{N+1, i}
    let mut colsum = vec![0.0; m];
    for _ in 0..p.sinkhorn_iterations {
        for (a, oc) in out_col.iter_mut().enumerate() {
            let r = mm.start[a]..mm.start[a + 1];
            let inv = 1.0 / (mm.val[r.clone()].iter().sum::<f64>() + *oc);
            for v in &mut mm.val[r] {
                *v *= inv;
            }
            *oc *= inv;
        }
        colsum.copy_from_slice(&out_row);
        for (c, v) in mm.col.iter().zip(&mm.val) {
            colsum[*c as usize] += v;
        }
        for s in colsum.iter_mut() {
            *s = 1.0 / *s;
        }
        for (c, v) in mm.col.iter().zip(mm.val.iter_mut()) {
            *v *= colsum[*c as usize];
        }
        for (o, s) in out_row.iter_mut().zip(&colsum) {
            *o *= s;
        }
    }
    mm
}

/// The target points sorted along the axis on which they spread more, to
/// find the few within the softassign's cut-off of a point at low T without
/// scanning them all.
struct Band {
    axis: usize,
    /// (coordinate along `axis`, index), ascending.
    sorted: Vec<(f64, u32)>,
}

impl Band {
    fn new(target: &[[f64; 2]]) -> Self {
        let spread = |d: usize| {
            let (lo, hi) = target
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                    (l.min(p[d]), h.max(p[d]))
                });
            hi - lo
        };
        let axis = usize::from(spread(1) > spread(0));
        let mut sorted: Vec<(f64, u32)> = target
            .iter()
            .enumerate()
            .map(|(i, p)| (p[axis], i as u32))
            .collect();
        sorted.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        Self { axis, sorted }
    }

    /// Fills `out` with the indices, ascending, of the targets whose
    /// coordinate along the axis lies within √cut of `u`'s (a superset of
    /// those with squared distance < cut) and returns true; returns false
    /// (scan them all) when that is more than half of them, or a coordinate
    /// is not finite. Ascending order keeps the match matrix's entries, and
    /// so its sums, identical to a full scan's.
    fn candidates(&self, u: &[f64; 2], cut: f64, out: &mut Vec<u32>) -> bool {
        let r = cut.sqrt() * (1.0 + 1e-9) + 1e-9;
        let c = u[self.axis];
        if !(c.is_finite() && r.is_finite()) {
            return false;
        }
        let lo = self.sorted.partition_point(|p| p.0 < c - r);
        let hi = self.sorted.partition_point(|p| p.0 <= c + r);
        if 2 * (hi - lo) > self.sorted.len() {
            return false;
        }
        out.clear();
        out.extend(self.sorted[lo..hi].iter().map(|p| p.1));
        out.sort_unstable();
        true
    }
}

/// Virtual targets and weights from a match matrix.
fn virtual_targets(mm: &Matches, target: &[[f64; 2]], n: usize) -> (Vec<[f64; 2]>, Vec<f64>) {
    let mut v = vec![[0.0, 0.0]; n];
    let mut w = vec![0.0; n];
    for a in 0..n {
        let (cols, vals) = mm.row(a);
        let s: f64 = vals.iter().sum();
        if s > 1e-12 {
            let mut acc = [0.0, 0.0];
            for (&i, &mi) in cols.iter().zip(vals) {
                acc[0] += mi * target[i as usize][0];
                acc[1] += mi * target[i as usize][1];
            }
            v[a] = [acc[0] / s, acc[1] / s];
            w[a] = s;
        }
    }
    (v, w)
}

/// Weighted rigid fit (rotation + translation, no reflection) of `from` onto
/// `to` (Kabsch in 2-D); `None` without weight.
fn rigid_fit(
    from: &[[f64; 2]],
    to: &[[f64; 2]],
    w: &[f64],
) -> Option<(Matrix2<f64>, Vector2<f64>)> {
    let sw: f64 = w.iter().sum();
    if sw <= 1e-12 {
        return None;
    }
    let mut cf = Vector2::zeros();
    let mut ct = Vector2::zeros();
    for ((f, t), &wi) in from.iter().zip(to).zip(w) {
        cf += Vector2::new(f[0], f[1]) * wi;
        ct += Vector2::new(t[0], t[1]) * wi;
    }
    cf /= sw;
    ct /= sw;
    let mut h = Matrix2::zeros();
    for ((f, t), &wi) in from.iter().zip(to).zip(w) {
        h += (Vector2::new(t[0], t[1]) - ct) * (Vector2::new(f[0], f[1]) - cf).transpose() * wi;
    }
    // The rotation maximising tr(Rᵀ H): angle atan2(H₁₀ − H₀₁, H₀₀ + H₁₁).
    let ang = (h[(1, 0)] - h[(0, 1)]).atan2(h[(0, 0)] + h[(1, 1)]);
    let r = Matrix2::new(ang.cos(), -ang.sin(), ang.sin(), ang.cos());
    Some((r, ct - r * cf))
}

fn points_matrix(p: &[[f64; 2]]) -> DMatrix<f64> {
    DMatrix::from_fn(p.len(), 2, |i, j| p[i][j])
}

/// Registers a template slice to a target point set.
pub fn register(
    template: &TemplatePoints,
    target: &[[f64; 2]],
    deformation: Deformation,
    params: &RpmParams,
) -> Registration {
    let control = template.control.clone();
    let mut fallback = None;
    let deformation = match (&template.spline, deformation) {
        (Err(e), Deformation::Tps { .. }) => {
            fallback = Some(format!(
                "registered by `{}`: {e}",
                template.fallback.label()
            ));
            template.fallback
        }
        (_, d) => d,
    };
    let fail = |why: String| Registration {
        fallback: None,
        deformation,
        control: control.clone(),
        correspondence: vec![None; template.points.len()],
        mean_dist_mm: nearest_mean(&template.points, target),
        mean_dist_back_mm: nearest_mean(target, &template.points),
        converged: false,
        iterations: 0,
        failure: Some(why),
    };
    if let Err(e) = params.validate() {
        return fail(format!("invalid parameters: {e}"));
    }
    if target.len() < 3 {
        return fail(format!("target has {} skeleton points (< 3)", target.len()));
    }
    if target.iter().flatten().any(|v| !v.is_finite()) {
        return fail("target has non-finite points".into());
    }
    let n = template.points.len();
    let band = Band::new(target);
    let mut y = points_matrix(&control);
    let mut moved = template.points.clone();
    let mut iterations = 0;
    let mut converged = matches!(deformation, Deformation::None);
    let mut last: Option<Matches> = None;
    if !matches!(deformation, Deformation::None) {
        let mut t = params.t_init_mm2;
        let mut final_left = params.final_iterations;
        loop {
            let at_final = t <= params.t_final_mm2 * (1.0 + 1e-12);
            let reps = if at_final { 1 } else { params.iterations_per_t };
            for _ in 0..reps {
                let mat = softassign(&moved, target, &band, t, params);
                let (v, w) = virtual_targets(&mat, target, n);
                let (new_y, new_moved) = match deformation {
                    Deformation::Tps { lambda } => {
                        let l = lambda * t / params.t_final_mm2;
                        let (basis, b) = template.spline.as_ref().expect("checked above");
                        match basis.fit_weighted(b, &v, &w, l) {
                            Ok(y) => {
                                let m = warp(b, &y);
                                (y, m)
                            }
                            Err(e) => return fail(format!("spline fit at T = {t:.3} mm²: {e}")),
                        }
                    }
                    Deformation::Rigid => match rigid_fit(&template.points, &v, &w) {
                        Some((r, tr)) => {
                            let apply = |p: &[f64; 2]| {
                                let q = r * Vector2::new(p[0], p[1]) + tr;
                                [q[0], q[1]]
                            };
                            (
                                points_matrix(&control.iter().map(apply).collect::<Vec<_>>()),
                                template.points.iter().map(apply).collect(),
                            )
                        }
                        None => return fail(format!("no correspondences at T = {t:.3} mm²")),
                    },
                    Deformation::None => unreachable!("no iterations without deformation"),
                };
                let change = (&new_y - &y)
                    .row_iter()
                    .map(|r| r.norm())
                    .fold(0.0, f64::max);
                y = new_y;
                moved = new_moved;
                iterations += 1;
                if at_final {
                    last = Some(mat);
                    final_left -= 1;
                    if change < params.tolerance_mm {
                        converged = true;
                    }
                }
            }
            if at_final && (converged || final_left == 0) {
                break;
            }
            t = (t * params.anneal_rate).max(params.t_final_mm2);
        }
    }
    let last =
        last.unwrap_or_else(|| softassign(&moved, target, &band, params.t_final_mm2, params));
    let correspondence = (0..n)
        .map(|a| {
            let (cols, vals) = last.row(a);
            let best =
                cols.iter()
                    .zip(vals)
                    .fold(None, |b: Option<(u32, f64)>, (&i, &v)| match b {
                        Some((_, bv)) if bv >= v => b,
                        _ => Some((i, v)),
                    });
            // The outlier class wins when the inlier weights sum below ½.
            let inlier: f64 = vals.iter().sum();
            best.filter(|_| inlier > 0.5).map(|(i, _)| i)
        })
        .collect();
    Registration {
        control: (0..y.nrows()).map(|k| [y[(k, 0)], y[(k, 1)]]).collect(),
        correspondence,
        mean_dist_mm: nearest_mean(&moved, target),
        mean_dist_back_mm: nearest_mean(target, &moved),
        converged,
        iterations,
        failure: None,
        fallback,
        deformation,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The match matrix as a scan of every target point computes it.
    fn full_scan(
        moved: &[[f64; 2]],
        target: &[[f64; 2]],
        t: f64,
    ) -> (Vec<usize>, Vec<u32>, Vec<f64>) {
        let cut = 2.0 * t * 18.0;
        let (mut start, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
        for u in moved {
            for (i, v) in target.iter().enumerate() {
                let d2 = (u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2);
                if d2 < cut {
                    col.push(i as u32);
                    val.push((-d2 / (2.0 * t)).exp());
                }
            }
            start.push(col.len());
        }
        (start, col, val)
    }

    /// The band search gives the entries of a full scan, in its order, so
    /// the Sinkhorn sums and the match matrix are the same to the bit, from
    /// the highest T (every pair within the cut-off) to the lowest.
    #[test]
    fn the_band_search_gives_the_full_scans_match_matrix_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut pts = |n: usize| -> Vec<[f64; 2]> {
            (0..n)
                .map(|_| [rng.random_range(-8.0..8.0), rng.random_range(-30.0..30.0)])
                .collect()
        };
        let (moved, target) = (pts(150), pts(170));
        let p = RpmParams::default();
        let mut banded = 0;
        let band = Band::new(&target);
        for t in [16.0, 4.0, 1.0, 0.25, 0.0625] {
            let mut near = Vec::new();
            banded += moved
                .iter()
                .filter(|u| band.candidates(u, 36.0 * t, &mut near))
                .count();
            let (start, col, val) = full_scan(&moved, &target, t);
            let got = softassign(
                &moved,
                &target,
                &band,
                t,
                &RpmParams {
                    sinkhorn_iterations: 0,
                    ..p.clone()
                },
            );
            assert_eq!((&got.start, &got.col), (&start, &col), "T = {t}");
            assert!(
                got.val
                    .iter()
                    .zip(&val)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "T = {t}"
            );
        }
        assert!(banded > 150, "the band is used at low T ({banded} rows)");
    }
}
