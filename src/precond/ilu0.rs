use sprs::CsMat;

use super::Preconditioner;
use crate::error::{Error, Result};

/// Incomplete LU with zero fill on the pattern of A (IKJ variant), for the nonsymmetric
/// methods (GMRES, BiCGSTAB) on A itself. L is unit lower triangular.
#[derive(Clone, Debug)]
pub struct Ilu0 {
    offsets: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    diag: Vec<usize>,
}

impl Ilu0 {
    /// Factorises the square CSR matrix `a`; every row needs a diagonal entry.
    pub fn new(a: &CsMat<f64>) -> Result<Self> {
        let a = a.to_csr();
        let n = a.rows();
        let mut offsets = vec![0usize; n + 1];
        let mut cols = Vec::with_capacity(a.nnz());
        let mut vals = Vec::with_capacity(a.nnz());
        let mut diag = vec![usize::MAX; n];
        for (i, row) in a.outer_iterator().enumerate() {
            let mut e: Vec<(usize, f64)> = row.iter().map(|(j, &v)| (j, v)).collect();
            e.sort_unstable_by_key(|x| x.0);
            for (j, v) in e {
                if j == i {
                    diag[i] = cols.len();
                }
                cols.push(j);
                vals.push(v);
            }
            offsets[i + 1] = cols.len();
            if diag[i] == usize::MAX {
                return Err(Error::Factorisation(format!(
                    "ILU(0): row {i} has no diagonal"
                )));
            }
        }
        let mut pos = vec![usize::MAX; n];
        for i in 0..n {
            let (lo, hi) = (offsets[i], offsets[i + 1]);
            for p in lo..hi {
                pos[cols[p]] = p;
            }
            for p in lo..diag[i] {
                let k = cols[p];
                let lik = vals[p] / vals[diag[k]];
                vals[p] = lik;
                for q in diag[k] + 1..offsets[k + 1] {
                    let at = pos[cols[q]];
                    if at != usize::MAX {
                        vals[at] -= lik * vals[q];
                    }
                }
            }
            for p in lo..hi {
                pos[cols[p]] = usize::MAX;
            }
            let d = vals[diag[i]];
            if d == 0.0 || !d.is_finite() {
                return Err(Error::Factorisation(format!("ILU(0): pivot {i} is {d}")));
            }
        }
        Ok(Ilu0 {
            offsets,
            cols,
            vals,
            diag,
        })
    }
}

impl Preconditioner for Ilu0 {
    fn apply(&self, r: &[f64], z: &mut [f64], k: usize) {
        let n = self.diag.len();
        for i in 0..n {
            for c in 0..k {
                let mut s = r[i * k + c];
                for p in self.offsets[i]..self.diag[i] {
                    s -= self.vals[p] * z[self.cols[p] * k + c];
                }
                z[i * k + c] = s;
            }
        }
        for i in (0..n).rev() {
            for c in 0..k {
                let mut s = z[i * k + c];
                for p in self.diag[i] + 1..self.offsets[i + 1] {
                    s -= self.vals[p] * z[self.cols[p] * k + c];
                }
                z[i * k + c] = s / self.vals[self.diag[i]];
            }
        }
    }
    fn name(&self) -> &str {
        "ilu0"
    }
}
