//! SPH estimates of the velocity gradient (grad v)_i, `G[l][k]` = d v_l / d x_k, and of the
//! gradient of any per-particle field.
//!
//! Both are difference forms, sum_j m_j (v_j - v_i) (x) grad_i W_ij, so a constant field has
//! zero gradient exactly; they differ in the normalisation:
//! - [`GradientKind::Normalised`] divides by the scalar -sum_j m_j (x_j - x_i) . grad_i W_ij / d,
//!   exact for linear fields wherever that moment matrix is isotropic (square, cubic and
//!   hexagonal lattices) and first-order accurate elsewhere;
//! - [`GradientKind::Corrected`] multiplies by the inverse of the full moment matrix
//!   L_i = -sum_j m_j (x_j - x_i) (x) grad_i W_ij (kernel-gradient correction), exact for linear
//!   fields on any arrangement with a non-degenerate neighbourhood.

use crate::configuration::Configuration;
use crate::par::for_each_row;

crate::named_enum! {
    /// Which gradient estimate.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
    pub enum GradientKind("gradient") {
        /// Difference form normalised by the trace of the moment matrix.
        Normalised = "normalised",
        /// Difference form with the kernel-gradient correction matrix.
        #[default]
        Corrected = "corrected",
    }
}

/// The velocity gradient of every particle: `grad[i * D * D + l * D + k] = d v_l / d x_k` at
/// particle i, from the velocities `v` (row-major N x D).
pub fn velocity_gradient<const D: usize>(
    config: &Configuration<D>,
    v: &[f64],
    kind: GradientKind,
    grad: &mut [f64],
) {
    field_gradient::<D, D>(config, v, kind, grad);
}

/// The gradient of a field of `W` components per particle: `grad[i * W * D + l * D + k] =
/// d f_l / d x_k` at particle i, from `f` (row-major N x W). `W = 1` is a scalar's gradient.
pub fn field_gradient<const D: usize, const W: usize>(
    config: &Configuration<D>,
    f: &[f64],
    kind: GradientKind,
    grad: &mut [f64],
) {
    let pos = config.particles().positions();
    let m = config.particles().masses();
    let h = config.particles().h();
    let kernel = config.kernel();
    let domain = config.domain();
    let list = config.neighbours();
    for_each_row(config.par(), grad, W * D, |i, g| {
        let mut num = Differences::<D, W>::default();
        let mut mom = Moments::<D>::default();
        for &j in list.row(i) {
            let j = j as usize;
            if j == i {
                continue;
            }
            // dx = x_i - x_j; grad_i W_ij = dW/dr dx / r (symmetrised for unequal h).
            let dx = domain.min_image(&pos[i], &pos[j]);
            let gw = if h[i] == h[j] {
                kernel.gradient(&dx, h[i])
            } else {
                let (a, b) = (kernel.gradient(&dx, h[i]), kernel.gradient(&dx, h[j]));
                std::array::from_fn(|k| 0.5 * (a[k] + b[k]))
            };
            num.add(m[j], |l| f[j * W + l] - f[i * W + l], &gw);
            mom.add(m[j], &dx, &gw);
        }
        num.finish(&mom.normaliser(kind), g);
    });
}

/// One particle's moment matrix L_i = -sum_j m_j (x_j - x_i) (x) grad_i W_ij, summed pair by
/// pair (the loops that estimate gradients share it, so they agree bit for bit).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Moments<const D: usize>([[f64; D]; D]);

impl<const D: usize> Default for Moments<D> {
    fn default() -> Self {
        Moments([[0.0; D]; D])
    }
}

impl<const D: usize> Moments<D> {
    /// Adds the pair (i, j): `dx` = x_i - x_j, `gw` = grad_i W_ij.
    #[inline]
    pub(crate) fn add(&mut self, mj: f64, dx: &[f64; D], gw: &[f64; D]) {
        for l in 0..D {
            for k in 0..D {
                // (x_j - x_i)_l = -dx_l.
                self.0[l][k] -= mj * dx[l] * gw[k];
            }
        }
    }

    /// What the sums of differences are multiplied by.
    pub(crate) fn normaliser(&self, kind: GradientKind) -> Normaliser<D> {
        match kind {
            GradientKind::Normalised => {
                Normaliser::Trace((0..D).map(|k| self.0[k][k]).sum::<f64>() / D as f64)
            }
            GradientKind::Corrected => Normaliser::Inverse(invert(&self.0)),
        }
    }
}

/// The normalisation of [`GradientKind`]: the trace of L_i over D, or the inverse of L_i.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Normaliser<const D: usize> {
    Trace(f64),
    Inverse([[f64; D]; D]),
}

/// One particle's sums sum_j m_j (f_j - f_i) (x) grad_i W_ij of a field of `W` components.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Differences<const D: usize, const W: usize>([[f64; D]; W]);

impl<const D: usize, const W: usize> Default for Differences<D, W> {
    fn default() -> Self {
        Differences([[0.0; D]; W])
    }
}

impl<const D: usize, const W: usize> Differences<D, W> {
    /// Adds the pair (i, j): `df(l)` = f_j,l - f_i,l, `gw` = grad_i W_ij.
    #[inline]
    pub(crate) fn add(&mut self, mj: f64, df: impl Fn(usize) -> f64, gw: &[f64; D]) {
        for l in 0..W {
            let d = df(l);
            for k in 0..D {
                self.0[l][k] += mj * d * gw[k];
            }
        }
    }

    /// The gradient `g[l * D + k]` = d f_l / d x_k. For a linear field f = B x, f_j - f_i =
    /// -B dx, so the sums are B L_i: B = sums L_i^-1.
    pub(crate) fn finish(&self, norm: &Normaliser<D>, g: &mut [f64]) {
        let num = &self.0;
        match norm {
            Normaliser::Trace(tr) => {
                for l in 0..W {
                    for k in 0..D {
                        g[l * D + k] = num[l][k] / tr;
                    }
                }
            }
            Normaliser::Inverse(inv) => {
                for l in 0..W {
                    for k in 0..D {
                        g[l * D + k] = (0..D).map(|a| num[l][a] * inv[a][k]).sum();
                    }
                }
            }
        }
    }
}

/// Inverse of a small matrix by Gauss-Jordan with partial pivoting; a singular matrix (an
/// isolated or collinear neighbourhood) falls back to the scalar normalisation.
fn invert<const D: usize>(a: &[[f64; D]; D]) -> [[f64; D]; D] {
    let mut m = *a;
    let mut inv = [[0.0; D]; D];
    for (k, row) in inv.iter_mut().enumerate() {
        row[k] = 1.0;
    }
    let scale = (0..D).map(|k| a[k][k].abs()).fold(0.0, f64::max);
    for col in 0..D {
        let p = (col..D)
            .max_by(|&x, &y| m[x][col].abs().total_cmp(&m[y][col].abs()))
            .unwrap_or(col);
        if m[p][col].abs() <= 1e-12 * scale {
            let tr = (0..D).map(|k| a[k][k]).sum::<f64>() / D as f64;
            let mut out = [[0.0; D]; D];
            for (k, row) in out.iter_mut().enumerate() {
                row[k] = if tr != 0.0 { 1.0 / tr } else { 0.0 };
            }
            return out;
        }
        m.swap(col, p);
        inv.swap(col, p);
        let d = m[col][col];
        for k in 0..D {
            m[col][k] /= d;
            inv[col][k] /= d;
        }
        for r in 0..D {
            if r != col {
                let f = m[r][col];
                for k in 0..D {
                    m[r][k] -= f * m[col][k];
                    inv[r][k] -= f * inv[col][k];
                }
            }
        }
    }
    inv
}
