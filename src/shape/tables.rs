//! The output-contract tables of the shape stage (ARCHITECTURE.md, "Output
//! contract"): `centroid_size`, `procrustes_coords`, `pca_eigenvalues`,
//! `pc_scores`, `anova` (and `allometry` in the same layout), `pairwise`,
//! `disparity` and `disparity_pairwise`, built as [`Table`]s (long format).

use super::Config;
use super::anova::AnovaRow;
use super::pairwise::{Disparity, PairwiseRow};
use super::pca::Pca;
use crate::report::table::Table;

/// `centroid_size.csv`: subject, centroid_size (input units).
pub fn centroid_size(subjects: &[String], cs: &[f64]) -> Table {
    Table::new("centroid_size")
        .with("subject", subjects.to_vec())
        .with("centroid_size", cs.to_vec())
}

/// `procrustes_coords.csv`: subject, point (1-based), x, y, z (empty in 2-D).
pub fn procrustes_coords(subjects: &[String], coords: &[Config]) -> Table {
    let mut subject = Vec::new();
    let mut point = Vec::new();
    let (mut x, mut y, mut z) = (Vec::new(), Vec::new(), Vec::new());
    for (s, c) in subjects.iter().zip(coords) {
        for i in 0..c.nrows() {
            subject.push(s.clone());
            point.push(i + 1);
            x.push(Some(c[(i, 0)]));
            y.push(Some(c[(i, 1)]));
            z.push((c.ncols() == 3).then(|| c[(i, 2)]));
        }
    }
    Table::new("procrustes_coords")
        .with("subject", subject)
        .with("point", point)
        .with("x", x)
        .with("y", y)
        .with("z", z)
}

/// `pca_eigenvalues.csv`: pc (1-based), eigenvalue (denominator n − 1),
/// proportion (fraction).
pub fn pca_eigenvalues(pca: &Pca) -> Table {
    Table::new("pca_eigenvalues")
        .with("pc", (1..=pca.components()).collect::<Vec<usize>>())
        .with("eigenvalue", pca.eigenvalues.clone())
        .with("proportion", pca.proportions.clone())
}

/// `pc_scores.csv`: subject, pc, score (long).
pub fn pc_scores(subjects: &[String], pca: &Pca) -> Table {
    let mut subject = Vec::new();
    let mut pc = Vec::new();
    let mut score = Vec::new();
    for (i, s) in subjects.iter().enumerate() {
        for j in 0..pca.components() {
            subject.push(s.clone());
            pc.push(j + 1);
            score.push(pca.scores[(i, j)]);
        }
    }
    Table::new("pc_scores")
        .with("subject", subject)
        .with("pc", pc)
        .with("score", score)
}

/// `anova.csv`: term, df, ss, ms, rsq, f, z, p (z and p by RRPP, empty
/// without permutations and for `Residuals` / `Total`).
pub fn anova(rows: &[AnovaRow]) -> Table {
    Table::new("anova")
        .with(
            "term",
            rows.iter().map(|r| r.term.clone()).collect::<Vec<_>>(),
        )
        .with("df", rows.iter().map(|r| r.df).collect::<Vec<_>>())
        .with("ss", rows.iter().map(|r| r.ss).collect::<Vec<_>>())
        .with("ms", rows.iter().map(|r| r.ms).collect::<Vec<_>>())
        .with("rsq", rows.iter().map(|r| r.rsq).collect::<Vec<_>>())
        .with("f", rows.iter().map(|r| r.f).collect::<Vec<_>>())
        .with("z", rows.iter().map(|r| r.z).collect::<Vec<_>>())
        .with("p", rows.iter().map(|r| r.p).collect::<Vec<_>>())
}

/// `pairwise.csv`: group_a, group_b, distance (Procrustes units), z, p.
pub fn pairwise(rows: &[PairwiseRow]) -> Table {
    Table::new("pairwise")
        .with(
            "group_a",
            rows.iter().map(|r| r.group_a.clone()).collect::<Vec<_>>(),
        )
        .with(
            "group_b",
            rows.iter().map(|r| r.group_b.clone()).collect::<Vec<_>>(),
        )
        .with(
            "distance",
            rows.iter().map(|r| r.distance).collect::<Vec<_>>(),
        )
        .with("z", rows.iter().map(|r| r.z).collect::<Vec<_>>())
        .with("p", rows.iter().map(|r| r.p).collect::<Vec<_>>())
}

/// `disparity.csv` (group, n, procrustes_variance) and
/// `disparity_pairwise.csv` (group_a, group_b, difference, p).
pub fn disparity(d: &Disparity) -> [Table; 2] {
    [
        Table::new("disparity")
            .with(
                "group",
                d.groups.iter().map(|g| g.group.clone()).collect::<Vec<_>>(),
            )
            .with("n", d.groups.iter().map(|g| g.n).collect::<Vec<_>>())
            .with(
                "procrustes_variance",
                d.groups
                    .iter()
                    .map(|g| g.procrustes_variance)
                    .collect::<Vec<_>>(),
            ),
        Table::new("disparity_pairwise")
            .with(
                "group_a",
                d.pairs
                    .iter()
                    .map(|r| r.group_a.clone())
                    .collect::<Vec<_>>(),
            )
            .with(
                "group_b",
                d.pairs
                    .iter()
                    .map(|r| r.group_b.clone())
                    .collect::<Vec<_>>(),
            )
            .with(
                "difference",
                d.pairs.iter().map(|r| r.difference).collect::<Vec<_>>(),
            )
            .with("p", d.pairs.iter().map(|r| r.p).collect::<Vec<_>>()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_have_the_contract_columns() {
        let c = vec![Config::zeros(2, 2)];
        let t = procrustes_coords(&["a".into()], &c);
        assert_eq!(t.column_names(), vec!["subject", "point", "x", "y", "z"]);
        assert_eq!(t.rows(), 2);
        assert_eq!(
            centroid_size(&["a".into()], &[1.0]).column_names(),
            vec!["subject", "centroid_size"]
        );
    }
}
