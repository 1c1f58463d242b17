//! Incomplete Cholesky, IC(0) and IC(1) ([`IncompleteCholesky`]), in phases:
//!
//! - [`options`]: the public settings, [`IcOrdering`], [`IcFill`], [`IcOptions`];
//! - [`clusters`] and [`ordering`]: the strongly coupled rows and their clusters, and the
//!   elimination orders built from them and the matrix graph;
//! - [`symbolic`]: the factor's pattern in the elimination order;
//! - [`place`]: A's values placed on a pattern (built, re-placed after a failed attempt in
//!   place, or refactorised);
//! - [`numeric`]: the factorisation on that pattern and the search for the diagonal shift;
//! - [`refactor`]: a new matrix factorised on a kept pattern ([`PatternFit`],
//!   [`RefactorBuffers`]);
//! - [`triangular`]: the application, forward and backward sweeps;
//! - [`rows`]: the column index type and the parallel loops the phases share.
//!
//! This file holds the type, its constructors and its accessors.

mod clusters;
mod numeric;
mod options;
mod ordering;
mod place;
mod refactor;
mod rows;
mod symbolic;
mod triangular;

use std::sync::Mutex;

use sprs::CsMat;

use self::numeric::Factoriser;
use self::ordering::inverse;
use self::place::Rows;
use crate::error::{Error, Result};
use crate::operator::CachedWeights;
use crate::par::Par;

pub use self::options::{IcFill, IcOptions, IcOrdering};
pub use self::place::PatternFit;
pub use self::refactor::RefactorBuffers;

/// Incomplete Cholesky with zero fill, L L^T ~ P A P^T on the pattern of the (permuted)
/// lower triangle of A, for an [`IcOrdering`] P; by default ([`IncompleteCholesky::new`],
/// [`IcOrdering::DEFAULT`]) the strongly coupled rows first, which on sheared particle
/// distributions needs no shift and halves CG's iterations (docs/solvers.md §5), and in
/// blocks of clusters of strongly coupled rows ([`IcOptions::cluster_coupling`]: the
/// pattern of each cluster's rows is the union of theirs), which keeps the iterations from
/// growing with N where particles crowd together (13 → 16 from N = 10^4 to 10^5 on the
/// sheared lattices of docs/solvers.md §5, against 14 → 33 pointwise). With
/// [`IcOptions::fill`] = [`IcFill::Level1`] the same factoriser keeps the level-1 fill as
/// well (IC(1), the preconditioner `ic1`); everything below holds for both.
///
/// When a pivot fails (non-positive or not finite), the factorisation is retried on
/// A + alpha diag(A) (Manteuffel's shift). Too large a shift spoils the preconditioner, but
/// the smallest one that works is not the best either, and each attempt is a whole
/// factorisation (the failing pivot is often near the end): on a moved 2D lattice the
/// smallest shift, 1.3e-5, gives 19 CG iterations, 3e-5 gives 17 and 1e-3 31, and on
/// sheared lattices that need a larger shift the iterations grow fast with it
/// (docs/solvers.md §5). So the shift is the smallest that works on a grid that is coarse
/// where that does not matter and fine where it does: 0, 1e-6, 1e-5, 1e-4, then 8 points a
/// decade up to 1, assuming that a shift that works makes every larger one work. The search
/// gallops from a hint ([`IcOptions::shift_hint`], say the previous step's shift) to a
/// failing and a working point and bisects between them, so a good hint costs two
/// factorisations; without one (or with a zero hint) it tries no shift first, then gallops
/// from 1e-4. A failing attempt stops at its first bad pivot (of each part, for a
/// partitioned order). The result does not depend on the hint as long as the assumption
/// holds.
///
/// The lower-triangle pattern is built once (with the permutation applied) and A's values
/// placed on it; the first attempt (no shift) factorises them in place, so that where no
/// shift is needed the factorisation holds 12 bytes an entry (u32 column, f64 value), and
/// only a failed first attempt places A's values again and allocates the two attempt
/// buffers of the rest of the search (28 bytes an entry). An application reads r through
/// the permutation in its forward sweep (which gathers along the rows of L) and writes z
/// through the inverse after its backward sweep (which scatters them), into and out of a
/// scratch buffer held inside (sized at the first call for a column count, then reused: no
/// allocation). The sweeps run on one thread, except
/// for [`IcOrdering::Partitioned`], whose parts run in parallel (times in docs/solvers.md
/// §5).
///
/// ```
/// use lmc_sph::operator::SparseOperator;
/// use lmc_sph::precond::{Identity, IncompleteCholesky};
/// use lmc_sph::prelude::*;
/// use lmc_sph::solver::{cg, LinearSystem, Workspace};
/// let positions: Vec<[f64; 2]> = (0..400)
///     .map(|k| [(k % 20) as f64 / 20.0, (k / 20) as f64 / 20.0])
///     .collect();
/// let particles = Particles::uniform(positions, 1.0 / 400.0, 0.05).unwrap();
/// let kernel = Kernel::new(KernelKind::Gaussian, 2).unwrap();
/// let config = Configuration::new(particles, Domain::periodic_unit(), kernel, Par::Rayon).unwrap();
/// let s = lmc_sph::operator::assemble_sparse(&config, Form::Symmetric);
/// let ic = IncompleteCholesky::new(&s).unwrap();
/// assert_eq!(ic.name(), "ic0");
///
/// // M^-1 is symmetric positive definite: r . M^-1 r > 0.
/// let b: Vec<f64> = (0..config.len()).map(|i| (0.37 * i as f64).sin()).collect();
/// let mut z = vec![0.0; b.len()];
/// ic.apply(&b, &mut z, 1);
/// assert!(b.iter().zip(&z).map(|(r, z)| r * z).sum::<f64>() > 0.0);
///
/// // As CG's preconditioner on S x = b, it converges in fewer iterations than none.
/// let op = SparseOperator::new(s, Par::Rayon).unwrap();
/// let sys = LinearSystem { op: &op, b: &b, ncols: 1, weights: None };
/// let iterations = |pc: &dyn Preconditioner| {
///     let mut x = vec![0.0; b.len()];
///     let mut ws = Workspace::new(Par::Rayon);
///     let stats = cg(&sys, pc, &mut x, &SolverOptions::default(), &mut ws, None).unwrap();
///     assert_eq!(stats.reason, Some(StopReason::Converged));
///     stats.iterations
/// };
/// let (with_ic, without) = (iterations(&ic), iterations(&Identity));
/// assert!(with_ic < without, "{with_ic} against {without}");
/// ```
#[derive(Debug)]
pub struct IncompleteCholesky {
    /// L's rows: `offsets`, `cols`, `vals`, the diagonal last in each row.
    offsets: Vec<usize>,
    cols: Vec<u32>,
    vals: Vec<f64>,
    /// New index -> old index; `None` for the natural order.
    perm: Option<Vec<usize>>,
    /// Old index -> new index (empty for the natural order).
    inv: Vec<usize>,
    /// See [`IncompleteCholesky::parts`].
    split: Vec<usize>,
    /// See [`Pattern::mid`](numeric::Pattern::mid).
    mid: Vec<usize>,
    par: Par,
    fill: IcFill,
    shift: f64,
    attempts: usize,
    scratch: Mutex<Vec<f64>>,
}

impl Clone for IncompleteCholesky {
    fn clone(&self) -> Self {
        IncompleteCholesky {
            offsets: self.offsets.clone(),
            cols: self.cols.clone(),
            vals: self.vals.clone(),
            perm: self.perm.clone(),
            inv: self.inv.clone(),
            split: self.split.clone(),
            mid: self.mid.clone(),
            par: self.par,
            fill: self.fill,
            shift: self.shift,
            attempts: self.attempts,
            scratch: Mutex::new(Vec::new()),
        }
    }
}

impl IncompleteCholesky {
    /// Factorises the symmetric matrix `a` (CSR, or CSC, read as its transpose) in the
    /// default order, searching for the shift without a hint.
    pub fn new(a: &CsMat<f64>) -> Result<Self> {
        Self::with_options(a, &IcOptions::default())
    }

    /// As [`IncompleteCholesky::new`], the shift search starting from `hint` (see
    /// [`IcOptions::shift_hint`]).
    pub fn with_shift_hint(a: &CsMat<f64>, hint: f64) -> Result<Self> {
        Self::with_options(
            a,
            &IcOptions {
                shift_hint: Some(hint),
                ..Default::default()
            },
        )
    }

    /// Factorises `a` with the given options.
    pub fn with_options(a: &CsMat<f64>, options: &IcOptions) -> Result<Self> {
        let mut f = Factoriser::new(a, options)?;
        let found = f.search(options.shift_hint, Rows::of_csr(a))?;
        Ok(Self::from_factoriser(f, found))
    }

    /// Factorises the symmetric operator S held by cached weights
    /// ([`Form::Symmetric`](crate::operator::Form::Symmetric)) with the given options,
    /// reading its CSR arrays in place: the same factor, bit for bit, as
    /// [`IncompleteCholesky::with_options`] on [`CachedWeights::to_csr`], without copying
    /// the weights into a sprs matrix (with usize indices) first. An error for the averaging
    /// form (A is not symmetric).
    pub fn from_weights(w: &CachedWeights, options: &IcOptions) -> Result<Self> {
        Self::from_weights_leaving(w, options, None)
    }

    /// Factorises `a + alpha diag(a)` with exactly this shift and the other `options` (their
    /// shift hint unused); an error if a pivot fails.
    pub fn with_shift(a: &CsMat<f64>, options: &IcOptions, alpha: f64) -> Result<Self> {
        if !(alpha >= 0.0 && alpha.is_finite()) {
            return Err(Error::invalid("IC shift", format!("{alpha}")));
        }
        let mut f = Factoriser::new(a, options)?;
        f.attempt_in_place(alpha, Rows::of_csr(a))
            .map_err(|(i, d)| {
                Error::Factorisation(format!(
                    "{} with shift {alpha}: pivot {i} is {d}",
                    f.fill.label()
                ))
            })?;
        Ok(Self::from_factoriser(f, alpha))
    }

    /// The diagonal shift alpha that made the factorisation succeed (0 if none was needed).
    pub fn shift(&self) -> f64 {
        self.shift
    }

    /// The fill the factor keeps.
    pub fn fill(&self) -> IcFill {
        self.fill
    }

    /// Entries of the factor L (its diagonal included).
    pub fn factor_nnz(&self) -> usize {
        self.cols.len()
    }

    /// How many factorisations the shift search ran (the successful one included).
    pub fn attempts(&self) -> usize {
        self.attempts
    }

    /// The elimination order (new index -> row of A), `None` for the natural order.
    pub fn permutation(&self) -> Option<&[usize]> {
        self.perm.as_deref()
    }

    /// The boundaries, in the elimination order, of the parts that factorise and solve in
    /// parallel (`[e_0, e_1, ..., e_P]`, part p the rows `e_p..e_{p+1}`); the rows before
    /// `e_0` and from `e_P` on (the separator) are sequential. `[0]` for an order without
    /// parts.
    pub fn parts(&self) -> &[usize] {
        &self.split
    }

    /// The factor L in CSR (lower triangular, diagonal last in each row), in the elimination
    /// order.
    pub fn factor(&self) -> CsMat<f64> {
        let n = self.offsets.len() - 1;
        CsMat::new(
            (n, n),
            self.offsets.clone(),
            self.cols.iter().map(|&c| c as usize).collect(),
            self.vals.clone(),
        )
    }

    /// The factor of a finished search: the factoriser's best values, found at `shift`.
    fn from_factoriser(f: Factoriser, shift: f64) -> Self {
        let n = f.offsets.len() - 1;
        let inv = match f.perm.as_deref() {
            Some(_) if f.inv.len() == n => f.inv,
            Some(p) => inverse(p),
            None => Vec::new(),
        };
        IncompleteCholesky {
            offsets: f.offsets,
            cols: f.cols,
            vals: f.best,
            perm: f.perm,
            inv,
            split: f.split,
            mid: f.mid,
            par: f.par,
            fill: f.fill,
            shift,
            attempts: f.attempts,
            scratch: Mutex::new(f.apply_scratch),
        }
    }
}
