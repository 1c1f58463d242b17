use std::sync::Mutex;

use faer::{Mat, Side};

use super::Preconditioner;
use crate::error::{Error, Result};
use crate::operator::LinearOperator;

/// A Chebyshev polynomial preconditioner: `degree` steps of Jacobi-scaled Chebyshev iteration
/// on Op z = r from z = 0, i.e. z = p(D^-1 Op) D^-1 r. It needs only operator applications.
///
/// The interval [a, b] comes from a few Lanczos steps on D^-1/2 Op D^-1/2: b is the largest
/// Ritz value times a safety factor (capped by the Gershgorin bound, valid since the operator's
/// entries are non-negative), a the smallest Ritz value. For an SPD operator the polynomial is
/// positive on (0, b], so the preconditioner is SPD as long as b bounds the spectrum.
pub struct Chebyshev {
    op: Box<dyn LinearOperator + Send>,
    inv_diag: Vec<f64>,
    degree: usize,
    lo: f64,
    hi: f64,
    scratch: Mutex<[Vec<f64>; 3]>,
}

impl std::fmt::Debug for Chebyshev {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Chebyshev {{ degree: {}, interval: [{}, {}] }}",
            self.degree, self.lo, self.hi
        )
    }
}

/// Lanczos steps for the interval estimate.
const LANCZOS_STEPS: usize = 20;
/// Safety factor on the largest Ritz value (a Ritz value bounds lambda_max from below).
const SAFETY: f64 = 1.1;

impl Chebyshev {
    /// Builds the polynomial for `op` with diagonal `diag` (positive).
    pub fn new(op: Box<dyn LinearOperator + Send>, diag: Vec<f64>, degree: usize) -> Result<Self> {
        let n = op.nrows();
        if degree == 0 {
            return Err(Error::invalid("chebyshev degree", "must be at least 1"));
        }
        if diag.len() != n || diag.iter().any(|&d| !(d > 0.0 && d.is_finite())) {
            return Err(Error::Factorisation(
                "Chebyshev: the diagonal must be positive".into(),
            ));
        }
        let inv_diag: Vec<f64> = diag.iter().map(|d| 1.0 / d).collect();
        let isq: Vec<f64> = inv_diag.iter().map(|d| d.sqrt()).collect();
        // Gershgorin: max row sum of D^-1 Op for a non-negative operator, one application.
        let mut y = vec![0.0; n];
        op.apply(&vec![1.0; n], &mut y, 1);
        let gersh = y
            .iter()
            .zip(&inv_diag)
            .map(|(a, b)| a * b)
            .fold(0.0, f64::max);
        // Lanczos on B = D^-1/2 Op D^-1/2 from a fixed, deterministic start vector.
        let steps = LANCZOS_STEPS.min(n);
        let mut q: Vec<f64> = (0..n)
            .map(|i| 1.0 + 0.5 * ((i * 7919) % 13) as f64 / 13.0)
            .collect();
        let nq = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        q.iter_mut().for_each(|v| *v /= nq);
        let mut q_prev = vec![0.0; n];
        let (mut alphas, mut betas) = (Vec::new(), Vec::new());
        let mut tmp = vec![0.0; n];
        let mut beta_prev = 0.0;
        for _ in 0..steps {
            for i in 0..n {
                tmp[i] = q[i] * isq[i];
            }
            op.apply(&tmp, &mut y, 1);
            let mut w: Vec<f64> = (0..n)
                .map(|i| y[i] * isq[i] - beta_prev * q_prev[i])
                .collect();
            let a: f64 = w.iter().zip(&q).map(|(a, b)| a * b).sum();
            w.iter_mut().zip(&q).for_each(|(wi, qi)| *wi -= a * qi);
            alphas.push(a);
            let b = w.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !(b > 1e-12 * a.abs()) {
                break;
            }
            betas.push(b);
            q_prev = std::mem::replace(&mut q, w.iter().map(|v| v / b).collect());
            beta_prev = b;
        }
        let k = alphas.len();
        let t = Mat::<f64>::from_fn(k, k, |i, j| {
            if i == j {
                alphas[i]
            } else if i + 1 == j || j + 1 == i {
                betas[i.min(j)]
            } else {
                0.0
            }
        });
        let ritz = t
            .self_adjoint_eigenvalues(Side::Lower)
            .map_err(|e| Error::Factorisation(format!("Chebyshev Lanczos: {e:?}")))?;
        let (rmin, rmax) = ritz
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        if !(rmin > 0.0 && rmax.is_finite()) {
            return Err(Error::Factorisation(format!(
                "Chebyshev: the operator does not look positive definite (Ritz values in [{rmin:e}, {rmax:e}])"
            )));
        }
        let hi = (SAFETY * rmax).min(gersh.max(rmax));
        let lo = rmin.min(hi / 2.0);
        Ok(Chebyshev {
            op,
            inv_diag,
            degree,
            lo,
            hi,
            scratch: Mutex::new([Vec::new(), Vec::new(), Vec::new()]),
        })
    }

    /// The interval [a, b] the polynomial is built for.
    pub fn interval(&self) -> (f64, f64) {
        (self.lo, self.hi)
    }
}

impl Preconditioner for Chebyshev {
    fn apply(&self, r: &[f64], z: &mut [f64], k: usize) {
        let mut guard = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
        let [res, d, tmp] = &mut *guard;
        for v in [&mut *res, &mut *d, &mut *tmp] {
            if v.len() != r.len() {
                v.resize(r.len(), 0.0);
            }
        }
        let theta = 0.5 * (self.hi + self.lo);
        let delta = 0.5 * (self.hi - self.lo);
        let sigma = theta / delta;
        let mut rho_old = 1.0 / sigma;
        for (idx, (di, zi)) in d.iter_mut().zip(z.iter_mut()).enumerate() {
            *di = self.inv_diag[idx / k] * r[idx] / theta;
            *zi = *di;
        }
        for _ in 1..self.degree {
            self.op.apply(z, tmp, k);
            let rho = 1.0 / (2.0 * sigma - rho_old);
            for idx in 0..r.len() {
                let s = self.inv_diag[idx / k] * (r[idx] - tmp[idx]);
                d[idx] = rho * rho_old * d[idx] + 2.0 * rho / delta * s;
                z[idx] += d[idx];
            }
            rho_old = rho;
        }
        let _ = res;
    }
    fn name(&self) -> &str {
        "chebyshev"
    }
}
