//! Applying the factor: z = P^T L^-T L^-1 P r, a forward sweep that gathers along the rows
//! of L (reading r through the permutation), a backward sweep that scatters them, and z
//! written through the inverse permutation. For a partitioned order the parts' rows run in
//! parallel between the separator's. Kernels for 1, 2 and 3 columns keep the sums of all
//! columns in registers; the order of every sum is that of the one-column sweep, so the
//! bits do not depend on the column count or the threads.

use std::convert::Infallible;
use std::ops::Range;

use super::options::IcFill;
use super::rows::for_each_part;
use super::IncompleteCholesky;
use crate::par::{for_each_block, for_each_row, Par};
use crate::precond::Preconditioner;

impl IncompleteCholesky {
    /// Both sweeps for `K` columns at column `c0` of row-major blocks of `stride` columns:
    /// y = L^-T L^-1 (P r). Forward: the strong separator, the parts through
    /// [`for_each_part`], the rest. Backward: the rest, the parts (their own columns), the
    /// parts' strong separator columns (rows in decreasing order, as the sequential sweep
    /// would subtract them), the strong separator.
    ///
    /// `S` is the stride known at compile time (`S` = `K`, `c0` = 0: one block of `K`
    /// columns), or 0 for a stride and column given at run time: a known stride leaves the
    /// index arithmetic of every entry to the address computation.
    #[inline(always)]
    fn sweeps<const K: usize, const S: usize>(
        &self,
        r: &[f64],
        y: &mut [f64],
        perm: Option<&[usize]>,
        stride: usize,
        c0: usize,
    ) {
        let (stride, c0) = layout::<S>(stride, c0);
        let n = self.offsets.len() - 1;
        let split = &self.split[..];
        let parts = split.len() - 1;
        let (a, b) = (split[0], split[parts]);
        let l = Lower {
            offsets: &self.offsets,
            cols: &self.cols,
            vals: &self.vals,
            prefetch: crate::simd::prefetch_pays(self.vals.len() >= LONG_ROWS * n),
        };
        let mid = &self.mid[..];
        forward::<K, S>(&l, perm, r, y, 0, 0..a, stride, c0);
        let (pre, rest) = y.split_at_mut(a * stride);
        let pre: &[f64] = pre;
        let Ok(()) = for_each_part(
            self.par,
            0..parts,
            &mut rest[..(b - a) * stride],
            &|p| split[p] * stride,
            &mut [0u8; 0],
            &|_| 0,
            &|p, block, _| -> std::result::Result<(), Infallible> {
                let rows = split[p]..split[p + 1];
                forward_part::<K, S>(&l, mid, a, perm, r, pre, block, rows, stride, c0);
                Ok(())
            },
        );
        forward::<K, S>(&l, perm, r, y, 0, b..n, stride, c0);
        backward::<K, S>(&l, y, 0, b..n, stride, c0);
        let Ok(()) = for_each_part(
            self.par,
            0..parts,
            &mut y[a * stride..b * stride],
            &|p| split[p] * stride,
            &mut [0u8; 0],
            &|_| 0,
            &|p, block, _| -> std::result::Result<(), Infallible> {
                let rows = split[p]..split[p + 1];
                backward_part::<K, S>(&l, mid, a, block, rows, stride, c0);
                Ok(())
            },
        );
        for i in (a..b).rev() {
            let yi: [f64; K] = y[i * stride + c0..][..K].try_into().expect("K entries");
            let lo = l.offsets[i];
            for (&col, &v) in l.cols[lo..mid[i - a]].iter().zip(&l.vals[lo..]) {
                let yj = &mut y[col as usize * stride + c0..][..K];
                for c in 0..K {
                    yj[c] -= v * yi[c];
                }
            }
        }
        backward::<K, S>(&l, y, 0, 0..a, stride, c0);
    }

    /// y = L^-T L^-1 (P r) for `k` columns (y in the elimination order).
    fn solve(&self, r: &[f64], y: &mut [f64], k: usize, perm: Option<&[usize]>) {
        match k {
            1 => self.sweeps::<1, 1>(r, y, perm, 1, 0),
            2 => self.sweeps::<2, 2>(r, y, perm, 2, 0),
            3 => self.sweeps::<3, 3>(r, y, perm, 3, 0),
            _ => (0..k).for_each(|c0| self.sweeps::<1, 0>(r, y, perm, k, c0)),
        }
    }
}

/// Entries a row (the diagonal included) from which a factor's sweeps count as long rows for
/// [`crate::simd::prefetch_pays`]: on AMD Zen 5 the prefetch costs 10–20 % on factors of
/// 26–30 entries a row and halves the time on one of 57 (docs/benchmarks.md §8).
const LONG_ROWS: usize = 40;

/// The stride and first column of the sweeps: `S` and 0 where `S` > 0 (known at compile
/// time), else those given.
#[inline(always)]
fn layout<const S: usize>(stride: usize, c0: usize) -> (usize, usize) {
    if S == 0 {
        (stride, c0)
    } else {
        (S, 0)
    }
}

/// L's rows, borrowed, and whether the sweeps prefetch them.
struct Lower<'a> {
    offsets: &'a [usize],
    cols: &'a [u32],
    vals: &'a [f64],
    prefetch: bool,
}

impl Lower<'_> {
    /// Asks for the lines of `cols` and `vals` that a forward sweep reads
    /// [`PREFETCH_AHEAD`](crate::simd::PREFETCH_AHEAD) entries after `lo..hi`, where that
    /// pays (the hardware prefetcher alone does not keep the sweeps' streams ahead on most
    /// CPUs measured: docs/benchmarks.md §8).
    #[inline(always)]
    fn prefetch_ahead(&self, lo: usize, hi: usize) {
        if self.prefetch {
            crate::simd::prefetch_ahead(self.cols, lo, hi);
            crate::simd::prefetch_ahead(self.vals, lo, hi);
        }
    }

    /// The same for a backward sweep (the entries before `lo..hi`).
    #[inline(always)]
    fn prefetch_behind(&self, lo: usize, hi: usize) {
        if self.prefetch {
            crate::simd::prefetch_behind(self.cols, lo, hi);
            crate::simd::prefetch_behind(self.vals, lo, hi);
        }
    }
}

/// Forward substitution over `rows` for `K` columns (at column `c0` of rows of `stride`
/// entries): y_i = (r_{P i} - sum_j L_ij y_j) / L_ii, the sum in increasing j, all `K`
/// columns in one pass over the row (register accumulators). `y` starts at row `first` (a
/// part's rows are coupled to its own only); r is read through the permutation `perm`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn forward<const K: usize, const S: usize>(
    l: &Lower,
    perm: Option<&[usize]>,
    r: &[f64],
    y: &mut [f64],
    first: usize,
    rows: Range<usize>,
    stride: usize,
    c0: usize,
) {
    let (stride, c0) = layout::<S>(stride, c0);
    for i in rows {
        let (lo, hi) = (l.offsets[i], l.offsets[i + 1] - 1);
        l.prefetch_ahead(lo, hi);
        let src = perm.map_or(i, |p| p[i]) * stride + c0;
        let mut s: [f64; K] = r[src..][..K].try_into().expect("K entries");
        let at = (first, stride, c0);
        gather_sub::<K, S>(&l.cols[lo..hi], &l.vals[lo..hi], y, at, &mut s);
        store_quotient(y, (i - first) * stride + c0, &s, l.vals[hi]);
    }
}

/// s -= sum_q vals[q] y_{cols[q]} (`K` columns, in the order of the entries), row j of `y`
/// at `(j - first) * stride + c0` for `at` = (first, stride, c0).
#[inline(always)]
fn gather_sub<const K: usize, const S: usize>(
    cols: &[u32],
    vals: &[f64],
    y: &[f64],
    (first, stride, c0): (usize, usize, usize),
    s: &mut [f64; K],
) {
    let (stride, c0) = layout::<S>(stride, c0);
    for (&col, &v) in cols.iter().zip(vals) {
        let yj = &y[(col as usize - first) * stride + c0..][..K];
        for c in 0..K {
            s[c] -= v * yj[c];
        }
    }
}

/// y_{cols[q]} -= vals[q] z (`K` columns, in the order of the entries; layout as in
/// [`gather_sub`]).
#[inline(always)]
fn scatter_sub<const K: usize, const S: usize>(
    cols: &[u32],
    vals: &[f64],
    y: &mut [f64],
    (first, stride, c0): (usize, usize, usize),
    z: &[f64; K],
) {
    let (stride, c0) = layout::<S>(stride, c0);
    for (&col, &v) in cols.iter().zip(vals) {
        let yj = &mut y[(col as usize - first) * stride + c0..][..K];
        for c in 0..K {
            yj[c] -= v * z[c];
        }
    }
}

/// y[at..at + K] = s / d.
#[inline(always)]
fn store_quotient<const K: usize>(y: &mut [f64], at: usize, s: &[f64; K], d: f64) {
    let out = &mut y[at..][..K];
    for c in 0..K {
        out[c] = s[c] / d;
    }
}

/// y[at..at + K] /= d, returned.
#[inline(always)]
fn divide_in_place<const K: usize>(y: &mut [f64], at: usize, d: f64) -> [f64; K] {
    let mut z = [0.0; K];
    for c in 0..K {
        z[c] = y[at + c] / d;
        y[at + c] = z[c];
    }
    z
}

/// Backward substitution over `rows`, in decreasing order, the same layout: once y_i is
/// final, y_i / L_ii, row i of L is scattered into the y_j (j < i) it couples to. `y`
/// starts at row `first`: a separator sweep (`first` = 0) scatters into every part, a part's
/// only into its own rows. Faster than gathering from a stored L^T (measured in
/// docs/solvers.md §5), and the order of the subtractions into each y_j is the same
/// (decreasing i) either way.
#[inline(always)]
fn backward<const K: usize, const S: usize>(
    l: &Lower,
    y: &mut [f64],
    first: usize,
    rows: Range<usize>,
    stride: usize,
    c0: usize,
) {
    let (stride, c0) = layout::<S>(stride, c0);
    for i in rows.rev() {
        let (lo, hi) = (l.offsets[i], l.offsets[i + 1] - 1);
        l.prefetch_behind(lo, hi);
        let zi: [f64; K] = divide_in_place(y, (i - first) * stride + c0, l.vals[hi]);
        scatter_sub::<K, S>(
            &l.cols[lo..hi],
            &l.vals[lo..hi],
            y,
            (first, stride, c0),
            &zi,
        );
    }
}

/// [`forward`] for the rows of one part (`y` from row `rows.start`): the strong separator's
/// columns (first in each row, below `mid`) read from `pre`, the part's own from `y`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn forward_part<const K: usize, const S: usize>(
    l: &Lower,
    mid: &[usize],
    a: usize,
    perm: Option<&[usize]>,
    r: &[f64],
    pre: &[f64],
    y: &mut [f64],
    rows: Range<usize>,
    stride: usize,
    c0: usize,
) {
    let (stride, c0) = layout::<S>(stride, c0);
    let first = rows.start;
    for i in rows {
        let (lo, m, hi) = (l.offsets[i], mid[i - a], l.offsets[i + 1] - 1);
        l.prefetch_ahead(lo, hi);
        let src = perm.map_or(i, |p| p[i]) * stride + c0;
        let mut s: [f64; K] = r[src..][..K].try_into().expect("K entries");
        gather_sub::<K, S>(&l.cols[lo..m], &l.vals[lo..m], pre, (0, stride, c0), &mut s);
        gather_sub::<K, S>(
            &l.cols[m..hi],
            &l.vals[m..hi],
            y,
            (first, stride, c0),
            &mut s,
        );
        store_quotient(y, (i - first) * stride + c0, &s, l.vals[hi]);
    }
}

/// [`backward`] for the rows of one part, scattering into its own rows only (`y` from row
/// `rows.start`); the strong separator's columns are left to the caller.
#[inline(always)]
fn backward_part<const K: usize, const S: usize>(
    l: &Lower,
    mid: &[usize],
    a: usize,
    y: &mut [f64],
    rows: Range<usize>,
    stride: usize,
    c0: usize,
) {
    let (stride, c0) = layout::<S>(stride, c0);
    let first = rows.start;
    for i in rows.rev() {
        let (m, hi) = (mid[i - a], l.offsets[i + 1] - 1);
        l.prefetch_behind(m, hi);
        let yi: [f64; K] = divide_in_place(y, (i - first) * stride + c0, l.vals[hi]);
        scatter_sub::<K, S>(&l.cols[m..hi], &l.vals[m..hi], y, (first, stride, c0), &yi);
    }
}

/// z_old = y_{inv[old]}, `K` columns (a fixed-size copy, not a call per row).
fn unpermute<const K: usize>(par: Par, y: &[f64], inv: &[usize], z: &mut [f64]) {
    for_each_block(par, z, K, |first, block| {
        for (row, &new) in block.chunks_exact_mut(K).zip(&inv[first..]) {
            let src: &[f64; K] = y[new * K..][..K].try_into().expect("K entries");
            row.copy_from_slice(src);
        }
    });
}

impl Preconditioner for IncompleteCholesky {
    fn apply(&self, r: &[f64], z: &mut [f64], k: usize) {
        match &self.perm {
            None => self.solve(r, z, k, None),
            Some(p) => {
                let mut y = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
                y.resize(r.len(), 0.0); // allocates only when the column count grows
                self.solve(r, &mut y, k, Some(p));
                match k {
                    1 => unpermute::<1>(self.par, &y, &self.inv, z),
                    2 => unpermute::<2>(self.par, &y, &self.inv, z),
                    3 => unpermute::<3>(self.par, &y, &self.inv, z),
                    _ => for_each_row(self.par, z, k, |old, row| {
                        row.copy_from_slice(&y[self.inv[old] * k..][..k])
                    }),
                }
            }
        }
    }
    fn name(&self) -> &str {
        match self.fill {
            IcFill::Zero => "ic0",
            IcFill::Level1 => "ic1",
        }
    }
    fn diagonal_shift(&self) -> Option<f64> {
        Some(self.shift)
    }
}

#[cfg(test)]
mod column_tests {
    use std::sync::Mutex;

    use super::*;

    /// The plain sweeps, one column and one entry at a time: the reference for the bits of
    /// the fixed-width kernels and the parts.
    fn reference_solve(offsets: &[usize], cols: &[u32], vals: &[f64], z: &mut [f64], k: usize) {
        let n = offsets.len() - 1;
        for i in 0..n {
            let (lo, hi) = (offsets[i], offsets[i + 1]);
            for c in 0..k {
                let mut s = z[i * k + c];
                for p in lo..hi - 1 {
                    s -= vals[p] * z[cols[p] as usize * k + c];
                }
                z[i * k + c] = s / vals[hi - 1];
            }
        }
        for i in (0..n).rev() {
            let (lo, hi) = (offsets[i], offsets[i + 1]);
            for c in 0..k {
                let zi = z[i * k + c] / vals[hi - 1];
                z[i * k + c] = zi;
                for p in lo..hi - 1 {
                    z[cols[p] as usize * k + c] -= vals[p] * zi;
                }
            }
        }
    }

    /// An [`IncompleteCholesky`] in the natural order from a given factor.
    fn from_factor(offsets: Vec<usize>, cols: Vec<u32>, vals: Vec<f64>) -> IncompleteCholesky {
        IncompleteCholesky {
            offsets,
            cols,
            vals,
            perm: None,
            inv: Vec::new(),
            split: vec![0],
            mid: Vec::new(),
            par: Par::Seq,
            fill: IcFill::Zero,
            shift: 0.0,
            attempts: 1,
            scratch: Mutex::new(Vec::new()),
        }
    }

    /// The sweeps (1, 2 and 3 columns at once, any other count one column at a time, r read
    /// in place of a copy) give the bits of the reference for 1 to 5 columns (a
    /// lower-triangular factor with a few entries per row, values of both signs).
    #[test]
    fn fixed_width_solves_equal_the_general_one_bit_for_bit() {
        let n: usize = 50;
        let (mut offsets, mut cols, mut vals) = (vec![0], Vec::new(), Vec::new());
        for i in 0..n {
            for j in [i.wrapping_sub(7), i.wrapping_sub(3), i.wrapping_sub(1)] {
                if j < i {
                    cols.push(j as u32);
                    vals.push(0.1 + ((i * 31 + j * 17) % 13) as f64 / 20.0 - 0.3);
                }
            }
            cols.push(i as u32);
            vals.push(1.5 + (i % 5) as f64 * 0.1);
            offsets.push(cols.len());
        }
        let pc = from_factor(offsets.clone(), cols.clone(), vals.clone());
        for k in 1..=5 {
            let r: Vec<f64> = (0..n * k).map(|q| ((q * 37) % 29) as f64 - 14.0).collect();
            let mut a = r.clone();
            reference_solve(&offsets, &cols, &vals, &mut a, k);
            let mut b = vec![0.0; n * k];
            pc.apply(&r, &mut b, k);
            assert!(
                a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "k = {k}"
            );
            assert!(a.iter().all(|x| x.is_finite()));
        }
    }
}
