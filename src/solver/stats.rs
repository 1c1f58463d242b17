//! One statistics type and one stop-reason enum for every solver.

use std::fmt;

use serde::{Deserialize, Serialize};

/// Why a solve stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// Every column met its tolerance.
    Converged,
    /// The iteration cap was reached first.
    MaxIterations,
    /// A recurrence broke down (a zero or non-representable divisor).
    Breakdown,
    /// The operator showed non-positive curvature (p . S p <= 0): not SPD, CG cannot go on.
    IndefiniteOperator,
    /// The preconditioner showed r . M^-1 r <= 0: not SPD.
    IndefinitePreconditioner,
    /// A NaN or infinity appeared in the input or in the iteration.
    NonFinite,
    /// The monitoring callback asked to stop.
    StoppedByCallback,
}

impl StopReason {
    /// The name used in tables and JSON.
    pub fn name(self) -> &'static str {
        match self {
            StopReason::Converged => "converged",
            StopReason::MaxIterations => "max-iterations",
            StopReason::Breakdown => "breakdown",
            StopReason::IndefiniteOperator => "indefinite-operator",
            StopReason::IndefinitePreconditioner => "indefinite-preconditioner",
            StopReason::NonFinite => "non-finite",
            StopReason::StoppedByCallback => "stopped-by-callback",
        }
    }

    /// True only for [`StopReason::Converged`].
    pub fn is_converged(self) -> bool {
        self == StopReason::Converged
    }
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

/// What a solve did. Residuals are relative, ||v - A x|| / ||v|| in the 2-norm of each column,
/// the largest over the columns (a column with v = 0 counts as 0).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SolveStats {
    /// The solver's name.
    pub solver: String,
    /// The preconditioner's name.
    pub precond: String,
    /// Iterations done (zero when the initial guess already met the tolerance).
    pub iterations: usize,
    /// Applications of the operator (of all columns at once), the final check included.
    pub operator_applications: usize,
    /// Applications of the preconditioner.
    pub precond_applications: usize,
    /// The monitored relative residual: before the first iteration, then after each.
    pub residual_history: Vec<f64>,
    /// The relative residual from a fresh application of A after the solve (2-norm).
    pub true_residual: f64,
    /// The same in the max norm: ||v - A x||_inf / ||v||_inf.
    pub true_residual_inf: f64,
    /// Seconds spent building the preconditioner (filled by whoever built it).
    pub setup_seconds: f64,
    /// Seconds spent in the solve.
    pub solve_seconds: f64,
    /// Why it stopped.
    pub reason: Option<StopReason>,
}

impl SolveStats {
    /// The last monitored relative residual (or the true one if nothing was monitored).
    pub fn relative_residual(&self) -> f64 {
        self.residual_history
            .last()
            .copied()
            .unwrap_or(self.true_residual)
    }
}
