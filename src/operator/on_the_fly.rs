use super::{axpy_row, check_shapes, Form, LinearOperator};
use crate::configuration::Configuration;
use crate::neighbours::{interacts, NeighbourSearch};
use crate::par::for_each_row;

/// Matrix-free: every application queries the kd-tree for each particle and evaluates the
/// kernel. Memory O(N) beyond the tree; the slowest strategy, the one that scales to any N.
#[derive(Debug)]
pub struct OnTheFly<'a, const D: usize> {
    config: &'a Configuration<D>,
    form: Form,
}

impl<'a, const D: usize> OnTheFly<'a, D> {
    /// The operator of `config` in `form`.
    pub fn new(config: &'a Configuration<D>, form: Form) -> Self {
        OnTheFly { config, form }
    }
}

impl<const D: usize> LinearOperator for OnTheFly<'_, D> {
    fn nrows(&self) -> usize {
        self.config.len()
    }

    fn apply(&self, x: &[f64], y: &mut [f64], ncols: usize) {
        let c = self.config;
        check_shapes(c.len(), x, y, ncols);
        let pos = c.particles().positions();
        let m = c.particles().masses();
        let h = c.particles().h();
        let kernel = c.kernel();
        let domain = c.domain();
        let kappa = kernel.support_over_h();
        let radius = kappa * c.particles().h_max();
        let rho = c.density();
        let form = self.form;
        for_each_row(c.par(), y, ncols, |i, yi| {
            yi.fill(0.0);
            c.search()
                .for_each_candidate(&pos[i], radius, &mut |j| {
                    let j = j as usize;
                    let r2 = domain.distance_sq(&pos[i], &pos[j]);
                    if interacts(r2, kappa, h[i], h[j]) {
                        let w = m[j] * kernel.pair_weight(r2, h[i], h[j]);
                        axpy_row(yi, w, &x[j * ncols..(j + 1) * ncols]);
                    }
                });
            let s = form.row_scale(m[i], rho[i]);
            yi.iter_mut().for_each(|v| *v *= s);
        });
    }
}
