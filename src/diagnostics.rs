//! Density errors and solve summaries.

use serde::{Deserialize, Serialize};

use crate::solver::SolveStats;

/// Statistics of |rho_i - rho_0| over the particles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DensityError {
    /// The time they were taken at.
    pub t: f64,
    /// max |rho - rho_0|.
    pub max_abs: f64,
    /// mean |rho - rho_0|.
    pub mean_abs: f64,
    /// sqrt(mean (rho - rho_0)^2).
    pub rms: f64,
    /// Fraction of particles with |rho - rho_0| > rho_0 / 2.
    pub frac_over_half: f64,
    /// Fraction of particles with |rho - rho_0| > rho_0.
    pub frac_over_one: f64,
}

impl DensityError {
    /// The statistics of `rho` against the reference density `rho0`, at time `t`.
    pub fn of(t: f64, rho: &[f64], rho0: f64) -> Self {
        let n = rho.len().max(1) as f64;
        let mut e = DensityError {
            t,
            ..Default::default()
        };
        let (mut sum, mut sq, mut half, mut one) = (0.0, 0.0, 0usize, 0usize);
        for &r in rho {
            let d = (r - rho0).abs();
            e.max_abs = e.max_abs.max(d);
            sum += d;
            sq += d * d;
            half += usize::from(d > 0.5 * rho0);
            one += usize::from(d > rho0);
        }
        e.mean_abs = sum / n;
        e.rms = (sq / n).sqrt();
        e.frac_over_half = half as f64 / n;
        e.frac_over_one = one as f64 / n;
        e
    }
}

/// One solve of a run, as recorded by the mass-conserving scheme.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SolveRecord {
    /// Time of the stage.
    pub t: f64,
    /// Iterations.
    pub iterations: usize,
    /// ||v - A xdot||_2 / ||v||_2, fresh application.
    pub true_residual: f64,
    /// ||v - A xdot||_inf / ||v||_inf, fresh application.
    pub true_residual_inf: f64,
    /// Setup plus solve seconds.
    pub seconds: f64,
}

impl SolveRecord {
    /// From a solve's statistics at time `t`.
    pub fn from_stats(t: f64, s: &SolveStats) -> Self {
        SolveRecord {
            t,
            iterations: s.iterations,
            true_residual: s.true_residual,
            true_residual_inf: s.true_residual_inf,
            seconds: s.setup_seconds + s.solve_seconds,
        }
    }
}

/// Summary of the solves of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SolveSummary {
    /// Number of solves.
    pub count: usize,
    /// Mean iterations per solve.
    pub iterations_mean: f64,
    /// Most iterations of one solve.
    pub iterations_max: usize,
    /// Largest ||v - A xdot||_inf / ||v||_inf over the solves.
    pub max_true_residual: f64,
    /// Total seconds in solves (setup included).
    pub seconds: f64,
}

impl SolveSummary {
    /// Summarises `records`.
    pub fn of(records: &[SolveRecord]) -> Self {
        let count = records.len();
        SolveSummary {
            count,
            iterations_mean: records.iter().fold(0.0, |a, r| a + r.iterations as f64)
                / count.max(1) as f64,
            iterations_max: records.iter().map(|r| r.iterations).max().unwrap_or(0),
            max_true_residual: records
                .iter()
                .map(|r| r.true_residual_inf.max(r.true_residual))
                .fold(0.0, f64::max),
            seconds: records.iter().fold(0.0, |a, r| a + r.seconds),
        }
    }
}
