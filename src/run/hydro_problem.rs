//! What a hydrodynamic run is given: its options (the command line's common flags) and its
//! problem (the initial state).

use std::path::PathBuf;

use serde::Serialize;

use crate::distributed::Processes;
use crate::error::{check_positive_value, Error, Result};
use crate::geometry::Domain;
use crate::hydro::HydroOptions;
use crate::integrate::IntegratorKind;
use crate::kernel::KernelKind;
use crate::par::Par;
use crate::problems::InitialState;
use crate::scheme::SchemeKind;
use crate::velocity::{VelocitySolver, VelocitySolverOptions};

/// The options every hydrodynamic run shares (the command line's common flags).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HydroRunOptions {
    /// The schemes to run, in order.
    #[serde(serialize_with = "super::shear::ser_schemes")]
    pub schemes: Vec<SchemeKind>,
    /// Kernel.
    #[serde(serialize_with = "crate::named::serialize_name")]
    pub kernel: KernelKind,
    /// h over the particle spacing.
    pub h_factor: f64,
    /// Integrator.
    #[serde(serialize_with = "crate::named::serialize_name")]
    pub integrator: IntegratorKind,
    /// Eq. (1) solver of the mass-conserving scheme.
    #[serde(serialize_with = "super::shear::ser_solver")]
    pub solver: VelocitySolverOptions,
    /// End time.
    pub t_end: f64,
    /// The largest time step (the hydrodynamic criteria choose smaller ones).
    pub dt_max: f64,
    /// The physics.
    pub hydro: HydroOptions,
    /// Interval of the diagnostics.
    pub diag_every: f64,
    /// Output directory (`None`: nothing written).
    pub out: Option<PathBuf>,
    /// Also write every snapshot as VTK (`.vtu`, with a `.pvd` series).
    pub vtk: bool,
    /// Continue from this snapshot of the same problem (its scheme only) instead of starting
    /// at t = 0: the run then ends bit-identical to the one that wrote it.
    pub restart: Option<PathBuf>,
    /// A run whose step falls below this fraction of its first step stops, the flow having
    /// come apart (0: never).
    pub dt_floor: f64,
    /// A scheme's run that stops mid-way (a solver failure, the step below `dt_floor`) ends
    /// there with [`HydroRun::stopped`](super::hydro::HydroRun::stopped) set and its diagnostics kept, and the next scheme
    /// runs; otherwise the whole call fails with [`Error::RunStopped`].
    pub keep_stopped: bool,
    /// The processes the run is spread over (default: this one alone). Every process
    /// computes the same diagnostics and results; only the first writes files: set it with
    /// [`HydroRunOptions::spread_over`], which clears `out` on the others.
    #[serde(skip)]
    pub processes: Processes,
}

impl Default for HydroRunOptions {
    /// Both schemes, the Gaussian at h = spacing, midpoint RK2, the default solver, an ideal
    /// gas with constant alpha = 1 and C = 0.3, diagnostics every 0.05, nothing written.
    fn default() -> Self {
        HydroRunOptions {
            schemes: SchemeKind::ALL.to_vec(),
            kernel: KernelKind::Gaussian,
            h_factor: 1.0,
            integrator: IntegratorKind::Midpoint,
            solver: hydro_solver(VelocitySolverOptions::default()),
            t_end: 1.0,
            dt_max: 0.01,
            hydro: HydroOptions::default(),
            diag_every: 0.05,
            out: None,
            vtk: false,
            restart: None,
            dt_floor: 0.0,
            keep_stopped: false,
            processes: Processes::default(),
        }
    }
}

/// `solver` with its columns measured against one scale (`SolverOptions::joint`): the
/// components of v share one, and a transverse component that is round-off (Sod's v_y) would
/// otherwise be chased to round-off of itself.
pub fn hydro_solver(mut solver: VelocitySolverOptions) -> VelocitySolverOptions {
    solver.krylov.joint = true;
    solver
}

impl HydroRunOptions {
    /// These options spread over `processes`, `out` kept by the process that writes (the
    /// first) and cleared on the others, so that each file is written once.
    pub fn spread_over(mut self, processes: Processes) -> Self {
        if !processes.writes() {
            self.out = None;
        }
        self.processes = processes;
        self
    }

    /// The adiabatic index of the ideal gas `problem` needs (an error for another equation of
    /// state).
    pub fn ideal_gamma(&self, problem: &str) -> Result<f64> {
        match self.hydro.eos {
            crate::hydro::EquationOfState::IdealGas { gamma } => Ok(gamma),
            _ => Err(Error::invalid(
                "equation of state",
                format!("{problem} needs an ideal gas"),
            )),
        }
    }

    /// Checks every option before any work is done (and that `out` is writable).
    pub fn validate(&self) -> Result<()> {
        if self.schemes.is_empty() {
            return Err(Error::invalid("schemes", "at least one"));
        }
        check_positive_value("t-end", self.t_end)?;
        check_positive_value("dt", self.dt_max)?;
        check_positive_value("h-factor", self.h_factor)?;
        check_positive_value("diagnostics interval", self.diag_every)?;
        if !(0.0..1.0).contains(&self.dt_floor) {
            return Err(Error::invalid(
                "dt floor",
                format!("{} must be a fraction in [0, 1)", self.dt_floor),
            ));
        }
        self.hydro.validate()?;
        VelocitySolver::new(self.solver, Par::Seq)?;
        if let Some(out) = &self.out {
            crate::io::prepare_output(out)?;
        }
        Ok(())
    }
}

/// An initial state: the box, the particles and their fluid state.
#[derive(Clone, Debug)]
pub struct HydroProblem<const D: usize> {
    /// The problem's name (file stems, titles).
    pub name: &'static str,
    /// The box.
    pub domain: Domain<D>,
    /// Positions, N x D.
    pub positions: Vec<f64>,
    /// Masses.
    pub masses: Vec<f64>,
    /// Smoothing lengths.
    pub h: Vec<f64>,
    /// Fluid velocities, N x D.
    pub v: Vec<f64>,
    /// Specific internal energies.
    pub u: Vec<f64>,
    /// The centre of the angular momentum.
    pub centre: [f64; D],
    /// The exact density, when uniform (the density error is then recorded against it).
    pub density: Option<f64>,
    /// Times of snapshots besides the end.
    pub snapshot_times: Vec<f64>,
}

impl<const D: usize> HydroProblem<D> {
    /// A problem from an initial state, every particle's h `h_factor` spacings, no snapshots
    /// but the end's and no exact density.
    pub fn from_initial(
        name: &'static str,
        init: InitialState<D>,
        h_factor: f64,
        centre: [f64; D],
    ) -> Self {
        let n = init.masses.len();
        HydroProblem {
            name,
            domain: init.domain,
            positions: init.positions,
            masses: init.masses,
            h: vec![h_factor * init.spacing; n],
            v: init.v,
            u: init.u,
            centre,
            density: None,
            snapshot_times: Vec::new(),
        }
    }
}
