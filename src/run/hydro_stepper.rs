//! What the hydrodynamic time loop drives ([`HydroStepper`]): one process's [`Hydro`],
//! integrator and state ([`LocalHydro`]), or one process's part of a distributed run
//! (`hydro_distributed.rs`), so that one loop serves both.

use crate::diagnostics::SolveRecord;
use crate::error::Result;
use crate::hydro::Hydro;
use crate::integrate::{Integrator, IntegratorKind, System};

/// The start of a scheme's run, whole (every particle, in id order): positions, the state's
/// second block (v, u, alpha) and the first solve's warm start.
#[derive(Clone, Debug)]
pub(crate) struct HydroStart {
    pub x: Vec<f64>,
    pub block: Vec<f64>,
    pub xdot: Vec<f64>,
}

/// The state at a diagnostic time, whole (every particle, in id order), as evaluated there.
#[derive(Clone, Debug)]
pub(crate) struct HydroView {
    pub x: Vec<f64>,
    pub block: Vec<f64>,
    pub rho: Vec<f64>,
    pub p: Vec<f64>,
    pub xdot: Vec<f64>,
}

/// What the hydrodynamic time loop drives: one process's system and state, or one
/// process's part of a distributed run. The calls are collective there, made in the same
/// order on every process.
pub(crate) trait HydroStepper<const D: usize> {
    /// The sink's accretion, then the rates at t (kept for the next step's first stage);
    /// with `check`, the solve checked by a fresh application of A.
    fn prepare(&mut self, t: f64, check: bool) -> Result<()>;
    /// The true residual of the last checked evaluation (0 otherwise).
    fn residual_inf(&self) -> f64;
    /// The whole state as the last [`HydroStepper::prepare`] evaluated it.
    fn view(&mut self) -> Result<HydroView>;
    /// The hydrodynamic time step at the prepared state.
    fn timestep(&mut self, dt_max: f64) -> Result<f64>;
    /// One step of the integrator from t to t + dt.
    fn step(&mut self, t: f64, dt: f64) -> Result<()>;
    /// Every solve of the time loop so far.
    fn records(&self) -> &[SolveRecord];
    /// The outcome of writes made by one process, for every process.
    fn settle(&mut self, written: Result<()>) -> Result<()> {
        written
    }
}

/// One process's system, integrator and state.
pub(crate) struct LocalHydro<const D: usize> {
    hydro: Hydro<D>,
    integrator: Integrator,
    x: Vec<f64>,
    block: Vec<f64>,
}

impl<const D: usize> LocalHydro<D> {
    /// `hydro` from `start` (positions wrapped into the box), stepped by `integrator`.
    pub(crate) fn new(
        mut hydro: Hydro<D>,
        integrator: IntegratorKind,
        start: HydroStart,
    ) -> Result<Self> {
        let HydroStart { mut x, block, xdot } = start;
        hydro.scheme_mut().set_particle_velocity(&xdot)?;
        hydro.project(&mut x)?;
        Ok(LocalHydro {
            integrator: Integrator::new(integrator, x.len(), block.len()),
            hydro,
            x,
            block,
        })
    }
}

impl<const D: usize> HydroStepper<D> for LocalHydro<D> {
    fn prepare(&mut self, t: f64, check: bool) -> Result<()> {
        self.hydro.apply_sink(&mut self.x, &mut self.block)?;
        self.hydro.prepare(t, &self.x, &self.block, check)
    }

    fn residual_inf(&self) -> f64 {
        self.hydro.evaluated().true_residual_inf
    }

    fn view(&mut self) -> Result<HydroView> {
        let ev = self.hydro.evaluated();
        Ok(HydroView {
            x: self.x.clone(),
            block: self.block.clone(),
            rho: ev.rho.clone(),
            p: ev.p.clone(),
            xdot: ev.xdot.clone(),
        })
    }

    fn timestep(&mut self, dt_max: f64) -> Result<f64> {
        Ok(self.hydro.timestep(dt_max))
    }

    fn step(&mut self, t: f64, dt: f64) -> Result<()> {
        self.integrator
            .step(&mut self.hydro, t, dt, &mut self.x, &mut self.block)
    }

    fn records(&self) -> &[SolveRecord] {
        self.hydro.records()
    }
}
