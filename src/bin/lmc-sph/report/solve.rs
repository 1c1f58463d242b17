//! The solve every measured step shares, through the library's [`lmc_sph::velocity`]: CG on
//! the symmetric form S xdot = b, preconditioned from the cached weights in place and checked
//! by a fresh application of A.

use lmc_sph::configuration::Configuration;
use lmc_sph::error::{Error, Result};
use lmc_sph::operator::{CachedWeights, Strategy};
use lmc_sph::precond::{
    IcOrdering, IncompleteCholesky, PrecondKind, PrecondOptions, Preconditioner,
};
use lmc_sph::solver::{cg, LinearSystem, SolveStats, SolverOptions, Workspace};
use lmc_sph::velocity::{build_preconditioner, residual_weights, symmetric_rhs, true_residual};
use lmc_sph::Par;

/// The tolerance of every solve: ||v - A xdot||_2 / ||v||_2 per column.
pub const RTOL: f64 = 1e-10;

/// The order of ic1 in the steps: two index ranges (slabs of the Morton-ordered particles)
/// factorised and solved in parallel, natural order within each, so that the preconditioner
/// uses both threads of the machines it is measured on. More parts put more rows into the
/// separator, eliminated last, and cost iterations: at 2D N = 10^6, 5 like the natural order
/// with 2 parts, 7 with 4 or 8 (docs/benchmarks.md §8).
pub const IC1_ORDERING: IcOrdering = IcOrdering::Partitioned {
    parts: 2,
    threshold: 1.0,
};

/// The order of ic0 in the 3D steps, for the same reason: two slabs in parallel, the
/// strongly coupled rows first within each (as the default order, which is sequential). At
/// 3D N = 10^6 on 2 threads it keeps the default's iterations (13 with the Gaussian, 7 with
/// Wendland C4) and cuts the setup and the solve (docs/benchmarks.md §8). In 2D ic0 keeps the
/// default: there the partitioned pointwise order needed a shift and twice the iterations
/// (docs/solvers.md §5).
pub const IC0_ORDERING_3D: IcOrdering = IcOrdering::Partitioned {
    parts: 2,
    threshold: 0.75,
};

/// The preconditioner settings of a step in `dim` dimensions: the defaults, ic1 in
/// [`IC1_ORDERING`], in 3D ic0 in [`IC0_ORDERING_3D`], and IC's shift search starting from
/// `shift_hint` (the previous step's shift of the same kind, as a time loop would pass it).
fn step_options(dim: usize, shift_hint: Option<f64>) -> PrecondOptions {
    let defaults = PrecondOptions::default();
    PrecondOptions {
        ic_shift_hint: shift_hint,
        ic1_ordering: IC1_ORDERING,
        ic0_ordering: if dim == 3 {
            IC0_ORDERING_3D
        } else {
            defaults.ic0_ordering
        },
        ..defaults
    }
}

/// The preconditioner `kind` of a step, built from the weights in place
/// ([`build_preconditioner`] with [`step_options`]).
pub fn build_pc<const D: usize>(
    config: &Configuration<D>,
    weights: &CachedWeights,
    kind: PrecondKind,
    shift_hint: Option<f64>,
) -> Result<Box<dyn Preconditioner + Send>> {
    build_preconditioner(
        config,
        weights,
        kind,
        &step_options(D, shift_hint),
        Par::Rayon,
    )
}

/// Incomplete Cholesky of `kind` (ic0, or ic1 in [`IC1_ORDERING`]) in `dim` dimensions
/// from the weights in place, by its type: the factor a later step keeps or refactorises.
pub fn build_ic(
    dim: usize,
    weights: &CachedWeights,
    kind: PrecondKind,
    shift_hint: Option<f64>,
) -> Result<IncompleteCholesky> {
    let fill = kind
        .ic_fill()
        .ok_or_else(|| Error::invalid("preconditioner", format!("{kind} is no IC")))?;
    IncompleteCholesky::from_weights(
        weights,
        &step_options(dim, shift_hint).ic_options(fill, Par::Rayon),
    )
}

/// CG on S xdot = b ([`symmetric_rhs`]) with the weights `s`, stopping on
/// ||v - A xdot|| / ||v|| <= [`RTOL`] ([`residual_weights`]) or after `max_iter` iterations;
/// returns the statistics and ||v - A xdot||_2 / ||v||_2 from [`true_residual`] (a fresh
/// application of A, the weights checked through the neighbour lists), which a solve that
/// stops short carries in the statistics of its error.
pub fn solve<const D: usize>(
    config: &Configuration<D>,
    s: &CachedWeights,
    pc: &dyn Preconditioner,
    v: &[f64],
    x: &mut [f64],
    ws: &mut Workspace,
    max_iter: usize,
) -> Result<(SolveStats, f64)> {
    let mut b = vec![0.0; config.len() * D];
    symmetric_rhs(config, v, D, &mut b);
    let mut w = Vec::new();
    residual_weights(config, &mut w);
    let sys = LinearSystem {
        op: s,
        b: &b,
        ncols: D,
        weights: Some(&w),
    };
    let opts = SolverOptions {
        rtol: RTOL,
        max_iter,
        record_history: false,
        ..Default::default()
    };
    let out = cg(&sys, pc, x, &opts, ws, None);
    let residual = |x: &[f64], scratch: &mut Vec<f64>| {
        true_residual(config, Strategy::CachedWeights, v, x, D, scratch).map(|r| r.two)
    };
    match out {
        Ok(stats) => Ok((stats, residual(&*x, &mut b)?)),
        Err(Error::Solver { reason, mut stats }) => {
            stats.true_residual = residual(&*x, &mut b)?;
            Err(Error::Solver { reason, stats })
        }
        Err(e) => Err(e),
    }
}
