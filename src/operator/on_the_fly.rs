use super::pair::{dispatch, Shape, Visit};
use super::{check_shapes, Form, LinearOperator};
use crate::configuration::Configuration;
use crate::neighbours::NeighbourSearch;
use crate::par::for_each_row;

/// Matrix-free: every application queries the kd-tree for each particle and evaluates the
/// kernel. Memory O(N) beyond the tree; the slowest strategy, the one that scales to any N.
/// (Candidates beyond the support get weight zero from the kernel itself.)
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

struct Apply<'a, 'c, const D: usize> {
    op: &'a OnTheFly<'c, D>,
    x: &'a [f64],
    y: &'a mut [f64],
    ncols: usize,
}

impl<const D: usize> Visit for Apply<'_, '_, D> {
    type Out = ();
    fn visit<S: Shape>(self, s: S) {
        let c = self.op.config;
        let (x, k) = (self.x, self.ncols);
        let pos = c.particles().positions();
        let m = c.particles().masses();
        let f = c.pair_factors();
        let domain = c.domain();
        let radius = c.kernel().support_over_h() * c.particles().h_max();
        let rho = c.density();
        let form = self.op.form;
        for_each_row(c.par(), self.y, k, |i, yi| {
            yi.fill(0.0);
            let xi = pos[i];
            c.search().for_each_candidate(&xi, radius, &mut |j| {
                let j = j as usize;
                let w = m[j] * f.weight(s, i, j, domain.distance_sq(&xi, &pos[j]));
                super::axpy_row(yi, w, &x[j * k..(j + 1) * k]);
            });
            let sc = form.row_scale(m[i], rho[i]);
            yi.iter_mut().for_each(|v| *v *= sc);
        });
    }
}

impl<const D: usize> LinearOperator for OnTheFly<'_, D> {
    fn nrows(&self) -> usize {
        self.config.len()
    }

    fn apply(&self, x: &[f64], y: &mut [f64], ncols: usize) {
        check_shapes(self.config.len(), x, y, ncols);
        dispatch(
            self.config.kernel(),
            Apply {
                op: self,
                x,
                y,
                ncols,
            },
        );
    }
}
