//! Numerical safety of outputs: no NaN or infinity may reach a table or a
//! mesh. The writers call these checks on every write; they are *strict*
//! (a non-finite value is an error or a panic naming where it is) in debug
//! builds, in the library's unit tests, and whenever the environment
//! variable `RHINOMORPH_CHECK_FINITE` is set (the integration tests that run
//! the whole pipeline set it); otherwise a table's undefined value is still
//! written as an empty cell (the output contract) and a mesh is written as
//! it is.

/// Whether the checks are strict (see the module docs).
pub fn strict() -> bool {
    cfg!(any(debug_assertions, test)) || std::env::var_os("RHINOMORPH_CHECK_FINITE").is_some()
}

/// The first non-finite coordinate of `points`: (point index, axis, value).
pub fn first_non_finite(points: &[[f64; 3]]) -> Option<(usize, usize, f64)> {
    points
        .iter()
        .enumerate()
        .find_map(|(i, p)| p.iter().position(|v| !v.is_finite()).map(|a| (i, a, p[a])))
}

/// Panics, when strict, if a mesh about to be written has a non-finite vertex
/// (`what` names the writer): a mesh writer has no error to return, and such
/// a vertex is always a bug upstream.
pub fn check_mesh(what: &str, vertices: &[[f64; 3]]) {
    if strict() {
        if let Some((i, a, v)) = first_non_finite(vertices) {
            panic!(
                "{what}: vertex {i} has a non-finite coordinate {} = {v} (no NaN or infinity may reach an output mesh)",
                ["x", "y", "z"][a]
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_first_bad_coordinate() {
        let p = [[0.0, 1.0, 2.0], [3.0, f64::INFINITY, f64::NAN]];
        assert_eq!(first_non_finite(&p), Some((1, 1, f64::INFINITY)));
        assert_eq!(first_non_finite(&p[..1]), None);
    }

    #[test]
    #[should_panic(expected = "binary STL: vertex 1 has a non-finite coordinate z = NaN")]
    fn mesh_writers_refuse_nan_in_test_builds() {
        let v = [[0.0, 0.0, 0.0], [1.0, 0.0, f64::NAN], [0.0, 1.0, 0.0]];
        let _ = super::super::mesh::stl::encode_binary(&v, &[[0, 1, 2]]);
    }

    #[test]
    fn tables_refuse_nan_in_test_builds() {
        let dir = tempfile::tempdir().unwrap();
        let t = crate::report::table::Table::new("t")
            .with("a", vec![1.0, f64::NAN])
            .with("b", vec![Some(1.0), None]);
        let e = t.write(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("t.csv") && e.contains("column `a` row 2 is NaN"),
            "{e}"
        );
        assert!(!dir.path().join("t.csv").exists());
        // Undefined values given as None are fine (empty cells).
        let ok = crate::report::table::Table::new("u").with("b", vec![Some(1.0), None]);
        ok.write(dir.path()).unwrap();
        let text = std::fs::read_to_string(dir.path().join("u.csv")).unwrap();
        assert_eq!(text.lines().collect::<Vec<_>>(), ["b", "1.0", ""]);
    }
}
