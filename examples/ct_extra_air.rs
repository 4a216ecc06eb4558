//! Where the CT airway mask's air lies that the labels do not hold
//! (NasalSeg: 1/2 maxillary sinuses, 3/4 cavities, 5 nasopharynx).
//!
//! `cargo run --release --example ct_extra_air [-- ../shared/data/nasalseg]`
//! prints per case: kept = share of the label 3+4 voxels that are air at the
//! threshold and lie in the mask; removed12 = share of the label 1+2 air
//! voxels not in the mask; the mask's air in labels 1/2 and 5 (mL); the
//! extra air (in the mask, label 0) within 2 mm of labels 3–5 (partial volume
//! and the threshold) and farther, split by where it lies relative to the
//! cavities (labels 3+4): below their floor and in front of the
//! nasopharynx (oral cavity), below the nasopharynx (oropharynx), above their
//! roof, lateral, elsewhere. With `DROP=1` the mask is made with
//! `drop_sinuses`. The largest far components are listed with their
//! centroid relative to the cavities (dx lateral from their mid-x, dy from
//! their front, dz from their floor, mm).

use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::components::{self, Connectivity};
use rhinomorph::prep::edt::edt;
use rhinomorph::prep::mask::{self, MaskParams};
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let root = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared/data/nasalseg"));
    let mut params = MaskParams::default();
    if std::env::var("DROP").is_ok_and(|v| v == "1") {
        params.drop_sinuses = true;
    }
    if let Ok(v) = std::env::var("NECK_MM") {
        params.sinus_neck_mm = v.parse()?;
    }
    if let Ok(v) = std::env::var("MIN_CORE_MM3") {
        params.sinus_min_core_mm3 = v.parse()?;
    }
    if let Ok(v) = std::env::var("GROW_MM") {
        params.sinus_growth_mm = v.parse()?;
    }
    let mut ids: Vec<String> = std::fs::read_dir(root.join("ct"))?
        .map(|e| {
            e.unwrap()
                .file_name()
                .to_string_lossy()
                .split('_')
                .next()
                .unwrap()
                .to_string()
        })
        .collect();
    ids.sort();
    println!(
        "case  kept34_%  removed12_%  in12_mL  in5_mL  near_mL  oral_mL  oroph_mL  super_mL  lat_mL  other_mL  extra_mm3"
    );
    for id in ids {
        let ct = io::read_volume(
            root.join(format!("ct/{id}_img.nrrd")),
            &ReadLimits::default(),
        )?
        .to_f32();
        let lab = io::read_volume(
            root.join(format!("labels/{id}_seg.nrrd")),
            &ReadLimits::default(),
        )?
        .to_labels()
        .unwrap();
        let (mut m, _) = mask::from_ct(&ct, &params)?;
        if std::env::var("LANDMARKS").is_ok_and(|v| v == "1") {
            use rhinomorph::align::ct::{CtAms, from_ct_with};
            let a = from_ct_with(&ct, &m, CtAms::Floor)?;
            let (dm, _) = rhinomorph::align::ct::drop_sinuses(&m, &params)?;
            let b = from_ct_with(&ct, &dm, CtAms::Floor)?;
            let d = |p: [f64; 3], q: [f64; 3]| {
                ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
            };
            let lm = rhinomorph::align::landmarks::from_label_mask(&mask::from_labels(
                &lab,
                &MaskParams::default(),
            )?)?;
            println!(
                "{id}: dropped CT AMS - label AMS {:?}, choana {:?}",
                [0, 1, 2].map(|k| (b.ams[k] - lm.ams[k]).round()),
                [0, 1, 2].map(|k| (b.choana[k] - lm.choana[k]).round())
            );
            println!(
                "{id}: AMS-choana {:.1} mm (dropped: {:.1} mm); AMS moved {:.1} mm, choana {:.1} mm",
                d(a.ams, a.choana),
                d(b.ams, b.choana),
                d(a.ams, b.ams),
                d(a.choana, b.choana)
            );
        }
        if params.drop_sinuses {
            let (_, _, choana, _) = rhinomorph::align::air::plane_and_choana(&m)?;
            let (d, r) = mask::drop_chambers(&m, choana, &params)?;
            let vv = ct.geometry.voxel_volume().0 / 1000.0;
            println!(
                "{id}: {} chambers, removed {:.2} mL, severed {:.2} mL (largest piece {:.2} mL)",
                r.chambers,
                r.removed_voxels as f64 * vv,
                (r.before_voxels - r.kept_voxels - r.removed_voxels) as f64 * vv,
                r.largest_severed_voxels as f64 * vv
            );
            m = d;
        }
        let g = ct.geometry;
        let vv = g.voxel_volume().0 / 1000.0;
        let s = g.spacing();
        let sp = [s[0].0, s[1].0, s[2].0];
        let air = ct.data.mapv(|h| f64::from(h) < params.hu_threshold);
        let inm = m.airway();
        let w = |i: usize, j: usize, k: usize| {
            g.index_to_world(nalgebra::Vector3::new(i as f64, j as f64, k as f64))
                .mm
        };
        // Cavity extent (labels 3+4) and nasopharynx extent (label 5).
        let (mut c_lo, mut c_hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        let (mut n_lo, mut n_hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        let (mut cav, mut cav_kept, mut s12, mut s12_kept) = (0usize, 0usize, 0usize, 0usize);
        let (mut in12, mut in5) = (0usize, 0usize);
        for ((i, j, k), &l) in lab.data.indexed_iter() {
            let p = w(i, j, k);
            let (lo, hi) = match l {
                3 | 4 => (&mut c_lo, &mut c_hi),
                5 => (&mut n_lo, &mut n_hi),
                _ => (&mut [0.0; 3], &mut [0.0; 3]),
            };
            if (3..=5).contains(&l) {
                for a in 0..3 {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
            let a = air[[i, j, k]];
            let mm = inm[[i, j, k]];
            if (l == 3 || l == 4) && a {
                cav += 1;
                cav_kept += usize::from(mm);
            }
            if (l == 1 || l == 2) && a {
                s12 += 1;
                s12_kept += usize::from(mm);
            }
            if mm && (l == 1 || l == 2) {
                in12 += 1;
            }
            if mm && l == 5 {
                in5 += 1;
            }
        }
        let mid_x = 0.5 * (c_lo[0] + c_hi[0]);
        let half_w = 0.5 * (c_hi[0] - c_lo[0]);
        let near_lab = lab.data.mapv(|l| (3..=5).contains(&l));
        let d = edt(&near_lab, sp);
        let extra = ndarray::Zip::from(&inm)
            .and(&lab.data)
            .and(&d)
            .map_collect(|&m, &l, &d| m && l == 0 && d > 2.0);
        let mut near = 0usize;
        for ((&m, &l), &dd) in inm.iter().zip(lab.data.iter()).zip(d.iter()) {
            if m && l == 0 && dd <= 2.0 {
                near += 1;
            }
        }
        let mut cat = [0usize; 5]; // oral, oropharynx, superior, lateral, other
        for ((i, j, k), &e) in extra.indexed_iter() {
            if !e {
                continue;
            }
            let p = w(i, j, k);
            let c = if p[2] < c_lo[2] && p[1] < n_lo[1] {
                0
            } else if p[2] < n_lo[2] || (p[1] >= n_lo[1] && p[2] < c_lo[2]) {
                1
            } else if p[2] > c_hi[2] {
                2
            } else if (p[0] - mid_x).abs() > half_w {
                3
            } else {
                4
            };
            cat[c] += 1;
        }
        let ne: usize = cat.iter().sum();
        println!(
            "{id}  {:7.3}  {:10.3}  {:7.2}  {:6.2}  {:7.2}  {:7.2}  {:8.2}  {:8.2}  {:6.2}  {:8.2}  {:9.0}",
            100.0 * cav_kept as f64 / cav.max(1) as f64,
            100.0 * (1.0 - s12_kept as f64 / s12.max(1) as f64),
            in12 as f64 * vv,
            in5 as f64 * vv,
            near as f64 * vv,
            cat[0] as f64 * vv,
            cat[1] as f64 * vv,
            cat[2] as f64 * vv,
            cat[3] as f64 * vv,
            cat[4] as f64 * vv,
            (ne + in12) as f64 * vv * 1000.0,
        );
        if let Ok(rho) = std::env::var("CORES") {
            let rho: f64 = rho.parse()?;
            let dist = edt(&inm.mapv(|a| !a), sp);
            let core = dist.mapv(|x| x >= rho);
            let c = components::label(&core, Connectivity::TwentySix);
            let dims = core.dim();
            for (ci, &n) in c.sizes.iter().enumerate() {
                let mut cnt = [0usize; 6];
                let mut peak: f64 = 0.0;
                let mut sum = nalgebra::Vector3::zeros();
                let mut faces = String::new();
                let mut fl = [false; 6];
                for ((i, j, k), &l) in c.labels.indexed_iter() {
                    if l as usize != ci + 1 {
                        continue;
                    }
                    let lv = lab.data[[i, j, k]].clamp(0, 5) as usize;
                    cnt[lv] += 1;
                    peak = peak.max(dist[[i, j, k]]);
                    sum += w(i, j, k);
                    let e = [
                        i == 0,
                        i + 1 == dims.0,
                        j == 0,
                        j + 1 == dims.1,
                        k == 0,
                        k + 1 == dims.2,
                    ];
                    for f in 0..6 {
                        fl[f] |= e[f];
                    }
                }
                if (n as f64) * vv < 0.05 {
                    continue;
                }
                for (f, nm) in ["x0", "x1", "y0", "y1", "z0", "z1"].iter().enumerate() {
                    if fl[f] {
                        faces.push_str(nm);
                    }
                }
                let cen = sum / n as f64;
                println!(
                    "    core {:6.2} mL peak {:4.1} dx {:6.1} dy {:6.1} dz {:6.1} lab0/1/2/3/4/5 {:?} faces {}",
                    n as f64 * vv,
                    peak,
                    cen[0] - mid_x,
                    cen[1] - c_lo[1],
                    cen[2] - c_lo[2],
                    cnt,
                    faces
                );
            }
        }
        if std::env::var("COMPONENTS").is_ok_and(|v| v == "1") {
            let c = components::label(&extra, Connectivity::TwentySix);
            let mut order: Vec<usize> = (0..c.sizes.len()).collect();
            order.sort_by_key(|&i| std::cmp::Reverse(c.sizes[i]));
            for &ci in order.iter().take(6) {
                let mut sum = nalgebra::Vector3::zeros();
                for ((i, j, k), &l) in c.labels.indexed_iter() {
                    if l as usize == ci + 1 {
                        sum += w(i, j, k);
                    }
                }
                let cen = sum / c.sizes[ci] as f64;
                println!(
                    "    comp {:7.2} mL  dx {:6.1}  dy {:6.1}  dz {:6.1}",
                    c.sizes[ci] as f64 * vv,
                    cen[0] - mid_x,
                    cen[1] - c_lo[1],
                    cen[2] - c_lo[2]
                );
            }
        }
    }
    Ok(())
}
