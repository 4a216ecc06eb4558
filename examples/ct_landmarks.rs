//! CT landmarks of one NasalSeg case against the landmarks of its labels:
//! `cargo run --release --example ct_landmarks -- P001`.
use nalgebra::Vector3;
use rhinomorph::align::{air, ams, ct, landmarks};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
fn main() -> anyhow::Result<()> {
    let id = std::env::args().nth(1).unwrap_or("P001".into());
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
    let ll = landmarks::from_label_mask(&mask::from_labels(&labels, &p)?)?;
    let (m, _) = mask::from_ct(&img, &p)?;
    let (c, n) = air::plane(&m)?;
    let axes = ams::PlaneAxes::new(c, n);
    let pr = |name: &str, v: Vector3<f64>| {
        println!(
            "{name}: LPS {:.1?}  a {:.1} h {:.1} u {:.1}",
            [v.x, v.y, v.z],
            axes.ant.dot(&v),
            axes.sup.dot(&v),
            n.dot(&(v - c))
        );
    };
    println!("normal CT {:.3?} labels {:.3?}", n, ll.midsagittal.normal);
    pr("label AMS", Vector3::from(ll.ams));
    pr("label choana", Vector3::from(ll.choana));
    match air::choana(&m, &axes) {
        Ok(ch) => pr("CT choana", ch),
        Err(e) => println!("CT choana: {e}"),
    }
    match rhinomorph::align::track::track(&m, &axes) {
        Ok(t) => {
            pr("CT tracked choana", t.choana);
            let tm = rhinomorph::prep::AirwayMask {
                classes: rhinomorph::volume::Volume {
                    data: t.classes.mapv(|v| if v == 3 { 0 } else { v }),
                    geometry: m.classes.geometry,
                },
            };
            let cnt = |k: u8| t.classes.iter().filter(|v| **v == k).count();
            println!(
                "tracked R {} L {} NP {} of {} air",
                cnt(1),
                cnt(2),
                cnt(3),
                m.classes.data.iter().filter(|v| **v != 0).count()
            );
            if let Some(k) = ams::floor_end(&tm, &axes) {
                pr("CT tracked floor end", k);
                if let Some(b) = ct::ams_from_bone(&img, &axes, axes.ant.dot(&k), axes.sup.dot(&k))
                {
                    pr("CT tracked bone AMS", b);
                }
            }
        }
        Err(e) => println!("tracking: {e}"),
    }
    let sided = air::split_by_plane(&m, c, n);
    if let Some(k) = ams::floor_end(&sided, &axes) {
        pr("CT floor end", k);
        if let Some(b) = ct::ams_from_bone(&img, &axes, axes.ant.dot(&k), axes.sup.dot(&k)) {
            pr("CT bone AMS", b);
        }
    }
    Ok(())
}
