//! External-air removal on the NasalSeg CT cases, scored against their labels.
//!
//! `cargo run --release --example ct_air_removal [-- ../shared/data/nasalseg]`
//! prints per case: kept = share of label 3+4 voxels that are air at the
//! threshold and end in the mask; removed = share removed of the air voxels
//! farther than 3 mm from labels 1–5 in the 30 most anterior coronal planes.

use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::prep::score::score_ct_case;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let root = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared/data/nasalseg"));
    let mut params = MaskParams::default();
    if let Ok(v) = std::env::var("GROWTH_MM") {
        params.growth_mm = v.parse()?;
    }
    if let Ok(v) = std::env::var("RESTORE_MM") {
        params.restore_mm = v.parse()?;
    }
    if let Ok(v) = std::env::var("OPENING_MM") {
        params.opening_radius_mm = v.parse()?;
    }
    println!("case   kept_%   removed_%  mask_mL  seconds");
    for entry in std::fs::read_dir(root.join("ct"))? {
        let ct_path = entry?.path();
        let id = ct_path
            .file_name()
            .unwrap()
            .to_string_lossy()
            .split('_')
            .next()
            .unwrap()
            .to_string();
        let t = std::time::Instant::now();
        let ct = io::read_volume(&ct_path, &ReadLimits::default())?.to_f32();
        let labels = io::read_volume(
            root.join(format!("labels/{id}_seg.nrrd")),
            &ReadLimits::default(),
        )?
        .to_labels()
        .unwrap();
        let (m, _) = mask::from_ct(&ct, &params)?;
        let s = score_ct_case(&ct, &labels, &m, &params);
        println!(
            "{id}  {:7.3}  {:9.3}  {:7.2}  {:.2}",
            100.0 * s.kept,
            100.0 * s.removed,
            m.volume_mm3() / 1000.0,
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
