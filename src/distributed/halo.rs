//! The halo: the particles of other processes within the kernel's reach of this process's
//! own, and the exchange of values at them.
//!
//! Over the box lies a grid of cells at least `reach` wide. Every process publishes the cells
//! its particles occupy (one all-gather); each sends to every other process the particles in
//! cells next to (or in) one that process occupies, with their ids, positions, masses and
//! smoothing lengths (one personalised exchange, once per configuration). The halo is a
//! superset of the neighbours the other processes' rows need: a particle within reach of
//! another lies in its cell or an adjacent one (periodic axes wrap). Afterwards each operator application exchanges only values, with
//! non-blocking messages between the processes that share a boundary.

use super::comm::Comm;
use super::owned::OwnedParticles;
use crate::error::{Error, Result};
use crate::geometry::Domain;

/// Entries of one halo particle in the position message: id, x, m, h.
const fn record_len(d: usize) -> usize {
    d + 3
}

/// The halo of one process: the particles it receives and the lists of what it sends.
#[derive(Clone, Debug, Default)]
pub struct Halo<const D: usize> {
    /// Ids of the halo particles, in receive order (by sending rank, then the sender's order).
    pub ids: Vec<u64>,
    /// Their positions.
    pub positions: Vec<[f64; D]>,
    /// Their masses.
    pub masses: Vec<f64>,
    /// Their smoothing lengths.
    pub h: Vec<f64>,
    /// For each process sent to: its rank and the own particles (indices) it gets.
    sends: Vec<(usize, Vec<u32>)>,
    /// For each process received from: its rank and how many particles.
    recvs: Vec<(usize, usize)>,
}

/// A grid over the box of cells at least `reach` wide on every axis (wrapping on periodic
/// axes, edge cells taking what lies beyond on the others).
struct CellGrid<const D: usize> {
    cells: [u64; D],
    width: [f64; D],
    periodic: [bool; D],
}

impl<const D: usize> CellGrid<D> {
    fn new(domain: &Domain<D>, reach: f64) -> Self {
        let l = domain.lengths();
        let cells: [u64; D] =
            std::array::from_fn(|k| ((l[k] / reach).floor() as u64).clamp(1, 1 << 20));
        CellGrid {
            cells,
            width: std::array::from_fn(|k| l[k] / cells[k] as f64),
            periodic: *domain.periodic(),
        }
    }

    fn coords(&self, cell: u64) -> [u64; D] {
        let mut rest = cell;
        std::array::from_fn(|k| {
            let c = rest % self.cells[k];
            rest /= self.cells[k];
            c
        })
    }

    fn index(&self, q: &[u64; D]) -> u64 {
        (0..D).rev().fold(0, |acc, k| acc * self.cells[k] + q[k])
    }

    /// The cell of a position (wrapped on periodic axes, clamped on the others).
    fn cell(&self, x: &[f64]) -> u64 {
        let q: [u64; D] = std::array::from_fn(|k| {
            let c = (x[k] / self.width[k]).floor() as i64;
            let n = self.cells[k] as i64;
            if self.periodic[k] {
                c.rem_euclid(n) as u64
            } else {
                c.clamp(0, n - 1) as u64
            }
        });
        self.index(&q)
    }

    /// Calls `f` for the cell and each adjacent one (3^D, fewer at the edges of a
    /// non-periodic axis; repeats where a periodic axis has fewer than 3 cells).
    fn for_each_adjacent(&self, cell: u64, mut f: impl FnMut(u64)) {
        let q = self.coords(cell);
        for m in 0..3usize.pow(D as u32) {
            let mut r = [0u64; D];
            let mut m = m;
            let mut inside = true;
            for k in 0..D {
                let step = (m % 3) as i64 - 1;
                m /= 3;
                let n = self.cells[k] as i64;
                let c = q[k] as i64 + step;
                r[k] = if self.periodic[k] {
                    c.rem_euclid(n) as u64
                } else if (0..n).contains(&c) {
                    c as u64
                } else {
                    inside = false;
                    0
                };
            }
            if inside {
                f(self.index(&r));
            }
        }
    }
}

impl<const D: usize> Halo<D> {
    /// The halo of `own` for interactions up to `reach` (the kernel's support at the largest
    /// h). Collective. Errors: an empty `own` (the decomposition never gives one).
    pub fn build(
        comm: &dyn Comm,
        own: &OwnedParticles<D>,
        domain: &Domain<D>,
        reach: f64,
    ) -> Result<Self> {
        let (p, me) = (comm.size(), comm.rank());
        if own.is_empty() {
            return Err(Error::Empty);
        }
        // A grid of cells no smaller than the reach: a neighbour of a particle lies in its
        // cell or an adjacent one. Every process publishes the cells it occupies; a
        // particle goes to every other process occupying a cell next to its own.
        let grid = CellGrid::new(domain, reach);
        let mut mine: Vec<u64> = own.x.chunks_exact(D).map(|x| grid.cell(x)).collect();
        let cells_of_own = mine.clone();
        mine.sort_unstable();
        mine.dedup();
        let send: Vec<f64> = mine.iter().map(|&c| c as f64).collect();
        let mut all = Vec::new();
        let counts = comm.all_gather_varcount(&send, &mut all);
        let mut owners: std::collections::HashMap<u64, Vec<usize>> = Default::default();
        let mut at = 0;
        for (q, &c) in counts.iter().enumerate() {
            if q != me {
                for &cell in &all[at..at + c] {
                    owners.entry(cell as u64).or_default().push(q);
                }
            }
            at += c;
        }
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); p];
        let mut near = Vec::new();
        for (i, &cell) in cells_of_own.iter().enumerate() {
            near.clear();
            grid.for_each_adjacent(cell, |c| {
                if let Some(qs) = owners.get(&c) {
                    near.extend_from_slice(qs);
                }
            });
            near.sort_unstable();
            near.dedup();
            for &q in &near {
                lists[q].push(i as u32);
            }
        }
        let mut sends = Vec::new();
        let mut messages = vec![Vec::new(); p];
        for (q, list) in lists.into_iter().enumerate() {
            if list.is_empty() {
                continue;
            }
            for &i in &list {
                let i = i as usize;
                messages[q].push(own.ids[i] as f64);
                messages[q].extend_from_slice(&own.x[i * D..(i + 1) * D]);
                messages[q].push(own.m[i]);
                messages[q].push(own.h[i]);
            }
            sends.push((q, list));
        }
        let received = comm.all_to_all_varcount(&messages);
        let mut halo = Halo {
            sends,
            ..Default::default()
        };
        for (q, buf) in received.iter().enumerate() {
            if buf.is_empty() {
                continue;
            }
            halo.recvs.push((q, buf.len() / record_len(D)));
            for rec in buf.chunks_exact(record_len(D)) {
                halo.ids.push(rec[0] as u64);
                halo.positions.push(std::array::from_fn(|k| rec[1 + k]));
                halo.masses.push(rec[1 + D]);
                halo.h.push(rec[2 + D]);
            }
        }
        Ok(halo)
    }

    /// The number of halo particles.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Whether the halo is empty (one process, or a process far from all others).
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The processes this one exchanges values with: (rank, particles sent, particles
    /// received), in rank order.
    pub fn peers(&self) -> Vec<(usize, usize, usize)> {
        let mut ranks: Vec<usize> = self.sends.iter().map(|s| s.0).collect();
        ranks.extend(self.recvs.iter().map(|r| r.0));
        ranks.sort_unstable();
        ranks.dedup();
        ranks
            .into_iter()
            .map(|q| {
                let s = self
                    .sends
                    .iter()
                    .find(|s| s.0 == q)
                    .map_or(0, |s| s.1.len());
                let r = self.recvs.iter().find(|r| r.0 == q).map_or(0, |r| r.1);
                (q, s, r)
            })
            .collect()
    }

    /// The values (`ncols` per particle) of the other processes' halo particles: this
    /// process's `own` values go out, theirs arrive in `halo` (halo order, N_halo × ncols).
    /// `send` is scratch. Non-blocking point-to-point messages; collective over the peers.
    pub fn exchange(
        &self,
        comm: &dyn Comm,
        own: &[f64],
        ncols: usize,
        halo: &mut [f64],
        send: &mut Vec<f64>,
    ) {
        send.clear();
        for (_, list) in &self.sends {
            for &i in list {
                let i = i as usize;
                send.extend_from_slice(&own[i * ncols..(i + 1) * ncols]);
            }
        }
        let mut outgoing = Vec::with_capacity(self.sends.len());
        let mut at = 0;
        for (q, list) in &self.sends {
            let len = list.len() * ncols;
            outgoing.push((*q, &send[at..at + len]));
            at += len;
        }
        let mut incoming = Vec::with_capacity(self.recvs.len());
        let mut rest = halo;
        for &(q, count) in &self.recvs {
            let (head, tail) = rest.split_at_mut(count * ncols);
            incoming.push((q, head));
            rest = tail;
        }
        comm.exchange(&outgoing, &mut incoming);
    }

    /// The reverse of [`Halo::exchange`]: the values this process holds at its halo
    /// particles (`halo`, halo order) go back to their owners, and what the other processes
    /// hold at this process's particles is added into `own` (in the fixed order of the
    /// peers' ranks, so the sums do not depend on timing). `recv` is scratch.
    pub fn exchange_reverse(
        &self,
        comm: &dyn Comm,
        halo: &[f64],
        ncols: usize,
        own: &mut [f64],
        recv: &mut Vec<f64>,
    ) {
        let mut outgoing = Vec::with_capacity(self.recvs.len());
        let mut at = 0;
        for &(q, count) in &self.recvs {
            outgoing.push((q, &halo[at..at + count * ncols]));
            at += count * ncols;
        }
        let total: usize = self.sends.iter().map(|s| s.1.len()).sum();
        recv.resize(total * ncols, 0.0);
        let mut incoming = Vec::with_capacity(self.sends.len());
        let mut rest = &mut recv[..];
        for (q, list) in &self.sends {
            let (head, tail) = rest.split_at_mut(list.len() * ncols);
            incoming.push((*q, head));
            rest = tail;
        }
        comm.exchange(&outgoing, &mut incoming);
        let mut at = 0;
        for (_, list) in &self.sends {
            for &i in list {
                let i = i as usize;
                for c in 0..ncols {
                    own[i * ncols + c] += recv[at + c];
                }
                at += ncols;
            }
        }
    }
}
