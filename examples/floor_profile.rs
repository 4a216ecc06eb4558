//! The nasal-floor profile of real label cases on the mid-sagittal plane:
//! lowest cavity voxel per 2 mm bin from the label's front, relative to the
//! AMS surrogate's height (`cargo run --release --example floor_profile -- P001 P016`).
use nalgebra::Vector3;
use rhinomorph::align::{ams::PlaneAxes, landmarks};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
fn main() -> anyhow::Result<()> {
    for id in std::env::args().skip(1) {
        let p = format!("../shared/data/nasalseg/labels/{id}_seg.nrrd");
        let labels = io::read_volume(&p, &ReadLimits::default())?
            .to_labels()
            .unwrap();
        let m = mask::from_labels(&labels, &MaskParams::default())?;
        let lm = landmarks::from_label_mask(&m)?;
        let ax = PlaneAxes::new(
            Vector3::from(lm.midsagittal.point),
            Vector3::from(lm.midsagittal.normal),
        );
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
        let ams_a = ax.ant.dot(&Vector3::from(lm.ams));
        let ams_h = ax.sup.dot(&Vector3::from(lm.ams));
        let ch_a = ax.ant.dot(&Vector3::from(lm.choana));
        let ch_h = ax.sup.dot(&Vector3::from(lm.choana));
        let mut low = vec![f64::INFINITY; 40];
        for (a, h) in &pts {
            let b = ((front - a) / 2.0) as usize;
            if b < 40 {
                low[b] = low[b].min(*h);
            }
        }
        let s: Vec<String> = low.iter().map(|l| format!("{:.0}", l - ams_h)).collect();
        println!(
            "{id}: AMS {:.1} mm behind front; choana {:.1} mm behind AMS, {:.1} mm above; floor (2 mm bins from front, rel. AMS height): {}",
            front - ams_a,
            ams_a - ch_a,
            ch_h - ams_h,
            s.join(" ")
        );
    }
    Ok(())
}
