//! Automatic landmarks on the 27 NasalSeg label cases.
use rhinomorph::align::landmarks;
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
fn main() -> anyhow::Result<()> {
    let root = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or("../shared/data/nasalseg".into()),
    );
    let mut paths: Vec<_> = std::fs::read_dir(root.join("labels"))?
        .map(|e| e.unwrap().path())
        .collect();
    paths.sort();
    for p in paths {
        let labels = io::read_volume(&p, &ReadLimits::default())?
            .to_labels()
            .unwrap();
        let m = mask::from_labels(&labels, &MaskParams::default())?;
        let lm = landmarks::from_label_mask(&m)?;
        println!(
            "{} ams {:?} choana {:?} normal {:?} d={:.1}",
            p.file_name().unwrap().to_string_lossy(),
            lm.ams.map(|v| (v * 10.0).round() / 10.0),
            lm.choana.map(|v| (v * 10.0).round() / 10.0),
            lm.midsagittal.normal.map(|v| (v * 100.0).round() / 100.0),
            lm.ams_choana_mm()
        );
    }
    Ok(())
}
