//! The numeric part: the up-looking factorisation of the values on a built pattern (by
//! groups and parts for a partitioned order), its pivots, and the search for the smallest
//! diagonal shift on a grid that makes every pivot positive.

use std::ops::Range;

use sprs::CsMat;

use super::options::{IcFill, IcOptions};
use super::place::{place, Layout, Rows};
use super::rows::{for_each_part, Ix};
use super::symbolic::Symbolic;
use crate::error::{Error, Result};
use crate::par::Par;

/// The shift grid: no shift, one point a decade from 1e-6 to 1e-4 (below the smallest
/// eigenvalues of the normalised S, where the shift hardly changes the iterations), then
/// `FINE_PER_DECADE` points a decade up to 1 (where it does).
const MIN_SHIFT: f64 = 1e-6;
/// Grid index of 1e-4, where the fine part starts.
const FINE_START: usize = 3;
/// Points a decade above 1e-4.
const FINE_PER_DECADE: usize = 8;
/// Grid points: 0, 1e-6, 1e-5, 1e-4, ..., 1.
const GRID: usize = FINE_START + 4 * FINE_PER_DECADE + 1;
/// Where the search starts without a hint (after trying no shift): 1e-4.
const START: usize = FINE_START;

fn grid_shift(m: usize) -> f64 {
    match m {
        0 => 0.0,
        m if m <= FINE_START => MIN_SHIFT * 10f64.powi(m as i32 - 1),
        m => 1e-4 * 10f64.powf((m - FINE_START) as f64 / FINE_PER_DECADE as f64),
    }
}

/// The grid index of the smallest grid shift >= `alpha` (up to rounding).
fn grid_index(alpha: f64) -> usize {
    if !(alpha > 0.0) {
        return 0;
    }
    (1..GRID)
        .find(|&m| grid_shift(m) >= alpha * (1.0 - 1e-9))
        .unwrap_or(GRID - 1)
}

/// The permuted lower-triangle pattern with the values of A, and the buffers of the attempts.
///
/// The first attempt of a search without a hint (no shift) factorises `base` in place, so
/// that where no shift is needed the factorisation holds one value buffer, not three; only
/// when it fails are A's values placed on the pattern again and the attempt buffers
/// allocated.
pub(super) struct Factoriser {
    pub(super) offsets: Vec<usize>,
    pub(super) cols: Vec<u32>,
    /// A's values in the pattern (zero at the fill), read by every attempt.
    pub(super) base: Vec<f64>,
    /// The current attempt's factor, written row by row from `base` (empty until needed).
    pub(super) work: Vec<f64>,
    /// The values of the smallest shift that worked so far (empty until one has).
    pub(super) best: Vec<f64>,
    /// The current row scattered (zero elsewhere).
    pub(super) w: Vec<f64>,
    /// The scatter rows of the parts (see [`factor`]).
    pub(super) wp: Vec<f64>,
    pub(super) perm: Option<Vec<usize>>,
    /// The inverse of `perm` when known already (a refactorisation's), else empty.
    pub(super) inv: Vec<usize>,
    /// The finished factor's application scratch (a refactorisation's old one).
    pub(super) apply_scratch: Vec<f64>,
    pub(super) split: Vec<usize>,
    /// See [`Pattern::mid`].
    pub(super) mid: Vec<usize>,
    pub(super) par: Par,
    pub(super) fill: IcFill,
    pub(super) attempts: usize,
}

impl Factoriser {
    /// From a symmetric sprs matrix (CSR, or CSC read as its transpose).
    pub(super) fn new(a: &CsMat<f64>, options: &IcOptions) -> Result<Self> {
        if a.cols() != a.rows() {
            return Err(Error::invalid("matrix", "must be square"));
        }
        Self::from_rows(Rows::of_csr(a), options)
    }

    /// From the rows of a symmetric matrix: the symbolic part, A's values placed on its
    /// pattern; the attempt buffers stay empty until a search needs them.
    pub(super) fn from_rows<I: Ix>(a: Rows<I>, options: &IcOptions) -> Result<Self> {
        let Symbolic {
            offsets,
            cols,
            base,
            perm,
            inv,
            split,
            mid,
        } = Symbolic::new(a, options)?;
        let mut f = Factoriser::on_pattern(
            offsets,
            cols,
            base,
            Vec::new(),
            Vec::new(),
            perm,
            split,
            mid,
            options.par,
            options.fill,
            (Vec::new(), Vec::new()),
        );
        f.inv = inv;
        Ok(f)
    }

    /// A factoriser of the values `base` on a built pattern, writing its attempts into
    /// `work` and keeping the best in `best` (each the pattern's length or empty, resized
    /// when an attempt needs it; their old contents are overwritten), its scatter rows
    /// `rows` (w, wp: any contents, resized and zeroed).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn on_pattern(
        offsets: Vec<usize>,
        cols: Vec<u32>,
        base: Vec<f64>,
        work: Vec<f64>,
        best: Vec<f64>,
        perm: Option<Vec<usize>>,
        split: Vec<usize>,
        mid: Vec<usize>,
        par: Par,
        fill: IcFill,
        (mut w, mut wp): (Vec<f64>, Vec<f64>),
    ) -> Self {
        let n = offsets.len() - 1;
        debug_assert!(base.len() == cols.len());
        let (a, b) = (split[0], split[split.len() - 1]);
        w.clear();
        w.resize(n, 0.0);
        wp.clear();
        wp.resize((split.len() - 1) * a + b - a, 0.0);
        Factoriser {
            offsets,
            cols,
            base,
            work,
            best,
            w,
            wp,
            perm,
            inv: Vec::new(),
            apply_scratch: Vec::new(),
            split,
            mid,
            par,
            fill,
            attempts: 0,
        }
    }

    /// One factorisation of the shifted matrix into `work`; on failure the failing row and
    /// its pivot.
    pub(super) fn attempt(&mut self, alpha: f64) -> std::result::Result<(), (usize, f64)> {
        let len = self.cols.len();
        if self.work.len() != len {
            self.work.resize(len, 0.0);
        }
        self.factorise(alpha, false)
    }

    /// One factorisation of the shifted matrix in place of A's values in `base`; on success
    /// the factor is in `best` (and `base` holds the old `best`'s buffer), on failure A's
    /// values `a` are placed on the pattern again and the failing row and its pivot
    /// returned. The same bits as [`Factoriser::attempt`]: every row of A is read before the
    /// row of the factor that takes its place is written.
    pub(super) fn attempt_in_place<I: Ix>(
        &mut self,
        alpha: f64,
        a: Rows<I>,
    ) -> std::result::Result<(), (usize, f64)> {
        let r = self.factorise(alpha, true);
        if r.is_ok() {
            std::mem::swap(&mut self.base, &mut self.best);
        } else {
            if let (Some(p), true) = (self.perm.as_deref(), self.inv.is_empty()) {
                self.inv = super::ordering::inverse(p);
            }
            let perm = self.perm.as_deref();
            let layout = Layout::new(&self.offsets, &self.cols, perm, &self.inv, self.par);
            place(&layout, a, Some(&mut self.base));
        }
        r
    }

    /// [`factor`] of `base` into `work`, or into `base` itself (`in_place`); a failed
    /// attempt's rows leave their scatter entries set, which are cleared.
    fn factorise(&mut self, alpha: f64, in_place: bool) -> std::result::Result<(), (usize, f64)> {
        self.attempts += 1;
        let pat = Pattern {
            offsets: &self.offsets,
            cols: &self.cols,
            mid: &self.mid,
            split: &self.split,
        };
        let (src, vals) = if in_place {
            (None, &mut self.base)
        } else {
            (Some(&self.base[..]), &mut self.work)
        };
        let r = factor(&pat, src, vals, &mut self.w, &mut self.wp, alpha, self.par);
        if r.is_err() {
            self.w.fill(0.0);
            self.wp.fill(0.0);
        }
        r
    }

    /// Tries grid point `m`; on success keeps its values as the best so far.
    fn works(&mut self, m: usize) -> bool {
        let ok = self.attempt(grid_shift(m)).is_ok();
        if ok {
            std::mem::swap(&mut self.work, &mut self.best);
        }
        ok
    }

    /// The smallest grid point that works (its values in `best`), bisecting between a failing
    /// and a working point after galloping from the hint. `a` holds A's rows, placed on the
    /// pattern again if the first attempt, in place, fails.
    pub(super) fn search<I: Ix>(&mut self, hint: Option<f64>, a: Rows<I>) -> Result<f64> {
        let top = GRID - 1;
        let (mut lo, mut hi); // lo fails (or is "below 0"), hi works.
        let start = match hint {
            Some(h) if h > 0.0 && h.is_finite() => grid_index(h),
            _ => {
                if self.attempt_in_place(0.0, a).is_ok() {
                    return Ok(0.0);
                }
                START
            }
        };
        if self.works(start) {
            hi = start;
            // Gallop down to a failing point.
            let mut step = 1;
            loop {
                if hi == 0 {
                    return Ok(0.0);
                }
                let m = hi.saturating_sub(step);
                if self.works(m) {
                    hi = m;
                    step *= 2;
                } else {
                    lo = m;
                    break;
                }
            }
        } else {
            lo = start;
            let mut step = 1;
            loop {
                if lo == top {
                    return Err(Error::Factorisation(format!(
                        "{} failed for every diagonal shift up to {}",
                        self.fill.label(),
                        grid_shift(top)
                    )));
                }
                let m = (lo + step).min(top);
                if self.works(m) {
                    hi = m;
                    break;
                }
                lo = m;
                step *= 2;
            }
        }
        while hi - lo > 1 {
            let m = lo + (hi - lo) / 2;
            if self.works(m) {
                hi = m;
            } else {
                lo = m;
            }
        }
        Ok(grid_shift(hi))
    }
}

/// The factor's pattern and, for the rows of the parts, where their own part's columns
/// start (after the strong separator's).
pub(super) struct Pattern<'a> {
    offsets: &'a [usize],
    cols: &'a [u32],
    /// For row i of a part, `mid[i - split[0]]`: its first entry in a column >= split[0].
    pub(super) mid: &'a [usize],
    split: &'a [usize],
}

/// IC(0) of the values `src` into `vals` (same pattern): the strong separator rows, the parts
/// through [`for_each_part`] (each with its own scatter row `wp`, `split[0]` entries for the
/// strong separator's columns and one for each of its rows), then the rest. The same
/// operations on each row as [`factor_rows`] on all rows in order. On failure: the row (of
/// the first failing group or part) and its pivot. Each row is read from `src` as it is
/// factorised, so a shift search needs no copy of the matrix before each attempt; with
/// `src` `None`, from `vals` itself, the factor taking A's place.
fn factor(
    pat: &Pattern,
    src: Option<&[f64]>,
    vals: &mut [f64],
    w: &mut [f64],
    wp: &mut [f64],
    alpha: f64,
    par: Par,
) -> std::result::Result<(), (usize, f64)> {
    let (offsets, cols, split) = (pat.offsets, pat.cols, pat.split);
    let n = offsets.len() - 1;
    let parts = split.len() - 1;
    let (a, b) = (split[0], split[parts]);
    factor_rows(offsets, cols, src, vals, w, 0..a, alpha)?;
    let (done, rest) = vals.split_at_mut(offsets[a]);
    let done: &[f64] = done;
    for_each_part(
        par,
        0..parts,
        &mut rest[..offsets[b] - offsets[a]],
        &|p| offsets[split[p]],
        wp,
        &|p| p * a + split[p],
        &|p, v, w| factor_part(pat, src, done, v, w, split[p]..split[p + 1], alpha),
    )?;
    factor_rows(offsets, cols, src, vals, w, b..n, alpha)
}

/// [`factor_rows`] for the rows of one part: `src` holds the matrix (all rows; `None`: the
/// part's rows of A are in `vals`), `done` the
/// strong separator's factor entries, `vals` the part's; the scatter row `w` holds the
/// strong separator's columns, then the part's rows. A row of the part has the strong
/// separator's columns first, then its own part's, and a row of the strong separator only
/// the strong separator's: so each sum runs in two loops without tests, in the same order
/// as [`factor_rows`]'s one.
fn factor_part(
    pat: &Pattern,
    src: Option<&[f64]>,
    done: &[f64],
    vals: &mut [f64],
    w: &mut [f64],
    rows: Range<usize>,
    alpha: f64,
) -> std::result::Result<(), (usize, f64)> {
    let (offsets, cols) = (pat.offsets, pat.cols);
    let a = pat.split[0];
    let (first, base) = (rows.start, offsets[rows.start]);
    // Scatter index of column c: c in the strong separator, a + c - first in the part.
    let own = a.wrapping_sub(first);
    for i in rows {
        let (lo, mid, hi) = (offsets[i], pat.mid[i - a], offsets[i + 1] - 1);
        let (mine, row) = vals.split_at_mut(lo - base);
        let row = &mut row[..hi + 1 - lo];
        let m = hi - lo;
        let a_row: &[f64] = match src {
            Some(src) => &src[lo..hi + 1],
            None => &*row,
        };
        for (&c, &v) in cols[lo..mid].iter().zip(&a_row[..mid - lo]) {
            w[c as usize] = v;
        }
        for (&c, &v) in cols[mid..hi].iter().zip(&a_row[mid - lo..m]) {
            w[own.wrapping_add(c as usize)] = v;
        }
        let d = a_row[m];
        row[m] = d;
        for q in lo..hi {
            let j = cols[q] as usize;
            let (jlo, jhi) = (offsets[j], offsets[j + 1] - 1);
            let (l, wj) = if j < a {
                let mut s = w[j];
                for (&c, &v) in cols[jlo..jhi].iter().zip(&done[jlo..jhi]) {
                    s -= w[c as usize] * v;
                }
                (s / done[jhi], j)
            } else {
                let jmid = pat.mid[j - a];
                let wj = own.wrapping_add(j);
                let mut s = w[wj];
                for (&c, &v) in cols[jlo..jmid].iter().zip(&mine[jlo - base..jmid - base]) {
                    s -= w[c as usize] * v;
                }
                for (&c, &v) in cols[jmid..jhi].iter().zip(&mine[jmid - base..jhi - base]) {
                    s -= w[own.wrapping_add(c as usize)] * v;
                }
                (s / mine[jhi - base], wj)
            };
            w[wj] = l;
            row[q - lo] = l;
        }
        let mut sq = 0.0;
        for (q, &c) in (lo..hi).zip(&cols[lo..hi]) {
            let v = row[q - lo];
            sq += v * v;
            let c = c as usize;
            w[if q < mid { c } else { own.wrapping_add(c) }] = 0.0;
        }
        pivot(&mut row[m], alpha, sq, i)?;
    }
    Ok(())
}

/// Row i's pivot: L_ii = sqrt(a_ii (1 + alpha) - sq) in place of a_ii, or the row and the
/// pivot when it is not positive and finite.
#[inline(always)]
fn pivot(diag: &mut f64, alpha: f64, sq: f64, i: usize) -> std::result::Result<(), (usize, f64)> {
    let d = *diag * (1.0 + alpha) - sq;
    if !(d > 0.0 && d.is_finite()) {
        return Err((i, d));
    }
    *diag = d.sqrt();
    Ok(())
}

/// Up-looking IC(0) of `rows` into `vals`: row i of L from row i of the lower triangle (in
/// `src`, same pattern; `None`: in `vals`, each row read whole before it is overwritten)
/// and the rows of L before it. L_ij = (a_ij - sum_{k<j} L_ik L_jk) /
/// L_jj over the common pattern, the sum in increasing k; L_ii = sqrt(a_ii (1 + alpha) -
/// sum_k L_ik^2). Row i is scattered into the dense `w` (all zero on entry and on a
/// successful return), so the sums run over row j without tests: the columns of row j
/// outside row i's pattern contribute exact zeros. On failure: the row and its pivot
/// a_ii (1 + alpha) - sum_k L_ik^2.
fn factor_rows(
    offsets: &[usize],
    cols: &[u32],
    src: Option<&[f64]>,
    vals: &mut [f64],
    w: &mut [f64],
    rows: Range<usize>,
    alpha: f64,
) -> std::result::Result<(), (usize, f64)> {
    for i in rows {
        let (lo, hi) = (offsets[i], offsets[i + 1]);
        let (done, row) = vals.split_at_mut(lo);
        let row = &mut row[..hi - lo];
        let (row_cols, m) = (&cols[lo..hi - 1], hi - lo - 1);
        let a_row: &[f64] = match src {
            Some(src) => &src[lo..hi],
            None => &*row,
        };
        for (&c, &v) in row_cols.iter().zip(&a_row[..m]) {
            w[c as usize] = v;
        }
        let d = a_row[m];
        row[m] = d;
        for q in 0..m {
            let j = row_cols[q] as usize;
            let (jlo, jhi) = (offsets[j], offsets[j + 1] - 1);
            let mut s = w[j];
            // Columns of row j are < j: only entries of row i already final are read.
            for (&c, &v) in cols[jlo..jhi].iter().zip(&done[jlo..jhi]) {
                s -= w[c as usize] * v;
            }
            let l = s / done[jhi];
            w[j] = l;
            row[q] = l;
        }
        let mut sq = 0.0;
        for (&c, &v) in row_cols.iter().zip(row.iter()) {
            sq += v * v;
            w[c as usize] = 0.0;
        }
        pivot(&mut row[m], alpha, sq, i)?;
    }
    Ok(())
}
