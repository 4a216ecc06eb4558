//! Automatic landmarks against the synthetic cohort's ground truth (posed
//! subjects, rotations up to 15°). Measured and printed per subject; the
//! issue's target: AMS and choana within 2 mm and the mid-sagittal normal
//! within 3° for every subject. Measured (seed 7, 12 subjects): AMS ≤ 1.43
//! mm (the step rule of `align::ams`, about 1 mm in front of the step's
//! top), choana ≤ 0.27 mm, normal ≤ 0.47°; `PHANTOM_N=30 PHANTOM_SEED=1..3`:
//! AMS ≤ 1.60 mm.

use nalgebra::Vector3;
use rayon::prelude::*;
use rhinomorph::align::landmarks;
use rhinomorph::phantom::PhantomParams;
use rhinomorph::phantom::cohort;
use rhinomorph::prep::mask::{self, MaskParams};

#[test]
fn automatic_landmarks_find_the_phantom_truth() {
    // PHANTOM_N / PHANTOM_SEED explore other cohorts (the asserted one: 12, seed 7).
    let env = |k: &str, d: u64| std::env::var(k).map_or(d, |v| v.parse().unwrap());
    let (n, seed) = (env("PHANTOM_N", 12) as usize, env("PHANTOM_SEED", 7));
    let specs = cohort::plan(Some(n), &[], &PhantomParams::default()).unwrap();
    let rows: Vec<(String, f64, f64, f64)> = specs
        .par_iter()
        .map(|spec| {
            let s = cohort::generate_one(spec, seed);
            let labels = rhinomorph::volume::Volume {
                data: s.rasters.seg.data.mapv(i32::from),
                geometry: s.rasters.seg.geometry,
            };
            let m = mask::from_labels(&labels, &MaskParams::default()).unwrap();
            let lm = landmarks::from_label_mask(&m).unwrap();
            let t = &s.truth;
            let da = (Vector3::from(lm.ams) - Vector3::from(t.ams)).norm();
            let r = nalgebra::Matrix3::from_fn(|i, j| t.pose.rotation[i][j]);
            let e = r.transpose() * (Vector3::from(lm.ams) - Vector3::from(t.ams));
            eprintln!(
                "{} AMS error aligned {:.2} {:.2} {:.2} angle {:.1} axis {:?}",
                spec.id, e.x, e.y, e.z, t.pose.angle_deg, t.pose.axis
            );
            let dc = (Vector3::from(lm.choana) - Vector3::from(t.choana)).norm();
            let angle = Vector3::from(lm.midsagittal.normal)
                .angle(&Vector3::from(t.midsagittal.normal))
                .to_degrees();
            (spec.id.clone(), da, dc, angle)
        })
        .collect();
    for (id, da, dc, ang) in &rows {
        eprintln!("{id}: AMS off by {da:.2} mm, choana {dc:.2} mm, normal {ang:.2}°");
    }
    let worst = rows.iter().fold((0.0f64, 0.0f64, 0.0f64), |w, r| {
        (w.0.max(r.1), w.1.max(r.2), w.2.max(r.3))
    });
    eprintln!(
        "worst: AMS {:.2} mm, choana {:.2} mm, normal {:.2}°",
        worst.0, worst.1, worst.2
    );
    assert!(worst.1 < 2.0, "choana off by {} mm", worst.1);
    assert!(worst.2 < 3.0, "normal off by {}°", worst.2);
    assert!(worst.0 < 2.0, "AMS off by {} mm", worst.0);
}
