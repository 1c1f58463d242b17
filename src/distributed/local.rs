//! One process's part of a configuration: its own particles and its halo in one
//! [`Configuration`], ordered by global id, so that every own row is the one-process row.
//!
//! The neighbour lists of a configuration are sorted by index; with the local particles in
//! global-id order, an own particle's row lists the same neighbours in the same order as in
//! the one-process configuration, and every loop over it (density, weights, operator rows)
//! gives the same bits. Halo rows are computed too (their neighbourhoods are incomplete) and
//! ignored: at the halo fractions of a compact decomposition that costs less than skipping
//! them would complicate every loop.

use super::comm::{agree, Comm};
use super::halo::Halo;
use super::owned::OwnedParticles;
use crate::configuration::Configuration;
use crate::error::{Error, Result};
use crate::geometry::Domain;
use crate::kernel::Kernel;
use crate::par::Par;
use crate::particles::Particles;

/// Own particles and halo in one configuration.
#[derive(Debug)]
pub struct LocalSystem<const D: usize> {
    /// Own and halo particles, by global id.
    pub config: Configuration<D>,
    /// Local index of each own particle (in own order).
    pub own_slot: Vec<u32>,
    /// Local index of each halo particle (in the halo's receive order).
    pub halo_slot: Vec<u32>,
    /// The halo and its exchange lists.
    pub halo: Halo<D>,
    /// Particles over all processes.
    pub n_global: usize,
}

impl<const D: usize> LocalSystem<D> {
    /// The local configuration of `own`. Collective; an error on every process when one
    /// fails (bad particles, or a halo more than `max_halo_ratio` times the own particles:
    /// a decomposition too fine for the kernel's reach).
    pub fn build(
        comm: &dyn Comm,
        own: &OwnedParticles<D>,
        domain: Domain<D>,
        kernel: Kernel,
        par: Par,
        max_halo_ratio: f64,
    ) -> Result<Self> {
        let reach = own.h.iter().copied().fold(0.0, f64::max) * kernel.support_over_h();
        let mut reach_all = vec![0.0; comm.size()];
        comm.all_gather(&[reach], &mut reach_all);
        let reach = reach_all.iter().copied().fold(0.0, f64::max);
        let halo = agree(comm, Halo::build(comm, own, &domain, reach))?;
        let local = (|| {
            if halo.len() as f64 > max_halo_ratio * own.len() as f64 {
                return Err(Error::invalid(
                    "decomposition",
                    format!(
                        "process {} needs a halo of {} particles for its {} (more than {} \
                         times its own: the kernel reaches beyond the particles its \
                         neighbours hold); use fewer processes or a smaller h",
                        comm.rank(),
                        halo.len(),
                        own.len(),
                        max_halo_ratio
                    ),
                ));
            }
            Self::assemble(own, halo, domain, kernel, par)
        })();
        let mut local = agree(comm, local)?;
        local.n_global = super::comm::gather_counts(comm, own.len()).iter().sum();
        Ok(local)
    }

    fn assemble(
        own: &OwnedParticles<D>,
        halo: Halo<D>,
        domain: Domain<D>,
        kernel: Kernel,
        par: Par,
    ) -> Result<Self> {
        let own_pos = own.positions();
        let mut by_id: Vec<usize> = (0..halo.len()).collect();
        by_id.sort_unstable_by_key(|&j| halo.ids[j]);
        let n = own.len() + halo.len();
        let (mut pos, mut m, mut h) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        let mut own_slot = vec![0u32; own.len()];
        let mut halo_slot = vec![0u32; halo.len()];
        let (mut a, mut b) = (0, 0);
        while a < own.len() || b < by_id.len() {
            let take_own = b == by_id.len() || (a < own.len() && own.ids[a] < halo.ids[by_id[b]]);
            let slot = pos.len() as u32;
            if take_own {
                own_slot[a] = slot;
                pos.push(own_pos[a]);
                m.push(own.m[a]);
                h.push(own.h[a]);
                a += 1;
            } else {
                let j = by_id[b];
                halo_slot[j] = slot;
                pos.push(halo.positions[j]);
                m.push(halo.masses[j]);
                h.push(halo.h[j]);
                b += 1;
            }
        }
        let config = Configuration::new(Particles::new(pos, m, h)?, domain, kernel, par)?;
        Ok(LocalSystem {
            config,
            own_slot,
            halo_slot,
            halo,
            n_global: 0,
        })
    }

    /// The number of own particles (the rows this process holds).
    pub fn own_len(&self) -> usize {
        self.own_slot.len()
    }

    /// A per-particle local array (`ncols` entries each) restricted to the own rows.
    pub fn own_rows(&self, local: &[f64], ncols: usize, out: &mut [f64]) {
        for (k, &s) in self.own_slot.iter().enumerate() {
            let s = s as usize;
            out[k * ncols..(k + 1) * ncols].copy_from_slice(&local[s * ncols..(s + 1) * ncols]);
        }
    }

    /// The local array of own values `own` and the halo's values from the other processes
    /// (exchanged). `recv` and `send` are scratch. Collective.
    pub fn fill_local(
        &self,
        comm: &dyn Comm,
        own: &[f64],
        ncols: usize,
        local: &mut Vec<f64>,
        recv: &mut Vec<f64>,
        send: &mut Vec<f64>,
    ) {
        local.resize(self.config.len() * ncols, 0.0);
        for (k, &s) in self.own_slot.iter().enumerate() {
            let s = s as usize;
            local[s * ncols..(s + 1) * ncols].copy_from_slice(&own[k * ncols..(k + 1) * ncols]);
        }
        recv.resize(self.halo.len() * ncols, 0.0);
        self.halo.exchange(comm, own, ncols, recv, send);
        for (j, &s) in self.halo_slot.iter().enumerate() {
            let s = s as usize;
            local[s * ncols..(s + 1) * ncols].copy_from_slice(&recv[j * ncols..(j + 1) * ncols]);
        }
    }
}
