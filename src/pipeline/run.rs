//! `rhinomorph run`: every stage of a study, in order, with a cache.
//!
//! 1. **prepare** (per subject, in parallel): mask → landmarks → alignment →
//!    slice stack → labelled skeletons ([`super::prepare`]); a subject's
//!    `landmarks = FILE` (e.g. corrected in 3D Slicer) replaces the automatic
//!    landmarks. Cached per subject, keyed by the input file's bytes (and the
//!    ground-truth file's, for the synthetic cohort; the landmark file's when
//!    given) + the input kind + `[prep]`, `[slice]`, `[skeleton]`. A subject
//!    that fails is cached as a failure too (its
//!    reason), marked `failed` in `tables/subjects.csv` and left out of
//!    everything after.
//! 2. **average** ([`super::average::run_staged`]), keyed by the prepare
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
//! `run.json`) and the run goes on (the `run` and `demo` commands then
//! exit with an error naming it, [`crate::cli::run::no_failed_stage`]),
//! except that shape statistics on fewer than 3 subjects are skipped (a
//! warning, not a failure: the study is too small, not broken);
//! without an average there is nothing to go on with, so fewer than two
//! prepared subjects, or a failed average, is an error (listing every
//! subject's reason).
//!
//! **Map and reduce** (`rhinomorph map`, `rhinomorph reduce`; issue 13):
//! the same stage functions one at a time, for a workflow engine that
//! spreads a study over processes or machines. [`map`] runs prepare for one
//! subject; [`reduce`] one population stage, taking every stage it reads
//! from the cache (`average` reads every subject's prepare; `csa` and
//! `export` the average; `shape` csa's `subjects.csv`) and failing with
//! [`MapReduceError::NotCached`], which names what is missing and the
//! command that makes it, instead of computing it; [`Stage::Report`]
//! computes nothing and writes the output folder, `run.json` and the
//! report page as `run` does. A map or reduce copies into the output
//! folder only what it computes (`reduce shape`, which reads the average's
//! tables there, and `reduce report` copy all they read), so the folder is
//! whole after `reduce report`. The keys are `run`'s, so after every map and
//! reduce `run` finds everything cached. Each map or reduce writes a
//! marker ([`marker_path`]) for the engine's dependency graph. A reduce's
//! own stage that fails is an error (`run` reports it and goes on); a
//! failed population stage is not cached, so the reduces after it fail
//! too. Maps and reduces may run at the same time in one output folder:
//! they do not clean up temporary files ([`Cache::open_shared`]); the next
//! `run` does.

use super::average::{StagedSubject, stage};
use super::cache::{Cache, Entry, KeyBuilder, Lookup};
use super::prepare::{AtlasUse, Input, Prepared, prepare_with, read_stack_scaled};
use super::skeleton_spill::SkeletonSpill;
use crate::io::ReadLimits;
use crate::prep::mask::LabelSpec;
use crate::report::table::{Table, Values};
use crate::runlog::{InputHash, RunRecord, StageRecord, SubjectStatus, hash_file};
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

/// A stage of a study, in the order `run` runs them; [`Stage::Report`] is
/// the end of `run` (the output folder, `run.json`, `index.html`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Per subject: mask → landmarks → alignment → stack → skeletons.
    Prepare,
    /// The template, registrations, median mask and overlap.
    Average,
    /// Cross-sectional areas of the subjects and the average.
    Csa,
    /// The CFD surface of the average.
    Export,
    /// Shape statistics.
    Shape,
    /// The output folder of `run` from the cached stages.
    Report,
}

impl Stage {
    /// The stages `rhinomorph reduce` runs, in order.
    pub const REDUCE: [Stage; 5] = [
        Stage::Average,
        Stage::Csa,
        Stage::Export,
        Stage::Shape,
        Stage::Report,
    ];

    /// Its name on the command line and in the cache (`cache/<name>/`).
    pub fn name(self) -> &'static str {
        match self {
            Stage::Prepare => "prepare",
            Stage::Average => "average",
            Stage::Csa => "csa",
            Stage::Export => "export",
            Stage::Shape => "shape",
            Stage::Report => "report",
        }
    }

    /// The stages whose cache entries it reads.
    pub fn needs(self) -> &'static [Stage] {
        use Stage::*;
        match self {
            Prepare => &[],
            Average => &[Prepare],
            Csa | Export => &[Prepare, Average],
            Shape => &[Prepare, Average, Csa],
            Report => &[Prepare, Average, Csa, Export, Shape],
        }
    }
}

/// A map or reduce that cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum MapReduceError {
    /// `map --subject ID` with an id the study does not have.
    #[error(
        "study `{study}` has no subject `{id}`; its {} subject ids are: {}",
        valid.len(),
        valid.join(", ")
    )]
    UnknownSubject {
        /// Study name.
        study: String,
        /// The id asked for.
        id: String,
        /// The study's ids, in order.
        valid: Vec<String>,
    },
    /// A reduce whose inputs are not in the cache (nothing was computed).
    #[error("{message}")]
    NotCached {
        /// What is missing: `prepare ID` per subject, or a stage's name.
        missing: Vec<String>,
        /// The message, with the commands that make what is missing.
        message: String,
    },
}

/// What one invocation does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target<'a> {
    /// `run`: every stage, computing what is not cached.
    Run,
    /// `map prepare --subject ID`.
    Map { subject: &'a str },
    /// `reduce STAGE`.
    Reduce(Stage),
}

/// How an invocation treats a stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// From the cache, computed on a miss.
    Compute,
    /// From the cache; a miss is an error.
    Require,
    /// Not run.
    Skip,
}

impl Target<'_> {
    fn mode(self, s: Stage) -> Mode {
        match self {
            Target::Run => Mode::Compute,
            Target::Map { .. } if s == Stage::Prepare => Mode::Compute,
            Target::Map { .. } => Mode::Skip,
            Target::Reduce(t) if t == s && t != Stage::Report => Mode::Compute,
            Target::Reduce(t) if t.needs().contains(&s) => Mode::Require,
            Target::Reduce(_) => Mode::Skip,
        }
    }
}

impl std::fmt::Display for Target<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Target::Run => write!(f, "run"),
            Target::Map { subject } => write!(f, "map prepare --subject {subject}"),
            Target::Reduce(s) => write!(f, "reduce {}", s.name()),
        }
    }
}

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
            ..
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
    execute(study, opts, Target::Run, report)
}

/// `rhinomorph map prepare --subject ID`: the per-subject stage of one
/// subject into the cache of `opts.out` (and its stack into
/// `stacks/subjects/`), then the marker `cache/done/prepare/ID.json`. A
/// subject whose data fails is cached as a failure, as `run` does, and is
/// not an error here (the marker says `failed`); an unknown id is
/// ([`MapReduceError::UnknownSubject`]).
pub fn map(
    study: &Study,
    opts: &RunOptions,
    subject: &str,
    report: &dyn Fn(&str),
) -> anyhow::Result<RunOutcome> {
    execute(study, opts, Target::Map { subject }, report)
}

/// `rhinomorph reduce STAGE`: one population stage (or, for
/// [`Stage::Report`], the output folder of `run`) from the cache of
/// `opts.out`. Every entry the stage reads must be in the cache already;
/// if not, the error ([`MapReduceError::NotCached`]) names what is missing
/// and the command that makes it. Nothing upstream is computed.
pub fn reduce(
    study: &Study,
    opts: &RunOptions,
    stage: Stage,
    report: &dyn Fn(&str),
) -> anyhow::Result<RunOutcome> {
    anyhow::ensure!(
        stage != Stage::Prepare,
        "prepare is a per-subject stage: `rhinomorph map prepare --subject ID`"
    );
    execute(study, opts, Target::Reduce(stage), report)
}

/// The subject ids of a study, in study order (`map --list-subjects`).
pub fn subject_ids(study: &Study) -> Vec<String> {
    study.subjects.iter().map(|s| s.id.clone()).collect()
}

/// The marker a map or reduce writes when it is done (relative to the
/// output folder): `cache/done/prepare/ID.json`, `cache/done/STAGE.json`.
/// A workflow engine uses them as the rules' outputs; they hold the cache
/// entries made or used, without timings, so the same study writes the
/// same bytes.
pub fn marker_path(stage: Stage, subject: Option<&str>) -> PathBuf {
    let done = PathBuf::from("cache").join("done");
    match subject {
        Some(id) => done.join(stage.name()).join(format!("{id}.json")),
        None => done.join(format!("{}.json", stage.name())),
    }
}

/// `marker_path`'s content.
#[derive(Debug, Serialize)]
struct Marker<'a> {
    command: String,
    study: &'a str,
    /// The subjects and their status (a map: its subject).
    subjects: Vec<SubjectStatus>,
    /// The cache entries made or read, `STAGE/KEY`.
    entries: Vec<String>,
}

/// One invocation: its study, options, cache and record.
struct Runner<'a> {
    study: &'a Study,
    opts: &'a RunOptions,
    target: Target<'a>,
    cache: Cache,
    input: Input,
    rec: RunRecord,
    summaries: Vec<String>,
    /// Cache entries made or read (for the marker), `STAGE/KEY`.
    entries: Vec<String>,
    report: &'a dyn Fn(&str),
}

/// The prepare stage's inputs: per subject (study order) its input hash
/// and ground-truth hash (`None` where not needed), and the duplicate
/// reason of a subject whose input bytes an earlier subject has.
struct Inputs {
    hashes: Vec<Option<(InputHash, Option<String>)>>,
    duplicate_of: Vec<Option<String>>,
}

/// The prepare stage's outcome.
struct PrepareOut {
    rows: Vec<SubjectRow>,
    /// (prepare key, subject) of the prepared subjects, staged for the
    /// average as each was prepared (skeleton points in `spill`).
    prepared: Vec<(String, StagedSubject)>,
    /// Where their skeleton points are.
    spill: SkeletonSpill,
}

/// The average's cache entry and key, and its stack when a later stage
/// computes from it.
struct AverageOut {
    key: String,
    stack: Option<(crate::slice::SliceStack, f64)>,
}

fn execute(
    study: &Study,
    opts: &RunOptions,
    target: Target<'_>,
    report: &dyn Fn(&str),
) -> anyhow::Result<RunOutcome> {
    study.params.validate()?;
    let input = input_of(study)?;
    let only = match target {
        Target::Map { subject } => Some(
            study
                .subjects
                .iter()
                .position(|s| s.id == subject)
                .ok_or_else(|| MapReduceError::UnknownSubject {
                    study: study.name.clone(),
                    id: subject.to_string(),
                    valid: subject_ids(study),
                })?,
        ),
        _ => None,
    };
    let out = &opts.out;
    let cache = if target == Target::Run {
        let cache = Cache::open(out.join("cache"))?;
        // Half-written files of a killed run (never read, never renamed
        // into place). Not for map/reduce: several may share the folder.
        let stale = crate::io::atomic::remove_stale(out);
        if stale > 0 {
            tracing::info!(
                "removed {stale} temporary file(s) a killed run left in {}",
                out.display()
            );
        }
        cache
    } else {
        Cache::open_shared(out.join("cache"))?
    };
    let mut rec = RunRecord::new(opts.command.clone());
    rec.seed = Some(study.seed);
    rec.params = serde_json::json!({
        "study": study.name,
        "input": study.input,
        "stages": study.params,
        "extra": opts.extra_params,
    });
    let mut r = Runner {
        study,
        opts,
        target,
        cache,
        input,
        rec,
        summaries: Vec::new(),
        entries: Vec::new(),
        report,
    };
    let inputs = r.hash_inputs(only)?;
    let mut prep = r.prepare(&inputs, only)?;
    if target.mode(Stage::Average) == Mode::Skip {
        return r.finish(&prep.rows);
    }
    let avg = r.average(&mut prep)?;
    let subjects_csv = match target.mode(Stage::Csa) {
        Mode::Skip => None,
        _ => {
            // A subject csa could not measure is failed from here on.
            for (id, why) in r.csa(&prep, &avg)? {
                tracing::warn!("csa: subject {id} not measured: {why}");
                if let Some(row) = prep.rows.iter_mut().find(|row| row.id == id) {
                    row.failure = Some(format!("csa: {why}"));
                }
            }
            Some(subjects_table(&prep.rows).write(&out.join("tables"))?)
        }
    };
    if target.mode(Stage::Export) != Mode::Skip {
        r.export(&avg)?;
    }
    if target.mode(Stage::Shape) != Mode::Skip {
        let csv = subjects_csv.context("the shape stage reads subjects.csv of the csa stage")?;
        r.shape(&avg, &csv[0])?;
    }
    r.finish(&prep.rows)
}

impl Runner<'_> {
    fn say(&mut self, s: StageRecord) {
        (self.report)(&s.summary);
        self.summaries.push(s.summary.clone());
        self.rec.stages.push(s);
    }

    /// `rhinomorph ARGS STUDY --out OUT` for the hints of the errors.
    fn command(&self, args: &str) -> String {
        let study = self
            .study
            .source
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "STUDY.toml".into());
        format!(
            "rhinomorph {args} {study} --out {}{}",
            self.opts.out.display(),
            if self.opts.fix_sides {
                " --fix-sides"
            } else {
                ""
            }
        )
    }

    /// The input hashes (all; for a map, its subject's and those of the
    /// earlier subjects whose input has the same size, the only ones that
    /// can be its duplicates) and the duplicates: the same input bytes
    /// under two ids (NasalSeg has such pairs). The first keeps its place;
    /// a later one is excluded with the reason, and not computed.
    fn hash_inputs(&mut self, only: Option<usize>) -> anyhow::Result<Inputs> {
        let t = Instant::now();
        let subjects = &self.study.subjects;
        let size = |j: usize| {
            subjects[j]
                .files
                .first()
                .and_then(|f| std::fs::metadata(f).ok())
                .map(|m| m.len())
        };
        let need: Vec<bool> = match only {
            None => vec![true; subjects.len()],
            Some(i) => (0..subjects.len())
                .map(|j| j == i || (j < i && size(i).is_some() && size(j) == size(i)))
                .collect(),
        };
        let truth_passages = &self.opts.truth_passages;
        let hashes: Vec<Option<(InputHash, Option<String>)>> = subjects
            .par_iter()
            .zip(&need)
            .map(|(s, &need)| -> anyhow::Result<_> {
                if !need {
                    return Ok(None);
                }
                let f = s
                    .files
                    .first()
                    .with_context(|| format!("subject {} has no file", s.id))?;
                let h = hash_file(f)?;
                let truth = match truth_passages.get(&s.id) {
                    Some(p) => Some(hash_file(p)?.sha256),
                    None => None,
                };
                Ok(Some((h, truth)))
            })
            .collect::<anyhow::Result<_>>()?;
        self.rec
            .inputs
            .extend(hashes.iter().flatten().map(|(h, _)| h.clone()));
        let mut first: BTreeMap<&str, &str> = BTreeMap::new();
        let duplicate_of = subjects
            .iter()
            .zip(&hashes)
            .map(|(s, h)| {
                let h = &h.as_ref()?.0.sha256;
                match first.get(h.as_str()) {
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
                }
            })
            .collect();
        self.rec
            .timings
            .push(timing("hash inputs", t.elapsed().as_secs_f64()));
        Ok(Inputs {
            hashes,
            duplicate_of,
        })
    }

    /// Stage 1, prepare: every subject (a map: one) through the cache.
    fn prepare(&mut self, inputs: &Inputs, only: Option<usize>) -> anyhow::Result<PrepareOut> {
        let mode = self.target.mode(Stage::Prepare);
        let (study, opts, cache, input) = (self.study, self.opts, &self.cache, self.input);
        let t = Instant::now();
        let idx: Vec<usize> = match only {
            Some(i) => vec![i],
            None => (0..study.subjects.len()).collect(),
        };
        let pb = crate::progress::bar(idx.len() as u64, "prepare");
        let p = &study.params;
        let spill = SkeletonSpill::new()?;
        let (spacing, cell) = (p.slice.spacing_mm, p.register.point_spacing_mm);
        let atlas_spec = match &study.input {
            InputKind::Ct { atlas: Some(a), .. } => Some(a),
            _ => None,
        };
        // The references' bytes are part of every key (their paths are in `kind`).
        let atlas_hash = match atlas_spec {
            Some(a) => {
                let mut k = KeyBuilder::new("atlas");
                for f in &a.files {
                    k = k.text("reference", &hash_file(f)?.sha256);
                }
                k.finish()
            }
            None => String::new(),
        };
        let key_of = |i: usize| -> Result<String, String> {
            let s = &study.subjects[i];
            let (h, truth) = inputs.hashes[i].as_ref().expect("hashed");
            let landmarks = match &s.landmarks {
                Some(f) => hash_file(f).map_err(|e| format!("{e:#}"))?.sha256,
                None => String::new(),
            };
            let mut key = KeyBuilder::new("prepare")
                .text("id", &s.id)
                .text("input", &h.sha256)
                .text("truth", truth.as_deref().unwrap_or(""))
                .json("kind", &study.input)
                .json("prep", &p.prep)
                .json("slice", &p.slice)
                .json("skeleton", &p.skeleton)
                .text("fix_sides", if opts.fix_sides { "yes" } else { "" });
            // Only when given, so that keys without a file are unchanged.
            if !landmarks.is_empty() {
                key = key.text("landmarks", &landmarks);
            }
            if !atlas_hash.is_empty() {
                key = key.text("atlas", &atlas_hash);
            }
            Ok(key.finish())
        };
        // The atlas is built once, before the subjects, when one of them is
        // to be computed (built inside the parallel loop, its own parallel
        // work could pick up another subject that waits for it).
        let atlas = match atlas_spec {
            Some(a)
                if mode == Mode::Compute
                    && idx.iter().any(|&i| {
                        inputs.duplicate_of[i].is_none()
                            && key_of(i).is_ok_and(|k| !cache.dir("prepare", &k).is_dir())
                    }) =>
            {
                let t = Instant::now();
                let built = build_atlas(a, &opts.limits)?;
                tracing::info!(
                    "atlas of {} references built in {:.1} s",
                    built.subjects,
                    t.elapsed().as_secs_f64()
                );
                Some(built)
            }
            _ => None,
        };
        let atlas_use = atlas_spec.zip(atlas.as_ref()).map(|(s, a)| AtlasUse {
            atlas: a,
            min_subjects: s.min_subjects,
        });
        let results: Vec<(String, PrepareResult<StagedSubject>)> = idx
            .par_iter()
            .map(|&i| {
                let s = &study.subjects[i];
                if let Some(why) = &inputs.duplicate_of[i] {
                    return (String::new(), PrepareResult::Error(why.clone()));
                }
                let key = match key_of(i) {
                    Ok(k) => k,
                    Err(e) => return (String::new(), PrepareResult::Error(e)),
                };
                let r = prepare_cached(
                    cache,
                    &key,
                    &s.id,
                    &s.files[0],
                    s.landmarks.as_deref(),
                    input,
                    (atlas_spec, atlas_use),
                    study,
                    opts,
                    mode == Mode::Compute,
                )
                .and_then(|pr| stage(&spill, i, pr, spacing, cell).map_err(|e| format!("{e:#}")));
                pb.inc(1);
                (key, r)
            })
            .collect();
        pb.finish_and_clear();
        let mut rows: Vec<SubjectRow> = Vec::new();
        let mut prepared: Vec<(String, StagedSubject)> = Vec::new();
        let mut missing: Vec<&str> = Vec::new();
        let (mut cached, mut computed, mut corrupt) = (0, 0, 0);
        let mut duplicates = 0;
        for (&i, (key, r)) in idx.iter().zip(results) {
            let s = &study.subjects[i];
            let mut row = SubjectRow {
                id: s.id.clone(),
                failure: None,
                ams_choana_mm: None,
                covariates: s.covariates.clone(),
            };
            if let Some(why) = &inputs.duplicate_of[i] {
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
                    self.entries.push(format!("prepare/{key}"));
                    corrupt += usize::from(was_corrupt);
                    match value {
                        Ok(st) => {
                            for w in &st.prepared.warnings {
                                tracing::warn!("{}: {w}", s.id);
                                self.rec.warnings.push(format!("{}: {w}", s.id));
                            }
                            row.ams_choana_mm = Some(st.prepared.ams_choana_mm);
                            prepared.push((key, st));
                        }
                        Err(why) => row.failure = Some(format!("prepare: {why}")),
                    }
                }
                PrepareResult::Error(why) => {
                    computed += 1;
                    row.failure = Some(format!("prepare: {why}"));
                }
                PrepareResult::Missing => missing.push(&s.id),
            }
            rows.push(row);
        }
        if !missing.is_empty() {
            let shown = 20;
            let mut commands: Vec<String> = missing
                .iter()
                .take(shown)
                .map(|id| format!("  {}", self.command(&format!("map prepare --subject {id}"))))
                .collect();
            if missing.len() > shown {
                commands.push(format!(
                    "  … and the same for the other {}",
                    missing.len() - shown
                ));
            }
            return Err(MapReduceError::NotCached {
                missing: missing.iter().map(|id| format!("prepare {id}")).collect(),
                message: format!(
                    "`{}` needs the prepare stage of every subject, but {} of {} subjects have no \
                     prepare entry (for this study file and its parameters) in the cache {}: {}; \
                     nothing was computed. Run first:\n{}",
                    self.target,
                    missing.len(),
                    idx.len(),
                    cache.root().display(),
                    missing.join(", "),
                    commands.join("\n")
                ),
            }
            .into());
        }
        let failed_prepare = rows.iter().filter(|r| r.failure.is_some()).count();
        self.rec
            .timings
            .push(timing("prepare", t.elapsed().as_secs_f64()));
        self.say(StageRecord {
            stage: "prepare".into(),
            cached,
            computed,
            failed: failed_prepare,
            corrupt,
            summary: format!(
                "prepare: {} subjects: {cached} cached, {computed} computed, {failed_prepare} failed{}{} ({:.1} s)",
                idx.len(),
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
        });
        for r in &rows {
            if let Some(f) = &r.failure {
                tracing::warn!("{}: {f}", r.id);
            }
        }
        if prepared.len() < 2 && self.target.mode(Stage::Average) != Mode::Skip {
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
        for (_, st) in prepared.iter().filter(|_| self.copies(Stage::Prepare)) {
            let pr = &st.prepared;
            let bytes = std::fs::read(&pr.stack_path)
                .with_context(|| format!("reading {}", pr.stack_path.display()))?;
            crate::io::atomic::write_bytes(
                &opts
                    .out
                    .join("stacks")
                    .join("subjects")
                    .join(format!("{}.nrrd", pr.id)),
                &bytes,
            )?;
        }
        Ok(PrepareOut {
            rows,
            prepared,
            spill,
        })
    }

    /// A population stage through the cache ([`population_stage`]): its
    /// timing and summary recorded, its entry copied into the output
    /// folder. A reduce's upstream stage that is not cached is an error
    /// naming the reduce that makes it; a failed stage is an error for a
    /// reduce and for the average, else `None` (`run` goes on without it).
    fn population(
        &mut self,
        stage: Stage,
        key: &str,
        compute: impl FnOnce(&Path) -> anyhow::Result<StageInfo>,
    ) -> anyhow::Result<Option<(Entry, StageInfo)>> {
        let mode = self.target.mode(stage);
        let Some((entry, s, secs)) =
            population_stage(&self.cache, stage.name(), key, mode, compute)
        else {
            return Err(MapReduceError::NotCached {
                missing: vec![stage.name().into()],
                message: format!(
                    "`{}` needs the {} stage, which is not in the cache {} (no entry {}/{}…, for \
                     this study file and its parameters); nothing was computed. Run first:\n  {}",
                    self.target,
                    stage.name(),
                    self.cache.root().display(),
                    stage.name(),
                    &key[..12],
                    self.command(&format!("reduce {}", stage.name()))
                ),
            }
            .into());
        };
        if mode == Mode::Compute && entry.is_some() {
            self.entries.push(format!("{}/{key}", stage.name()));
        }
        if entry.is_none() && (self.target != Target::Run || stage == Stage::Average) {
            bail!("study `{}`: {}", self.study.name, s.summary);
        }
        if entry.is_none() && s.failed == 0 {
            self.rec.warnings.push(s.summary.clone()); // skipped
        }
        self.rec.timings.push(timing(stage.name(), secs));
        self.say(s);
        if let Some((e, _)) = entry.as_ref().filter(|_| self.copies(stage)) {
            e.copy_into(&self.opts.out, |_| false)?;
        }
        Ok(entry)
    }

    /// Whether `stage`'s outputs are copied into the output folder: by the
    /// stage that computes them, and by `run`, `reduce shape` (which reads
    /// the average's tables there) and `reduce report` for every stage.
    fn copies(&self, stage: Stage) -> bool {
        self.target.mode(stage) == Mode::Compute
            || matches!(
                self.target,
                Target::Run | Target::Reduce(Stage::Shape | Stage::Report)
            )
    }

    /// Stage 2, average: the template, registrations and median mask. The
    /// subjects' registration targets are moved into it (no later stage
    /// reads them), so they are held once and dropped with the average.
    fn average(&mut self, prep: &mut PrepareOut) -> anyhow::Result<AverageOut> {
        let (study, opts, input) = (self.study, self.opts, self.input);
        let p = &study.params;
        let rows = &prep.rows;
        let key = prep
            .prepared
            .iter()
            .fold(KeyBuilder::new("average"), |k, (key, st)| {
                k.text("subject", &st.prepared.id).text("prepare", key)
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
        let used: Vec<StagedSubject> = prep
            .prepared
            .iter_mut()
            .map(|(_, st)| StagedSubject {
                prepared: st.prepared.clone(),
                targets: std::mem::take(&mut st.targets),
                spill_key: st.spill_key,
            })
            .collect();
        let spill = &prep.spill;
        let failed: Vec<super::average::Failed> = rows
            .iter()
            .filter_map(|r| {
                r.failure.as_ref().map(|f| super::average::Failed {
                    id: r.id.clone(),
                    reason: f.clone(),
                })
            })
            .collect();
        let entry = self.population(Stage::Average, &key, |tmp| {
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
            let o = super::average::run_staged(&st, spill, used, failed)?;
            Ok(StageInfo {
                summary: crate::cli::average::summary(&o, p.register.lambda),
                warnings: o.warnings.clone(),
                failed: Vec::new(),
            })
        })?;
        let (entry, info) = entry.expect("a failed average is an error");
        for w in &info.warnings {
            tracing::warn!("{w}");
        }
        self.rec.warnings.extend(info.warnings.iter().cloned());
        let needed = [Stage::Csa, Stage::Export]
            .iter()
            .any(|&s| self.target.mode(s) == Mode::Compute);
        let stack = if needed {
            Some(read_stack_scaled(&entry.path("stacks/average.nrrd"))?)
        } else {
            None
        };
        Ok(AverageOut { key, stack })
    }

    /// Stage 3, csa of the subjects and the average; the subjects it could
    /// not measure, with the reason.
    fn csa(
        &mut self,
        prep: &PrepareOut,
        avg: &AverageOut,
    ) -> anyhow::Result<Vec<(String, String)>> {
        let study = self.study;
        let p = &study.params;
        let key = KeyBuilder::new("csa")
            .text("average", &avg.key)
            .json("csa", &p.csa)
            .json("skeleton", &p.skeleton)
            .finish();
        let entry = self.population(Stage::Csa, &key, |tmp| {
            let (average, mean_ams_choana) = avg
                .stack
                .as_ref()
                .context("the average's stack was not read")?;
            let c = super::csa::CsaStudy {
                subjects: prep
                    .prepared
                    .iter()
                    .map(|(_, st)| super::csa::CsaSubject {
                        id: st.prepared.id.clone(),
                        stack_path: st.prepared.stack_path.clone(),
                        truth_path: st.prepared.truth_path.clone(),
                    })
                    .collect(),
                average: Some((average, *mean_ams_choana)),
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
        })?;
        Ok(entry.map(|(_, info)| info.failed).unwrap_or_default())
    }

    /// Stage 4, export of the average.
    fn export(&mut self, avg: &AverageOut) -> anyhow::Result<()> {
        let study = self.study;
        let p = &study.params;
        let key = KeyBuilder::new("export")
            .text("average", &avg.key)
            .text("study", &study.name)
            .json("surface", &p.surface)
            .finish();
        self.population(Stage::Export, &key, |tmp| {
            let (average, mean_ams_choana) =
                avg.stack.as_ref().context("the average's stack was not read")?;
            let o = super::export::export(
                average,
                *mean_ams_choana,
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
        })?;
        Ok(())
    }

    /// Stage 5, shape statistics (reads tables/ of the output folder).
    fn shape(&mut self, avg: &AverageOut, subjects_csv: &Path) -> anyhow::Result<()> {
        let study = self.study;
        let out = &self.opts.out;
        let shape_params = super::shape::ShapeStudyParams {
            formula: study.params.shape.formula.clone(),
            analysis: crate::shape::analysis::AnalysisParams {
                seed: study.seed,
                ..Default::default()
            },
            ..Default::default()
        };
        let subjects_bytes = std::fs::read(subjects_csv)
            .with_context(|| format!("reading {}", subjects_csv.display()))?;
        let key = KeyBuilder::new("shape")
            .text("average", &avg.key)
            .text("subjects.csv", &super::cache::sha256_hex(&subjects_bytes))
            .json("shape", &shape_params)
            .finish();
        self.population(Stage::Shape, &key, |tmp| {
            let o = super::shape::run_to(out, tmp, None, &shape_params)?;
            Ok(StageInfo {
                summary: super::shape::summary(&o)
                    .lines()
                    .collect::<Vec<_>>()
                    .join(";"),
                ..Default::default()
            })
        })?;
        Ok(())
    }

    /// The end: `run.json` and `index.html` (`run`, `reduce report`) and
    /// the marker (map, reduce).
    fn finish(mut self, rows: &[SubjectRow]) -> anyhow::Result<RunOutcome> {
        let out = &self.opts.out;
        for r in rows {
            self.rec.subjects.push(SubjectStatus {
                subject: r.id.clone(),
                status: r.status().into(),
                reason: r.failure.clone().unwrap_or_default(),
            });
        }
        if matches!(self.target, Target::Run | Target::Reduce(Stage::Report)) {
            self.rec.write(&out.join("run.json"))?;
            crate::report::index::write_index(out)?;
        }
        let marker = match self.target {
            Target::Run => None,
            Target::Map { subject } => Some(marker_path(Stage::Prepare, Some(subject))),
            Target::Reduce(s) => Some(marker_path(s, None)),
        };
        if let Some(m) = marker {
            let body = Marker {
                command: self.target.to_string(),
                study: &self.study.name,
                subjects: self.rec.subjects.clone(),
                entries: std::mem::take(&mut self.entries),
            };
            crate::io::atomic::write_bytes(
                &out.join(m),
                serde_json::to_string_pretty(&body)?.as_bytes(),
            )?;
        }
        Ok(RunOutcome {
            record: self.rec,
            summaries: self.summaries,
        })
    }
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
/// With [`Mode::Require`], a stage not in the cache is `None` (nothing
/// computed).
#[allow(clippy::type_complexity)]
fn population_stage(
    cache: &Cache,
    stage: &str,
    key: &str,
    mode: Mode,
    compute: impl FnOnce(&Path) -> anyhow::Result<StageInfo>,
) -> Option<(Option<(Entry, StageInfo)>, StageRecord, f64)> {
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
        None if mode != Mode::Compute => {
            pb.finish_and_clear();
            return None;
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
            Some((Some((e, info)), rec, secs))
        }
        Err(e) if too_few_specimens(&e) => {
            // Not a fault of the data: a study this small has no shape
            // statistics. Skipped, with the reason, and the run goes on.
            rec.summary = format!("{stage}: skipped{corrupt}: {e:#} ({secs:.1} s)");
            tracing::warn!("{}", rec.summary);
            Some((None, rec, secs))
        }
        Err(e) => {
            rec.failed = 1;
            rec.summary = format!("{stage}: FAILED{corrupt}: {e:#} ({secs:.1} s)");
            tracing::error!("{}", rec.summary);
            Some((None, rec, secs))
        }
    }
}

/// Whether `e` says the study has too few subjects for a statistic (the
/// shape stage on fewer than 3): that stage is skipped, not failed.
fn too_few_specimens(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        matches!(
            c.downcast_ref::<crate::shape::ShapeError>(),
            Some(crate::shape::ShapeError::TooFewSpecimens { .. })
        )
    })
}

/// The outcome of one subject's prepare stage.
enum PrepareResult<T = Prepared> {
    /// The stage ran or came from the cache: the subject, or its failure.
    Done {
        value: Result<T, String>,
        hit: bool,
        was_corrupt: bool,
    },
    /// The cache itself failed (not a property of the subject's data).
    Error(String),
    /// Not in the cache, and not to be computed (a reduce).
    Missing,
}

impl<T> PrepareResult<T> {
    /// The subject passed through `f` (a failure of `f` fails the subject).
    fn and_then<U>(self, f: impl FnOnce(T) -> Result<U, String>) -> PrepareResult<U> {
        match self {
            PrepareResult::Done {
                value,
                hit,
                was_corrupt,
            } => PrepareResult::Done {
                value: value.and_then(f),
                hit,
                was_corrupt,
            },
            PrepareResult::Error(e) => PrepareResult::Error(e),
            PrepareResult::Missing => PrepareResult::Missing,
        }
    }
}

/// The occupancy atlas of a study's references (labels 3, 4, 5).
fn build_atlas(
    spec: &crate::study::AtlasSpec,
    limits: &ReadLimits,
) -> anyhow::Result<crate::align::atlas::AirwayAtlas> {
    crate::align::atlas::AirwayAtlas::from_label_files(&spec.files, LabelSpec::default(), limits)
}

/// A subject's prepare entry, computed and stored on a miss when
/// `compute`, else [`PrepareResult::Missing`].
#[allow(clippy::too_many_arguments)]
fn prepare_cached(
    cache: &Cache,
    key: &str,
    id: &str,
    file: &Path,
    landmarks: Option<&Path>,
    input: Input,
    atlas: (Option<&crate::study::AtlasSpec>, Option<AtlasUse<'_>>),
    study: &Study,
    opts: &RunOptions,
    compute: bool,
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
    if !compute {
        return PrepareResult::Missing;
    }
    // An entry found corrupt after the atlas was skipped: this subject builds its own.
    let own_atlas = match atlas {
        (Some(spec), None) => match build_atlas(spec, &opts.limits) {
            Ok(a) => Some((a, spec.min_subjects)),
            Err(e) => return PrepareResult::Error(format!("{e:#}")),
        },
        _ => None,
    };
    let atlas = atlas.1.or(own_atlas.as_ref().map(|(a, m)| AtlasUse {
        atlas: a,
        min_subjects: *m,
    }));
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
            landmarks,
            atlas,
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
