//! The loops over pairs: the fast one over the configuration's neighbour lists (rows in
//! parallel, each summed in its list's ascending order, so deterministic), and the plain
//! O(N^2) reference beside it. Both call [`momentum_energy`] on the same pairs in the same
//! order, so they agree bit for bit.

use super::pair::{momentum_energy, PairTerms, Side};
use crate::configuration::Configuration;
use crate::geometry::Domain;
use crate::gradient::{Differences, GradientKind, Moments};
use crate::kernel::Kernel;
use crate::neighbours::interacts;
use crate::par::for_each_row;

/// The per-particle fields the pair function reads (all of length N, `v` N x D).
#[derive(Clone, Copy, Debug)]
pub struct HydroFields<'a> {
    /// Fluid velocities, N x D.
    pub v: &'a [f64],
    /// Densities.
    pub rho: &'a [f64],
    /// Pressures.
    pub p: &'a [f64],
    /// Sound speeds.
    pub c: &'a [f64],
    /// Viscosity coefficients.
    pub alpha: &'a [f64],
    /// Balsara factors (ones when the limiter is off).
    pub balsara: &'a [f64],
}

impl HydroFields<'_> {
    #[inline]
    fn side<const D: usize>(&self, i: usize, m: f64) -> Side<D> {
        Side {
            v: std::array::from_fn(|k| self.v[i * D + k]),
            m,
            rho: self.rho[i],
            p: self.p[i],
            c: self.c[i],
            alpha: self.alpha[i],
            balsara: self.balsara[i],
        }
    }
}

/// The width of a row of the forces' output: a_i (D entries), (du/dt)_i, max_j v_sig,ij.
pub const fn row_width(d: usize) -> usize {
    d + 2
}

/// grad_i W_ij, symmetrised over the two smoothing lengths.
#[inline]
fn pair_gradient<const D: usize>(kernel: &Kernel, dx: &[f64; D], hi: f64, hj: f64) -> [f64; D] {
    if hi == hj {
        kernel.gradient(dx, hi)
    } else {
        let (a, b) = (kernel.gradient(dx, hi), kernel.gradient(dx, hj));
        std::array::from_fn(|k| 0.5 * (a[k] + b[k]))
    }
}

/// Adds one pair's terms to a row (a_i, du_i, vsig_i).
#[inline]
fn accumulate<const D: usize>(row: &mut [f64], t: &PairTerms<D>) {
    for k in 0..D {
        row[k] += t.acc[k];
    }
    row[D] += t.dudt;
    row[D + 1] = row[D + 1].max(t.vsig);
}

/// The hydrodynamic accelerations, energy rates and signal velocities of every particle
/// over the configuration's neighbour lists: `out` is N rows of [`row_width`]`(D)` entries
/// (overwritten). A particle without neighbours gets zeros and the signal velocity 2 c_i.
pub fn hydro_forces<const D: usize>(
    config: &Configuration<D>,
    fields: &HydroFields<'_>,
    beta: f64,
    out: &mut [f64],
) {
    force_pass::<D, false>(config, fields, &[], GradientKind::default(), beta, out);
}

/// The width of a row of [`hydro_forces_with_gradients`]: the [`row_width`] entries, then
/// (grad v)_i (D x D, `d v_l / d x_k` at `l * D + k`), then (grad u)_i (D).
pub const fn gradient_row_width(d: usize) -> usize {
    row_width(d) + d * d + d
}

/// [`hydro_forces`] with the gradients of v and of `u` (the estimate `kind` of
/// [`crate::gradient::field_gradient`]) summed on the same pairs in the same pass: `out` is N
/// rows of [`gradient_row_width`]`(D)` entries, each the same bits as the two separate loops.
pub fn hydro_forces_with_gradients<const D: usize>(
    config: &Configuration<D>,
    fields: &HydroFields<'_>,
    u: &[f64],
    kind: GradientKind,
    beta: f64,
    out: &mut [f64],
) {
    force_pass::<D, true>(config, fields, u, kind, beta, out);
}

/// The pass over the neighbour lists, with the gradients when `GRAD` (rows of
/// [`gradient_row_width`], else of [`row_width`]).
fn force_pass<const D: usize, const GRAD: bool>(
    config: &Configuration<D>,
    fields: &HydroFields<'_>,
    u: &[f64],
    kind: GradientKind,
    beta: f64,
    out: &mut [f64],
) {
    let pos = config.particles().positions();
    let m = config.particles().masses();
    let h = config.particles().h();
    let kernel = config.kernel();
    let domain = config.domain();
    let list = config.neighbours();
    let v = fields.v;
    let width = if GRAD {
        gradient_row_width(D)
    } else {
        row_width(D)
    };
    for_each_row(config.par(), out, width, |i, row| {
        let (forces, grads) = row.split_at_mut(row_width(D));
        forces.fill(0.0);
        forces[D + 1] = 2.0 * fields.c[i];
        let si = fields.side::<D>(i, m[i]);
        let (mut gv, mut gu) = (
            Differences::<D, D>::default(),
            Differences::<D, 1>::default(),
        );
        let mut mom = Moments::<D>::default();
        for &j in list.row(i) {
            let j = j as usize;
            if j == i {
                continue;
            }
            let dx = domain.min_image(&pos[i], &pos[j]);
            let r = dx.iter().map(|a| a * a).sum::<f64>().sqrt();
            let gw = pair_gradient(kernel, &dx, h[i], h[j]);
            let t = momentum_energy(&si, &fields.side::<D>(j, m[j]), &dx, r, &gw, beta);
            accumulate(forces, &t);
            if GRAD {
                gv.add(m[j], |l| v[j * D + l] - v[i * D + l], &gw);
                gu.add(m[j], |_| u[j] - u[i], &gw);
                mom.add(m[j], &dx, &gw);
            }
        }
        if GRAD {
            let norm = mom.normaliser(kind);
            let (grad_v, grad_u) = grads.split_at_mut(D * D);
            gv.finish(&norm, grad_v);
            gu.finish(&norm, grad_u);
        }
    });
}

/// [`hydro_forces`] by the plain loop: every pair tested by minimum image, one thread.
#[allow(clippy::too_many_arguments)]
pub fn hydro_forces_reference<const D: usize>(
    positions: &[[f64; D]],
    masses: &[f64],
    h: &[f64],
    domain: &Domain<D>,
    kernel: &Kernel,
    fields: &HydroFields<'_>,
    beta: f64,
    out: &mut [f64],
) {
    let w = row_width(D);
    for i in 0..positions.len() {
        let row = &mut out[i * w..(i + 1) * w];
        row.fill(0.0);
        row[D + 1] = 2.0 * fields.c[i];
        let si = fields.side::<D>(i, masses[i]);
        for j in 0..positions.len() {
            let r2 = domain.distance_sq(&positions[i], &positions[j]);
            if j == i || !interacts(r2, kernel.support_over_h(), h[i], h[j]) {
                continue;
            }
            let dx = domain.min_image(&positions[i], &positions[j]);
            let r = dx.iter().map(|a| a * a).sum::<f64>().sqrt();
            let gw = pair_gradient(kernel, &dx, h[i], h[j]);
            let t = momentum_energy(&si, &fields.side::<D>(j, masses[j]), &dx, r, &gw, beta);
            accumulate(row, &t);
        }
    }
}
