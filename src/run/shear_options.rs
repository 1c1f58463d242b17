//! The options of the paper's shear run ([`ShearOptions`]) and their checks.

use std::path::PathBuf;

use serde::Serialize;

use crate::error::{check_positive_value, Error, Result};
use crate::gradient::GradientKind;
use crate::integrate::IntegratorKind;
use crate::kernel::KernelKind;
use crate::par::Par;
use crate::problems::{Arrangement, GlassOptions};
use crate::scheme::{SchemeKind, VelocityMode};
use crate::velocity::{VelocitySolver, VelocitySolverOptions};

/// Everything the shear run uses. The defaults reproduce the paper: N = 4000 in 2D, a glass
/// start, the Gaussian at h = 1/sqrt(N), midpoint RK2 with dt = 0.01 to t = 2.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShearOptions {
    /// Particle count.
    pub n: usize,
    /// Initial arrangement.
    #[serde(serialize_with = "ser_display")]
    pub arrangement: Arrangement,
    /// Seed of the arrangement.
    pub seed: u64,
    /// Kernel.
    #[serde(serialize_with = "ser_display")]
    pub kernel: KernelKind,
    /// h over the mean spacing N^(-1/D).
    pub h_factor: f64,
    /// End time.
    pub t_end: f64,
    /// Time step (the largest, with a Courant number).
    pub dt: f64,
    /// Courant number C for dt = C h / max |xdot| (capped by `dt`); `None`: fixed dt.
    pub courant: Option<f64>,
    /// Integrator.
    #[serde(serialize_with = "ser_display")]
    pub integrator: IntegratorKind,
    /// Eq. (1) solver of the mass-conserving scheme.
    #[serde(serialize_with = "ser_solver")]
    pub solver: VelocitySolverOptions,
    /// Prescribed or evolved fluid velocity.
    #[serde(serialize_with = "ser_display")]
    pub velocity: VelocityMode,
    /// Gradient estimate of the evolved velocity.
    #[serde(serialize_with = "ser_display")]
    pub gradient: GradientKind,
    /// The schemes to run, in order.
    #[serde(serialize_with = "ser_schemes")]
    pub schemes: Vec<SchemeKind>,
    /// Interval of the density diagnostics.
    pub diag_every: f64,
    /// Times of snapshots (t = 0, 1, 2 and the end by default).
    pub snapshot_times: Vec<f64>,
    /// Time of the Fig. 1 panels.
    pub figure_time: f64,
    /// Output directory (`None`: nothing written).
    pub out: Option<PathBuf>,
    /// Restart one scheme from this snapshot CSV instead of the initial condition.
    pub restart: Option<PathBuf>,
    /// Glass relaxation options.
    #[serde(skip)]
    pub glass: GlassOptions,
}

pub(crate) fn ser_display<T: std::fmt::Display, S: serde::Serializer>(
    t: &T,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(&t.to_string())
}
pub(crate) fn ser_schemes<S: serde::Serializer>(
    v: &[SchemeKind],
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeSeq;
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for k in v {
        seq.serialize_element(k.name())?;
    }
    seq.end()
}
pub(crate) fn ser_solver<S: serde::Serializer>(
    c: &VelocitySolverOptions,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(5))?;
    m.serialize_entry("solver", c.solver.name())?;
    m.serialize_entry("precond", &c.precond.map(|p| p.name()))?;
    m.serialize_entry("strategy", c.strategy.name())?;
    m.serialize_entry("tol", &c.krylov.rtol)?;
    m.serialize_entry("max_iter", &c.krylov.max_iter)?;
    m.end()
}

impl Default for ShearOptions {
    fn default() -> Self {
        ShearOptions {
            n: 4000,
            arrangement: Arrangement::Glass,
            seed: 1,
            kernel: KernelKind::Gaussian,
            h_factor: 1.0,
            t_end: 2.0,
            dt: 0.01,
            courant: None,
            integrator: IntegratorKind::Midpoint,
            solver: VelocitySolverOptions::default(),
            velocity: VelocityMode::Prescribed,
            gradient: GradientKind::Corrected,
            schemes: SchemeKind::ALL.to_vec(),
            diag_every: 0.05,
            snapshot_times: vec![0.0, 1.0, 2.0],
            figure_time: 1.0,
            out: None,
            restart: None,
            glass: GlassOptions::default(),
        }
    }
}

impl ShearOptions {
    /// Checks every option before any work is done (and prepares the output directory).
    pub fn validate(&self, dim: usize) -> Result<()> {
        self.validate_for(dim, true)
    }

    /// [`ShearOptions::validate`], the output directory prepared only when `writes` (the one
    /// process of a distributed run that writes).
    pub(crate) fn validate_for(&self, dim: usize, writes: bool) -> Result<()> {
        let pos = check_positive_value;
        if !(2..=3).contains(&dim) {
            return Err(Error::invalid("dimension", format!("{dim} (2 or 3)")));
        }
        if self.n == 0 {
            return Err(Error::Empty);
        }
        pos("t-end", self.t_end)?;
        pos("dt", self.dt)?;
        pos("h-factor", self.h_factor)?;
        pos("diagnostics interval", self.diag_every)?;
        if let Some(c) = self.courant {
            pos("Courant number", c)?;
        }
        if self.schemes.is_empty() {
            return Err(Error::invalid("schemes", "at least one"));
        }
        for &t in &self.snapshot_times {
            if !(t.is_finite() && t >= 0.0) {
                return Err(Error::invalid("snapshot time", format!("{t}")));
            }
        }
        VelocitySolver::new(self.solver, Par::Seq)?;
        if let (Some(out), true) = (&self.out, writes) {
            crate::io::prepare_output(out)?;
        }
        Ok(())
    }
}
