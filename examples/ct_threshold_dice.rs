//! Dice on the native grid between the CT airway mask (`drop_sinuses`) and
//! labels 3+4+5 of the same NasalSeg case, per HU threshold:
//! `cargo run --release --example ct_threshold_dice [-- -300 -400 -500]`.
//! Prints per case and threshold: Dice, label voxels in the mask (%), and
//! the mask's voxels outside the labels (mL) within 2 mm of them and farther.
use rhinomorph::align::ct;
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::edt::edt;
use rhinomorph::prep::mask::{self, MaskParams};
fn main() -> anyhow::Result<()> {
    let root = std::path::PathBuf::from("../shared/data/nasalseg");
    let mut hus: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    if hus.is_empty() {
        hus = vec![-300.0, -400.0, -500.0];
    }
    println!("case  HU  dice  label_in_mask_%  near_mL  far_mL");
    for id in [
        "P001", "P016", "P029", "P044", "P059", "P074", "P092", "P105", "P119",
    ] {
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
        let g = img.geometry;
        let s = g.spacing();
        let sp = [s[0].0, s[1].0, s[2].0];
        let lab = labels.data.mapv(|l| (3..=5).contains(&l));
        let dl = edt(&lab, sp);
        let vv = g.voxel_volume().0 / 1000.0;
        for &hu in &hus {
            let p = MaskParams {
                hu_threshold: hu,
                ..Default::default()
            };
            let (m, _) = mask::from_ct(&img, &p)?;
            let m = ct::drop_sinuses(&m, &p)?.0;
            let (mut both, mut nm, mut nl, mut near, mut far) =
                (0usize, 0usize, 0usize, 0usize, 0usize);
            for ((&mv, &l), &d) in m.classes.data.iter().zip(lab.iter()).zip(dl.iter()) {
                let a = mv != 0;
                nm += usize::from(a);
                nl += usize::from(l);
                both += usize::from(a && l);
                if a && !l {
                    if d <= 2.0 { near += 1 } else { far += 1 }
                }
            }
            println!(
                "{id} {hu:5} {:.3} {:6.2} {:6.2} {:6.2}",
                2.0 * both as f64 / (nm + nl) as f64,
                100.0 * both as f64 / nl as f64,
                near as f64 * vv,
                far as f64 * vv
            );
        }
    }
    Ok(())
}
