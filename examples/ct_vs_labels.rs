//! The CT path against the label path, subject by subject, on the NasalSeg
//! cases that have a CT: `cargo run --release --example ct_vs_labels [-- IDS]`.
//!
//! Per case: the CT landmarks (as `analyses/nasalseg-ct.toml` finds them:
//! `drop_sinuses`, `ams = "floor"`) against the labels' landmarks (distance
//! and LPS difference, mm), the two AMS–choana distances, and the slice
//! stacks of the normalised frame (default slicing): airway pixels of the
//! label stack, of the CT stack, the Dice of the two (each with its own
//! landmarks) and the Dice of the CT mask sliced with the *label*
//! landmarks (what is left is the mask, not the landmarks). At the end the
//! Dice of the median masks (pixels covered by ≥ n/2 subjects) of the
//! aligned stacks, without registration: a cheap proxy of the study's
//! average-vs-average Dice (`tests/run_ct.rs`).
//!
//! Environment: `HU` (threshold, default −400), `DROP=0` (keep the
//! sinuses), `AMS=bone`, `TRACKED=1` (only the air the landmark tracking
//! holds), `RESTORE_MM`, `GROWTH_MM` (the outside-air removal's).
use rhinomorph::align::{Alignment, air, ct, landmarks, transform::NORMALISED_AMS_CHOANA_MM};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::slice::{self, SliceParams, SliceStack};
use rhinomorph::volume::Volume;
use std::collections::HashMap;

fn env_f(name: &str) -> Option<f64> {
    std::env::var(name).ok().map(|v| v.parse().expect(name))
}

/// Pixel keys (ix, y in slices, iz) of a stack's airway.
fn keys(s: &SliceStack) -> Vec<(usize, i64, usize)> {
    let k0 = (s.origin_mm[1] / s.spacing_mm).round() as i64;
    s.classes
        .indexed_iter()
        .filter(|(_, c)| **c != 0)
        .map(|((ix, iy, iz), _)| (ix, k0 + iy as i64, iz))
        .collect()
}

fn main() -> anyhow::Result<()> {
    let root = std::path::PathBuf::from("../shared/data/nasalseg");
    let mut ids: Vec<String> = std::env::args().skip(1).collect();
    if ids.is_empty() {
        ids = [
            "P001", "P016", "P029", "P044", "P059", "P074", "P092", "P105", "P119",
        ]
        .map(String::from)
        .to_vec();
    }
    let mut p = MaskParams::default();
    if let Some(h) = env_f("HU") {
        p.hu_threshold = h;
    }
    if let Some(v) = env_f("RESTORE_MM") {
        p.restore_mm = v;
    }
    if let Some(v) = env_f("GROWTH_MM") {
        p.growth_mm = v;
    }
    let drop = std::env::var("DROP").map_or(true, |v| v != "0");
    let ams_from = match std::env::var("AMS").as_deref() {
        Ok("bone") => ct::CtAms::Bone,
        _ => ct::CtAms::Floor,
    };
    let tracked_only = std::env::var("TRACKED").is_ok_and(|v| v == "1");
    let sp = SliceParams::default();
    let mut votes: [HashMap<(usize, i64, usize), usize>; 3] =
        [HashMap::new(), HashMap::new(), HashMap::new()];
    println!(
        "case   dAMS  [dx dy dz]            dCh   [dx dy dz]          AC_ct AC_lab  px_lab  px_ct  Dice  Dice_labLM"
    );
    let (mut sd, mut sdl) = (0.0, 0.0);
    for id in &ids {
        let f = io::read_volume(
            root.join(format!("ct/{id}_img.nrrd")),
            &ReadLimits::default(),
        )?
        .to_f64();
        let img = Volume {
            data: f.data.mapv(|v| v as f32),
            geometry: f.geometry,
        };
        let labels = io::read_volume(
            root.join(format!("labels/{id}_seg.nrrd")),
            &ReadLimits::default(),
        )?
        .to_labels()
        .unwrap();
        let lm_mask = mask::from_labels(&labels, &MaskParams::default())?;
        let ll = landmarks::from_label_mask(&lm_mask)?;
        let (mut m, _) = mask::from_ct(&img, &p)?;
        if drop {
            m = ct::drop_sinuses(&m, &p)?.0;
        }
        let cl = ct::from_ct_with(&img, &m, ams_from)?;
        let pl = &cl.midsagittal;
        if tracked_only {
            if let Some(t) = air::plane_and_choana(&m)?.3 {
                ndarray::Zip::from(&mut m.classes.data)
                    .and(&t.classes)
                    .for_each(|v, &c| *v = if c == 0 { 0 } else { *v });
            }
        }
        let m = air::split_by_plane(&m, pl.point.into(), pl.normal.into());
        let d = |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|k| a[k] - b[k]);
        let n = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let (da, dc) = (d(cl.ams, ll.ams), d(cl.choana, ll.choana));
        let al = Alignment::from_landmarks(&ll, NORMALISED_AMS_CHOANA_MM)?;
        let ac = Alignment::from_landmarks(&cl, NORMALISED_AMS_CHOANA_MM)?;
        let s_lab = slice::slice(&lm_mask, &al, &sp)?;
        let s_ct = slice::slice(&m, &ac, &sp)?;
        let s_ct_l = slice::slice(&m, &al, &sp)?;
        let cnt = |s: &SliceStack| s.classes.iter().filter(|c| **c != 0).count();
        let (dice, dice_l) = (s_ct.airway_dice(&s_lab), s_ct_l.airway_dice(&s_lab));
        sd += dice;
        sdl += dice_l;
        println!(
            "{id}  {:5.1} {:5.1?}  {:5.1} {:5.1?}  {:5.1} {:5.1}  {:6} {:6}  {:.3}  {:.3}",
            n(da),
            da,
            n(dc),
            dc,
            cl.ams_choana_mm(),
            ll.ams_choana_mm(),
            cnt(&s_lab),
            cnt(&s_ct),
            dice,
            dice_l
        );
        for (v, s) in votes.iter_mut().zip([&s_ct, &s_lab, &s_ct_l]) {
            for k in keys(s) {
                *v.entry(k).or_default() += 1;
            }
        }
    }
    let nsub = ids.len() as f64;
    let med: Vec<std::collections::HashSet<_>> = votes
        .iter()
        .map(|v| {
            v.iter()
                .filter(|(_, c)| **c as f64 >= nsub / 2.0)
                .map(|(k, _)| *k)
                .collect()
        })
        .collect();
    let dice = |a: &std::collections::HashSet<_>, b: &std::collections::HashSet<_>| {
        2.0 * a.intersection(b).count() as f64 / (a.len() + b.len()) as f64
    };
    println!(
        "mean Dice {:.3} (label landmarks {:.3}); aligned median masks: CT {} px, labels {} px, \
         Dice {:.3}; CT with label landmarks {} px, Dice {:.3}",
        sd / nsub,
        sdl / nsub,
        med[0].len(),
        med[1].len(),
        dice(&med[0], &med[1]),
        med[2].len(),
        dice(&med[2], &med[1]),
    );
    Ok(())
}
