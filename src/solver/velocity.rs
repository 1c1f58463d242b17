//! The solve of Eq. (1) for a configuration: A xdot = v, by any method, with a kept
//! preconditioner, warm start, and a final check by a fresh matrix-free application of A.

use std::time::Instant;

use super::{krylov, LinearSystem, Method, SolveStats, SolverOptions, StopReason, Workspace};
use crate::configuration::Configuration;
use crate::error::{check_finite, check_len, Error, Result};
use crate::operator::{CachedWeights, Form, LinearOperator, Strategy};
use crate::par::{for_each_row, Par};
use crate::precond::{
    self, Exact, Ic0, PatternFit, PrecondKind, PrecondSettings, Preconditioner, RebuildPolicy,
    RefactorBuffers,
};

/// What the Eq. (1) solve uses.
///
/// A solve that returns `Ok` meets `options.rtol` in both the 2-norm and the max norm of the
/// relative residual ||v - A xdot|| / ||v||, measured by a fresh application of A (through
/// the configured strategy; cached weights are checked by the cached-neighbours operator, the
/// same A with the kernel evaluated anew, so nothing is stored twice): the
/// recurrence monitors the 2-norm, and when the max norm is still above the tolerance the
/// solve continues from where it stopped with a tighter inner tolerance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocitySolverConfig {
    /// The method.
    pub method: Method,
    /// The preconditioner.
    pub precond: PrecondKind,
    /// How the operator is evaluated.
    pub strategy: Strategy,
    /// Tolerances and caps.
    pub options: SolverOptions,
    /// Preconditioner tunables.
    pub settings: PrecondSettings,
    /// When a kept preconditioner is rebuilt.
    pub policy: RebuildPolicy,
}

impl Default for VelocitySolverConfig {
    fn default() -> Self {
        VelocitySolverConfig {
            method: Method::Cg,
            precond: PrecondKind::BlockJacobi,
            strategy: Strategy::CachedWeights,
            options: SolverOptions::default(),
            settings: PrecondSettings::default(),
            policy: RebuildPolicy::Always,
        }
    }
}

/// Solves Eq. (1) configuration after configuration, keeping its workspace and (by policy)
/// its preconditioner between solves.
///
/// ```
/// use lmc_sph::prelude::*;
/// use lmc_sph::problems::{arrange, unit_box_particles, Arrangement, shear_velocity};
/// use lmc_sph::solver::{VelocitySolver, VelocitySolverConfig};
/// let pos = arrange::<2>(Arrangement::Perturbed, 400, 1).unwrap();
/// let particles = unit_box_particles(pos, 1.0).unwrap();
/// let kernel = Kernel::new(KernelKind::Gaussian, 2).unwrap();
/// let config = Configuration::new(particles, Domain::periodic_unit(), kernel, Par::Rayon).unwrap();
/// let v: Vec<f64> = config.particles().positions().iter().flat_map(|x| shear_velocity(x)).collect();
/// let mut xdot = v.clone(); // warm start from the fluid velocity
/// let mut solver = VelocitySolver::new(VelocitySolverConfig::default(), Par::Rayon).unwrap();
/// let stats = solver.solve(&config, &v, &mut xdot, 2).unwrap();
/// assert!(stats.true_residual <= 1e-10);
/// ```
pub struct VelocitySolver {
    cfg: VelocitySolverConfig,
    ws: Workspace,
    rhs: Vec<f64>,
    weights: Vec<f64>,
    check: Vec<f64>,
    pc: Option<Kept>,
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
    /// The diagonal shift of the last preconditioner built (IC(0)): where the next build's
    /// search starts. The shift found does not depend on it, so results do not either.
    last_shift: Option<f64>,
    par: Par,
}

impl std::fmt::Debug for VelocitySolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VelocitySolver")
            .field("cfg", &self.cfg)
            .finish()
    }
}

impl VelocitySolver {
    /// A solver; refuses a preconditioner unsound for the method and invalid options (a
    /// negative or non-finite [`PrecondSettings::ic_keep_pattern`] among them).
    pub fn new(cfg: VelocitySolverConfig, par: Par) -> Result<Self> {
        cfg.options.validate()?;
        if let Some(limit) = cfg.settings.ic_keep_pattern {
            if !(limit.is_finite() && limit >= 0.0) {
                return Err(Error::invalid(
                    "ic_keep_pattern",
                    format!("{limit} is no fraction of entries (finite, >= 0)"),
                ));
            }
        }
        if !cfg.method.accepts(cfg.precond) {
            return Err(Error::invalid(
                "preconditioner",
                format!("{} does not suit {}", cfg.precond, cfg.method),
            ));
        }
        Ok(VelocitySolver {
            cfg,
            ws: Workspace::new(par),
            rhs: Vec::new(),
            weights: Vec::new(),
            check: Vec::new(),
            pc: None,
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

    /// The configuration in use.
    pub fn config(&self) -> &VelocitySolverConfig {
        &self.cfg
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
        let form = self.cfg.method.form();
        let setup_start = Instant::now();
        let mut setup = 0.0;
        if self.cfg.method == Method::Direct {
            let exact = Exact::new(&config.assemble_sparse(form), form == Form::Symmetric)?;
            setup = setup_start.elapsed().as_secs_f64();
            self.prepare_rhs(config, v, ncols, form);
            let t = Instant::now();
            exact.apply(&self.rhs, xdot, ncols);
            let mut stats = SolveStats {
                solver: "direct".into(),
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
                self.cfg.strategy,
                self.par,
                &mut self.check,
                v,
                xdot,
                ncols,
                &mut stats,
            )?;
            // A factorisation has no tolerance to miss; it fails only by producing non-finite
            // values (a singular matrix).
            return if stats.true_residual.is_finite() && xdot.iter().all(|x| x.is_finite()) {
                Ok(stats)
            } else {
                Err(Error::Solver {
                    reason: StopReason::NonFinite,
                    stats: Box::new(stats),
                })
            };
        }
        let rebuild = self.pc.is_none()
            || self.built_for != n
            || self.cfg.policy.should_rebuild(
                self.solves_since_build,
                self.first_iters,
                self.last_iters,
            );
        // One evaluation of the weights serves both the cached-weights operator and the
        // matrix the preconditioner is built from.
        let needs_pmat = rebuild && self.cfg.precond != PrecondKind::None;
        let weights = (needs_pmat || self.cfg.strategy == Strategy::CachedWeights).then(|| {
            CachedWeights::new_reusing(config, form, std::mem::take(&mut self.spare_weights))
        });
        if rebuild {
            let pc = match self.keep_pattern(form, n, weights.as_ref()) {
                Some((old, w)) => {
                    let (ic, fit) =
                        old.refactor_from_weights_reusing(w, &mut self.refactor_bufs)?;
                    self.last_fit = Some(fit);
                    Kept::Ic(Box::new(ic))
                }
                None => {
                    self.last_fit = None;
                    match (self.cfg.precond.ic_fill(), &weights) {
                        // IC from the weights in place (the factor of their CSR copy, bit
                        // for bit), kept by its type for a later refactorisation.
                        (Some(fill), Some(w)) if form == Form::Symmetric => {
                            let opts = self.settings().ic_options(fill, self.par);
                            // Its spare buffers serve the next refactorisation, when one
                            // may come.
                            let keep = self.cfg.settings.ic_keep_pattern.is_some();
                            let bufs = keep.then_some(&mut self.refactor_bufs);
                            Kept::Ic(Box::new(Ic0::from_weights_leaving(w, &opts, bufs)?))
                        }
                        _ => {
                            let pmat = weights
                                .as_ref()
                                .filter(|_| needs_pmat)
                                .map(CachedWeights::to_csr);
                            Kept::Other(self.build_preconditioner(config, form, pmat)?)
                        }
                    }
                }
            };
            self.last_shift = pc.get().diagonal_shift();
            self.pc = Some(pc);
            self.built_for = n;
            self.solves_since_build = 0;
            setup = setup_start.elapsed().as_secs_f64();
        }
        self.prepare_rhs(config, v, ncols, form);
        let other;
        let op: &dyn LinearOperator = match &weights {
            Some(w) if self.cfg.strategy == Strategy::CachedWeights => w,
            _ => {
                other = config.operator(self.cfg.strategy, form)?;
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
        // The recurrence stops on the residual of its own form; the final check applies the
        // matrix-free A afresh. If round-off puts that a hair above the tolerance, tighten and
        // continue from where the solve stopped (a few iterations at most).
        let mut opts = self.cfg.options;
        let mut total: Option<SolveStats> = None;
        let mut result;
        let mut attempts = 0;
        loop {
            result = krylov(self.cfg.method, &sys, pc, xdot, &opts, &mut self.ws, None);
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
            measure(
                config,
                self.cfg.strategy,
                self.par,
                &mut self.check,
                v,
                xdot,
                ncols,
                stats,
            )?;
            let tol = self.cfg.options.rtol;
            let worst = stats.true_residual.max(stats.true_residual_inf);
            let retry =
                ok && worst > tol && attempts < 4 && stats.iterations < self.cfg.options.max_iter;
            if !retry {
                break;
            }
            // Shrink the monitored 2-norm by the factor the worse norm missed the tolerance
            // by, with a margin (from the 2-norm reached, not the old target: a warm start can
            // meet the 2-norm target with zero iterations and still miss in the max norm).
            opts.rtol = (stats.true_residual.min(opts.rtol) * 0.5 * tol / worst).max(f64::EPSILON);
            opts.max_iter = self.cfg.options.max_iter - stats.iterations;
            total = result.ok();
        }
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

    /// How the matrix of the last rebuild fitted the kept pattern of
    /// [`PrecondSettings::ic_keep_pattern`]: `Some` when that rebuild refactorised the
    /// previous ic0/ic1 on its pattern, `None` when it built the preconditioner anew.
    pub fn last_pattern_fit(&self) -> Option<PatternFit> {
        self.last_fit
    }

    /// The previous IC factor and the weights to refactorise it with, when the settings ask
    /// for a kept pattern and the new matrix fits it; `None` for a build from scratch.
    fn keep_pattern<'w>(
        &mut self,
        form: Form,
        n: usize,
        weights: Option<&'w CachedWeights>,
    ) -> Option<(Ic0, &'w CachedWeights)> {
        let limit = self.cfg.settings.ic_keep_pattern?;
        let fill = self.cfg.precond.ic_fill()?;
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

    fn build_preconditioner<const D: usize>(
        &self,
        config: &Configuration<D>,
        form: Form,
        pmat: Option<sprs::CsMat<f64>>,
    ) -> Result<Box<dyn Preconditioner + Send>> {
        if self.cfg.precond == PrecondKind::None {
            return Ok(Box::new(precond::Identity));
        }
        let pmat = pmat.unwrap_or_else(|| config.assemble_sparse(form));
        let blocks = (self.cfg.precond == PrecondKind::BlockJacobi)
            .then(|| config.spatial_blocks(self.cfg.settings.block_size));
        precond::build(
            self.cfg.precond,
            &pmat,
            form == Form::Symmetric,
            blocks,
            &self.settings(),
            self.par,
        )
    }

    /// The settings of a build: the configured ones, IC's shift search starting from the
    /// previous build's shift unless a hint was configured.
    fn settings(&self) -> PrecondSettings {
        PrecondSettings {
            ic0_shift_hint: self.cfg.settings.ic0_shift_hint.or(self.last_shift),
            ..self.cfg.settings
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
                config.symmetric_rhs(v, k, &mut self.rhs);
                let m = config.particles().masses();
                let rho = config.density();
                self.weights.resize(n, 0.0);
                for i in 0..n {
                    self.weights[i] = 1.0 / (m[i] * rho[i]);
                }
            }
            Form::Average => self.rhs.copy_from_slice(v),
        }
    }
}

/// The preconditioner kept between solves: incomplete Cholesky by its type (so that a rebuild
/// can refactorise it on its pattern), any other behind the trait.
enum Kept {
    Ic(Box<Ic0>),
    Other(Box<dyn Preconditioner + Send>),
}

impl Kept {
    fn get(&self) -> &dyn Preconditioner {
        match self {
            Kept::Ic(ic) => ic.as_ref(),
            Kept::Other(pc) => pc.as_ref(),
        }
    }
}

/// Fresh residual of Eq. (1) through the matrix-free A: 2-norm and max-norm, relative.
#[allow(clippy::too_many_arguments)]
fn measure<const D: usize>(
    config: &Configuration<D>,
    strategy: Strategy,
    par: Par,
    check: &mut Vec<f64>,
    v: &[f64],
    xdot: &[f64],
    k: usize,
    stats: &mut SolveStats,
) -> Result<()> {
    let n = config.len();
    check.resize(n * k, 0.0);
    // Cached weights would store A's coefficients afresh (nnz values allocated, then used
    // once); the cached-neighbours operator is the same A evaluated on the fly from the lists.
    let strategy = match strategy {
        Strategy::CachedWeights => Strategy::CachedNeighbours,
        s => s,
    };
    // Fails only where an on-the-fly operator cannot get its kd-tree.
    let a = config.operator(strategy, Form::Average)?;
    a.apply(xdot, check, k);
    stats.operator_applications += 1;
    for_each_row(par, check, k, |i, row| {
        for (c, e) in row.iter_mut().enumerate() {
            *e = v[i * k + c] - *e;
        }
    });
    let (mut two, mut inf) = (0.0f64, 0.0f64);
    for c in 0..k {
        let (mut rn, mut vn, mut ri, mut vi) = (0.0, 0.0, 0.0f64, 0.0f64);
        for i in 0..n {
            let (r, vv) = (check[i * k + c], v[i * k + c]);
            rn += r * r;
            vn += vv * vv;
            ri = ri.max(r.abs());
            vi = vi.max(vv.abs());
        }
        if vn > 0.0 {
            two = two.max((rn / vn).sqrt());
        } else if rn > 0.0 {
            two = f64::INFINITY;
        }
        if vi > 0.0 {
            inf = inf.max(ri / vi);
        } else if ri > 0.0 {
            inf = f64::INFINITY;
        }
    }
    stats.true_residual = two;
    stats.true_residual_inf = inf;
    Ok(())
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
