//! `rhinomorph demo`: the whole study on the built-in synthetic cohort.

use super::GlobalArgs;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder of the report.
    #[arg(long, default_value = "reports/demo")]
    pub out: PathBuf,
}

/// Runs `demo`: writes what the stages built so far can produce.
pub fn run(_global: &GlobalArgs, args: DemoArgs) -> anyhow::Result<()> {
    let mut record = crate::runlog::RunRecord::new("demo");
    record.params = serde_json::json!({ "stages": [] });
    std::fs::create_dir_all(&args.out)?;
    record.write(&args.out.join("run.json"))?;
    eprintln!(
        "demo: stages available so far: io (NRRD, NIfTI). Wrote {}",
        args.out.join("run.json").display()
    );
    Ok(())
}
