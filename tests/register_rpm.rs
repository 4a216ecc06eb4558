//! TPS-RPM on synthetic skeletons: a known smooth warp is recovered with
//! outliers added (issue acceptance: mean error < 0.5 pixel of 0.25 mm).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rhinomorph::register::{Deformation, RpmParams, TemplatePoints, decimate, register};
use rhinomorph::template::rdp;

const PIXEL: f64 = 0.25;

/// Curves of a nasal-like skeleton (mm), curved everywhere so that a
/// warp is observable along them too (on a straight line, sliding along the
/// line is invisible to any point matcher): a wavy septal curve, a lateral
/// hook (middle meatus), a lower hooked branch (inferior meatus) and an arc.
fn curves() -> Vec<Vec<[f64; 2]>> {
    let sample = |f: &dyn Fn(f64) -> [f64; 2]| -> Vec<[f64; 2]> {
        (0..=400).map(|i| f(i as f64 / 400.0)).collect()
    };
    vec![
        sample(&|t| {
            let z = 18.0 - 28.0 * t;
            [-2.0 + 1.5 * (z / 4.0).sin(), z]
        }),
        sample(&|t| [-2.0 - 10.0 * t, 4.0 - 6.0 * t + 5.0 * t * t]),
        sample(&|t| [-2.0 - 7.0 * t, -10.0 - 4.5 * t.sqrt()]),
        sample(&|t| {
            let a = std::f64::consts::PI * (0.2 + 1.1 * t);
            [-6.0 + 5.0 * a.cos(), -14.0 - 5.0 * a.sin()]
        }),
    ]
}

fn warp(p: [f64; 2]) -> [f64; 2] {
    [
        p[0] + 0.3 + 1.0 * (p[1] / 8.0).sin(),
        p[1] - 0.2 + 0.8 * (p[0] / 6.0).cos(),
    ]
}

/// Pixel centres of a set of densely sampled curves.
fn rasterise(curves: &[Vec<[f64; 2]>]) -> Vec<[f64; 2]> {
    let mut px: Vec<(i64, i64)> = curves
        .iter()
        .flatten()
        .map(|p| ((p[0] / PIXEL).round() as i64, (p[1] / PIXEL).round() as i64))
        .collect();
    px.sort();
    px.dedup();
    px.into_iter()
        .map(|(i, j)| [i as f64 * PIXEL, j as f64 * PIXEL])
        .collect()
}

fn control_points(curves: &[Vec<[f64; 2]>]) -> Vec<[f64; 2]> {
    let mut c: Vec<[f64; 2]> = Vec::new();
    for l in curves {
        for i in rdp::simplify(l, 0.5) {
            let p = l[i];
            if c.iter().all(|q| (q[0] - p[0]).hypot(q[1] - p[1]) > 0.5) {
                c.push(p);
            }
        }
    }
    // Interior points so the spline has support along every curve.
    for l in curves {
        for i in (0..l.len()).step_by(l.len() / 4) {
            let p = l[i];
            if c.iter().all(|q| (q[0] - p[0]).hypot(q[1] - p[1]) > 1.5) {
                c.push(p);
            }
        }
    }
    c
}

fn dec(p: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let v: Vec<([f64; 2], ())> = p.iter().map(|q| (*q, ())).collect();
    decimate(&v, 0.75).into_iter().map(|q| q.0).collect()
}

/// The template (control points + decimated skeleton pixels), and a target:
/// the template's own points moved by the warp (`resample = false`, the
/// classical RPM experiment: a correspondence exists) or the warped curves
/// rasterised and decimated anew (`resample = true`: the points sample the
/// curves differently), plus outliers uniform over the bounding box.
fn setup(outlier_share: f64, seed: u64, resample: bool) -> (TemplatePoints, Vec<[f64; 2]>) {
    let cs = curves();
    let template = dec(&rasterise(&cs));
    let mut target: Vec<[f64; 2]> = if resample {
        let warped: Vec<Vec<[f64; 2]>> = cs
            .iter()
            .map(|l| l.iter().map(|p| warp(*p)).collect())
            .collect();
        dec(&rasterise(&warped))
    } else {
        template.iter().map(|p| warp(*p)).collect()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n_out = (outlier_share * target.len() as f64 / (1.0 - outlier_share)).round() as usize;
    for _ in 0..n_out {
        target.push([rng.random_range(-16.0..4.0), rng.random_range(-22.0..20.0)]);
    }
    (
        TemplatePoints::new(&control_points(&cs), template, 2.0),
        target,
    )
}

/// Mean error of the fitted spline against the true warp at every template
/// skeleton pixel, and mean distance of the moved pixels to the true warped curves.
fn errors(tp: &TemplatePoints, control: &[[f64; 2]]) -> (f64, f64) {
    let (basis, _) = tp.spline.as_ref().unwrap();
    let f = basis.spline(&rhinomorph::register::tps::to_matrix(control));
    let px = rasterise(&curves());
    let dense: Vec<[f64; 2]> = curves().iter().flatten().map(|p| warp(*p)).collect();
    let (mut e, mut d) = (0.0, 0.0);
    for p in &px {
        let (a, b) = (f.apply(*p), warp(*p));
        e += (a[0] - b[0]).hypot(a[1] - b[1]);
        d += dense
            .iter()
            .map(|q| (a[0] - q[0]).hypot(a[1] - q[1]))
            .fold(f64::INFINITY, f64::min);
    }
    (e / px.len() as f64, d / px.len() as f64)
}

fn mean_displacement() -> f64 {
    let px = rasterise(&curves());
    px.iter()
        .map(|p| {
            let w = warp(*p);
            (w[0] - p[0]).hypot(w[1] - p[1])
        })
        .sum::<f64>()
        / px.len() as f64
}

#[test]
fn recovers_a_smooth_warp_with_20_percent_outliers() {
    let before = mean_displacement();
    assert!(before > 0.8, "the warp must be a real one: {before}");
    let (tp, target) = setup(0.2, 7, false);
    assert!(tp.spline.is_ok());
    for lambda in [1.0, 10.0] {
        let r = register(
            &tp,
            &target,
            Deformation::Tps { lambda },
            &RpmParams::default(),
        );
        assert!(r.failure.is_none(), "{:?}", r.failure);
        let (e, d) = errors(&tp, &r.control);
        println!(
            "λ = {lambda}: K = {}, N = {}, M = {} (20 % outliers): mean error {e:.4} mm \
             ({before:.3} mm before), distance to the warped curves {d:.4} mm, converged {}, {} updates",
            tp.control.len(),
            tp.points.len(),
            target.len(),
            r.converged,
            r.iterations
        );
        assert!(
            e < 0.5 * PIXEL,
            "λ = {lambda}: mean error {e} mm ≥ half a pixel"
        );
        assert!(r.converged);
        // Outliers are recognised: no template point corresponds to one.
        let n_in = tp.points.len();
        let to_outlier = r
            .correspondence
            .iter()
            .filter(|c| c.is_some_and(|i| i as usize >= n_in))
            .count();
        assert!(
            to_outlier * 50 < n_in,
            "{to_outlier} template points matched outliers"
        );
    }
}

#[test]
fn resampled_curves_are_matched_up_to_sliding_along_them() {
    // When the target samples the warped curves anew, the along-curve
    // position is only weakly observable (aperture problem): the moved
    // skeleton must lie on the warped curves; the pointwise error is reported.
    let (tp, target) = setup(0.2, 7, true);
    let r = register(
        &tp,
        &target,
        Deformation::Tps { lambda: 10.0 },
        &RpmParams::default(),
    );
    let (e, d) = errors(&tp, &r.control);
    println!(
        "resampled target, λ = 10: distance to the warped curves {d:.4} mm, pointwise error {e:.4} mm"
    );
    assert!(
        d < 0.5 * PIXEL,
        "moved skeleton {d} mm from the warped curves"
    );
    assert!(e < 0.5, "pointwise error {e} mm");
}

#[test]
fn affine_displacement_is_recovered_exactly_enough_at_any_stiffness() {
    // A pure translation + small rotation has zero bending energy: every λ,
    // including very stiff ones, must recover it.
    let cs = curves();
    let (c, s) = (0.05f64.cos(), 0.05f64.sin());
    let aff = |p: [f64; 2]| [c * p[0] - s * p[1] + 0.8, s * p[0] + c * p[1] - 0.6];
    let template = dec(&rasterise(&cs));
    let target: Vec<[f64; 2]> = template.iter().map(|p| aff(*p)).collect();
    let control = control_points(&cs);
    let tp = TemplatePoints::new(&control, template, 2.0);
    for lambda in [0.1, 100.0, 1e4] {
        let r = register(
            &tp,
            &target,
            Deformation::Tps { lambda },
            &RpmParams::default(),
        );
        let e = control
            .iter()
            .zip(&r.control)
            .map(|(p, y)| {
                let w = aff(*p);
                (w[0] - y[0]).hypot(w[1] - y[1])
            })
            .sum::<f64>()
            / control.len() as f64;
        assert!(e < 0.1, "λ = {lambda}: control point error {e} mm");
    }
    // The rigid baseline recovers it too.
    let r = register(&tp, &target, Deformation::Rigid, &RpmParams::default());
    assert!(r.mean_dist_mm < 0.05, "{}", r.mean_dist_mm);
}

#[test]
fn degenerate_inputs_are_values_not_panics() {
    let (tp, _) = setup(0.0, 1, false);
    // Empty and tiny targets.
    for t in [vec![], vec![[0.0, 0.0], [1.0, 1.0]]] {
        let r = register(
            &tp,
            &t,
            Deformation::Tps { lambda: 1.0 },
            &RpmParams::default(),
        );
        assert!(r.failure.is_some() && !r.converged);
        assert_eq!(r.control, tp.control);
    }
    let r = register(
        &tp,
        &[[f64::NAN, 0.0], [1.0, 0.0], [0.0, 1.0]],
        Deformation::Tps { lambda: 1.0 },
        &RpmParams::default(),
    );
    assert!(r.failure.is_some());
    // Collinear control points: registered rigidly, with the reason.
    let line: Vec<[f64; 2]> = (0..5).map(|i| [0.0, i as f64]).collect();
    let pts: Vec<[f64; 2]> = (0..40).map(|i| [0.0, i as f64 * 0.1]).collect();
    let tp = TemplatePoints::new(&line, pts.clone(), 2.0);
    let moved: Vec<[f64; 2]> = pts.iter().map(|p| [p[0] + 0.5, p[1]]).collect();
    let r = register(
        &tp,
        &moved,
        Deformation::Tps { lambda: 1.0 },
        &RpmParams::default(),
    );
    assert!(r.fallback.is_some() && r.failure.is_none());
    assert!(
        r.control.iter().all(|c| (c[0] - 0.5).abs() < 0.05),
        "{:?}",
        r.control
    );
}
