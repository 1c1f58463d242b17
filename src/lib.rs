//! # lmc-sph: smoothed particle hydrodynamics with local mass conservation
//!
//! Standard SPH moves particle i with the fluid velocity v_i. In a shear flow that breaks the
//! continuity equation: the summation density drifts by more than itself within one dynamical
//! time. Imaeda & Inutsuka keep v_i as the fluid velocity and move particles with a particle
//! velocity xdot solving their Eq. (1),
//!
//! ```text
//!     sum_j m_j xdot_j W_ij / sum_k m_k W_ik = v_i        for every i,   i.e.  A xdot = v.
//! ```
//!
//! This crate applies A matrix-free through kd-tree neighbour queries (periodic boxes included),
//! assembles it for checks and preconditioners, solves it with preconditioned Krylov methods at
//! every stage of an explicit integrator, and runs the standard and the mass-conserving
//! schemes side by side on the paper's shear flow and, with pressure, viscosity, energy and
//! gravity ([`hydro`]), on the Sod shock tube, the Gresho vortex, a Keplerian ring, Hopkins'
//! disc and a Kelvin–Helmholtz layer.
//!
//! The paper: Yusuke Imaeda (National Astronomical Observatory of Japan) and Shu-ichiro
//! Inutsuka (Kyoto University), *The Local Mass Conservation in SPH*; the method in full:
//! Imaeda & Inutsuka, *Shear Flows in Smoothed Particle Hydrodynamics*, ApJ 569, 501 (2002).
//!
//! ```
//! use lmc_sph::prelude::*;
//! use lmc_sph::problems::{arrange, shear_velocity, unit_box_particles, Arrangement};
//!
//! let particles = unit_box_particles(arrange::<2>(Arrangement::Perturbed, 900, 1)?, 1.0)?;
//! let kernel = Kernel::new(KernelKind::Gaussian, 2)?;
//! let config = Configuration::new(particles, Domain::periodic_unit(), kernel, Par::Rayon)?;
//! let v: Vec<f64> = config.particles().positions().iter().flat_map(shear_velocity).collect();
//! let mut xdot = v.clone();
//! let mut solver = VelocitySolver::new(VelocitySolverOptions::default(), Par::Rayon)?;
//! let stats = solver.solve(&config, &v, &mut xdot, 2)?;
//! assert!(stats.true_residual_inf <= 1e-10); // checked by a fresh application of A
//! # Ok::<(), Error>(())
//! ```
//!
//! # The modules, in the order the data flows
//!
//! | module | what it holds |
//! |---|---|
//! | [`error`], [`named`] | the crate's one error enum; enums with command-line names |
//! | [`geometry`] | the box: lengths, periodic axes, wrapping, minimum image |
//! | [`particles`] | positions, masses, smoothing lengths |
//! | [`kernel`] | smoothing kernels; the pair weight W_ij and the batched row kernels |
//! | [`neighbours`] | kd-tree and cell-grid searches, a brute-force reference, neighbour lists, spatial orders |
//! | [`configuration`] | one particle configuration: particles in their box, kernel, lists, density |
//! | [`operator`] | Eq. (1) as a [`LinearOperator`](operator::LinearOperator): on the fly, cached neighbours, cached weights, assembled |
//! | [`precond`] | preconditioners, built from an assembled matrix |
//! | [`solver`] | CG, GMRES, MINRES, BiCGSTAB over any operator and preconditioner |
//! | [`velocity`] | the solve of Eq. (1) for a configuration: xdot = A^-1 v, its defaults and its check |
//! | [`gradient`] | SPH gradients of velocities and scalar fields |
//! | [`diagnostics`] | density errors, solve summaries |
//! | [`integrate`] | explicit integrators over a small [`System`](integrate::System) trait |
//! | [`scheme`] | the standard and the mass-conserving scheme |
//! | [`hydro`] | pressure, viscosity, energy, gravity: pair functions, loops, the [`Hydro`](hydro::Hydro) system |
//! | [`problems`] | initial conditions: lattices, glass, shear flow, Sod, Gresho, the Keplerian ring, Hopkins' disc, Kelvin–Helmholtz, a random field |
//! | [`io`] | CSV and JSON snapshots, Matrix Market, PNG figures, VTK |
//! | [`distributed`] | past one process: Hilbert-curve decomposition, halos, the operator, the solve and the shear run over processes (MPI with feature `mpi`) |
//! | [`run`] | the shear-flow reproduction, [`run_shear`](run::run_shear); the Sod, Gresho, ring, disc and Kelvin–Helmholtz runs |
//!
//! The [`prelude`] holds the types a solve and a run need. The command line `lmc-sph`
//! (`src/bin/lmc-sph/`) adds no physics: every number it prints comes from these modules.
#![warn(missing_docs)]
// Numerical kernels index several arrays in lock step; an index loop says so most plainly.
#![allow(clippy::needless_range_loop)]
// `!(x > 0.0)` is deliberate wherever a NaN must fail the test too.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod configuration;
pub mod diagnostics;
pub mod distributed;
pub mod error;
pub mod geometry;
pub mod gradient;
pub mod hydro;
pub mod integrate;
pub mod io;
pub mod kernel;
pub mod named;
pub mod neighbours;
pub mod operator;
mod par;
pub mod particles;
pub mod precond;
pub mod problems;
pub(crate) mod rng;
pub mod run;
pub mod scheme;
mod simd;
pub mod solver;
pub mod velocity;

pub use par::Par;

/// The types most programs need: a configuration, its operator, the solve of Eq. (1) with its
/// options and statistics, and the schemes.
pub mod prelude {
    pub use crate::configuration::Configuration;
    pub use crate::error::{Error, Result};
    pub use crate::geometry::Domain;
    pub use crate::kernel::{Kernel, KernelKind};
    pub use crate::operator::{Form, LinearOperator, Strategy};
    pub use crate::par::Par;
    pub use crate::particles::Particles;
    pub use crate::precond::{PrecondKind, Preconditioner};
    pub use crate::scheme::{Scheme, SchemeKind, SchemeOptions};
    pub use crate::solver::{SolveStats, SolverKind, SolverOptions, StopReason};
    pub use crate::velocity::{VelocitySolver, VelocitySolverOptions};
}

/// The README's example, compiled and run as a doctest so it stays true.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
