//! Bookkeeping shared by every method: input checks, per-column tolerances, counts, history,
//! the monitor, the final fresh residual and the Ok / Err decision.

use std::time::Instant;

use super::blas::{all_finite, gather_cols, scatter_cols, sub_from, Reducer};
use super::monitor::{Control, Monitor, Progress};
use super::{LinearSystem, SolveStats, SolverOptions, StopReason};
use crate::error::{check_len, Error, Result};
use crate::par::Par;
use crate::precond::Preconditioner;

pub(crate) struct Tracker<'s, 'm> {
    pub sys: &'s LinearSystem<'s>,
    pub opts: SolverOptions,
    pub par: Par,
    pub ncols: usize,
    /// ||W b_c||.
    pub bnorm: Vec<f64>,
    /// max(rtol ||W b_c||, atol).
    pub target: Vec<f64>,
    /// Latest monitored relative residual per column.
    pub rel: Vec<f64>,
    /// Columns still iterating.
    pub active: Vec<bool>,
    /// Scratch for per-column norms.
    pub tmp: Vec<f64>,
    /// Scratch for the indices of the active columns.
    cols: Vec<usize>,
    pub stats: SolveStats,
    start: Instant,
    monitor: Option<Monitor<'m>>,
}

impl<'s, 'm> Tracker<'s, 'm> {
    /// Checks the input, zeroes the columns with b = 0 and fixes the targets.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        solver: &str,
        pc: &dyn Preconditioner,
        sys: &'s LinearSystem<'s>,
        x: &mut [f64],
        opts: &SolverOptions,
        reducer: &mut Reducer,
        par: Par,
        monitor: Option<Monitor<'m>>,
    ) -> Result<Self> {
        opts.validate()?;
        let n = sys.op.nrows();
        let k = sys.ncols;
        if k == 0 {
            return Err(Error::invalid("ncols", "at least one column"));
        }
        if n == 0 {
            return Err(Error::Empty);
        }
        check_len("right-hand side", n * k, sys.b.len())?;
        check_len("initial guess", n * k, x.len())?;
        crate::error::check_finite("right-hand side", sys.b)?;
        crate::error::check_finite("initial guess", x)?;
        if let Some(w) = sys.weights {
            check_len("residual weights", n, w.len())?;
            crate::error::check_positive("residual weight", w)?;
        }
        let mut bnorm = vec![0.0; k];
        reducer.norm(sys.b, sys.weights, &mut bnorm);
        let largest = bnorm.iter().fold(0.0f64, |m, &b| m.max(b));
        let target: Vec<f64> = bnorm
            .iter()
            .map(|&b| (opts.rtol * if opts.joint { largest } else { b }).max(opts.atol))
            .collect();
        let mut active = vec![true; k];
        for c in 0..k {
            if bnorm[c] == 0.0 {
                // A nonsingular operator maps only 0 to 0: the answer is exact.
                for i in 0..n {
                    x[i * k + c] = 0.0;
                }
                active[c] = false;
            }
        }
        let mut history = Vec::new();
        if opts.record_history {
            history.reserve_exact(opts.max_iter + 1);
        }
        Ok(Tracker {
            sys,
            opts: *opts,
            par,
            ncols: k,
            bnorm,
            target,
            rel: vec![0.0; k],
            active,
            tmp: vec![0.0; k],
            cols: Vec::with_capacity(k),
            stats: SolveStats {
                solver: solver.to_string(),
                precond: pc.name().to_string(),
                residual_history: history,
                ..Default::default()
            },
            start: Instant::now(),
            monitor,
        })
    }

    /// y = Op x, counted.
    #[inline]
    pub fn apply(&mut self, x: &[f64], y: &mut [f64]) {
        self.stats.operator_applications += 1;
        self.sys.op.apply(x, y, self.ncols);
    }

    /// z = M^-1 r, counted.
    #[inline]
    pub fn precond(&mut self, pc: &dyn Preconditioner, r: &[f64], z: &mut [f64]) {
        self.stats.precond_applications += 1;
        pc.apply(r, z, self.ncols);
    }

    /// y = Op x on the active columns only, the others of y zero (their values are not
    /// used: their coefficients are zero), counted. Once some columns have converged, their
    /// work is skipped: the active columns are packed into `packed` (the workspace's two
    /// blocks of N x (ncols - 1)), applied, and unpacked. Every operator and preconditioner
    /// acts on each column alone, so the active columns get what a full application gives.
    pub fn apply_active(&mut self, x: &[f64], y: &mut [f64], packed: &mut [Vec<f64>; 2]) {
        self.stats.operator_applications += 1;
        let op = self.sys.op;
        self.on_active(x, y, packed, |xa, ya, ka| op.apply(xa, ya, ka));
    }

    /// z = M^-1 r on the active columns only, as [`Tracker::apply_active`], counted.
    pub fn precond_active(
        &mut self,
        pc: &dyn Preconditioner,
        r: &[f64],
        z: &mut [f64],
        packed: &mut [Vec<f64>; 2],
    ) {
        self.stats.precond_applications += 1;
        self.on_active(r, z, packed, |ra, za, ka| pc.apply(ra, za, ka));
    }

    fn on_active(
        &mut self,
        x: &[f64],
        y: &mut [f64],
        packed: &mut [Vec<f64>; 2],
        f: impl FnOnce(&[f64], &mut [f64], usize),
    ) {
        let k = self.ncols;
        self.cols.clear();
        self.cols.extend((0..k).filter(|&c| self.active[c]));
        let ka = self.cols.len();
        let len = x.len() / k * ka;
        if ka == k || ka == 0 || packed[0].len() < len {
            return f(x, y, k);
        }
        let [xa, ya] = packed;
        let (xa, ya) = (&mut xa[..len], &mut ya[..len]);
        gather_cols(self.par, x, k, &self.cols, xa);
        f(xa, ya, ka);
        scatter_cols(self.par, ya, &self.cols, y, k);
    }

    /// r = b - Op x, counted.
    pub fn residual(&mut self, x: &[f64], r: &mut [f64]) {
        self.apply(x, r);
        sub_from(self.par, self.sys.b, r, self.ncols);
    }

    /// Sets the monitored residual from per-column absolute norms (weighted) and retires the
    /// columns that meet their target. Returns true when every column is done.
    pub fn update(&mut self, norms: &[f64]) -> bool {
        for c in 0..self.ncols {
            if self.bnorm[c] == 0.0 {
                self.rel[c] = 0.0;
                continue;
            }
            self.rel[c] = norms[c] / self.bnorm[c];
            if self.active[c] && norms[c] <= self.target[c] {
                self.active[c] = false;
            }
        }
        self.all_done()
    }

    /// True when no column is active.
    pub fn all_done(&self) -> bool {
        self.active.iter().all(|a| !a)
    }

    /// The largest monitored relative residual.
    pub fn max_rel(&self) -> f64 {
        self.rel.iter().copied().fold(0.0, f64::max)
    }

    /// Records the current residual (history and monitor); Some(reason) if the monitor stops
    /// the solve or a residual is not finite.
    pub fn record(&mut self) -> Option<StopReason> {
        let r = self.max_rel();
        if self.opts.record_history && self.stats.residual_history.len() < self.opts.max_iter + 1 {
            self.stats.residual_history.push(r);
        }
        if !r.is_finite() {
            return Some(StopReason::NonFinite);
        }
        if let Some(m) = self.monitor.as_mut() {
            let p = Progress {
                iteration: self.stats.iterations,
                residual: r,
                column_residuals: &self.rel,
            };
            if m(&p) == Control::Stop {
                return Some(StopReason::StoppedByCallback);
            }
        }
        None
    }

    /// One more iteration; false once the cap is reached.
    pub fn next_iteration(&mut self) -> bool {
        if self.stats.iterations >= self.opts.max_iter {
            return false;
        }
        self.stats.iterations += 1;
        true
    }

    /// The start of every method: r = b - Op x, its norms, the retired columns and the first
    /// history entry. Ok(true) when every column already meets its target; Err(reason) when
    /// the monitor stops the solve or the residual is not finite.
    pub fn start(
        &mut self,
        x: &[f64],
        r: &mut [f64],
        reducer: &mut Reducer,
        norms: &mut [f64],
    ) -> std::result::Result<bool, StopReason> {
        self.residual(x, r);
        reducer.norm(r, self.sys.weights, norms);
        let done = self.update(norms);
        match self.record() {
            Some(reason) => Err(reason),
            None => Ok(done),
        }
    }

    /// After a recurrence claims convergence: Some(Converged) if the fresh residual confirms
    /// it, Some(MaxIterations) if it does not and the cap is reached, None to restart from the
    /// fresh residual now in `r` (the columns that missed are active again).
    pub fn confirm(
        &mut self,
        x: &[f64],
        r: &mut [f64],
        reducer: &mut Reducer,
    ) -> Option<StopReason> {
        if self.check_true(x, r, reducer) {
            Some(StopReason::Converged)
        } else if self.stats.iterations >= self.opts.max_iter {
            Some(StopReason::MaxIterations)
        } else {
            None
        }
    }

    /// Fresh residual r = b - Op x in the weighted norm: true when every column meets its
    /// target. Re-activates the columns that do not (false convergence of a recurrence).
    pub fn check_true(&mut self, x: &[f64], r: &mut [f64], reducer: &mut Reducer) -> bool {
        self.residual(x, r);
        reducer.norm(r, self.sys.weights, &mut self.tmp);
        let mut ok = true;
        for c in 0..self.ncols {
            self.rel[c] = if self.bnorm[c] == 0.0 {
                0.0
            } else {
                self.tmp[c] / self.bnorm[c]
            };
            if self.bnorm[c] != 0.0 && self.tmp[c] > self.target[c] {
                self.active[c] = true;
                ok = false;
            }
        }
        self.stats.true_residual = self.max_rel();
        ok
    }

    /// Ends the solve: Ok for convergence, Err with the statistics otherwise.
    pub fn finish(mut self, reason: StopReason, x: &[f64]) -> Result<SolveStats> {
        self.stats.solve_seconds = self.start.elapsed().as_secs_f64();
        self.stats.reason = Some(reason);
        let reason = if reason.is_converged() && !all_finite(x) {
            StopReason::NonFinite
        } else {
            reason
        };
        self.stats.reason = Some(reason);
        if reason.is_converged() {
            Ok(self.stats)
        } else {
            Err(Error::Solver {
                reason,
                stats: Box::new(self.stats),
            })
        }
    }
}
