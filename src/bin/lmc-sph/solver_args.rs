//! The flags every run shares: the solver of Eq. (1), its preconditioner, the operator's
//! evaluation, the tolerance, the cap, and the thread count.

use clap::Args;
use lmc_sph::precond::{PrecondKind, PrecondOptions};
use lmc_sph::prelude::*;
use lmc_sph::solver::SolverOptions;

use crate::parse::{named, positive};

/// How every solve of A xdot = v is done.
#[derive(Debug, Clone, Args)]
pub struct SolverArgs {
    /// Krylov method (or the direct reference) for A xdot = v.
    #[arg(long, default_value = "cg", value_parser = named::<SolverKind>())]
    pub solver: SolverKind,
    /// Preconditioner [default: ic0 for cg and minres (ic1 in 2D from 100000 particles),
    /// ilu0 for gmres and bicgstab, none for direct].
    #[arg(long, value_parser = named::<PrecondKind>())]
    pub precond: Option<PrecondKind>,
    /// How the operator is applied: weights stored, neighbours stored and the kernel
    /// evaluated anew, or matrix-free through kd-tree queries.
    #[arg(long, default_value = "cached-weights", value_parser = named::<Strategy>())]
    pub strategy: Strategy,
    /// Relative tolerance of every solve on ||v - A xdot|| / ||v||, met in the 2-norm and the
    /// max norm.
    #[arg(long, default_value = "1e-10", allow_negative_numbers = true, value_parser = positive)]
    pub tol: f64,
    /// Iteration cap of every solve.
    #[arg(long, default_value_t = 5000, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_iter: u64,
    /// Rebuild ic0/ic1 on the previous factor's pattern while at most this fraction of the
    /// new matrix's entries falls outside it (0: every build from scratch).
    #[arg(long, default_value = "0", value_parser = crate::parse::non_negative)]
    pub keep_pattern: f64,
    #[command(flatten)]
    pub threads: ThreadArgs,
}

impl SolverArgs {
    /// The library's options for these flags; `restart` is GMRES's restart length.
    pub fn options(&self, restart: usize) -> VelocitySolverOptions {
        VelocitySolverOptions {
            solver: self.solver,
            precond: self.precond,
            strategy: self.strategy,
            krylov: SolverOptions {
                rtol: self.tol,
                max_iter: self.max_iter as usize,
                restart,
                ..Default::default()
            },
            precond_options: PrecondOptions {
                ic_keep_pattern: (self.keep_pattern > 0.0).then_some(self.keep_pattern),
                ..Default::default()
            },
            ..Default::default()
        }
    }
}

/// The thread count of a run.
#[derive(Debug, Clone, Args)]
pub struct ThreadArgs {
    /// Threads of the parallel loops [default: one per core]. The results are the same bits
    /// on any count.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub threads: Option<u64>,
}

impl ThreadArgs {
    /// Runs `f` on a pool of the asked number of threads (rayon's default count, one per
    /// core or `RAYON_NUM_THREADS`, when none is asked). `f` runs on one of the pool's
    /// threads, so its parallel loops start without the futex wake-up that a loop started
    /// from outside any pool costs (at small N, more than the loop).
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> lmc_sph::error::Result<R> {
        let mut builder = rayon::ThreadPoolBuilder::new();
        if let Some(t) = self.threads {
            builder = builder.num_threads(t as usize);
        }
        let pool = builder
            .build()
            .map_err(|e| Error::invalid("threads", e.to_string()))?;
        Ok(pool.install(f))
    }
}
