//! The cases a report measures and the previous step each one starts from.
//!
//! The configuration of a case: a perturbed lattice (seed 1) in the periodic unit box, moved
//! along the exact shear map to T = 1, equal masses 1/N, h = `h_factor` N^(-1/D),
//! renumbered along a Morton curve. A "previous step" is solved there from xdot = v (CG +
//! ic1 in 2D, ic0 in 3D, to the tolerance); the particles then move by one time step of the
//! paper's Courant number ([`COURANT`]) with that xdot (what the mass-conserving scheme
//! does), and the step measured ([`super::step`]) is the one at the new positions, its solve
//! warm-started from the previous xdot.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use lmc_sph::configuration::Configuration;
use lmc_sph::error::{Error, Result};
use lmc_sph::geometry::Domain;
use lmc_sph::kernel::{Kernel, KernelKind};
use lmc_sph::operator::{CachedWeights, Form};
use lmc_sph::precond::{IncompleteCholesky, PrecondKind};
use lmc_sph::problems::{arrange, shear_map, shear_velocity, unit_box_particles, Arrangement};
use lmc_sph::solver::Workspace;
use lmc_sph::Par;

use super::solve::{build_ic, solve};

/// The incomplete Cholesky preconditioners a step is measured with (ic1 in 2D only); a time
/// loop would pick the faster, and the report's step targets and the peer comparison do.
pub const IC_KINDS: [PrecondKind; 2] = [PrecondKind::Ic0, PrecondKind::Ic1];

/// One configuration to measure.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// Spatial dimension (2 or 3).
    pub dim: usize,
    /// Number of particles.
    pub n: usize,
    /// The kernel.
    pub kernel: KernelKind,
    /// h in units of the mean spacing.
    pub h_factor: f64,
}

impl Case {
    /// A short label, e.g. `2D 1e5 gaussian 1Δ`.
    pub fn label(&self) -> String {
        format!(
            "{}D {} {} {}Δ",
            self.dim,
            fmt_count(self.n),
            self.kernel.name(),
            self.h_factor
        )
    }
}

/// `100000` as `1e5`, other counts as they are.
pub fn fmt_count(n: usize) -> String {
    let mut m = n;
    let mut e = 0;
    while m >= 10 && m.is_multiple_of(10) {
        m /= 10;
        e += 1;
    }
    if e >= 3 {
        if m == 1 {
            format!("1e{e}")
        } else {
            format!("{m}e{e}")
        }
    } else {
        n.to_string()
    }
}

/// The Courant number of the time step between the previous and the measured step,
/// dt = C h_min / max |xdot|: the paper's dt = 0.01 at N = 4000 (h = 1/sqrt(4000), |v| <= 1)
/// is C = 0.63. A fixed dt would move the particles by more smoothing lengths the larger N is
/// (dt = 0.01 is 10 h at 2D N = 10^6), which no time loop does.
pub const COURANT: f64 = 0.63;
/// The largest time step: the paper's.
pub const DT_MAX: f64 = 0.01;
/// Iteration cap of the measured solves.
pub const MAX_ITER: usize = 20_000;
/// Iteration cap of the solve with a kept preconditioner: it is measured to show what
/// keeping costs, and it costs hundreds of iterations (docs/benchmarks-notes.md), so the
/// solve stops here and the report shows a lower bound.
pub const KEPT_MAX_ITER: usize = 60;
/// The largest 3D N at which the kept preconditioner is measured: at 3D N = 10^6 its capped
/// solve alone would outlast the rest of the case, and N = 10^5 shows the same.
pub const KEPT_3D_MAX_N: usize = 100_000;

/// The previous step of a case: the configuration the measured step starts from.
#[derive(Clone, Debug)]
pub struct Prepared<const D: usize> {
    /// The case.
    pub case: Case,
    /// Positions of the measured step (moved by dt, wrapped).
    pub positions: Vec<[f64; D]>,
    /// The fluid velocity at those positions (row-major, D columns).
    pub v: Vec<f64>,
    /// The previous step's particle velocity: the warm start.
    pub xdot_prev: Vec<f64>,
    /// Iterations of the previous step's solve (CG + ic1 in 2D, ic0 in 3D, from xdot = v).
    pub cold_iterations: usize,
    /// The diagonal shift of that step's IC(0): where the measured step's search starts.
    pub ic0_shift: Option<f64>,
    /// The same for ic1 (2D; `None` in 3D, where ic1 is not run): each preconditioner's
    /// search starts from its own previous shift, never from another's.
    pub ic1_shift: Option<f64>,
    /// The time step between the previous and the measured step.
    pub dt: f64,
    /// The previous step's preconditioner (ic1 in 2D, ic0 in 3D), factorised at the
    /// previous positions: what a time loop that keeps its preconditioner solves with.
    pub kept: Arc<IncompleteCholesky>,
}

impl<const D: usize> Prepared<D> {
    /// The kind of [`Prepared::kept`]: ic1 in 2D, ic0 in 3D.
    pub fn kept_kind(&self) -> PrecondKind {
        if D == 2 {
            PrecondKind::Ic1
        } else {
            PrecondKind::Ic0
        }
    }
}

/// Builds the sheared configuration, solves the previous step and moves the particles.
/// Runs on the current rayon pool.
pub fn prepare<const D: usize>(case: Case, ws: &mut Workspace) -> Result<Prepared<D>> {
    if case.dim != D {
        return Err(Error::invalid(
            "dimension",
            format!("case of dimension {} run as {D}", case.dim),
        ));
    }
    let domain = Domain::<D>::periodic_unit();
    let mut pos = arrange::<D>(Arrangement::Perturbed, case.n, 1)?;
    shear_map(&mut pos, 1.0)?;
    domain.wrap_all(&mut pos)?;
    // Neighbours near in memory (every pair loop is faster: §3 of the report). In 3D, where
    // ic0 is the step's preconditioner, the order moves its iterations (10 against 11 at
    // N = 10^5, 13 against 10 at 10^6 with the Gaussian), and at 10^6 its setup takes a fifth
    // less and the whole step a tenth less than in the lattice order (docs/benchmarks.md §8).
    let order = lmc_sph::neighbours::morton_order(&pos)?;
    pos = order.iter().map(|&k| pos[k]).collect();
    let kernel = Kernel::new(case.kernel, D)?;
    let config = Configuration::new(
        unit_box_particles(pos, case.h_factor)?,
        domain,
        kernel,
        Par::Rayon,
    )?;
    let v0 = velocity(config.particles().positions());
    let weights = CachedWeights::new(&config, Form::Symmetric);
    // The previous step's IC(0) shift, for the measured ic0 step's search to start from (as
    // a time loop would); in 2D its solve uses ic1 (fewer iterations in any order).
    let pc0 = build_ic(D, &weights, PrecondKind::Ic0, None)?;
    let ic0_shift = Some(pc0.shift());
    let pc = if D == 2 {
        drop(pc0);
        build_ic(D, &weights, PrecondKind::Ic1, None)?
    } else {
        pc0
    };
    let ic1_shift = (D == 2).then(|| pc.shift());
    let mut x = v0.clone();
    let (stats, _) = solve(&config, &weights, &pc, &v0, &mut x, ws, MAX_ITER)?;
    let h_min = config
        .particles()
        .h()
        .iter()
        .fold(f64::INFINITY, |a, &b| a.min(b));
    let dt = lmc_sph::integrate::cfl_dt(COURANT, h_min, &x, D, DT_MAX)?;
    let mut moved: Vec<[f64; D]> = config
        .particles()
        .positions()
        .iter()
        .enumerate()
        .map(|(i, p)| std::array::from_fn(|k| p[k] + dt * x[i * D + k]))
        .collect();
    domain.wrap_all(&mut moved)?;
    let v = velocity(&moved);
    Ok(Prepared {
        case,
        positions: moved,
        v,
        xdot_prev: x,
        cold_iterations: stats.iterations,
        ic0_shift,
        ic1_shift,
        dt,
        kept: Arc::new(pc),
    })
}

fn velocity<const D: usize>(pos: &[[f64; D]]) -> Vec<f64> {
    pos.iter().flat_map(shear_velocity).collect()
}
