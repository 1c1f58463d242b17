//! One mass-conserving step and one standard step of a [`Prepared`] case, stage by stage.
//!
//! The step is also measured with the previous step's preconditioner kept instead of a new
//! one ([`KeptResult`]), as a time loop with a [`lmc_sph::precond::RebuildPolicy`] would run
//! most steps, and with only its pattern kept and the factorisation done anew on it
//! ([`RefactoredResult`]), as a time loop with
//! [`lmc_sph::precond::PrecondOptions::ic_keep_pattern`] would.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use lmc_sph::configuration::{Configuration, ConfigurationBuffers};
use lmc_sph::error::{Error, Result};
use lmc_sph::geometry::Domain;
use lmc_sph::kernel::Kernel;
use lmc_sph::neighbours::{CellList, KdTreeSearch, NeighbourList};
use lmc_sph::operator::{CachedWeights, Form};
use lmc_sph::particles::Particles;
use lmc_sph::precond::{PrecondKind, Preconditioner, RefactorBuffers};
use lmc_sph::problems::unit_box_particles;
use lmc_sph::solver::{SolveStats, StopReason, Workspace};
use lmc_sph::Par;

use super::cases::{Case, Prepared, KEPT_3D_MAX_N, KEPT_MAX_ITER, MAX_ITER};
use super::solve::{build_pc, solve};
use super::timing::{best_within, try_best_within};

/// The stages of one step at one thread count.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepResult {
    /// The case.
    pub case: Case,
    /// Rayon threads.
    pub threads: usize,
    /// The preconditioner of the solve.
    pub precond: String,
    /// Non-zeros of S (pairs, self included).
    pub nnz: usize,
    /// kd-tree build, seconds.
    pub tree_seconds: f64,
    /// Neighbour lists, seconds.
    pub lists_seconds: f64,
    /// Summation density, seconds.
    pub density_seconds: f64,
    /// Weights of S stored (CSR), seconds.
    pub weights_seconds: f64,
    /// Preconditioner setup (factorisation from the weights in place), seconds.
    pub precond_seconds: f64,
    /// Warm-started CG solve (right-hand side and the check of the residual included),
    /// seconds.
    pub solve_seconds: f64,
    /// Of `solve_seconds`, CG's own time as it measured it (its confirming product
    /// included; the right-hand side and the final check by a fresh application not): what a
    /// peer's KSPSolve time compares with.
    #[serde(default)]
    pub cg_seconds: f64,
    /// CG iterations of the warm-started solve.
    pub iterations: usize,
    /// Operator applications of that solve.
    pub applications: usize,
    /// ||v - A xdot||_2 / ||v||_2 after it, from a fresh application of A.
    pub true_residual: f64,
    /// Iterations of the previous step's solve from xdot = v (for comparison).
    pub cold_iterations: usize,
    /// Wall time of the whole mass-conserving step: configuration (lists, density; the
    /// kd-tree is built on first use, which the step does not make), weights,
    /// preconditioner, solve.
    pub mc_step_seconds: f64,
    /// Wall time of a standard step: the configuration (lists, density).
    pub standard_step_seconds: f64,
    /// The same step with the previous step's preconditioner kept (for the kind the previous
    /// step used: ic1 in 2D, ic0 in 3D up to [`KEPT_3D_MAX_N`]; `None` for the others).
    #[serde(default)]
    pub kept: Option<KeptResult>,
    /// The same step with the previous step's pattern kept and a new numeric factorisation
    /// (same kinds and cases as `kept`; `None` in reports from before it was measured).
    #[serde(default)]
    pub refactored: Option<RefactoredResult>,
    /// The time step between the previous and this step (0 in reports from before it was
    /// recorded, when it was 0.01).
    #[serde(default)]
    pub dt: f64,
}

/// A mass-conserving step that keeps the previous step's preconditioner: configuration,
/// weights and the warm-started solve, no factorisation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeptResult {
    /// CG iterations with the kept preconditioner ([`KEPT_MAX_ITER`] if it stopped there).
    pub iterations: usize,
    /// Whether it reached the tolerance within [`KEPT_MAX_ITER`] iterations.
    pub converged: bool,
    /// Seconds of that solve (right-hand side included).
    pub solve_seconds: f64,
    /// Wall time of the whole step, timed as one sequence.
    pub step_seconds: f64,
    /// ||v - A xdot||_2 / ||v||_2 after it, from a fresh application of A.
    pub true_residual: f64,
}

/// A mass-conserving step that keeps the previous step's *pattern* (elimination order,
/// pattern and level-1 fill of its incomplete Cholesky) and factorises the new weights on it
/// ([`lmc_sph::precond::IncompleteCholesky::refactor_from_weights_reusing`], its buffers kept
/// from run to run): configuration, weights, numeric factorisation and the warm-started solve,
/// timed as one sequence, as many times as the fresh MC step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RefactoredResult {
    /// Fraction of the new weights' lower entries outside the kept pattern (dropped).
    pub dropped_fraction: f64,
    /// Seconds of the numeric factorisation (placing the weights on the pattern included).
    pub precond_seconds: f64,
    /// CG iterations of the warm-started solve.
    pub iterations: usize,
    /// Seconds of that solve (right-hand side included).
    pub solve_seconds: f64,
    /// Wall time of the whole step (the fastest run).
    pub step_seconds: f64,
    /// ||v - A xdot||_2 / ||v||_2 after it, from a fresh application of A.
    pub true_residual: f64,
}

impl KeptResult {
    /// `"> "` when the solve stopped at [`KEPT_MAX_ITER`] (its figures are lower bounds),
    /// `""` when it converged.
    pub fn bound(&self) -> &'static str {
        if self.converged {
            ""
        } else {
            "> "
        }
    }
}

impl StepResult {
    /// Mass-conserving step over standard step.
    pub fn overhead(&self) -> f64 {
        self.mc_step_seconds / self.standard_step_seconds
    }

    /// Seconds per particle of the mass-conserving step.
    pub fn seconds_per_particle(&self) -> f64 {
        self.mc_step_seconds / self.case.n as f64
    }
}

/// Measures one step of `prep` with `kind` on the current pool: every stage and the whole
/// mass-conserving step the fastest of at least `reps` runs and as many more as fit in
/// `budget` seconds ([`best_within`]), the standard step the fastest of exactly as many runs
/// as the MC step; returns the configuration and the weights of S so that the applications
/// can be measured on them.
pub fn measure_step<const D: usize>(
    prep: &Prepared<D>,
    kind: PrecondKind,
    threads: usize,
    reps: usize,
    budget: f64,
    ws: &mut Workspace,
) -> Result<(StepResult, Configuration<D>, CachedWeights)> {
    let case = prep.case;
    let domain = Domain::<D>::periodic_unit();
    let kernel = Kernel::new(case.kernel, D)?;
    let particles: Particles<D> = unit_box_particles(prep.positions.clone(), case.h_factor)?;
    // Every configuration below is built into the memory of the one before, as in a time
    // loop (`Configuration::new_reusing`); one untimed build first fills the buffers.
    let mut cbufs = ConfigurationBuffers::default();
    let warm =
        Configuration::new_reusing(particles.clone(), domain, kernel, Par::Rayon, &mut cbufs)?;
    drop(warm.into_buffers(&mut cbufs));

    let (tree_seconds, _) = try_best_within(reps, budget, || {
        KdTreeSearch::new(&prep.positions, &domain).map(|t| drop(std::hint::black_box(t)))
    })?;
    // The lists as the configuration builds them: cell grid, then the rows.
    let radius = kernel.support_over_h() * particles.h_max();
    let (lists_seconds, _) = try_best_within(reps, budget, || {
        let cells = CellList::new(&prep.positions, &domain, radius)?;
        let list = NeighbourList::build(&cells, &particles, &domain, &kernel, Par::Rayon);
        drop(std::hint::black_box(list));
        Ok::<(), Error>(())
    })?;

    // The whole mass-conserving step, timed as one sequence, at least `reps` times and until
    // `budget` seconds are spent (each run from the same input gives the same bits); its
    // fastest run is reported.
    let hint = match kind {
        PrecondKind::Ic0 => prep.ic0_shift,
        PrecondKind::Ic1 => prep.ic1_shift,
        _ => None,
    };
    let (fresh, runs, config, s) = timed_steps(
        prep,
        &particles,
        kernel,
        reps,
        budget,
        ws,
        &mut cbufs,
        || (),
        |(), config, s| Ok((build_pc(config, s, kind, hint)?, ())),
    )?;
    let [mc_step_seconds, weights_seconds, precond_seconds, solve_seconds] = fresh.seconds;
    let (stats, true_residual) = (fresh.stats, fresh.true_residual);
    // The standard step exactly as many times as the MC step (a best of more runs would be
    // lower by luck alone, and bias the ratio).
    let mut standard_step_seconds = f64::INFINITY;
    for _ in 0..runs {
        let p = particles.clone();
        let t = Instant::now();
        let c = Configuration::new_reusing(p, domain, kernel, Par::Rayon, &mut cbufs)?;
        standard_step_seconds = standard_step_seconds.min(t.elapsed().as_secs_f64());
        drop(c.into_buffers(&mut cbufs));
    }
    // Timed after the fresh step (whose configuration and weights are dropped first, so
    // that both see the same memory), on the same particles.
    let (kept, config, s) = if kind == prep.kept_kind() && (D == 2 || case.n <= KEPT_3D_MAX_N) {
        let spare = s.into_values();
        drop(config.into_buffers(&mut cbufs));
        let mut x = prep.xdot_prev.clone();
        let p = particles.clone();
        let start = Instant::now();
        let config = Configuration::new_reusing(p, domain, kernel, Par::Rayon, &mut cbufs)?;
        let s = CachedWeights::new_reusing(&config, Form::Symmetric, spare);
        let t = Instant::now();
        let out = solve(&config, &s, &*prep.kept, &prep.v, &mut x, ws, KEPT_MAX_ITER);
        let solve_seconds = t.elapsed().as_secs_f64();
        let step_seconds = start.elapsed().as_secs_f64();
        let (iterations, converged, true_residual) = match out {
            Ok((stats, res)) => (stats.iterations, true, res),
            Err(Error::Solver {
                reason: StopReason::MaxIterations,
                stats,
            }) => (stats.iterations, false, stats.true_residual),
            Err(e) => return Err(e),
        };
        let kept = KeptResult {
            iterations,
            converged,
            solve_seconds,
            step_seconds,
            true_residual,
        };
        (Some(kept), config, s)
    } else {
        (None, config, s)
    };

    // The same step on the previous step's pattern, as many runs as the fresh step; each run
    // consumes its own copy of the previous factor (made untimed: a time loop owns it).
    let refactored = if kind == prep.kept_kind() && (D == 2 || case.n <= KEPT_3D_MAX_N) {
        drop(s);
        drop(config.into_buffers(&mut cbufs));
        // The factorisation's buffers outlive the runs, as a time loop keeps them.
        let mut bufs = RefactorBuffers::default();
        let (run, _, config, s) = timed_steps(
            prep,
            &particles,
            kernel,
            runs,
            0.0,
            ws,
            &mut cbufs,
            || (*prep.kept).clone(),
            |prev, _, s| {
                let (pc, fit) = prev.refactor_from_weights_reusing(s, &mut bufs)?;
                Ok((Box::new(pc), fit))
            },
        )?;
        let result = RefactoredResult {
            dropped_fraction: run.extra.dropped_fraction(),
            precond_seconds: run.seconds[2],
            iterations: run.stats.iterations,
            solve_seconds: run.seconds[3],
            step_seconds: run.seconds[0],
            true_residual: run.true_residual,
        };
        (Some(result), config, s)
    } else {
        (None, config, s)
    };
    let (refactored, config, s) = refactored;

    let (density_seconds, _) = best_within(reps, budget, || {
        // The configuration's own density loop again, to time the stage on its own.
        std::hint::black_box(config.compute_density());
    });
    let result = StepResult {
        case,
        threads,
        precond: kind.name().to_string(),
        nnz: config.neighbours().nnz(),
        tree_seconds,
        lists_seconds,
        density_seconds,
        weights_seconds,
        precond_seconds,
        solve_seconds,
        cg_seconds: stats.solve_seconds,
        iterations: stats.iterations,
        applications: stats.operator_applications,
        true_residual,
        cold_iterations: prep.cold_iterations,
        mc_step_seconds,
        standard_step_seconds,
        kept,
        refactored,
        dt: prep.dt,
    };
    Ok((result, config, s))
}

/// The fastest of the timed runs of one mass-conserving step ([`timed_steps`]).
struct StepRun<T> {
    /// Whole step, weights, preconditioner and solve, seconds.
    seconds: [f64; 4],
    /// The solve's statistics (the same in every run: same input, same bits).
    stats: SolveStats,
    /// ||v - A xdot|| / ||v|| after it.
    true_residual: f64,
    /// What the preconditioner's maker returned beside it.
    extra: T,
}

/// Runs the mass-conserving step at least `min_runs` times and until `budget` seconds are
/// spent ([`try_best_within`]; a budget of 0 runs it exactly `min_runs` times), each run timed
/// as one sequence: the configuration, the weights, the preconditioner `pc` makes from them
/// (and from what `untimed` prepared before the clock started), the warm-started solve. Each
/// run first frees the previous one's configuration and writes its weights into the previous
/// run's buffer (`CachedWeights::new_reusing`, as `VelocitySolver` does in a time loop), so
/// that every run but the first sees the same memory. Returns the fastest run, the number of
/// runs, and the last configuration and weights.
#[allow(clippy::too_many_arguments)]
fn timed_steps<const D: usize, P, T>(
    prep: &Prepared<D>,
    particles: &Particles<D>,
    kernel: Kernel,
    min_runs: usize,
    budget: f64,
    ws: &mut Workspace,
    cbufs: &mut ConfigurationBuffers,
    mut untimed: impl FnMut() -> P,
    mut pc: impl FnMut(P, &Configuration<D>, &CachedWeights) -> Result<(Box<dyn Preconditioner>, T)>,
) -> Result<(StepRun<T>, usize, Configuration<D>, CachedWeights)> {
    let domain = Domain::<D>::periodic_unit();
    let mut fastest: Option<StepRun<T>> = None;
    let mut last: Option<(Configuration<D>, CachedWeights)> = None;
    let (_, runs) = try_best_within(min_runs, budget, || {
        // The previous run's memory, handed back as a time loop hands back its last step's.
        let spare = last.take().map_or_else(Vec::new, |(c, s)| {
            let values = s.into_values();
            drop(c.into_buffers(cbufs));
            values
        });
        let input = untimed();
        let mut x = prep.xdot_prev.clone();
        let p = particles.clone();
        let start = Instant::now();
        let config = Configuration::new_reusing(p, domain, kernel, Par::Rayon, cbufs)?;
        let t = Instant::now();
        let s = CachedWeights::new_reusing(&config, Form::Symmetric, spare);
        let weights = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let (p, extra) = pc(input, &config, &s)?;
        let precond = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let (stats, true_residual) = solve(&config, &s, &*p, &prep.v, &mut x, ws, MAX_ITER)?;
        let solve_seconds = t.elapsed().as_secs_f64();
        let step = start.elapsed().as_secs_f64();
        drop(p);
        if fastest.as_ref().is_none_or(|f| step < f.seconds[0]) {
            fastest = Some(StepRun {
                seconds: [step, weights, precond, solve_seconds],
                stats,
                true_residual,
                extra,
            });
        }
        last = Some((config, s));
        Ok::<(), Error>(())
    })?;
    let (config, s) = last.expect("at least one run");
    Ok((fastest.expect("at least one run"), runs, config, s))
}
