//! The domain decomposition: the Hilbert curve over the box cut into one contiguous key range
//! per process, of equal particle count.
//!
//! A particle belongs to the process whose range holds the Hilbert key of its position
//! ([`hilbert_keys`]): a range of the curve is a compact piece of the box, so a process's
//! particles are near each other and its halo is a thin layer round them. The cuts are found
//! from a global histogram of the keys' top [`HISTOGRAM_BITS`] bits (summed over processes:
//! integer counts, exact in any order), so every process computes the same cuts without
//! gathering the keys themselves; they balance to within one histogram bin.

use super::comm::{sum_in_rank_order, Comm};
use crate::error::{Error, Result};
use crate::neighbours::hilbert_keys;

/// Bits of a key that the balancing histogram resolves (2^16 bins: a 256 × 256 grid in 2D).
pub const HISTOGRAM_BITS: u32 = 16;

/// The cuts of the Hilbert curve: process r owns the keys in `[cuts[r], cuts[r + 1])`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Decomposition {
    cuts: Vec<u64>,
}

impl Decomposition {
    /// Cuts that give every process the same number of the particles whose keys the
    /// processes hold together (`keys`: this process's), within one histogram bin of `dim`
    /// dimensions' keys. Collective.
    ///
    /// Errors (on every process alike): more processes than particles, or cuts that leave a
    /// process without particles (too many particles in one bin: fewer processes).
    pub fn balanced(comm: &dyn Comm, keys: &[u64], dim: usize) -> Result<Self> {
        let p = comm.size();
        let key_bits = dim as u32 * (63 / dim as u32);
        let shift = key_bits.saturating_sub(HISTOGRAM_BITS);
        let bins = 1usize << (key_bits - shift);
        let mut hist = vec![0.0f64; bins];
        for &k in keys {
            hist[(k >> shift) as usize] += 1.0;
        }
        sum_in_rank_order(comm, &mut hist);
        let n: f64 = hist.iter().sum();
        if (n as usize) < p {
            return Err(Error::invalid(
                "processes",
                format!("{p} processes for {n} particles: at most one process per particle"),
            ));
        }
        // Rank r starts at the first bin where the running count reaches r N / P.
        let mut cuts = vec![0u64; p + 1];
        cuts[p] = u64::MAX;
        let (mut at, mut r) = (0.0, 1);
        for (b, &c) in hist.iter().enumerate() {
            while r < p && at >= (r as f64 * n / p as f64).round() {
                cuts[r] = (b as u64) << shift;
                r += 1;
            }
            at += c;
        }
        while r < p {
            cuts[r] = u64::MAX;
            r += 1;
        }
        // Every range must hold a particle.
        let mut counts = vec![0.0; p];
        let (mut b, mut rank) = (0usize, 0usize);
        while b < bins {
            let start = (b as u64) << shift;
            while rank + 1 < p && start >= cuts[rank + 1] {
                rank += 1;
            }
            counts[rank] += hist[b];
            b += 1;
        }
        if let Some(empty) = counts.iter().position(|&c| c == 0.0) {
            return Err(Error::invalid(
                "processes",
                format!(
                    "process {empty} of {p} would own no particle ({n} particles crowd too few \
                     of the curve's 2^{HISTOGRAM_BITS} bins): use fewer processes"
                ),
            ));
        }
        Ok(Decomposition { cuts })
    }

    /// The process that owns `key`.
    pub fn owner(&self, key: u64) -> usize {
        // The last cut at or below the key.
        self.cuts[1..].partition_point(|&c| c <= key)
    }

    /// The number of processes.
    pub fn size(&self) -> usize {
        self.cuts.len() - 1
    }

    /// The cuts (size + 1 keys, the first 0, the last `u64::MAX`).
    pub fn cuts(&self) -> &[u64] {
        &self.cuts
    }
}

/// The keys of positions given flat (N × D) in the box `lengths`.
pub fn keys_of<const D: usize>(x: &[f64], lengths: &[f64; D]) -> Result<Vec<u64>> {
    let pos: Vec<[f64; D]> = x
        .chunks_exact(D)
        .map(|c| std::array::from_fn(|k| c[k]))
        .collect();
    hilbert_keys(&pos, lengths)
}

/// max / mean − 1 of the counts (0 for a perfect balance).
pub fn imbalance(counts: &[usize]) -> f64 {
    let total: usize = counts.iter().sum();
    if total == 0 {
        return 0.0;
    }
    let mean = total as f64 / counts.len() as f64;
    *counts.iter().max().expect("at least one process") as f64 / mean - 1.0
}
