//! Krylov solvers for A xdot = v (or S xdot = b), sharing options, statistics and stop reasons.

mod options;
mod stats;

pub use options::SolverOptions;
pub use stats::{SolveStats, StopReason};
