//! `rhinomorph run`: every stage of a study, in order, with a cache.
//!
//! 1. **prepare** (per subject, in parallel): mask → landmarks → alignment →
//!    slice stack → labelled skeletons ([`super::prepare`]). Cached per
//!    subject, keyed by the input file's bytes (and the ground-truth file's,
//!    for the synthetic cohort) + the input kind + `[prep]`, `[slice]`,
//!    `[skeleton]`. A subject that fails is cached as a failure too (its
//!    reason), marked `failed` in `tables/subjects.csv` and left out of
//!    everything after.
//! 2. **average** ([`super::average::run_prepared`]), keyed by the prepare
//!    keys of the subjects used + `[slice]`, `[skeleton]`, `[template]`,
//!    `[register]`, `[average]`.
//! 3. **csa** ([`super::csa`]), keyed by the average's key + `[csa]`,
//!    `[skeleton]`; a subject it cannot measure is marked `failed`
//!    (reason `csa: …`) and left out of the shape statistics.
//! 4. **export** of the average ([`super::export`]), keyed by the average's
//!    key + `[surface]`.
//! 5. **shape** ([`super::shape`]), keyed by the average's key, the bytes of
//!    `subjects.csv`, `[shape]` and the seed.
//!
//! Each population stage writes into a fresh cache entry
//! ([`super::cache`]), which is then copied into the output folder: a
//! rerun of an unchanged study copies the same bytes again and computes
//! nothing. A failure of csa, export or shape is reported (summary,
//! `run.json`) and the run goes on; without an average there is nothing to
//! go on with, so fewer than two prepared subjects, or a failed average, is
//! an error (listing every subject's reason).

use super::cache::{Cache, Entry, KeyBuilder, Lookup};
use super::prepare::{Input, Prepared, prepare_with, read_stack_scaled};
use crate::io::ReadLimits;
use crate::prep::mask::LabelSpec;
use crate::report::table::{Table, Values};
use crate::runlog::{RunRecord, StageRecord, SubjectStatus, hash_file};
use crate::study::{Covariate, InputKind, Study};
use anyhow::{Context, bail};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How to run a study.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder (the output contract; the cache is `out/cache`).
    pub out: PathBuf,
    /// Read limits.
    pub limits: ReadLimits,
    /// Ground-truth passage code volumes by subject id (synthetic cohort).
    pub truth_passages: BTreeMap<String, PathBuf>,
    /// The command recorded in `run.json` (`run`, `demo`).
    pub command: String,
    /// More parameters to record in `run.json` (e.g. the demo's generator).
    pub extra_params: serde_json::Value,
    /// Swap the right and left cavity labels of a subject whose sides look
    /// swapped ([`super::prepare::side_check`]); otherwise only warn.
    pub fix_sides: bool,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The record written to `run.json`.
    pub record: RunRecord,
    /// One line per stage (also in `record.stages`).
    pub summaries: Vec<String>,
}

/// A subject's row of `subjects.csv`.
#[derive(Debug, Clone)]
struct SubjectRow {
    id: String,
    failure: Option<String>,
    ams_choana_mm: Option<f64>,
    covariates: BTreeMap<String, Covariate>,
}

impl SubjectRow {
    /// `ok`, `excluded` (a duplicate: left out by rule, not broken) or `failed`.
    fn status(&self) -> &'static str {
        match &self.failure {
            None => "ok",
            Some(f) if f.starts_with("duplicate: ") => "excluded",
            Some(_) => "failed",
        }
    }
}

/// `meta.json` of a prepare entry.
#[derive(Debug, Serialize, Deserialize)]
struct PreparedMeta {
    id: String,
    ams_choana_mm: f64,
    scale_factor: f64,
    ams: [f64; 3],
    choana: [f64; 3],
    /// Warnings of the subject (e.g. swapped sides), repeated on every run.
    #[serde(default)]
    warnings: Vec<String>,
}

/// `stage.json` of a population entry: what the summary needs on a hit.
#[derive(Debug, Default, Serialize, Deserialize)]
struct StageInfo {
    summary: String,
    #[serde(default)]
    warnings: Vec<String>,
    /// Subjects the stage could not use: (id, reason).
    #[serde(default)]
    failed: Vec<(String, String)>,
}

const STAGE_INFO: &str = "stage.json";

/// The prepare stage's input kind from the study's.
pub fn input_of(study: &Study) -> anyhow::Result<Input> {
    Ok(match &study.input {
        InputKind::Labels { labels } => Input::Labels(LabelSpec {
            right: labels.right,
            left: labels.left,
            nasopharynx: labels.nasopharynx,
            sinuses: labels.sinuses,
        }),
        InputKind::Ct {
            hu_threshold,
            ams,
            drop_sinuses,
        } => Input::Ct {
            hu_threshold: *hu_threshold,
            ams: *ams,
            drop_sinuses: *drop_sinuses,
        },
        InputKind::Mesh => bail!("`run` does not read mesh inputs yet (kind = \"mesh\")"),
    })
}

/// Runs every stage of `study` into `opts.out` (see the module docs);
/// `report` receives each stage's summary line as the stage ends.
pub fn run(study: &Study, opts: &RunOptions, report: &dyn Fn(&str)) -> anyhow::Result<RunOutcome> {
    study.params.validate()?;
    let input = input_of(study)?;
    let out = &opts.out;
    let cache = Cache::open(out.join("cache"))?;
    // Half-written files of a killed run (never read, never renamed into place).
    let stale = crate::io::atomic::remove_stale(out);
    if stale > 0 {
        tracing::info!(
            "removed {stale} temporary file(s) a killed run left in {}",
            out.display()
        );
    }
    let mut rec = RunRecord::new(opts.command.clone());
    rec.seed = Some(study.seed);
    rec.params = serde_json::json!({
        "study": study.name,
        "input": study.input,
        "stages": study.params,
        "extra": opts.extra_params,
    });
    let mut summaries = Vec::new();
    let mut say = |rec: &mut RunRecord, s: StageRecord| {
        report(&s.summary);
        summaries.push(s.summary.clone());
        rec.stages.push(s);
    };

    // Input hashes (run.json and the prepare keys).
    let t = Instant::now();
    let hashes: Vec<(String, Option<String>)> = study
        .subjects
        .par_iter()
        .map(|s| -> anyhow::Result<_> {
            let f = s
                .files
                .first()
                .with_context(|| format!("subject {} has no file", s.id))?;
            let h = hash_file(f)?;
            let truth = match opts.truth_passages.get(&s.id) {
                Some(p) => Some(hash_file(p)?.sha256),
                None => None,
            };
            Ok((h.sha256, truth))
        })
        .collect::<anyhow::Result<_>>()?;
    for s in &study.subjects {
        rec.add_input(&s.files[0])?;
    }
    // Duplicate subjects: the same input bytes under two ids (NasalSeg has
    // such pairs). The first keeps its place; a later one is excluded with
    // the reason, and not computed.
    let duplicate_of: Vec<Option<String>> = {
        let mut first: BTreeMap<&str, &str> = BTreeMap::new();
        study
            .subjects
            .iter()
            .zip(&hashes)
            .map(|(s, (h, _))| match first.get(h.as_str()) {
                Some(id) => Some(format!(
                    "duplicate: its input {} has the same bytes (SHA-256 {}…) as subject {id}'s; \
                     the first is kept",
                    s.files[0].display(),
                    &h[..12]
                )),
                None => {
                    first.insert(h, &s.id);
                    None
                }
            })
            .collect()
    };
    rec.timings.push(crate::runlog::StageTiming {
        stage: "hash inputs".into(),
        seconds: t.elapsed().as_secs_f64(),
    });

    // 1. prepare.
    let t = Instant::now();
    let pb = crate::progress::bar(study.subjects.len() as u64, "prepare");
    let p = &study.params;
    let results: Vec<(String, PrepareResult)> = study
        .subjects
        .par_iter()
        .zip(&hashes)
        .zip(&duplicate_of)
        .map(|((s, (h, truth)), dup)| {
            if let Some(why) = dup {
                return (String::new(), PrepareResult::Error(why.clone()));
            }
            let key = KeyBuilder::new("prepare")
                .text("id", &s.id)
                .text("input", h)
                .text("truth", truth.as_deref().unwrap_or(""))
                .json("kind", &study.input)
                .json("prep", &p.prep)
                .json("slice", &p.slice)
                .json("skeleton", &p.skeleton)
                .text("fix_sides", if opts.fix_sides { "yes" } else { "" })
                .finish();
            let r = prepare_cached(&cache, &key, &s.id, &s.files[0], input, study, opts);
            pb.inc(1);
            (key, r)
        })
        .collect();
    pb.finish_and_clear();
    let mut rows: Vec<SubjectRow> = Vec::new();
    let mut prepared: Vec<(String, Prepared)> = Vec::new();
    let (mut cached, mut computed, mut corrupt) = (0, 0, 0);
    let mut duplicates = 0;
    for ((s, (key, r)), dup) in study.subjects.iter().zip(results).zip(&duplicate_of) {
        let mut row = SubjectRow {
            id: s.id.clone(),
            failure: None,
            ams_choana_mm: None,
            covariates: s.covariates.clone(),
        };
        if let Some(why) = dup {
            duplicates += 1;
            row.failure = Some(why.clone());
            rows.push(row);
            continue;
        }
        match r {
            PrepareResult::Done {
                value,
                hit,
                was_corrupt,
            } => {
                if hit {
                    cached += 1;
                } else {
                    computed += 1;
                }
                corrupt += usize::from(was_corrupt);
                match value {
                    Ok(pr) => {
                        for w in &pr.warnings {
                            tracing::warn!("{}: {w}", s.id);
                        }
                        row.ams_choana_mm = Some(pr.ams_choana_mm);
                        prepared.push((key, pr));
                    }
                    Err(why) => row.failure = Some(format!("prepare: {why}")),
                }
            }
            PrepareResult::Error(why) => {
                computed += 1;
                row.failure = Some(format!("prepare: {why}"));
            }
        }
        rows.push(row);
    }
    let failed_prepare = rows.iter().filter(|r| r.failure.is_some()).count();
    rec.timings.push(crate::runlog::StageTiming {
        stage: "prepare".into(),
        seconds: t.elapsed().as_secs_f64(),
    });
    say(
        &mut rec,
        StageRecord {
            stage: "prepare".into(),
            cached,
            computed,
            failed: failed_prepare,
            corrupt,
            summary: format!(
                "prepare: {} subjects: {cached} cached, {computed} computed, {failed_prepare} failed{}{} ({:.1} s)",
                study.subjects.len(),
                if duplicates > 0 {
                    format!(" ({duplicates} of them duplicates)")
                } else {
                    String::new()
                },
                if corrupt > 0 {
                    format!(", {corrupt} corrupt cache entries recomputed")
                } else {
                    String::new()
                },
                t.elapsed().as_secs_f64()
            ),
        },
    );
    for r in &rows {
        if let Some(f) = &r.failure {
            tracing::warn!("{}: {f}", r.id);
        }
    }
    if prepared.len() < 2 {
        let list: Vec<String> = rows
            .iter()
            .filter_map(|r| r.failure.as_ref().map(|f| format!("  {}: {f}", r.id)))
            .collect();
        bail!(
            "study `{}`: the average needs at least two subjects that complete the per-subject stages; \
             {} of {} did not:\n{}",
            study.name,
            list.len(),
            rows.len(),
            list.join("\n")
        );
    }
    // The subjects' stacks in the output layout (stacks/subjects/<id>.nrrd).
    for (_, pr) in &prepared {
        let bytes = std::fs::read(&pr.stack_path)
            .with_context(|| format!("reading {}", pr.stack_path.display()))?;
        crate::io::atomic::write_bytes(
            &out.join("stacks")
                .join("subjects")
                .join(format!("{}.nrrd", pr.id)),
            &bytes,
        )?;
    }

    // 2. average.
    let avg_key = prepared
        .iter()
        .fold(KeyBuilder::new("average"), |k, (key, pr)| {
            k.text("subject", &pr.id).text("prepare", key)
        })
        .json("slice", &p.slice)
        .json("skeleton", &p.skeleton)
        .json("template", &p.template)
        .json("register", &p.register)
        .json("average", &p.average)
        .text(
            "failed",
            &rows
                .iter()
                .filter(|r| r.failure.is_some())
                .map(|r| r.id.as_str())
                .collect::<Vec<_>>()
                .join(","),
        )
        .finish();
    let used: Vec<Prepared> = prepared.iter().map(|(_, p)| p.clone()).collect();
    let failed: Vec<super::average::Failed> = rows
        .iter()
        .filter_map(|r| {
            r.failure.as_ref().map(|f| super::average::Failed {
                id: r.id.clone(),
                reason: f.clone(),
            })
        })
        .collect();
    let (entry, s, secs) = population_stage(&cache, "average", &avg_key, |tmp| {
        let st = super::average::AverageStudy {
            subjects: Vec::new(),
            input,
            slice: p.slice.clone(),
            skeleton: p.skeleton,
            template: p.template.clone(),
            register: p.register.clone(),
            average: p.average.clone(),
            out: tmp.to_path_buf(),
            limits: opts.limits,
            truth_passages: Default::default(),
        };
        let o = super::average::run_prepared(&st, used.clone(), failed.clone())?;
        Ok(StageInfo {
            summary: crate::cli::average::summary(&o, p.register.lambda),
            warnings: o.warnings.clone(),
            failed: Vec::new(),
        })
    });
    let Some((entry, info)) = entry else {
        bail!("study `{}`: {}", study.name, s.summary);
    };
    for w in &info.warnings {
        tracing::warn!("{w}");
    }
    rec.timings.push(timing("average", secs));
    say(&mut rec, s);
    entry.copy_into(out, |_| false)?;
    let (average, mean_ams_choana) = read_stack_scaled(&entry.path("stacks/average.nrrd"))?;

    // 3. csa.
    let csa_key = KeyBuilder::new("csa")
        .text("average", &avg_key)
        .json("csa", &p.csa)
        .json("skeleton", &p.skeleton)
        .finish();
    let (csa_entry, s, secs) = population_stage(&cache, "csa", &csa_key, |tmp| {
        let c = super::csa::CsaStudy {
            subjects: used
                .iter()
                .map(|p| super::csa::CsaSubject {
                    id: p.id.clone(),
                    stack_path: p.stack_path.clone(),
                    truth_path: p.truth_path.clone(),
                })
                .collect(),
            average: Some((&average, mean_ams_choana)),
            skeleton: p.skeleton,
            csa: p.csa.clone(),
            out: tmp.to_path_buf(),
        };
        let o = super::csa::run(&c)?;
        Ok(StageInfo {
            summary: crate::cli::csa::summary(&o),
            warnings: Vec::new(),
            failed: o.failed.clone(),
        })
    });
    rec.timings.push(timing("csa", secs));
    say(&mut rec, s);
    if let Some((e, info)) = &csa_entry {
        e.copy_into(out, |_| false)?;
        for (id, why) in &info.failed {
            tracing::warn!("csa: subject {id} not measured: {why}");
            if let Some(r) = rows.iter_mut().find(|r| &r.id == id) {
                r.failure = Some(format!("csa: {why}"));
            }
        }
    }
    let subjects_csv = subjects_table(&rows).write(&out.join("tables"))?;

    // 4. export of the average.
    let exp_key = KeyBuilder::new("export")
        .text("average", &avg_key)
        .text("study", &study.name)
        .json("surface", &p.surface)
        .finish();
    let (exp_entry, s, secs) = population_stage(&cache, "export", &exp_key, |tmp| {
        let o = super::export::export(
            &average,
            mean_ams_choana,
            &p.surface,
            tmp,
            &super::export::ExportOptions {
                provenance: serde_json::json!({ "study": study.name, "stack": "stacks/average.nrrd" }),
                ..Default::default()
            },
        )?;
        Ok(StageInfo {
            summary: super::export::summary(&o),
            ..Default::default()
        })
    });
    rec.timings.push(timing("export", secs));
    say(&mut rec, s);
    if let Some((e, _)) = &exp_entry {
        e.copy_into(out, |_| false)?;
    }

    // 5. shape statistics (reads tables/ of the output folder).
    let shape_params = super::shape::ShapeStudyParams {
        formula: p.shape.formula.clone(),
        analysis: crate::shape::analysis::AnalysisParams {
            seed: study.seed,
            ..Default::default()
        },
        ..Default::default()
    };
    let subjects_bytes = std::fs::read(&subjects_csv[0])
        .with_context(|| format!("reading {}", subjects_csv[0].display()))?;
    let shape_key = KeyBuilder::new("shape")
        .text("average", &avg_key)
        .text("subjects.csv", &super::cache::sha256_hex(&subjects_bytes))
        .json("shape", &shape_params)
        .finish();
    let (shape_entry, s, secs) = population_stage(&cache, "shape", &shape_key, |tmp| {
        let o = super::shape::run_to(out, tmp, None, &shape_params)?;
        Ok(StageInfo {
            summary: super::shape::summary(&o)
                .lines()
                .collect::<Vec<_>>()
                .join(";"),
            ..Default::default()
        })
    });
    rec.timings.push(timing("shape", secs));
    say(&mut rec, s);
    if let Some((e, _)) = &shape_entry {
        e.copy_into(out, |_| false)?;
    }

    for r in &rows {
        rec.subjects.push(SubjectStatus {
            subject: r.id.clone(),
            status: r.status().into(),
            reason: r.failure.clone().unwrap_or_default(),
        });
    }
    rec.write(&out.join("run.json"))?;
    crate::report::index::write_index(out)?;
    Ok(RunOutcome {
        record: rec,
        summaries,
    })
}

fn timing(stage: &str, seconds: f64) -> crate::runlog::StageTiming {
    crate::runlog::StageTiming {
        stage: stage.into(),
        seconds,
    }
}

/// A population stage through the cache: the entry (hit or freshly
/// computed) and its info, or `None` when the stage failed (not cached);
/// the stage's record and its wall time, s.
fn population_stage(
    cache: &Cache,
    stage: &str,
    key: &str,
    compute: impl FnOnce(&Path) -> anyhow::Result<StageInfo>,
) -> (Option<(Entry, StageInfo)>, StageRecord, f64) {
    let t = Instant::now();
    let pb = crate::progress::bar(1, stage);
    let mut rec = StageRecord {
        stage: stage.into(),
        cached: 0,
        computed: 0,
        failed: 0,
        corrupt: 0,
        summary: String::new(),
    };
    let read_info = |e: &Entry| -> anyhow::Result<StageInfo> {
        let p = e.path(STAGE_INFO);
        Ok(serde_json::from_slice(
            &std::fs::read(&p).with_context(|| format!("reading {}", p.display()))?,
        )?)
    };
    let hit = match cache.lookup(stage, key) {
        Lookup::Hit(e) => match read_info(&e) {
            Ok(i) => Some((e, i)),
            Err(_) => None,
        },
        Lookup::Corrupt(_) => {
            rec.corrupt = 1;
            None
        }
        Lookup::Miss => None,
    };
    let result = match hit {
        Some(h) => {
            rec.cached = 1;
            Ok(h)
        }
        None => {
            rec.computed = 1;
            cache
                .store(stage, key, |tmp| {
                    let info = compute(tmp)?;
                    crate::io::atomic::write_bytes(
                        &tmp.join(STAGE_INFO),
                        serde_json::to_string_pretty(&info)?.as_bytes(),
                    )?;
                    Ok(info)
                })
                .map(|(i, e)| (e, i))
        }
    };
    pb.finish_and_clear();
    let secs = t.elapsed().as_secs_f64();
    let how = if rec.cached == 1 {
        "cached"
    } else {
        "computed"
    };
    let corrupt = if rec.corrupt == 1 {
        " (its cache entry was corrupt)"
    } else {
        ""
    };
    match result {
        Ok((e, info)) => {
            let body = info
                .summary
                .strip_prefix(&format!("{stage}: "))
                .unwrap_or(&info.summary);
            rec.summary = format!("{stage}: {how}{corrupt}; {body} ({secs:.1} s)");
            (Some((e, info)), rec, secs)
        }
        Err(e) => {
            rec.failed = 1;
            rec.summary = format!("{stage}: FAILED{corrupt}: {e:#} ({secs:.1} s)");
            tracing::error!("{}", rec.summary);
            (None, rec, secs)
        }
    }
}

/// The outcome of one subject's prepare stage.
enum PrepareResult {
    /// The stage ran or came from the cache: the subject, or its failure.
    Done {
        value: Result<Prepared, String>,
        hit: bool,
        was_corrupt: bool,
    },
    /// The cache itself failed (not a property of the subject's data).
    Error(String),
}

fn prepare_cached(
    cache: &Cache,
    key: &str,
    id: &str,
    file: &Path,
    input: Input,
    study: &Study,
    opts: &RunOptions,
) -> PrepareResult {
    let mut was_corrupt = false;
    match cache.lookup("prepare", key) {
        Lookup::Hit(e) => match load_prepared(&e) {
            Ok(value) => {
                return PrepareResult::Done {
                    value,
                    hit: true,
                    was_corrupt,
                };
            }
            Err(why) => {
                tracing::warn!(
                    "cache entry {} unreadable ({why:#}); recomputing",
                    e.dir.display()
                );
                was_corrupt = true;
            }
        },
        Lookup::Corrupt(_) => was_corrupt = true,
        Lookup::Miss => {}
    }
    let stored = cache.store("prepare", key, |tmp| {
        match prepare_with(
            id,
            file,
            input,
            &study.params.slice,
            &study.params.skeleton,
            tmp,
            &opts.limits,
            opts.truth_passages.get(id).map(PathBuf::as_path),
            opts.fix_sides,
        ) {
            Ok(p) => {
                std::fs::rename(&p.stack_path, tmp.join("stack.nrrd"))?;
                if let Some(t) = &p.truth_path {
                    std::fs::rename(t, tmp.join("truth.nrrd"))?;
                    let _ = std::fs::remove_dir(tmp.join("truth"));
                }
                let meta = PreparedMeta {
                    id: p.id.clone(),
                    ams_choana_mm: p.ams_choana_mm,
                    scale_factor: p.scale_factor,
                    ams: p.ams,
                    choana: p.choana,
                    warnings: p.warnings.clone(),
                };
                crate::io::atomic::write_bytes(
                    &tmp.join("meta.json"),
                    serde_json::to_string_pretty(&meta)?.as_bytes(),
                )?;
                crate::io::atomic::write_bytes(
                    &tmp.join("skeleton.json"),
                    serde_json::to_string(&p.skeleton)?.as_bytes(),
                )?;
            }
            Err(e) => {
                // A failure of the subject's data: cached with its reason
                // (the same bytes and parameters fail the same way).
                for f in std::fs::read_dir(tmp)?.flatten() {
                    let _ = std::fs::remove_dir_all(f.path())
                        .or_else(|_| std::fs::remove_file(f.path()));
                }
                crate::io::atomic::write_bytes(
                    &tmp.join("failure.txt"),
                    format!("{e:#}").as_bytes(),
                )?;
            }
        }
        Ok(())
    });
    match stored.and_then(|(_, e)| load_prepared(&e)) {
        Ok(value) => PrepareResult::Done {
            value,
            hit: false,
            was_corrupt,
        },
        Err(e) => PrepareResult::Error(format!("{e:#}")),
    }
}

/// A prepare entry: the subject (every value read back from the entry, so
/// a cold and a warm run continue from the same numbers) or its failure.
fn load_prepared(e: &Entry) -> anyhow::Result<Result<Prepared, String>> {
    if e.files.iter().any(|f| f.path == "failure.txt") {
        return Ok(Err(std::fs::read_to_string(e.path("failure.txt"))?));
    }
    let meta: PreparedMeta =
        serde_json::from_slice(&std::fs::read(e.path("meta.json"))?).context("meta.json")?;
    let skeleton = serde_json::from_slice(&std::fs::read(e.path("skeleton.json"))?)
        .context("skeleton.json")?;
    let truth = e.path("truth.nrrd");
    Ok(Ok(Prepared {
        id: meta.id,
        ams_choana_mm: meta.ams_choana_mm,
        scale_factor: meta.scale_factor,
        ams: meta.ams,
        choana: meta.choana,
        skeleton,
        stack_path: e.path("stack.nrrd"),
        truth_path: truth.is_file().then_some(truth),
        warnings: meta.warnings,
    }))
}

/// `subjects.csv` of the output contract: subject, status, reason,
/// ams_choana_mm, scale_factor, then one column per covariate (numbers
/// when every given value is a number, else text).
fn subjects_table(rows: &[SubjectRow]) -> Table {
    let mut t = Table::new("subjects")
        .with(
            "subject",
            rows.iter().map(|r| r.id.clone()).collect::<Vec<_>>(),
        )
        .with(
            "status",
            rows.iter().map(SubjectRow::status).collect::<Vec<_>>(),
        )
        .with(
            "reason",
            rows.iter().map(|r| r.failure.clone()).collect::<Vec<_>>(),
        )
        .with(
            "ams_choana_mm",
            rows.iter().map(|r| r.ams_choana_mm).collect::<Vec<_>>(),
        )
        .with(
            "scale_factor",
            rows.iter()
                .map(|r| r.ams_choana_mm.map(|d| 60.0 / d))
                .collect::<Vec<_>>(),
        );
    let names: std::collections::BTreeSet<&String> =
        rows.iter().flat_map(|r| r.covariates.keys()).collect();
    for name in names {
        let cells: Vec<Option<&Covariate>> = rows.iter().map(|r| r.covariates.get(name)).collect();
        let numeric = cells
            .iter()
            .all(|c| matches!(c, None | Some(Covariate::Number(_))));
        let values = if numeric {
            Values::Float(
                cells
                    .iter()
                    .map(|c| match c {
                        Some(Covariate::Number(v)) => Some(*v),
                        _ => None,
                    })
                    .collect(),
            )
        } else {
            Values::Text(
                cells
                    .iter()
                    .map(|c| {
                        c.map(|c| match c {
                            Covariate::Number(v) => format!("{v}"),
                            Covariate::Text(s) => s.clone(),
                        })
                    })
                    .collect(),
            )
        };
        t = t.with(name.clone(), values);
    }
    t
}
