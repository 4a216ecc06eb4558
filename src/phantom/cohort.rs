//! A cohort of phantom subjects from one seed.
//!
//! Subject `i` (0-based, in the order of the groups) draws its parameters
//! from `ChaCha8Rng::seed_from_u64(seed)` on stream `i`, so a subject depends
//! only on the seed, its index and its group's parameters — never on the
//! thread count or on the order in which rayon runs the subjects. Files are
//! written by each subject's task; identical seeds give byte-identical files.

use super::model::{Congestion, Model, SubjectParams};
use super::raster::{Rasters, voxelise};
use super::truth::{Truth, truth};
use super::{GroupSpec, PhantomError, PhantomParams};
use crate::io::{FileResult, atomic};
use crate::report::table::Table;
use crate::volume::AnyVolume;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// One planned subject.
#[derive(Debug, Clone, PartialEq)]
pub struct SubjectSpec {
    /// Id (`S001`, …).
    pub id: String,
    /// Group name.
    pub group: String,
    /// Index in the cohort (the random stream).
    pub index: usize,
    /// The group's cohort parameters.
    pub params: PhantomParams,
}

/// Plans a cohort: `n` subjects in the given groups (or in one group `all`
/// when `groups` is empty). When both are given, `n` must equal the sum of
/// the group sizes.
pub fn plan(
    n: Option<usize>,
    groups: &[GroupSpec],
    base: &PhantomParams,
) -> Result<Vec<SubjectSpec>, PhantomError> {
    base.validate()?;
    let groups: Vec<GroupSpec> = if groups.is_empty() {
        let n = n.ok_or_else(|| PhantomError::GroupSpec {
            spec: String::new(),
            message: "give the number of subjects (--n) or groups (--groups)".into(),
        })?;
        if n == 0 {
            return Err(PhantomError::Param {
                field: "n".into(),
                value: "0".into(),
                expected: "at least 1 subject".into(),
            });
        }
        vec![GroupSpec {
            name: "all".into(),
            n,
            changes: Vec::new(),
        }]
    } else {
        groups.to_vec()
    };
    let total: usize = groups.iter().map(|g| g.n).sum();
    if let Some(n) = n {
        if n != total {
            return Err(PhantomError::GroupSpec {
                spec: groups
                    .iter()
                    .map(|g| format!("{}:{}", g.name, g.n))
                    .collect::<Vec<_>>()
                    .join(","),
                message: format!("the groups hold {total} subjects but --n is {n}"),
            });
        }
    }
    let width = total.to_string().len().max(3);
    let mut out = Vec::with_capacity(total);
    for g in &groups {
        let params = g.params(base)?;
        for _ in 0..g.n {
            let index = out.len();
            out.push(SubjectSpec {
                id: format!("S{:0width$}", index + 1),
                group: g.name.clone(),
                index,
                params: params.clone(),
            });
        }
    }
    Ok(out)
}

/// One generated subject, in memory.
#[derive(Debug, Clone)]
pub struct Subject {
    /// The plan entry.
    pub spec: SubjectSpec,
    /// The model (sections, pose).
    pub model: Model,
    /// Ground truth.
    pub truth: Truth,
    /// Label volumes.
    pub rasters: Rasters,
}

/// The parameters subject `spec` draws under `seed`.
pub fn draw(spec: &SubjectSpec, seed: u64) -> SubjectParams {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(spec.index as u64);
    SubjectParams::draw(&spec.params, &mut rng)
}

/// Builds one subject from its drawn parameters.
pub fn build(spec: &SubjectSpec, sp: SubjectParams) -> Subject {
    let model = Model::build(sp, spec.params.section_step_mm);
    let rasters = voxelise(&model, spec.params.spacing_mm);
    let truth = truth(&model, &spec.id, &spec.group);
    Subject {
        spec: spec.clone(),
        model,
        truth,
        rasters,
    }
}

/// Generates one subject in memory.
pub fn generate_one(spec: &SubjectSpec, seed: u64) -> Subject {
    build(spec, draw(spec, seed))
}

/// What is kept of a written subject.
#[derive(Debug, Clone)]
pub struct Written {
    /// The plan entry.
    pub spec: SubjectSpec,
    /// Ground truth.
    pub truth: Truth,
    /// The segmentation file.
    pub seg_path: PathBuf,
}

/// Writes `DIR/<id>_seg.nrrd`, `DIR/<id>_passages.nrrd`, `DIR/<id>_truth.json`.
pub fn write_subject(dir: &Path, s: &Subject) -> FileResult<Written> {
    let seg_path = dir.join(format!("{}_seg.nrrd", s.spec.id));
    crate::io::write_volume(&seg_path, &AnyVolume::U8(s.rasters.seg.clone()))?;
    let pas_path = dir.join(format!("{}_passages.nrrd", s.spec.id));
    crate::io::write_volume(&pas_path, &AnyVolume::U8(s.rasters.passages.clone()))?;
    let truth_path = dir.join(format!("{}_truth.json", s.spec.id));
    let mut text = serde_json::to_string_pretty(&s.truth).expect("truth serialises");
    text.push('\n');
    atomic::write_bytes(&truth_path, text.as_bytes())?;
    Ok(Written {
        spec: s.spec.clone(),
        truth: s.truth.clone(),
        seg_path,
    })
}

/// Generates and writes every subject (rayon over subjects; `tick` is
/// called once per finished subject) and writes `DIR/groups.csv` (+ Parquet).
/// Returns the written subjects in cohort order.
pub fn generate_and_write(
    dir: &Path,
    specs: &[SubjectSpec],
    seed: u64,
    tick: &(dyn Fn() + Sync),
) -> FileResult<Vec<Written>> {
    std::fs::create_dir_all(dir).map_err(|e| crate::io::FileError::new(dir, e))?;
    let written: Vec<Written> = specs
        .par_iter()
        .map(|spec| {
            let s = generate_one(spec, seed);
            let w = write_subject(dir, &s);
            tick();
            w
        })
        .collect::<FileResult<Vec<_>>>()?;
    covariates_table("groups", &written).write(dir)?;
    Ok(written)
}

/// Names of the covariate columns, after `subject` and `group`.
/// The true size is `true_ams_choana_mm`: `ams_choana_mm` is the column a
/// run measures itself (`tables/subjects.csv`), so a study can read this
/// table as its groups file.
pub const COVARIATES: [&str; 7] = [
    "true_ams_choana_mm",
    "septal_deviation_mm",
    "nasal_cycle_asymmetry",
    "passage_width_scale",
    "conchae",
    "congestion",
    "rotation_deg",
];

/// A table with `subject`, `group` and the [`COVARIATES`] (true values).
pub fn covariates_table(name: &str, subjects: &[Written]) -> Table {
    let t = Table::new(name).with(
        "subject",
        subjects
            .iter()
            .map(|w| w.spec.id.clone())
            .collect::<Vec<_>>(),
    );
    with_covariates(t, subjects, true)
}

/// Adds `group` and the [`COVARIATES`] columns to `table` (without
/// `true_ams_choana_mm` when `with_size` is false).
pub fn with_covariates(table: Table, subjects: &[Written], with_size: bool) -> Table {
    let t = |f: &dyn Fn(&Truth) -> f64| subjects.iter().map(|w| f(&w.truth)).collect::<Vec<f64>>();
    let mut table = table.with(
        "group",
        subjects
            .iter()
            .map(|w| w.spec.group.clone())
            .collect::<Vec<_>>(),
    );
    if with_size {
        table = table.with("true_ams_choana_mm", t(&|x| x.ams_choana_mm));
    }
    table
        .with(
            "septal_deviation_mm",
            t(&|x| x.features.septal_deviation_mm),
        )
        .with(
            "nasal_cycle_asymmetry",
            t(&|x| x.features.nasal_cycle_asymmetry),
        )
        .with(
            "passage_width_scale",
            t(&|x| x.features.passage_width_scale),
        )
        .with(
            "conchae",
            subjects
                .iter()
                .map(|w| w.truth.features.conchae as i64)
                .collect::<Vec<_>>(),
        )
        .with(
            "congestion",
            subjects
                .iter()
                .map(|w| w.truth.features.congestion.kind.clone())
                .collect::<Vec<_>>(),
        )
        .with("rotation_deg", t(&|x| x.pose.angle_deg))
}

/// A subject's congestion as the text of the `congestion` column.
pub fn congestion_kind(c: &Congestion) -> &'static str {
    match c {
        Congestion::None => "none",
        Congestion::Narrowed { .. } => "narrowed",
        Congestion::Broken { .. } => "broken",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_names_subjects_and_checks_n() {
        let g = GroupSpec::parse_list("A:2,B:3:septal_deviation_mm=+1").unwrap();
        let p = plan(None, &g, &PhantomParams::default()).unwrap();
        let ids: Vec<&str> = p.iter().map(|s| s.id.as_str()).collect();
        assert_eq!(ids, ["S001", "S002", "S003", "S004", "S005"]);
        assert_eq!(p[2].group, "B");
        assert_eq!(p[2].params.septal_deviation_mm.mean, 1.0);
        let e = plan(Some(4), &g, &PhantomParams::default()).unwrap_err();
        assert!(e.to_string().contains("5 subjects but --n is 4"), "{e}");
        let one = plan(Some(1000), &[], &PhantomParams::default()).unwrap();
        assert_eq!(one[0].id, "S0001");
        assert!(plan(None, &[], &PhantomParams::default()).is_err());
    }
}
