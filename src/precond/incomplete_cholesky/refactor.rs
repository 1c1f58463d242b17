//! Refactorisation on a kept pattern: a new matrix's values placed on an existing factor's
//! pattern and order (what falls outside is dropped and counted, [`PatternFit`]), then only
//! the numeric factorisation, into buffers kept between time steps ([`RefactorBuffers`]).

use sprs::CsMat;

use super::numeric::Factoriser;
use super::options::IcOptions;
use super::place::{place, Layout, PatternFit, Rows};
use super::rows::Ix;
use super::IncompleteCholesky;
use crate::error::{Error, Result};
use crate::operator::{CachedWeights, Form};

/// The spare buffers of a refactorisation, kept between time steps (as
/// [`crate::velocity::VelocitySolver`] does) so that
/// [`IncompleteCholesky::refactor_from_weights_reusing`] writes into memory it already has:
/// fresh pages can cost more than the factorisation's writes (`examples/step_allocations.rs`
/// measures it). A refactorisation writes the new matrix over the old factor's values and
/// factorises them in place when no shift is needed; a shift search needs two more buffers
/// of the factor's length, which it leaves here for the next one (memory such a search needs
/// anyway: the peak does not grow, what is held between steps does). Empty at first.
#[derive(Debug, Default)]
pub struct RefactorBuffers {
    /// The attempt buffers of a shift search (each empty or the factor's length).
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
        let a = Rows::of_weights(w);
        let mut f = Factoriser::from_rows(a, options)?;
        let found = f.search(options.shift_hint, a)?;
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
        self.refactor_rows(Rows::of_weights(w), bufs)
    }

    /// As [`IncompleteCholesky::refactor_from_weights`] for a symmetric sprs matrix (CSR or CSC).
    pub fn refactor(self, a: &CsMat<f64>) -> Result<(Self, PatternFit)> {
        if a.cols() != a.rows() {
            return Err(Error::invalid("matrix", "must be square"));
        }
        let bufs = &mut RefactorBuffers::default();
        self.refactor_rows(Rows::of_csr(a), bufs)
    }

    fn refactor_rows<I: Ix>(
        mut self,
        a: Rows<I>,
        bufs: &mut RefactorBuffers,
    ) -> Result<(Self, PatternFit)> {
        self.check_rows(a.ip)?;
        // The new matrix's values take the old factor's place (every entry is written by
        // `place`: A's value, or zero where A has none); the spare buffers of an earlier
        // search, if any, serve the attempts that need them.
        let mut base = std::mem::take(&mut self.vals);
        let fit = place(&self.layout(), a, Some(&mut base));
        let (work, best) = (
            std::mem::take(&mut bufs.base),
            std::mem::take(&mut bufs.best),
        );
        let hint = self.shift;
        let rows = (std::mem::take(&mut bufs.w), std::mem::take(&mut bufs.wp));
        let scratch = self.scratch.into_inner().unwrap_or_else(|e| e.into_inner());
        let mut f = Factoriser::on_pattern(
            self.offsets,
            self.cols,
            base,
            work,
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
        let found = f.search((hint > 0.0).then_some(hint), a)?;
        bufs.take_from(&mut f);
        Ok((IncompleteCholesky::from_factoriser(f, found), fit))
    }

    /// How the symmetric form of `w` fits this factor's pattern, without factorising: what
    /// [`IncompleteCholesky::refactor_from_weights`] would drop. A caller decides from it
    /// whether to refactor or to build anew.
    pub fn fit_of_weights(&self, w: &CachedWeights) -> Result<PatternFit> {
        self.check_rows(w.offsets())?;
        Ok(place(&self.layout(), Rows::of_weights(w), None))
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

    /// This factor's pattern and order, as [`place`] reads them.
    fn layout(&self) -> Layout<'_> {
        Layout::new(
            &self.offsets,
            &self.cols,
            self.perm.as_deref(),
            &self.inv,
            self.par,
        )
    }
}

impl RefactorBuffers {
    /// Takes the factoriser's buffers but the best one (which becomes the factor): A's
    /// values, or an empty buffer after an in-place success, the spare attempt buffer and
    /// the scatter rows, for a later refactorisation to write into.
    fn take_from(&mut self, f: &mut Factoriser) {
        self.base = std::mem::take(&mut f.base);
        self.best = std::mem::take(&mut f.work);
        self.w = std::mem::take(&mut f.w);
        self.wp = std::mem::take(&mut f.wp);
    }
}
