use sprs::CsMat;

use super::{diagonal, Preconditioner};
use crate::error::{Error, Result};

/// Diagonal scaling z_i = r_i / a_ii. (With equal masses and constant h, diag(S) is constant
/// and Jacobi changes nothing but the scale.)
#[derive(Clone, Debug)]
pub struct Jacobi {
    inv_diag: Vec<f64>,
}

impl Jacobi {
    /// From the diagonal of `a`; every diagonal entry must be positive.
    pub fn new(a: &CsMat<f64>) -> Result<Self> {
        let d = diagonal(a);
        if let Some(i) = d.iter().position(|&v| !(v > 0.0 && v.is_finite())) {
            return Err(Error::Factorisation(format!(
                "Jacobi: diagonal entry {i} is {}",
                d[i]
            )));
        }
        Ok(Jacobi {
            inv_diag: d.iter().map(|v| 1.0 / v).collect(),
        })
    }
}

impl Preconditioner for Jacobi {
    fn apply(&self, r: &[f64], z: &mut [f64], ncols: usize) {
        for (i, &s) in self.inv_diag.iter().enumerate() {
            for c in 0..ncols {
                z[i * ncols + c] = s * r[i * ncols + c];
            }
        }
    }
    fn name(&self) -> &str {
        "jacobi"
    }
}
