//! Generalised Procrustes analysis as `geomorph::gpagen` (geomorph 4.0.8):
//! **partial** Procrustes superimposition (Gower 1975; Rohlf & Slice 1990) —
//! every configuration is centred and scaled to unit centroid size once, then
//! only rotated (never reflected: the last singular vector is sign-fixed as in
//! geomorph's `apply.pPsup`) onto the unit-size mean, until the Procrustes sum
//! of squares `Q = n (1 − |mean|²)` changes by less than `tol` between passes.
//! Afterwards everything is rotated to the principal axes of the consensus
//! (`PrinAxes`, major axis → x; each axis sign-fixed so that `V[i,i] > 0`) and
//! orthogonally projected into the tangent space at the consensus
//! (`Proj`: `X_p = X (I − m mᵀ) + 1 mᵀ`, Rohlf 1999). Centroid sizes are those
//! of the raw configurations.
//!
//! Two settings ([`Compat`]):
//! - **`Converged`** (default): fixed landmarks iterate until `|ΔQ| < 1e-10`
//!   (no practical pass cap). With semilandmarks, each pass slides every
//!   original configuration (from its digitised positions, along its own
//!   tangents) against the current consensus, **re-centres and re-scales it to
//!   unit centroid size** (Gunz et al. 2005), and re-runs the converged GPA.
//!   Passes continue while the sliding objective — the total bending energy
//!   (or Procrustes SS) of the specimens against the consensus — falls by more
//!   than `slide_tol` (1e-6, relative); a pass that does not lower it is
//!   discarded. A stopping rule on the consensus coordinates would not work:
//!   the consensus semilandmarks can shift together along their curves at
//!   almost no cost, so repeated sliding drifts (geomorph's accumulated slides
//!   never meet its own criterion either, see `sliding_hummingbirds_BE.json`).
//! - **`Geomorph`**: `gpagen`'s defaults exactly — `tol = 1e-4`; fixed-landmark
//!   GPA capped at `min(max.iter, 4) + 1 = 5` passes; with semilandmarks,
//!   geomorph's `BE.slide` / `procD.slide`: the first reference is the
//!   *unscaled* mean, configurations are **not** re-centred or re-scaled after
//!   sliding, the criterion is the change of `|Σ slid|²/n`, and at most
//!   `max.iter − 1` sliding passes run (9 by default). Geomorph users get
//!   these numbers; they are not a converged GPA (for plethodon the difference
//!   is 1.4e-6 in the aligned coordinates; for the slid hummingbirds it is
//!   0.1, see `../shared/reference-data/geomorph-expected`).

use super::data::{LandmarkSet, Sliders};
use super::sliding;
use super::{Config, ShapeError, ShapeResult};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Which GPA behaviour to follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Compat {
    /// Fully converged GPA and sliding (default).
    #[default]
    Converged,
    /// Reproduce `geomorph::gpagen` defaults exactly.
    Geomorph,
}

/// Sliding criterion for semilandmarks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SlideCriterion {
    /// Minimise the thin-plate-spline bending energy (geomorph `ProcD = FALSE`, its default).
    #[default]
    BendingEnergy,
    /// Minimise the Procrustes distance (geomorph `ProcD = TRUE`).
    ProcrustesDistance,
}

/// Parameters of the GPA.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GpaParams {
    /// Converged (default) or geomorph-compatible.
    pub compat: Compat,
    /// Tolerance on the change of the Procrustes SS between passes
    /// (geomorph `tol`; 1e-10 converged, 1e-4 geomorph).
    pub tol: f64,
    /// Pass cap (geomorph `max.iter`: 10; converged: 1000).
    pub max_iter: usize,
    /// Converged sliding stops when a pass lowers the sliding objective by
    /// less than this fraction (or not at all).
    pub slide_tol: f64,
    /// Cap on converged sliding passes (geomorph compat uses `max_iter`).
    pub max_slide_passes: usize,
    /// Sliding criterion.
    pub slide: SlideCriterion,
    /// Rotate to the principal axes of the consensus (geomorph `PrinAxes`).
    pub prin_axes: bool,
    /// Project into the tangent space (geomorph `Proj`).
    pub proj: bool,
}

impl Default for GpaParams {
    fn default() -> Self {
        Self {
            compat: Compat::Converged,
            tol: 1e-10,
            max_iter: 1000,
            slide_tol: 1e-6,
            max_slide_passes: 100,
            slide: SlideCriterion::BendingEnergy,
            prin_axes: true,
            proj: true,
        }
    }
}

impl GpaParams {
    /// `gpagen`'s defaults.
    pub fn geomorph() -> Self {
        Self {
            compat: Compat::Geomorph,
            tol: 1e-4,
            max_iter: 10,
            ..Self::default()
        }
    }

    /// Checks the values.
    pub fn validate(&self) -> ShapeResult<()> {
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return Err(ShapeError::Params(format!(
                "tol must be > 0, got {}",
                self.tol
            )));
        }
        if !(self.slide_tol.is_finite() && self.slide_tol > 0.0) {
            return Err(ShapeError::Params(format!(
                "slide_tol must be > 0, got {}",
                self.slide_tol
            )));
        }
        if self.max_iter == 0 || self.max_slide_passes == 0 {
            return Err(ShapeError::Params(
                "max_iter and max_slide_passes must be ≥ 1".into(),
            ));
        }
        Ok(())
    }
}

/// Result of a GPA.
#[derive(Debug, Clone, PartialEq)]
pub struct GpaResult {
    /// Aligned configurations (tangent-projected when `proj`).
    pub coords: Vec<Config>,
    /// The consensus (mean of `coords`; of unit size when not projected).
    pub consensus: Config,
    /// Centroid sizes of the raw configurations (input units).
    pub centroid_size: Vec<f64>,
    /// GPA passes as geomorph counts them (`gpagen(...)$iter`).
    pub iterations: usize,
    /// Sliding passes run (0 without semilandmarks).
    pub sliding_passes: usize,
    /// Final value of the convergence criterion (`gpagen(...)$Q`).
    pub q: f64,
    /// Whether the criterion was met before the pass cap.
    pub converged: bool,
    /// The principal-axes rotation applied (k × k), if any.
    pub prin_axes_rotation: Option<DMatrix<f64>>,
}

/// Centroid size: root sum of squared distances to the centroid.
pub fn centroid_size(y: &Config) -> f64 {
    centre(y).norm()
}

/// The configuration minus its centroid.
pub fn centre(y: &Config) -> Config {
    let m = y.row_mean();
    let mut c = y.clone();
    for mut r in c.row_iter_mut() {
        r -= &m;
    }
    c
}

/// Centred and scaled to unit centroid size, with the original size
/// (geomorph `center.scale`).
pub fn centre_scale(y: &Config, name: &str) -> ShapeResult<(Config, f64)> {
    let c = centre(y);
    let cs = c.norm();
    if !(cs > 0.0 && cs.is_finite()) {
        return Err(ShapeError::Degenerate(name.to_string()));
    }
    Ok((c / cs, cs))
}

/// Divided by its centroid size, not centred (geomorph `cs.scale`).
fn cs_scale(y: &Config) -> Config {
    y / centroid_size(y)
}

/// The mean configuration.
pub fn mean(configs: &[Config]) -> Config {
    let mut m = configs[0].clone();
    for c in &configs[1..] {
        m += c;
    }
    m / configs.len() as f64
}

/// The rotation (k × k, det +1) that best maps `y` onto `reference` by
/// right-multiplication, `y R ≈ reference` (geomorph `apply.pPsup`: SVD of
/// `refᵀ y`, last left singular vector multiplied by the sign of its
/// determinant, so no reflection).
pub fn rotation_onto(reference: &Config, y: &Config) -> DMatrix<f64> {
    let k = y.ncols();
    let my = reference.transpose() * y;
    let sign = if my.determinant() < 0.0 { -1.0 } else { 1.0 };
    let svd = my.svd(true, true);
    let mut u = svd.u.expect("u requested");
    let vt = svd.v_t.expect("v requested");
    for i in 0..k {
        u[(i, k - 1)] *= sign;
    }
    (u * vt).transpose()
}

/// Rotates every configuration onto `reference` (unit-scaled first), in
/// parallel over specimens (each rotation is a serial kernel).
fn rotate_all(reference: &Config, ys: &[Config]) -> Vec<Config> {
    let r = cs_scale(reference);
    ys.par_iter().map(|y| y * rotation_onto(&r, y)).collect()
}

/// Partial-Procrustes iterations on unit-size configurations: first onto
/// `start` (geomorph: specimen 1), then onto the unit mean until `|ΔQ| ≤ tol`
/// or `iter > cap`. Returns the rotated configurations, the unit-size mean,
/// geomorph's pass count and Q.
fn iterate_fixed(
    ys: &[Config],
    start: &Config,
    tol: f64,
    cap: usize,
) -> (Vec<Config>, Config, usize, f64, bool) {
    let n = ys.len() as f64;
    let mut ya = rotate_all(start, ys);
    let mut m = mean(&ya);
    let mut ss = n * (1.0 - m.norm_squared());
    let mut q = ss;
    m = cs_scale(&m);
    let mut iter = 1;
    let mut converged = q <= tol;
    while q > tol {
        iter += 1;
        ya = rotate_all(&m, &ya);
        m = mean(&ya);
        let ss2 = n * (1.0 - m.norm_squared());
        q = (ss - ss2).abs();
        ss = ss2;
        m = cs_scale(&m);
        converged = q <= tol;
        if iter > cap {
            break;
        }
    }
    (ya, m, iter, q, converged)
}

/// The principal-axes rotation of a consensus (geomorph: `prcomp(M)$rotation`
/// with each column sign-fixed so that its diagonal element is positive).
pub fn principal_axes(consensus: &Config) -> DMatrix<f64> {
    let k = consensus.ncols();
    let c = centre(consensus);
    let svd = c.svd(false, true);
    let mut v = svd.v_t.expect("v requested").transpose();
    for i in 0..k {
        if v[(i, i)] <= 0.0 {
            for r in 0..k {
                v[(r, i)] = -v[(r, i)];
            }
        }
    }
    v
}

/// Orthogonal projection into the tangent space at the unit-size consensus
/// (geomorph `orp`).
pub fn project(ya: &[Config]) -> Vec<Config> {
    let (p, k) = ya[0].shape();
    let mu = centre(&mean(ya));
    let m = &mu / mu.norm();
    ya.iter()
        .map(|x| {
            let dot = x.dot(&m);
            Config::from_fn(p, k, |i, d| x[(i, d)] - dot * m[(i, d)] + m[(i, d)])
        })
        .collect()
}

/// One slide of every configuration against `reference`.
fn slide_all(
    ya: &[Config],
    sliders: &Sliders,
    reference: &Config,
    criterion: SlideCriterion,
) -> ShapeResult<Vec<Config>> {
    match criterion {
        SlideCriterion::BendingEnergy if !sliders.planes.is_empty() => {
            let mats = sliding::plane_matrices(&sliders.planes, reference);
            ya.par_iter()
                .map(|y| {
                    sliding::slide_be_planes(
                        y,
                        &sliding::directions(sliders, y),
                        reference,
                        &sliders.planes,
                        &mats,
                    )
                })
                .collect()
        }
        SlideCriterion::BendingEnergy => {
            let l = sliding::bending_energy_matrix(reference)?;
            ya.par_iter()
                .map(|y| sliding::slide_be(y, &sliding::directions(sliders, y), reference, &l))
                .collect()
        }
        SlideCriterion::ProcrustesDistance => Ok(ya
            .par_iter()
            .map(|y| sliding::slide_procd(y, &sliding::directions(sliders, y), reference))
            .collect()),
    }
}

fn sum_sq_of_sum(ys: &[Config]) -> f64 {
    let mut s = ys[0].clone();
    for y in &ys[1..] {
        s += y;
    }
    s.norm_squared() / ys.len() as f64
}

/// Generalised Procrustes analysis of `data`, sliding the semilandmarks in
/// `sliders` (empty: all landmarks fixed).
pub fn gpa(data: &LandmarkSet, sliders: &Sliders, params: &GpaParams) -> ShapeResult<GpaResult> {
    params.validate()?;
    let n = data.n();
    if n < 2 {
        return Err(ShapeError::TooFewSpecimens {
            what: "a Procrustes analysis",
            needed: 2,
            found: n,
        });
    }
    let k = data.k();
    if data.p() < k + 1 {
        return Err(ShapeError::Params(format!(
            "a {k}-D Procrustes analysis needs at least {} landmarks, got {}",
            k + 1,
            data.p()
        )));
    }
    sliders.validate(data.p(), k)?;
    let mut unit = Vec::with_capacity(n);
    let mut cs = Vec::with_capacity(n);
    for (c, name) in data.configs.iter().zip(&data.names) {
        let (u, s) = centre_scale(c, name)?;
        unit.push(u);
        cs.push(s);
    }
    // geomorph caps max.iter at 50
    let max_iter = match params.compat {
        Compat::Geomorph => params.max_iter.min(50),
        Compat::Converged => params.max_iter,
    };

    let (mut ya, m, iterations, q, converged, passes) = if sliders.is_empty() {
        let cap = match params.compat {
            Compat::Geomorph => max_iter.min(4),
            Compat::Converged => max_iter,
        };
        let (ya, m, it, q, conv) = iterate_fixed(&unit, &unit[0], params.tol, cap);
        (ya, m, it, q, conv, 0)
    } else {
        match params.compat {
            Compat::Geomorph => geomorph_slide(&unit, sliders, params, max_iter)?,
            Compat::Converged => converged_slide(&unit, sliders, params, max_iter)?,
        }
    };

    let mut consensus = m;
    let mut rot = None;
    if params.prin_axes {
        let v = principal_axes(&consensus);
        ya = ya.iter().map(|y| y * &v).collect();
        consensus = if sliders.is_empty() {
            cs_scale(&mean(&ya))
        } else {
            let c = centre(&mean(&ya));
            let s = c.norm();
            c / s
        };
        rot = Some(v);
    }
    if params.proj {
        ya = project(&ya);
        consensus = mean(&ya);
    }
    Ok(GpaResult {
        coords: ya,
        consensus,
        centroid_size: cs,
        iterations,
        sliding_passes: passes,
        q,
        converged,
        prin_axes_rotation: rot,
    })
}

type SlideOutcome = (Vec<Config>, Config, usize, f64, bool, usize);

/// geomorph's `pGpa.wSliders` + `BE.slide` / `procD.slide`, step by step.
fn geomorph_slide(
    unit: &[Config],
    sliders: &Sliders,
    params: &GpaParams,
    max_iter: usize,
) -> ShapeResult<SlideOutcome> {
    let ya = rotate_all(&unit[0], unit);
    let mut reference = mean(&ya); // not scaled in the first pass
    let mut slid0 = ya;
    let mut ss0 = sum_sq_of_sum(&slid0);
    let mut q = ss0;
    let mut iter = 1;
    let mut converged = q <= params.tol;
    while q > params.tol {
        iter += 1;
        let slid = slide_all(&slid0, sliders, &reference, params.slide)?;
        let ss = sum_sq_of_sum(&slid);
        slid0 = rotate_all(&reference, &slid);
        reference = cs_scale(&mean(&slid0));
        q = (ss0 - ss).abs();
        ss0 = ss;
        converged = q <= params.tol;
        if iter >= max_iter {
            break;
        }
    }
    Ok((slid0, reference, iter + 1, q, converged, iter - 1))
}

/// The sliding objective of aligned unit-size configurations against their
/// consensus: total bending energy (BE criterion) or Procrustes SS.
fn slide_objective(
    ya: &[Config],
    m: &Config,
    sliders: &Sliders,
    criterion: SlideCriterion,
) -> ShapeResult<f64> {
    Ok(match criterion {
        SlideCriterion::BendingEnergy if !sliders.planes.is_empty() => {
            let mats = sliding::plane_matrices(&sliders.planes, m);
            ya.iter()
                .map(|y| sliding::plane_bending_energy(y, m, &sliders.planes, &mats))
                .sum()
        }
        SlideCriterion::BendingEnergy => {
            let l = sliding::bending_energy_matrix(m)?;
            ya.iter().map(|y| sliding::bending_energy(y, m, &l)).sum()
        }
        SlideCriterion::ProcrustesDistance => ya.iter().map(|y| (y - m).norm_squared()).sum(),
    })
}

/// Converged sliding: every pass slides each **original** configuration
/// (rotated onto the current consensus) along its own tangents against the
/// consensus, re-centres and re-scales it, and re-runs the converged GPA.
/// Passes continue while the sliding objective (total bending energy or
/// Procrustes SS against the consensus) decreases by more than `slide_tol`
/// (relative); a pass that does not decrease it is discarded.
fn converged_slide(
    unit: &[Config],
    sliders: &Sliders,
    params: &GpaParams,
    max_iter: usize,
) -> ShapeResult<SlideOutcome> {
    let (mut ya, mut m, mut iterations, mut q, _) =
        iterate_fixed(unit, &unit[0], params.tol, max_iter);
    let mut objective = slide_objective(&ya, &m, sliders, params.slide)?;
    tracing::debug!("converged sliding: objective before sliding {objective:.6e}");
    let mut passes = 0;
    let mut converged = false;
    while passes < params.max_slide_passes {
        let start = rotate_all(&m, unit);
        let slid = slide_all(&start, sliders, &m, params.slide)?;
        let mut renorm = Vec::with_capacity(slid.len());
        for (i, s) in slid.iter().enumerate() {
            renorm.push(centre_scale(s, &format!("specimen {}", i + 1))?.0);
        }
        let (ya2, m2, it, q2, _) = iterate_fixed(&renorm, &m, params.tol, max_iter);
        let obj2 = slide_objective(&ya2, &m2, sliders, params.slide)?;
        tracing::debug!(
            "converged sliding pass {}: objective {obj2:.6e}",
            passes + 1
        );
        if obj2 >= objective {
            converged = true;
            break;
        }
        passes += 1;
        let gain = (objective - obj2) / objective;
        ya = ya2;
        m = m2;
        iterations += it;
        q = q2;
        objective = obj2;
        if gain < params.slide_tol {
            converged = true;
            break;
        }
    }
    Ok((ya, m, iterations, q, converged, passes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot2(a: f64) -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 2, &[a.cos(), -a.sin(), a.sin(), a.cos()])
    }

    #[test]
    fn rotation_onto_recovers_a_rotation_and_never_reflects() {
        let y = Config::from_row_slice(4, 2, &[0., 0., 2., 0., 2., 1., 0., 1.5]);
        let yc = centre(&y);
        let r = rot2(0.7);
        let target = &yc * &r;
        let got = rotation_onto(&target, &yc);
        assert!((&got - &r).amax() < 1e-12);
        // a mirrored target: the best proper rotation, det +1
        let mirror = DMatrix::from_row_slice(2, 2, &[1., 0., 0., -1.]);
        let got = rotation_onto(&(&yc * &mirror), &yc);
        assert!((got.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn gpa_of_rotated_scaled_copies_gives_identical_shapes() {
        let base = Config::from_row_slice(5, 2, &[0., 0., 3., 0., 3., 1., 1., 2., 0., 1.]);
        let configs: Vec<Config> = (0..4)
            .map(|i| {
                let mut c = &base * rot2(0.3 * i as f64) * (1.0 + i as f64);
                for mut r in c.row_iter_mut() {
                    r[0] += i as f64;
                }
                c
            })
            .collect();
        let names: Vec<String> = (1..=4).map(|i| i.to_string()).collect();
        let set = LandmarkSet::new(names.clone(), names, configs).unwrap();
        let r = gpa(&set, &Sliders::default(), &GpaParams::default()).unwrap();
        for c in &r.coords {
            assert!((c - &r.consensus).amax() < 1e-12);
        }
        assert!((centroid_size(&r.consensus) - 1.0).abs() < 1e-12);
        assert!((r.centroid_size[3] / r.centroid_size[0] - 4.0).abs() < 1e-12);
    }

    #[test]
    fn one_specimen_and_bad_params_are_errors() {
        let c = Config::from_row_slice(3, 2, &[0., 0., 1., 0., 0., 1.]);
        let set = LandmarkSet::new(vec!["a".into()], vec!["a".into()], vec![c]).unwrap();
        assert!(matches!(
            gpa(&set, &Sliders::default(), &GpaParams::default()),
            Err(ShapeError::TooFewSpecimens { .. })
        ));
        let p = GpaParams {
            tol: -1.0,
            ..GpaParams::default()
        };
        assert!(p.validate().is_err());
    }
}
