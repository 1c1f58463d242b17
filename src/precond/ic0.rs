use std::sync::Mutex;

use sprs::CsMat;

use super::Preconditioner;
use crate::error::{Error, Result};

/// The order in which [`Ic0`] eliminates the unknowns: it factorises P A P^T ~ L L^T and
/// applies P^T L^-T L^-1 P.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ic0Ordering {
    /// The matrix's own order (P = I).
    Natural,
    /// Reverse Cuthill-McKee on the matrix graph (each component from a pseudo-peripheral
    /// row, neighbours by increasing degree, ties by index).
    ReverseCuthillMcKee,
    /// The rows whose strongest normalised off-diagonal coupling
    /// max_{j != i} a_ij / sqrt(a_ii a_jj) reaches `threshold` first, then the others, each
    /// group in the matrix's order (a stable partition). A pair of nearly coincident
    /// particles has a coupling near 1 and a nearly singular 2 x 2 block; eliminated before
    /// its neighbours, its pivots are those of that block, positive and exact, instead of
    /// being computed after dropped fill of the neighbours (which makes them fail).
    StrongFirst {
        /// Coupling in (0, 1] from which a row is eliminated first.
        threshold: f64,
    },
}

impl Ic0Ordering {
    /// The default: strong couplings (>= 0.75) first. On the sheared lattice of
    /// docs/solvers.md §5 it needs no shift and cuts CG's iterations from 23 to 12 at
    /// N = 10^4 and from 64 to 26 at N = 10^5 against the natural order.
    pub const DEFAULT: Ic0Ordering = Ic0Ordering::StrongFirst { threshold: 0.75 };
}

impl Default for Ic0Ordering {
    fn default() -> Self {
        Ic0Ordering::DEFAULT
    }
}

/// How [`Ic0`] is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ic0Options {
    /// Elimination order.
    pub ordering: Ic0Ordering,
    /// A first guess for the diagonal shift (say the shift of the previous time step's
    /// factorisation, [`Ic0::shift`]); `None` starts with no shift. Only where the search
    /// starts: for a given matrix the shift found is the same whatever the hint.
    pub shift_hint: Option<f64>,
}

impl Default for Ic0Options {
    fn default() -> Self {
        Ic0Options {
            ordering: Ic0Ordering::DEFAULT,
            shift_hint: None,
        }
    }
}

/// Incomplete Cholesky with zero fill, L L^T ~ P A P^T on the pattern of the (permuted)
/// lower triangle of A, for an [`Ic0Ordering`] P; by default ([`Ic0::new`],
/// [`Ic0Ordering::DEFAULT`]) the strongly coupled rows first, which on sheared particle
/// distributions needs no shift and halves CG's iterations (docs/solvers.md §5).
///
/// When a pivot fails (non-positive or not finite), the factorisation is retried on
/// A + alpha diag(A) (Manteuffel's shift). Too large a shift spoils the preconditioner, but
/// the smallest one that works is not the best either, and each attempt is a whole
/// factorisation (the failing pivot is often near the end): on the moved 2D N = 10^6 lattice
/// of docs/benchmarks.md, 1.3e-5 (the smallest) gives 19 iterations, 3e-5 17, 1e-4 18, 3e-4
/// 22 and 1e-3 31, while on sheared lattices that need a larger shift the iterations grow
/// fast with it (N = 4e4, 160 x 256: 1e-2 → 136). So the shift is the smallest that works
/// on a grid that is coarse where that does not matter and fine where it does: 0, 1e-6,
/// 1e-5, 1e-4, then 8 points a decade up to 1, assuming that a shift that works makes every
/// larger one work. The search gallops from a hint ([`Ic0Options::shift_hint`], say the
/// previous step's shift) to a failing and a working point and bisects between them, so a
/// good hint costs two factorisations; without one (or with a zero hint) it tries no shift
/// first, then gallops from 1e-4. A failing attempt stops at its first bad pivot. The
/// result does not depend on the hint as
/// long as the assumption holds.
///
/// The lower-triangle pattern is built once (with the permutation applied), and every
/// attempt re-copies only the values. An application permutes into a scratch buffer held
/// inside (sized at the first call for a column count, then reused: no allocation).
#[derive(Debug)]
pub struct Ic0 {
    offsets: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    /// New index -> old index; `None` for the natural order.
    perm: Option<Vec<usize>>,
    shift: f64,
    attempts: usize,
    scratch: Mutex<Vec<f64>>,
}

impl Clone for Ic0 {
    fn clone(&self) -> Self {
        Ic0 {
            offsets: self.offsets.clone(),
            cols: self.cols.clone(),
            vals: self.vals.clone(),
            perm: self.perm.clone(),
            shift: self.shift,
            attempts: self.attempts,
            scratch: Mutex::new(Vec::new()),
        }
    }
}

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

impl Ic0 {
    /// Factorises the symmetric matrix `a` (CSR, or CSC, read as its transpose) in its own
    /// order, searching for the shift without a hint.
    pub fn new(a: &CsMat<f64>) -> Result<Self> {
        Self::with_options(a, &Ic0Options::default())
    }

    /// As [`Ic0::new`], the shift search starting from `hint` (see [`Ic0Options::shift_hint`]).
    pub fn with_shift_hint(a: &CsMat<f64>, hint: f64) -> Result<Self> {
        Self::with_options(
            a,
            &Ic0Options {
                shift_hint: Some(hint),
                ..Default::default()
            },
        )
    }

    /// Factorises `a` with the given options.
    pub fn with_options(a: &CsMat<f64>, options: &Ic0Options) -> Result<Self> {
        let mut f = Factoriser::new(a, options.ordering)?;
        let found = f.search(options.shift_hint)?;
        Ok(f.finish(found))
    }

    /// Factorises `a + alpha diag(a)` with exactly this shift; an error if a pivot fails.
    pub fn with_shift(a: &CsMat<f64>, ordering: Ic0Ordering, alpha: f64) -> Result<Self> {
        if !(alpha >= 0.0 && alpha.is_finite()) {
            return Err(Error::invalid("IC(0) shift", format!("{alpha}")));
        }
        let mut f = Factoriser::new(a, ordering)?;
        f.attempt(alpha).map_err(|(i, d)| {
            Error::Factorisation(format!("IC(0) with shift {alpha}: pivot {i} is {d}"))
        })?;
        std::mem::swap(&mut f.work, &mut f.best);
        Ok(f.finish(alpha))
    }

    /// The diagonal shift alpha that made the factorisation succeed (0 if none was needed).
    pub fn shift(&self) -> f64 {
        self.shift
    }

    /// How many factorisations the shift search ran (the successful one included).
    pub fn attempts(&self) -> usize {
        self.attempts
    }

    /// The elimination order (new index -> row of A), `None` for the natural order.
    pub fn permutation(&self) -> Option<&[usize]> {
        self.perm.as_deref()
    }

    /// The factor L in CSR (lower triangular, diagonal last in each row), in the elimination
    /// order.
    pub fn factor(&self) -> CsMat<f64> {
        let n = self.offsets.len() - 1;
        CsMat::new(
            (n, n),
            self.offsets.clone(),
            self.cols.clone(),
            self.vals.clone(),
        )
    }
}

/// The permuted lower-triangle pattern with the values of A, and the buffers of the attempts.
struct Factoriser {
    offsets: Vec<usize>,
    cols: Vec<usize>,
    base: Vec<f64>,
    /// The current attempt.
    work: Vec<f64>,
    /// The values of the smallest shift that worked so far.
    best: Vec<f64>,
    /// The current row scattered (zero elsewhere).
    w: Vec<f64>,
    perm: Option<Vec<usize>>,
    attempts: usize,
}

impl Factoriser {
    fn new(a: &CsMat<f64>, ordering: Ic0Ordering) -> Result<Self> {
        let n = a.rows();
        if a.cols() != n {
            return Err(Error::invalid("matrix", "must be square"));
        }
        // A symmetric matrix is its own transpose: a CSC matrix's outer slices are its rows.
        let (ip, ind, val) = (a.indptr(), a.indices(), a.data());
        let ip = ip.raw_storage();
        let perm = match ordering {
            Ic0Ordering::Natural => None,
            Ic0Ordering::ReverseCuthillMcKee => Some(rcm(n, ip, ind)),
            Ic0Ordering::StrongFirst { threshold } => {
                if !(threshold > 0.0 && threshold <= 1.0) {
                    return Err(Error::invalid(
                        "IC(0) coupling threshold",
                        format!("{threshold} must lie in (0, 1]"),
                    ));
                }
                Some(strong_first(n, ip, ind, val, threshold))
            }
        };
        let lower = (ip[n] - ip[0] + n) / 2 + n;
        let mut offsets = Vec::with_capacity(n + 1);
        let mut cols = Vec::with_capacity(lower);
        let mut base = Vec::with_capacity(lower);
        offsets.push(0);
        // Row i of the factor is row perm[i] of A, its columns renumbered by the inverse.
        let inv = perm.as_ref().map(|p| {
            let mut inv = vec![0usize; n];
            for (new, &old) in p.iter().enumerate() {
                inv[old] = new;
            }
            inv
        });
        for i in 0..n {
            let old = perm.as_ref().map_or(i, |p| p[i]);
            let (lo, hi) = (ip[old] - ip[0], ip[old + 1] - ip[0]);
            let mut d = 0.0;
            let start = cols.len();
            for q in lo..hi {
                let j = inv.as_ref().map_or(ind[q], |v| v[ind[q]]);
                if j < i {
                    cols.push(j);
                    base.push(val[q]);
                } else if j == i {
                    d = val[q];
                }
            }
            sort_segment(&mut cols[start..], &mut base[start..]);
            cols.push(i);
            base.push(d);
            offsets.push(cols.len());
        }
        let len = cols.len();
        Ok(Factoriser {
            offsets,
            cols,
            base,
            work: vec![0.0; len],
            best: vec![0.0; len],
            w: vec![0.0; n],
            perm,
            attempts: 0,
        })
    }

    /// One factorisation of the shifted matrix into `work`; on failure the failing row and
    /// its pivot.
    fn attempt(&mut self, alpha: f64) -> std::result::Result<(), (usize, f64)> {
        self.attempts += 1;
        self.work.copy_from_slice(&self.base);
        let r = factor(
            &self.offsets,
            &self.cols,
            &mut self.work,
            &mut self.w,
            alpha,
        );
        if r.is_err() {
            // The failed row leaves its scatter entries set.
            self.w.fill(0.0);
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
    /// and a working point after galloping from the hint.
    fn search(&mut self, hint: Option<f64>) -> Result<f64> {
        let top = GRID - 1;
        let (mut lo, mut hi); // lo fails (or is "below 0"), hi works.
        let start = match hint {
            Some(h) if h > 0.0 && h.is_finite() => grid_index(h),
            _ => {
                if self.works(0) {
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
                        "IC(0) failed for every diagonal shift up to {}",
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

    fn finish(self, shift: f64) -> Ic0 {
        Ic0 {
            offsets: self.offsets,
            cols: self.cols,
            vals: self.best,
            perm: self.perm,
            shift,
            attempts: self.attempts,
            scratch: Mutex::new(Vec::new()),
        }
    }
}

/// Sorts a short row segment by column (insertion sort: rows of A are normally sorted
/// already, or nearly so after a permutation).
fn sort_segment(cols: &mut [usize], vals: &mut [f64]) {
    for a in 1..cols.len() {
        let (c, v) = (cols[a], vals[a]);
        let mut b = a;
        while b > 0 && cols[b - 1] > c {
            cols[b] = cols[b - 1];
            vals[b] = vals[b - 1];
            b -= 1;
        }
        cols[b] = c;
        vals[b] = v;
    }
}

/// Up-looking IC(0) in place: row i of L from row i of the lower triangle and the rows
/// before it. L_ij = (a_ij - sum_{k<j} L_ik L_jk) / L_jj over the common pattern, the sum in
/// increasing k; L_ii = sqrt(a_ii (1 + alpha) - sum_k L_ik^2). Row i is scattered into the
/// dense `w` (all zero on entry and on a successful return), so the sums run over row j
/// without tests: the columns of row j outside row i's pattern contribute exact zeros. On
/// failure: the row and its pivot a_ii (1 + alpha) - sum_k L_ik^2.
fn factor(
    offsets: &[usize],
    cols: &[usize],
    vals: &mut [f64],
    w: &mut [f64],
    alpha: f64,
) -> std::result::Result<(), (usize, f64)> {
    let n = offsets.len() - 1;
    for i in 0..n {
        let (lo, hi) = (offsets[i], offsets[i + 1]);
        let (done, row) = vals.split_at_mut(lo);
        let row = &mut row[..hi - lo];
        let (row_cols, m) = (&cols[lo..hi - 1], hi - lo - 1);
        for (&c, &v) in row_cols.iter().zip(row.iter()) {
            w[c] = v;
        }
        for q in 0..m {
            let j = row_cols[q];
            let (jlo, jhi) = (offsets[j], offsets[j + 1] - 1);
            let mut s = w[j];
            // Columns of row j are < j: only entries of row i already final are read.
            for (&c, &v) in cols[jlo..jhi].iter().zip(&done[jlo..jhi]) {
                s -= w[c] * v;
            }
            let l = s / done[jhi];
            w[j] = l;
            row[q] = l;
        }
        let mut sq = 0.0;
        for (&c, &v) in row_cols.iter().zip(row.iter()) {
            sq += v * v;
            w[c] = 0.0;
        }
        let d = row[m] * (1.0 + alpha) - sq;
        if !(d > 0.0 && d.is_finite()) {
            return Err((i, d));
        }
        row[m] = d.sqrt();
    }
    Ok(())
}

/// Reverse Cuthill-McKee: new index -> old index.
fn rcm(n: usize, ip: &[usize], ind: &[usize]) -> Vec<usize> {
    let o = ip[0];
    let degree = |i: usize| ip[i + 1] - ip[i];
    let mut order = Vec::with_capacity(n);
    let mut seen = vec![false; n];
    let mut level = vec![usize::MAX; n];
    let mut nbrs: Vec<usize> = Vec::new();
    // Breadth-first levels from `root`; returns (last level's least-degree row, depth).
    let bfs = |root: usize, level: &mut [usize], touched: &mut Vec<usize>| -> (usize, usize) {
        touched.clear();
        touched.push(root);
        level[root] = 0;
        let mut head = 0;
        while head < touched.len() {
            let i = touched[head];
            head += 1;
            for &j in &ind[ip[i] - o..ip[i + 1] - o] {
                if level[j] == usize::MAX {
                    level[j] = level[i] + 1;
                    touched.push(j);
                }
            }
        }
        let depth = level[*touched.last().unwrap()];
        let far = touched
            .iter()
            .copied()
            .filter(|&j| level[j] == depth)
            .min_by_key(|&j| (degree(j), j))
            .unwrap();
        for &j in touched.iter() {
            level[j] = usize::MAX;
        }
        (far, depth)
    };
    let mut touched = Vec::new();
    for start in 0..n {
        if seen[start] {
            continue;
        }
        // Pseudo-peripheral root (George-Liu), a few sweeps at most.
        let mut root = start;
        let (mut far, mut depth) = bfs(root, &mut level, &mut touched);
        for _ in 0..4 {
            let (f2, d2) = bfs(far, &mut level, &mut touched);
            if d2 <= depth {
                break;
            }
            root = far;
            far = f2;
            depth = d2;
        }
        let first = order.len();
        order.push(root);
        seen[root] = true;
        let mut head = first;
        while head < order.len() {
            let i = order[head];
            head += 1;
            nbrs.clear();
            nbrs.extend(
                ind[ip[i] - o..ip[i + 1] - o]
                    .iter()
                    .copied()
                    .filter(|&j| !seen[j]),
            );
            nbrs.sort_unstable_by_key(|&j| (degree(j), j));
            for &j in &nbrs {
                seen[j] = true;
                order.push(j);
            }
        }
    }
    order.reverse();
    order
}

/// The rows with a normalised coupling >= `threshold` first, each group in the natural order.
fn strong_first(n: usize, ip: &[usize], ind: &[usize], val: &[f64], threshold: f64) -> Vec<usize> {
    let o = ip[0];
    let mut diag = vec![0.0; n];
    for (i, d) in diag.iter_mut().enumerate() {
        for q in ip[i] - o..ip[i + 1] - o {
            if ind[q] == i {
                *d = val[q];
            }
        }
    }
    // a_ij >= t sqrt(a_ii a_jj)  <=>  a_ij^2 >= t^2 a_ii a_jj (a_ij > 0): no square roots.
    let t2 = threshold * threshold;
    let strong: Vec<bool> = (0..n)
        .map(|i| {
            (ip[i] - o..ip[i + 1] - o).any(|q| {
                let j = ind[q];
                j != i && val[q] > 0.0 && val[q] * val[q] >= t2 * diag[i] * diag[j]
            })
        })
        .collect();
    let mut order: Vec<usize> = (0..n).filter(|&i| strong[i]).collect();
    order.extend((0..n).filter(|&i| !strong[i]));
    order
}

/// Forward and backward substitution in place on the row-major block `z` of `k` columns.
fn solve_in_place(offsets: &[usize], cols: &[usize], vals: &[f64], z: &mut [f64], k: usize) {
    match k {
        1 => solve_columns::<1>(offsets, cols, vals, z),
        2 => solve_columns::<2>(offsets, cols, vals, z),
        3 => solve_columns::<3>(offsets, cols, vals, z),
        _ => solve_any(offsets, cols, vals, z, k),
    }
}

/// [`solve_any`] with the column count fixed at compile time: one pass over each row of L
/// serves all `K` columns (register accumulators, one contiguous load per entry). Each column
/// sees the same operations in the same order, so the bits are those of `solve_any`.
fn solve_columns<const K: usize>(offsets: &[usize], cols: &[usize], vals: &[f64], z: &mut [f64]) {
    let n = offsets.len() - 1;
    for i in 0..n {
        let (lo, hi) = (offsets[i], offsets[i + 1]);
        let mut s: [f64; K] = z[i * K..][..K].try_into().expect("K entries");
        for p in lo..hi - 1 {
            let v = vals[p];
            let zj: &[f64; K] = z[cols[p] * K..][..K].try_into().expect("K entries");
            for c in 0..K {
                s[c] -= v * zj[c];
            }
        }
        let d = vals[hi - 1];
        for c in 0..K {
            z[i * K + c] = s[c] / d;
        }
    }
    for i in (0..n).rev() {
        let (lo, hi) = (offsets[i], offsets[i + 1]);
        let d = vals[hi - 1];
        let mut zi = [0.0; K];
        for c in 0..K {
            zi[c] = z[i * K + c] / d;
            z[i * K + c] = zi[c];
        }
        for p in lo..hi - 1 {
            let v = vals[p];
            let zj = &mut z[cols[p] * K..][..K];
            for c in 0..K {
                zj[c] -= v * zi[c];
            }
        }
    }
}

/// L L^T z = z in place for any column count.
fn solve_any(offsets: &[usize], cols: &[usize], vals: &[f64], z: &mut [f64], k: usize) {
    let n = offsets.len() - 1;
    for i in 0..n {
        let (lo, hi) = (offsets[i], offsets[i + 1]);
        for c in 0..k {
            let mut s = z[i * k + c];
            for p in lo..hi - 1 {
                s -= vals[p] * z[cols[p] * k + c];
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
                z[cols[p] * k + c] -= vals[p] * zi;
            }
        }
    }
}

impl Preconditioner for Ic0 {
    fn apply(&self, r: &[f64], z: &mut [f64], k: usize) {
        match &self.perm {
            None => {
                z.copy_from_slice(r);
                solve_in_place(&self.offsets, &self.cols, &self.vals, z, k);
            }
            Some(p) => {
                let mut y = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
                y.resize(r.len(), 0.0); // allocates only when the column count grows
                for (i, &old) in p.iter().enumerate() {
                    y[i * k..(i + 1) * k].copy_from_slice(&r[old * k..(old + 1) * k]);
                }
                solve_in_place(&self.offsets, &self.cols, &self.vals, &mut y, k);
                for (i, &old) in p.iter().enumerate() {
                    z[old * k..(old + 1) * k].copy_from_slice(&y[i * k..(i + 1) * k]);
                }
            }
        }
    }
    fn name(&self) -> &str {
        "ic0"
    }
    fn diagonal_shift(&self) -> Option<f64> {
        Some(self.shift)
    }
}

#[cfg(test)]
mod column_tests {
    use super::{solve_any, solve_columns};

    /// The fixed-width triangular solves give the bits of the general one for 1, 2 and 3
    /// columns (a lower-triangular factor with a few entries per row, values of both signs).
    #[test]
    fn fixed_width_solves_equal_the_general_one_bit_for_bit() {
        let n: usize = 50;
        let (mut offsets, mut cols, mut vals) = (vec![0], Vec::new(), Vec::new());
        for i in 0..n {
            for j in [i.wrapping_sub(7), i.wrapping_sub(3), i.wrapping_sub(1)] {
                if j < i {
                    cols.push(j);
                    vals.push(0.1 + ((i * 31 + j * 17) % 13) as f64 / 20.0 - 0.3);
                }
            }
            cols.push(i);
            vals.push(1.5 + (i % 5) as f64 * 0.1);
            offsets.push(cols.len());
        }
        for k in 1..=3 {
            let z0: Vec<f64> = (0..n * k).map(|q| ((q * 37) % 29) as f64 - 14.0).collect();
            let (mut a, mut b) = (z0.clone(), z0);
            solve_any(&offsets, &cols, &vals, &mut a, k);
            match k {
                1 => solve_columns::<1>(&offsets, &cols, &vals, &mut b),
                2 => solve_columns::<2>(&offsets, &cols, &vals, &mut b),
                _ => solve_columns::<3>(&offsets, &cols, &vals, &mut b),
            }
            assert!(
                a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "k = {k}"
            );
            assert!(a.iter().all(|x| x.is_finite()));
        }
    }
}
