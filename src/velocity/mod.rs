//! The solve of Eq. (1) for a configuration, A xdot = v: the one place that knows both the
//! particles and the Krylov methods.
//!
//! [`VelocitySolver`] picks the form (S = M W M for CG and MINRES, A for GMRES and
//! BiCGSTAB), builds the preconditioner from the cached weights
//! ([`build_preconditioner`]; [`default_preconditioner`] when none is named) and keeps it by
//! policy, warm-starts, and checks every solve by [`true_residual`], a fresh application of
//! the matrix-free A.

mod defaults;
mod preconditioner;
mod residual;
mod rhs;
mod solver;

pub use defaults::{default_preconditioner, IC1_FROM};
pub use preconditioner::build_preconditioner;
pub(crate) use residual::{check_strategy, residual_sums};
pub use residual::{residual_of, true_residual, Residual};
pub use rhs::{residual_weights, symmetric_rhs};
pub(crate) use solver::solve_checked;
pub use solver::{VelocitySolver, VelocitySolverOptions};
