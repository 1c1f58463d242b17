//! A matrix's values placed on a factor's pattern: row i of the pattern from row perm[i] of
//! A, its columns renumbered by the inverse; zero at the fill, and A's lower entries that the
//! pattern lacks dropped and counted ([`PatternFit`]). The symbolic part places A's values so
//! once, a failed in-place attempt of the shift search places them again, and a
//! refactorisation places a new matrix on a kept pattern.

use rayon::prelude::*;
use sprs::CsMat;

use super::rows::{pattern_block, Ix};
use crate::operator::CachedWeights;
use crate::par::Par;

thread_local! {
    /// [`place`]'s column slots on this thread: u32::MAX outside a row being placed.
    static PLACE_SLOTS: std::cell::RefCell<Vec<u32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// How a new matrix fitted a kept pattern
/// ([`IncompleteCholesky::refactor_from_weights`](super::IncompleteCholesky::refactor_from_weights)).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PatternFit {
    /// Entries of the new matrix's strict lower triangle.
    pub entries: usize,
    /// Of these, the ones outside the kept pattern, dropped from the factorisation.
    pub dropped: usize,
}

impl PatternFit {
    /// `dropped / entries` (0 for a matrix with no off-diagonal entries).
    pub fn dropped_fraction(&self) -> f64 {
        if self.entries == 0 {
            0.0
        } else {
            self.dropped as f64 / self.entries as f64
        }
    }
}

/// The rows of a symmetric input matrix: offsets `ip` (n + 1, possibly not starting at
/// zero), column indices `ind`, values `val`.
#[derive(Clone, Copy)]
pub(super) struct Rows<'a, I> {
    pub(super) ip: &'a [usize],
    pub(super) ind: &'a [I],
    pub(super) val: &'a [f64],
}

impl<'a> Rows<'a, usize> {
    /// The rows of a symmetric sprs matrix (CSR, or CSC read as its transpose: a symmetric
    /// matrix's outer slices are its rows).
    pub(super) fn of_csr(a: &'a CsMat<f64>) -> Self {
        Rows {
            ip: a.indptr().into_raw_storage(),
            ind: a.indices(),
            val: a.data(),
        }
    }
}

impl<'a> Rows<'a, u32> {
    /// The rows of the stored weights, read in place.
    pub(super) fn of_weights(w: &'a CachedWeights) -> Self {
        Rows {
            ip: w.offsets(),
            ind: w.indices(),
            val: w.values(),
        }
    }
}

impl<I> Rows<'_, I> {
    /// The number of rows.
    pub(super) fn n(&self) -> usize {
        self.ip.len() - 1
    }
}

/// A factor's pattern as [`place`] reads it.
pub(super) struct Layout<'a> {
    /// The pattern's rows, the diagonal last in each.
    pub(super) offsets: &'a [usize],
    pub(super) cols: &'a [u32],
    /// New index -> row of A; `None` for the natural order.
    pub(super) perm: Option<&'a [usize]>,
    /// Row of A -> new index (with `perm`).
    pub(super) inv: Option<&'a [usize]>,
    pub(super) par: Par,
}

impl<'a> Layout<'a> {
    /// The layout of a pattern in the order `perm` whose inverse is `inv` (read only with
    /// `perm`: empty, or anything, for the natural order).
    pub(super) fn new(
        offsets: &'a [usize],
        cols: &'a [u32],
        perm: Option<&'a [usize]>,
        inv: &'a [usize],
        par: Par,
    ) -> Self {
        Layout {
            offsets,
            cols,
            perm,
            inv: perm.map(|_| inv),
            par,
        }
    }
}

/// Places A's values on the pattern into `out` (the pattern's length; `None`: only count),
/// blocks of rows in parallel, each written in place. Every entry of `out` is written: A's
/// value, or zero where A has none.
pub(super) fn place<I: Ix>(layout: &Layout, a: Rows<I>, out: Option<&mut [f64]>) -> PatternFit {
    let Layout {
        offsets,
        cols,
        perm,
        inv,
        par,
    } = *layout;
    let Rows { ip, ind, val } = a;
    let n = offsets.len() - 1;
    let o = ip[0];
    let size = pattern_block(n);
    let nblocks = n.div_ceil(size);
    let rows = |b: usize| b * size..n.min((b + 1) * size);
    let mut slices: Vec<(usize, Option<&mut [f64]>)> = Vec::with_capacity(nblocks);
    match out {
        Some(out) => {
            let mut rest = out;
            for b in 0..nblocks {
                let r = rows(b);
                let len = offsets[r.end] - offsets[r.start];
                let (head, tail) = rest.split_at_mut(len);
                slices.push((b, Some(head)));
                rest = tail;
            }
        }
        None => slices.extend((0..nblocks).map(|b| (b, None))),
    }
    // `slot[c]`: where column c sits in the current pattern row (u32::MAX: not in it).
    let block = |slot: &mut Vec<u32>, (b, mut out): (usize, Option<&mut [f64]>)| {
        let mut fit = PatternFit::default();
        let first = offsets[b * size];
        for i in rows(b) {
            let (lo, hi) = (offsets[i], offsets[i + 1]);
            for (t, &c) in cols[lo..hi - 1].iter().enumerate() {
                slot[c as usize] = t as u32;
            }
            let old = perm.map_or(i, |p| p[i]);
            let mut row = out.as_deref_mut().map(|v| &mut v[lo - first..hi - first]);
            if let Some(row) = row.as_deref_mut() {
                row.fill(0.0); // the fill entries (and a reused buffer's old values)
            }
            for q in ip[old] - o..ip[old + 1] - o {
                let j = inv.map_or(ind[q].ix(), |v| v[ind[q].ix()]);
                if j < i {
                    fit.entries += 1;
                    match slot[j] {
                        u32::MAX => fit.dropped += 1,
                        t => {
                            if let Some(row) = row.as_deref_mut() {
                                row[t as usize] = val[q];
                            }
                        }
                    }
                } else if j == i {
                    if let Some(row) = row.as_deref_mut() {
                        row[hi - 1 - lo] = val[q];
                    }
                }
            }
            for &c in &cols[lo..hi - 1] {
                slot[c as usize] = u32::MAX;
            }
        }
        fit
    };
    // The slots of the thread that runs a block (kept between calls: a time loop's
    // placements ask for no N-sized scratch; every entry is u32::MAX between rows).
    let run = |s| {
        PLACE_SLOTS.with_borrow_mut(|slot| {
            if slot.len() < n {
                slot.resize(n, u32::MAX);
            }
            block(slot, s)
        })
    };
    let fits: Vec<PatternFit> = match par {
        Par::Seq => slices.into_iter().map(run).collect(),
        Par::Rayon => slices.into_par_iter().map(run).collect(),
    };
    fits.iter().fold(PatternFit::default(), |a, f| PatternFit {
        entries: a.entries + f.entries,
        dropped: a.dropped + f.dropped,
    })
}
