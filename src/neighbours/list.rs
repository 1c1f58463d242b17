use std::sync::Arc;

use rayon::prelude::*;

use super::{interacts, NeighbourSearch};
use crate::geometry::Domain;
use crate::kernel::Kernel;
use crate::par::{Par, ROW_CHUNK};
use crate::particles::Particles;

/// Neighbour lists in CSR form: the neighbours of particle i (itself included) are
/// `indices[offsets[i]..offsets[i + 1]]`, sorted ascending. Kept for the life of one
/// configuration; sorted rows make every sum over neighbours independent of the search used.
/// The arrays are shared, not copied, with the cached weights built on them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NeighbourList {
    offsets: Arc<Vec<usize>>,
    indices: Arc<Vec<u32>>,
}

impl NeighbourList {
    /// Builds the lists of every particle through `search`, keeping the pairs for which
    /// [`interacts`] holds under `kernel`'s support.
    pub fn build<const D: usize>(
        search: &dyn NeighbourSearch<D>,
        particles: &Particles<D>,
        domain: &Domain<D>,
        kernel: &Kernel,
        par: Par,
    ) -> Self {
        let n = particles.len();
        let kappa = kernel.support_over_h();
        let radius = kappa * particles.h_max();
        let wide = crate::simd::wide();
        let rows = |lo: usize, hi: usize| {
            build_rows::<D>(wide, search, particles, domain, kappa, radius, lo, hi)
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
        offsets.push(0);
        for (counts, _) in &parts {
            for c in counts {
                offsets.push(offsets.last().unwrap() + c);
            }
        }
        // Joined in parallel: the page faults of the fresh array are shared by the threads.
        let indices = crate::par::concat(par, parts.iter().map(|p| &p.1[..]), total);
        NeighbourList {
            offsets: Arc::new(offsets),
            indices: Arc::new(indices),
        }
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

    /// The offsets and indices themselves, shared (for [`crate::operator::CachedWeights`]).
    pub(crate) fn shared(&self) -> (Arc<Vec<usize>>, Arc<Vec<u32>>) {
        (Arc::clone(&self.offsets), Arc::clone(&self.indices))
    }

    /// (min, mean, max) neighbours per particle, self included.
    pub fn count_stats(&self) -> (usize, f64, usize) {
        let counts = self.offsets.windows(2).map(|w| w[1] - w[0]);
        let min = counts.clone().min().unwrap_or(0);
        let max = counts.max().unwrap_or(0);
        (min, self.nnz() as f64 / self.len().max(1) as f64, max)
    }
}

crate::simd::multiversion! {
    /// The rows `lo..hi`, on the widest instruction set the CPU has.
    fn build_rows / build_rows_wide = build_body<; const D: usize>(
        search: &dyn NeighbourSearch<D>,
        particles: &Particles<D>,
        domain: &Domain<D>,
        kappa: f64,
        radius: f64,
        lo: usize,
        hi: usize,
    ) -> (Vec<usize>, Vec<u32>)
}

/// Candidates of each row from `search`, kept by [`interacts`], sorted. With one h the
/// squared distances of a row's candidates are computed in one vectorised pass and compared
/// with the one support radius (the same comparison `interacts` makes).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn build_body<const WIDE: bool, const D: usize>(
    search: &dyn NeighbourSearch<D>,
    particles: &Particles<D>,
    domain: &Domain<D>,
    kappa: f64,
    radius: f64,
    lo: usize,
    hi: usize,
) -> (Vec<usize>, Vec<u32>) {
    let x = particles.positions();
    let h = particles.h();
    let uniform = particles.has_uniform_h() && !h.is_empty();
    let mut counts = Vec::with_capacity(hi - lo);
    let mut idx = Vec::new();
    let mut cand = Vec::new();
    let mut d2 = Vec::new();
    for i in lo..hi {
        cand.clear();
        search.candidates_into(&x[i], radius, &mut cand);
        let start = idx.len();
        if uniform {
            let r = kappa * h[i];
            let r2max = r * r;
            d2.resize(cand.len(), 0.0);
            crate::simd::row_distance_sq::<WIDE, D>(domain, &x[i], x, &cand, &mut d2);
            // Branch-free compaction: about a third of the candidates pass, unpredictably.
            idx.resize(start + cand.len(), 0);
            let out = &mut idx[start..];
            let mut kept = 0;
            for (&j, &d) in cand.iter().zip(&d2) {
                out[kept] = j;
                kept += (d < r2max) as usize;
            }
            idx.truncate(start + kept);
        } else {
            idx.extend(cand.iter().copied().filter(|&j| {
                let r2 = domain.distance_sq(&x[i], &x[j as usize]);
                interacts(r2, kappa, h[i], h[j as usize])
            }));
        }
        let row = &mut idx[start..];
        row.sort_unstable();
        let len = start + dedup_sorted(row);
        idx.truncate(len);
        counts.push(len - start);
    }
    (counts, idx)
}

/// Removes repeats from a sorted slice in place; returns the length kept.
fn dedup_sorted(row: &mut [u32]) -> usize {
    let mut kept = 0;
    for k in 0..row.len() {
        if k == 0 || row[k] != row[kept - 1] {
            row[kept] = row[k];
            kept += 1;
        }
    }
    kept
}
