//! Parse a study file and list its subjects and the parameters of one stage.
//!
//! ```text
//! cargo run --release --example load_study [-- analyses/nasalseg.toml]
//! ```
//! A study file names subjects, their input kind and any parameter overrides
//! (src/study.rs); parsing checks every subject file exists, so this needs
//! the files the study names (for `analyses/nasalseg.toml`: the NasalSeg
//! cases at `../shared/data/nasalseg`).

use rhinomorph::study::Study;

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "analyses/nasalseg.toml".into());
    let study = Study::from_file(&path)?;
    println!(
        "study `{}` (seed {}): {} subjects",
        study.name,
        study.seed,
        study.subjects.len()
    );
    for s in &study.subjects {
        let files: Vec<String> = s.files.iter().map(|f| f.display().to_string()).collect();
        println!("  {:<6} {}", s.id, files.join(", "));
    }
    println!(
        "register: λ = {}, overlap study at λ ∈ {:?}",
        study.params.register.lambda, study.params.register.lambdas
    );
    Ok(())
}
