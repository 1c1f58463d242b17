use rayon::prelude::*;

use super::NeighbourSearch;
use crate::error::{Error, Result};
use crate::geometry::Domain;
use crate::par::Par;

/// Relative slack on the query radius (see the kd-tree's).
const RADIUS_SLACK: f64 = 1e-9;

/// Candidate search through a uniform grid of cells at least one search radius wide (a
/// cell-linked list): a query visits the 3^D cells around the point (more for a radius
/// beyond the one the grid was built for), wrapping on periodic axes.
///
/// Particles are stored by cell and, within a cell, by index, and cells are visited in a
/// fixed order, so the candidates come out in the same order on every run. Cheaper than a
/// tree query when the radius is the support (a handful of particles per cell); the
/// configuration builds its neighbour lists with it.
///
/// ```
/// use lmc_sph::geometry::Domain;
/// use lmc_sph::neighbours::{CellList, NeighbourSearch};
/// let pts = [[0.05, 0.5], [0.95, 0.5], [0.5, 0.5]];
/// let cells = CellList::new(&pts, &Domain::<2>::periodic_unit(), 0.2).unwrap();
/// let mut near = Vec::new();
/// cells.for_each_candidate(&[0.0, 0.5], 0.2, &mut |j| near.push(j));
/// near.sort();
/// assert_eq!(near, vec![0, 1]); // 0.95 is 0.05 away through the periodic face
/// ```
#[derive(Debug, Clone)]
pub struct CellList<const D: usize> {
    periodic: [bool; D],
    /// Lower corner of the grid: 0 on periodic axes, the smallest coordinate on open ones.
    origin: [f64; D],
    /// Cell edge per axis (at least the build radius).
    edge: [f64; D],
    inv_edge: [f64; D],
    /// Cells per axis.
    dims: [usize; D],
    /// `items[starts[c]..starts[c + 1]]`: the particles of cell c (row-major cell index).
    starts: Vec<u32>,
    items: Vec<u32>,
    /// Scratch of the build: per part of the particles, its count, then its cursor, in each
    /// cell (kept for the next build).
    part_counts: Vec<u32>,
}

/// The arrays of a [`CellList`], kept from one build for the next.
#[derive(Debug, Default)]
pub(crate) struct CellStorage {
    starts: Vec<u32>,
    items: Vec<u32>,
    part_counts: Vec<u32>,
}

/// Particles per part of a parallel build at least (fewer: one part).
const MIN_PART: usize = 1 << 16;

/// A pointer that rayon's tasks may share: each writes entries no other writes.
#[derive(Clone, Copy)]
struct SharedMut(*mut u32);
// SAFETY: used only to write disjoint entries of one slice from several threads, while the
// slice is borrowed mutably by the caller.
unsafe impl Send for SharedMut {}
unsafe impl Sync for SharedMut {}

impl SharedMut {
    /// The pointer (a method, so that a closure captures the whole wrapper, not the field).
    fn get(self) -> *mut u32 {
        self.0
    }
}

impl<const D: usize> CellList<D> {
    /// Bins `positions` (inside `[0, L)` on periodic axes, finite elsewhere) into cells at
    /// least `radius` wide.
    pub fn new(positions: &[[f64; D]], domain: &Domain<D>, radius: f64) -> Result<Self> {
        Self::new_reusing(positions, domain, radius, Par::Seq, Default::default())
    }

    /// [`CellList::new`] into the arrays of an earlier grid ([`CellList::into_storage`]),
    /// binned in parallel for [`Par::Rayon`] (the same grid: the binning is a stable sort).
    pub(crate) fn new_reusing(
        positions: &[[f64; D]],
        domain: &Domain<D>,
        radius: f64,
        par: Par,
        storage: CellStorage,
    ) -> Result<Self> {
        let CellStorage {
            mut starts,
            mut items,
            mut part_counts,
        } = storage;
        if !(radius > 0.0 && radius.is_finite()) {
            return Err(Error::invalid(
                "radius",
                format!("must be positive and finite, got {radius}"),
            ));
        }
        if positions.len() >= u32::MAX as usize {
            return Err(Error::NeighbourSearch(
                "too many particles for u32 indices".into(),
            ));
        }
        let periodic = *domain.periodic();
        let lengths = *domain.lengths();
        let mut lo = [f64::INFINITY; D];
        let mut hi = [f64::NEG_INFINITY; D];
        for (i, p) in positions.iter().enumerate() {
            for k in 0..D {
                let ok = p[k].is_finite() && (!periodic[k] || (0.0..lengths[k]).contains(&p[k]));
                if !ok {
                    return Err(Error::NeighbourSearch(format!(
                        "particle {i} lies outside the box on axis {k} ({})",
                        p[k]
                    )));
                }
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let mut origin = [0.0; D];
        let mut extent = [0.0; D];
        for k in 0..D {
            if periodic[k] {
                extent[k] = lengths[k];
            } else if !positions.is_empty() {
                origin[k] = lo[k];
                extent[k] = hi[k] - lo[k];
            }
        }
        // Cells per axis: as many as fit at one radius each, but no more cells in all than a
        // few per particle (sparse open boxes would otherwise get mostly empty cells).
        let cap = 4 * positions.len() + 64;
        // A little wider than the radius, so that a query at that radius (with its rounding
        // slack) reaches one cell each way, not two.
        let mut width = radius * (1.0 + 1e-6);
        let dims = loop {
            let dims: [usize; D] = std::array::from_fn(|k| {
                let n = (extent[k] / width).floor();
                if n >= 1.0 {
                    n.min(1e9) as usize
                } else {
                    1
                }
            });
            let total = dims.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
            match total {
                Some(t) if t <= cap => break dims,
                _ => width *= 2.0,
            }
        };
        let edge: [f64; D] = std::array::from_fn(|k| {
            if periodic[k] {
                extent[k] / dims[k] as f64
            } else {
                // Open axes: the grid covers the points; beyond it, cells are clamped.
                (extent[k] / dims[k] as f64).max(width)
            }
        });
        let inv_edge = std::array::from_fn(|k| 1.0 / edge[k]);
        let mut grid = CellList {
            periodic,
            origin,
            edge,
            inv_edge,
            dims,
            starts: Vec::new(),
            items: Vec::new(),
            part_counts: Vec::new(),
        };
        // Counting sort by cell: stable, so each cell lists its particles in index order,
        // and the result is the same however the particles are split into parts. Each part
        // counts its particles per cell, the counts become each part's cursor in each cell
        // (cell by cell, part by part: the stable order), and the parts place their
        // particles at their cursors.
        let ncells: usize = dims.iter().product();
        let n = positions.len();
        let parts = match par {
            Par::Seq => 1,
            Par::Rayon => rayon::current_num_threads().min(n / MIN_PART).max(1),
        };
        let len = n.div_ceil(parts).max(1);
        part_counts.clear();
        part_counts.resize(parts * ncells, 0);
        let g = &grid;
        let count = |(pos, counts): (&[[f64; D]], &mut [u32])| {
            for p in pos {
                counts[g.cell_of(p)] += 1;
            }
        };
        match par {
            Par::Seq => positions
                .chunks(len)
                .zip(part_counts.chunks_mut(ncells))
                .for_each(count),
            Par::Rayon => positions
                .par_chunks(len)
                .zip(part_counts.par_chunks_mut(ncells))
                .for_each(count),
        }
        starts.clear();
        starts.resize(ncells + 1, 0);
        let mut at = 0u32;
        for c in 0..ncells {
            starts[c] = at;
            for q in 0..parts {
                let k = q * ncells + c;
                let count = part_counts[k];
                part_counts[k] = at;
                at += count;
            }
        }
        starts[ncells] = at;
        items.clear();
        items.resize(n, 0);
        let out = SharedMut(items.as_mut_ptr());
        let place = |(q, (pos, cursor)): (usize, (&[[f64; D]], &mut [u32]))| {
            for (k, p) in pos.iter().enumerate() {
                let c = g.cell_of(p);
                // SAFETY: the cursors of all parts and cells cover 0..n once each (a
                // prefix sum of the counts), so every entry is written by one part only,
                // and `items` (length n) outlives the loop.
                unsafe { *out.get().add(cursor[c] as usize) = (q * len + k) as u32 };
                cursor[c] += 1;
            }
        };
        match par {
            Par::Seq => positions
                .chunks(len)
                .zip(part_counts.chunks_mut(ncells))
                .enumerate()
                .for_each(place),
            Par::Rayon => positions
                .par_chunks(len)
                .zip(part_counts.par_chunks_mut(ncells))
                .enumerate()
                .for_each(place),
        }
        grid.starts = starts;
        grid.items = items;
        grid.part_counts = part_counts;
        Ok(grid)
    }

    /// The grid's arrays, for [`CellList::new_reusing`].
    pub(crate) fn into_storage(self) -> CellStorage {
        CellStorage {
            starts: self.starts,
            items: self.items,
            part_counts: self.part_counts,
        }
    }

    /// The cell coordinate of `x` on axis `k`, not wrapped or clamped.
    fn coord(&self, x: f64, k: usize) -> isize {
        ((x - self.origin[k]) * self.inv_edge[k]).floor() as isize
    }

    /// The row-major index of the cell holding a stored particle (clamped to the grid, which
    /// only moves rounding cases at the upper faces into the last cell).
    fn cell_of(&self, p: &[f64; D]) -> usize {
        let mut c = 0;
        for k in 0..D {
            let ck = self.coord(p[k], k).clamp(0, self.dims[k] as isize - 1) as usize;
            c = c * self.dims[k] + ck;
        }
        c
    }

    /// Number of cells.
    pub fn num_cells(&self) -> usize {
        self.starts.len() - 1
    }

    /// The cell edges per axis.
    pub fn edges(&self) -> [f64; D] {
        self.edge
    }
}

impl<const D: usize> NeighbourSearch<D> for CellList<D> {
    fn for_each_candidate(&self, point: &[f64; D], radius: f64, f: &mut dyn FnMut(u32)) {
        self.for_each_run(point, radius, |run| run.iter().for_each(|&j| f(j)));
    }

    fn candidates_into(&self, point: &[f64; D], radius: f64, out: &mut Vec<u32>) {
        self.for_each_run(point, radius, |run| out.extend_from_slice(run));
    }

    /// The cell coordinates of `point` as `CellList::for_each_run` computes them (not
    /// wrapped or clamped: they alone, with the radius, decide the cells visited), in mixed
    /// radix with one cell of margin on each side; `None` beyond the margin.
    fn candidate_key(&self, point: &[f64; D], _radius: f64) -> Option<u64> {
        let mut key = 0u64;
        for k in 0..D {
            let c = self.coord(point[k], k);
            let n = self.dims[k] as isize;
            if !(-1..=n).contains(&c) {
                return None;
            }
            key = key
                .checked_mul(self.dims[k] as u64 + 2)?
                .checked_add((c + 1) as u64)?;
        }
        Some(key)
    }
}

impl<const D: usize> CellList<D> {
    /// Calls `f` with the particles of every cell a query at `point` and `radius` visits.
    fn for_each_run(&self, point: &[f64; D], radius: f64, mut f: impl FnMut(&[u32])) {
        // Per axis: the first cell and how many to visit (wrapping on periodic axes).
        let mut first = [0isize; D];
        let mut count = [0usize; D];
        for k in 0..D {
            // Rounding slack as in the kd-tree: never lose a pair at the radius.
            let reach = (radius * (1.0 + RADIUS_SLACK) * self.inv_edge[k])
                .ceil()
                .max(1.0);
            let reach = if reach < 1e9 {
                reach as isize
            } else {
                1_000_000_000
            };
            let c = self.coord(point[k], k);
            let n = self.dims[k] as isize;
            if self.periodic[k] {
                if 2 * reach + 1 >= n {
                    (first[k], count[k]) = (0, n as usize);
                } else {
                    (first[k], count[k]) = (c - reach, (2 * reach + 1) as usize);
                }
            } else {
                let lo = c.saturating_sub(reach).max(0);
                let hi = c.saturating_add(reach).min(n - 1);
                if lo > hi {
                    return;
                }
                (first[k], count[k]) = (lo, (hi - lo + 1) as usize);
            }
        }
        let total: usize = count.iter().product();
        for combo in 0..total {
            let mut rest = combo;
            let mut cell = 0usize;
            for k in 0..D {
                let off = rest % count[k];
                rest /= count[k];
                let n = self.dims[k] as isize;
                let ck = (first[k] + off as isize).rem_euclid(n) as usize;
                cell = cell * self.dims[k] + ck;
            }
            let (a, b) = (self.starts[cell] as usize, self.starts[cell + 1] as usize);
            f(&self.items[a..b]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problems::{arrange, Arrangement};

    /// The parallel binning gives the sequential grid exactly (cells in the same stable
    /// order) for 1 to 4 parts, in a periodic and an open box, and with reused arrays.
    #[test]
    fn parallel_binning_equals_sequential() {
        let pos = arrange::<2>(Arrangement::Random, 300_000, 9).unwrap();
        for periodic in [[true, true], [false, true]] {
            let domain = Domain::new([1.0, 1.0], periodic).unwrap();
            let seq = CellList::new(&pos, &domain, 0.004).unwrap();
            let mut storage = CellStorage::default();
            for threads in 1..=4 {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let par = pool
                    .install(|| CellList::new_reusing(&pos, &domain, 0.004, Par::Rayon, storage))
                    .unwrap();
                assert_eq!(par.starts, seq.starts, "{threads} threads");
                assert_eq!(par.items, seq.items, "{threads} threads");
                assert_eq!(par.dims, seq.dims);
                storage = par.into_storage();
            }
        }
    }
}
