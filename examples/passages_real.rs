//! Passage labelling on the real NasalSeg label cases: the fraction of
//! coronal slices whose side got a main branch point, per side and by region
//! of y (normalised frame), and Fig. 14-style figures.
//!
//! ```text
//! cargo run --release --example passages_real -- [DATA_DIR] [FIGURE_DIR]
//! ```
//! `DATA_DIR` defaults to `../shared/data/nasalseg`, `FIGURE_DIR` to
//! `reports/figures-passages` (figures of three subjects at y = 15, 30, 45 mm).
//! Every case is sliced as `rhinomorph slice` does it (label mask, automatic
//! landmarks, 7-dof alignment, default slice grid).

use rhinomorph::align::{Alignment, landmarks};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::report::passage_figure::PassageFigure;
use rhinomorph::report::plot::save_svg_png;
use rhinomorph::skeleton::{SkeletonParams, label_stack, slice_geometry};
use rhinomorph::slice::{self, SliceParams};
use std::path::PathBuf;

/// Regions of y (normalised frame, mm): name and [from, to).
const REGIONS: [(&str, f64, f64); 7] = [
    ("vestibule  y < 0", f64::NEG_INFINITY, 0.0),
    ("valve   0 ≤ y < 15", 0.0, 15.0),
    ("turbinate 15 ≤ y < 25", 15.0, 25.0),
    ("turbinate 25 ≤ y < 35", 25.0, 35.0),
    ("turbinate 35 ≤ y < 45", 35.0, 45.0),
    ("posterior 45 ≤ y < 60", 45.0, 60.0),
    ("nasophar. y ≥ 60", 60.0, f64::INFINITY),
];

const FIGURE_SUBJECTS: [&str; 3] = ["P001", "P044", "P127"];
const FIGURE_Y_MM: [f64; 3] = [15.0, 30.0, 45.0];

fn region(y: f64) -> usize {
    REGIONS
        .iter()
        .position(|&(_, a, b)| y >= a && y < b)
        .expect("regions cover every y")
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let root = PathBuf::from(args.next().unwrap_or("../shared/data/nasalseg".into()));
    let figures = PathBuf::from(args.next().unwrap_or("reports/figures-passages".into()));
    std::fs::create_dir_all(&figures)?;
    let mut paths: Vec<_> = std::fs::read_dir(root.join("labels"))?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()?;
    paths.sort();
    let params = SkeletonParams::default();
    // counts[region][side] = (slices with pixels on that side, with a branch point)
    let mut counts = [[(0usize, 0usize); 2]; REGIONS.len()];
    // Turbinate-region sides without a branch point: (all, broken skeleton).
    let mut misses = (0usize, 0usize);
    let t0 = std::time::Instant::now();
    for p in &paths {
        let id: String = p
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .split(['_', '.'])
            .next()
            .unwrap_or_default()
            .to_string();
        let labels = io::read_volume(p, &ReadLimits::default())?
            .to_labels()
            .ok_or_else(|| anyhow::anyhow!("{}: not a label volume", p.display()))?;
        let m = mask::from_labels(&labels, &MaskParams::default())?;
        let lm = landmarks::from_label_mask(&m)?;
        let a = Alignment::from_landmarks(&lm, 60.0)?;
        let stack = slice::slice(&m, &a, &SliceParams::default())?;
        let out = label_stack(&stack, &params)?;
        let mut mine = [(0usize, 0usize); 2];
        let mut turb = [(0usize, 0usize); 2];
        for (i, lab) in out.iter().enumerate() {
            let r = region(stack.y_mm(i));
            for (k, side) in [
                rhinomorph::skeleton::Side::Right,
                rhinomorph::skeleton::Side::Left,
            ]
            .into_iter()
            .enumerate()
            {
                let Some(s) = lab.sides.iter().find(|s| s.side == side) else {
                    continue;
                };
                let hit = s.main_branch_point.is_some() as usize;
                counts[r][k].0 += 1;
                counts[r][k].1 += hit;
                mine[k].0 += 1;
                mine[k].1 += hit;
                if (2..=4).contains(&r) {
                    turb[k].0 += 1;
                    turb[k].1 += hit;
                    if hit == 0 {
                        misses.0 += 1;
                        misses.1 += (s.graph.components > 1) as usize;
                    }
                }
            }
        }
        let pct = |c: (usize, usize)| 100.0 * c.1 as f64 / c.0.max(1) as f64;
        println!(
            "{id}: {} slices; branch point right {:.0} % left {:.0} % (turbinate region: right {:.0} %, left {:.0} %)",
            out.len(),
            pct(mine[0]),
            pct(mine[1]),
            pct(turb[0]),
            pct(turb[1])
        );
        // PASSAGES_ALL=P029 writes a figure of every slice of P029.
        let all = std::env::var("PASSAGES_ALL").is_ok_and(|v| v == id);
        let ys: Vec<f64> = if all {
            (0..stack.len()).map(|i| stack.y_mm(i)).collect()
        } else if FIGURE_SUBJECTS.contains(&id.as_str()) {
            FIGURE_Y_MM.to_vec()
        } else {
            Vec::new()
        };
        {
            for y in ys {
                let i = ((y - stack.y_mm(0)) / stack.spacing_mm).round() as usize;
                let fig = PassageFigure {
                    labels: &out[i],
                    geometry: slice_geometry(&stack),
                    title: format!("{id}, y = {:.0} mm (normalised frame)", stack.y_mm(i)),
                    branch_cut_mm: Some(params.branch_cut_mm),
                };
                let stem = figures.join(format!("{id}_y{:03.0}", stack.y_mm(i)));
                save_svg_png(&stem, &fig)?;
            }
        }
    }
    println!(
        "\nSlices whose side got a main branch point ({} cases, {:.0} s)",
        paths.len(),
        t0.elapsed().as_secs_f64()
    );
    println!(
        "{:<24} {:>16} {:>16} {:>16}",
        "region (y, mm)", "right", "left", "both sides"
    );
    let cell =
        |c: (usize, usize)| format!("{:.1} % of {}", 100.0 * c.1 as f64 / c.0.max(1) as f64, c.0);
    let mut total = [(0usize, 0usize); 2];
    for (r, (name, _, _)) in REGIONS.iter().enumerate() {
        let [a, b] = counts[r];
        for k in 0..2 {
            total[k].0 += counts[r][k].0;
            total[k].1 += counts[r][k].1;
        }
        println!(
            "{name:<24} {:>16} {:>16} {:>16}",
            cell(a),
            cell(b),
            cell((a.0 + b.0, a.1 + b.1))
        );
    }
    println!(
        "{:<24} {:>16} {:>16} {:>16}",
        "all",
        cell(total[0]),
        cell(total[1]),
        cell((total[0].0 + total[1].0, total[0].1 + total[1].1))
    );
    println!(
        "turbinate region: {} sides without a branch point, {} of them ({:.0} %) with a broken (multi-component) skeleton",
        misses.0,
        misses.1,
        100.0 * misses.1 as f64 / misses.0.max(1) as f64
    );
    Ok(())
}
