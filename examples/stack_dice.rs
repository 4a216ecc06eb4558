//! Dice of the airway of two slice stacks in the normalised frame (the
//! median-mask averages of two studies): `stack_dice A.nrrd B.nrrd`.
use rhinomorph::pipeline::prepare::read_stack;
fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    anyhow::ensure!(args.len() == 2, "usage: stack_dice A.nrrd B.nrrd");
    let (a, b) = (read_stack(args[0].as_ref())?, read_stack(args[1].as_ref())?);
    let count = |s: &rhinomorph::slice::SliceStack| s.classes.iter().filter(|c| **c != 0).count();
    println!(
        "slices {} vs {}; airway pixels {} vs {}; Dice {:.4}",
        a.len(),
        b.len(),
        count(&a),
        count(&b),
        a.airway_dice(&b)
    );
    Ok(())
}
