//! Past one process: the particles spread over processes by a Hilbert-curve domain
//! decomposition, halos exchanged, Eq. (1) applied and solved over the processes.
//!
//! The data path, in the order of the files:
//!
//! | file | what |
//! |---|---|
//! | `comm.rs` | [`Comm`]: the collectives the rest needs, combined in rank order; [`SelfComm`] |
//! | `mpi.rs` | `MpiComm`, the MPI world (feature `mpi` only) |
//! | `decomposition.rs` | [`Decomposition`]: the Hilbert curve cut into equal ranges |
//! | `owned.rs` | [`OwnedParticles`]: a process's particles, their ids, their migration ([`MigrationStats`]) |
//! | `halo.rs` | [`Halo`]: other processes' particles within reach, and the value exchange |
//! | `local.rs` | [`LocalSystem`]: own and halo particles in one configuration, by global id |
//! | `operator.rs` | [`DistributedOperator`]: Eq. (1) on the own rows |
//! | `schwarz.rs` | [`Schwarz`]: overlapping preconditioners over processes |
//! | `solve.rs` | [`DistributedSolver`]: the Krylov solve over processes |
//! | `options.rs` | [`DistributedOptions`], [`Processes`]: how a run is spread |
//!
//! The runs over processes are in `crate::run` (`shear_distributed.rs`, `hydro_distributed.rs`).
//!
//! Everything here is deterministic for a given number of processes (the collectives
//! combine the parts in rank order), and an own row of the operator is the one-process row
//! bit for bit for the cached strategies (the local configuration keeps global-id order).
//! Without the `mpi` feature only [`SelfComm`] exists: one process, the same code path.

mod comm;
mod decomposition;
mod halo;
mod local;
#[cfg(feature = "mpi")]
mod mpi;
mod operator;
mod options;
mod owned;
mod schwarz;
mod solve;

pub use comm::{
    agree, gather_counts, max_over_ranks, sum_in_rank_order, Comm, CommReduction, SelfComm,
};
pub use decomposition::{imbalance, keys_of, Decomposition, HISTOGRAM_BITS};
pub use halo::Halo;
pub use local::LocalSystem;
#[cfg(feature = "mpi")]
pub use mpi::MpiComm;
pub use operator::DistributedOperator;
pub use options::{DistributedOptions, Processes};
pub use owned::{MigrationStats, OwnedParticles};
pub use schwarz::{Overlap, Schwarz};
pub use solve::{global_residual, DistributedSolver};
