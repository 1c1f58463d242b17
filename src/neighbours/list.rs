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

/// The memory of a [`NeighbourList`] and of its build, kept between two builds.
#[derive(Debug, Default)]
pub(crate) struct ListBuffers {
    /// The chunks of one wave.
    chunks: Vec<ChunkBuffers>,
    offsets: Vec<usize>,
    indices: Vec<u32>,
}

/// One chunk of rows: its rows' indices, and the scratch of its build.
#[derive(Debug, Default)]
struct ChunkBuffers {
    /// The rows, in the order they were built: row order, or by candidate key.
    idx: Vec<u32>,
    /// Each row's (start, length) in `idx`, in row order.
    spans: Vec<(usize, usize)>,
    /// Whether `idx` holds the rows in row order.
    in_order: bool,
    cand: Vec<u32>,
    d2: Vec<f64>,
    /// The rows by candidate key: key * ROW_CHUNK + row within the chunk, sorted.
    keys: Vec<u64>,
}

/// Rows sharing a candidate key are built from one query, sorted once, when at least this
/// many share it; fewer are queried and sorted row by row (a shared list is about three
/// times a row's length, so sorting it pays only over several rows).
const SHARED_MIN: usize = 3;

/// Chunks of [`ROW_CHUNK`] rows built in parallel before their rows are appended to the
/// lists: enough to keep the threads of a machine busy, few enough that their buffers stay a
/// small fraction of the lists (32,768 rows; 14 MB in 3D with the Gaussian at h = spacing).
const WAVE_CHUNKS: usize = 64;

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
        Self::build_reusing(
            search,
            particles,
            domain,
            kernel,
            par,
            &mut ListBuffers::default(),
        )
    }

    /// [`NeighbourList::build`] into the memory of `bufs` (left there by
    /// [`NeighbourList::into_buffers`]): a time loop that hands its lists back asks the
    /// allocator for nothing once the buffers are large enough. The same lists, whatever
    /// the buffers held.
    pub(crate) fn build_reusing<const D: usize>(
        search: &dyn NeighbourSearch<D>,
        particles: &Particles<D>,
        domain: &Domain<D>,
        kernel: &Kernel,
        par: Par,
        bufs: &mut ListBuffers,
    ) -> Self {
        let n = particles.len();
        let kappa = kernel.support_over_h();
        let radius = kappa * particles.h_max();
        let wide = crate::simd::wide();
        // Fixed chunks of rows (the same for any thread count), built in waves of
        // `WAVE_CHUNKS` in parallel, each wave's rows then appended in row order: the build
        // holds one wave's rows beside the lists, not a second copy of them.
        let chunks = n.div_ceil(ROW_CHUNK);
        let wave = chunks.clamp(1, WAVE_CHUNKS);
        bufs.chunks.resize_with(wave, ChunkBuffers::default);
        let mut offsets = std::mem::take(&mut bufs.offsets);
        offsets.clear();
        offsets.reserve(n + 1);
        offsets.push(0);
        let mut indices = std::mem::take(&mut bufs.indices);
        indices.clear();
        for first in (0..chunks).step_by(wave) {
            let here = wave.min(chunks - first);
            let rows = |(k, buf): (usize, &mut ChunkBuffers)| {
                let c = first + k;
                let (lo, hi) = (c * ROW_CHUNK, ((c + 1) * ROW_CHUNK).min(n));
                build_rows::<D>(wide, search, particles, domain, kappa, radius, lo, hi, buf)
            };
            let parts = &mut bufs.chunks[..here];
            match par {
                Par::Seq => parts.iter_mut().enumerate().for_each(rows),
                Par::Rayon => parts.par_iter_mut().enumerate().for_each(rows),
            }
            let parts = &bufs.chunks[..here];
            if first == 0 {
                // Room for the rows of every wave, estimated from the first (exact when it
                // is the only one; a later wave that needs more grows the array).
                let built: usize = parts.iter().map(|p| p.idx.len()).sum();
                let rows_built = (here * ROW_CHUNK).min(n);
                indices.reserve((built as u128 * n as u128 / rows_built as u128) as usize);
            }
            for p in parts {
                let mut last = *offsets.last().unwrap_or(&0);
                for &(start, len) in &p.spans {
                    last += len;
                    offsets.push(last);
                    if !p.in_order {
                        indices.extend_from_slice(&p.idx[start..start + len]);
                    }
                }
                if p.in_order {
                    indices.extend_from_slice(&p.idx);
                }
            }
        }
        NeighbourList {
            offsets: Arc::new(offsets),
            indices: Arc::new(indices),
        }
    }

    /// Hands the lists' arrays to `bufs` for a later [`NeighbourList::build_reusing`]; an
    /// array still shared (with cached weights built on these lists) is left alone.
    pub(crate) fn into_buffers(self, bufs: &mut ListBuffers) {
        if let Ok(v) = Arc::try_unwrap(self.offsets) {
            bufs.offsets = v;
        }
        if let Ok(v) = Arc::try_unwrap(self.indices) {
            bufs.indices = v;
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
    ///
    /// Candidates of each row from `search`, kept by [`interacts`], sorted. Where the search
    /// has candidate keys ([`NeighbourSearch::candidate_key`]: a cell grid's cells) and most rows
    /// of the chunk share theirs with others, the rows are grouped by key, and a group's
    /// candidates are queried, sorted and freed of repeats once; each row then keeps its own in
    /// that order, already sorted. Either way a row holds exactly the candidates that pass the
    /// predicate, ascending, once each.
    fn build_rows / build_rows_wide = build_body<; const D: usize>(
        search: &dyn NeighbourSearch<D>,
        particles: &Particles<D>,
        domain: &Domain<D>,
        kappa: f64,
        radius: f64,
        lo: usize,
        hi: usize,
        buf: &mut ChunkBuffers,
    ) {
        let x = particles.positions();
        let ChunkBuffers {
            idx,
            spans,
            in_order,
            cand,
            d2,
            keys,
        } = buf;
        idx.clear();
        spans.clear();
        keys.clear();
        let chunk = ROW_CHUNK as u64;
        // Consecutive rows with one key: many in a spatial order, next to none in a random one.
        let mut repeats = 0;
        let keyed = (lo..hi).all(|i| {
            match search
                .candidate_key(&x[i], radius)
                .and_then(|k| k.checked_mul(chunk))
            {
                Some(k) => {
                    repeats += keys.last().is_some_and(|&l| l / chunk == k / chunk) as usize;
                    keys.push(k + (i - lo) as u64);
                    true
                }
                None => false,
            }
        });
        // Grouping pays where most rows share their key with others (particles in a spatial
        // order); in a random order the rows are built alone, in row order.
        let shared = keyed && 4 * repeats >= keys.len() && {
            keys.sort_unstable();
            let rows: usize = key_groups(keys, chunk)
                .map(|g| g.len())
                .filter(|&len| len >= SHARED_MIN)
                .sum();
            2 * rows >= keys.len()
        };
        *in_order = !shared;
        if !shared {
            for i in lo..hi {
                let start = idx.len();
                alone::<WIDE, D>(search, particles, domain, kappa, radius, i, cand, d2, idx);
                spans.push((start, idx.len() - start));
            }
            return;
        }
        spans.resize(hi - lo, (0, 0));
        for group in key_groups(keys, chunk) {
            let first = (keys[group.start] % chunk) as usize;
            let shared_list = group.len() >= SHARED_MIN;
            let members = keys[group].iter().map(|&k| (k % chunk) as usize);
            if !shared_list {
                for r in members {
                    let start = idx.len();
                    alone::<WIDE, D>(
                        search,
                        particles,
                        domain,
                        kappa,
                        radius,
                        lo + r,
                        cand,
                        d2,
                        idx,
                    );
                    spans[r] = (start, idx.len() - start);
                }
            } else {
                cand.clear();
                search.candidates_into(&x[lo + first], radius, cand);
                cand.sort_unstable();
                let len = dedup_sorted(cand);
                cand.truncate(len);
                for r in members {
                    let start = idx.len();
                    keep_pairs::<WIDE, D>(particles, domain, kappa, lo + r, cand, d2, idx);
                    spans[r] = (start, idx.len() - start);
                }
            }
        }
    }
}

/// The runs of equal key in sorted `keys` (each entry key * `chunk` + row), as index ranges.
fn key_groups(keys: &[u64], chunk: u64) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
    let mut g = 0;
    std::iter::from_fn(move || {
        let key = keys.get(g)? / chunk;
        let start = g;
        g += keys[g..].partition_point(|&k| k / chunk == key);
        Some(start..g)
    })
}

/// Appends row i to `out` from its own query: its candidates kept, then sorted (no closure:
/// a closure would not inherit the caller's target features, and its intrinsics would not
/// inline).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn alone<const WIDE: bool, const D: usize>(
    search: &dyn NeighbourSearch<D>,
    particles: &Particles<D>,
    domain: &Domain<D>,
    kappa: f64,
    radius: f64,
    i: usize,
    cand: &mut Vec<u32>,
    d2: &mut Vec<f64>,
    out: &mut Vec<u32>,
) {
    cand.clear();
    search.candidates_into(&particles.positions()[i], radius, cand);
    let start = out.len();
    keep_pairs::<WIDE, D>(particles, domain, kappa, i, cand, d2, out);
    let row = &mut out[start..];
    row.sort_unstable();
    let len = start + dedup_sorted(row);
    out.truncate(len);
}

/// Appends to `out` the candidates j of row i that pass [`interacts`], in their order. With
/// one h the squared distances are computed in one vectorised pass and compared with the one
/// support radius (the same comparison `interacts` makes).
#[inline(always)]
fn keep_pairs<const WIDE: bool, const D: usize>(
    particles: &Particles<D>,
    domain: &Domain<D>,
    kappa: f64,
    i: usize,
    cand: &[u32],
    d2: &mut Vec<f64>,
    out: &mut Vec<u32>,
) {
    let x = particles.positions();
    let h = particles.h();
    let start = out.len();
    if particles.has_uniform_h() {
        let r = kappa * h[i];
        let r2max = r * r;
        d2.resize(cand.len(), 0.0);
        crate::kernel::row_distance_sq::<WIDE, D>(domain, &x[i], x, cand, d2);
        // Branch-free compaction: about a third of the candidates pass, unpredictably.
        out.resize(start + cand.len(), 0);
        let dst = &mut out[start..];
        let mut kept = 0;
        for (&j, &d) in cand.iter().zip(d2.iter()) {
            dst[kept] = j;
            kept += (d < r2max) as usize;
        }
        out.truncate(start + kept);
    } else {
        out.extend(cand.iter().copied().filter(|&j| {
            let r2 = domain.distance_sq(&x[i], &x[j as usize]);
            interacts(r2, kappa, h[i], h[j as usize])
        }));
    }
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
