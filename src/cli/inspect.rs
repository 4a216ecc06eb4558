//! `rhinomorph inspect FILE [--json]`.

use super::GlobalArgs;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// A volume or image: .nrrd, .nhdr, .seg.nrrd, .nii, .nii.gz.
    pub file: PathBuf,
    /// Print one JSON document on stdout instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `inspect`.
pub fn run(global: &GlobalArgs, args: InspectArgs) -> anyhow::Result<()> {
    let summary = crate::inspect::inspect_raster(&args.file, &global.limits())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", summary.to_text());
    }
    Ok(())
}
