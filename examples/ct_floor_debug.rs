//! The nasal-floor profiles of a NasalSeg case with a CT, in the head frame
//! of its label landmarks (`cargo run --release --example ct_floor_debug --
//! P059`; `SHORT=1`: the AMS points only, `SHORT2=1`: also the gaps): per
//! side and 1 mm bin of anteriority (relative to the label AMS) the mean
//! height of the lowest 16 mm³ of the label cavities, of the tracked CT
//! cavities and of those without the air that sees the outside (what
//! `ams = "floor"` uses), with the voxel counts; the top of the bone (≥ 250
//! HU) below the floor at 4 and 6 mm either side of the plane; and the gap
//! between floor and bone (labels: 1–5 mm behind AMS; CT: 8–25 mm where
//! the inferior meatus is shut by mucosa).
// Bins index six parallel profiles at once.
#![allow(clippy::needless_range_loop)]
use nalgebra::Vector3;
use rhinomorph::align::{air, ams::PlaneAxes, ct, landmarks};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::prep::{AirwayClass, AirwayMask};
use rhinomorph::volume::Volume;

fn profile(m: &AirwayMask, ax: &PlaneAxes, side: u8, a_lo: f64, a_hi: f64) -> Vec<(f64, usize)> {
    let g = m.classes.geometry;
    let n = (a_hi - a_lo).ceil() as usize;
    let mut bins = vec![Vec::new(); n];
    for (idx, &v) in m.classes.data.indexed_iter() {
        if v == side {
            let q = g
                .index_to_world(Vector3::new(idx.0 as f64, idx.1 as f64, idx.2 as f64))
                .mm;
            let a = ax.ant.dot(&q);
            if a >= a_lo && a < a_hi {
                bins[(a_hi - a).floor() as usize].push(ax.sup.dot(&q));
            }
        }
    }
    let k = (16.0 / g.voxel_volume().0).round() as usize;
    bins.into_iter()
        .map(|mut v| {
            let c = v.len();
            if v.is_empty() {
                return (f64::NAN, 0);
            }
            v.sort_unstable_by(f64::total_cmp);
            let k = k.min(v.len());
            (v[..k].iter().sum::<f64>() / k as f64, c)
        })
        .collect()
}

fn main() -> anyhow::Result<()> {
    let id = std::env::args().nth(1).unwrap_or("P059".into());
    let root = std::path::PathBuf::from("../shared/data/nasalseg");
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
    let p = MaskParams::default();
    let lm_mask = mask::from_labels(&labels, &p)?;
    let ll = landmarks::from_label_mask(&lm_mask)?;
    let (m, _) = mask::from_ct(&img, &p)?;
    let m = ct::drop_sinuses(&m, &p)?.0;
    let (c, n, ch, tracked) = air::plane_and_choana(&m)?;
    let t = tracked.unwrap();
    let cav = AirwayMask {
        classes: Volume {
            data: t.classes.mapv(|v| {
                if v == AirwayClass::Nasopharynx as u8 {
                    0
                } else {
                    v
                }
            }),
            geometry: m.classes.geometry,
        },
    };
    let inside = ct::without_front_sight(&img, &m, &cav);
    let cl = ct::from_ct_with(&img, &m, ct::CtAms::Floor)?;
    let (ams, choana) = (Vector3::from(ll.ams), Vector3::from(ll.choana));
    let normal = Vector3::from(ll.midsagittal.normal);
    let v = ams - choana;
    let ant = (v - normal * normal.dot(&v)).normalize();
    let mut sup = normal.cross(&ant).normalize();
    if sup.z < 0.0 {
        sup = -sup;
    }
    let ax = PlaneAxes {
        point: Vector3::from(ll.midsagittal.point),
        normal,
        sup,
        ant,
    };
    let (a0, h0) = (ax.ant.dot(&ams), ax.sup.dot(&ams));
    let cta = Vector3::from(cl.ams);
    println!(
        "{id}: label AMS a 0 h 0; CT AMS a {:.1} h {:.1}; CT choana a {:.1} (label {:.1}); CT plane n {:?} vs {:?}; ct choana tracked {:?}",
        ax.ant.dot(&cta) - a0,
        ax.sup.dot(&cta) - h0,
        ax.ant.dot(&Vector3::from(cl.choana)) - a0,
        ax.ant.dot(&choana) - a0,
        n,
        normal,
        ch
    );
    let _ = c;
    let rel = |v: Option<Vector3<f64>>| v.map(|v| (ax.ant.dot(&v) - a0, ax.sup.dot(&v) - h0));
    println!(
        "  step rule in the label head frame (a, h): labels {:?}; CT cavities {:?}; CT without front sight, CT rule {:?}",
        rel(rhinomorph::align::ams::floor_end(&lm_mask, &ax)),
        rel(rhinomorph::align::ams::floor_end(&cav, &ax)),
        rel(rhinomorph::align::ams::floor_end_with(
            &inside,
            &ax,
            &rhinomorph::align::ams::StepRule::CT
        )),
    );
    if std::env::var("SHORT").is_ok() {
        return Ok(());
    }
    let (lo, hi) = (a0 - 40.0, a0 + 30.0);
    let hu = |p: Vector3<f64>| -> f32 {
        let f = img
            .geometry
            .world_to_index(&rhinomorph::frame::LpsPoint::from_vector(p));
        let d = img.data.dim();
        let (i, j, k) = (f.x.round(), f.y.round(), f.z.round());
        if i < 0.0
            || j < 0.0
            || k < 0.0
            || i as usize >= d.0
            || j as usize >= d.1
            || k as usize >= d.2
        {
            return -1024.0;
        }
        img.data[[i as usize, j as usize, k as usize]]
    };
    // Bone top below height h_from at (a, u): first HU >= 250 scanning down 0.25 mm steps.
    let bone_top = |a: f64, u: f64, h_from: f64| -> f64 {
        let mut h = h_from;
        while h > h_from - 40.0 {
            if hu(ax.at(a, h, u)) >= 250.0 {
                return h;
            }
            h -= 0.25;
        }
        f64::NAN
    };
    let pr: Vec<_> = [1u8, 2]
        .iter()
        .flat_map(|&s| {
            [
                profile(&lm_mask, &ax, s, lo, hi),
                profile(&cav, &ax, s, lo, hi),
                profile(&inside, &ax, s, lo, hi),
            ]
        })
        .collect();
    {
        let mut gl = Vec::new();
        let mut gc = Vec::new();
        for b in 0..pr[0].len() {
            let aa = hi - b as f64 - 0.5;
            if aa - a0 > 8.0 || aa - a0 < -30.0 {
                continue;
            }
            for (si, us) in [(0usize, [-3.0, -5.0]), (1usize, [3.0, 5.0])] {
                let (l, c) = (pr[si * 3][b].0, pr[si * 3 + 1][b].0);
                if !l.is_finite() || !c.is_finite() {
                    continue;
                }
                let top = |f: f64| {
                    us.iter()
                        .map(|&u| bone_top(aa, u, f))
                        .fold(f64::INFINITY, f64::min)
                };
                gl.push(((aa - a0).round(), l - top(l)));
                gc.push(((aa - a0).round(), c - top(c)));
            }
        }
        let q = |v: &Vec<(f64, f64)>| {
            let mut x: Vec<f64> = v.iter().map(|p| p.1).filter(|g| g.is_finite()).collect();
            x.sort_by(f64::total_cmp);
            let n = x.len();
            format!(
                "n {n} min {:.1} p10 {:.1} p50 {:.1} p90 {:.1} max {:.1}",
                x[0],
                x[n / 10],
                x[n / 2],
                x[n * 9 / 10],
                x[n - 1]
            )
        };
        println!("  gap label floor - bone top: {}", q(&gl));
        println!("  gap CT floor - bone top:    {}", q(&gc));
        let big: Vec<String> = gc
            .iter()
            .filter(|p| p.1 > 8.0)
            .map(|p| format!("{}:{:.0}", p.0, p.1))
            .collect();
        println!("  CT gaps > 8 mm at a: {}", big.join(" "));
    }
    if std::env::var("SHORT2").is_ok() {
        return Ok(());
    }
    println!(
        "  a(rel AMS)  R:lab  ct  inside | L:lab  ct  inside   (height rel label AMS, voxel count)"
    );
    for b in 0..pr[0].len() {
        let a = hi - b as f64 - 0.5 - a0;
        let cell = |x: &(f64, usize)| format!("{:6.1}({:5})", x.0 - h0, x.1);
        let aa = hi - b as f64 - 0.5;
        let hs = pr[1][b].0.max(pr[0][b].0);
        let bt: Vec<String> = [-6.0, -4.0, 4.0, 6.0]
            .iter()
            .map(|&u| {
                format!(
                    "{:5.1}",
                    bone_top(aa, u, if hs.is_finite() { hs } else { h0 + 20.0 }) - h0
                )
            })
            .collect();
        println!(
            "  {:6.1}  {} {} {} | {} {} {}  bone {}",
            a,
            cell(&pr[0][b]),
            cell(&pr[1][b]),
            cell(&pr[2][b]),
            cell(&pr[3][b]),
            cell(&pr[4][b]),
            cell(&pr[5][b]),
            bt.join(" ")
        );
    }
    Ok(())
}
