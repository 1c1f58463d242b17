//! Block-vector kernels for the Krylov methods: column-wise dot products with deterministic,
//! allocation-free reductions, and element-wise updates with per-column coefficients.
//!
//! A block is N rows of `ncols` entries, row-major. Reductions sum fixed chunks of rows in
//! order into a scratch buffer owned by the workspace, then sum the chunks in order: the same
//! bits for any thread count, and no allocation per call.

use rayon::prelude::*;

use crate::par::Par;

/// Rows per reduction chunk (fixed: it defines the summation order).
const CHUNK_ROWS: usize = 2048;

/// Scratch for deterministic column-wise reductions.
#[derive(Clone, Debug)]
pub(crate) struct Reducer {
    partials: Vec<f64>,
    ncols: usize,
    par: Par,
}

impl Reducer {
    pub(crate) fn new(n: usize, ncols: usize, par: Par) -> Self {
        Reducer {
            partials: vec![0.0; n.div_ceil(CHUNK_ROWS).max(1) * ncols],
            ncols,
            par,
        }
    }

    /// `out[c] = sum_i w_i^2 x[i, c] y[i, c]` (w = 1 when `None`).
    pub(crate) fn dot(&mut self, x: &[f64], y: &[f64], w: Option<&[f64]>, out: &mut [f64]) {
        let k = self.ncols;
        debug_assert_eq!(x.len(), y.len());
        let chunk = |(ci, part): (usize, &mut [f64])| {
            part.fill(0.0);
            let lo = ci * CHUNK_ROWS;
            let hi = (lo + CHUNK_ROWS).min(x.len() / k);
            for i in lo..hi {
                let ww = w.map_or(1.0, |w| w[i] * w[i]);
                for c in 0..k {
                    part[c] += ww * x[i * k + c] * y[i * k + c];
                }
            }
        };
        match self.par {
            Par::Seq => self.partials.chunks_mut(k).enumerate().for_each(chunk),
            Par::Rayon => self.partials.par_chunks_mut(k).enumerate().for_each(chunk),
        }
        out[..k].fill(0.0);
        for part in self.partials.chunks(k) {
            for c in 0..k {
                out[c] += part[c];
            }
        }
    }

    /// The CG step in one pass: `x[:, c] += a[c] p[:, c]`, `r[:, c] -= a[c] q[:, c]`, then
    /// `out[c] = ||W r[:, c]||_2` of the updated r. The same bits as [`axpy`] twice followed
    /// by [`Reducer::norm`] (same operations, same chunks, same summation order), with one
    /// pass over memory instead of three.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn step_and_norm(
        &mut self,
        a: &[f64],
        p: &[f64],
        q: &[f64],
        x: &mut [f64],
        r: &mut [f64],
        w: Option<&[f64]>,
        out: &mut [f64],
    ) {
        let k = self.ncols;
        let rows = CHUNK_ROWS * k;
        type Chunk<'a> = (usize, ((&'a mut [f64], &'a mut [f64]), &'a mut [f64]));
        let chunk = |(ci, ((part, xs), rs)): Chunk<'_>| {
            part.fill(0.0);
            let lo = ci * CHUNK_ROWS;
            let (pc, qc) = (&p[lo * k..lo * k + xs.len()], &q[lo * k..lo * k + rs.len()]);
            for (e, v) in xs.iter_mut().enumerate() {
                *v += a[e % k] * pc[e];
            }
            for (e, v) in rs.iter_mut().enumerate() {
                *v += -a[e % k] * qc[e];
            }
            for (li, row) in rs.chunks(k).enumerate() {
                let ww = w.map_or(1.0, |w| w[lo + li] * w[lo + li]);
                for c in 0..k {
                    part[c] += ww * row[c] * row[c];
                }
            }
        };
        let nchunks = x.len().div_ceil(rows);
        let parts = &mut self.partials[..nchunks * k];
        match self.par {
            Par::Seq => parts
                .chunks_mut(k)
                .zip(x.chunks_mut(rows))
                .zip(r.chunks_mut(rows))
                .enumerate()
                .for_each(chunk),
            Par::Rayon => parts
                .par_chunks_mut(k)
                .zip(x.par_chunks_mut(rows))
                .zip(r.par_chunks_mut(rows))
                .enumerate()
                .for_each(chunk),
        }
        out[..k].fill(0.0);
        for part in self.partials[..nchunks * k].chunks(k) {
            for c in 0..k {
                out[c] += part[c];
            }
        }
        out[..k].iter_mut().for_each(|v| *v = v.sqrt());
    }

    /// `out[c] = ||W x[:, c]||_2`.
    pub(crate) fn norm(&mut self, x: &[f64], w: Option<&[f64]>, out: &mut [f64]) {
        self.dot(x, x, w, out);
        out[..self.ncols].iter_mut().for_each(|v| *v = v.sqrt());
    }
}

/// Elements per parallel task of the element-wise kernels.
const CHUNK_ELEMS: usize = 16384;

/// Runs `f(flat index, column, &mut y[flat])` over a block.
#[inline]
pub(crate) fn for_each<F>(par: Par, y: &mut [f64], ncols: usize, f: F)
where
    F: Fn(usize, usize, &mut f64) + Sync + Send,
{
    let per = CHUNK_ELEMS - CHUNK_ELEMS % ncols.max(1);
    let body = |(b, ys): (usize, &mut [f64])| {
        let base = b * per;
        for (k, v) in ys.iter_mut().enumerate() {
            let idx = base + k;
            f(idx, idx % ncols, v);
        }
    };
    match par {
        Par::Seq => y.chunks_mut(per).enumerate().for_each(body),
        Par::Rayon => y.par_chunks_mut(per).enumerate().for_each(body),
    }
}

/// `y[:, c] += a[c] x[:, c]`.
pub(crate) fn axpy(par: Par, a: &[f64], x: &[f64], y: &mut [f64], ncols: usize) {
    for_each(par, y, ncols, |i, c, v| *v += a[c] * x[i]);
}

/// `y[:, c] = x[:, c] + b[c] y[:, c]`.
pub(crate) fn xpby(par: Par, x: &[f64], b: &[f64], y: &mut [f64], ncols: usize) {
    for_each(par, y, ncols, |i, c, v| *v = x[i] + b[c] * *v);
}

/// `out[i, t] = x[i, cols[t]]`: the columns `cols` of a block of `ncols` columns, packed
/// into a block of `cols.len()` columns.
pub(crate) fn gather_cols(par: Par, x: &[f64], ncols: usize, cols: &[usize], out: &mut [f64]) {
    crate::par::for_each_row(par, out, cols.len(), |i, row| {
        let src = &x[i * ncols..][..ncols];
        for (o, &c) in row.iter_mut().zip(cols) {
            *o = src[c];
        }
    });
}

/// `y[i, cols[t]] = packed[i, t]`, the other columns of y zero: [`gather_cols`] undone.
pub(crate) fn scatter_cols(par: Par, packed: &[f64], cols: &[usize], y: &mut [f64], ncols: usize) {
    let ka = cols.len();
    crate::par::for_each_row(par, y, ncols, |i, row| {
        row.fill(0.0);
        for (&v, &c) in packed[i * ka..][..ka].iter().zip(cols) {
            row[c] = v;
        }
    });
}

/// `y = x - y` (the residual b - A x once y holds A x).
pub(crate) fn sub_from(par: Par, x: &[f64], y: &mut [f64], ncols: usize) {
    for_each(par, y, ncols, |i, _, v| *v = x[i] - *v);
}

/// True if every entry is finite.
pub(crate) fn all_finite(x: &[f64]) -> bool {
    x.iter().all(|v| v.is_finite())
}
