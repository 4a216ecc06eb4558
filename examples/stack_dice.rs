//! Dice of the airway of two slice stacks in the normalised frame (the
//! median-mask averages of two studies): `stack_dice A.nrrd B.nrrd`.
use rhinomorph::pipeline::prepare::read_stack;
fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    anyhow::ensure!(args.len() == 2, "usage: stack_dice A.nrrd B.nrrd");
    let (a, b) = (read_stack(args[0].as_ref())?, read_stack(args[1].as_ref())?);
    let (na, nb) = (
        a.classes.iter().filter(|c| **c != 0).count(),
        b.classes.iter().filter(|c| **c != 0).count(),
    );
    let mut both = 0usize;
    for ((ix, iy, iz), c) in a.classes.indexed_iter() {
        if *c == 0 {
            continue;
        }
        let x = a.origin_mm[0] + ix as f64 * a.pixel_mm;
        let y = a.origin_mm[1] + iy as f64 * a.spacing_mm;
        let z = a.origin_mm[2] + iz as f64 * a.pixel_mm;
        let j = [
            ((x - b.origin_mm[0]) / b.pixel_mm).round(),
            ((y - b.origin_mm[1]) / b.spacing_mm).round(),
            ((z - b.origin_mm[2]) / b.pixel_mm).round(),
        ];
        if j.iter().any(|v| *v < 0.0) {
            continue;
        }
        if let Some(v) = b.classes.get([j[0] as usize, j[1] as usize, j[2] as usize]) {
            both += usize::from(*v != 0);
        }
    }
    println!(
        "slices {} vs {}; airway pixels {na} vs {nb}; Dice {:.4}",
        a.len(),
        b.len(),
        2.0 * both as f64 / (na + nb) as f64
    );
    Ok(())
}
