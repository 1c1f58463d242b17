//! Neighbour search: candidates from a spatial index, the exact pair predicate applied here.
//!
//! A search structure ([`KdTreeSearch`], [`CellList`], or the O(N^2) [`BruteForce`] reference) only proposes
//! candidates within a radius; whether a pair interacts is decided by one predicate on the
//! minimum-image distance ([`interacts`]), so every search gives exactly the same lists.

mod blocks;
mod brute_force;
mod cell_list;
mod groups;
mod kdtree;
mod list;
mod order;

pub use blocks::spatial_blocks;
pub use brute_force::BruteForce;
pub use cell_list::CellList;
pub(crate) use cell_list::CellStorage;
pub(crate) use groups::Groups;
pub use kdtree::KdTreeSearch;
pub(crate) use list::ListBuffers;
pub use list::NeighbourList;
pub use order::{hilbert_keys, hilbert_order, morton_order};

/// A spatial index that proposes candidate neighbours.
pub trait NeighbourSearch<const D: usize>: Sync {
    /// Calls `f(j)` for every particle j whose minimum-image distance to `point` is at most
    /// `radius` (possibly for a few more: the caller filters).
    fn for_each_candidate(&self, point: &[f64; D], radius: f64, f: &mut dyn FnMut(u32));

    /// Appends the candidates of [`Self::for_each_candidate`], in the same order, to `out`
    /// (a search that holds them in runs, such as [`CellList`], copies whole runs).
    fn candidates_into(&self, point: &[f64; D], radius: f64, out: &mut Vec<u32>) {
        self.for_each_candidate(point, radius, &mut |j| out.push(j));
    }

    /// A key such that two points with the same `Some` key get the same candidates, in the
    /// same order, from queries at the same `radius` (a cell grid: the cell a point falls
    /// in). The list build then queries once for all rows sharing a key. `None` (the
    /// default): no such key, every row is queried alone.
    fn candidate_key(&self, point: &[f64; D], radius: f64) -> Option<u64> {
        let _ = (point, radius);
        None
    }
}

/// The pair predicate: particles at squared distance `r2` with smoothing lengths `hi`, `hj`
/// interact when r < kappa * max(hi, hj) (strict: W vanishes on the support boundary).
#[inline]
pub fn interacts(r2: f64, support_over_h: f64, hi: f64, hj: f64) -> bool {
    let r = support_over_h * hi.max(hj);
    r2 < r * r
}
