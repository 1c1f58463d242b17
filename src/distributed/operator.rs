//! Eq. (1) over the rows of one process: the halo's values exchanged, then any operator of
//! the local configuration applied, and the own rows kept.

use std::sync::Mutex;

use super::comm::Comm;
use super::local::LocalSystem;
use crate::operator::LinearOperator;

/// A [`LinearOperator`] on the own rows of a [`LocalSystem`]: `y_own = (Op x)_own`, where
/// `x` is spread over the processes (each holds its own rows). Every application exchanges
/// the halo's entries of `x` with the neighbouring processes (collective over them), then
/// applies `op` (any strategy built on the local configuration: cached weights, cached
/// neighbours, on the fly, assembled) to own and halo rows and keeps the own ones.
pub struct DistributedOperator<'a, const D: usize> {
    local: &'a LocalSystem<D>,
    op: &'a dyn LinearOperator,
    comm: &'a dyn Comm,
    scratch: Mutex<Scratch>,
}

#[derive(Default)]
struct Scratch {
    x: Vec<f64>,
    y: Vec<f64>,
    recv: Vec<f64>,
    send: Vec<f64>,
}

impl<'a, const D: usize> DistributedOperator<'a, D> {
    /// The operator `op` of `local.config`, on the own rows.
    pub fn new(local: &'a LocalSystem<D>, op: &'a dyn LinearOperator, comm: &'a dyn Comm) -> Self {
        assert_eq!(
            op.nrows(),
            local.config.len(),
            "an operator of the local configuration"
        );
        DistributedOperator {
            local,
            op,
            comm,
            scratch: Mutex::new(Scratch::default()),
        }
    }
}

impl<const D: usize> LinearOperator for DistributedOperator<'_, D> {
    fn nrows(&self) -> usize {
        self.local.own_len()
    }

    fn apply(&self, x: &[f64], y: &mut [f64], ncols: usize) {
        crate::operator::check_shapes(self.nrows(), x, y, ncols);
        let mut guard = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
        let s = &mut *guard;
        self.local
            .fill_local(self.comm, x, ncols, &mut s.x, &mut s.recv, &mut s.send);
        s.y.resize(s.x.len(), 0.0);
        self.op.apply(&s.x, &mut s.y, ncols);
        self.local.own_rows(&s.y, ncols, y);
    }
}
