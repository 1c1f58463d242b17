//! The layout of the hydrodynamic state's second block, as the integrators see it: the fluid
//! velocities (N x D), then the specific internal energies (N), then, for an evolving
//! viscosity switch, the viscosity coefficients (N). Positions are the first block.

use crate::error::{check_len, Result};

/// Where each field sits in the second block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Particle count.
    pub n: usize,
    /// Dimension.
    pub dim: usize,
    /// Whether the block carries alpha.
    pub alpha: bool,
}

impl Layout {
    /// The block's length.
    pub fn len(&self) -> usize {
        self.n * self.dim + self.n + if self.alpha { self.n } else { 0 }
    }

    /// Never empty (N > 0).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The fluid velocities.
    pub fn velocities<'a>(&self, block: &'a [f64]) -> &'a [f64] {
        &block[..self.n * self.dim]
    }

    /// The specific internal energies.
    pub fn energies<'a>(&self, block: &'a [f64]) -> &'a [f64] {
        &block[self.n * self.dim..self.n * (self.dim + 1)]
    }

    /// The viscosity coefficients (empty without an evolving switch).
    pub fn alphas<'a>(&self, block: &'a [f64]) -> &'a [f64] {
        &block[self.n * (self.dim + 1)..]
    }

    /// The three parts of a block, mutable.
    pub fn split_mut<'a>(
        &self,
        block: &'a mut [f64],
    ) -> (&'a mut [f64], &'a mut [f64], &'a mut [f64]) {
        let (v, rest) = block.split_at_mut(self.n * self.dim);
        let (u, alpha) = rest.split_at_mut(self.n);
        (v, u, alpha)
    }

    /// A block from its parts (`alpha` empty unless the layout carries it).
    pub fn pack(&self, v: &[f64], u: &[f64], alpha: &[f64]) -> Result<Vec<f64>> {
        check_len("fluid velocities", self.n * self.dim, v.len())?;
        check_len("internal energies", self.n, u.len())?;
        check_len(
            "viscosity coefficients",
            if self.alpha { self.n } else { 0 },
            alpha.len(),
        )?;
        let mut b = Vec::with_capacity(self.len());
        b.extend_from_slice(v);
        b.extend_from_slice(u);
        b.extend_from_slice(alpha);
        Ok(b)
    }
}
