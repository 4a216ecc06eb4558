//! The shape statistics of a study, after the average (issue 11): reads the
//! averaging stage's tables from a study output folder, builds the nasal
//! configurations ([`crate::shape::nasal`]), runs the shape analysis (GPA
//! with slice-plane sliding, PCA, Procrustes ANOVA of the study formula,
//! allometry, pairwise group comparisons and disparity), the object-symmetry
//! asymmetry analysis and the model-quality evaluation, and writes their
//! tables and figures into the same folder.
//!
//! Reads `DIR/tables/template_control_points.csv`,
//! `DIR/tables/control_points.csv` and, when present, `DIR/tables/subjects.csv`
//! (ams_choana_mm and the covariates; subjects whose status is not `ok` are
//! left out). Without `subjects.csv` (the `average` command writes none) the
//! AMS–choana distance comes from the `rhinomorph_ams_choana_mm` key of
//! `DIR/stacks/subjects/<id>.nrrd`.
//!
//! Writes under `DIR/tables/`: `centroid_size`, `procrustes_coords`,
//! `pca_eigenvalues`, `pc_scores`, `anova` (with a formula), `allometry`
//! (`shape ~ log(csize)`, csize in mm), `pairwise`, `disparity`,
//! `disparity_pairwise` (with a grouping), `asymmetry` (ind, side, ind:side,
//! Total), `asymmetry_scores` (subject, asymmetry = ‖asymmetric
//! component‖, Procrustes units) and, with a formula, `asymmetry_anova` (the
//! formula fitted to the asymmetric components: do groups differ in their
//! asymmetry, e.g. septal deviation?), `model_quality`, `shape_points` (what each
//! point of the configuration is) and `shape_exclusions` (what = subject |
//! slice, id, reason); under `DIR/figures/`: `pca_scatter`, `scree`,
//! `mean_shape_pc1`, `tps_grid`, `model_quality` (SVG and PNG); and, when
//! the study has `DIR/stacks/average.nrrd`, the ±2 SD shapes along PC1–PC3
//! as cross-section stacks `DIR/stacks/shape_pc{1,2,3}_{minus,plus}2sd.nrrd`
//! ([`pc_extreme_stack`]), in the average's layout, for the surface export.

use crate::report::plot::save_svg_png;
use crate::report::table::Table;
use crate::runlog::StageTiming;
use crate::shape::analysis::{Analysis, AnalysisParams, analyse};
use crate::shape::data::{Groups, parse_csv};
use crate::shape::nasal::{
    NasalDataset, NasalParams, RegisteredPoint, TemplatePoint, nasal_configurations,
};
use crate::shape::quality::{QualityFigure, QualityParams, QualityRow, model_quality};
use crate::shape::symmetry::{Symmetry, SymmetryParams, bilat_symmetry};
use crate::shape::{Config, formula, tables};
use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// Parameters of the study's shape statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ShapeStudyParams {
    /// How the configurations are built.
    pub nasal: NasalParams,
    /// GPA, PCA, permutations and seed.
    pub analysis: AnalysisParams,
    /// Model formula; `None`: `shape ~ group` when the groups table has a
    /// `group` column with two or more levels, else no ANOVA.
    pub formula: Option<String>,
    /// Run the asymmetry analysis.
    pub symmetry: bool,
    /// Model quality settings.
    pub quality: QualityParams,
    /// Write the ±2 SD stacks of this many PCs (0 = none).
    pub pc_stacks: usize,
}

impl Default for ShapeStudyParams {
    fn default() -> Self {
        Self {
            nasal: NasalParams::default(),
            analysis: AnalysisParams::default(),
            formula: None,
            symmetry: true,
            quality: QualityParams::default(),
            pc_stacks: 3,
        }
    }
}

/// What [`run`] computed.
#[derive(Debug, Clone)]
pub struct ShapeStudyOutcome {
    /// The configurations, with what was dropped and why.
    pub dataset: NasalDataset,
    /// The formula used, if any.
    pub formula: Option<String>,
    /// GPA, PCA, ANOVA, allometry, pairwise, disparity.
    pub analysis: Analysis,
    /// The asymmetry analysis.
    pub symmetry: Option<Symmetry>,
    /// The study formula fitted to the asymmetric components (does the
    /// asymmetry differ between groups?).
    pub asymmetry_anova: Option<Vec<crate::shape::anova::AnovaRow>>,
    /// Compactness, generalisation, specificity.
    pub quality: Vec<QualityRow>,
    /// Wall time per step.
    pub timings: Vec<StageTiming>,
    /// The ±2 SD stacks written.
    pub pc_stacks: Vec<std::path::PathBuf>,
}

/// Scale, rotation (k × k, right-multiplied), translation (a row).
type Similarity = (f64, nalgebra::DMatrix<f64>, nalgebra::RowDVector<f64>);

/// Least-squares similarity (scale b, orthogonal R, translation t) with
/// `to ≈ b · from · R + t` (rows are points).
fn similarity(from: &Config, to: &Config) -> Similarity {
    let (mf, mt) = (from.row_mean(), to.row_mean());
    let (mut fc, mut tc) = (from.clone(), to.clone());
    for mut r in fc.row_iter_mut() {
        r -= &mf;
    }
    for mut r in tc.row_iter_mut() {
        r -= &mt;
    }
    // an orthogonal map, reflections allowed: the principal-axes rotation
    // of the GPA may have determinant −1
    let svd = (fc.transpose() * &tc).svd(true, true);
    let rot = svd.u.expect("u") * svd.v_t.expect("v");
    let b = (&fc * &rot).dot(&tc) / fc.norm_squared();
    let t = mt - (&mf * &rot) * b;
    (b, rot, t)
}

/// The average's cross-section stack warped to the shape `k_sd` standard
/// deviations along principal component `pc` (0-based): the PC shape is
/// mapped from Procrustes space into the normalised frame by the
/// similarity that best maps the consensus onto the mean normalised
/// configuration ([`NasalDataset::mean_normalised`], where the average's
/// control points lie), and every slice of the configuration is warped by
/// the 2-D thin-plate spline (λ = 0, over its control points' (x, z)) from
/// the mean to that shape — backward: each output pixel samples the
/// average at the spline from the PC shape's points to the mean's. Slices
/// outside the configuration, or whose points cannot carry a spline, are
/// copied unchanged.
pub fn pc_extreme_stack(
    average: &crate::slice::SliceStack,
    dataset: &NasalDataset,
    analysis: &Analysis,
    pc: usize,
    k_sd: f64,
) -> anyhow::Result<crate::slice::SliceStack> {
    use crate::average::warp::{Grid, SliceImage, warp_classes};
    let mean = dataset.mean_normalised();
    let (b, rot, t) = similarity(&analysis.pca.mean_shape(), &mean);
    let mut shape = analysis.pca.shape_at(pc, k_sd) * &rot * b;
    for mut r in shape.row_iter_mut() {
        r += &t;
    }
    let grid = Grid {
        x0_mm: average.origin_mm[0],
        z0_mm: average.origin_mm[2],
        pixel_mm: average.pixel_mm,
        nx: average.classes.shape()[0],
        nz: average.classes.shape()[2],
    };
    let mut out = average.clone();
    for g in &dataset.sliders.planes {
        let Some(y) = dataset.points[g[0]].y_mm else {
            continue;
        };
        let j = ((y - average.origin_mm[1]) / average.spacing_mm).round();
        if !(j >= 0.0 && (j as usize) < average.len()) {
            continue;
        }
        let j = j as usize;
        let src: Vec<[f64; 2]> = g.iter().map(|&i| [shape[(i, 0)], shape[(i, 2)]]).collect();
        let dst: Vec<[f64; 2]> = g.iter().map(|&i| [mean[(i, 0)], mean[(i, 2)]]).collect();
        let Ok(map) = crate::register::Tps2::fit(&src, &dst, 0.0) else {
            continue;
        };
        let slice = average.classes.index_axis(ndarray::Axis(1), j).to_owned();
        let img = SliceImage {
            classes: slice.view(),
            grid,
        };
        let warped = warp_classes(&img, &grid, &map, 4);
        out.classes
            .index_axis_mut(ndarray::Axis(1), j)
            .assign(&warped);
    }
    Ok(out)
}

fn read_csv(path: &Path) -> anyhow::Result<crate::shape::data::Csv> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(parse_csv(&text, path)?)
}

fn col(header: &[String], name: &str, path: &Path) -> anyhow::Result<usize> {
    header.iter().position(|h| h == name).with_context(|| {
        format!(
            "{}: no column `{name}` (header: {})",
            path.display(),
            header.join(",")
        )
    })
}

fn num(v: &str, what: &str, path: &Path, line: usize) -> anyhow::Result<f64> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .with_context(|| {
            format!(
                "{} line {line}: `{what}` is `{v}`, not a number",
                path.display()
            )
        })
}

fn opt_index(v: &str, what: &str, path: &Path, line: usize) -> anyhow::Result<Option<usize>> {
    if v.is_empty() {
        return Ok(None);
    }
    let x = num(v, what, path, line)?;
    if x < 1.0 || x.fract() != 0.0 {
        bail!(
            "{} line {line}: `{what}` is `{v}`, not a 1-based index",
            path.display()
        );
    }
    Ok(Some(x as usize))
}

/// Reads `template_control_points.csv`.
pub fn read_template(path: &Path) -> anyhow::Result<Vec<TemplatePoint>> {
    let (h, rows) = read_csv(path)?;
    let c: Vec<usize> = [
        "y_mm", "point", "side", "passage", "x", "z", "before", "after",
    ]
    .iter()
    .map(|n| col(&h, n, path))
    .collect::<anyhow::Result<_>>()?;
    rows.iter()
        .map(|(line, f)| {
            Ok(TemplatePoint {
                y_mm: num(&f[c[0]], "y_mm", path, *line)?,
                point: opt_index(&f[c[1]], "point", path, *line)?
                    .with_context(|| format!("{} line {line}: empty `point`", path.display()))?,
                side: f[c[2]].clone(),
                passage: f[c[3]].clone(),
                x: num(&f[c[4]], "x", path, *line)?,
                z: num(&f[c[5]], "z", path, *line)?,
                before: opt_index(&f[c[6]], "before", path, *line)?,
                after: opt_index(&f[c[7]], "after", path, *line)?,
            })
        })
        .collect()
}

/// Reads `control_points.csv`.
pub fn read_control_points(path: &Path) -> anyhow::Result<Vec<RegisteredPoint>> {
    let (h, rows) = read_csv(path)?;
    let c: Vec<usize> = ["subject", "y_mm", "point", "x", "z"]
        .iter()
        .map(|n| col(&h, n, path))
        .collect::<anyhow::Result<_>>()?;
    rows.iter()
        .map(|(line, f)| {
            Ok(RegisteredPoint {
                subject: f[c[0]].clone(),
                y_mm: num(&f[c[1]], "y_mm", path, *line)?,
                point: opt_index(&f[c[2]], "point", path, *line)?
                    .with_context(|| format!("{} line {line}: empty `point`", path.display()))?,
                x: num(&f[c[3]], "x", path, *line)?,
                z: num(&f[c[4]], "z", path, *line)?,
            })
        })
        .collect()
}

/// The subjects table: AMS–choana distances of the `ok` subjects, the
/// excluded ones with their status, and the covariates (every column but
/// status and reason) as a groups table.
type SubjectsTable = (BTreeMap<String, f64>, Vec<(String, String)>, Groups);

fn read_subjects(path: &Path) -> anyhow::Result<SubjectsTable> {
    let (h, rows) = read_csv(path)?;
    let cs = col(&h, "subject", path)?;
    let cd = col(&h, "ams_choana_mm", path)?;
    let cst = h.iter().position(|x| x == "status");
    let cr = h.iter().position(|x| x == "reason");
    let keep: Vec<usize> = (0..h.len())
        .filter(|&i| i != cs && Some(i) != cst && Some(i) != cr)
        .collect();
    let mut d = BTreeMap::new();
    let mut excluded = Vec::new();
    let mut g = Groups {
        columns: keep.iter().map(|&i| h[i].clone()).collect(),
        rows: Default::default(),
    };
    for (line, f) in &rows {
        let s = f[cs].clone();
        if let Some(st) = cst
            && f[st] != "ok"
        {
            let why = cr.map(|r| f[r].clone()).unwrap_or_default();
            excluded.push((s, format!("status {} in subjects.csv {why}", f[st])));
            continue;
        }
        if !f[cd].is_empty() {
            d.insert(s.clone(), num(&f[cd], "ams_choana_mm", path, *line)?);
        }
        g.rows
            .insert(s, keep.iter().map(|&i| f[i].clone()).collect());
    }
    Ok((d, excluded, g))
}

/// AMS–choana distance from a cached subject stack's header.
fn ams_choana_from_stack(path: &Path) -> anyhow::Result<f64> {
    let f = crate::io::nrrd::read(path, &crate::io::ReadLimits::default())?;
    let v = f
        .key_values
        .get("rhinomorph_ams_choana_mm")
        .with_context(|| format!("{}: no rhinomorph_ams_choana_mm key", path.display()))?;
    num(v, "rhinomorph_ams_choana_mm", path, 0)
}

/// The configurations of the study in `out_dir` (see the module docs), and
/// the covariates of `subjects.csv` when it exists.
pub fn load(
    out_dir: &Path,
    params: &NasalParams,
) -> anyhow::Result<(NasalDataset, Option<Groups>)> {
    let tables = out_dir.join("tables");
    let template = read_template(&tables.join("template_control_points.csv"))?;
    let control = read_control_points(&tables.join("control_points.csv"))?;
    let subjects = tables.join("subjects.csv");
    let (d, excluded, groups) = if subjects.exists() {
        let (d, e, g) = read_subjects(&subjects)?;
        (d, e, Some(g))
    } else {
        let mut d = BTreeMap::new();
        let ids: std::collections::BTreeSet<&str> =
            control.iter().map(|r| r.subject.as_str()).collect();
        for id in ids {
            let p = out_dir
                .join("stacks")
                .join("subjects")
                .join(format!("{id}.nrrd"));
            if let Ok(v) = ams_choana_from_stack(&p) {
                d.insert(id.to_string(), v);
            }
        }
        (d, Vec::new(), None)
    };
    let excluded_ids: Vec<&String> = excluded.iter().map(|e| &e.0).collect();
    let control: Vec<RegisteredPoint> = control
        .into_iter()
        .filter(|r| !excluded_ids.contains(&&r.subject))
        .collect();
    let mut ds = nasal_configurations(&template, &control, &d, params)
        .with_context(|| format!("nasal configurations of {}", out_dir.display()))?;
    ds.dropped_subjects.extend(excluded);
    Ok((ds, groups))
}

/// Whether `g` has a `group` column with at least two levels among `subjects`.
fn has_groups(g: &Groups, subjects: &[String]) -> bool {
    g.column_for("group", subjects)
        .is_ok_and(|v| v.iter().any(|l| *l != v[0]))
}

/// Runs the shape statistics of the study in `out_dir` and writes their
/// tables and figures there (see the module docs). `groups` overrides the
/// covariates of `subjects.csv` (keyed by subject).
pub fn run(
    out_dir: &Path,
    groups: Option<&Groups>,
    params: &ShapeStudyParams,
) -> anyhow::Result<ShapeStudyOutcome> {
    run_to(out_dir, out_dir, groups, params)
}

/// [`run`] reading the study in `study_dir` and writing into `out_dir`.
pub fn run_to(
    study_dir: &Path,
    out_dir: &Path,
    groups: Option<&Groups>,
    params: &ShapeStudyParams,
) -> anyhow::Result<ShapeStudyOutcome> {
    let mut timings = Vec::new();
    let mut time = |stage: &str, t: Instant| {
        timings.push(StageTiming {
            stage: stage.into(),
            seconds: t.elapsed().as_secs_f64(),
        })
    };
    let t = Instant::now();
    let (dataset, from_subjects) = load(study_dir, &params.nasal)?;
    time("shape: configurations", t);
    let groups = groups.cloned().or(from_subjects);
    let formula_text = match (&params.formula, &groups) {
        (Some(f), _) => Some(f.clone()),
        (None, Some(g)) if has_groups(g, &dataset.set.specimens) => Some("shape ~ group".into()),
        _ => None,
    };
    let formula = formula_text.as_deref().map(formula::parse).transpose()?;
    let t = Instant::now();
    let analysis = analyse(
        &dataset.set,
        &dataset.sliders,
        groups.as_ref(),
        formula.as_ref(),
        &params.analysis,
    )
    .with_context(|| format!("shape analysis of {}", study_dir.display()))?;
    time("shape: GPA, PCA, ANOVA", t);
    // Independent of each other: the bilateral symmetry analysis, the
    // model quality and the TPS grid's spline, side by side (each
    // deterministic, so any thread count gives the same results).
    let t = Instant::now();
    let grid = analysis.tps_grid();
    let (asym, (quality, warped_grid)) = rayon::join(
        || {
            asymmetry(
                &dataset,
                &analysis,
                groups.as_ref(),
                formula.as_ref(),
                params,
            )
        },
        || {
            rayon::join(
                || model_quality(&analysis.gpa.coords, &analysis.pca, &params.quality),
                || grid.warped(),
            )
        },
    );
    let (symmetry, asymmetry_anova) = asym?;
    let quality = quality?;
    let warped_grid = warped_grid.map_err(anyhow::Error::msg)?;
    time("shape: asymmetry, model quality, TPS grid", t);

    let t = Instant::now();
    let tdir = out_dir.join("tables");
    let fdir = out_dir.join("figures");
    for d in [&tdir, &fdir] {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let mut all = analysis.tables();
    if let Some(s) = &symmetry {
        let mut a = tables::anova(&s.anova);
        a.name = "asymmetry".into();
        all.push(a);
        if let Some(aa) = &asymmetry_anova {
            let mut a = tables::anova(aa);
            a.name = "asymmetry_anova".into();
            all.push(a);
        }
        all.push(
            Table::new("asymmetry_scores")
                .with("subject", dataset.set.names.clone())
                .with("asymmetry", s.asymmetry_magnitude()),
        );
    }
    all.push(crate::shape::quality::table(&quality));
    all.push(points_table(&dataset));
    all.push(exclusions_table(&dataset));
    for t in all {
        t.write(&tdir)?;
    }
    save_svg_png(&fdir.join("pca_scatter"), &analysis.scatter())?;
    save_svg_png(&fdir.join("scree"), &analysis.scree())?;
    save_svg_png(&fdir.join("mean_shape_pc1"), &analysis.mean_shape_vectors())?;
    save_svg_png(&fdir.join("tps_grid"), &warped_grid)?;
    save_svg_png(
        &fdir.join("model_quality"),
        &QualityFigure {
            rows: quality.clone(),
            title: format!(
                "Shape model quality ({} subjects, {} points)",
                dataset.set.n(),
                dataset.set.p()
            ),
        },
    )?;
    time("shape: tables and figures", t);
    let t = Instant::now();
    let avg_path = study_dir.join("stacks").join("average.nrrd");
    let mut pc_stacks = Vec::new();
    if params.pc_stacks > 0 && avg_path.exists() {
        let avg = crate::pipeline::prepare::read_stack(&avg_path)?;
        let d = ams_choana_from_stack(&avg_path)?;
        let sdir = out_dir.join("stacks");
        std::fs::create_dir_all(&sdir)?;
        for pc in 0..params.pc_stacks.min(analysis.pca.components()) {
            for (k, name) in [(-2.0, "minus"), (2.0, "plus")] {
                let st = pc_extreme_stack(&avg, &dataset, &analysis, pc, k)?;
                let path = sdir.join(format!("shape_pc{}_{name}2sd.nrrd", pc + 1));
                crate::pipeline::prepare::write_stack(&path, &st, d)?;
                pc_stacks.push(path);
            }
        }
    }
    time("shape: ±2 SD stacks", t);
    Ok(ShapeStudyOutcome {
        pc_stacks,
        dataset,
        formula: formula_text,
        analysis,
        symmetry,
        asymmetry_anova,
        quality,
        timings,
    })
}

/// The bilateral symmetry analysis (when asked for and the dataset has
/// pairs) and the ANOVA of its asymmetric component on `formula`.
fn asymmetry(
    dataset: &NasalDataset,
    analysis: &crate::shape::analysis::Analysis,
    groups: Option<&Groups>,
    formula: Option<&crate::shape::formula::Formula>,
    params: &ShapeStudyParams,
) -> anyhow::Result<(Option<Symmetry>, Option<Vec<crate::shape::anova::AnovaRow>>)> {
    let symmetry = if params.symmetry && !dataset.pairs.is_empty() {
        let (set, sliders, pairs) = dataset.symmetric_part()?;
        Some(bilat_symmetry(
            &set,
            &sliders,
            &pairs,
            &SymmetryParams {
                gpa: params.analysis.gpa.clone(),
                permutations: params.analysis.permutations,
                seed: params.analysis.seed,
            },
        )?)
    } else {
        None
    };
    let asymmetry_anova = match (&symmetry, formula) {
        (Some(sym), Some(f)) => {
            let g = crate::shape::analysis::with_centroid_size(
                groups,
                &dataset.set.specimens,
                &analysis.gpa.centroid_size,
            );
            Some(crate::shape::anova::anova_type1(
                &crate::shape::pca::two_d_array(&sym.asymmetric),
                f,
                &g,
                &dataset.set.specimens,
                &dataset.set.names,
                params.analysis.permutations,
                params.analysis.seed,
            )?)
        }
        _ => None,
    };
    Ok((symmetry, asymmetry_anova))
}

/// `shape_points.csv`: point (1-based), kind, y_mm (normalised),
/// template_point, side, passage, slides.
fn points_table(d: &NasalDataset) -> Table {
    let slides: std::collections::HashSet<usize> =
        d.sliders.curves.iter().map(|s| s.slide).collect();
    Table::new("shape_points")
        .with("point", (1..=d.points.len()).collect::<Vec<usize>>())
        .with("kind", d.points.iter().map(|p| p.kind).collect::<Vec<_>>())
        .with("y_mm", d.points.iter().map(|p| p.y_mm).collect::<Vec<_>>())
        .with(
            "template_point",
            crate::report::table::Values::Int(
                d.points
                    .iter()
                    .map(|p| p.template_point.map(|v| v as i64))
                    .collect(),
            ),
        )
        .with(
            "side",
            d.points.iter().map(|p| p.side.clone()).collect::<Vec<_>>(),
        )
        .with(
            "passage",
            d.points
                .iter()
                .map(|p| p.passage.clone())
                .collect::<Vec<_>>(),
        )
        .with(
            "slides",
            (0..d.points.len())
                .map(|i| slides.contains(&i))
                .collect::<Vec<_>>(),
        )
}

/// `shape_exclusions.csv`: what (subject | slice), id, reason.
fn exclusions_table(d: &NasalDataset) -> Table {
    let (mut what, mut id, mut reason) = (Vec::new(), Vec::new(), Vec::new());
    for (s, r) in &d.dropped_subjects {
        what.push("subject");
        id.push(s.clone());
        reason.push(r.clone());
    }
    for (y, subjects) in &d.dropped_slices {
        what.push("slice");
        id.push(format!("{y}"));
        reason.push(format!("not registered in {}", subjects.join(" ")));
    }
    Table::new("shape_exclusions")
        .with("what", what)
        .with("id", id)
        .with("reason", reason)
}

/// One-paragraph summary for the console.
pub fn summary(o: &ShapeStudyOutcome) -> String {
    let a = &o.analysis;
    let mut s = format!(
        "shape: {} subjects × {} points ({} sliding), {} slice(s) and {} subject(s) dropped; GPA {} passes ({} sliding, converged {}); PC1 {:.1} %, PC2 {:.1} %",
        o.dataset.set.n(),
        o.dataset.set.p(),
        o.dataset.sliders.curves.len(),
        o.dataset.dropped_slices.len(),
        o.dataset.dropped_subjects.len(),
        a.gpa.iterations,
        a.gpa.sliding_passes,
        a.gpa.converged,
        100.0 * a.pca.proportions.first().copied().unwrap_or(0.0),
        100.0 * a.pca.proportions.get(1).copied().unwrap_or(0.0),
    );
    let row = |r: &crate::shape::anova::AnovaRow| {
        format!(
            "{}: Rsq {:.3}, F {:.2}, Z {}, p {}",
            r.term,
            r.rsq.unwrap_or(f64::NAN),
            r.f.unwrap_or(f64::NAN),
            r.z.map_or("–".into(), |z| format!("{z:.2}")),
            r.p.map_or("–".into(), |p| format!("{p:.3}")),
        )
    };
    let terms = |t: &[crate::shape::anova::AnovaRow]| {
        t.iter()
            .filter(|r| r.f.is_some())
            .map(&row)
            .collect::<Vec<_>>()
            .join("; ")
    };
    if let (Some(f), Some(t)) = (&o.formula, &a.anova) {
        s += &format!("\n  {f}: {}", terms(t));
    }
    if let Some(t) = &a.allometry {
        s += &format!("\n  allometry shape ~ log(csize): {}", row(&t[0]));
    }
    if let Some(sym) = &o.symmetry {
        s += &format!(
            "\n  asymmetry: {}; {}",
            row(&sym.anova[1]),
            row(&sym.anova[0])
        );
    }
    if let (Some(f), Some(t)) = (&o.formula, &o.asymmetry_anova) {
        s += &format!("\n  asymmetric component, {f}: {}", terms(t));
    }
    s
}
