//! The CSA stage of a study: every subject's cached slice stack and the
//! average geometry labelled per passage ([`crate::skeleton::label_stack`])
//! and measured ([`crate::csa`]), one subject at a time; the population band
//! and the figures (paper Figs. 18–19).
//!
//! Writes `tables/csa.csv` (subject — `average` for the average geometry —,
//! side, passage, y_mm, area_mm2, perimeter_mm, hydraulic_diameter_mm, then
//! pixels), `tables/csa_population.csv` (side, passage, y_mm, n, mean, p10,
//! p50, p90 of the area, then the average's area and its percentile),
//! `tables/hydraulic_diameter_population.csv` (the same for the hydraulic
//! diameter), `tables/csa_band.csv` (per side and passage: positions where
//! the average has the part, how many lie within p10–p90), with ground truth
//! (synthetic cohort) `tables/csa_truth.csv`, and the figures `csa_passages`,
//! `csa_total`, `csa_asymmetry`, `hydraulic_diameter_total` and
//! `hydraulic_diameter_passages`.

use super::prepare::read_stack_scaled;
use crate::align::transform::NORMALISED_AMS_CHOANA_MM;
use crate::csa::population::{Accumulator, PopulationRow};
use crate::csa::{CsaParams, CsaRow, Part, SliceParts, measure_slice, parts_from_codes};
use crate::report::csa_figure::{ProfileFigure, ProfilePanel};
use crate::report::table::Table;
use crate::skeleton::{Passage, Side, SkeletonParams, label_stack};
use crate::slice::SliceStack;
use anyhow::Context;
use ndarray::Axis;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// One subject's input to the CSA stage.
#[derive(Debug, Clone)]
pub struct CsaSubject {
    /// Subject id.
    pub id: String,
    /// Its cached slice stack (normalised frame, with its AMS–choana distance).
    pub stack_path: PathBuf,
    /// Ground-truth passage codes on the same grid, when known.
    pub truth_path: Option<PathBuf>,
}

/// Inputs of the CSA stage.
#[derive(Debug, Clone)]
pub struct CsaStudy<'a> {
    /// Subjects.
    pub subjects: Vec<CsaSubject>,
    /// The average geometry and the true AMS–choana distance it is shown at
    /// (the cohort's mean).
    pub average: Option<(&'a SliceStack, f64)>,
    /// Passage labelling.
    pub skeleton: SkeletonParams,
    /// Measurement.
    pub csa: CsaParams,
    /// Output folder.
    pub out: PathBuf,
}

/// CSA of each passage summed over the slices where the side has all three
/// passages, against the ground truth on the same slices.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthRow {
    /// Subject.
    pub subject: String,
    /// Side.
    pub side: Side,
    /// Passage.
    pub passage: Passage,
    /// Slices used.
    pub slices: usize,
    /// Sum of the measured areas, mm².
    pub area_mm2: f64,
    /// Sum of the true areas, mm².
    pub truth_area_mm2: f64,
}

impl TruthRow {
    /// (measured − truth) / truth.
    pub fn relative_error(&self) -> Option<f64> {
        (self.truth_area_mm2 > 0.0).then(|| self.area_mm2 / self.truth_area_mm2 - 1.0)
    }
}

/// The band check per side and part: positions where the average has the
/// part and how many lie within the subjects' p10–p90.
#[derive(Debug, Clone, PartialEq)]
pub struct BandRow {
    /// Side.
    pub side: Side,
    /// Part.
    pub part: Part,
    /// Positions with both an average value and at least 2 subjects.
    pub positions: usize,
    /// Of those, positions with the average within [p10, p90].
    pub inside: usize,
}

/// What the stage computed.
#[derive(Debug, Clone)]
pub struct CsaOutcome {
    /// Rows of the average geometry.
    pub average: Vec<CsaRow>,
    /// Area band per position.
    pub area: Vec<PopulationRow>,
    /// Hydraulic-diameter band per position.
    pub hydraulic_diameter: Vec<PopulationRow>,
    /// Band check of the area.
    pub band: Vec<BandRow>,
    /// Ground-truth comparison (synthetic cohort).
    pub truth: Vec<TruthRow>,
    /// Subjects that could not be measured, with the reason.
    pub failed: Vec<(String, String)>,
    /// Subjects measured.
    pub measured: usize,
}

/// Labels and measures every slice of `stack` at true size `ams_choana_mm`.
pub fn measure_stack(
    stack: &SliceStack,
    ams_choana_mm: f64,
    skeleton: &SkeletonParams,
    csa: &CsaParams,
) -> anyhow::Result<Vec<CsaRow>> {
    let labels = label_stack(stack, skeleton)?;
    let scale = ams_choana_mm / NORMALISED_AMS_CHOANA_MM;
    let mut rows = Vec::new();
    for (i, l) in labels.iter().enumerate() {
        rows.extend(measure_slice(
            SliceParts::from(l),
            stack.y_mm(i),
            stack.pixel_mm,
            scale,
            csa,
        )?);
    }
    Ok(rows)
}

/// Measures a ground-truth code stack (no labelling).
fn measure_truth(
    codes: &SliceStack,
    ams_choana_mm: f64,
    csa: &CsaParams,
) -> anyhow::Result<Vec<CsaRow>> {
    let scale = ams_choana_mm / NORMALISED_AMS_CHOANA_MM;
    let mut rows = Vec::new();
    for i in 0..codes.len() {
        let (side, passage) = parts_from_codes(codes.classes.index_axis(Axis(1), i));
        let p = SliceParts {
            side: side.view(),
            passage: passage.view(),
        };
        rows.extend(measure_slice(p, codes.y_mm(i), codes.pixel_mm, scale, csa)?);
    }
    Ok(rows)
}

const SPLIT: [Passage; 3] = [Passage::Inferior, Passage::Middle, Passage::Superior];

/// Per side and passage, areas summed over the slices where both the
/// labelling and the truth split the side into all three passages and
/// nothing else (a slice
/// the truth leaves `common` — no branch point in the model — has no true
/// passage areas to compare with); `common` rows report what the truth
/// leaves unsplit on the slices where the labelling splits.
fn truth_rows(subject: &str, measured: &[CsaRow], truth: &[CsaRow]) -> Vec<TruthRow> {
    let by_slice = |rows: &[CsaRow]| -> BTreeMap<(Side, i64), Vec<CsaRow>> {
        let mut m: BTreeMap<(Side, i64), Vec<CsaRow>> = BTreeMap::new();
        for r in rows {
            m.entry((r.side, (r.y_mm * 1000.0).round() as i64))
                .or_default()
                .push(*r);
        }
        m
    };
    let (m, t) = (by_slice(measured), by_slice(truth));
    // Split: all three passages and no `common` pixels on the side.
    let split = |rows: Option<&Vec<CsaRow>>| {
        rows.is_some_and(|rows| {
            SPLIT
                .iter()
                .all(|&q| rows.iter().any(|r| r.part == Part::Passage(q)))
                && !rows
                    .iter()
                    .any(|r| r.part == Part::Passage(Passage::Common))
        })
    };
    let area = |rows: Option<&Vec<CsaRow>>, p: Passage| {
        rows.and_then(|rows| rows.iter().find(|r| r.part == Part::Passage(p)))
            .map_or(0.0, |r| r.area_mm2)
    };
    let mut out = Vec::new();
    for side in [Side::Right, Side::Left] {
        for p in [
            Passage::Inferior,
            Passage::Middle,
            Passage::Superior,
            Passage::Common,
        ] {
            let mut row = TruthRow {
                subject: subject.to_string(),
                side,
                passage: p,
                slices: 0,
                area_mm2: 0.0,
                truth_area_mm2: 0.0,
            };
            for (k, rows) in m.iter().filter(|(k, _)| k.0 == side) {
                let (ours, theirs) = (Some(rows), t.get(k));
                let both = split(ours) && split(theirs);
                let counted = if p == Passage::Common {
                    split(ours) && !split(theirs)
                } else {
                    both
                };
                if !counted {
                    continue;
                }
                row.slices += 1;
                row.area_mm2 += area(ours, p);
                row.truth_area_mm2 += area(theirs, p);
            }
            out.push(row);
        }
    }
    out
}

/// Runs the stage and writes its tables and figures (see the module docs).
/// A subject that cannot be read or labelled is reported in
/// [`CsaOutcome::failed`]; the rest go on.
pub fn run(study: &CsaStudy<'_>) -> anyhow::Result<CsaOutcome> {
    study.csa.validate()?;
    let mut area = Accumulator::new(|r| Some(r.area_mm2));
    let mut dh = Accumulator::new(|r| r.hydraulic_diameter_mm);
    let mut table = CsaColumns::default();
    let mut truth = Vec::new();
    let mut failed = Vec::new();
    let mut profiles: Vec<(String, Vec<CsaRow>)> = Vec::new();
    let pb = crate::progress::bar(study.subjects.len() as u64, "csa: label and measure");
    // Subjects side by side (one stack per worker in memory), their rows
    // gathered in study order.
    let results: Vec<anyhow::Result<(Vec<CsaRow>, Vec<TruthRow>)>> = study
        .subjects
        .par_iter()
        .map(|s| {
            let r = (|| -> anyhow::Result<(Vec<CsaRow>, Vec<TruthRow>)> {
                let (stack, ams_choana) = read_stack_scaled(&s.stack_path)?;
                let rows = measure_stack(&stack, ams_choana, &study.skeleton, &study.csa)
                    .with_context(|| s.stack_path.display().to_string())?;
                let t = match &s.truth_path {
                    Some(p) => {
                        let (codes, a) = read_stack_scaled(p)?;
                        truth_rows(&s.id, &rows, &measure_truth(&codes, a, &study.csa)?)
                    }
                    None => Vec::new(),
                };
                Ok((rows, t))
            })();
            pb.inc(1);
            r
        })
        .collect();
    for (s, r) in study.subjects.iter().zip(results) {
        match r {
            Ok((rows, t)) => {
                area.add(&rows);
                dh.add(&rows);
                table.push(&s.id, &rows);
                truth.extend(t);
                // Kept for the figures: ~100 slices × 15 rows per subject.
                profiles.push((s.id.clone(), rows));
            }
            Err(e) => failed.push((s.id.clone(), format!("{e:#}"))),
        }
    }
    pb.finish_and_clear();
    let average = match study.average {
        Some((stack, a)) => {
            measure_stack(stack, a, &study.skeleton, &study.csa).context("the average geometry")?
        }
        None => Vec::new(),
    };
    table.push("average", &average);
    let avg = study.average.map(|_| average.as_slice());
    let area_rows = area.summarise(avg);
    let dh_rows = dh.summarise(avg);
    let band = band_rows(&area_rows);
    let out = CsaOutcome {
        average,
        area: area_rows,
        hydraulic_diameter: dh_rows,
        band,
        truth,
        failed,
        measured: profiles.len(),
    };
    write(study, &out, table, &profiles)?;
    Ok(out)
}

fn band_rows(rows: &[PopulationRow]) -> Vec<BandRow> {
    let mut m: BTreeMap<(u8, Part), BandRow> = BTreeMap::new();
    for r in rows {
        let (Some(inside), true) = (r.average_in_band(), r.n >= 2) else {
            continue;
        };
        let s = match r.side {
            Side::Right => 0,
            Side::Left => 1,
            Side::Common => 2,
        };
        let b = m.entry((s, r.part)).or_insert(BandRow {
            side: r.side,
            part: r.part,
            positions: 0,
            inside: 0,
        });
        b.positions += 1;
        b.inside += inside as usize;
    }
    m.into_values().collect()
}

/// The columns of `csa.csv`, filled one subject at a time.
#[derive(Debug, Default)]
struct CsaColumns {
    subject: Vec<String>,
    side: Vec<&'static str>,
    passage: Vec<&'static str>,
    y_mm: Vec<f64>,
    area: Vec<f64>,
    perimeter: Vec<f64>,
    dh: Vec<Option<f64>>,
    pixels: Vec<usize>,
}

impl CsaColumns {
    fn push(&mut self, id: &str, rows: &[CsaRow]) {
        for r in rows {
            self.subject.push(id.to_string());
            self.side.push(r.side.name());
            self.passage.push(r.part.name());
            self.y_mm.push(r.y_mm);
            self.area.push(r.area_mm2);
            self.perimeter.push(r.perimeter_mm);
            self.dh.push(r.hydraulic_diameter_mm);
            self.pixels.push(r.pixels);
        }
    }

    fn table(self) -> Table {
        Table::new("csa")
            .with("subject", self.subject)
            .with("side", self.side)
            .with("passage", self.passage)
            .with("y_mm", self.y_mm)
            .with("area_mm2", self.area)
            .with("perimeter_mm", self.perimeter)
            .with("hydraulic_diameter_mm", self.dh)
            .with("pixels", self.pixels)
    }
}

fn population_table(name: &str, rows: &[PopulationRow]) -> Table {
    Table::new(name)
        .with(
            "side",
            rows.iter().map(|r| r.side.name()).collect::<Vec<_>>(),
        )
        .with(
            "passage",
            rows.iter().map(|r| r.part.name()).collect::<Vec<_>>(),
        )
        .with("y_mm", rows.iter().map(|r| r.y_mm).collect::<Vec<_>>())
        .with("n", rows.iter().map(|r| r.n).collect::<Vec<_>>())
        .with("mean", rows.iter().map(|r| r.mean).collect::<Vec<_>>())
        .with("p10", rows.iter().map(|r| r.p10).collect::<Vec<_>>())
        .with("p50", rows.iter().map(|r| r.p50).collect::<Vec<_>>())
        .with("p90", rows.iter().map(|r| r.p90).collect::<Vec<_>>())
        .with(
            "average",
            rows.iter().map(|r| r.average).collect::<Vec<_>>(),
        )
        .with(
            "average_percentile",
            rows.iter()
                .map(|r| r.average_percentile)
                .collect::<Vec<_>>(),
        )
}

fn write(
    study: &CsaStudy<'_>,
    o: &CsaOutcome,
    table: CsaColumns,
    profiles: &[(String, Vec<CsaRow>)],
) -> anyhow::Result<()> {
    let tables = study.out.join("tables");
    table.table().write(&tables)?;
    population_table("csa_population", &o.area).write(&tables)?;
    population_table("hydraulic_diameter_population", &o.hydraulic_diameter).write(&tables)?;
    Table::new("csa_band")
        .with(
            "side",
            o.band.iter().map(|r| r.side.name()).collect::<Vec<_>>(),
        )
        .with(
            "passage",
            o.band.iter().map(|r| r.part.name()).collect::<Vec<_>>(),
        )
        .with(
            "positions",
            o.band.iter().map(|r| r.positions).collect::<Vec<_>>(),
        )
        .with(
            "inside_p10_p90",
            o.band.iter().map(|r| r.inside).collect::<Vec<_>>(),
        )
        .with(
            "fraction",
            o.band
                .iter()
                .map(|r| (r.positions > 0).then(|| r.inside as f64 / r.positions as f64))
                .collect::<Vec<_>>(),
        )
        .write(&tables)?;
    if !o.truth.is_empty() {
        let t = &o.truth;
        Table::new("csa_truth")
            .with(
                "subject",
                t.iter().map(|r| r.subject.clone()).collect::<Vec<_>>(),
            )
            .with("side", t.iter().map(|r| r.side.name()).collect::<Vec<_>>())
            .with(
                "passage",
                t.iter().map(|r| r.passage.name()).collect::<Vec<_>>(),
            )
            .with("slices", t.iter().map(|r| r.slices).collect::<Vec<_>>())
            .with("area_mm2", t.iter().map(|r| r.area_mm2).collect::<Vec<_>>())
            .with(
                "truth_area_mm2",
                t.iter().map(|r| r.truth_area_mm2).collect::<Vec<_>>(),
            )
            .with(
                "relative_error",
                t.iter().map(TruthRow::relative_error).collect::<Vec<_>>(),
            )
            .write(&tables)?;
    }
    let figures = study.out.join("figures");
    let n = profiles.len();
    let panels = |parts: &[(Side, Part)],
                  pick: fn(&CsaRow) -> Option<f64>,
                  band: &[PopulationRow]|
     -> Vec<ProfilePanel> {
        parts
            .iter()
            .map(|&(side, part)| {
                let series = |rows: &[CsaRow]| -> Vec<(f64, f64)> {
                    rows.iter()
                        .filter(|r| r.side == side && r.part == part)
                        .filter_map(|r| pick(r).map(|v| (r.y_mm, v)))
                        .collect()
                };
                ProfilePanel {
                    title: format!("{} — {}", side.name(), part.name()),
                    subjects: profiles.iter().map(|(_, r)| series(r)).collect(),
                    band: band
                        .iter()
                        .filter(|r| r.side == side && r.part == part && r.n >= 2)
                        .map(|r| (r.y_mm, r.p10, r.p50, r.p90))
                        .collect(),
                    average: series(&o.average),
                }
            })
            .collect()
    };
    let passages: Vec<(Side, Part)> = [Side::Right, Side::Left]
        .into_iter()
        .flat_map(|s| SPLIT.map(|p| (s, Part::Passage(p))))
        .collect();
    let totals = [
        (Side::Right, Part::Total),
        (Side::Left, Part::Total),
        (Side::Common, Part::Total),
    ];
    let area_unit = "cross-sectional area (mm², true size)";
    let dh_unit = "hydraulic diameter 4A/P (mm, true size)";
    let figs = [
        (
            "csa_passages",
            format!("CSA per passage: {n} subjects (thin), p10–p90 band, average (bold)"),
            area_unit,
            panels(&passages, |r| Some(r.area_mm2), &o.area),
            3,
        ),
        (
            "csa_total",
            format!("Total CSA per side: {n} subjects (thin), p10–p90 band, average (bold)"),
            area_unit,
            panels(&totals, |r| Some(r.area_mm2), &o.area),
            3,
        ),
        (
            "hydraulic_diameter_passages",
            format!("Hydraulic diameter per passage: {n} subjects, p10–p90 band, average"),
            dh_unit,
            panels(
                &passages,
                |r| r.hydraulic_diameter_mm,
                &o.hydraulic_diameter,
            ),
            3,
        ),
        (
            "hydraulic_diameter_total",
            format!("Hydraulic diameter per side: {n} subjects, p10–p90 band, average"),
            dh_unit,
            panels(&totals, |r| r.hydraulic_diameter_mm, &o.hydraulic_diameter),
            3,
        ),
    ];
    for (stem, title, unit, panels, columns) in figs {
        let f = ProfileFigure {
            title,
            y_label: unit.to_string(),
            panels,
            columns,
            zero_line: false,
            shared_scale: stem.ends_with("passages"),
        };
        crate::report::plot::save_svg_png(&figures.join(stem), &f)?;
    }
    // Left–right asymmetry of the total area, (R − L) / (R + L).
    let asym = |rows: &[CsaRow]| -> Vec<(f64, f64)> {
        let mut m: BTreeMap<i64, (f64, [f64; 2])> = BTreeMap::new();
        for r in rows.iter().filter(|r| r.part == Part::Total) {
            let e = m
                .entry((r.y_mm * 1000.0).round() as i64)
                .or_insert((r.y_mm, [0.0; 2]));
            match r.side {
                Side::Right => e.1[0] = r.area_mm2,
                Side::Left => e.1[1] = r.area_mm2,
                Side::Common => {}
            }
        }
        m.into_values()
            .filter(|(_, [a, b])| *a > 0.0 && *b > 0.0)
            .map(|(y, [a, b])| (y, (a - b) / (a + b)))
            .collect()
    };
    let subj: Vec<Vec<(f64, f64)>> = profiles.iter().map(|(_, r)| asym(r)).collect();
    let mut acc: BTreeMap<i64, (f64, Vec<f64>)> = BTreeMap::new();
    for s in &subj {
        for &(y, v) in s {
            acc.entry((y * 1000.0).round() as i64)
                .or_insert((y, vec![]))
                .1
                .push(v);
        }
    }
    let band = acc
        .into_values()
        .filter(|(_, v)| v.len() >= 2)
        .map(|(y, mut v)| {
            v.sort_by(f64::total_cmp);
            use crate::csa::population::quantile;
            (y, quantile(&v, 0.1), quantile(&v, 0.5), quantile(&v, 0.9))
        })
        .collect();
    let f = ProfileFigure {
        title: format!(
            "Left–right asymmetry of the total CSA: {n} subjects, p10–p90 band, average"
        ),
        y_label: "(right − left) / (right + left)".into(),
        panels: vec![ProfilePanel {
            title: "positive: right side larger (nasal cycle, septal deviation)".into(),
            subjects: subj,
            band,
            average: asym(&o.average),
        }],
        columns: 1,
        zero_line: true,
        shared_scale: true,
    };
    crate::report::plot::save_svg_png(&figures.join("csa_asymmetry"), &f)?;
    Ok(())
}
