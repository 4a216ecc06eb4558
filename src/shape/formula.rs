//! Model formulas in R's notation for Procrustes ANOVA (`geomorph::procD.lm`):
//! `shape ~ a + b`, `shape ~ a * b` (= `a + b + a:b`), `a:b` interactions.
//! Terms are ordered as R's `terms()` does: by degree (main effects, then
//! two-way interactions, …), keeping formula order within a degree. The
//! left-hand side names the response and is not interpreted. A variable may
//! be written `log(x)` (natural log of the numeric column `x`, as R's
//! `log`): allometry is `shape ~ log(csize)`.

use super::{ShapeError, ShapeResult};

/// A model term: one or more variable names (`a:b` → `["a", "b"]`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Term(pub Vec<String>);

impl Term {
    /// The label R prints (`species:site`).
    pub fn label(&self) -> String {
        self.0.join(":")
    }
}

/// A parsed formula.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Formula {
    /// The response name (left of `~`).
    pub response: String,
    /// Terms in R's order.
    pub terms: Vec<Term>,
}

impl Formula {
    /// Every variable the terms use, in first-appearance order.
    pub fn variables(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for t in &self.terms {
            for x in &t.0 {
                if !v.contains(x) {
                    v.push(x.clone());
                }
            }
        }
        v
    }

    /// Checks that every variable is a column of the groups table.
    pub fn check_columns(&self, columns: &[String]) -> ShapeResult<()> {
        for v in self.variables() {
            let (base, _) = transform(&v);
            if !columns.iter().any(|c| c == base) {
                return Err(ShapeError::UnknownTerm {
                    term: base.to_string(),
                    columns: columns.join(", "),
                });
            }
        }
        Ok(())
    }
}

/// A transformation of a column written in a formula.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transform {
    /// The column as it is.
    Identity,
    /// Natural logarithm (`log(x)`).
    Log,
}

/// The column a formula variable reads and how it is transformed
/// (`log(csize)` → (`csize`, Log)).
pub fn transform(variable: &str) -> (&str, Transform) {
    match variable
        .strip_prefix("log(")
        .and_then(|r| r.strip_suffix(')'))
    {
        Some(inner) => (inner.trim(), Transform::Log),
        None => (variable, Transform::Identity),
    }
}

fn is_variable(s: &str) -> bool {
    let (base, _) = transform(s);
    is_ident(base)
}

fn is_ident(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_alphabetic() || ch == '_' || ch == '.')
        && c.all(|ch| ch.is_alphanumeric() || ch == '_' || ch == '.')
}

/// Parses `response ~ rhs` (see the module docs).
pub fn parse(formula: &str) -> ShapeResult<Formula> {
    let err = |m: String| ShapeError::Formula {
        formula: formula.to_string(),
        message: m,
    };
    let (lhs, rhs) = formula
        .split_once('~')
        .ok_or_else(|| err("expected `response ~ terms`, e.g. `shape ~ species * site`".into()))?;
    let response = lhs.trim().to_string();
    if !is_ident(&response) {
        return Err(err(format!("the response `{response}` is not a name")));
    }
    let mut terms: Vec<Term> = Vec::new();
    let push = |t: Vec<String>, terms: &mut Vec<Term>| {
        let mut t = t;
        let mut seen = Vec::new();
        t.retain(|x| {
            let new = !seen.contains(x);
            seen.push(x.clone());
            new
        });
        let t = Term(t);
        if !terms.iter().any(|u| {
            let mut a = u.0.clone();
            let mut b = t.0.clone();
            a.sort();
            b.sort();
            a == b
        }) {
            terms.push(t);
        }
    };
    for part in rhs.split('+') {
        let part = part.trim();
        if part.is_empty() {
            return Err(err("empty term (stray `+`)".into()));
        }
        if part.contains('-') || part.contains('^') {
            return Err(err(format!(
                "term `{part}`: only `+`, `*` and `:` are supported"
            )));
        }
        // a*b:c → factors of products; each `*` group expands to all subsets
        let groups: Vec<Vec<String>> = part
            .split('*')
            .map(|g| {
                g.split(':')
                    .map(|v| {
                        let v = v.trim();
                        match transform(v) {
                            (base, Transform::Log) => format!("log({base})"),
                            _ => v.to_string(),
                        }
                    })
                    .collect()
            })
            .collect();
        for g in &groups {
            for v in g {
                if !is_variable(v) {
                    return Err(err(format!(
                        "`{v}` is not a variable name (or `log(name)`)"
                    )));
                }
            }
        }
        let nsub = 1usize << groups.len();
        for mask in 1..nsub {
            let mut t = Vec::new();
            for (i, g) in groups.iter().enumerate() {
                if mask & (1 << i) != 0 {
                    t.extend(g.iter().cloned());
                }
            }
            push(t, &mut terms);
        }
    }
    if terms.is_empty() {
        return Err(err("no terms".into()));
    }
    // R's order: by degree, stable
    let mut indexed: Vec<(usize, Term)> = terms.into_iter().enumerate().collect();
    indexed.sort_by_key(|(i, t)| (t.0.len(), *i));
    Ok(Formula {
        response,
        terms: indexed.into_iter().map(|(_, t)| t).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn star_expands_and_orders_like_r() {
        let f = parse("shape ~ species * site").unwrap();
        let l: Vec<String> = f.terms.iter().map(Term::label).collect();
        assert_eq!(l, vec!["species", "site", "species:site"]);
        let f = parse("coords ~ a*b + c").unwrap();
        let l: Vec<String> = f.terms.iter().map(Term::label).collect();
        assert_eq!(l, vec!["a", "b", "c", "a:b"]);
        assert_eq!(f.variables(), vec!["a", "b", "c"]);
    }

    #[test]
    fn bad_formulas_and_unknown_columns_are_errors() {
        assert!(parse("shape species").is_err());
        assert!(parse("shape ~ a + ").is_err());
        assert!(parse("shape ~ sqrt(a)").is_err());
        assert!(parse("shape ~ log(a b)").is_err());
        let f = parse("shape ~ log( csize ) + g").unwrap();
        assert_eq!(f.variables(), vec!["log(csize)", "g"]);
        assert_eq!(transform("log(csize)"), ("csize", Transform::Log));
        assert!(f.check_columns(&["csize".into(), "g".into()]).is_ok());
        let f = parse("shape ~ species * habitat").unwrap();
        let e = f
            .check_columns(&["species".into(), "site".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`habitat`") && e.contains("species, site"),
            "{e}"
        );
    }
}
