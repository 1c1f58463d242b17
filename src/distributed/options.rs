//! How a distributed run decomposes and rebalances ([`DistributedOptions`]), and the
//! processes a run is spread over ([`Processes`], carried by the options of a run).

use std::sync::Arc;

use super::comm::Comm;
use super::schwarz::Overlap;

/// How a distributed run decomposes and rebalances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DistributedOptions {
    /// Re-cut the curve when max / mean − 1 of the particle counts exceeds this (10 %).
    pub rebalance_threshold: f64,
    /// The largest halo, in own particles, before a decomposition is refused as too fine
    /// for the kernel's reach (4).
    pub max_halo_ratio: f64,
    /// The preconditioner's overlap; `None`: [`Overlap::default_for`] the solver.
    pub overlap: Option<Overlap>,
}

impl Default for DistributedOptions {
    fn default() -> Self {
        DistributedOptions {
            rebalance_threshold: 0.10,
            max_halo_ratio: 4.0,
            overlap: None,
        }
    }
}

/// The processes a run is spread over: none (one process, the plain path) or a communicator
/// with the options of the decomposition.
#[derive(Clone, Default)]
pub struct Processes {
    /// The processes; `None`: this process alone.
    pub comm: Option<Arc<dyn Comm>>,
    /// The decomposition's options.
    pub options: DistributedOptions,
}

impl Processes {
    /// Spread over `comm` with the default options.
    pub fn over(comm: Arc<dyn Comm>) -> Self {
        Processes {
            comm: Some(comm),
            options: DistributedOptions::default(),
        }
    }

    /// Whether this process writes the run's files: the first process, or the only one.
    pub fn writes(&self) -> bool {
        self.comm.as_ref().is_none_or(|c| c.rank() == 0)
    }
}

impl std::fmt::Debug for Processes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.comm {
            None => write!(f, "Processes(one)"),
            Some(c) => write!(
                f,
                "Processes({} of {}, {:?})",
                c.rank(),
                c.size(),
                self.options
            ),
        }
    }
}

impl PartialEq for Processes {
    /// The same communicator (or none) and the same options.
    fn eq(&self, other: &Self) -> bool {
        let same = match (&self.comm, &other.comm) {
            (None, None) => true,
            (Some(a), Some(b)) => Arc::ptr_eq(a, b),
            _ => false,
        };
        same && self.options == other.options
    }
}
