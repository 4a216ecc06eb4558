//! Run one stage on one subject, in memory: the airway mask and the automatic
//! landmarks (AMS, choana) of one synthetic subject of the demo cohort,
//! compared with the subject's ground truth.
//!
//! ```text
//! cargo run --release --example one_stage [-- SUBJECT_INDEX]
//! ```
//! Stages take data and return data (no files): `phantom::cohort` builds the
//! label volume, `prep::mask::from_labels` unites labels 3, 4, 5 into the
//! airway mask, `align::landmarks::from_label_mask` finds the landmarks.

use rhinomorph::align::landmarks;
use rhinomorph::phantom::{DEFAULT_GROUPS, GroupSpec, PhantomParams, cohort};
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::volume::AnyVolume;

fn main() -> anyhow::Result<()> {
    let index: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(0);
    let groups = GroupSpec::parse_list(DEFAULT_GROUPS)?;
    let specs = cohort::plan(None, &groups, &PhantomParams::default())?;
    let spec = specs
        .get(index)
        .ok_or_else(|| anyhow::anyhow!("subject index {index}: the cohort has {}", specs.len()))?;
    let subject = cohort::generate_one(spec, 2016);
    let labels = AnyVolume::U8(subject.rasters.seg.clone())
        .to_labels()
        .expect("phantom labels are integers");
    let m = mask::from_labels(&labels, &MaskParams::default())?;
    let found = landmarks::from_label_mask(&m)?;
    let t = &subject.truth;
    let dist = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    println!("subject {} (group {})", t.subject, t.group);
    println!(
        "AMS–choana: found {:.2} mm, truth {:.2} mm",
        found.ams_choana_mm(),
        t.ams_choana_mm
    );
    println!(
        "AMS error {:.2} mm, choana error {:.2} mm (LPS)",
        dist(found.ams, t.ams),
        dist(found.choana, t.choana)
    );
    Ok(())
}
