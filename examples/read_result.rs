//! Read what a run wrote: the population CSA band and the average's CSA at
//! one position from `tables/csa_population.csv`, and the airway volume of
//! the average from `stacks/average.nrrd`.
//!
//! ```text
//! cargo run --release --example read_result [-- REPORT_DIR [Y_MM]]
//! ```
//! `REPORT_DIR` defaults to `reports/demo` (written by `rhinomorph demo`),
//! `Y_MM` (normalised frame) to 30.

use rhinomorph::io::{self, ReadLimits};
use rhinomorph::report::index::parse_csv;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().unwrap_or_else(|| "reports/demo".into()));
    let y: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(30.0);
    let path = dir.join("tables/csa_population.csv");
    let t = parse_csv(
        &std::fs::read_to_string(&path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
    );
    let col = |name: &str| {
        t.column(name)
            .ok_or_else(|| anyhow::anyhow!("{}: no column `{name}`", path.display()))
    };
    let (side, passage, ym) = (col("side")?, col("passage")?, col("y_mm")?);
    let (p10, p50, p90) = (col("p10")?, col("p50")?, col("p90")?);
    let avg = t.column("average");
    let row = t
        .rows
        .iter()
        .filter(|r| r[passage] == "total")
        .min_by(|a, b| {
            let d = |r: &Vec<String>| (r[ym].parse::<f64>().unwrap_or(f64::INFINITY) - y).abs();
            d(a).total_cmp(&d(b))
        })
        .ok_or_else(|| anyhow::anyhow!("{}: no `total` rows", path.display()))?;
    let num = |i: usize| {
        row[i]
            .parse::<f64>()
            .map_or(row[i].clone(), |v| format!("{v:.1}"))
    };
    println!(
        "total CSA ({} side) at y = {} mm: population p10 {} / median {} / p90 {} mm²; average {} mm²",
        row[side],
        num(ym),
        num(p10),
        num(p50),
        num(p90),
        avg.map_or("?".to_string(), num)
    );
    let stack = io::read_volume(dir.join("stacks/average.nrrd"), &ReadLimits::default())?;
    let voxels = stack
        .label_counts(256)
        .map_or(0, |c| c.values().sum::<u64>());
    println!(
        "average stack: {:?} (x pixels, slices, z pixels), {} airway pixels, {:.1} mL in the normalised frame",
        stack.sizes(),
        voxels,
        voxels as f64 * stack.geometry().voxel_volume().0 / 1000.0
    );
    Ok(())
}
