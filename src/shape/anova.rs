//! Procrustes ANOVA, sequential (type I) sums of squares (Goodall 1991;
//! Anderson 2001; geomorph `procD.lm` / RRPP `lm.rrpp`, `SS.type = "I"`):
//! the response is the n × (p·k) matrix of Procrustes (tangent) coordinates;
//! for each term in formula order, SS = the decrease of the residual sum of
//! squares (summed over all shape variables) when the term's columns are added
//! to the model of the terms before it. `Rsq = SS / SS_total`,
//! `F = (SS/df) / (RSS/df_resid)`.
//!
//! Factors (text columns) enter with treatment contrasts (levels sorted, the
//! first dropped); numeric columns enter as covariates; interactions are
//! products of their variables' columns. Effect sizes (Z) and P-values come
//! from residual randomisation ([`super::rrpp`]).

use super::data::Groups;
use super::formula::{Formula, Transform, transform};
use super::{ShapeError, ShapeResult};
use nalgebra::{DMatrix, DVector};

/// One row of the ANOVA table.
#[derive(Debug, Clone, PartialEq)]
pub struct AnovaRow {
    /// Term label (`species:site`, `Residuals`, `Total`).
    pub term: String,
    /// Degrees of freedom.
    pub df: usize,
    /// Sum of squares.
    pub ss: f64,
    /// Mean square (None for `Total`).
    pub ms: Option<f64>,
    /// SS / total SS (None for `Total`).
    pub rsq: Option<f64>,
    /// F ratio (terms only).
    pub f: Option<f64>,
    /// RRPP effect size of F (terms only, with permutations).
    pub z: Option<f64>,
    /// RRPP P-value (terms only, with permutations).
    pub p: Option<f64>,
}

/// A variable's model columns: contrasts of a factor or the covariate itself.
fn variable_columns(values: &[String]) -> Vec<DVector<f64>> {
    let n = values.len();
    let numeric: Option<Vec<f64>> = values
        .iter()
        .map(|v| v.parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect();
    if let Some(x) = numeric {
        return vec![DVector::from_vec(x)];
    }
    let mut levels: Vec<&String> = values.iter().collect();
    levels.sort();
    levels.dedup();
    levels
        .iter()
        .skip(1)
        .map(|l| DVector::from_fn(n, |i, _| if &values[i] == *l { 1.0 } else { 0.0 }))
        .collect()
}

/// The values of a formula variable for `specimens`: the column, or for
/// `log(x)` the natural log of the numeric column `x` (an error when a value
/// is not a positive number).
pub fn variable_values(
    groups: &Groups,
    variable: &str,
    specimens: &[String],
) -> ShapeResult<Vec<String>> {
    let (base, t) = transform(variable);
    let values = groups.column_for(base, specimens)?;
    match t {
        Transform::Identity => Ok(values),
        Transform::Log => values
            .iter()
            .zip(specimens)
            .map(|(v, s)| match v.parse::<f64>() {
                Ok(x) if x > 0.0 && x.is_finite() => Ok(format!("{:e}", x.ln())),
                _ => Err(ShapeError::Params(format!(
                    "`{variable}`: specimen `{s}` has `{v}` in column `{base}`, \
                     not a positive number"
                ))),
            })
            .collect(),
    }
}

/// Whether a column is a factor (any value that is not a finite number).
pub fn is_factor(values: &[String]) -> bool {
    values
        .iter()
        .any(|v| v.parse::<f64>().ok().is_none_or(|x| !x.is_finite()))
}

/// Checks that no level of a factor has a single specimen.
pub fn check_levels(column: &str, values: &[String], names: &[String]) -> ShapeResult<()> {
    if !is_factor(values) {
        return Ok(());
    }
    let mut levels: Vec<&String> = values.iter().collect();
    levels.sort();
    levels.dedup();
    for l in levels {
        let idx: Vec<usize> = (0..values.len()).filter(|&i| &values[i] == l).collect();
        if idx.len() == 1 {
            return Err(ShapeError::SingletonGroup {
                column: column.to_string(),
                level: l.clone(),
                specimen: names[idx[0]].clone(),
            });
        }
    }
    Ok(())
}

/// The model matrix of a formula as orthonormal blocks in formula order:
/// block 0 is the intercept, block `j` spans what term `j` adds to the terms
/// before it (Gram–Schmidt; aliased columns dropped), so sequential (type I)
/// sums of squares are squared norms of projections on the blocks.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Term labels (block 1 onward).
    pub labels: Vec<String>,
    /// Orthonormal columns per block (block 0 = intercept).
    pub blocks: Vec<Vec<DVector<f64>>>,
}

impl Design {
    /// Degrees of freedom of term `j` (0-based over the terms).
    pub fn df(&self, j: usize) -> usize {
        self.blocks[j + 1].len()
    }
    /// Residual degrees of freedom.
    pub fn df_residual(&self, n: usize) -> usize {
        n.saturating_sub(self.blocks.iter().map(Vec::len).sum())
    }
}

/// Builds the design of `formula` for `specimens` (rows in that order).
pub fn design(
    formula: &Formula,
    groups: &Groups,
    specimens: &[String],
    names: &[String],
) -> ShapeResult<Design> {
    formula.check_columns(&groups.columns)?;
    let n = specimens.len();
    let mut vars = std::collections::HashMap::new();
    for v in formula.variables() {
        let values = variable_values(groups, &v, specimens)?;
        check_levels(&v, &values, names)?;
        vars.insert(v, variable_columns(&values));
    }
    let mut basis: Vec<DVector<f64>> = vec![DVector::from_element(n, 1.0 / (n as f64).sqrt())];
    let mut blocks = vec![basis.clone()];
    let mut labels = Vec::new();
    for term in &formula.terms {
        let mut cols: Vec<DVector<f64>> = vec![DVector::from_element(n, 1.0)];
        for v in &term.0 {
            let vc = &vars[v];
            cols = cols
                .iter()
                .flat_map(|a| vc.iter().map(move |b| a.component_mul(b)))
                .collect();
        }
        let mut block = Vec::new();
        for c in cols {
            let norm0 = c.norm();
            let mut q = c;
            for _ in 0..2 {
                for b in &basis {
                    let d = b.dot(&q);
                    q -= b * d;
                }
            }
            let nq = q.norm();
            if norm0 > 0.0 && nq > 1e-9 * norm0 {
                q /= nq;
                basis.push(q.clone());
                block.push(q);
            }
        }
        labels.push(term.label());
        blocks.push(block);
    }
    Ok(Design { labels, blocks })
}

/// Squared norm of the projection of `y`'s columns on a block.
pub fn block_ss(y: &DMatrix<f64>, block: &[DVector<f64>]) -> f64 {
    block
        .iter()
        .map(|q| (y.transpose() * q).norm_squared())
        .sum()
}

/// Type I Procrustes ANOVA of `y` (n × variables) on the formula's terms,
/// with variables taken from `groups` for `specimens` (in the row order of
/// `y`). With `permutations > 0`, Z and P of every term come from RRPP
/// ([`super::rrpp`]) with that many random permutations, seeded.
pub fn anova_type1(
    y: &DMatrix<f64>,
    formula: &Formula,
    groups: &Groups,
    specimens: &[String],
    names: &[String],
    permutations: usize,
    seed: u64,
) -> ShapeResult<Vec<AnovaRow>> {
    let n = y.nrows();
    let d = design(formula, groups, specimens, names)?;
    let mean_row = y.row_mean();
    let mut yc = y.clone();
    for mut r in yc.row_iter_mut() {
        r -= &mean_row;
    }
    let total = yc.norm_squared();
    let mut rows = Vec::new();
    let mut explained = 0.0;
    for (j, label) in d.labels.iter().enumerate() {
        let ss = block_ss(y, &d.blocks[j + 1]);
        explained += ss;
        rows.push(AnovaRow {
            term: label.clone(),
            df: d.df(j),
            ss,
            ms: None,
            rsq: Some(ss / total),
            f: None,
            z: None,
            p: None,
        });
    }
    let df_res = d.df_residual(n);
    let rss = (total - explained).max(0.0);
    let ms_res = if df_res > 0 {
        rss / df_res as f64
    } else {
        f64::NAN
    };
    for r in &mut rows {
        let ms = if r.df > 0 {
            r.ss / r.df as f64
        } else {
            f64::NAN
        };
        r.ms = Some(ms);
        r.f = Some(ms / ms_res);
    }
    if permutations > 0 && df_res > 0 {
        for (r, (z, p)) in rows
            .iter_mut()
            .zip(super::rrpp::rrpp(y, &d, permutations, seed))
        {
            r.z = z;
            r.p = Some(p);
        }
    }
    rows.push(AnovaRow {
        term: "Residuals".into(),
        df: df_res,
        ss: rss,
        ms: Some(ms_res),
        rsq: Some(rss / total),
        f: None,
        z: None,
        p: None,
    });
    rows.push(AnovaRow {
        term: "Total".into(),
        df: n - 1,
        ss: total,
        ms: None,
        rsq: None,
        f: None,
        z: None,
        p: None,
    });
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::formula::parse;

    #[test]
    fn one_way_anova_matches_the_hand_computation() {
        // two groups of two, one variable: SS_between = 2*(1.5-2.5)^2... by hand
        let y = DMatrix::from_column_slice(4, 1, &[1.0, 2.0, 3.0, 4.0]);
        let specimens: Vec<String> = (1..=4).map(|i| i.to_string()).collect();
        let mut rows = std::collections::HashMap::new();
        for (s, g) in specimens.iter().zip(["a", "a", "b", "b"]) {
            rows.insert(s.clone(), vec![g.to_string()]);
        }
        let groups = Groups {
            columns: vec!["g".into()],
            rows,
        };
        let f = parse("y ~ g").unwrap();
        let t = anova_type1(&y, &f, &groups, &specimens, &specimens, 0, 1).unwrap();
        // means 1.5 and 3.5, grand 2.5: SS_between = 4*1 = 4, SS_within = 4*0.25 = 1
        assert!((t[0].ss - 4.0).abs() < 1e-12 && t[0].df == 1);
        assert!((t[1].ss - 1.0).abs() < 1e-12 && t[1].df == 2);
        assert!((t[0].f.unwrap() - 8.0).abs() < 1e-12);
        assert!((t[2].ss - 5.0).abs() < 1e-12);
    }

    #[test]
    fn a_group_of_one_is_an_error() {
        let v: Vec<String> = ["a", "a", "b"].iter().map(|s| s.to_string()).collect();
        let names: Vec<String> = ["x", "y", "z"].iter().map(|s| s.to_string()).collect();
        let e = check_levels("g", &v, &names).unwrap_err().to_string();
        assert!(e.contains("`b`") && e.contains("(z)"), "{e}");
    }
}
