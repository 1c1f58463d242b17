//! One error type for the whole crate: bad input is a value, never a panic or a NaN.

use std::path::PathBuf;

use crate::solver::{SolveStats, StopReason};

/// Everything that can go wrong in `lmc-sph`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// No particles were given.
    #[error("the particle set is empty")]
    Empty,
    /// Two arrays that must have one entry per particle (or per unknown) differ in length.
    #[error("{what} has {got} entries, expected {expected}")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// The length it must have.
        expected: usize,
        /// The length it has.
        got: usize,
    },
    /// A NaN or infinite value where a finite one is required.
    #[error("{what} at index {index} is not finite ({value})")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
        /// Index of the first offending entry.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A mass or smoothing length that is zero or negative.
    #[error("{what} at index {index} must be positive, got {value}")]
    NonPositive {
        /// Which quantity.
        what: &'static str,
        /// Index of the first offending entry.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The kernel support does not fit a periodic axis (minimum image needs support < L/2).
    #[error(
        "kernel support radius {support} does not fit periodic axis {axis} of length {length} \
         (the support must be smaller than half the box)"
    )]
    SupportTooLarge {
        /// Support radius kappa * h_max.
        support: f64,
        /// The axis.
        axis: usize,
        /// The box length along it.
        length: f64,
    },
    /// A coordinate so large that wrapping it into the periodic box loses all precision.
    #[error(
        "particle {index} cannot be wrapped into the box: coordinate {value} on axis {axis} \
         (box length {length})"
    )]
    CannotWrap {
        /// Particle index.
        index: usize,
        /// Axis.
        axis: usize,
        /// Coordinate.
        value: f64,
        /// Box length on that axis.
        length: f64,
    },
    /// An invalid box (non-positive or non-finite length).
    #[error("invalid box: {0}")]
    InvalidDomain(String),
    /// A name (kernel, solver, arrangement, ...) that is not known.
    #[error("unknown {what} '{name}' (expected one of: {expected})")]
    UnknownName {
        /// What kind of name.
        what: &'static str,
        /// The name given.
        name: String,
        /// The accepted names.
        expected: String,
    },
    /// A parameter outside its valid range.
    #[error("invalid {name}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Why it is invalid.
        reason: String,
    },
    /// A kernel asked for in a dimension it has no normalisation for.
    #[error("kernel {kernel} has no {dim}-dimensional form")]
    UnsupportedDimension {
        /// Kernel name.
        kernel: &'static str,
        /// Dimension asked for.
        dim: usize,
    },
    /// A solver stopped without reaching its tolerance; the statistics so far come with it.
    #[error(
        "solver {} stopped: {reason} after {} iterations (relative residual {:.3e})",
        stats.solver, stats.iterations, stats.relative_residual()
    )]
    Solver {
        /// Why it stopped.
        reason: StopReason,
        /// Everything measured up to the stop.
        stats: Box<SolveStats>,
    },
    /// A time integration stopped: where, and why (snapshots written before stay).
    #[error("{scheme} run stopped at t = {t} (step {step}): {source}")]
    RunStopped {
        /// The scheme.
        scheme: String,
        /// Time reached.
        t: f64,
        /// Steps taken.
        step: usize,
        /// The cause (a solver failure carries its statistics).
        source: Box<Error>,
    },
    /// The hydrodynamic time step fell below the run's floor (a flow that has come apart).
    #[error("time step {dt:.3e} below the floor {floor:.3e}")]
    TimeStepCollapse {
        /// The step the criteria asked for.
        dt: f64,
        /// The floor.
        floor: f64,
    },
    /// A factorisation (direct solver or preconditioner) failed.
    #[error("factorisation failed: {0}")]
    Factorisation(String),
    /// The neighbour search could not be built.
    #[error("neighbour search failed: {0}")]
    NeighbourSearch(String),
    /// A run over several processes stopped: this process's own error, or the one another
    /// process (`rank`) hit, so that every process returns an error and none waits for the
    /// others (`crate::distributed`).
    #[error("process {rank} of the distributed run: {message}")]
    Distributed {
        /// The process that failed first (lowest rank among those that failed).
        rank: usize,
        /// Its error, as text.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("I/O error on {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file could be read but not understood.
    #[error("cannot parse {path}: {reason}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

impl From<crate::named::UnknownName> for Error {
    fn from(e: crate::named::UnknownName) -> Self {
        Error::UnknownName {
            what: e.what,
            name: e.name,
            expected: e.expected,
        }
    }
}

impl Error {
    /// Wraps an I/O error with the path it happened on.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(name: &'static str, reason: impl Into<String>) -> Self {
        Error::InvalidParameter {
            name,
            reason: reason.into(),
        }
    }
}

/// Checks that every value is finite, naming the first offender.
pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// Checks that a parameter is finite and strictly positive.
pub(crate) fn check_positive_value(name: &'static str, x: f64) -> Result<()> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("{x} must be finite and positive"),
        ))
    }
}

/// Checks that every value is finite and strictly positive.
pub(crate) fn check_positive(what: &'static str, values: &[f64]) -> Result<()> {
    check_finite(what, values)?;
    match values.iter().position(|&v| v <= 0.0) {
        Some(index) => Err(Error::NonPositive {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// Checks a length.
pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(Error::LengthMismatch {
            what,
            expected,
            got,
        })
    }
}
