//! CT landmarks on the 9 real CT cases against the landmarks of their label
//! maps (printed per case).
//!
//! Measured (release, this session): the CT septum plane is within 0.2–5.6°
//! of the label plane; the choana within 0.5–1.7 mm on 4 cases but 7–45 mm
//! off on 4 (the midline air picked is not the nasopharynx's); the bone AMS
//! 8–17 mm from the label surrogate (session 10, against the step rule:
//! 5–24 mm); P044 fails (no bone in the window, the
//! floor found is the oral air below the palate). These are regression
//! bounds on what works (the plane, the share of cases that get landmarks),
//! not the target.

mod common;

use nalgebra::Vector3;
use rayon::prelude::*;
use rhinomorph::align::{ct, landmarks};
use rhinomorph::prep::mask::{self, MaskParams};

use common::NASALSEG_CT_IDS as IDS;

fn d(a: [f64; 3], b: [f64; 3]) -> f64 {
    (Vector3::from(a) - Vector3::from(b)).norm()
}

#[test]
fn ct_landmarks_agree_with_the_label_landmarks_of_the_same_case() {
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let rows: Vec<(String, f64, f64, f64, f64, f64)> = IDS
        .par_iter()
        .map(|id| {
            let (img, labels) = common::nasalseg_ct_case(&root, id);
            let p = MaskParams::default();
            let (m, _) = mask::from_ct(&img, &p).unwrap();
            let lc = match ct::from_ct(&img, &m) {
                Ok(l) => l,
                Err(e) => {
                    eprintln!("{id}: CT landmarks failed: {e}");
                    return (
                        id.to_string(),
                        f64::NAN,
                        f64::NAN,
                        f64::NAN,
                        f64::NAN,
                        f64::NAN,
                    );
                }
            };
            let ll = landmarks::from_label_mask(&mask::from_labels(&labels, &p).unwrap()).unwrap();
            let ang = Vector3::from(lc.midsagittal.normal)
                .angle(&Vector3::from(ll.midsagittal.normal))
                .to_degrees();
            let ams_vs_kink = d(lc.ams, ll.ams);
            (
                id.to_string(),
                ams_vs_kink,
                d(lc.choana, ll.choana),
                ang,
                lc.ams_choana_mm(),
                ll.ams_choana_mm(),
            )
        })
        .collect();
    for (id, da, dc, ang, dct, dlab) in &rows {
        eprintln!(
            "{id}: CT vs label landmarks: AMS {da:.2} mm, choana {dc:.2} mm, normal {ang:.2}°; AMS–choana CT {dct:.1} mm, labels {dlab:.1} mm"
        );
    }
    let w = rows
        .iter()
        .filter(|r| r.1.is_finite())
        .fold([0.0f64; 3], |w, r| {
            [w[0].max(r.1), w[1].max(r.2), w[2].max(r.3)]
        });
    eprintln!(
        "worst: AMS {:.2} mm, choana {:.2} mm, normal {:.2}°",
        w[0], w[1], w[2]
    );
    let ok: Vec<_> = rows.iter().filter(|r| r.1.is_finite()).collect();
    assert_eq!(ok.len(), 9, "only {} of 9 cases got CT landmarks", ok.len());
    for r in &ok {
        // Measured: choana 0.2–4.2 mm (the septum-share plane, session 21;
        // 1.9–4.4 mm at the join), planes ≤ 6.8° (P044).
        assert!(
            r.2 < 5.0,
            "{}: CT choana {} mm off the label choana",
            r.0,
            r.2
        );
        assert!(
            r.3 < 7.0,
            "{}: CT septum plane {}° off the label plane",
            r.0,
            r.3
        );
        // Bone AMS vs the label surrogate (the top of the step down into
        // the vestibule): different points, 5.1–23.5 mm apart (P059 23.5,
        // P092 13.4, the others ≤ 12.0; with the trough rule before, 6.7–17.7).
        assert!(r.1 < 25.0, "{}: CT AMS {} mm off the label AMS", r.0, r.1);
    }
}
