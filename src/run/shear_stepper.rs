//! What the shear time loop drives ([`ShearStepper`]): one process's scheme, integrator and
//! state ([`LocalStepper`]), or the processes' parts of a distributed run
//! (`crate::distributed`), so that one loop serves both.

use crate::diagnostics::SolveRecord;
use crate::error::Result;
use crate::integrate::Integrator;
use crate::io::snapshot::Snapshot;
use crate::scheme::{Scheme, SchemeKind};

use super::shear_options::ShearOptions;
use crate::geometry::Domain;
use crate::io::snapshot::{BoxMeta, KernelMeta, SnapshotMeta};
use crate::kernel::Kernel;
use crate::operator::Strategy;
use crate::scheme::VelocityMode;
use crate::velocity::true_residual;

/// The start of every scheme's run: flat positions and velocities (N x D), the warm start
/// of the first solve, masses and smoothing lengths.
#[derive(Clone, Debug)]
pub(crate) struct ShearStart {
    pub x: Vec<f64>,
    pub v: Vec<f64>,
    pub xdot: Vec<f64>,
    pub masses: Vec<f64>,
    pub h: Vec<f64>,
}

/// What the shear time loop drives: one process's scheme and state ([`LocalStepper`]), or
/// the processes' parts of a distributed run (`crate::distributed`).
pub(crate) trait ShearStepper<const D: usize> {
    /// The state at an output time, whole (every particle, in id order), with a fresh check
    /// of Eq. (1); for the mass-conserving scheme a solve, the first stage of the next step.
    fn output(
        &mut self,
        opts: &ShearOptions,
        kind: SchemeKind,
        t: f64,
        step: usize,
    ) -> Result<Snapshot>;
    /// One step of the integrator from t to t + dt.
    fn step(&mut self, t: f64, dt: f64) -> Result<()>;
    /// dt = min(C h_min / max |xdot|, dt_max).
    fn courant_dt(&mut self, courant: f64, dt_max: f64) -> Result<f64>;
    /// Every solve of the time loop so far.
    fn records(&self) -> Vec<SolveRecord>;
    /// The outcome of an output time's writes (made by one process) for every process.
    fn settle(&mut self, written: Result<()>) -> Result<()> {
        written
    }
}

/// One process's scheme, integrator and state.
pub(crate) struct LocalStepper<const D: usize> {
    pub scheme: Scheme<D>,
    pub integrator: Integrator,
    pub x: Vec<f64>,
    pub v: Vec<f64>,
}

impl<const D: usize> ShearStepper<D> for LocalStepper<D> {
    fn output(
        &mut self,
        opts: &ShearOptions,
        kind: SchemeKind,
        t: f64,
        step: usize,
    ) -> Result<Snapshot> {
        output(opts, &mut self.scheme, kind, &self.x, &self.v, t, step)
    }

    fn step(&mut self, t: f64, dt: f64) -> Result<()> {
        self.integrator
            .step(&mut self.scheme, t, dt, &mut self.x, &mut self.v)
    }

    fn courant_dt(&mut self, courant: f64, dt_max: f64) -> Result<f64> {
        let hmin = self
            .scheme
            .smoothing_lengths()
            .iter()
            .copied()
            .fold(f64::MAX, f64::min);
        crate::integrate::cfl_dt(courant, hmin, self.scheme.particle_velocity(), D, dt_max)
    }

    fn records(&self) -> Vec<SolveRecord> {
        self.scheme.records().to_vec()
    }
}

/// A stepper for one scheme from the start.
pub(crate) type MakeStepper<'a, const D: usize> = dyn FnMut(&ShearOptions, SchemeKind, &ShearStart) -> Result<Box<dyn ShearStepper<D> + Send + 'a>>
    + 'a;

/// Evaluates the scheme at the output time (for the mass-conserving scheme a solve, warm
/// started from the last one) and packs the state with a fresh residual check. The
/// evaluation is held ([`Scheme::evaluate_held`]): the next step's first stage, at the same
/// state, takes it instead of solving again.
pub(crate) fn output<const D: usize>(
    opts: &ShearOptions,
    scheme: &mut Scheme<D>,
    kind: SchemeKind,
    x: &[f64],
    v: &[f64],
    t: f64,
    step: usize,
) -> Result<Snapshot> {
    scheme.evaluate_held(t, x, v)?;
    let config = scheme.held_configuration().expect("held just now");
    let fluid = scheme.fluid_velocity().to_vec();
    let xdot = scheme.particle_velocity().to_vec();
    // A fresh matrix-free check of Eq. (1), independent of the strategy the solves used.
    let check = match kind {
        SchemeKind::MassConserving => {
            true_residual(
                config,
                Strategy::OnTheFly,
                &fluid,
                &xdot,
                D,
                &mut Vec::new(),
            )?
            .inf
        }
        SchemeKind::Standard => 0.0,
    };
    Ok(shear_snapshot(
        opts,
        kind,
        config.domain(),
        config.kernel(),
        (t, step, check),
        config
            .particles()
            .positions()
            .iter()
            .flatten()
            .copied()
            .collect(),
        config.particles().masses().to_vec(),
        config.particles().h().to_vec(),
        config.density().to_vec(),
        match opts.velocity {
            VelocityMode::Prescribed => fluid,
            VelocityMode::Evolved => v.to_vec(),
        },
        xdot,
    ))
}

/// A shear snapshot of whole arrays (every particle, in id order): flat positions, masses,
/// smoothing lengths, densities, fluid and particle velocities; `(t, step, check)` with
/// the fresh true residual of Eq. (1).
#[allow(clippy::too_many_arguments)]
pub(crate) fn shear_snapshot<const D: usize>(
    opts: &ShearOptions,
    kind: SchemeKind,
    domain: &Domain<D>,
    kernel: &Kernel,
    (t, step, check): (f64, usize, f64),
    positions: Vec<f64>,
    masses: Vec<f64>,
    h: Vec<f64>,
    rho: Vec<f64>,
    v: Vec<f64>,
    xdot: Vec<f64>,
) -> Snapshot {
    let s = &opts.solver;
    let n = masses.len();
    Snapshot {
        meta: SnapshotMeta {
            dimension: D,
            domain: BoxMeta {
                lengths: domain.lengths().to_vec(),
                periodic: domain.periodic().to_vec(),
            },
            kernel: KernelMeta {
                name: kernel.name().into(),
                support_over_h: kernel.support_over_h(),
            },
            h: h.iter().copied().fold(0.0, f64::max),
            n,
            time: t,
            step,
            scheme: kind.name().into(),
            integrator: opts.integrator.name().into(),
            dt: opts.dt,
            solver: s.solver.name().into(),
            precond: s.precond_for(D, n).name().into(),
            tol: s.krylov.rtol,
            true_residual_inf: check,
            viscosity: None,
        },
        positions,
        masses,
        h,
        rho,
        v,
        xdot,
        hydro: None,
    }
}
