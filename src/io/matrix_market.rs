use std::fmt::Write as _;
use std::path::Path;

use sprs::{CsMat, TriMat};

use super::fmt_f64;
use crate::error::{Error, Result};

/// Writes a sparse matrix as a Matrix Market coordinate file (`real general`, 1-based,
/// shortest round-trip digits), readable by `scipy.io.mmread`.
pub fn write_matrix_market(path: &Path, matrix: &CsMat<f64>) -> Result<()> {
    let mut s = String::with_capacity(matrix.nnz() * 40 + 100);
    s.push_str("%%MatrixMarket matrix coordinate real general\n");
    s.push_str("% written by lmc-sph\n");
    let _ = writeln!(s, "{} {} {}", matrix.rows(), matrix.cols(), matrix.nnz());
    for (v, (i, j)) in matrix.iter() {
        // sprs's iterator yields (row, col) for both storage orders.
        let _ = writeln!(s, "{} {} {}", i + 1, j + 1, fmt_f64(*v));
    }
    std::fs::write(path, s).map_err(|e| Error::io(path, e))
}

/// Reads a `coordinate real general` (or `symmetric`) Matrix Market file into CSR.
pub fn read_matrix_market(path: &Path) -> Result<CsMat<f64>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let bad = |reason: String| Error::Parse {
        path: path.into(),
        reason,
    };
    let mut lines = text.lines();
    let header = lines.next().ok_or_else(|| bad("empty file".into()))?;
    let h: Vec<String> = header.split_whitespace().map(|w| w.to_lowercase()).collect();
    if h.len() < 5 || h[0] != "%%matrixmarket" || h[2] != "coordinate" || h[3] != "real" {
        return Err(bad(format!("unsupported header '{header}'")));
    }
    let symmetric = match h[4].as_str() {
        "general" => false,
        "symmetric" => true,
        other => return Err(bad(format!("unsupported symmetry '{other}'"))),
    };
    let mut body = lines.filter(|l| !l.starts_with('%') && !l.trim().is_empty());
    let size = body.next().ok_or_else(|| bad("missing size line".into()))?;
    let dims: Vec<usize> = size
        .split_whitespace()
        .map(|w| w.parse().map_err(|_| bad(format!("bad size line '{size}'"))))
        .collect::<Result<_>>()?;
    if dims.len() != 3 {
        return Err(bad(format!("bad size line '{size}'")));
    }
    let mut tri = TriMat::new((dims[0], dims[1]));
    for line in body {
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() != 3 {
            return Err(bad(format!("bad entry '{line}'")));
        }
        let parse_idx = |s: &str, n: usize| -> Result<usize> {
            match s.parse::<usize>() {
                Ok(k) if (1..=n).contains(&k) => Ok(k - 1),
                _ => Err(bad(format!("bad index in '{line}'"))),
            }
        };
        let i = parse_idx(w[0], dims[0])?;
        let j = parse_idx(w[1], dims[1])?;
        let v: f64 = w[2].parse().map_err(|_| bad(format!("bad value in '{line}'")))?;
        tri.add_triplet(i, j, v);
        if symmetric && i != j {
            tri.add_triplet(j, i, v);
        }
    }
    Ok(tri.to_csr())
}
