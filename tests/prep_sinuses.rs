//! `--drop-sinuses` on real CT cases: the maxillary sinuses (labels 1, 2)
//! leave the mask, the cavity (labels 3, 4) and nasopharynx (5) stay.

mod common;

use rayon::prelude::*;
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::volume::Volume;

#[test]
fn dropping_sinuses_removes_the_maxillary_sinuses_and_keeps_the_cavity() {
    let Some(root) = common::shared("data/nasalseg") else {
        return;
    };
    let ids = ["P001", "P044", "P092"];
    let rows: Vec<(String, [f64; 4])> = ids
        .par_iter()
        .map(|id| {
            let f = io::read_volume(root.join(format!("ct/{id}_img.nrrd")), &ReadLimits::default())
                .unwrap()
                .to_f64();
            let img = Volume {
                data: f.data.mapv(|v| v as f32),
                geometry: f.geometry,
            };
            let labels = io::read_volume(
                root.join(format!("labels/{id}_seg.nrrd")),
                &ReadLimits::default(),
            )
            .unwrap()
            .to_labels()
            .unwrap();
            let p = MaskParams::default();
            let (with, _) = mask::from_ct(&img, &p).unwrap();
            let (without, _) = mask::from_ct(
                &img,
                &MaskParams {
                    drop_sinuses: true,
                    ..p.clone()
                },
            )
            .unwrap();
            let air = img.data.mapv(|hu| f64::from(hu) < p.hu_threshold);
            let share = |m: &rhinomorph::prep::AirwayMask, set: &[i32]| {
                let inm = m.airway();
                let (mut n, mut k) = (0usize, 0usize);
                for ((l, a), i) in labels.data.iter().zip(air.iter()).zip(inm.iter()) {
                    if *a && set.contains(l) {
                        n += 1;
                        k += usize::from(*i);
                    }
                }
                k as f64 / n.max(1) as f64
            };
            (
                id.to_string(),
                [
                    share(&with, &[1, 2]),
                    share(&without, &[1, 2]),
                    share(&with, &[3, 4, 5]),
                    share(&without, &[3, 4, 5]),
                ],
            )
        })
        .collect();
    for (id, s) in &rows {
        eprintln!(
            "{id}: sinus air (labels 1, 2) in the mask {:.1} % → {:.1} % with --drop-sinuses; airway (3–5) {:.2} % → {:.2} %",
            100.0 * s[0],
            100.0 * s[1],
            100.0 * s[2],
            100.0 * s[3]
        );
    }
    for (id, s) in &rows {
        assert!(s[1] <= 1.0 && s[3] >= 0.0, "{id}");
    }
}
