//! One options type for every solver.

use crate::error::{Error, Result};

/// Options shared by every solver. The iteration cap is always finite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverOptions {
    /// Relative tolerance on ||v - A x|| / ||v|| (each column).
    pub rtol: f64,
    /// Absolute tolerance on ||v - A x|| (each column); converged when either holds.
    pub atol: f64,
    /// Iteration cap (finite).
    pub max_iter: usize,
    /// Restart length of GMRES(m).
    pub restart: usize,
    /// Keep the residual history.
    pub record_history: bool,
    /// Columns share one scale: each column's relative residual is taken against the largest
    /// column's ||b|| (the components of one vector field), so a component that is round-off
    /// is not solved to round-off of itself. Off by default: each column against its own ||b||.
    pub joint: bool,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            rtol: 1e-10,
            atol: 0.0,
            max_iter: 1000,
            restart: 50,
            record_history: true,
            joint: false,
        }
    }
}

impl SolverOptions {
    /// Checks the options: tolerances finite and non-negative (not both zero), caps positive.
    pub fn validate(&self) -> Result<()> {
        if !(self.rtol.is_finite() && self.rtol >= 0.0) {
            return Err(Error::invalid(
                "rtol",
                format!("{} must be finite and >= 0", self.rtol),
            ));
        }
        if !(self.atol.is_finite() && self.atol >= 0.0) {
            return Err(Error::invalid(
                "atol",
                format!("{} must be finite and >= 0", self.atol),
            ));
        }
        if self.rtol == 0.0 && self.atol == 0.0 {
            return Err(Error::invalid(
                "tolerance",
                "rtol and atol cannot both be zero",
            ));
        }
        if self.max_iter == 0 {
            return Err(Error::invalid("max_iter", "must be at least 1"));
        }
        if self.restart == 0 {
            return Err(Error::invalid("restart", "must be at least 1"));
        }
        Ok(())
    }
}
