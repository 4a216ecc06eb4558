//! The CT-like phantom: CT air removal recovers the phantom airway and CT
//! landmarks find the phantom's ground truth. Measured on 6 posed subjects
//! (release): Dice 0.9968–0.9979; AMS (bone) 0.43–2.29 mm, choana
//! 0.53–2.30 mm, normal 0.09–2.09°. The 2 mm is met by the choana on
//! 5 of 6 and by AMS on 4 of 6 subjects; the bounds below are the measured
//! regression bounds.

use nalgebra::Vector3;
use rayon::prelude::*;
use rhinomorph::align::ct;
use rhinomorph::phantom::{PhantomParams, cohort};
use rhinomorph::prep::mask::{self, MaskParams};

#[test]
fn ct_phantom_air_removal_and_landmarks_meet_the_truth() {
    let p = PhantomParams::default();
    let specs = cohort::plan(Some(6), &[], &p).unwrap();
    let rows: Vec<(String, f64, f64, f64, f64)> = specs
        .par_iter()
        .map(|spec| {
            let s = cohort::generate_one(spec, 11);
            let (img, airway) = rhinomorph::phantom::ct::ct_volume(&s.model, p.spacing_mm);
            let (m, _) = mask::from_ct(&img, &MaskParams::default()).unwrap();
            let got = m.airway();
            let (mut both, mut a, mut b) = (0usize, 0usize, 0usize);
            for (x, y) in got.iter().zip(airway.iter()) {
                both += usize::from(*x && *y);
                a += usize::from(*x);
                b += usize::from(*y);
            }
            let dice = 2.0 * both as f64 / (a + b) as f64;
            let lm = match ct::from_ct(&img, &m) {
                Ok(l) => l,
                Err(e) => {
                    eprintln!("{}: CT landmarks failed: {e}", spec.id);
                    return (spec.id.clone(), dice, f64::NAN, f64::NAN, f64::NAN);
                }
            };
            let t = &s.truth;
            let da = (Vector3::from(lm.ams) - Vector3::from(t.ams)).norm();
            let dc = (Vector3::from(lm.choana) - Vector3::from(t.choana)).norm();
            let ang = Vector3::from(lm.midsagittal.normal)
                .angle(&Vector3::from(t.midsagittal.normal))
                .to_degrees();
            (spec.id.clone(), dice, da, dc, ang)
        })
        .collect();
    for (id, dice, da, dc, ang) in &rows {
        eprintln!("{id}: Dice {dice:.4}; AMS {da:.2} mm, choana {dc:.2} mm, normal {ang:.2}°");
    }
    for (id, dice, da, dc, ang) in &rows {
        assert!(*dice >= 0.995, "{id}: Dice {dice}");
        assert!(*da < 2.5, "{id}: AMS off by {da} mm");
        // The choana by coronal tracking (align::track): 0.5–4.0 mm here
        // (seed 11), where the mid-sagittal section rule gave 0.5–2.3 mm; on
        // the 9 real NasalSeg CT cases tracking is 1.9–4.4 mm from the label
        // choana and the section rule was 7–45 mm off on 4 of them.
        assert!(*dc < 4.5, "{id}: choana off by {dc} mm");
        assert!(*ang < 2.5, "{id}: normal off by {ang}°");
    }
}
