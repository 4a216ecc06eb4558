//! The nasal-floor profile of real label cases in the head frame (anterior =
//! choana → AMS on the mid-sagittal plane): the lowest cavity voxel per 2 mm
//! bin from the label's front, relative to the AMS surrogate's height, with
//! where the AMS surrogate lies and, for the cases that have a CT, where the
//! bone AMS of the CT lies (depth behind the front, mm)
//! (`cargo run --release --example floor_profile -- P001 P016`).
use nalgebra::Vector3;
use rhinomorph::align::{ams::PlaneAxes, ct, landmarks};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};

fn bone_ams(id: &str) -> anyhow::Result<Option<Vector3<f64>>> {
    let p = format!("../shared/data/nasalseg/ct/{id}_img.nrrd");
    if !std::path::Path::new(&p).exists() {
        return Ok(None);
    }
    let img = io::read_volume(&p, &ReadLimits::default())?.to_f32();
    let (m, _) = mask::from_ct(&img, &MaskParams::default())?;
    Ok(Some(Vector3::from(ct::from_ct(&img, &m)?.ams)))
}

fn main() -> anyhow::Result<()> {
    for id in std::env::args().skip(1) {
        let p = format!("../shared/data/nasalseg/labels/{id}_seg.nrrd");
        let labels = io::read_volume(&p, &ReadLimits::default())?
            .to_labels()
            .unwrap();
        let m = mask::from_labels(&labels, &MaskParams::default())?;
        let lm = landmarks::from_label_mask(&m)?;
        let (ams, choana) = (Vector3::from(lm.ams), Vector3::from(lm.choana));
        let normal = Vector3::from(lm.midsagittal.normal);
        let v = ams - choana;
        let ant = (v - normal * normal.dot(&v)).normalize();
        let mut sup = normal.cross(&ant).normalize();
        if sup.z < 0.0 {
            sup = -sup;
        }
        let ax = PlaneAxes {
            point: Vector3::from(lm.midsagittal.point),
            normal,
            sup,
            ant,
        };
        let g = m.classes.geometry;
        let mut pts = Vec::new();
        for (idx, &v) in m.classes.data.indexed_iter() {
            if v == 1 || v == 2 {
                let q = g
                    .index_to_world(Vector3::new(idx.0 as f64, idx.1 as f64, idx.2 as f64))
                    .mm;
                pts.push((ax.ant.dot(&q), ax.sup.dot(&q)));
            }
        }
        let front = pts.iter().map(|p| p.0).fold(f64::MIN, f64::max);
        let ams_h = ax.sup.dot(&ams);
        let mut low = vec![f64::INFINITY; 40];
        for (a, h) in &pts {
            let b = ((front - a) / 2.0) as usize;
            if b < 40 {
                low[b] = low[b].min(*h);
            }
        }
        let s: Vec<String> = low.iter().map(|l| format!("{:.0}", l - ams_h)).collect();
        let bone = match bone_ams(&id)? {
            Some(b) => format!(
                "bone AMS {:.1} mm behind front, {:.1} mm above; ",
                front - ax.ant.dot(&b),
                ax.sup.dot(&b) - ams_h
            ),
            None => String::new(),
        };
        println!(
            "{id}: AMS {:.1} mm behind front; {bone}AMS-choana {:.1} mm; floor (2 mm bins from front, rel. AMS height): {}",
            front - ax.ant.dot(&ams),
            lm.ams_choana_mm(),
            s.join(" ")
        );
    }
    Ok(())
}
