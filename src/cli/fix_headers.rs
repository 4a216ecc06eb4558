//! `rhinomorph fix-headers LABELS --like IMAGES [--out DIR | --in-place] [--json]`:
//! label maps get the geometry of the CT image of the same case (see
//! [`crate::headers`] for the pairing rule). Without `--out` or `--in-place`
//! it only reports.

use super::GlobalArgs;
use crate::headers::{Destination, HeaderStatus, fix_headers};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `fix-headers`.
#[derive(Debug, Args)]
pub struct FixHeadersArgs {
    /// A label file or a folder of label files.
    pub labels: PathBuf,
    /// The image file or folder of images whose headers are right; labels
    /// and images are paired by case id (file name up to its first `_` or `.`).
    #[arg(long, value_name = "IMAGES")]
    pub like: PathBuf,
    /// Write the fixed label files into this folder (same file names).
    #[arg(long, value_name = "DIR", conflicts_with = "in_place")]
    pub out: Option<PathBuf>,
    /// Replace the label files themselves (atomically).
    #[arg(long)]
    pub in_place: bool,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `fix-headers`.
pub fn run(global: &GlobalArgs, args: FixHeadersArgs) -> anyhow::Result<()> {
    let dest = match (&args.out, args.in_place) {
        (Some(d), _) => Destination::Folder(d.clone()),
        (None, true) => Destination::InPlace,
        (None, false) => Destination::DryRun,
    };
    let reports = fix_headers(&args.labels, &args.like, &dest, &global.limits())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else {
        for r in &reports {
            let name = r.label.display();
            let like = r
                .image
                .as_ref()
                .map(|i| format!(" (like {})", i.display()))
                .unwrap_or_default();
            let what = if r.differences.is_empty() {
                String::new()
            } else {
                format!(": {}", r.differences.join("; "))
            };
            let to = r
                .written
                .as_ref()
                .map(|w| format!(" → {}", w.display()))
                .unwrap_or_default();
            println!("{name}\t{}{like}{what}{to}", r.status.as_str());
        }
    }
    let count = |s: HeaderStatus| reports.iter().filter(|r| r.status == s).count();
    if !global.quiet {
        eprintln!(
            "fix-headers: {} fixed, {} already consistent, {} mismatch, {} without image{}",
            count(HeaderStatus::Fixed),
            count(HeaderStatus::Consistent),
            count(HeaderStatus::Mismatch),
            count(HeaderStatus::NoImage),
            if dest == Destination::DryRun && count(HeaderStatus::Fixed) > 0 {
                " (dry run: give --out DIR or --in-place to write)"
            } else {
                ""
            }
        );
    }
    let bad: Vec<String> = reports
        .iter()
        .filter(|r| r.status == HeaderStatus::Mismatch)
        .flat_map(|r| r.differences.clone())
        .collect();
    anyhow::ensure!(bad.is_empty(), "{}", bad.join("\n"));
    Ok(())
}
