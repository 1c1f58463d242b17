//! Block-vector kernels for the Krylov methods: column-wise dot products with deterministic,
//! allocation-free reductions, and element-wise updates with per-column coefficients.
//!
//! A block is N rows of `ncols` entries, row-major. Reductions sum fixed chunks of rows in
//! order into a scratch buffer owned by the workspace, then sum the chunks in order: the same
//! bits for any thread count, and no allocation per call.

use std::sync::Arc;

use rayon::prelude::*;

use super::reduction::Reduction;
use crate::par::Par;

/// Rows per reduction chunk (fixed: it defines the summation order).
const CHUNK_ROWS: usize = 2048;

/// Scratch for deterministic column-wise reductions.
#[derive(Clone, Debug)]
pub(crate) struct Reducer {
    partials: Vec<f64>,
    ncols: usize,
    par: Par,
    /// Completes the sums over other processes' rows (none: this process holds them all).
    global: Option<Arc<dyn Reduction>>,
}

impl Reducer {
    #[cfg(test)]
    pub(crate) fn new(n: usize, ncols: usize, par: Par) -> Self {
        Self::with_global(n, ncols, par, None)
    }

    /// A reducer whose sums are completed by `global` (the rows of other processes).
    pub(crate) fn with_global(
        n: usize,
        ncols: usize,
        par: Par,
        global: Option<Arc<dyn Reduction>>,
    ) -> Self {
        Reducer {
            partials: vec![0.0; n.div_ceil(CHUNK_ROWS).max(1) * ncols],
            ncols,
            par,
            global,
        }
    }

    /// Adds the other processes' parts of the sums in `out`.
    fn complete(&self, out: &mut [f64]) {
        if let Some(g) = &self.global {
            g.sum(out);
        }
    }

    /// `out[c] = sum_i w_i^2 x[i, c] y[i, c]` (w = 1 when `None`).
    pub(crate) fn dot(&mut self, x: &[f64], y: &[f64], w: Option<&[f64]>, out: &mut [f64]) {
        let k = self.ncols;
        debug_assert_eq!(x.len(), y.len());
        let chunk = |(ci, part): (usize, &mut [f64])| {
            // A chunk past the rows (scratch sized for more) sums nothing: zero.
            let rows = x.len() / k;
            let (lo, hi) = (
                (ci * CHUNK_ROWS).min(rows),
                (ci * CHUNK_ROWS + CHUNK_ROWS).min(rows),
            );
            let (xs, ys) = (&x[lo * k..hi * k], &y[lo * k..hi * k]);
            weighted_sums(xs, ys, w.map(|w| &w[lo..hi]), part);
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
        self.complete(&mut out[..k]);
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
            let lo = ci * CHUNK_ROWS;
            let (pc, qc) = (&p[lo * k..lo * k + xs.len()], &q[lo * k..lo * k + rs.len()]);
            let w = w.map(|w| &w[lo..lo + rs.len() / k]);
            match k {
                1 => step_rows::<1>(a, pc, qc, xs, rs, w, part),
                2 => step_rows::<2>(a, pc, qc, xs, rs, w, part),
                3 => step_rows::<3>(a, pc, qc, xs, rs, w, part),
                _ => {
                    for (xr, pr) in xs.chunks_mut(k).zip(pc.chunks(k)) {
                        for ((v, &pe), &ac) in xr.iter_mut().zip(pr).zip(a) {
                            *v += ac * pe;
                        }
                    }
                    for (rr, qr) in rs.chunks_mut(k).zip(qc.chunks(k)) {
                        for ((v, &qe), &ac) in rr.iter_mut().zip(qr).zip(a) {
                            *v += -ac * qe;
                        }
                    }
                    weighted_sums(rs, rs, w, part);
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
        self.complete(&mut out[..k]);
        out[..k].iter_mut().for_each(|v| *v = v.sqrt());
    }

    /// `out[c] = ||W x[:, c]||_2`.
    pub(crate) fn norm(&mut self, x: &[f64], w: Option<&[f64]>, out: &mut [f64]) {
        self.dot(x, x, w, out);
        out[..self.ncols].iter_mut().for_each(|v| *v = v.sqrt());
    }
}

/// The rows of one chunk of [`Reducer::step_and_norm`] for `K` columns: x += a p, r -= a q
/// and the sums of w^2 r^2 of the new r, row by row in one pass, the sums in registers (the
/// same operations, each column summed in row order, as the general loops).
#[inline(always)]
fn step_rows<const K: usize>(
    a: &[f64],
    p: &[f64],
    q: &[f64],
    x: &mut [f64],
    r: &mut [f64],
    w: Option<&[f64]>,
    part: &mut [f64],
) {
    let a: [f64; K] = a[..K].try_into().expect("K coefficients");
    let mut acc = [0.0; K];
    let rows = x.chunks_exact_mut(K).zip(r.chunks_exact_mut(K));
    for (i, ((xr, rr), (pr, qr))) in rows
        .zip(p.chunks_exact(K).zip(q.chunks_exact(K)))
        .enumerate()
    {
        let ww = w.map_or(1.0, |w| w[i] * w[i]);
        for c in 0..K {
            xr[c] += a[c] * pr[c];
            rr[c] += -a[c] * qr[c];
            acc[c] += ww * rr[c] * rr[c];
        }
    }
    part.copy_from_slice(&acc);
}

/// `part[c] = sum_i w_i^2 x[i, c] y[i, c]` over the rows of `x` and `y` (`part.len()`
/// columns; w = 1 when `None`), each column summed in row order from zero. The column counts
/// of velocities (1 to 3) keep their sums in registers; a loop over a run-time column count
/// went through memory at every row.
#[inline]
fn weighted_sums(x: &[f64], y: &[f64], w: Option<&[f64]>, part: &mut [f64]) {
    #[inline(always)]
    fn fixed<const K: usize>(x: &[f64], y: &[f64], w: Option<&[f64]>, part: &mut [f64]) {
        let mut acc = [0.0; K];
        for (i, (xr, yr)) in x.chunks_exact(K).zip(y.chunks_exact(K)).enumerate() {
            let ww = w.map_or(1.0, |w| w[i] * w[i]);
            for c in 0..K {
                acc[c] += ww * xr[c] * yr[c];
            }
        }
        part.copy_from_slice(&acc);
    }
    match part.len() {
        1 => fixed::<1>(x, y, w, part),
        2 => fixed::<2>(x, y, w, part),
        3 => fixed::<3>(x, y, w, part),
        k => {
            part.fill(0.0);
            for (i, (xr, yr)) in x.chunks_exact(k).zip(y.chunks_exact(k)).enumerate() {
                let ww = w.map_or(1.0, |w| w[i] * w[i]);
                for c in 0..k {
                    part[c] += ww * xr[c] * yr[c];
                }
            }
        }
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
    let ncols = ncols.max(1);
    let per = CHUNK_ELEMS - CHUNK_ELEMS % ncols;
    // Row by row (a chunk starts at a row): the column is the position in the row, not
    // `idx % ncols`, an integer division per element that cost more than the arithmetic.
    let body = |(b, ys): (usize, &mut [f64])| {
        let mut idx = b * per;
        for row in ys.chunks_mut(ncols) {
            for (c, v) in row.iter_mut().enumerate() {
                f(idx + c, c, v);
            }
            idx += ncols;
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
    if let [c] = *cols {
        // One column left (the common case: v_x = 0): a strided copy, no loop per row.
        crate::par::for_each_block(par, out, 1, |first, block| {
            for (o, src) in block.iter_mut().zip(x[first * ncols..].chunks_exact(ncols)) {
                *o = src[c];
            }
        });
        return;
    }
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
    if let [c] = *cols {
        crate::par::for_each_block(par, y, ncols, |first, block| {
            for (row, &v) in block.chunks_exact_mut(ncols).zip(&packed[first..]) {
                row.fill(0.0);
                row[c] = v;
            }
        });
        return;
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic block of `n` x `k` values of both signs.
    fn block(n: usize, k: usize, seed: usize) -> Vec<f64> {
        (0..n * k)
            .map(|e| (((e * 7919 + seed * 104_729) % 1009) as f64 - 504.0) / 97.0)
            .collect()
    }

    /// The kernels give the bits of plain loops in the documented order, for the fixed
    /// column counts (1-3) and the general one (4, 5), with and without weights, sequential and
    /// parallel, on a block that ends inside a chunk: the dots and norms sum each column in
    /// row order within chunks of CHUNK_ROWS rows, then the chunks in order; the fused CG step
    /// is axpy, axpy and norm. A reducer sized for more rows gives the same dots. Packing
    /// columns and unpacking them (one column, or several) moves the right entries.
    #[test]
    fn kernels_equal_plain_loops_bit_for_bit() {
        let n = 2 * CHUNK_ROWS + 37;
        let bits = |v: &[f64]| v.iter().map(|e| e.to_bits()).collect::<Vec<_>>();
        for k in 1..=5 {
            let (x, y) = (block(n, k, 1), block(n, k, 2));
            let wv: Vec<f64> = (0..n).map(|i| 0.5 + (i % 13) as f64 / 7.0).collect();
            let a: Vec<f64> = (0..k).map(|c| 0.3 - 0.17 * c as f64).collect();
            for w in [None, Some(&wv[..])] {
                // The reference dot.
                let mut want = vec![0.0; k];
                for lo in (0..n).step_by(CHUNK_ROWS) {
                    let mut part = vec![0.0; k];
                    for i in lo..(lo + CHUNK_ROWS).min(n) {
                        let ww = w.map_or(1.0, |w| w[i] * w[i]);
                        for c in 0..k {
                            part[c] += ww * x[i * k + c] * y[i * k + c];
                        }
                    }
                    for c in 0..k {
                        want[c] += part[c];
                    }
                }
                for par in [Par::Seq, Par::Rayon] {
                    let mut red = Reducer::new(n, k, par);
                    let mut got = vec![0.0; k];
                    red.dot(&x, &y, w, &mut got);
                    assert_eq!(bits(&got), bits(&want), "dot k={k} {par:?}");
                    // Scratch sized for more rows than the block: the extra chunks add zero.
                    let mut big = Reducer::new(n + 3 * CHUNK_ROWS, k, par);
                    big.dot(&x, &y, w, &mut got);
                    assert_eq!(
                        bits(&got),
                        bits(&want),
                        "dot, larger scratch, k={k} {par:?}"
                    );

                    // The fused step against axpy, axpy and norm.
                    let (mut x1, mut r1) = (block(n, k, 3), block(n, k, 4));
                    let (mut x2, mut r2) = (x1.clone(), r1.clone());
                    let mut norms = vec![0.0; k];
                    red.step_and_norm(&a, &x, &y, &mut x1, &mut r1, w, &mut norms);
                    let minus: Vec<f64> = a.iter().map(|v| -v).collect();
                    axpy(par, &a, &x, &mut x2, k);
                    axpy(par, &minus, &y, &mut r2, k);
                    let mut norms2 = vec![0.0; k];
                    red.norm(&r2, w, &mut norms2);
                    assert_eq!(bits(&x1), bits(&x2), "step x k={k} {par:?}");
                    assert_eq!(bits(&r1), bits(&r2), "step r k={k} {par:?}");
                    assert_eq!(bits(&norms), bits(&norms2), "step norm k={k} {par:?}");
                }
            }
            // The element-wise kernels against plain loops.
            for par in [Par::Seq, Par::Rayon] {
                // Packing one column (its own path) or all but the first, and back.
                for cols in [vec![k - 1], (1..k).collect::<Vec<_>>()] {
                    let ka = cols.len();
                    let mut packed = vec![f64::NAN; n * ka];
                    gather_cols(par, &x, k, &cols, &mut packed);
                    let want: Vec<f64> =
                        (0..n * ka).map(|e| x[e / ka * k + cols[e % ka]]).collect();
                    assert_eq!(bits(&packed), bits(&want), "gather {cols:?} k={k} {par:?}");
                    let mut back = vec![f64::NAN; n * k];
                    scatter_cols(par, &packed, &cols, &mut back, k);
                    let want: Vec<f64> = (0..n * k)
                        .map(|e| if cols.contains(&(e % k)) { x[e] } else { 0.0 })
                        .collect();
                    assert_eq!(bits(&back), bits(&want), "scatter {cols:?} k={k} {par:?}");
                }
                let mut got = block(n, k, 5);
                let mut want = got.clone();
                xpby(par, &x, &a, &mut got, k);
                for (e, v) in want.iter_mut().enumerate() {
                    *v = x[e] + a[e % k] * *v;
                }
                assert_eq!(bits(&got), bits(&want), "xpby k={k} {par:?}");
            }
        }
    }
}
