use super::{check_shapes, Form, LinearOperator};
use crate::geometry::Domain;
use crate::kernel::Kernel;
use crate::neighbours::interacts;
use crate::particles::Particles;

/// The plain reference: an O(N^2) loop over all pairs by minimum image, its own density, no
/// neighbour search, no caching. Every fast strategy is tested against it.
#[derive(Clone, Debug)]
pub struct ReferenceOperator<const D: usize> {
    particles: Particles<D>,
    domain: Domain<D>,
    kernel: Kernel,
    density: Vec<f64>,
    form: Form,
}

impl<const D: usize> ReferenceOperator<D> {
    /// The reference operator (positions must already lie in the box on periodic axes).
    pub fn new(particles: &Particles<D>, domain: &Domain<D>, kernel: &Kernel, form: Form) -> Self {
        let mut op = ReferenceOperator {
            particles: particles.clone(),
            domain: *domain,
            kernel: *kernel,
            density: Vec::new(),
            form,
        };
        let n = particles.len();
        op.density = (0..n)
            .map(|i| (0..n).map(|j| op.particles.masses()[j] * op.weight(i, j)).sum())
            .collect();
        op
    }

    /// W_ij by brute force.
    pub fn weight(&self, i: usize, j: usize) -> f64 {
        let x = self.particles.positions();
        let h = self.particles.h();
        let r2 = self.domain.distance_sq(&x[i], &x[j]);
        if interacts(r2, self.kernel.support_over_h(), h[i], h[j]) {
            self.kernel.pair_weight(r2, h[i], h[j])
        } else {
            0.0
        }
    }

    /// The brute-force density.
    pub fn density(&self) -> &[f64] {
        &self.density
    }
}

impl<const D: usize> LinearOperator for ReferenceOperator<D> {
    fn nrows(&self) -> usize {
        self.particles.len()
    }

    fn apply(&self, x: &[f64], y: &mut [f64], ncols: usize) {
        let n = self.nrows();
        check_shapes(n, x, y, ncols);
        let m = self.particles.masses();
        for i in 0..n {
            let s = self.form.row_scale(m[i], self.density[i]);
            for c in 0..ncols {
                y[i * ncols + c] = s * (0..n)
                    .map(|j| m[j] * self.weight(i, j) * x[j * ncols + c])
                    .sum::<f64>();
            }
        }
    }
}
