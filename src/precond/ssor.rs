use sprs::CsMat;

use super::{diagonal, Preconditioner};
use crate::error::{Error, Result};

/// Symmetric successive over-relaxation (symmetric Gauss-Seidel for omega = 1):
/// M = (D + w L) D^-1 (D + w U) / (w (2 - w)), symmetric positive definite for an SPD matrix
/// and 0 < w < 2. Applied by a forward and a backward sweep (sequential).
#[derive(Clone, Debug)]
pub struct Ssor {
    a: CsMat<f64>,
    diag: Vec<f64>,
    omega: f64,
}

impl Ssor {
    /// From `a` (CSR, positive diagonal) with relaxation `omega` in (0, 2).
    pub fn new(a: &CsMat<f64>, omega: f64) -> Result<Self> {
        if !(omega > 0.0 && omega < 2.0) {
            return Err(Error::invalid(
                "ssor omega",
                format!("{omega} is outside (0, 2)"),
            ));
        }
        let diag = diagonal(a);
        if let Some(i) = diag.iter().position(|&v| !(v > 0.0 && v.is_finite())) {
            return Err(Error::Factorisation(format!(
                "SSOR: diagonal entry {i} is {}",
                diag[i]
            )));
        }
        Ok(Ssor {
            a: a.to_csr(),
            diag,
            omega,
        })
    }
}

impl Preconditioner for Ssor {
    fn apply(&self, r: &[f64], z: &mut [f64], k: usize) {
        let n = self.diag.len();
        let w = self.omega;
        let indptr = self.a.indptr();
        let indptr = indptr.raw_storage();
        let idx = self.a.indices();
        let val = self.a.data();
        // Forward: (D + w L) y = r, y stored in z.
        for i in 0..n {
            for c in 0..k {
                let mut s = r[i * k + c];
                for p in indptr[i]..indptr[i + 1] {
                    let j = idx[p];
                    if j < i {
                        s -= w * val[p] * z[j * k + c];
                    }
                }
                z[i * k + c] = s / self.diag[i];
            }
        }
        // y <- D y, then backward: (D + w U) z = y, scaled by w (2 - w).
        for i in 0..n {
            for c in 0..k {
                z[i * k + c] *= self.diag[i];
            }
        }
        for i in (0..n).rev() {
            for c in 0..k {
                let mut s = z[i * k + c];
                for p in indptr[i]..indptr[i + 1] {
                    let j = idx[p];
                    if j > i {
                        s -= w * val[p] * z[j * k + c];
                    }
                }
                z[i * k + c] = s / self.diag[i];
            }
        }
        let scale = w * (2.0 - w);
        z.iter_mut().for_each(|v| *v *= scale);
    }
    fn name(&self) -> &str {
        "ssor"
    }
}
