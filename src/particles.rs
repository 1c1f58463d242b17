//! Particles as a structure of arrays: positions, masses, smoothing lengths.

use crate::error::{check_len, check_positive, Error, Result};

/// `N` particles in `D` dimensions. Construction validates everything: no NaN, no infinity,
/// positive masses and smoothing lengths, matching lengths, at least one particle.
///
/// ```
/// use lmc_sph::particles::Particles;
/// let p = Particles::<2>::uniform(vec![[0.1, 0.2], [0.4, 0.4]], 0.5, 0.1).unwrap();
/// assert_eq!(p.len(), 2);
/// assert!(Particles::<2>::uniform(vec![[f64::NAN, 0.0]], 1.0, 0.1).is_err());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Particles<const D: usize> {
    positions: Vec<[f64; D]>,
    masses: Vec<f64>,
    h: Vec<f64>,
    h_max: f64,
    uniform_h: bool,
    uniform_mass: bool,
}

impl<const D: usize> Particles<D> {
    /// Particles with per-particle masses and smoothing lengths.
    pub fn new(positions: Vec<[f64; D]>, masses: Vec<f64>, h: Vec<f64>) -> Result<Self> {
        let n = positions.len();
        if n == 0 {
            return Err(Error::Empty);
        }
        if n > u32::MAX as usize {
            return Err(Error::invalid(
                "particle count",
                format!("{n} exceeds the u32 index range"),
            ));
        }
        check_len("masses", n, masses.len())?;
        check_len("smoothing lengths", n, h.len())?;
        check_positions(&positions)?;
        check_positive("mass", &masses)?;
        check_positive("smoothing length", &h)?;
        let h_max = h.iter().copied().fold(0.0, f64::max);
        let uniform_h = h.iter().all(|&x| x == h[0]);
        let uniform_mass = masses.iter().all(|&x| x == masses[0]);
        Ok(Particles {
            positions,
            masses,
            h,
            h_max,
            uniform_h,
            uniform_mass,
        })
    }

    /// Particles of one mass and one smoothing length.
    pub fn uniform(positions: Vec<[f64; D]>, mass: f64, h: f64) -> Result<Self> {
        let n = positions.len();
        Particles::new(positions, vec![mass; n], vec![h; n])
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Always false: an empty set is refused at construction.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Positions.
    pub fn positions(&self) -> &[[f64; D]] {
        &self.positions
    }

    /// Masses.
    pub fn masses(&self) -> &[f64] {
        &self.masses
    }

    /// Smoothing lengths.
    pub fn h(&self) -> &[f64] {
        &self.h
    }

    /// The largest smoothing length.
    pub fn h_max(&self) -> f64 {
        self.h_max
    }

    /// The one mass of all the particles, if they have one (a loop can then broadcast it
    /// instead of gathering m_j, with the same bits).
    pub fn uniform_mass(&self) -> Option<f64> {
        self.uniform_mass.then_some(self.masses[0])
    }

    /// Whether every particle has the same smoothing length.
    pub fn has_uniform_h(&self) -> bool {
        self.uniform_h
    }

    /// Replaces the positions (validated; the count must not change).
    pub fn set_positions(&mut self, positions: Vec<[f64; D]>) -> Result<()> {
        check_len("positions", self.len(), positions.len())?;
        check_positions(&positions)?;
        self.positions = positions;
        Ok(())
    }

    /// Overwrites the positions with `positions` in place (validated first, so an error
    /// changes nothing; the count must not change): what a time loop does with the particles
    /// that [`crate::configuration::Configuration::into_buffers`] gave back.
    pub fn copy_positions_from(&mut self, positions: &[[f64; D]]) -> Result<()> {
        check_len("positions", self.len(), positions.len())?;
        check_positions(positions)?;
        self.positions.copy_from_slice(positions);
        Ok(())
    }

    /// Mutable access for code that keeps positions valid itself (wrapping into the box).
    pub(crate) fn positions_mut(&mut self) -> &mut [[f64; D]] {
        &mut self.positions
    }

    /// Applies a permutation: particle `k` of the result is particle `perm[k]` of `self`.
    pub fn permuted(&self, perm: &[usize]) -> Result<Self> {
        check_len("permutation", self.len(), perm.len())?;
        let mut seen = vec![false; self.len()];
        for &p in perm {
            if p >= self.len() || std::mem::replace(&mut seen[p], true) {
                return Err(Error::invalid("permutation", "not a permutation of 0..N"));
            }
        }
        Particles::new(
            perm.iter().map(|&p| self.positions[p]).collect(),
            perm.iter().map(|&p| self.masses[p]).collect(),
            perm.iter().map(|&p| self.h[p]).collect(),
        )
    }
}

fn check_positions<const D: usize>(positions: &[[f64; D]]) -> Result<()> {
    for (index, p) in positions.iter().enumerate() {
        if let Some(&value) = p.iter().find(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "position coordinate",
                index,
                value,
            });
        }
    }
    Ok(())
}
