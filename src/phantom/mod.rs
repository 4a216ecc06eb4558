//! The synthetic cohort: parametric nasal airways with ground truth.
//!
//! Every later stage is tested against this cohort, so its ground truth is
//! defined the way the stages define their outputs (ARCHITECTURE.md, *Tests
//! and data*; paper sections *Anatomical description* and *Per-passage CSA
//! calculation*, `PAPER.md`).
//!
//! * [`model`] — the airway as analytic coronal cross-sections in the aligned
//!   frame (origin AMS, +y AMS→choana, +z superior, +x patient left, true size):
//!   per side a union of thick curves ("tubes": septal strip, floor, inferior
//!   meatus arm, middle meatus, superior and supreme meatus), a nasopharynx
//!   where the passages join, and a scan pose.
//! * [`raster`] — voxelisation into a NasalSeg-style label volume (3 right
//!   cavity, 4 left cavity, 5 nasopharynx; LPS; 0.6 × 0.6 × 1.5 mm) and the
//!   per-voxel passage labels, from a signed distance interpolated between
//!   sections so thin passages do not vanish.
//! * [`truth`] — the ground-truth record (AMS, choana, mid-sagittal plane,
//!   features, passage-label legend).
//! * [`cohort`] — N subjects from a seed, deterministic, rayon over subjects.
//!
//! [`PhantomParams`] holds the cohort's distributions; [`GroupSpec`] makes
//! groups with known mean differences (`--groups`).

pub mod cohort;
pub mod ct;
pub mod model;
pub mod raster;
pub mod truth;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of the phantom stage.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PhantomError {
    /// A parameter is out of its allowed range.
    #[error("phantom parameter `{field}` = {value}: {expected}")]
    Param {
        /// Field name as in [`PhantomParams`] (TOML key).
        field: String,
        /// The value given.
        value: String,
        /// What is allowed.
        expected: String,
    },
    /// A `--groups` specification cannot be parsed.
    #[error("group spec `{spec}`: {message}")]
    GroupSpec {
        /// The offending part of the spec.
        spec: String,
        /// What was expected.
        message: String,
    },
}

fn param_err(field: &str, value: impl std::fmt::Display, expected: &str) -> PhantomError {
    PhantomError::Param {
        field: field.to_string(),
        value: value.to_string(),
        expected: expected.to_string(),
    }
}

/// A truncated normal distribution of one per-subject quantity: drawn from
/// N(mean, sd²) and redrawn until it falls in [min, max].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dist {
    /// Mean (before truncation).
    pub mean: f64,
    /// Standard deviation (0 = every subject gets `mean`).
    pub sd: f64,
    /// Smallest allowed value.
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
}

impl Dist {
    /// A distribution from its four numbers.
    pub const fn new(mean: f64, sd: f64, min: f64, max: f64) -> Self {
        Self { mean, sd, min, max }
    }

    fn validate(&self, field: &str, lo: f64, hi: f64) -> Result<(), PhantomError> {
        let all = [self.mean, self.sd, self.min, self.max];
        if all.iter().any(|v| !v.is_finite()) {
            return Err(param_err(field, format!("{self:?}"), "finite numbers"));
        }
        if self.sd < 0.0 {
            return Err(param_err(&format!("{field}.sd"), self.sd, "sd ≥ 0"));
        }
        if !(self.min <= self.mean && self.mean <= self.max) {
            return Err(param_err(
                &format!("{field}.mean"),
                self.mean,
                &format!("min ({}) ≤ mean ≤ max ({})", self.min, self.max),
            ));
        }
        if self.min < lo || self.max > hi {
            return Err(param_err(
                field,
                format!("[{}, {}]", self.min, self.max),
                &format!("a range inside [{lo}, {hi}]"),
            ));
        }
        Ok(())
    }
}

/// Parameters of the synthetic cohort (the `[phantom]` section of a study
/// file). Defaults give plausible adult airways against the NasalSeg cases
/// (cavity volume 15–30 mL, AMS–choana 50–70 mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhantomParams {
    /// Voxel spacing (mm) along LPS x, y, z. NasalSeg: 0.586 × 0.586 × 1.5.
    pub spacing_mm: [f64; 3],
    /// AMS–choana distance (mm); every length of the model scales with it.
    pub ams_choana_mm: Dist,
    /// Peak lateral displacement of the septum (mm, + = towards patient
    /// left), reached mid-height in the middle third of the cavity.
    pub septal_deviation_mm: Dist,
    /// Nasal-cycle asymmetry: the thinner side's passage radii are scaled by
    /// 1 − a, the other side's by 1 + a/2.
    pub nasal_cycle_asymmetry: Dist,
    /// Scale of every passage radius (1 = default thickness).
    pub passage_width_scale: Dist,
    /// Probability of 4 conchae (a supreme meatus) instead of 3.
    pub p_four_conchae: f64,
    /// Probability that a subject has a congested passage.
    pub p_congestion: f64,
    /// Probability that a congestion breaks the passage into disconnected
    /// pieces (rather than narrowing it).
    pub p_broken_given_congestion: f64,
    /// Radius factor of a narrowed (congested) passage.
    pub congestion_factor: f64,
    /// Radius factor at the nasal valve (narrowest anterior section).
    pub valve_factor: f64,
    /// Largest rotation of the scan pose (degrees, random axis).
    pub max_rotation_deg: f64,
    /// Largest translation of the scan pose per axis (mm).
    pub max_translation_mm: f64,
    /// Spacing (mm) of the analytic cross-sections along the aligned y axis.
    pub section_step_mm: f64,
}

impl Default for PhantomParams {
    fn default() -> Self {
        Self {
            spacing_mm: [0.6, 0.6, 1.5],
            ams_choana_mm: Dist::new(60.0, 4.0, 50.0, 70.0),
            septal_deviation_mm: Dist::new(0.0, 1.5, -5.0, 5.0),
            nasal_cycle_asymmetry: Dist::new(0.12, 0.08, 0.0, 0.35),
            passage_width_scale: Dist::new(1.0, 0.06, 0.8, 1.25),
            p_four_conchae: 0.3,
            p_congestion: 0.3,
            p_broken_given_congestion: 0.5,
            congestion_factor: 0.5,
            valve_factor: 0.6,
            max_rotation_deg: 15.0,
            max_translation_mm: 10.0,
            section_step_mm: 0.25,
        }
    }
}

impl PhantomParams {
    /// Checks every field; the error names the field and the allowed range.
    pub fn validate(&self) -> Result<(), PhantomError> {
        for (a, s) in self.spacing_mm.iter().enumerate() {
            if !(s.is_finite() && *s >= 0.1 && *s <= 3.0) {
                return Err(param_err(
                    &format!("spacing_mm[{a}]"),
                    s,
                    "a spacing in [0.1, 3] mm",
                ));
            }
        }
        self.ams_choana_mm.validate("ams_choana_mm", 30.0, 100.0)?;
        self.septal_deviation_mm
            .validate("septal_deviation_mm", -6.0, 6.0)?;
        self.nasal_cycle_asymmetry
            .validate("nasal_cycle_asymmetry", 0.0, 0.5)?;
        self.passage_width_scale
            .validate("passage_width_scale", 0.5, 1.6)?;
        for (name, p) in [
            ("p_four_conchae", self.p_four_conchae),
            ("p_congestion", self.p_congestion),
            ("p_broken_given_congestion", self.p_broken_given_congestion),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(param_err(name, p, "a probability in [0, 1]"));
            }
        }
        let ranged = [
            ("congestion_factor", self.congestion_factor, 0.2, 1.0),
            ("valve_factor", self.valve_factor, 0.3, 1.0),
            ("max_rotation_deg", self.max_rotation_deg, 0.0, 45.0),
            ("max_translation_mm", self.max_translation_mm, 0.0, 200.0),
            ("section_step_mm", self.section_step_mm, 0.05, 1.0),
        ];
        for (name, v, lo, hi) in ranged {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(param_err(name, v, &format!("a value in [{lo}, {hi}]")));
            }
        }
        Ok(())
    }
}

/// How a group changes one cohort parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", content = "value", rename_all = "lowercase")]
pub enum Change {
    /// Add this to the cohort default (written with a sign: `=+3`, `=-0.1`).
    Shift(f64),
    /// Replace the cohort default (written unsigned: `=3`).
    Set(f64),
}

impl Change {
    fn apply(self, base: f64) -> f64 {
        match self {
            Self::Shift(d) => base + d,
            Self::Set(v) => v,
        }
    }
}

/// The parameters a group may change (`--groups` keys): the mean of a
/// [`Dist`] or a probability.
pub const GROUP_KEYS: [&str; 6] = [
    "ams_choana_mm",
    "septal_deviation_mm",
    "nasal_cycle_asymmetry",
    "passage_width_scale",
    "p_four_conchae",
    "p_congestion",
];

/// One group of a cohort: a name, a size and the parameter changes that
/// make it differ from the cohort defaults.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupSpec {
    /// Group name (the `group` column of `groups.csv`).
    pub name: String,
    /// Number of subjects.
    pub n: usize,
    /// Changes, in the order given.
    pub changes: Vec<(String, Change)>,
}

impl GroupSpec {
    /// Parses a `--groups` specification.
    ///
    /// Syntax: groups separated by `,`; each group is
    /// `NAME:N[:KEY=VALUE]...`. `KEY` is one of [`GROUP_KEYS`]. A signed
    /// value (`+3`, `-0.1`, `+0`) shifts the cohort default of that key; an
    /// unsigned value (`3`) replaces it. For a [`Dist`] key the change applies
    /// to its mean. `+0` (or no change at all) makes a null effect.
    ///
    /// Example: `A:10,B:10:septal_deviation_mm=+3` — 20 subjects, group B's
    /// septum deviates on average 3 mm further towards the patient's left.
    pub fn parse_list(spec: &str) -> Result<Vec<GroupSpec>, PhantomError> {
        let err = |part: &str, message: String| PhantomError::GroupSpec {
            spec: part.to_string(),
            message,
        };
        let mut groups: Vec<GroupSpec> = Vec::new();
        for part in spec.split(',').map(str::trim) {
            if part.is_empty() {
                return Err(err(spec, "empty group (two commas in a row?)".into()));
            }
            let mut fields = part.split(':').map(str::trim);
            let name = fields.next().unwrap_or_default();
            if name.is_empty()
                || !name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return Err(err(
                    part,
                    "a group starts with a name of letters, digits, `_` or `-`".into(),
                ));
            }
            if groups.iter().any(|g| g.name == name) {
                return Err(err(part, format!("group `{name}` appears twice")));
            }
            let n_text = fields.next().ok_or_else(|| {
                err(
                    part,
                    "expected NAME:N (a subject count after the name)".into(),
                )
            })?;
            let n: usize = n_text
                .parse()
                .map_err(|_| err(part, format!("`{n_text}` is not a subject count")))?;
            if n == 0 {
                return Err(err(part, "a group needs at least 1 subject".into()));
            }
            let mut changes = Vec::new();
            for kv in fields {
                let (key, value) = kv
                    .split_once('=')
                    .ok_or_else(|| err(part, format!("`{kv}` is not KEY=VALUE")))?;
                let key = key.trim();
                let value = value.trim();
                if !GROUP_KEYS.contains(&key) {
                    return Err(err(
                        part,
                        format!("unknown key `{key}` (known: {})", GROUP_KEYS.join(", ")),
                    ));
                }
                let x: f64 = value
                    .parse()
                    .ok()
                    .filter(|v: &f64| v.is_finite())
                    .ok_or_else(|| err(part, format!("`{value}` is not a number")))?;
                let change = if value.starts_with('+') || value.starts_with('-') {
                    Change::Shift(x)
                } else {
                    Change::Set(x)
                };
                changes.push((key.to_string(), change));
            }
            groups.push(GroupSpec {
                name: name.to_string(),
                n,
                changes,
            });
        }
        Ok(groups)
    }

    /// The cohort parameters of this group, validated.
    pub fn params(&self, base: &PhantomParams) -> Result<PhantomParams, PhantomError> {
        let mut p = base.clone();
        for (key, change) in &self.changes {
            let target: &mut f64 = match key.as_str() {
                "ams_choana_mm" => &mut p.ams_choana_mm.mean,
                "septal_deviation_mm" => &mut p.septal_deviation_mm.mean,
                "nasal_cycle_asymmetry" => &mut p.nasal_cycle_asymmetry.mean,
                "passage_width_scale" => &mut p.passage_width_scale.mean,
                "p_four_conchae" => &mut p.p_four_conchae,
                "p_congestion" => &mut p.p_congestion,
                other => {
                    return Err(PhantomError::GroupSpec {
                        spec: self.name.clone(),
                        message: format!("unknown key `{other}`"),
                    });
                }
            };
            *target = change.apply(*target);
        }
        p.validate().map_err(|e| PhantomError::GroupSpec {
            spec: self.name.clone(),
            message: format!("the group's parameters are invalid: {e}"),
        })?;
        Ok(p)
    }
}

/// The default demo cohort: 20 subjects, group B with a 3 mm larger mean
/// septal deviation.
pub const DEFAULT_GROUPS: &str = "A:10,B:10:septal_deviation_mm=+3";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_name_the_field() {
        PhantomParams::default().validate().unwrap();
        let p = PhantomParams {
            p_congestion: 1.5,
            ..Default::default()
        };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("p_congestion") && e.contains("[0, 1]"), "{e}");
        let p = PhantomParams {
            ams_choana_mm: Dist::new(80.0, 1.0, 50.0, 70.0),
            ..Default::default()
        };
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("ams_choana_mm.mean")
        );
        let p = PhantomParams {
            spacing_mm: [0.6, 0.0, 1.5],
            ..Default::default()
        };
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("spacing_mm[1]")
        );
    }

    #[test]
    fn group_spec_parses_shifts_and_sets() {
        let g =
            GroupSpec::parse_list("A:10, B:12:septal_deviation_mm=+3:p_congestion=0.5").unwrap();
        assert_eq!(g.len(), 2);
        assert_eq!((g[0].name.as_str(), g[0].n), ("A", 10));
        assert!(g[0].changes.is_empty());
        assert_eq!(g[1].n, 12);
        assert_eq!(
            g[1].changes,
            vec![
                ("septal_deviation_mm".to_string(), Change::Shift(3.0)),
                ("p_congestion".to_string(), Change::Set(0.5)),
            ]
        );
        let base = PhantomParams::default();
        let p = g[1].params(&base).unwrap();
        assert_eq!(
            p.septal_deviation_mm.mean,
            base.septal_deviation_mm.mean + 3.0
        );
        assert_eq!(p.p_congestion, 0.5);
        let null = GroupSpec::parse_list("A:5,B:5:passage_width_scale=+0").unwrap();
        assert_eq!(null[1].params(&base).unwrap(), base);
        let neg = GroupSpec::parse_list("C:3:passage_width_scale=-0.1").unwrap();
        assert!((neg[0].params(&base).unwrap().passage_width_scale.mean - 0.9).abs() < 1e-12);
    }

    #[test]
    fn group_spec_errors_say_what_is_wrong() {
        let msg = |s: &str| GroupSpec::parse_list(s).unwrap_err().to_string();
        assert!(msg("A").contains("NAME:N"));
        assert!(msg("A:x").contains("not a subject count"));
        assert!(msg("A:0").contains("at least 1"));
        assert!(msg("A:3,A:4").contains("twice"));
        assert!(msg("A:3:width=+1").contains("unknown key `width`"));
        assert!(msg("A:3:septal_deviation_mm").contains("KEY=VALUE"));
        assert!(msg("A:3:septal_deviation_mm=abc").contains("not a number"));
        assert!(msg("A:3,,B:2").contains("empty group"));
        // A change that leaves the allowed range is refused with the field.
        let g = GroupSpec::parse_list("A:3:septal_deviation_mm=+9").unwrap();
        let e = g[0]
            .params(&PhantomParams::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("septal_deviation_mm.mean"), "{e}");
    }
}
