//! Debug: mid-sagittal section of a CT case with masks and landmarks, PNG.
use image::{Rgb, RgbImage};
use nalgebra::Vector3;
use rhinomorph::align::{air, ams, ct, landmarks};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
fn main() -> anyhow::Result<()> {
    let id = std::env::args().nth(1).unwrap_or("P001".into());
    let out = std::env::args()
        .nth(2)
        .unwrap_or(format!("/tmp/dbg/{id}_sag.png"));
    let u_off: f64 = std::env::args()
        .nth(3)
        .map(|s| s.parse().unwrap())
        .unwrap_or(0.0);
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
    let lmask = mask::from_labels(&labels, &p)?;
    let ll = landmarks::from_label_mask(&lmask)?;
    let (m, _) = mask::from_ct(&img, &p)?;
    let (c, n) = air::plane(&m)?;
    let axes = ams::PlaneAxes::new(c, n);
    let mut marks: Vec<(Vector3<f64>, Rgb<u8>)> = vec![
        (Vector3::from(ll.ams), Rgb([0, 255, 0])),
        (Vector3::from(ll.choana), Rgb([0, 255, 0])),
    ];
    if let Ok(ch) = air::choana(&m, &axes) {
        marks.push((ch, Rgb([255, 255, 0])));
    }
    let sided = air::split_by_plane(&m, c, n);
    if let Some(k) = ams::floor_end(&sided, &axes) {
        marks.push((k, Rgb([0, 255, 255])));
        if let Some(b) = ct::ams_from_bone(&img, &axes, axes.ant.dot(&k), axes.sup.dot(&k)) {
            marks.push((b, Rgb([255, 0, 255])));
        }
    }
    let dropped = ct::drop_sinuses(&m, &p)?.0;
    let study = ct::from_ct_with(&img, &dropped, ct::CtAms::Floor)?;
    marks.push((Vector3::from(study.ams), Rgb([255, 128, 0])));
    marks.push((Vector3::from(study.choana), Rgb([255, 128, 0])));
    println!(
        "study CT AMS {:?} choana {:?}; label AMS {:?}",
        study.ams, study.choana, ll.ams
    );
    let a_c = axes.ant.dot(&Vector3::from(ll.ams));
    let h_c = axes.sup.dot(&Vector3::from(ll.ams));
    let step = 0.25;
    let (wa, wh) = (120.0, 90.0);
    let (na, nh) = ((wa / step) as u32, (wh / step) as u32);
    let mut im = RgbImage::new(na, nh);
    for ia in 0..na {
        for ih in 0..nh {
            let a = a_c + 20.0 - ia as f64 * step; // anterior at left
            let h = h_c + 60.0 - ih as f64 * step;
            let pt = axes.at(a, h, u_off);
            let w = img
                .geometry
                .world_to_index(&rhinomorph::frame::LpsPoint::from_vector(pt));
            let (i, j, k) = (w.x.round(), w.y.round(), w.z.round());
            let d = img.data.dim();
            let hu = if i < 0.0
                || j < 0.0
                || k < 0.0
                || i as usize >= d.0
                || j as usize >= d.1
                || k as usize >= d.2
            {
                -1024.0
            } else {
                img.data[[i as usize, j as usize, k as usize]] as f64
            };
            let g = (((hu + 1000.0) / 2500.0).clamp(0.0, 1.0) * 255.0) as u8;
            let mut px = [g, g, g];
            let ct_air = (1..=4u8)
                .map(|cl| ams::indicator_at(&m, cl, &pt))
                .sum::<f64>()
                >= 0.5;
            let lab = |cl: u8| ams::indicator_at(&lmask, cl, &pt) >= 0.5;
            if ct_air {
                px[2] = px[2].saturating_add(110);
            }
            if lab(1) || lab(2) {
                px[1] = px[1].saturating_add(110);
            }
            if lab(3) {
                px[0] = px[0].saturating_add(110);
            }
            im.put_pixel(ia, ih, Rgb(px));
        }
    }
    for (v, col) in marks {
        let ia = ((a_c + 20.0 - axes.ant.dot(&v)) / step) as i64;
        let ih = ((h_c + 60.0 - axes.sup.dot(&v)) / step) as i64;
        for d in -8i64..=8 {
            for (x, y) in [(ia + d, ih), (ia, ih + d)] {
                if x >= 0 && y >= 0 && (x as u32) < na && (y as u32) < nh {
                    im.put_pixel(x as u32, y as u32, col);
                }
            }
        }
    }
    im.save(&out)?;
    println!("{out}");
    Ok(())
}
