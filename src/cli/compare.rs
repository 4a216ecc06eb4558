//! `rhinomorph compare A B [--out DIR]`: how far the averages of two studies
//! agree ([`crate::average::compare`]), e.g. a CT study against the label
//! study of the same subjects. A and B are output folders of `run` (their
//! `stacks/average.nrrd`) or slice stacks. Prints the Dice per airway class
//! and the best offset along y; with `--out`, writes `tables/agreement`,
//! `tables/agreement_by_slice`, `tables/agreement_offsets` (CSV + Parquet)
//! and `figures/agreement` and `figures/agreement_sections` (SVG + PNG).

use super::GlobalArgs;
use crate::average::compare::{StackComparison, compare, overlay_codes};
use crate::pipeline::prepare::read_stack;
use crate::report::compare_figure::{AgreementFigure, OverlayGallery};
use crate::report::plot::save_svg_png;
use crate::report::table::Table;
use crate::slice::SliceStack;
use anyhow::Context;
use clap::Args;
use ndarray::{Array2, s};
use std::path::{Path, PathBuf};

/// Arguments of `compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The first study: an output folder of `run` or a slice stack (.nrrd).
    pub a: PathBuf,
    /// The second study, the same way.
    pub b: PathBuf,
    /// Write tables/ and figures/ of the comparison here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Names of A and B in the tables and figures (default: the folders' names).
    #[arg(long, num_args = 2, value_names = ["A", "B"])]
    pub names: Option<Vec<String>>,
    /// Largest offset along y searched, in slices either way.
    #[arg(long, default_value_t = 5, value_name = "N")]
    pub max_offset: usize,
    /// Cross-sections in the gallery figure.
    #[arg(long, default_value_t = 8, value_name = "N")]
    pub sections: usize,
    /// Print one JSON document on stdout instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The stack a path names: `DIR/stacks/average.nrrd` for a folder.
fn stack_path(p: &Path) -> anyhow::Result<PathBuf> {
    if !p.is_dir() {
        return Ok(p.to_path_buf());
    }
    let f = p.join("stacks/average.nrrd");
    anyhow::ensure!(
        f.is_file(),
        "{}: no stacks/average.nrrd here (not an output folder of `rhinomorph run`)",
        p.display()
    );
    Ok(f)
}

fn default_name(p: &Path) -> String {
    let p = if p.is_dir() {
        p.to_path_buf()
    } else {
        p.with_extension("")
    };
    p.canonicalize()
        .unwrap_or(p)
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

/// Runs `compare`.
pub fn run(_global: &GlobalArgs, args: CompareArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.sections >= 1, "--sections must be at least 1");
    let (pa, pb) = (stack_path(&args.a)?, stack_path(&args.b)?);
    let a = read_stack(&pa)?;
    let b = read_stack(&pb)?;
    let c = compare(&a, &b, args.max_offset)
        .with_context(|| format!("comparing {} with {}", pa.display(), pb.display()))?;
    let names = match &args.names {
        Some(n) => [n[0].clone(), n[1].clone()],
        None => {
            let n = [default_name(&args.a), default_name(&args.b)];
            if n[0].is_empty() || n[0] == n[1] {
                ["A".to_string(), "B".to_string()]
            } else {
                n
            }
        }
    };
    let summary = Summary::of(&c, &a, &b, &names, [&pa, &pb]);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!("{}", summary.text());
    }
    if let Some(out) = &args.out {
        write_outputs(out, &c, &a, &b, &names, args.sections)?;
        if !args.json {
            println!("wrote {}", out.display());
        }
    }
    Ok(())
}

/// What `compare` prints.
#[derive(Debug, serde::Serialize)]
struct Summary {
    a: String,
    b: String,
    names: [String; 2],
    slices: [usize; 2],
    regions: Vec<RegionSummary>,
    best_offset_mm: f64,
    dice_at_best_offset: f64,
}

#[derive(Debug, serde::Serialize)]
struct RegionSummary {
    region: &'static str,
    volume_a_mm3: f64,
    volume_b_mm3: f64,
    dice: Option<f64>,
    jaccard: Option<f64>,
}

impl Summary {
    fn of(
        c: &StackComparison,
        a: &SliceStack,
        b: &SliceStack,
        names: &[String; 2],
        paths: [&Path; 2],
    ) -> Self {
        let (best_offset_mm, dice_at_best_offset) = c.best_offset();
        Self {
            a: paths[0].display().to_string(),
            b: paths[1].display().to_string(),
            names: names.clone(),
            slices: [a.len(), b.len()],
            regions: c
                .regions
                .iter()
                .map(|r| RegionSummary {
                    region: r.region,
                    volume_a_mm3: r.volume_a_mm3,
                    volume_b_mm3: r.volume_b_mm3,
                    dice: r.dice(),
                    jaccard: r.jaccard(),
                })
                .collect(),
            best_offset_mm,
            dice_at_best_offset,
        }
    }

    fn text(&self) -> String {
        let f = |d: Option<f64>| d.map_or_else(|| "-".to_string(), |d| format!("{d:.4}"));
        let mut t = format!(
            "{} ({} slices) vs {} ({} slices)\n",
            self.names[0], self.slices[0], self.names[1], self.slices[1]
        );
        for r in &self.regions {
            t += &format!(
                "  {:<12} Dice {}  Jaccard {}  volume {:.0} vs {:.0} mm³\n",
                r.region,
                f(r.dice),
                f(r.jaccard),
                r.volume_a_mm3,
                r.volume_b_mm3
            );
        }
        t += &format!(
            "  best offset along y: {} at y {:+.1} mm against {} at y gives Dice {:.4}",
            self.names[1], self.best_offset_mm, self.names[0], self.dice_at_best_offset
        );
        t
    }
}

/// The smallest box (x, z index ranges) holding every non-zero code, grown by `margin`.
fn bounding_box(panels: &[Array2<u8>], margin: usize) -> Option<[std::ops::Range<usize>; 2]> {
    let (mut lo, mut hi) = ([usize::MAX; 2], [0usize; 2]);
    for p in panels {
        for ((ix, iz), &c) in p.indexed_iter() {
            if c != 0 {
                lo = [lo[0].min(ix), lo[1].min(iz)];
                hi = [hi[0].max(ix), hi[1].max(iz)];
            }
        }
    }
    let (nx, nz) = panels.first()?.dim();
    (lo[0] != usize::MAX).then(|| {
        [
            lo[0].saturating_sub(margin)..(hi[0] + margin + 1).min(nx),
            lo[1].saturating_sub(margin)..(hi[1] + margin + 1).min(nz),
        ]
    })
}

fn write_outputs(
    out: &Path,
    c: &StackComparison,
    a: &SliceStack,
    b: &SliceStack,
    names: &[String; 2],
    sections: usize,
) -> anyhow::Result<()> {
    let tables = out.join("tables");
    let figures = out.join("figures");
    for d in [&tables, &figures] {
        std::fs::create_dir_all(d).with_context(|| format!("{}: cannot create", d.display()))?;
    }
    let r = &c.regions;
    Table::new("agreement")
        .with("region", r.iter().map(|r| r.region).collect::<Vec<_>>())
        .with(
            "volume_a_mm3",
            r.iter().map(|r| r.volume_a_mm3).collect::<Vec<_>>(),
        )
        .with(
            "volume_b_mm3",
            r.iter().map(|r| r.volume_b_mm3).collect::<Vec<_>>(),
        )
        .with(
            "volume_both_mm3",
            r.iter().map(|r| r.volume_both_mm3).collect::<Vec<_>>(),
        )
        .with("dice", r.iter().map(|r| r.dice()).collect::<Vec<_>>())
        .with("jaccard", r.iter().map(|r| r.jaccard()).collect::<Vec<_>>())
        .write(&tables)?;
    let s = &c.slices;
    Table::new("agreement_by_slice")
        .with("y_mm", s.iter().map(|v| v.y_mm).collect::<Vec<_>>())
        .with(
            "area_a_mm2",
            s.iter().map(|v| v.area_a_mm2).collect::<Vec<_>>(),
        )
        .with(
            "area_b_mm2",
            s.iter().map(|v| v.area_b_mm2).collect::<Vec<_>>(),
        )
        .with(
            "area_both_mm2",
            s.iter().map(|v| v.area_both_mm2).collect::<Vec<_>>(),
        )
        .with("dice", s.iter().map(|v| v.dice()).collect::<Vec<_>>())
        .write(&tables)?;
    Table::new("agreement_offsets")
        .with(
            "offset_mm",
            c.offsets.iter().map(|o| o.0).collect::<Vec<_>>(),
        )
        .with("dice", c.offsets.iter().map(|o| o.1).collect::<Vec<_>>())
        .write(&tables)?;
    save_svg_png(
        &figures.join("agreement"),
        &AgreementFigure {
            title: format!("{} vs {}: agreement along the airway", names[0], names[1]),
            names: names.clone(),
            comparison: c,
        },
    )?;
    // Sections evenly spread over the positions where both have airway
    // (else where either has).
    let mut held: Vec<_> = s
        .iter()
        .filter(|v| v.area_a_mm2 > 0.0 && v.area_b_mm2 > 0.0)
        .collect();
    if held.is_empty() {
        held = s
            .iter()
            .filter(|v| v.area_a_mm2 + v.area_b_mm2 > 0.0)
            .collect();
    }
    let n = sections.min(held.len());
    let picks: Vec<_> = (0..n)
        .map(|k| held[(k * (held.len() - 1)) / (n - 1).max(1)])
        .collect();
    let mut codes = Vec::new();
    for v in &picks {
        codes.push(overlay_codes(a, b, v.y_mm)?);
    }
    if let Some([bx, bz]) = bounding_box(&codes, 8) {
        let panels = picks
            .iter()
            .zip(&codes)
            .map(|(v, k)| {
                (
                    v.y_mm,
                    v.dice(),
                    k.slice(s![bx.clone(), bz.clone()]).to_owned(),
                )
            })
            .collect();
        save_svg_png(
            &figures.join("agreement_sections"),
            &OverlayGallery {
                title: format!("{} vs {}: cross-sections", names[0], names[1]),
                names: names.clone(),
                panels,
                pixel_mm: a.pixel_mm,
                per_row: 4,
            },
        )?;
    }
    Ok(())
}
