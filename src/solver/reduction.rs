//! Where the sums of a solver's dot products and norms are completed.
//!
//! A Krylov method reduces every inner product over the rows it holds
//! ([`Workspace`](super::Workspace)'s deterministic chunked sums). When the rows are spread
//! over several processes (`crate::distributed`, feature `mpi`), each process holds a part:
//! a [`Reduction`] adds the parts of all processes, in an order that does not depend on
//! timing, so that every process sees the same bits and takes the same branch.

use std::fmt::Debug;

/// Completes per-process partial sums into global sums, the same bits on every process.
///
/// Called by every process in the same order (collectively): once per dot product or norm
/// of the method, with one value per column. An implementation that is not collective
/// (a process skipping a call) deadlocks an MPI run; the solvers never skip one.
pub trait Reduction: Send + Sync + Debug {
    /// Replaces each entry of `partials` (this process's sum) by the sum over all processes.
    fn sum(&self, partials: &mut [f64]);
}
