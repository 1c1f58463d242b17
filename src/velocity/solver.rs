//! The solve of Eq. (1) for a configuration: A xdot = v, by any method, with a kept
//! preconditioner, warm start, and a final check by a fresh matrix-free application of A.

use std::time::Instant;

use super::preconditioner::{build_kept, Kept};
use super::{default_preconditioner, residual_weights, symmetric_rhs, true_residual};
use crate::configuration::Configuration;
use crate::error::{check_finite, check_len, Error, Result};
use crate::operator::{self, assemble_sparse, CachedWeights, Form, LinearOperator, Strategy};
use crate::par::Par;
use crate::precond::{
    self, Exact, IncompleteCholesky, PatternFit, PrecondKind, PrecondOptions, Preconditioner,
    RebuildPolicy, RefactorBuffers,
};
use crate::solver::{
    krylov, LinearSystem, SolveStats, SolverKind, SolverOptions, StopReason, Workspace,
};

/// What the Eq. (1) solve uses.
///
/// A solve that returns `Ok` meets `krylov.rtol` in both the 2-norm and the max norm of the
/// relative residual ||v - A xdot|| / ||v||, measured by a fresh application of A (through
/// the configured strategy; cached weights are checked by the cached-neighbours operator, the
/// same A with the kernel evaluated anew, so nothing is stored twice): the
/// recurrence monitors the 2-norm, and when the max norm is still above the tolerance the
/// solve continues from where it stopped with a tighter inner tolerance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocitySolverOptions {
    /// The method (CG by default).
    pub solver: SolverKind,
    /// The preconditioner; `None` (the default) takes [`default_preconditioner`] for the
    /// method, the dimension and the number of particles.
    pub precond: Option<PrecondKind>,
    /// How the operator is evaluated (cached weights by default).
    pub strategy: Strategy,
    /// Tolerances and caps of the Krylov method.
    pub krylov: SolverOptions,
    /// Preconditioner tunables.
    pub precond_options: PrecondOptions,
    /// When a kept preconditioner is rebuilt (before every solve by default).
    pub policy: RebuildPolicy,
}

impl Default for VelocitySolverOptions {
    fn default() -> Self {
        VelocitySolverOptions {
            solver: SolverKind::Cg,
            precond: None,
            strategy: Strategy::CachedWeights,
            krylov: SolverOptions::default(),
            precond_options: PrecondOptions::default(),
            policy: RebuildPolicy::Always,
        }
    }
}

impl VelocitySolverOptions {
    /// The preconditioner a solve of `n` particles in `dim` dimensions uses: the one named,
    /// or [`default_preconditioner`].
    pub fn precond_for(&self, dim: usize, n: usize) -> PrecondKind {
        self.precond
            .unwrap_or_else(|| default_preconditioner(self.solver, dim, n))
    }
}

/// Solves Eq. (1) configuration after configuration, keeping its workspace and (by policy)
/// its preconditioner between solves.
///
/// ```
/// use lmc_sph::prelude::*;
/// use lmc_sph::problems::{arrange, unit_box_particles, Arrangement, shear_velocity};
/// let pos = arrange::<2>(Arrangement::Perturbed, 400, 1).unwrap();
/// let particles = unit_box_particles(pos, 1.0).unwrap();
/// let kernel = Kernel::new(KernelKind::Gaussian, 2).unwrap();
/// let config = Configuration::new(particles, Domain::periodic_unit(), kernel, Par::Rayon).unwrap();
/// let v: Vec<f64> = config.particles().positions().iter().flat_map(|x| shear_velocity(x)).collect();
/// let mut xdot = v.clone(); // warm start from the fluid velocity
/// let mut solver = VelocitySolver::new(VelocitySolverOptions::default(), Par::Rayon).unwrap();
/// let stats = solver.solve(&config, &v, &mut xdot, 2).unwrap();
/// assert!(stats.true_residual <= 1e-10);
/// assert_eq!(stats.precond, "ic0"); // the default for CG on 400 particles in 2D
/// ```
pub struct VelocitySolver {
    opts: VelocitySolverOptions,
    ws: Workspace,
    rhs: Vec<f64>,
    weights: Vec<f64>,
    check: Vec<f64>,
    pc: Option<Kept>,
    /// The kind of the kept preconditioner.
    pc_kind: PrecondKind,
    /// The previous solve's cached weights, whose memory the next solve's are written into.
    spare_weights: Vec<f64>,
    /// The value buffers of a refactorisation on a kept pattern, reused the same way.
    refactor_bufs: RefactorBuffers,
    /// How the last rebuild's matrix fitted the kept pattern, when it was refactorised on it.
    last_fit: Option<PatternFit>,
    built_for: usize,
    solves_since_build: usize,
    first_iters: usize,
    last_iters: usize,
    /// The diagonal shift of the last preconditioner built (IC): where the next build's
    /// search starts. The shift found does not depend on it, so results do not either.
    last_shift: Option<f64>,
    par: Par,
}

impl std::fmt::Debug for VelocitySolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VelocitySolver")
            .field("opts", &self.opts)
            .finish()
    }
}

impl VelocitySolver {
    /// A solver; refuses a preconditioner unsound for the method and invalid options (a
    /// negative or non-finite [`PrecondOptions::ic_keep_pattern`] among them).
    pub fn new(opts: VelocitySolverOptions, par: Par) -> Result<Self> {
        opts.krylov.validate()?;
        if let Some(limit) = opts.precond_options.ic_keep_pattern {
            if !(limit.is_finite() && limit >= 0.0) {
                return Err(Error::invalid(
                    "ic_keep_pattern",
                    format!("{limit} is no fraction of entries (finite, >= 0)"),
                ));
            }
        }
        if let Some(pc) = opts.precond {
            if !opts.solver.accepts(pc) {
                return Err(Error::invalid(
                    "preconditioner",
                    format!("{pc} does not suit {}", opts.solver),
                ));
            }
        }
        Ok(VelocitySolver {
            opts,
            ws: Workspace::new(par),
            rhs: Vec::new(),
            weights: Vec::new(),
            check: Vec::new(),
            pc: None,
            pc_kind: PrecondKind::None,
            spare_weights: Vec::new(),
            refactor_bufs: RefactorBuffers::default(),
            last_fit: None,
            built_for: 0,
            solves_since_build: 0,
            first_iters: 0,
            last_iters: 0,
            last_shift: None,
            par,
        })
    }

    /// The options in use.
    pub fn options(&self) -> &VelocitySolverOptions {
        &self.opts
    }

    /// Drops the kept preconditioner: the next solve rebuilds it.
    pub fn invalidate_preconditioner(&mut self) {
        self.pc = None;
    }

    /// Solves A xdot = v for `config` (`ncols` columns, row-major), starting from the
    /// values in `xdot`. On failure the error carries the statistics so far.
    pub fn solve<const D: usize>(
        &mut self,
        config: &Configuration<D>,
        v: &[f64],
        xdot: &mut [f64],
        ncols: usize,
    ) -> Result<SolveStats> {
        let n = config.len();
        check_len("fluid velocity", n * ncols, v.len())?;
        check_len("particle velocity", n * ncols, xdot.len())?;
        check_finite("fluid velocity", v)?;
        check_finite("initial particle velocity", xdot)?;
        let form = self.opts.solver.form();
        if self.opts.solver == SolverKind::Direct {
            return self.solve_direct(config, v, xdot, ncols);
        }
        let setup_start = Instant::now();
        let mut setup = 0.0;
        let kind = self.opts.precond_for(D, n);
        let rebuild = self.pc.is_none()
            || self.built_for != n
            || self.pc_kind != kind
            || self.opts.policy.should_rebuild(
                self.solves_since_build,
                self.first_iters,
                self.last_iters,
            );
        // One evaluation of the weights serves both the cached-weights operator and the
        // matrix the preconditioner is built from.
        let needs_pmat = rebuild && kind != PrecondKind::None;
        let weights = (needs_pmat || self.opts.strategy == Strategy::CachedWeights).then(|| {
            CachedWeights::new_reusing(config, form, std::mem::take(&mut self.spare_weights))
        });
        if rebuild {
            let pc = match (self.keep_pattern(kind, form, n, weights.as_ref()), &weights) {
                (Some((old, w)), _) => {
                    let (ic, fit) =
                        old.refactor_from_weights_reusing(w, &mut self.refactor_bufs)?;
                    self.last_fit = Some(fit);
                    Kept::Ic(Box::new(ic))
                }
                (None, Some(w)) if kind != PrecondKind::None => {
                    self.last_fit = None;
                    // Its spare buffers serve the next refactorisation, when one may come.
                    let keep = self.opts.precond_options.ic_keep_pattern.is_some();
                    let options = self.build_options();
                    let bufs = keep.then_some(&mut self.refactor_bufs);
                    build_kept(config, w, kind, &options, self.par, bufs)?
                }
                _ => {
                    self.last_fit = None;
                    Kept::Other(Box::new(precond::Identity))
                }
            };
            self.last_shift = pc.get().diagonal_shift();
            self.pc = Some(pc);
            self.pc_kind = kind;
            self.built_for = n;
            self.solves_since_build = 0;
            setup = setup_start.elapsed().as_secs_f64();
        }
        self.prepare_rhs(config, v, ncols, form);
        let other;
        let op: &dyn LinearOperator = match &weights {
            Some(w) if self.opts.strategy == Strategy::CachedWeights => w,
            _ => {
                other = operator::build(config, self.opts.strategy, form)?;
                &*other
            }
        };
        let pc = self.pc.as_ref().expect("built above").get();
        let sys = LinearSystem {
            op,
            b: &self.rhs,
            ncols,
            weights: (form == Form::Symmetric).then_some(&self.weights[..]),
        };
        let (method, vopts) = (self.opts.solver, &self.opts);
        let (ws, check) = (&mut self.ws, &mut self.check);
        let result = solve_checked(
            &vopts.krylov,
            setup,
            xdot,
            |opts, xdot| krylov(method, &sys, pc, xdot, opts, ws, None),
            |xdot, stats| measure(config, vopts, check, v, xdot, ncols, stats),
        );
        let iters = match &result {
            Ok(s) => s.iterations,
            Err(Error::Solver { stats, .. }) => stats.iterations,
            Err(_) => 0,
        };
        if self.solves_since_build == 0 {
            self.first_iters = iters;
        }
        self.last_iters = iters;
        self.solves_since_build += 1;
        if let Some(w) = weights {
            self.spare_weights = w.into_values();
        }
        result
    }

    /// The direct method: a sparse Cholesky (or LU) factorisation of S, then the check.
    fn solve_direct<const D: usize>(
        &mut self,
        config: &Configuration<D>,
        v: &[f64],
        xdot: &mut [f64],
        ncols: usize,
    ) -> Result<SolveStats> {
        let form = self.opts.solver.form();
        let setup_start = Instant::now();
        let exact = Exact::new(&assemble_sparse(config, form), form == Form::Symmetric)?;
        let setup = setup_start.elapsed().as_secs_f64();
        self.prepare_rhs(config, v, ncols, form);
        let t = Instant::now();
        exact.apply(&self.rhs, xdot, ncols);
        let mut stats = SolveStats {
            solver: SolverKind::Direct.name().into(),
            precond: if exact.is_cholesky() {
                "cholesky"
            } else {
                "lu"
            }
            .into(),
            precond_applications: 1,
            setup_seconds: setup,
            solve_seconds: t.elapsed().as_secs_f64(),
            reason: Some(StopReason::Converged),
            ..Default::default()
        };
        measure(
            config,
            &self.opts,
            &mut self.check,
            v,
            xdot,
            ncols,
            &mut stats,
        )?;
        // A factorisation has no tolerance to miss; it fails only by producing non-finite
        // values (a singular matrix).
        if stats.true_residual.is_finite() && xdot.iter().all(|x| x.is_finite()) {
            Ok(stats)
        } else {
            Err(Error::Solver {
                reason: StopReason::NonFinite,
                stats: Box::new(stats),
            })
        }
    }

    /// How the matrix of the last rebuild fitted the kept pattern of
    /// [`PrecondOptions::ic_keep_pattern`]: `Some` when that rebuild refactorised the
    /// previous ic0/ic1 on its pattern, `None` when it built the preconditioner anew.
    pub fn last_pattern_fit(&self) -> Option<PatternFit> {
        self.last_fit
    }

    /// The previous IC factor and the weights to refactorise it with, when the options ask
    /// for a kept pattern and the new matrix fits it; `None` for a build from scratch.
    fn keep_pattern<'w>(
        &mut self,
        kind: PrecondKind,
        form: Form,
        n: usize,
        weights: Option<&'w CachedWeights>,
    ) -> Option<(IncompleteCholesky, &'w CachedWeights)> {
        let limit = self.opts.precond_options.ic_keep_pattern?;
        let fill = kind.ic_fill()?;
        let w = weights.filter(|_| form == Form::Symmetric && self.built_for == n)?;
        match self.pc.take() {
            Some(Kept::Ic(old)) if old.fill() == fill => {
                let fits = old
                    .fit_of_weights(w)
                    .is_ok_and(|f| f.dropped_fraction() <= limit);
                if fits {
                    Some((*old, w))
                } else {
                    None
                }
            }
            _ => None,
        }
    }

    /// The options of a build: the configured ones, IC's shift search starting from the
    /// previous build's shift unless a hint was configured.
    fn build_options(&self) -> PrecondOptions {
        PrecondOptions {
            ic_shift_hint: self.opts.precond_options.ic_shift_hint.or(self.last_shift),
            ..self.opts.precond_options
        }
    }

    fn prepare_rhs<const D: usize>(
        &mut self,
        config: &Configuration<D>,
        v: &[f64],
        k: usize,
        form: Form,
    ) {
        let n = config.len();
        self.rhs.resize(n * k, 0.0);
        match form {
            Form::Symmetric => {
                symmetric_rhs(config, v, k, &mut self.rhs);
                residual_weights(config, &mut self.weights);
            }
            Form::Average => self.rhs.copy_from_slice(v),
        }
    }
}

/// The true residual of `xdot` into `stats`: one more operator application.
fn measure<const D: usize>(
    config: &Configuration<D>,
    opts: &VelocitySolverOptions,
    check: &mut Vec<f64>,
    v: &[f64],
    xdot: &[f64],
    k: usize,
    stats: &mut SolveStats,
) -> Result<()> {
    // Fails only where an on-the-fly operator cannot get its kd-tree.
    let r = true_residual(config, opts.strategy, v, xdot, k, check)?;
    stats.operator_applications += 1;
    (stats.true_residual, stats.true_residual_inf) = r.pick(opts.krylov.joint);
    Ok(())
}

/// A Krylov solve and its fresh check, retried. The recurrence stops on the residual of its
/// own form; `check` applies A afresh and puts the true residuals into the statistics. If
/// round-off puts them a hair above the tolerance, tighten and continue from where the solve
/// stopped (at most 4 attempts within `krylov.max_iter`; the statistics merged). `run` is one
/// Krylov call from `xdot`. Serves the one-process and the distributed solve.
pub(crate) fn solve_checked(
    krylov: &SolverOptions,
    setup: f64,
    xdot: &mut [f64],
    mut run: impl FnMut(&SolverOptions, &mut [f64]) -> Result<SolveStats>,
    mut check: impl FnMut(&[f64], &mut SolveStats) -> Result<()>,
) -> Result<SolveStats> {
    let tol = krylov.rtol;
    let mut opts = *krylov;
    let mut total: Option<SolveStats> = None;
    let mut attempts = 0;
    loop {
        let mut result = run(&opts, xdot);
        attempts += 1;
        let ok = result.is_ok();
        let stats = match &mut result {
            Ok(s) => s,
            Err(Error::Solver { stats, .. }) => stats.as_mut(),
            Err(_) => return result,
        };
        if let Some(prev) = total.take() {
            merge(stats, prev);
        }
        stats.setup_seconds = setup;
        check(xdot, stats)?;
        let worst = stats.true_residual.max(stats.true_residual_inf);
        let retry = ok && worst > tol && attempts < 4 && stats.iterations < krylov.max_iter;
        if !retry {
            return result;
        }
        // Shrink the monitored 2-norm by the factor the worse norm missed the tolerance by,
        // with a margin (from the 2-norm reached, not the old target: a warm start can meet
        // the 2-norm target with zero iterations and still miss in the max norm).
        opts.rtol = (stats.true_residual.min(opts.rtol) * 0.5 * tol / worst).max(f64::EPSILON);
        opts.max_iter = krylov.max_iter - stats.iterations;
        total = result.ok();
    }
}

/// Folds the statistics of an earlier attempt into the latest one.
fn merge(stats: &mut SolveStats, prev: SolveStats) {
    stats.iterations += prev.iterations;
    stats.operator_applications += prev.operator_applications;
    stats.precond_applications += prev.precond_applications;
    stats.solve_seconds += prev.solve_seconds;
    let mut h = prev.residual_history;
    h.extend_from_slice(&stats.residual_history);
    stats.residual_history = h;
}
