//! The particles a process owns, with their global ids, and their migration to the process
//! that owns their new place on the curve.

use super::comm::gather_counts;
use super::comm::{agree, Comm};
use super::decomposition::{imbalance, keys_of, Decomposition};
use crate::error::{check_len, Error, Result};
use crate::geometry::Domain;

/// What a distributed run did to its particles, per scheme (the same on every process).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MigrationStats {
    /// Particles that changed process, over the run.
    pub migrated: usize,
    /// Re-cuts of the curve after the first.
    pub rebalances: usize,
    /// The largest halo over processes and configurations.
    pub max_halo: usize,
}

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
    /// Further values that travel with each particle (`extra_width` a particle, e.g. the
    /// internal energy of a hydrodynamic run), N × `extra_width`.
    pub extra: Vec<f64>,
    /// Entries of `extra` a particle.
    pub extra_width: usize,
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
            extra: Vec::new(),
            extra_width: 0,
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
        Self::distribute_with(comm, x, v, xdot, m, h, (&[], 0), domain)
    }

    /// [`OwnedParticles::distribute`] with `extra` = (values, width): `width` further values
    /// a particle (N × width, every particle) that travel with it.
    #[allow(clippy::too_many_arguments)]
    pub fn distribute_with(
        comm: &dyn Comm,
        x: &[f64],
        v: &[f64],
        xdot: &[f64],
        m: &[f64],
        h: &[f64],
        extra: (&[f64], usize),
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
        let range = r * n / p..(r + 1) * n / p;
        check_len("per-particle values", n * extra.1, extra.0.len())?;
        let mut own = Self::slice_of(range.clone(), x, v, xdot, m, h)?;
        own.extra = extra.0[range.start * extra.1..range.end * extra.1].to_vec();
        own.extra_width = extra.1;
        agree(comm, domain.wrap_flat(&mut own.x))?;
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
        let mut next = self.empty_like();
        for &i in &keep {
            next.push_from(self, i);
        }
        for buf in &received {
            for rec in buf.chunks_exact(3 * D + 3 + self.extra_width) {
                next.unpack(rec);
            }
        }
        next.sort_by_id();
        *self = next;
        Ok(left)
    }

    /// [`OwnedParticles::migrate`], then, when the counts are more than `threshold` apart
    /// (max / mean − 1), the curve re-cut and a second migration; `stats` counts both.
    /// Collective.
    pub fn migrate_balanced(
        &mut self,
        comm: &dyn Comm,
        decomposition: &mut Decomposition,
        domain: &Domain<D>,
        threshold: f64,
        stats: &mut MigrationStats,
    ) -> Result<()> {
        let lengths = domain.lengths();
        let mut moved = self.migrate(comm, decomposition, lengths)?;
        let counts = gather_counts(comm, self.len());
        if imbalance(&counts) > threshold {
            let keys = keys_of::<D>(&self.x, lengths)?;
            *decomposition = Decomposition::balanced(comm, &keys, D)?;
            moved += self.migrate(comm, decomposition, lengths)?;
            stats.rebalances += 1;
        }
        stats.migrated += gather_counts(comm, moved).iter().sum::<usize>();
        Ok(())
    }

    fn pack(&self, i: usize, out: &mut Vec<f64>) {
        out.push(self.ids[i] as f64);
        out.extend_from_slice(&self.x[i * D..(i + 1) * D]);
        out.extend_from_slice(&self.v[i * D..(i + 1) * D]);
        out.extend_from_slice(&self.xdot[i * D..(i + 1) * D]);
        out.push(self.m[i]);
        out.push(self.h[i]);
        let w = self.extra_width;
        out.extend_from_slice(&self.extra[i * w..(i + 1) * w]);
    }

    fn unpack(&mut self, rec: &[f64]) {
        self.ids.push(rec[0] as u64);
        self.x.extend_from_slice(&rec[1..1 + D]);
        self.v.extend_from_slice(&rec[1 + D..1 + 2 * D]);
        self.xdot.extend_from_slice(&rec[1 + 2 * D..1 + 3 * D]);
        self.m.push(rec[1 + 3 * D]);
        self.h.push(rec[2 + 3 * D]);
        self.extra.extend_from_slice(&rec[3 + 3 * D..]);
    }

    fn push_from(&mut self, other: &Self, i: usize) {
        self.ids.push(other.ids[i]);
        self.x.extend_from_slice(&other.x[i * D..(i + 1) * D]);
        self.v.extend_from_slice(&other.v[i * D..(i + 1) * D]);
        self.xdot.extend_from_slice(&other.xdot[i * D..(i + 1) * D]);
        self.m.push(other.m[i]);
        self.h.push(other.h[i]);
        let w = other.extra_width;
        self.extra
            .extend_from_slice(&other.extra[i * w..(i + 1) * w]);
    }

    /// No particles, the same `extra_width`.
    fn empty_like(&self) -> Self {
        OwnedParticles {
            extra_width: self.extra_width,
            ..Default::default()
        }
    }

    fn sort_by_id(&mut self) {
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_unstable_by_key(|&i| self.ids[i]);
        let mut sorted = self.empty_like();
        for i in order {
            sorted.push_from(self, i);
        }
        *self = sorted;
    }
}
