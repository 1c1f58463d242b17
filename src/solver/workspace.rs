//! Memory a solver needs, allocated once and reused across solves of the same shape.

use std::sync::Arc;

use super::blas::Reducer;
use super::reduction::Reduction;
use crate::par::Par;

/// Blocks and scratch for any method. A solve resizes it only when the shape (N, columns,
/// restart length) changes, so a time loop of same-shaped solves allocates nothing per
/// iteration.
#[derive(Clone, Debug)]
pub struct Workspace {
    pub(crate) n: usize,
    pub(crate) ncols: usize,
    pub(crate) blocks: Vec<Vec<f64>>,
    pub(crate) basis: Vec<Vec<f64>>,
    /// Two blocks of N x (ncols - 1) (empty for one column, and for methods that apply every
    /// column): the columns still iterating, packed, and the operator's or preconditioner's
    /// result on them (CG applies both to those columns only, once some are done).
    pub(crate) packed: [Vec<f64>; 2],
    pub(crate) reducer: Reducer,
    pub(crate) par: Par,
    /// Completes dot products over the rows of other processes (distributed solves).
    pub(crate) global: Option<Arc<dyn Reduction>>,
    /// b and x on the columns with b != 0, packed at a method's entry (`columns.rs`; kept
    /// across shapes: the solve on those columns sizes the blocks above to them).
    pub(crate) columns: [Vec<f64>; 2],
}

impl Workspace {
    /// An empty workspace; the first solve sizes it.
    pub fn new(par: Par) -> Self {
        Self::with_reduction(par, None)
    }

    /// A workspace for a solve whose rows are spread over processes: every dot product and
    /// norm is completed by `global` (see [`Reduction`]); `None` is [`Workspace::new`].
    pub fn with_reduction(par: Par, global: Option<Arc<dyn Reduction>>) -> Self {
        Workspace {
            n: 0,
            ncols: 0,
            blocks: Vec::new(),
            basis: Vec::new(),
            packed: [Vec::new(), Vec::new()],
            reducer: Reducer::with_global(0, 1, par, global.clone()),
            par,
            global,
            columns: [Vec::new(), Vec::new()],
        }
    }

    /// Makes room for `nblocks` blocks and `nbasis` basis blocks of N x ncols.
    pub(crate) fn ensure(&mut self, n: usize, ncols: usize, nblocks: usize, nbasis: usize) {
        let len = n * ncols;
        if self.n != n || self.ncols != ncols {
            self.blocks.clear();
            self.basis.clear();
            self.reducer = Reducer::with_global(n, ncols, self.par, self.global.clone());
            self.packed = [Vec::new(), Vec::new()];
            self.n = n;
            self.ncols = ncols;
        }
        while self.blocks.len() < nblocks {
            self.blocks.push(vec![0.0; len]);
        }
        while self.basis.len() < nbasis {
            self.basis.push(vec![0.0; len]);
        }
    }

    /// Makes room for the two packed blocks of N x (ncols - 1) of a method that applies the
    /// active columns only (after [`Workspace::ensure`]; none for one column).
    pub(crate) fn ensure_packed(&mut self) {
        let len = self.n * self.ncols.saturating_sub(1);
        for block in &mut self.packed {
            if block.len() != len {
                *block = vec![0.0; len];
            }
        }
    }

    /// Bytes held.
    pub fn memory_bytes(&self) -> usize {
        let packed = self
            .packed
            .iter()
            .chain(&self.columns)
            .map(Vec::len)
            .sum::<usize>();
        ((self.blocks.len() + self.basis.len()) * self.n * self.ncols + packed) * 8
    }
}
