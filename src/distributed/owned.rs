//! The particles a process owns, with their global ids, and their migration to the process
//! that owns their new place on the curve.

use super::comm::{agree, Comm};
use super::decomposition::{keys_of, Decomposition};
use crate::error::{check_len, Error, Result};
use crate::geometry::Domain;

/// The particles one process owns: global ids (their index in the one-process run) in
/// increasing order, positions, fluid and particle velocities (flat, N × D), masses and
/// smoothing lengths.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OwnedParticles<const D: usize> {
    /// Global ids, increasing.
    pub ids: Vec<u64>,
    /// Positions, N × D.
    pub x: Vec<f64>,
    /// Fluid velocities, N × D.
    pub v: Vec<f64>,
    /// Particle velocities (the next solve's warm start), N × D.
    pub xdot: Vec<f64>,
    /// Masses.
    pub m: Vec<f64>,
    /// Smoothing lengths.
    pub h: Vec<f64>,
}

/// Entries of one particle in a migration message: id, x, v, xdot, m, h.
const fn record_len(d: usize) -> usize {
    3 * d + 3
}

impl<const D: usize> OwnedParticles<D> {
    /// The particles with ids `range` of a global set (flat arrays of every particle).
    pub fn slice_of(
        range: std::ops::Range<usize>,
        x: &[f64],
        v: &[f64],
        xdot: &[f64],
        m: &[f64],
        h: &[f64],
    ) -> Result<Self> {
        let n = m.len();
        check_len("positions", n * D, x.len())?;
        check_len("fluid velocities", n * D, v.len())?;
        check_len("particle velocities", n * D, xdot.len())?;
        check_len("smoothing lengths", n, h.len())?;
        let (a, b) = (range.start, range.end);
        Ok(OwnedParticles {
            ids: (a as u64..b as u64).collect(),
            x: x[a * D..b * D].to_vec(),
            v: v[a * D..b * D].to_vec(),
            xdot: xdot[a * D..b * D].to_vec(),
            m: m[a..b].to_vec(),
            h: h[a..b].to_vec(),
        })
    }

    /// This process's share of a whole particle set (flat arrays of every particle, the same
    /// on every process; ids are the indices): an equal slice of ids first, its positions
    /// wrapped into the box, then the curve cut into ranges of equal count and every particle
    /// sent to its range's process. Collective. Errors, on every process: more processes than
    /// particles, bad arrays, a position that cannot be wrapped.
    pub fn distribute(
        comm: &dyn Comm,
        x: &[f64],
        v: &[f64],
        xdot: &[f64],
        m: &[f64],
        h: &[f64],
        domain: &Domain<D>,
    ) -> Result<(Self, Decomposition)> {
        let lengths = domain.lengths();
        let (p, r, n) = (comm.size(), comm.rank(), m.len());
        if p > n {
            return Err(Error::invalid(
                "processes",
                format!("{p} processes for {n} particles: at most one process per particle"),
            ));
        }
        let mut own = Self::slice_of(r * n / p..(r + 1) * n / p, x, v, xdot, m, h)?;
        let wrapped = (|| {
            for (index, p) in own.x.chunks_exact_mut(D).enumerate() {
                for (axis, c) in p.iter_mut().enumerate() {
                    let value = *c;
                    *c = domain
                        .wrap_coordinate(axis, value)
                        .ok_or(Error::CannotWrap {
                            index,
                            axis,
                            value,
                            length: lengths[axis],
                        })?;
                }
            }
            Ok(())
        })();
        agree(comm, wrapped)?;
        let keys = keys_of::<D>(&own.x, lengths)?;
        let decomposition = Decomposition::balanced(comm, &keys, D)?;
        own.migrate(comm, &decomposition, lengths)?;
        Ok((own, decomposition))
    }

    /// The number of particles owned.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Whether none is owned.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The positions as points.
    pub fn positions(&self) -> Vec<[f64; D]> {
        self.x
            .chunks_exact(D)
            .map(|c| std::array::from_fn(|k| c[k]))
            .collect()
    }

    /// Sends every particle whose key `decomposition` gives to another process there (the
    /// positions in the box: wrapped, as the integrators' projection leaves them), in one
    /// exchange, and receives those that come here; the result is sorted by id again.
    /// Returns the number of particles that left. Collective.
    pub fn migrate(
        &mut self,
        comm: &dyn Comm,
        decomposition: &Decomposition,
        lengths: &[f64; D],
    ) -> Result<usize> {
        let me = comm.rank();
        let keys = keys_of::<D>(&self.x, lengths)?;
        let mut sends = vec![Vec::new(); comm.size()];
        let mut keep = Vec::with_capacity(self.len());
        for (i, &k) in keys.iter().enumerate() {
            let q = decomposition.owner(k);
            if q == me {
                keep.push(i);
            } else {
                self.pack(i, &mut sends[q]);
            }
        }
        let left = self.len() - keep.len();
        let received = comm.all_to_all_varcount(&sends);
        let mut next = OwnedParticles::default();
        for &i in &keep {
            next.push_from(self, i);
        }
        for buf in &received {
            for rec in buf.chunks_exact(record_len(D)) {
                next.unpack(rec);
            }
        }
        next.sort_by_id();
        *self = next;
        Ok(left)
    }

    fn pack(&self, i: usize, out: &mut Vec<f64>) {
        out.push(self.ids[i] as f64);
        out.extend_from_slice(&self.x[i * D..(i + 1) * D]);
        out.extend_from_slice(&self.v[i * D..(i + 1) * D]);
        out.extend_from_slice(&self.xdot[i * D..(i + 1) * D]);
        out.push(self.m[i]);
        out.push(self.h[i]);
    }

    fn unpack(&mut self, rec: &[f64]) {
        self.ids.push(rec[0] as u64);
        self.x.extend_from_slice(&rec[1..1 + D]);
        self.v.extend_from_slice(&rec[1 + D..1 + 2 * D]);
        self.xdot.extend_from_slice(&rec[1 + 2 * D..1 + 3 * D]);
        self.m.push(rec[1 + 3 * D]);
        self.h.push(rec[2 + 3 * D]);
    }

    fn push_from(&mut self, other: &Self, i: usize) {
        self.ids.push(other.ids[i]);
        self.x.extend_from_slice(&other.x[i * D..(i + 1) * D]);
        self.v.extend_from_slice(&other.v[i * D..(i + 1) * D]);
        self.xdot.extend_from_slice(&other.xdot[i * D..(i + 1) * D]);
        self.m.push(other.m[i]);
        self.h.push(other.h[i]);
    }

    fn sort_by_id(&mut self) {
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_unstable_by_key(|&i| self.ids[i]);
        let mut sorted = OwnedParticles::default();
        for i in order {
            sorted.push_from(self, i);
        }
        *self = sorted;
    }
}
