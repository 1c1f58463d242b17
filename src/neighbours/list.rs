use rayon::prelude::*;

use super::{interacts, NeighbourSearch};
use crate::geometry::Domain;
use crate::kernel::Kernel;
use crate::par::{Par, ROW_CHUNK};
use crate::particles::Particles;

/// Neighbour lists in CSR form: the neighbours of particle i (itself included) are
/// `indices[offsets[i]..offsets[i + 1]]`, sorted ascending. Kept for the life of one
/// configuration; sorted rows make every sum over neighbours independent of the search used.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NeighbourList {
    offsets: Vec<usize>,
    indices: Vec<u32>,
}

impl NeighbourList {
    /// Builds the lists of every particle through `search`, keeping the pairs for which
    /// [`interacts`] holds under `kernel`'s support.
    pub fn build<const D: usize, S: NeighbourSearch<D> + ?Sized>(
        search: &S,
        particles: &Particles<D>,
        domain: &Domain<D>,
        kernel: &Kernel,
        par: Par,
    ) -> Self {
        let n = particles.len();
        let x = particles.positions();
        let h = particles.h();
        let kappa = kernel.support_over_h();
        let radius = kappa * particles.h_max();
        let rows = |lo: usize, hi: usize| {
            let mut counts = Vec::with_capacity(hi - lo);
            let mut idx = Vec::new();
            let mut row = Vec::new();
            for i in lo..hi {
                row.clear();
                search.for_each_candidate(&x[i], radius, &mut |j| {
                    let r2 = domain.distance_sq(&x[i], &x[j as usize]);
                    if interacts(r2, kappa, h[i], h[j as usize]) {
                        row.push(j);
                    }
                });
                row.sort_unstable();
                row.dedup();
                counts.push(row.len());
                idx.extend_from_slice(&row);
            }
            (counts, idx)
        };
        let chunks: Vec<(usize, usize)> = (0..n)
            .step_by(ROW_CHUNK)
            .map(|lo| (lo, (lo + ROW_CHUNK).min(n)))
            .collect();
        let parts: Vec<(Vec<usize>, Vec<u32>)> = match par {
            Par::Seq => chunks.iter().map(|&(lo, hi)| rows(lo, hi)).collect(),
            Par::Rayon => chunks.par_iter().map(|&(lo, hi)| rows(lo, hi)).collect(),
        };
        let total = parts.iter().map(|p| p.1.len()).sum();
        let mut offsets = Vec::with_capacity(n + 1);
        let mut indices = Vec::with_capacity(total);
        offsets.push(0);
        for (counts, idx) in parts {
            for c in counts {
                offsets.push(offsets.last().unwrap() + c);
            }
            indices.extend_from_slice(&idx);
        }
        NeighbourList { offsets, indices }
    }

    /// Number of particles (rows).
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total number of stored pairs (nonzeros of W), self pairs included.
    pub fn nnz(&self) -> usize {
        self.indices.len()
    }

    /// The neighbours of particle i, ascending.
    #[inline]
    pub fn row(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Row offsets (length N + 1).
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }

    /// Column indices, row after row.
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }

    /// (min, mean, max) neighbours per particle, self included.
    pub fn count_stats(&self) -> (usize, f64, usize) {
        let counts = self.offsets.windows(2).map(|w| w[1] - w[0]);
        let min = counts.clone().min().unwrap_or(0);
        let max = counts.max().unwrap_or(0);
        (min, self.nnz() as f64 / self.len().max(1) as f64, max)
    }
}
