//! Refactorisation on a kept pattern: a new matrix's values placed on an existing factor's
//! pattern and order (what falls outside is dropped and counted, [`PatternFit`]), then only
//! the numeric factorisation, into buffers kept between time steps ([`RefactorBuffers`]).

use rayon::prelude::*;
use sprs::CsMat;

use super::numeric::Factoriser;
use super::options::IcOptions;
use super::rows::{pattern_block, Ix};
use super::IncompleteCholesky;
use crate::error::{Error, Result};
use crate::operator::{CachedWeights, Form};
use crate::par::Par;

thread_local! {
    /// [`IncompleteCholesky::place`]'s column slots on this thread: u32::MAX outside a row
    /// being placed.
    static PLACE_SLOTS: std::cell::RefCell<Vec<u32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// How a new matrix fitted a kept pattern ([`IncompleteCholesky::refactor_from_weights`]).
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

/// The value buffers of a refactorisation, kept between time steps (as
/// [`crate::velocity::VelocitySolver`] does) so that
/// [`IncompleteCholesky::refactor_from_weights_reusing`] writes into memory it already has:
/// fresh pages can cost more than the factorisation's writes (`examples/step_allocations.rs`
/// measures it). Empty at first; each
/// refactorisation leaves two buffers of the factor's length here (memory that a
/// refactorisation needs anyway: the peak does not grow, what is held between steps does).
#[derive(Debug, Default)]
pub struct RefactorBuffers {
    base: Vec<f64>,
    best: Vec<f64>,
    /// The factoriser's dense scatter rows.
    w: Vec<f64>,
    wp: Vec<f64>,
}

/// Incomplete Cholesky factorises the symmetric form S of the weights, never the average A.
fn check_symmetric(w: &CachedWeights) -> Result<()> {
    if w.form() == Form::Symmetric {
        Ok(())
    } else {
        Err(Error::invalid(
            "matrix",
            "incomplete Cholesky needs the symmetric form S, not the average A",
        ))
    }
}

impl IncompleteCholesky {
    /// [`IncompleteCholesky::from_weights`], leaving the factorisation's two spare value
    /// buffers in `bufs` if given, for the next
    /// [`IncompleteCholesky::refactor_from_weights_reusing`] (the same factor).
    pub(crate) fn from_weights_leaving(
        w: &CachedWeights,
        options: &IcOptions,
        bufs: Option<&mut RefactorBuffers>,
    ) -> Result<Self> {
        check_symmetric(w)?;
        let ip = w.offsets();
        let mut f = Factoriser::from_rows(ip.len() - 1, ip, w.indices(), w.values(), options)?;
        let found = f.search(options.shift_hint)?;
        if let Some(bufs) = bufs {
            bufs.take_from(&mut f);
        }
        Ok(IncompleteCholesky::from_factoriser(f, found))
    }

    /// Factorises new values on this factor's pattern and elimination order: the symbolic
    /// part (order, pattern, level-1 fill) is kept, only the numeric factorisation runs
    /// again, its shift search starting from this factor's shift. What a time loop does
    /// between two configurations whose neighbour graphs differ by a few pairs: each
    /// entry of the new matrix's lower triangle that falls outside the kept pattern is
    /// dropped (a preconditioner may be built from an approximation of the matrix; the
    /// solver still applies the exact operator), and entries of the pattern that the new
    /// matrix lacks are zero. [`PatternFit`] counts what was dropped, so that a caller can
    /// rebuild the pattern when the graph has drifted (see [`PatternFit::dropped_fraction`]).
    ///
    /// `w` must have as many rows as this factor. On error (no shift works) this factor
    /// is consumed.
    pub fn refactor_from_weights(self, w: &CachedWeights) -> Result<(Self, PatternFit)> {
        self.refactor_from_weights_reusing(w, &mut RefactorBuffers::default())
    }

    /// [`IncompleteCholesky::refactor_from_weights`] with the factorisation's two value
    /// buffers taken from `bufs` and handed back there (the old factor's values among them):
    /// a time loop that keeps `bufs` asks the allocator for no new memory of the factor's
    /// size. The same bits as [`IncompleteCholesky::refactor_from_weights`], whatever the
    /// buffers held.
    pub fn refactor_from_weights_reusing(
        self,
        w: &CachedWeights,
        bufs: &mut RefactorBuffers,
    ) -> Result<(Self, PatternFit)> {
        check_symmetric(w)?;
        self.refactor_rows(w.offsets(), w.indices(), w.values(), bufs)
    }

    /// As [`IncompleteCholesky::refactor_from_weights`] for a symmetric sprs matrix (CSR or CSC).
    pub fn refactor(self, a: &CsMat<f64>) -> Result<(Self, PatternFit)> {
        if a.cols() != a.rows() {
            return Err(Error::invalid("matrix", "must be square"));
        }
        let bufs = &mut RefactorBuffers::default();
        self.refactor_rows(a.indptr().raw_storage(), a.indices(), a.data(), bufs)
    }

    fn refactor_rows<I: Ix>(
        self,
        ip: &[usize],
        ind: &[I],
        val: &[f64],
        bufs: &mut RefactorBuffers,
    ) -> Result<(Self, PatternFit)> {
        self.check_rows(ip)?;
        let len = self.cols.len();
        // Every entry of the pattern is written by `place`: A's value, or zero where A has
        // none. The best attempt's buffer is written whole before it is read.
        let (mut base, mut best) = (
            std::mem::take(&mut bufs.base),
            std::mem::take(&mut bufs.best),
        );
        base.resize(len, 0.0);
        best.resize(len, 0.0);
        let fit = self.place(ip, ind, val, Some(&mut base));
        let hint = self.shift;
        let rows = (std::mem::take(&mut bufs.w), std::mem::take(&mut bufs.wp));
        let scratch = self.scratch.into_inner().unwrap_or_else(|e| e.into_inner());
        let mut f = Factoriser::on_pattern(
            self.offsets,
            self.cols,
            base,
            self.vals,
            best,
            self.perm,
            self.split,
            self.mid,
            self.par,
            self.fill,
            rows,
        );
        // The same order: its inverse and the application's scratch serve the new factor.
        (f.inv, f.apply_scratch) = (self.inv, scratch);
        let found = f.search((hint > 0.0).then_some(hint))?;
        bufs.take_from(&mut f);
        Ok((IncompleteCholesky::from_factoriser(f, found), fit))
    }

    /// How the symmetric form of `w` fits this factor's pattern, without factorising: what
    /// [`IncompleteCholesky::refactor_from_weights`] would drop. A caller decides from it
    /// whether to refactor or to build anew.
    pub fn fit_of_weights(&self, w: &CachedWeights) -> Result<PatternFit> {
        self.check_rows(w.offsets())?;
        Ok(self.place(w.offsets(), w.indices(), w.values(), None))
    }

    fn check_rows(&self, ip: &[usize]) -> Result<()> {
        let n = self.offsets.len() - 1;
        if ip.len() == n + 1 {
            Ok(())
        } else {
            Err(Error::LengthMismatch {
                what: "rows of the matrix refactorised",
                expected: n,
                got: ip.len().saturating_sub(1),
            })
        }
    }

    /// Places the new matrix's values on this factor's pattern (row i of the pattern from
    /// row perm[i], its columns renumbered) into `out` (the pattern's length; `None`: only
    /// count), blocks of rows in parallel, each written in place.
    fn place<I: Ix>(
        &self,
        ip: &[usize],
        ind: &[I],
        val: &[f64],
        out: Option<&mut [f64]>,
    ) -> PatternFit {
        let n = self.offsets.len() - 1;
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
                    let len = self.offsets[r.end] - self.offsets[r.start];
                    let (head, tail) = rest.split_at_mut(len);
                    slices.push((b, Some(head)));
                    rest = tail;
                }
            }
            None => slices.extend((0..nblocks).map(|b| (b, None))),
        }
        let perm = self.perm.as_deref();
        let inv = (!self.inv.is_empty()).then_some(&self.inv[..]);
        // `slot[c]`: where column c sits in the current pattern row (u32::MAX: not in it).
        let block = |slot: &mut Vec<u32>, (b, mut out): (usize, Option<&mut [f64]>)| {
            let mut fit = PatternFit::default();
            let first = self.offsets[b * size];
            for i in rows(b) {
                let (lo, hi) = (self.offsets[i], self.offsets[i + 1]);
                for (t, &c) in self.cols[lo..hi - 1].iter().enumerate() {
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
                for &c in &self.cols[lo..hi - 1] {
                    slot[c as usize] = u32::MAX;
                }
            }
            fit
        };
        // The slots of the thread that runs a block (kept between calls: a time loop's
        // refactorisations ask for no N-sized scratch; every entry is u32::MAX between rows).
        let run = |s| {
            PLACE_SLOTS.with_borrow_mut(|slot| {
                if slot.len() < n {
                    slot.resize(n, u32::MAX);
                }
                block(slot, s)
            })
        };
        let fits: Vec<PatternFit> = match self.par {
            Par::Seq => slices.into_iter().map(run).collect(),
            Par::Rayon => slices.into_par_iter().map(run).collect(),
        };
        fits.iter().fold(PatternFit::default(), |a, f| PatternFit {
            entries: a.entries + f.entries,
            dropped: a.dropped + f.dropped,
        })
    }
}

impl RefactorBuffers {
    /// Takes the factoriser's values' buffer, its spare attempt buffer (not the best one,
    /// which becomes the factor) and its scatter rows, for a later refactorisation to write
    /// into.
    fn take_from(&mut self, f: &mut Factoriser) {
        self.base = std::mem::take(&mut f.base);
        self.best = std::mem::take(&mut f.work);
        self.w = std::mem::take(&mut f.w);
        self.wp = std::mem::take(&mut f.wp);
    }
}
