//! Observing a solve: a callback sees each iteration and may stop it.

/// What a monitoring callback sees after each iteration.
#[derive(Debug)]
pub struct Progress<'a> {
    /// Iterations so far.
    pub iteration: usize,
    /// The monitored relative residual, the largest over the columns.
    pub residual: f64,
    /// The monitored relative residual of each column.
    pub column_residuals: &'a [f64],
}

/// What the callback answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Go on.
    Continue,
    /// Stop now (the solve returns an error with [`crate::solver::StopReason::StoppedByCallback`]).
    Stop,
}

/// A monitoring callback.
pub type Monitor<'m> = &'m mut dyn FnMut(&Progress<'_>) -> Control;
