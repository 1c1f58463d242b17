//! The halo: the particles of other processes within the kernel's reach of this process's
//! own, and the exchange of values at them.
//!
//! Every process publishes the bounding box of its particles (one all-gather); each sends to
//! every other process the particles within `reach` of that process's box (periodic images
//! by the minimum image, axis by axis), with their ids, positions, masses and smoothing
//! lengths (one personalised exchange, once per configuration). The halo is a superset of
//! the neighbours the other processes' rows need: a neighbour of any point of a box is within
//! reach of the box. Afterwards each operator application exchanges only values, with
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

/// The squared minimum-image distance from `x` to the box `[lo, hi]`.
fn distance_sq_to_box<const D: usize>(
    domain: &Domain<D>,
    x: &[f64],
    lo: &[f64],
    hi: &[f64],
) -> f64 {
    let mut d2 = 0.0;
    for k in 0..D {
        let gap = |p: f64| (lo[k] - p).max(p - hi[k]).max(0.0);
        let mut g = gap(x[k]);
        if domain.periodic()[k] {
            let l = domain.lengths()[k];
            g = g.min(gap(x[k] + l)).min(gap(x[k] - l));
        }
        d2 += g * g;
    }
    d2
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
        let mut bounds = vec![f64::INFINITY; D];
        bounds.extend(std::iter::repeat_n(f64::NEG_INFINITY, D));
        for x in own.x.chunks_exact(D) {
            for k in 0..D {
                bounds[k] = bounds[k].min(x[k]);
                bounds[D + k] = bounds[D + k].max(x[k]);
            }
        }
        let mut all = vec![0.0; 2 * D * p];
        comm.all_gather(&bounds, &mut all);
        // A margin of round-off on the reach: a superset is harmless, a missed pair is not.
        let r2 = reach * reach * (1.0 + 1e-9);
        let mut sends = Vec::new();
        let mut messages = vec![Vec::new(); p];
        for q in (0..p).filter(|&q| q != me) {
            let b = &all[2 * D * q..2 * D * (q + 1)];
            let list: Vec<u32> = (0..own.len())
                .filter(|&i| {
                    distance_sq_to_box(domain, &own.x[i * D..(i + 1) * D], &b[..D], &b[D..]) <= r2
                })
                .map(|i| i as u32)
                .collect();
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
