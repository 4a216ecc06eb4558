//! Degenerate geometry has a tested, documented behaviour (issue 14; see
//! docs/bad-input.md): a slice with one airway pixel is measured with finite
//! numbers, an empty slice gives no rows, and a thin-plate spline on
//! collinear, coincident or non-finite control points is an error value, not
//! a NaN.

use ndarray::Array2;
use rhinomorph::csa::{CsaParams, SliceParts, measure_slice};
use rhinomorph::register::{Tps2, TpsError};
use rhinomorph::skeleton::{Passage, Side};

fn one_pixel() -> (Array2<Option<Side>>, Array2<Option<Passage>>) {
    let mut side = Array2::from_elem((5, 5), None);
    let mut passage = Array2::from_elem((5, 5), None);
    side[(2, 2)] = Some(Side::Right);
    passage[(2, 2)] = Some(Passage::Inferior);
    (side, passage)
}

#[test]
fn a_slice_with_one_pixel_has_finite_area_perimeter_and_diameter() {
    let (side, passage) = one_pixel();
    let parts = SliceParts {
        side: side.view(),
        passage: passage.view(),
    };
    for smoothing in [0, CsaParams::default().smoothing_iterations] {
        let p = CsaParams {
            smoothing_iterations: smoothing,
        };
        // 0.5 mm pixels in the normalised frame, true size × 1.2.
        let rows = measure_slice(parts, 10.0, 0.5, 1.2, &p).unwrap();
        assert!(!rows.is_empty());
        for r in &rows {
            eprintln!("smoothing {smoothing}: {r:?}");
            assert_eq!(r.side, Side::Right, "{r:?}");
            assert_eq!(r.pixels, 1);
            // One pixel: (0.5 × 1.2)² mm².
            assert!((r.area_mm2 - 0.36).abs() < 1e-12, "{r:?}");
            // Its contour is at most the pixel's square (4 × 0.6 mm) and not zero.
            assert!(
                r.perimeter_mm > 0.0 && r.perimeter_mm <= 2.4 + 1e-9,
                "{r:?}"
            );
            let d = r.hydraulic_diameter_mm.unwrap();
            assert!((d - 4.0 * r.area_mm2 / r.perimeter_mm).abs() < 1e-12);
            assert!(d.is_finite());
        }
    }
    // An empty slice: no rows (nothing to divide by zero).
    let empty_side = Array2::from_elem((5, 5), None);
    let empty_passage = Array2::from_elem((5, 5), None);
    let rows = measure_slice(
        SliceParts {
            side: empty_side.view(),
            passage: empty_passage.view(),
        },
        10.0,
        0.5,
        1.0,
        &CsaParams::default(),
    )
    .unwrap();
    assert!(rows.is_empty(), "{rows:?}");
}

#[test]
fn splines_on_collinear_coincident_or_non_finite_points_are_errors() {
    let line: Vec<[f64; 2]> = (0..6).map(|i| [i as f64, 2.0 * i as f64 + 1.0]).collect();
    let moved: Vec<[f64; 2]> = line.iter().map(|p| [p[0] + 1.0, p[1]]).collect();
    for lambda in [0.0, 10.0] {
        match Tps2::fit(&line, &moved, lambda) {
            Err(TpsError::Degenerate(m)) => eprintln!("collinear, λ {lambda}: {m}"),
            other => panic!("collinear points gave {other:?}"),
        }
    }
    let same = vec![[1.0, 1.0]; 4];
    assert!(matches!(
        Tps2::fit(&same, &same, 1.0),
        Err(TpsError::Degenerate(_))
    ));
    let two = [[0.0, 0.0], [1.0, 0.0]];
    assert!(matches!(
        Tps2::fit(&two, &two, 0.0),
        Err(TpsError::Degenerate(_))
    ));
    let mut nan = line.clone();
    nan[2] = [f64::NAN, 0.0];
    nan[0] = [0.0, 5.0];
    assert!(matches!(
        Tps2::fit(&nan, &moved, 1.0),
        Err(TpsError::NonFinite(_))
    ));
    // Three points off a line fit, and the fit maps them finitely.
    let tri = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
    let t = Tps2::fit(&tri, &tri, 0.0).unwrap();
    let q = t.apply([0.3, 0.3]);
    assert!(
        (q[0] - 0.3).abs() < 1e-9 && (q[1] - 0.3).abs() < 1e-9,
        "{q:?}"
    );
}
