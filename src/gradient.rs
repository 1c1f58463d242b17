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
        let mut num = [[0.0; D]; W];
        let mut mom = [[0.0; D]; D];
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
            for l in 0..W {
                let df = f[j * W + l] - f[i * W + l];
                for k in 0..D {
                    num[l][k] += m[j] * df * gw[k];
                }
            }
            for l in 0..D {
                for k in 0..D {
                    // (x_j - x_i)_l = -dx_l.
                    mom[l][k] -= m[j] * dx[l] * gw[k];
                }
            }
        }
        // For a linear field f = B x, f_j - f_i = -B dx, so num = B mom: B = num mom^-1.
        match kind {
            GradientKind::Normalised => {
                let tr: f64 = (0..D).map(|k| mom[k][k]).sum::<f64>() / D as f64;
                for l in 0..W {
                    for k in 0..D {
                        g[l * D + k] = num[l][k] / tr;
                    }
                }
            }
            GradientKind::Corrected => {
                let inv = invert(&mom);
                for l in 0..W {
                    for k in 0..D {
                        g[l * D + k] = (0..D).map(|a| num[l][a] * inv[a][k]).sum();
                    }
                }
            }
        }
    });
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
