use std::sync::Mutex;

use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, Side};
use rayon::prelude::*;
use sprs::CsMat;

use super::{diagonal, Preconditioner};
use crate::error::{Error, Result};
use crate::par::Par;

/// Block Jacobi: the particles are split into spatially compact blocks, and each diagonal
/// block of the matrix is inverted densely with faer (Cholesky, LU when that fails). An
/// application is one small dense product per block, in parallel.
///
/// With an [`Overlap`] the blocks are first extended by layers of their neighbours in the
/// matrix graph, and the local solutions are added where the extended blocks overlap:
/// symmetric additive Schwarz, M^-1 = sum_b R_b^T A_b^-1 R_b, still symmetric positive
/// definite for an SPD matrix (so CG applies). On sheared particle distributions the
/// near-null modes of the operator are localised on pairs of nearly coincident particles; a
/// pair cut by a block boundary is invisible to plain block Jacobi, and the more particles,
/// the more such pairs. One layer of overlap puts every pair inside some block.
pub struct BlockJacobi {
    blocks: Vec<Vec<usize>>,
    inverses: Vec<Vec<f64>>,
    overlapping: bool,
    par: Par,
    scratch: Mutex<Vec<Vec<f64>>>,
}

impl std::fmt::Debug for BlockJacobi {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "BlockJacobi {{ blocks: {}, overlapping: {} }}",
            self.blocks.len(),
            self.overlapping
        )
    }
}

/// How far the blocks of [`BlockJacobi`] reach beyond their own rows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Overlap {
    /// Layers of matrix neighbours added to each block (0: plain block Jacobi).
    pub layers: usize,
    /// Only strong couplings extend a block: row j joins through row i when
    /// a_ij >= coupling * sqrt(a_ii a_jj). In [0, 1); 0 takes every neighbour. For a
    /// Gaussian kernel with constant h and equal masses the coupling is exp(-r^2 / h^2), so
    /// this is a distance: 0.37 keeps the neighbours within one h.
    pub coupling: f64,
}

impl Overlap {
    /// No overlap: plain block Jacobi.
    pub const NONE: Overlap = Overlap {
        layers: 0,
        coupling: 0.0,
    };
}

impl BlockJacobi {
    /// Inverts the diagonal blocks of `a` given by `blocks` (a partition of 0..N).
    pub fn new(a: &CsMat<f64>, blocks: Vec<Vec<usize>>, par: Par) -> Result<Self> {
        Self::with_overlap(a, blocks, Overlap::NONE, par)
    }

    /// Extends each block of the partition `blocks` by `overlap` and inverts the extended
    /// diagonal blocks of `a` (additive Schwarz). `Overlap::NONE` is [`BlockJacobi::new`],
    /// bit for bit.
    pub fn with_overlap(
        a: &CsMat<f64>,
        blocks: Vec<Vec<usize>>,
        overlap: Overlap,
        par: Par,
    ) -> Result<Self> {
        if !(overlap.coupling >= 0.0 && overlap.coupling < 1.0) {
            return Err(Error::invalid(
                "block overlap coupling",
                format!("{} must lie in [0, 1)", overlap.coupling),
            ));
        }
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
        let overlapping = overlap.layers > 0;
        let blocks = if overlapping {
            extend(&a, blocks, overlap, par)
        } else {
            blocks
        };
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
            overlapping,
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

    /// The rows of each (extended) block.
    pub fn blocks(&self) -> &[Vec<usize>] {
        &self.blocks
    }
}

/// Adds `overlap.layers` layers of strongly coupled matrix neighbours to every block, in a
/// deterministic order (the block's own rows first, then each layer in row order).
fn extend(a: &CsMat<f64>, blocks: Vec<Vec<usize>>, overlap: Overlap, par: Par) -> Vec<Vec<usize>> {
    let diag = diagonal(a);
    let theta = overlap.coupling;
    let grow = |core: Vec<usize>| -> Vec<usize> {
        let mut members: std::collections::HashSet<usize> = core.iter().copied().collect();
        let mut all = core;
        let mut frontier_lo = 0;
        for _ in 0..overlap.layers {
            let frontier_hi = all.len();
            let mut layer = Vec::new();
            for &i in &all[frontier_lo..frontier_hi] {
                let row = a.outer_view(i).expect("row in range");
                for (j, &v) in row.iter() {
                    let strong = theta == 0.0 || v >= theta * (diag[i] * diag[j]).abs().sqrt();
                    if strong && members.insert(j) {
                        layer.push(j);
                    }
                }
            }
            layer.sort_unstable();
            all.extend(layer);
            frontier_lo = frontier_hi;
        }
        all
    };
    match par {
        Par::Seq => blocks.into_iter().map(grow).collect(),
        Par::Rayon => blocks.into_par_iter().map(grow).collect(),
    }
}

impl Preconditioner for BlockJacobi {
    fn apply(&self, r: &[f64], z: &mut [f64], k: usize) {
        // Per block: the gathered input and the output, kept between applications (no
        // allocation per call).
        let mut bufs = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
        if bufs.len() != self.blocks.len()
            || bufs
                .first()
                .is_some_and(|b| b.len() != 2 * self.blocks[0].len() * k)
        {
            *bufs = self
                .blocks
                .iter()
                .map(|b| vec![0.0; 2 * b.len() * k])
                .collect();
        }
        let body = |(b, buf): (usize, &mut Vec<f64>)| {
            let idx = &self.blocks[b];
            let inv = &self.inverses[b];
            let m = idx.len();
            let (local, out) = buf.split_at_mut(m * k);
            for (lj, &j) in idx.iter().enumerate() {
                local[lj * k..(lj + 1) * k].copy_from_slice(&r[j * k..(j + 1) * k]);
            }
            for li in 0..m {
                let row = &inv[li * m..(li + 1) * m];
                let o = &mut out[li * k..(li + 1) * k];
                o.fill(0.0);
                for (lj, &w) in row.iter().enumerate() {
                    for c in 0..k {
                        o[c] += w * local[lj * k + c];
                    }
                }
            }
        };
        match self.par {
            Par::Seq => bufs.iter_mut().enumerate().for_each(body),
            Par::Rayon => bufs.par_iter_mut().enumerate().for_each(body),
        }
        // The scatter runs in block order: the same sums for any thread count.
        if self.overlapping {
            z.fill(0.0);
            for (idx, buf) in self.blocks.iter().zip(bufs.iter()) {
                let out = &buf[idx.len() * k..];
                for (li, &i) in idx.iter().enumerate() {
                    for c in 0..k {
                        z[i * k + c] += out[li * k + c];
                    }
                }
            }
        } else {
            for (idx, buf) in self.blocks.iter().zip(bufs.iter()) {
                let out = &buf[idx.len() * k..];
                for (li, &i) in idx.iter().enumerate() {
                    z[i * k..(i + 1) * k].copy_from_slice(&out[li * k..(li + 1) * k]);
                }
            }
        }
    }
    fn name(&self) -> &str {
        "block-jacobi"
    }
}
