use super::{axpy_row, check_shapes, Form, LinearOperator};
use crate::configuration::Configuration;
use crate::par::for_each_row;

/// Matrix-free with the neighbour lists kept: the kernel is re-evaluated in every application,
/// so memory is one u32 per pair and nothing depends on stored weights.
#[derive(Debug)]
pub struct CachedNeighbours<'a, const D: usize> {
    config: &'a Configuration<D>,
    form: Form,
}

impl<'a, const D: usize> CachedNeighbours<'a, D> {
    /// The operator of `config` in `form`.
    pub fn new(config: &'a Configuration<D>, form: Form) -> Self {
        CachedNeighbours { config, form }
    }
}

impl<const D: usize> LinearOperator for CachedNeighbours<'_, D> {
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
        let rho = c.density();
        let list = c.neighbours();
        let form = self.form;
        for_each_row(c.par(), y, ncols, |i, yi| {
            yi.fill(0.0);
            for &j in list.row(i) {
                let j = j as usize;
                let r2 = domain.distance_sq(&pos[i], &pos[j]);
                let w = m[j] * kernel.pair_weight(r2, h[i], h[j]);
                axpy_row(yi, w, &x[j * ncols..(j + 1) * ncols]);
            }
            let s = form.row_scale(m[i], rho[i]);
            yi.iter_mut().for_each(|v| *v *= s);
        });
    }
}
