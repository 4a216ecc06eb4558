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
    let mut hist = [[[0usize; 12]; 20]; 2];
    for id in &ids {
        let img = io::read_volume(
            root.join(format!("ct/{id}_img.nrrd")),
            &ReadLimits::default(),
        )?
        .to_f32();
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
        if let Some(neck) = env_f("NECK2") {
            let mut p2 = p.clone();
            p2.sinus_neck_mm = neck;
            p2.sinus_min_core_mm3 = env_f("CORE2").unwrap_or(50.0);
            p2.sinus_growth_mm = env_f("GROW2").unwrap_or(0.5);
            let before = m.count();
            let r;
            (m, r) = ct::drop_sinuses(&m, &p2)?;
            let lost = ndarray::Zip::from(&m.classes.data)
                .and(&labels.data)
                .fold(0usize, |n, &v, &l| {
                    n + usize::from(v == 0 && (3..=5).contains(&l))
                });
            let lab_in_before = lost; // printed with the removal
            eprintln!(
                "{id}: second pass {} chambers, {} of {} voxels removed; label 3-5 voxels off the mask now {}",
                r.chambers,
                before - m.count(),
                before,
                lab_in_before
            );
        }
        let mut cl = ct::from_ct_with(&img, &m, ams_from)?;
        match std::env::var("ORACLE").as_deref() {
            Ok("ams") => cl.ams = ll.ams,
            Ok("choana") => cl.choana = ll.choana,
            Ok("plane") => cl.midsagittal = ll.midsagittal,
            _ => {}
        }
        if drop {
            m = ct::finish_sinus_drop(&m, &img, &cl).0;
        }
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
        if std::env::var("YEXT").is_ok() {
            // Airway pixels per slice behind y = 70 mm (normalised), label and CT.
            let per_y = |s: &SliceStack| {
                let mut c = std::collections::BTreeMap::<i64, usize>::new();
                for (_, y, _) in keys(s) {
                    *c.entry(y).or_default() += 1;
                }
                c
            };
            let (pl, pc) = (per_y(&s_lab), per_y(&s_ct));
            let row = |c: &std::collections::BTreeMap<i64, usize>| {
                (70..=95)
                    .map(|y| format!("{:5}", c.get(&y).copied().unwrap_or(0)))
                    .collect::<String>()
            };
            println!("  y 70..95 label {}", row(&pl));
            println!("  y 70..95 CT    {}", row(&pc));
        }
        if std::env::var("HIST").is_ok() {
            let lab: std::collections::HashSet<_> = keys(&s_lab).into_iter().collect();
            for (k, set) in [(0usize, keys(&s_lab)), (1usize, keys(&s_ct_l))] {
                for (ix, y, iz) in set {
                    if k == 1 && lab.contains(&(ix, y, iz)) {
                        continue;
                    }
                    if !(0..=60).contains(&y) {
                        continue;
                    }
                    let x = s_lab.origin_mm[0] + ix as f64 * s_lab.pixel_mm;
                    let z = s_lab.origin_mm[2] + iz as f64 * s_lab.pixel_mm;
                    let (bx, bz) = ((x.abs() / 2.0) as usize, ((z + 20.0) / 4.0).floor());
                    if !(0.0..20.0).contains(&bz) || bx >= 12 {
                        continue;
                    }
                    hist[k][bz as usize][bx] += 1;
                }
            }
        }
        for (v, s) in votes.iter_mut().zip([&s_ct, &s_lab, &s_ct_l]) {
            for k in keys(s) {
                *v.entry(k).or_default() += 1;
            }
        }
    }
    if std::env::var("HIST").is_ok() {
        for (k, name) in [(0, "label pixels"), (1, "CT-only pixels (label landmarks)")] {
            println!("{name} (k), y 0..60, rows z (mm, bin start), columns |x| 0,2,..22 mm");
            for bz in (0..20).rev() {
                let row: Vec<String> = hist[k][bz]
                    .iter()
                    .map(|c| format!("{:5}", c / 1000))
                    .collect();
                println!("  z {:4}: {}", bz as i64 * 4 - 20, row.join(""));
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
    if let Ok(png) = std::env::var("PNG") {
        projection_png(&med[0], &med[1], &png)?;
        projection_png(&med[2], &med[1], &png.replace(".png", "_lablm.png"))?;
        coronal_png(&med[2], &med[1], &png.replace(".png", "_cor.png"))?;
    }
    Ok(())
}

/// Sagittal projection (summed over x) of two pixel sets: red = only in `a`
/// (CT), green = only in `b` (labels), blue = in both; anterior left, up up,
/// one column per 1 mm slice widened to 4 px (0.25 mm pixels).
fn projection_png(
    a: &std::collections::HashSet<(usize, i64, usize)>,
    b: &std::collections::HashSet<(usize, i64, usize)>,
    path: &str,
) -> anyhow::Result<()> {
    let all: Vec<_> = a.union(b).collect();
    let (y0, y1) = all
        .iter()
        .fold((i64::MAX, i64::MIN), |(l, h), k| (l.min(k.1), h.max(k.1)));
    let z1 = all.iter().map(|k| k.2).max().unwrap_or(0);
    let (w, h) = (((y1 - y0 + 1) * 4) as usize, z1 + 1);
    let mut cnt = vec![[0u32; 3]; w * h];
    for k in &all {
        let c = match (a.contains(k), b.contains(k)) {
            (true, false) => 0,
            (false, true) => 1,
            _ => 2,
        };
        let col = ((k.1 - y0) * 4) as usize;
        for dx in 0..4 {
            cnt[(h - 1 - k.2) * w + col + dx][c] += 1;
        }
    }
    let img = image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
        let c = cnt[y as usize * w + x as usize];
        image::Rgb(c.map(|v| (v * 6).min(255) as u8))
    });
    img.save(path)?;
    println!("wrote {path} (y {y0}..{y1} mm, left = anterior)");
    Ok(())
}

/// Coronal sections y = 0, 10, …, 50 mm of two pixel sets side by side
/// (colours as [`projection_png`]).
fn coronal_png(
    a: &std::collections::HashSet<(usize, i64, usize)>,
    b: &std::collections::HashSet<(usize, i64, usize)>,
    path: &str,
) -> anyhow::Result<()> {
    let all: Vec<_> = a.union(b).collect();
    let x1 = all.iter().map(|k| k.0).max().unwrap_or(0) + 1;
    let z1 = all.iter().map(|k| k.2).max().unwrap_or(0) + 1;
    let ys: Vec<i64> = (0..6).map(|i| i * 10).collect();
    let mut img = image::RgbImage::new((x1 * ys.len()) as u32, z1 as u32);
    for k in &all {
        let Some(col) = ys.iter().position(|y| *y == k.1) else {
            continue;
        };
        let c = match (a.contains(k), b.contains(k)) {
            (true, false) => [255, 0, 0],
            (false, true) => [0, 255, 0],
            _ => [0, 0, 255],
        };
        img.put_pixel(
            (col * x1 + k.0) as u32,
            (z1 - 1 - k.2) as u32,
            image::Rgb(c),
        );
    }
    img.save(path)?;
    println!("wrote {path} (y = 0, 10, .. 50 mm)");
    Ok(())
}
