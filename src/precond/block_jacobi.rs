use std::sync::Mutex;

use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, Side};
use rayon::prelude::*;
use sprs::CsMat;

use super::Preconditioner;
use crate::error::{Error, Result};
use crate::par::Par;

/// Block Jacobi: the particles are split into spatially compact blocks, and each diagonal
/// block of the matrix is inverted densely with faer (Cholesky, LU when that fails). An
/// application is one small dense product per block, in parallel.
pub struct BlockJacobi {
    blocks: Vec<Vec<usize>>,
    inverses: Vec<Vec<f64>>,
    par: Par,
    scratch: Mutex<Vec<Vec<f64>>>,
}

impl std::fmt::Debug for BlockJacobi {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "BlockJacobi {{ blocks: {} }}", self.blocks.len())
    }
}

impl BlockJacobi {
    /// Inverts the diagonal blocks of `a` given by `blocks` (a partition of 0..N).
    pub fn new(a: &CsMat<f64>, blocks: Vec<Vec<usize>>, par: Par) -> Result<Self> {
        let a = a.to_csr();
        let n = a.rows();
        let mut seen = vec![false; n];
        for &i in blocks.iter().flatten() {
            if i >= n || std::mem::replace(&mut seen[i], true) {
                return Err(Error::invalid("blocks", "must partition 0..N"));
            }
        }
        if seen.iter().any(|s| !s) {
            return Err(Error::invalid("blocks", "must cover every row"));
        }
        let invert = |b: &Vec<usize>| -> Result<Vec<f64>> {
            let m = b.len();
            let mut dense = Mat::<f64>::zeros(m, m);
            for (li, &i) in b.iter().enumerate() {
                let row = a.outer_view(i).expect("row in range");
                for (lj, &j) in b.iter().enumerate() {
                    if let Some(&v) = row.get(j) {
                        dense[(li, lj)] = v;
                    }
                }
            }
            let inv = match dense.llt(Side::Lower) {
                Ok(llt) => llt.inverse(),
                Err(_) => dense.partial_piv_lu().inverse(),
            };
            let mut out = vec![0.0; m * m];
            for li in 0..m {
                for lj in 0..m {
                    out[li * m + lj] = inv[(li, lj)];
                }
            }
            if out.iter().any(|v| !v.is_finite()) {
                return Err(Error::Factorisation(
                    "block Jacobi: a singular block".into(),
                ));
            }
            Ok(out)
        };
        let inverses: Vec<Vec<f64>> = match par {
            Par::Seq => blocks.iter().map(invert).collect::<Result<_>>()?,
            Par::Rayon => blocks.par_iter().map(invert).collect::<Result<_>>()?,
        };
        Ok(BlockJacobi {
            blocks,
            inverses,
            par,
            scratch: Mutex::new(Vec::new()),
        })
    }

    /// Consecutive blocks of `size` indices (for when no positions are at hand).
    pub fn index_blocks(n: usize, size: usize) -> Vec<Vec<usize>> {
        let size = size.max(1);
        (0..n)
            .step_by(size)
            .map(|lo| (lo..(lo + size).min(n)).collect())
            .collect()
    }

    /// Number of blocks.
    pub fn num_blocks(&self) -> usize {
        self.blocks.len()
    }
}

impl Preconditioner for BlockJacobi {
    fn apply(&self, r: &[f64], z: &mut [f64], k: usize) {
        // One output buffer per block, kept between applications (no allocation per call).
        let mut bufs = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
        if bufs.len() != self.blocks.len()
            || bufs
                .first()
                .is_some_and(|b| b.len() != self.blocks[0].len() * k)
        {
            *bufs = self.blocks.iter().map(|b| vec![0.0; b.len() * k]).collect();
        }
        let body = |(b, out): (usize, &mut Vec<f64>)| {
            let idx = &self.blocks[b];
            let inv = &self.inverses[b];
            let m = idx.len();
            for li in 0..m {
                for c in 0..k {
                    let mut s = 0.0;
                    for (lj, &j) in idx.iter().enumerate() {
                        s += inv[li * m + lj] * r[j * k + c];
                    }
                    out[li * k + c] = s;
                }
            }
        };
        match self.par {
            Par::Seq => bufs.iter_mut().enumerate().for_each(body),
            Par::Rayon => bufs.par_iter_mut().enumerate().for_each(body),
        }
        for (idx, out) in self.blocks.iter().zip(bufs.iter()) {
            for (li, &i) in idx.iter().enumerate() {
                z[i * k..(i + 1) * k].copy_from_slice(&out[li * k..(li + 1) * k]);
            }
        }
    }
    fn name(&self) -> &str {
        "block-jacobi"
    }
}
