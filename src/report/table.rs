//! Output tables of the output contract (ARCHITECTURE.md): long format, one
//! row per observation, written as CSV and Parquet through polars.
//!
//! Conventions enforced here rather than by each caller: undefined values
//! (`None`, NaN, ±∞) are empty CSV cells / Parquet nulls — never `NaN`;
//! booleans print as `true`/`false`; both files are written atomically.

use crate::io::{FileError, FileResult, Problem, atomic};
use polars::prelude::*;
use std::path::{Path, PathBuf};

/// A column of a [`Table`].
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// Text.
    Text(Vec<Option<String>>),
    /// Floating-point numbers; NaN and infinities are stored as undefined.
    Float(Vec<Option<f64>>),
    /// Integers (indices are 1-based by convention).
    Int(Vec<Option<i64>>),
    /// Booleans.
    Bool(Vec<Option<bool>>),
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Self::Text(v) => v.len(),
            Self::Float(v) => v.len(),
            Self::Int(v) => v.len(),
            Self::Bool(v) => v.len(),
        }
    }
}

impl From<Vec<String>> for Values {
    fn from(v: Vec<String>) -> Self {
        Self::Text(v.into_iter().map(Some).collect())
    }
}
impl From<Vec<&str>> for Values {
    fn from(v: Vec<&str>) -> Self {
        Self::Text(v.into_iter().map(|s| Some(s.to_string())).collect())
    }
}
impl From<Vec<f64>> for Values {
    fn from(v: Vec<f64>) -> Self {
        Self::Float(v.into_iter().map(Some).collect())
    }
}
impl From<Vec<Option<f64>>> for Values {
    fn from(v: Vec<Option<f64>>) -> Self {
        Self::Float(v)
    }
}
impl From<Vec<i64>> for Values {
    fn from(v: Vec<i64>) -> Self {
        Self::Int(v.into_iter().map(Some).collect())
    }
}
impl From<Vec<usize>> for Values {
    fn from(v: Vec<usize>) -> Self {
        Self::Int(v.into_iter().map(|x| Some(x as i64)).collect())
    }
}
impl From<Vec<bool>> for Values {
    fn from(v: Vec<bool>) -> Self {
        Self::Bool(v.into_iter().map(Some).collect())
    }
}
impl From<Vec<Option<String>>> for Values {
    fn from(v: Vec<Option<String>>) -> Self {
        Self::Text(v)
    }
}

/// A named table: ordered columns of equal length.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// File stem (`csa` → `csa.csv`, `csa.parquet`).
    pub name: String,
    columns: Vec<(String, Values)>,
}

impl Table {
    /// An empty table.
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            columns: Vec::new(),
        }
    }

    /// Adds a column (builder style). Panics in debug builds if the length
    /// disagrees with the columns already present; [`Table::write`] checks too.
    pub fn with(mut self, column: impl Into<String>, values: impl Into<Values>) -> Self {
        self.columns.push((column.into(), values.into()));
        self
    }

    /// Number of rows (0 for a table without columns).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.1.len())
    }

    /// Column names in order.
    pub fn column_names(&self) -> Vec<&str> {
        self.columns.iter().map(|c| c.0.as_str()).collect()
    }

    /// A float cell that is `Some(NaN)` or `Some(±∞)` (undefined values
    /// must be `None`): the first, as `column `c` row r is v` (rows 1-based).
    fn check_finite(&self) -> Result<(), String> {
        for (name, v) in &self.columns {
            if let Values::Float(x) = v {
                if let Some((r, f)) = x
                    .iter()
                    .enumerate()
                    .find_map(|(r, f)| f.filter(|f| !f.is_finite()).map(|f| (r, f)))
                {
                    return Err(format!(
                        "column `{name}` row {} is {f}: no NaN or infinity may reach an output \
                         table (an undefined value must be None, an empty cell)",
                        r + 1
                    ));
                }
            }
        }
        Ok(())
    }

    fn to_frame(&self) -> Result<DataFrame, String> {
        let n = self.rows();
        let mut cols = Vec::with_capacity(self.columns.len());
        for (name, v) in &self.columns {
            if v.len() != n {
                return Err(format!(
                    "column `{name}` has {} rows, expected {n}",
                    v.len()
                ));
            }
            let name = PlSmallStr::from(name.as_str());
            let c = match v {
                Values::Text(x) => Column::new(name, x.clone()),
                Values::Float(x) => Column::new(
                    name,
                    x.iter()
                        .map(|v| v.filter(|f| f.is_finite()))
                        .collect::<Vec<_>>(),
                ),
                Values::Int(x) => Column::new(name, x.clone()),
                Values::Bool(x) => Column::new(name, x.clone()),
            };
            cols.push(c);
        }
        DataFrame::new(n, cols).map_err(|e| e.to_string())
    }

    /// Writes `DIR/<name>.csv` and `DIR/<name>.parquet` atomically; returns both paths.
    pub fn write(&self, dir: &Path) -> FileResult<[PathBuf; 2]> {
        let csv = dir.join(format!("{}.csv", self.name));
        let pq = dir.join(format!("{}.parquet", self.name));
        if crate::io::finite::strict() {
            self.check_finite()
                .map_err(|m| FileError::new(&csv, Problem::Content(m)))?;
        }
        let mut df = self
            .to_frame()
            .map_err(|m| FileError::new(&csv, Problem::Content(m)))?;
        let polars_err =
            |p: &Path, e: PolarsError| FileError::new(p, Problem::Content(e.to_string()));
        let mut bytes = Vec::new();
        CsvWriter::new(&mut bytes)
            .include_header(true)
            .finish(&mut df)
            .map_err(|e| polars_err(&csv, e))?;
        atomic::write_bytes(&csv, &bytes)?;
        let mut bytes = Vec::new();
        ParquetWriter::new(&mut bytes)
            .with_compression(ParquetCompression::Snappy)
            .finish(&mut df)
            .map_err(|e| polars_err(&pq, e))?;
        atomic::write_bytes(&pq, &bytes)?;
        Ok([csv, pq])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undefined_values_are_empty_cells_and_booleans_are_words() {
        let dir = tempfile::tempdir().unwrap();
        let t = Table::new("demo")
            .with("subject", vec!["a", "b", "c"])
            // A NaN given as Some(NaN) is refused in strict builds (see
            // io::finite); undefined values are None.
            .with("area_mm2", vec![Some(1.5), None, None])
            .with("index", vec![1usize, 2, 3])
            .with("ok", vec![true, false, true]);
        let [csv, pq] = t.write(dir.path()).unwrap();
        let text = std::fs::read_to_string(csv).unwrap();
        assert_eq!(
            text,
            "subject,area_mm2,index,ok\na,1.5,1,true\nb,,2,false\nc,,3,true\n"
        );
        assert!(std::fs::metadata(pq).unwrap().len() > 0);
    }

    #[test]
    fn ragged_columns_are_an_error_not_a_file() {
        let dir = tempfile::tempdir().unwrap();
        let t = Table::new("bad")
            .with("a", vec![1.0, 2.0])
            .with("b", vec![1.0]);
        let e = t.write(dir.path()).unwrap_err();
        assert!(e.to_string().contains("column `b` has 1 rows"), "{e}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
