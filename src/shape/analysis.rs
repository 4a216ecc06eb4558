//! The whole shape analysis on in-memory data: GPA (or already-aligned
//! coordinates), PCA, optional type I Procrustes ANOVA, allometry
//! (`shape ~ log(csize)`, always), and with a grouping the pairwise
//! distances between group means and the morphological disparity per group
//! ([`super::pairwise`]), and the grouping used by the figures.
//!
//! The centroid sizes of the GPA are added to the groups table as the
//! numeric column `csize` (unless the table has one), so formulas may use
//! `csize` or `log(csize)` like any covariate. The command line (`rhinomorph shape`) reads the files and
//! writes the tables and figures of [`Analysis`].

use super::anova::{self, AnovaRow};
use super::data::{Groups, LandmarkSet, Sliders};
use super::figures::{MeanShapeVectors, PcScatter, Scree, TpsGrid};
use super::formula::Formula;
use super::gpa::{self, GpaParams, GpaResult};
use super::pairwise::{self, Disparity, PairwiseRow};
use super::pca::{self, Pca, PcaParams};
use super::{Config, ShapeError, ShapeResult, tables};
use crate::report::table::Table;
use serde::{Deserialize, Serialize};

/// Parameters of the analysis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalysisParams {
    /// GPA settings.
    pub gpa: GpaParams,
    /// PCA settings.
    pub pca: PcaParams,
    /// The coordinates are already Procrustes-aligned: skip the GPA
    /// (geomorph's `pupfish`). Centroid sizes are then those of the given
    /// coordinates.
    pub aligned: bool,
    /// RRPP permutations of the ANOVA (geomorph `iter`: 999; 0 = none).
    pub permutations: usize,
    /// Seed of the permutations.
    pub seed: u64,
    /// Also fit the allometry `shape ~ log(csize)` (a type I Procrustes
    /// regression with the same permutations).
    pub allometry: bool,
}

impl Default for AnalysisParams {
    fn default() -> Self {
        Self {
            gpa: GpaParams::default(),
            pca: Default::default(),
            aligned: false,
            permutations: 999,
            seed: 1,
            allometry: true,
        }
    }
}

impl AnalysisParams {
    /// Checks the values.
    pub fn validate(&self) -> ShapeResult<()> {
        self.gpa.validate()?;
        self.pca.validate()
    }
}

/// A grouping of the specimens (for figures).
#[derive(Debug, Clone, PartialEq)]
pub struct Grouping {
    /// Name (`species`, or `species:site` for several factors).
    pub name: String,
    /// Level per specimen.
    pub levels: Vec<String>,
}

/// Everything the analysis computed.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// Subject names (specimen_name, else specimen).
    pub subjects: Vec<String>,
    /// The GPA (or the aligned input).
    pub gpa: GpaResult,
    /// The PCA of the aligned coordinates.
    pub pca: Pca,
    /// Type I ANOVA table when a formula was given.
    pub anova: Option<Vec<AnovaRow>>,
    /// Grouping for the figures.
    pub grouping: Option<Grouping>,
    /// `shape ~ log(csize)` when asked for.
    pub allometry: Option<Vec<AnovaRow>>,
    /// Distances between group means (with a grouping of ≥ 2 levels).
    pub pairwise: Option<Vec<PairwiseRow>>,
    /// Procrustes variance per group (with a grouping of ≥ 2 levels).
    pub disparity: Option<Disparity>,
}

/// The groups table with the centroid sizes as a numeric column `csize`
/// (kept as is when it already has one); without a table, one holding only
/// `csize`.
pub fn with_centroid_size(groups: Option<&Groups>, specimens: &[String], cs: &[f64]) -> Groups {
    let mut g = groups.cloned().unwrap_or(Groups {
        columns: Vec::new(),
        rows: Default::default(),
    });
    if g.columns.iter().any(|c| c == "csize") {
        return g;
    }
    let fresh = g.columns.is_empty();
    g.columns.push("csize".into());
    let width = g.columns.len();
    for (s, c) in specimens.iter().zip(cs) {
        // a specimen missing from a given table stays missing (an error
        // when a formula needs it)
        if let Some(r) = g.rows.get_mut(s) {
            r.push(format!("{c:e}"));
        } else if fresh {
            g.rows.insert(s.clone(), vec![format!("{c:e}")]);
        }
    }
    // rows of specimens not in the landmark set keep the column count
    for r in g.rows.values_mut() {
        r.resize(width, String::new());
    }
    g
}

/// The grouping: the factors of the formula joined by `:`, else the first
/// factor column of the groups table.
fn grouping(
    data: &LandmarkSet,
    groups: &Groups,
    formula: Option<&Formula>,
) -> ShapeResult<Option<Grouping>> {
    let candidates: Vec<String> = match formula {
        Some(f) => f.variables(),
        None => groups.columns.clone(),
    };
    let mut factors = Vec::new();
    for c in candidates {
        // log(x) is numeric, and csize (added after the GPA) too
        let (_, t) = super::formula::transform(&c);
        if t == super::formula::Transform::Log
            || (c == "csize" && !groups.columns.iter().any(|g| g == "csize"))
        {
            continue;
        }
        let v = groups.column_for(&c, &data.specimens)?;
        if anova::is_factor(&v) {
            factors.push((c, v));
            if formula.is_none() {
                break;
            }
        }
    }
    if factors.is_empty() {
        return Ok(None);
    }
    for (c, v) in &factors {
        anova::check_levels(c, v, &data.names)?;
    }
    let name = factors
        .iter()
        .map(|f| f.0.as_str())
        .collect::<Vec<_>>()
        .join(":");
    let levels = (0..data.n())
        .map(|i| {
            factors
                .iter()
                .map(|f| f.1[i].as_str())
                .collect::<Vec<_>>()
                .join(":")
        })
        .collect();
    Ok(Some(Grouping { name, levels }))
}

/// Runs the analysis.
pub fn analyse(
    data: &LandmarkSet,
    sliders: &Sliders,
    groups: Option<&Groups>,
    formula: Option<&Formula>,
    params: &AnalysisParams,
) -> ShapeResult<Analysis> {
    params.validate()?;
    if formula.is_some() && groups.is_none() {
        return Err(ShapeError::Params("a formula needs a groups table".into()));
    }
    if let (Some(f), Some(g)) = (formula, groups) {
        let mut cols = g.columns.clone();
        cols.push("csize".into());
        f.check_columns(&cols)?;
    }
    let grouping = match groups {
        Some(g) => grouping(data, g, formula)?,
        None => None,
    };
    let gpa = if params.aligned {
        if data.n() < 2 {
            return Err(ShapeError::TooFewSpecimens {
                what: "a shape analysis",
                needed: 2,
                found: data.n(),
            });
        }
        let coords = data.configs.clone();
        GpaResult {
            consensus: gpa::mean(&coords),
            centroid_size: coords.iter().map(gpa::centroid_size).collect(),
            coords,
            iterations: 0,
            sliding_passes: 0,
            q: 0.0,
            converged: true,
            prin_axes_rotation: None,
        }
    } else {
        gpa::gpa(data, sliders, &params.gpa)?
    };
    let pca = pca::pca(&gpa.coords, &params.pca)?;
    let y = pca::two_d_array(&gpa.coords);
    let with_cs = with_centroid_size(groups, &data.specimens, &gpa.centroid_size);
    let anova = match formula {
        Some(f) => Some(anova::anova_type1(
            &y,
            f,
            &with_cs,
            &data.specimens,
            &data.names,
            params.permutations,
            params.seed,
        )?),
        None => None,
    };
    let allometry = if params.allometry && data.n() >= 3 {
        let f = super::formula::parse("shape ~ log(csize)")?;
        let cs_only = with_centroid_size(None, &data.specimens, &gpa.centroid_size);
        Some(anova::anova_type1(
            &y,
            &f,
            &cs_only,
            &data.specimens,
            &data.names,
            params.permutations,
            params.seed,
        )?)
    } else {
        None
    };
    let (pairwise, disparity) = match &grouping {
        Some(g) if g.levels.iter().any(|l| *l != g.levels[0]) => (
            Some(pairwise::pairwise(
                &y,
                &g.levels,
                params.permutations,
                params.seed,
            )),
            Some(pairwise::disparity(
                &y,
                &g.levels,
                params.permutations,
                params.seed,
            )),
        ),
        _ => (None, None),
    };
    Ok(Analysis {
        subjects: data.names.clone(),
        gpa,
        pca,
        anova,
        grouping,
        allometry,
        pairwise,
        disparity,
    })
}

impl Analysis {
    /// The output-contract tables.
    pub fn tables(&self) -> Vec<Table> {
        let mut t = vec![
            tables::centroid_size(&self.subjects, &self.gpa.centroid_size),
            tables::procrustes_coords(&self.subjects, &self.gpa.coords),
            tables::pca_eigenvalues(&self.pca),
            tables::pc_scores(&self.subjects, &self.pca),
        ];
        if let Some(a) = &self.anova {
            t.push(tables::anova(a));
        }
        if let Some(a) = &self.allometry {
            let mut a = tables::anova(a);
            a.name = "allometry".into();
            t.push(a);
        }
        if let Some(p) = &self.pairwise {
            t.push(tables::pairwise(p));
        }
        if let Some(d) = &self.disparity {
            t.extend(tables::disparity(d));
        }
        t
    }

    /// Mean of the aligned coordinates of the specimens in `level`.
    pub fn group_mean(&self, level: &str) -> Option<Config> {
        let g = self.grouping.as_ref()?;
        let members: Vec<Config> = self
            .gpa
            .coords
            .iter()
            .zip(&g.levels)
            .filter(|(_, l)| *l == level)
            .map(|(c, _)| c.clone())
            .collect();
        (!members.is_empty()).then(|| gpa::mean(&members))
    }

    /// PC1–PC2 scatter (PC1 alone against zero when only one PC exists).
    pub fn scatter(&self) -> PcScatter {
        let m = self.pca.components();
        let col = |j: usize, i: usize| if j < m { self.pca.scores[(i, j)] } else { 0.0 };
        let prop = |j: usize| self.pca.proportions.get(j).copied().unwrap_or(0.0);
        PcScatter {
            points: (0..self.subjects.len())
                .map(|i| (col(0, i), col(1, i)))
                .collect(),
            groups: self
                .grouping
                .as_ref()
                .map(|g| g.levels.clone())
                .unwrap_or_default(),
            pcs: (1, 2),
            proportions: (prop(0), prop(1)),
            title: match &self.grouping {
                Some(g) => format!("Shape PCA by {}", g.name),
                None => "Shape PCA".into(),
            },
        }
    }

    /// Scree plot.
    pub fn scree(&self) -> Scree {
        Scree {
            proportions: self.pca.proportions.clone(),
            title: "Shape variance per principal component".into(),
        }
    }

    /// Mean shape with vectors to the PC1 ±2 SD shapes.
    pub fn mean_shape_vectors(&self) -> MeanShapeVectors {
        MeanShapeVectors {
            mean: self.pca.mean_shape(),
            minus: self.pca.shape_at(0, -2.0),
            plus: self.pca.shape_at(0, 2.0),
            pc: 1,
            proportion: self.pca.proportions.first().copied().unwrap_or(0.0),
        }
    }

    /// TPS grid between the means of the first two groups (sorted levels),
    /// or from the mean shape to PC1 +2 SD without groups (no magnification,
    /// as geomorph's `plotRefToTarget` default).
    pub fn tps_grid(&self) -> TpsGrid {
        let mut levels: Vec<String> = self
            .grouping
            .as_ref()
            .map(|g| g.levels.clone())
            .unwrap_or_default();
        levels.sort();
        levels.dedup();
        let (reference, target, rl, tl) = if levels.len() >= 2 {
            let name = &self
                .grouping
                .as_ref()
                .expect("levels imply a grouping")
                .name;
            (
                self.group_mean(&levels[0]).expect("level has members"),
                self.group_mean(&levels[1]).expect("level has members"),
                format!("{name} {} mean", levels[0]),
                format!("{} mean", levels[1]),
            )
        } else {
            (
                self.pca.mean_shape(),
                self.pca.shape_at(0, 2.0),
                "mean shape".into(),
                "PC1 +2 SD".into(),
            )
        };
        TpsGrid {
            reference,
            target,
            reference_label: rl,
            target_label: tl,
            magnification: 1.0,
            lines: 20,
        }
    }
}
