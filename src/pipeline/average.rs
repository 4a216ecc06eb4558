//! The study-level average (paper, *Matching procedure*, steps 1–5):
//! per-subject stacks and labelled skeletons, the medoid symmetric template
//! over the population's extent (`[template] extent`),
//! TPS-RPM registrations for the study's λ and for the overlap study (every
//! λ of `register.lambdas`, `rigid`, `none`), mean control points, warped
//! coverage counts, the median mask and the frequency atlas.
//!
//! Output (under `out/`, the output contract of ARCHITECTURE.md):
//! `stacks/average.nrrd`, `stacks/frequency.nrrd`, `stacks/template.nrrd`,
//! `stacks/subjects/<id>.nrrd` (each subject's slice stack, kept for
//! inspection and for the warping passes), `tables/overlap.csv`,
//! `tables/registration.csv`, `tables/template_choice.csv` (every
//! subject's summed distance to the others, which the medoid minimises),
//! `tables/template_control_points.csv`,
//! `tables/control_points.csv` (each subject's registered control points at
//! the study's λ), `figures/overlap`, `figures/features_matched`,
//! `figures/average_sheet`, `figures/average_atlas` (the average's
//! sections beside the frequency atlas), `figures/template_sheet`.

use super::prepare::{Input, Prepared, prepare, read_stack, write_stack};
use super::skeleton_spill::SkeletonSpill;
use crate::average::run::{Pass, SubjectTargets, add_subject, register_all, stack_grid};
use crate::average::warp::SliceImage;
use crate::average::{AverageParams, Coverage};
use crate::io::ReadLimits;
use crate::register::{Deformation, RegisterParams};
use crate::report::overlap_figure::{OverlapCurve, OverlapFigure};
use crate::report::table::Table;
use crate::skeleton::SkeletonParams;
use crate::skeleton::stack::{SliceSkeleton, slice_geometry};
use crate::slice::{SliceParams, SliceStack};
use crate::template::{
    Extent, TemplateParams, TemplateSlice, check_symmetric_grid, medoid, population_range,
    slice_key, symmetrise,
};
use anyhow::Context;
use ndarray::{Array3, Axis};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What the average needs of a study.
#[derive(Debug, Clone)]
pub struct AverageStudy {
    /// Subject ids and input files.
    pub subjects: Vec<(String, PathBuf)>,
    /// Input kind.
    pub input: Input,
    /// Slicing.
    pub slice: SliceParams,
    /// Skeletons and passage labels.
    pub skeleton: SkeletonParams,
    /// Template.
    pub template: TemplateParams,
    /// Registration.
    pub register: RegisterParams,
    /// Average.
    pub average: AverageParams,
    /// Output folder.
    pub out: PathBuf,
    /// Read limits.
    pub limits: ReadLimits,
    /// Ground-truth passage code volumes by subject id (synthetic cohort):
    /// feature matching is then judged against the truth.
    pub truth_passages: std::collections::BTreeMap<String, PathBuf>,
}

/// A subject that could not be used, and why.
#[derive(Debug, Clone)]
pub struct Failed {
    /// Subject id.
    pub id: String,
    /// Reason (the error chain).
    pub reason: String,
}

/// One row of `overlap.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct OverlapRow {
    /// `lambda` column: the λ, `rigid` or `none`.
    pub lambda: String,
    /// Slice position, mm.
    pub y_mm: f64,
    /// (Jaccard, pooled pairwise Dice), undefined with fewer than two subjects.
    pub overlap: Option<(f64, f64)>,
    /// Subjects warped there.
    pub n: u32,
}

/// What the average produced.
pub struct AverageOutcome {
    /// Subjects used, in study order. Their skeletons keep every field but
    /// the points (moved to disk during the run, see
    /// [`super::skeleton_spill`]).
    pub prepared: Vec<Prepared>,
    /// Subjects that failed.
    pub failed: Vec<Failed>,
    /// Id of the template's subject (the medoid).
    pub template_subject: String,
    /// How it was picked: "medoid", or "chosen" (`[template] subject`).
    pub template_rule: &'static str,
    /// The final template.
    pub template: Vec<TemplateSlice>,
    /// Per subject (order of `prepared`): the sum of its skeleton-stack
    /// distances to all others, mm, which the medoid minimises
    /// ([`crate::template::medoid`]).
    pub distance_sums: Vec<f64>,
    /// The registrations at the study's λ (final template).
    pub main: Pass,
    /// Coverage at the study's λ (final template).
    pub coverage: Coverage,
    /// Overlap rows: (lambda label, y_mm, jaccard, dice, n).
    pub overlap: Vec<OverlapRow>,
    /// Mean true AMS–choana distance of the subjects used, mm.
    pub mean_ams_choana_mm: f64,
    /// Warnings (subject / slice named).
    pub warnings: Vec<String>,
    /// Feature matching rows (paper Table 1).
    pub features: Vec<crate::average::features::FeatureRow>,
    /// Landmark agreement rows.
    pub agreement: Vec<crate::average::agreement::AgreementRow>,
    /// The average geometry: the median-mask stack on the template's slices.
    pub average: SliceStack,
}

fn progress(n: usize, what: &str) -> indicatif::ProgressBar {
    crate::progress::bar(n as u64, what)
}

/// Runs the per-subject stages for every subject (in parallel); failures
/// are collected, never fatal.
pub fn prepare_all(study: &AverageStudy, cache: &Path) -> (Vec<Prepared>, Vec<Failed>) {
    prepare_then(study, cache, |_, p| Ok(p))
}

/// [`prepare_all`], each subject passed through `then` (with its index in
/// the study) as soon as it is prepared; an error of `then` fails the subject.
fn prepare_then<T: Send>(
    study: &AverageStudy,
    cache: &Path,
    then: impl Fn(usize, Prepared) -> anyhow::Result<T> + Sync,
) -> (Vec<T>, Vec<Failed>) {
    let pb = progress(
        study.subjects.len(),
        "subjects: mask, landmarks, slices, skeletons",
    );
    let results: Vec<Result<T, Failed>> = study
        .subjects
        .par_iter()
        .enumerate()
        .map(|(k, (id, path))| {
            let r = prepare(
                id,
                path,
                study.input,
                &study.slice,
                &study.skeleton,
                cache,
                &study.limits,
                study.truth_passages.get(id).map(PathBuf::as_path),
            )
            .and_then(|p| then(k, p))
            .map_err(|e| Failed {
                id: id.clone(),
                reason: format!("{e:#}"),
            });
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    let mut ok = Vec::new();
    let mut failed = Vec::new();
    for r in results {
        match r {
            Ok(p) => ok.push(p),
            Err(f) => failed.push(f),
        }
    }
    (ok, failed)
}

/// A subject as the average holds it: its registration targets in memory,
/// its skeleton points on disk in a [`SkeletonSpill`] (under `spill_key`)
/// until feature matching reads them back. Staging each subject as soon as
/// it is prepared keeps the skeletons of all subjects from being in memory
/// at once (issue 13: memory flat in the number of subjects).
#[derive(Debug, Clone)]
pub struct StagedSubject {
    /// The subject; its skeleton keeps every field but the points.
    pub prepared: Prepared,
    /// What registration reads of it.
    pub targets: SubjectTargets,
    /// Its key in the spill (unique per spill).
    pub spill_key: usize,
}

/// Stages subject `p` under `key` in `spill`: targets at slice spacing
/// `slice_spacing_mm` decimated to cells of `point_spacing_mm`
/// ([`SubjectTargets::of`]), skeleton points to disk.
pub fn stage(
    spill: &SkeletonSpill,
    key: usize,
    mut p: Prepared,
    slice_spacing_mm: f64,
    point_spacing_mm: f64,
) -> anyhow::Result<StagedSubject> {
    let targets = SubjectTargets::of(&p.skeleton, slice_spacing_mm, point_spacing_mm);
    spill
        .put(key, &mut p.skeleton)
        .with_context(|| format!("subject {}: keeping its skeleton on disk", p.id))?;
    Ok(StagedSubject {
        prepared: p,
        targets,
        spill_key: key,
    })
}

/// Builds the template slices from a stack: each slice made symmetric,
/// skeletonised, labelled, and given control points.
pub fn template_from_stack(
    stack: &SliceStack,
    study: &AverageStudy,
) -> anyhow::Result<Vec<TemplateSlice>> {
    let (nx, _, _) = stack.classes.dim();
    check_symmetric_grid(stack.origin_mm[0], stack.pixel_mm, nx)?;
    let g = slice_geometry(stack);
    let slices: Vec<TemplateSlice> = (0..stack.len())
        .into_par_iter()
        .map(|i| {
            let sym = symmetrise(
                stack.classes.index_axis(Axis(1), i),
                study.template.mirror_side,
            );
            TemplateSlice::build(
                sym,
                &g,
                stack.y_mm(i),
                &study.skeleton,
                &study.template,
                study.register.point_spacing_mm,
                study.register.min_thickness_mm,
            )
        })
        .collect::<Result<_, _>>()?;
    // Drop empty slices at the ends (the medoid's stack extent).
    Ok(slices
        .into_iter()
        .filter(|s| s.skeleton.airway_pixels > 0)
        .collect())
}

/// The template over the population's extent ([`Extent::Population`]):
/// the template subject's slices inside [`population_range`], and at the
/// positions there where it has no airway a slice built from the subjects'
/// [`aligned_median`] (made symmetric). A position whose median is empty is
/// not filled, and the range is then the longest run of positions without
/// a gap.
fn over_population_extent(
    template: Vec<TemplateSlice>,
    prepared: &[Prepared],
    targets: &[SubjectTargets],
    study: &AverageStudy,
    like: &SliceStack,
) -> anyhow::Result<Vec<TemplateSlice>> {
    let spacing = study.slice.spacing_mm;
    let key = |y: f64| slice_key(y, spacing);
    let Some((lo, hi)) = population_range(targets.iter().map(|t| &t.present), targets.len()) else {
        return Ok(template);
    };
    let own = match (template.first(), template.last()) {
        (Some(a), Some(b)) => format!("y {}…{} mm", a.y_mm, b.y_mm),
        _ => "none".into(),
    };
    let mut slices: BTreeMap<i64, TemplateSlice> = template
        .into_iter()
        .filter(|t| (lo..=hi).contains(&key(t.y_mm)))
        .map(|t| (key(t.y_mm), t))
        .collect();
    let missing: Vec<i64> = (lo..=hi).filter(|k| !slices.contains_key(k)).collect();
    let median = aligned_median(prepared, &missing, study, like)?;
    let g = slice_geometry(like);
    let built: Vec<Option<TemplateSlice>> = missing
        .par_iter()
        .enumerate()
        .map(|(j, &k)| {
            let sym = symmetrise(median.index_axis(Axis(1), j), study.template.mirror_side);
            if sym.iter().all(|c| *c == 0) {
                return Ok(None);
            }
            let t = TemplateSlice::build(
                sym,
                &g,
                k as f64 * spacing,
                &study.skeleton,
                &study.template,
                study.register.point_spacing_mm,
                study.register.min_thickness_mm,
            )?;
            Ok((t.skeleton.airway_pixels > 0).then_some(t))
        })
        .collect::<Result<_, crate::template::TemplateError>>()?;
    let filled = built.iter().flatten().count();
    slices.extend(built.into_iter().flatten().map(|t| (key(t.y_mm), t)));
    let keys: Vec<i64> = slices.keys().copied().collect();
    let run = longest_run(&keys);
    let slices: Vec<TemplateSlice> = slices
        .into_values()
        .skip(run.start)
        .take(run.len())
        .collect();
    tracing::info!(
        "template extent: y {}…{} mm, where at least half of the {} subjects have airway \
         (the template subject's slices: {own}); {filled} positions filled from the aligned \
         median, {} slices in all",
        lo as f64 * spacing,
        hi as f64 * spacing,
        targets.len(),
        slices.len()
    );
    Ok(slices)
}

/// The median mask of the subjects aligned only (identity warps) at the
/// slice positions `keys`, `[[ix, j, iz]]` on the grid of `like`: at each,
/// of the subjects with airway there (`[average] median_fraction` of them).
/// Reads one subject stack at a time.
fn aligned_median(
    prepared: &[Prepared],
    keys: &[i64],
    study: &AverageStudy,
    like: &SliceStack,
) -> anyhow::Result<Array3<u8>> {
    let spacing = study.slice.spacing_mm;
    let y_mm: Vec<f64> = keys.iter().map(|&k| k as f64 * spacing).collect();
    let mut cov = Coverage::new(stack_grid(like), y_mm);
    if keys.is_empty() {
        return Ok(cov.median(study.average.median_fraction, 0.0));
    }
    for p in prepared {
        let stack = read_stack(&p.stack_path)?;
        let by_key: BTreeMap<i64, usize> = (0..stack.len())
            .map(|i| (slice_key(stack.y_mm(i), spacing), i))
            .collect();
        let grid = stack_grid(&stack);
        let images: Vec<Option<SliceImage<'_>>> = keys
            .iter()
            .map(|k| {
                let classes = stack.classes.index_axis(Axis(1), *by_key.get(k)?);
                classes
                    .iter()
                    .any(|c| *c != 0)
                    .then_some(SliceImage { classes, grid })
            })
            .collect();
        let maps: Vec<_> = images
            .iter()
            .map(|im| {
                im.as_ref()
                    .and(crate::average::backward_map(&[], &[], Deformation::None))
            })
            .collect();
        cov.add(&images, &maps, study.average.warp_grid_px);
    }
    Ok(cov.median(study.average.median_fraction, 0.0))
}

/// The index range of the longest run of consecutive values in sorted `keys`.
fn longest_run(keys: &[i64]) -> std::ops::Range<usize> {
    let (mut best, mut start) = (0..0, 0);
    for i in 0..keys.len() {
        if i > 0 && keys[i] != keys[i - 1] + 1 {
            start = i;
        }
        if i + 1 - start > best.len() {
            best = start..i + 1;
        }
    }
    best
}

fn template_stack(template: &[TemplateSlice], like: &SliceStack) -> SliceStack {
    let (nx, _, nz) = like.classes.dim();
    let mut c = Array3::<u8>::zeros((nx, template.len(), nz));
    for (j, t) in template.iter().enumerate() {
        c.index_axis_mut(Axis(1), j).assign(&t.classes);
    }
    SliceStack {
        classes: c,
        origin_mm: [
            like.origin_mm[0],
            template.first().map_or(0.0, |t| t.y_mm),
            like.origin_mm[2],
        ],
        pixel_mm: like.pixel_mm,
        spacing_mm: like.spacing_mm,
        clipped_voxels: 0,
    }
}

/// One pass: registrations of every subject for one deformation, then the
/// coverage counts, reading one subject stack at a time.
fn run_pass(
    template: &[TemplateSlice],
    prepared: &[Prepared],
    targets: &[SubjectTargets],
    study: &AverageStudy,
    deformation: Deformation,
    spacing: f64,
    grid: crate::average::warp::Grid,
) -> anyhow::Result<(Pass, Coverage)> {
    let pass = register_all(template, targets, spacing, deformation, &study.register);
    let mut cov = Coverage::new(grid, template.iter().map(|t| t.y_mm).collect());
    for (k, p) in prepared.iter().enumerate() {
        let stack = read_stack(&p.stack_path)?;
        add_subject(
            &mut cov,
            &stack,
            &pass.regs[k],
            &pass.means,
            study.average.warp_grid_px,
        );
    }
    Ok((pass, cov))
}

/// Runs the average of a study and writes its outputs under `study.out`.
pub fn run(study: &AverageStudy) -> anyhow::Result<AverageOutcome> {
    study.template.validate()?;
    study.register.validate()?;
    study.average.validate()?;
    let cache = study.out.join("stacks").join("subjects");
    std::fs::create_dir_all(&cache).with_context(|| format!("creating {}", cache.display()))?;
    let spill = SkeletonSpill::new()?;
    let (spacing, cell) = (study.slice.spacing_mm, study.register.point_spacing_mm);
    let (staged, failed) = prepare_then(study, &cache, |k, p| stage(&spill, k, p, spacing, cell));
    run_staged(study, &spill, staged, failed)
}

/// The study-level part of [`run`] on subjects already through the
/// per-subject stages and staged in `spill` (`subjects`, with `failed` the
/// ones that were not): `study.subjects` and `study.input` are not read
/// again. Used by `pipeline::run`, which caches the per-subject stages.
pub fn run_staged(
    study: &AverageStudy,
    spill: &SkeletonSpill,
    subjects: Vec<StagedSubject>,
    failed: Vec<Failed>,
) -> anyhow::Result<AverageOutcome> {
    study.template.validate()?;
    study.register.validate()?;
    study.average.validate()?;
    for f in &failed {
        tracing::warn!("{}: left out of the average: {}", f.id, f.reason);
    }
    anyhow::ensure!(
        subjects.len() >= 2,
        "the average needs at least two subjects that complete the per-subject stages; {} did{}",
        subjects.len(),
        failed
            .first()
            .map(|f| format!(" (first failure: {}: {})", f.id, f.reason))
            .unwrap_or_default()
    );
    let spacing = study.slice.spacing_mm;
    let mut prepared = Vec::with_capacity(subjects.len());
    let mut targets = Vec::with_capacity(subjects.len());
    let mut spill_keys = Vec::with_capacity(subjects.len());
    for s in subjects {
        prepared.push(s.prepared);
        targets.push(s.targets);
        spill_keys.push(s.spill_key);
    }
    let mut clock = PhaseClock::start();
    let pts: Vec<_> = targets.iter().map(|t| &t.points).collect();
    let (medoid_index, distance_sums) = medoid(&pts, study.template.missing_slice_penalty_mm)?;
    let m = match &study.template.subject {
        None => medoid_index,
        Some(id) => prepared.iter().position(|p| &p.id == id).with_context(|| {
            format!(
                "[template] subject = {id:?} is not among the {} subjects that completed the per-subject stages ({})",
                prepared.len(),
                prepared.iter().map(|p| p.id.as_str()).collect::<Vec<_>>().join(", ")
            )
        })?,
    };
    clock.lap("medoid");
    let template_subject = prepared[m].id.clone();
    let medoid_stack = read_stack(&prepared[m].stack_path)?;
    let mut template = template_from_stack(&medoid_stack, study)?;
    if study.template.extent == Extent::Population {
        template = over_population_extent(template, &prepared, &targets, study, &medoid_stack)?;
    }
    let grid = stack_grid(&medoid_stack);
    let mut warnings = Vec::new();
    if study.template.subject.is_none() {
        let ids: Vec<&str> = prepared.iter().map(|p| p.id.as_str()).collect();
        if let Some(w) = near_tie(&ids, &distance_sums, NEAR_TIE_FRACTION) {
            tracing::warn!("{w}");
            warnings.push(w);
        }
    }
    clock.lap("template");
    {
        let k: Vec<usize> = template.iter().map(|t| t.control.len()).collect();
        let n: Vec<usize> = template.iter().map(|t| t.points.points.len()).collect();
        tracing::info!(
            "template {}: {} slices, control points per slice max {} mean {:.1}, template points max {} mean {:.1}",
            template_subject,
            template.len(),
            k.iter().max().unwrap_or(&0),
            k.iter().sum::<usize>() as f64 / k.len().max(1) as f64,
            n.iter().max().unwrap_or(&0),
            n.iter().sum::<usize>() as f64 / n.len().max(1) as f64
        );
    }

    // The overlap study: every λ, rigid and none (first template).
    let mut deformations: Vec<Deformation> = study
        .register
        .lambdas
        .iter()
        .map(|&lambda| Deformation::Tps { lambda })
        .collect();
    let main_def = Deformation::Tps {
        lambda: study.register.lambda,
    };
    if !deformations.contains(&main_def) {
        deformations.push(main_def);
    }
    deformations.push(Deformation::Rigid);
    deformations.push(Deformation::None);
    let pb = progress(deformations.len(), "average: register and warp per λ");
    let mut overlap = Vec::new();
    let mut main = None;
    for d in deformations {
        let t0 = std::time::Instant::now();
        let (pass, cov) = run_pass(&template, &prepared, &targets, study, d, spacing, grid)?;
        tracing::info!(
            "pass {}: {:.1} s, {} iterations in all",
            d.label(),
            t0.elapsed().as_secs_f64(),
            pass.regs
                .iter()
                .flatten()
                .flatten()
                .map(|r| r.iterations)
                .sum::<usize>()
        );
        for j in 0..cov.y_mm.len() {
            overlap.push(OverlapRow {
                lambda: d.label(),
                y_mm: cov.y_mm[j],
                overlap: cov.overlap(j),
                n: cov.subjects[j],
            });
        }
        if d == main_def {
            main = Some((pass, cov));
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    let (mut main, mut coverage) = main.expect("the main λ is in the list");
    clock.lap("passes");
    // Paper step 5: the median mask's skeleton becomes the next template.
    for it in 1..study.template.iterations {
        let median = coverage.median(study.average.median_fraction, study.average.filter_sigma_mm);
        let mut st = template_stack(&template, &medoid_stack);
        st.classes = median;
        template = template_from_stack(&st, study)
            .with_context(|| format!("template iteration {}", it + 1))?;
        let (p, c) = run_pass(
            &template, &prepared, &targets, study, main_def, spacing, grid,
        )?;
        main = p;
        coverage = c;
    }
    for (k, p) in prepared.iter().enumerate() {
        for (j, r) in main.regs[k].iter().enumerate() {
            match r {
                None => {}
                Some(r) if r.failure.is_some() => warnings.push(format!(
                    "{} slice y = {} mm: {}",
                    p.id,
                    template[j].y_mm,
                    r.failure.as_deref().unwrap_or_default()
                )),
                Some(_) => {}
            }
        }
        let missing = main.regs[k].iter().filter(|r| r.is_none()).count();
        if missing * 4 > template.len() {
            warnings.push(format!(
                "{}: has no slice at {missing} of the template's {} positions",
                p.id,
                template.len()
            ));
        }
    }
    let mean_ams_choana_mm =
        prepared.iter().map(|p| p.ams_choana_mm).sum::<f64>() / prepared.len() as f64;
    drop(targets);
    let mut features = Vec::new();
    for (k, p) in prepared.iter().enumerate() {
        let skeleton = spill.get(spill_keys[k], &p.skeleton)?;
        features.extend(crate::average::features::match_subject(
            &p.id,
            &template,
            &main.regs[k],
            &skeleton,
            spacing,
            &study.average.features,
        ));
    }
    clock.lap("template iterations, feature matching");
    let mut avg = template_stack(&template, &medoid_stack);
    avg.classes = coverage.median(study.average.median_fraction, study.average.filter_sigma_mm);
    clock.lap("median mask");
    let sk: Vec<&[SliceSkeleton]> = prepared.iter().map(|p| p.skeleton.as_slice()).collect();
    let individual: Vec<_> = prepared
        .par_iter()
        .map(|p| {
            read_stack(&p.stack_path)
                .ok()
                .and_then(|s| crate::average::agreement::stack_landmarks(&s))
        })
        .collect();
    clock.lap("landmarks of the subjects' stacks");
    let (agreement, w) =
        crate::average::agreement::agreement(&avg, &sk, &individual, &study.skeleton);
    warnings.extend(w);
    clock.lap("landmarks and branch points of the average");
    let outcome = AverageOutcome {
        features,
        agreement,
        average: avg,
        prepared,
        failed,
        template_subject,
        template_rule: if study.template.subject.is_some() {
            "chosen"
        } else {
            "medoid"
        },
        template,
        distance_sums,
        main,
        coverage,
        overlap,
        mean_ams_choana_mm,
        warnings,
    };
    write_outputs(&outcome, study, &medoid_stack)?;
    clock.lap("tables and figures");
    Ok(outcome)
}

/// Wall time of the average's phases, logged at info level (where the
/// time goes, issue 13).
struct PhaseClock(std::time::Instant);

impl PhaseClock {
    fn start() -> Self {
        Self(std::time::Instant::now())
    }
    fn lap(&mut self, phase: &str) {
        tracing::info!("average, {phase}: {:.1} s", self.0.elapsed().as_secs_f64());
        self.0 = std::time::Instant::now();
    }
}

fn write_outputs(
    o: &AverageOutcome,
    study: &AverageStudy,
    like: &SliceStack,
) -> anyhow::Result<()> {
    let stacks = study.out.join("stacks");
    let tables = study.out.join("tables");
    let figures = study.out.join("figures");
    std::fs::create_dir_all(&figures).with_context(|| format!("creating {}", figures.display()))?;
    // Stacks.
    let avg = &o.average;
    write_stack(&stacks.join("average.nrrd"), avg, o.mean_ams_choana_mm)?;
    let tmpl = template_stack(&o.template, like);
    write_stack(&stacks.join("template.nrrd"), &tmpl, o.mean_ams_choana_mm)?;
    let freq = o.coverage.frequency(0.0);
    let fvol = crate::volume::Volume {
        data: freq.clone(),
        geometry: avg.to_volume().geometry,
    };
    crate::io::nrrd::write(
        stacks.join("frequency.nrrd"),
        &crate::volume::Raster::Volume(crate::volume::AnyVolume::F32(fvol)),
        &Default::default(),
    )?;
    // Tables.
    overlap_table(&o.overlap).write(&tables)?;
    registration_table(o, study).write(&tables)?;
    template_choice_table(o).write(&tables)?;
    template_points_table(&o.template).write(&tables)?;
    control_points_table(o).write(&tables)?;
    feature_table(&o.features).write(&tables)?;
    feature_summary_table(&o.features).write(&tables)?;
    agreement_table(&o.agreement).write(&tables)?;
    let per_subject = crate::average::features::features_matched_per_subject(&o.features);
    crate::report::plot::save_svg_png(
        &figures.join("features_matched"),
        &crate::report::feature_histogram::FeatureHistogram {
            title: format!(
                "Features matched per subject (of 8; {} subjects; paper Fig. 17)",
                per_subject.len()
            ),
            counts: per_subject.values().copied().collect(),
            max: 8,
        },
    )?;
    // Figures.
    let mut curves: Vec<OverlapCurve> = Vec::new();
    for r in &o.overlap {
        let (y, label) = (&r.y_mm, &r.lambda);
        let Some((jac, dice)) = &r.overlap else {
            continue;
        };
        let name = match label.as_str() {
            "rigid" | "none" => label.clone(),
            l => format!("λ = {l}"),
        };
        match curves.iter_mut().find(|c| c.label == name) {
            Some(c) => c.points.push((*y, *jac, *dice)),
            None => curves.push(OverlapCurve {
                label: name,
                points: vec![(*y, *jac, *dice)],
            }),
        }
    }
    crate::report::plot::save_svg_png(
        &figures.join("overlap"),
        &OverlapFigure {
            title: format!(
                "Overlap of the {} warped subjects vs stiffness λ (paper Fig. 16)",
                o.prepared.len()
            ),
            curves,
        },
    )?;
    crate::report::plot::save_svg_png(
        &figures.join("average_sheet"),
        &crate::report::stack_sheet::StackSheet {
            stack: avg,
            step: 5,
            title: format!(
                "Average geometry (median mask of {} subjects, λ = {}), every 5th cross-section",
                o.prepared.len(),
                study.register.lambda
            ),
            columns: 8,
        },
    )?;
    crate::report::plot::save_svg_png(
        &figures.join("average_atlas"),
        &crate::report::atlas_gallery::AtlasGallery {
            average: avg,
            frequency: &freq,
            step: 5,
            title: format!(
                "Average geometry beside the frequency atlas of {} warped subjects, every 5th cross-section",
                o.prepared.len()
            ),
            pairs_per_row: 4,
            rule: if study.average.filter_sigma_mm > 0.0 {
                format!(
                    "average = (atlas smoothed by a Gaussian of σ = {} mm) ≥ {}",
                    study.average.filter_sigma_mm, study.average.median_fraction
                )
            } else {
                format!("average = atlas ≥ {}", study.average.median_fraction)
            },
        },
    )?;
    crate::report::plot::save_svg_png(
        &figures.join("template_sheet"),
        &crate::report::stack_sheet::StackSheet {
            stack: &tmpl,
            step: 5,
            title: format!(
                "Template (symmetric {} {}), every 5th cross-section",
                o.template_rule, o.template_subject
            ),
            columns: 8,
        },
    )?;
    Ok(())
}

fn overlap_table(rows: &[OverlapRow]) -> Table {
    Table::new("overlap")
        .with(
            "lambda",
            rows.iter().map(|r| r.lambda.clone()).collect::<Vec<_>>(),
        )
        .with("y_mm", rows.iter().map(|r| r.y_mm).collect::<Vec<_>>())
        .with(
            "jaccard",
            rows.iter()
                .map(|r| r.overlap.map(|v| v.0))
                .collect::<Vec<_>>(),
        )
        .with(
            "dice",
            rows.iter()
                .map(|r| r.overlap.map(|v| v.1))
                .collect::<Vec<_>>(),
        )
        .with("n", rows.iter().map(|r| r.n as i64).collect::<Vec<_>>())
}

fn registration_table(o: &AverageOutcome, study: &AverageStudy) -> Table {
    let (mut subj, mut y, mut d, mut back, mut conv, mut it, mut why) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    for (k, p) in o.prepared.iter().enumerate() {
        for (j, r) in o.main.regs[k].iter().enumerate() {
            let Some(r) = r else { continue };
            subj.push(p.id.clone());
            y.push(o.template[j].y_mm);
            d.push(Some(r.mean_dist_mm).filter(|v| v.is_finite()));
            back.push(Some(r.mean_dist_back_mm).filter(|v| v.is_finite()));
            conv.push(r.converged);
            it.push(r.iterations as i64);
            why.push(r.failure.clone());
        }
    }
    let n = subj.len();
    Table::new("registration")
        .with("subject", subj)
        .with("y_mm", y)
        .with("lambda", vec![format!("{}", study.register.lambda); n])
        .with("mean_dist_mm", d)
        .with("converged", conv)
        .with("mean_dist_back_mm", back)
        .with("iterations", it)
        .with("failure", why)
}

/// Subject indices by increasing summed distance, ties by index (the
/// order [`crate::template::medoid`] picks from).
fn by_sum(sums: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..sums.len()).collect();
    order.sort_by(|&a, &b| sums[a].total_cmp(&sums[b]).then(a.cmp(&b)));
    order
}

/// A medoid whose summed distance lies within this fraction of the
/// runner-up's is reported as a near tie ([`near_tie`]).
pub const NEAR_TIE_FRACTION: f64 = 0.02;

/// A warning when the runner-up's summed distance (`sums`, per subject
/// `ids`) exceeds the medoid's by less than `fraction` of it: the choice is
/// then close to arbitrary, and the average can follow it (9 NasalSeg
/// cases: the label study's averages with its 1st and 6th subject as
/// template agree at Dice 0.881; the 27-case study's medoid leads by 0.4 %).
pub fn near_tie(ids: &[&str], sums: &[f64], fraction: f64) -> Option<String> {
    let order = by_sum(sums);
    let (&best, &next) = (order.first()?, order.get(1)?);
    let gap = (sums[next] - sums[best]) / sums[best];
    (gap < fraction).then(|| {
        format!(
            "template: the medoid {} (summed distance {:.2} mm) leads {} ({:.2} mm) by only {:.1} %; \
             the average can depend on this choice (tables/template_choice.csv; \
             [template] iterations = 3 lessens it, [template] subject fixes it)",
            ids[best],
            sums[best],
            ids[next],
            sums[next],
            100.0 * gap
        )
    })
}

/// `template_choice`: every subject's summed skeleton-stack distance to the
/// others, its rank (1 = the medoid) and whether it is the template. The
/// choice can be close: in the label study of the 9 NasalSeg cases with a
/// CT the four best sums lie within 5 % of each other.
fn template_choice_table(o: &AverageOutcome) -> Table {
    let mut rank = vec![0i64; o.distance_sums.len()];
    for (r, &k) in by_sum(&o.distance_sums).iter().enumerate() {
        rank[k] = r as i64 + 1;
    }
    Table::new("template_choice")
        .with(
            "subject",
            o.prepared.iter().map(|p| p.id.clone()).collect::<Vec<_>>(),
        )
        .with("distance_sum_mm", o.distance_sums.clone())
        .with("rank", rank)
        .with(
            "template",
            o.prepared
                .iter()
                .map(|p| p.id == o.template_subject)
                .collect::<Vec<_>>(),
        )
}

fn template_points_table(t: &[TemplateSlice]) -> Table {
    let (mut y, mut pt, mut side, mut pas, mut x, mut z, mut before, mut after) = (
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
        vec![],
    );
    for s in t {
        for (i, c) in s.control.iter().enumerate() {
            y.push(s.y_mm);
            pt.push(i as i64 + 1);
            side.push(side_name(c.side).to_string());
            pas.push(c.passage.name().to_string());
            x.push(c.xz[0]);
            z.push(c.xz[1]);
            before.push(c.before.map(|b| b as i64 + 1));
            after.push(c.after.map(|b| b as i64 + 1));
        }
    }
    Table::new("template_control_points")
        .with("y_mm", y)
        .with("point", pt)
        .with("side", side)
        .with("passage", pas)
        .with("x", x)
        .with("z", z)
        .with("before", crate::report::table::Values::Int(before))
        .with("after", crate::report::table::Values::Int(after))
}

fn control_points_table(o: &AverageOutcome) -> Table {
    let (mut subj, mut y, mut pt, mut x, mut z) = (vec![], vec![], vec![], vec![], vec![]);
    for (k, p) in o.prepared.iter().enumerate() {
        for (j, r) in o.main.regs[k].iter().enumerate() {
            let Some(r) = r else { continue };
            for (i, c) in r.control.iter().enumerate() {
                subj.push(p.id.clone());
                y.push(o.template[j].y_mm);
                pt.push(i as i64 + 1);
                x.push(c[0]);
                z.push(c[1]);
            }
        }
    }
    Table::new("control_points")
        .with("subject", subj)
        .with("y_mm", y)
        .with("point", pt)
        .with("x", x)
        .with("z", z)
}

fn side_name(s: crate::skeleton::label::Side) -> &'static str {
    use crate::skeleton::label::Side;
    match s {
        Side::Right => "right",
        Side::Left => "left",
        Side::Common => "common",
    }
}

fn feature_table(rows: &[crate::average::features::FeatureRow]) -> Table {
    Table::new("feature_matching")
        .with(
            "subject",
            rows.iter().map(|r| r.subject.clone()).collect::<Vec<_>>(),
        )
        .with(
            "side",
            rows.iter().map(|r| side_name(r.side)).collect::<Vec<_>>(),
        )
        .with(
            "feature",
            rows.iter().map(|r| r.feature).collect::<Vec<_>>(),
        )
        .with(
            "region",
            rows.iter().map(|r| r.region.clone()).collect::<Vec<_>>(),
        )
        .with("slices", rows.iter().map(|r| r.slices).collect::<Vec<_>>())
        .with(
            "matched_fraction",
            rows.iter().map(|r| r.matched_fraction).collect::<Vec<_>>(),
        )
        .with(
            "matched",
            rows.iter().map(|r| r.matched()).collect::<Vec<_>>(),
        )
}

/// Table-1 style: per side, feature and region, the share of subjects matched.
fn feature_summary_table(rows: &[crate::average::features::FeatureRow]) -> Table {
    use std::collections::BTreeMap;
    let mut acc: BTreeMap<(String, &str, &str), (usize, usize)> = BTreeMap::new();
    for r in rows {
        let e = acc
            .entry((r.region.clone(), side_name(r.side), r.feature))
            .or_insert((0, 0));
        e.0 += 1;
        e.1 += usize::from(r.matched());
    }
    let keys: Vec<_> = acc.keys().cloned().collect();
    Table::new("feature_matching_summary")
        .with(
            "region",
            keys.iter().map(|k| k.0.clone()).collect::<Vec<_>>(),
        )
        .with("side", keys.iter().map(|k| k.1).collect::<Vec<_>>())
        .with("feature", keys.iter().map(|k| k.2).collect::<Vec<_>>())
        .with(
            "subjects",
            keys.iter().map(|k| acc[k].0).collect::<Vec<_>>(),
        )
        .with(
            "matched_subjects",
            keys.iter().map(|k| acc[k].1).collect::<Vec<_>>(),
        )
        .with(
            "matched_percent",
            keys.iter()
                .map(|k| 100.0 * acc[k].1 as f64 / acc[k].0 as f64)
                .collect::<Vec<_>>(),
        )
}

fn agreement_table(rows: &[crate::average::agreement::AgreementRow]) -> Table {
    Table::new("landmark_agreement")
        .with(
            "name",
            rows.iter().map(|r| r.name.clone()).collect::<Vec<_>>(),
        )
        .with("y_mm", rows.iter().map(|r| r.y_mm).collect::<Vec<_>>())
        .with(
            "average_x",
            rows.iter().map(|r| r.average[0]).collect::<Vec<_>>(),
        )
        .with(
            "average_z",
            rows.iter().map(|r| r.average[2]).collect::<Vec<_>>(),
        )
        .with("mean_x", rows.iter().map(|r| r.mean[0]).collect::<Vec<_>>())
        .with("mean_z", rows.iter().map(|r| r.mean[2]).collect::<Vec<_>>())
        .with(
            "distance_mm",
            rows.iter().map(|r| r.distance_mm()).collect::<Vec<_>>(),
        )
        .with(
            "average_y",
            rows.iter().map(|r| r.average[1]).collect::<Vec<_>>(),
        )
        .with("mean_y", rows.iter().map(|r| r.mean[1]).collect::<Vec<_>>())
        .with("n", rows.iter().map(|r| r.n).collect::<Vec<_>>())
}

#[cfg(test)]
mod tests {
    use super::{longest_run, near_tie};

    #[test]
    fn the_longest_run_of_consecutive_keys_is_found() {
        assert_eq!(longest_run(&[]), 0..0);
        assert_eq!(longest_run(&[4]), 0..1);
        assert_eq!(longest_run(&[-3, -2, -1, 0, 1]), 0..5);
        // 2…4 beats −5 and 7…8; the first of equal runs wins.
        assert_eq!(longest_run(&[-5, 2, 3, 4, 7, 8]), 1..4);
        assert_eq!(longest_run(&[1, 2, 5, 6]), 0..2);
    }

    #[test]
    fn a_medoid_close_to_the_runner_up_is_a_near_tie() {
        let ids = ["A", "B", "C"];
        let w = near_tie(&ids, &[30.0, 20.0, 20.3], 0.02).expect("1.5 % apart");
        assert!(
            w.contains("medoid B") && w.contains("leads C") && w.contains("1.5 %"),
            "{w}"
        );
        assert_eq!(
            near_tie(&ids, &[30.0, 20.0, 20.5], 0.02),
            None,
            "2.5 % apart"
        );
        assert_eq!(near_tie(&ids[..1], &[20.0], 0.02), None, "one subject");
    }
}
