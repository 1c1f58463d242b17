use std::fmt::Write as _;
use std::path::Path;

use super::fmt_f64;
use crate::error::{Error, Result};

/// A numeric table: a header and rows of floats (integer columns such as `id` are stored as
/// floats too and written without a fraction).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CsvTable {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, each as long as the header.
    pub rows: Vec<Vec<f64>>,
}

impl CsvTable {
    /// The index of a column by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// One column's values.
    pub fn values(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.column(name)?;
        Some(self.rows.iter().map(|r| r[c]).collect())
    }
}

/// Writes a table; the first column is written as an integer when it is called `id`.
pub fn write_csv(path: &Path, table: &CsvTable) -> Result<()> {
    let mut s = String::new();
    s.push_str(&table.header.join(","));
    s.push('\n');
    let id_first = table.header.first().is_some_and(|h| h == "id");
    for row in &table.rows {
        for (k, v) in row.iter().enumerate() {
            if k > 0 {
                s.push(',');
            }
            if k == 0 && id_first {
                let _ = write!(s, "{}", *v as u64);
            } else {
                s.push_str(&fmt_f64(*v));
            }
        }
        s.push('\n');
    }
    std::fs::write(path, s).map_err(|e| Error::io(path, e))
}

/// Reads a table written by [`write_csv`].
pub fn read_csv(path: &Path) -> Result<CsvTable> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .ok_or_else(|| Error::Parse {
            path: path.into(),
            reason: "empty file".into(),
        })?
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let mut rows = Vec::new();
    for (k, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let row: Vec<f64> = line
            .split(',')
            .map(|w| w.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| Error::Parse {
                path: path.into(),
                reason: format!("line {}: {e}", k + 2),
            })?;
        if row.len() != header.len() {
            return Err(Error::Parse {
                path: path.into(),
                reason: format!("line {} has {} fields, header {}", k + 2, row.len(), header.len()),
            });
        }
        rows.push(row);
    }
    Ok(CsvTable { header, rows })
}
