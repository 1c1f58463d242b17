//! The SPH momentum and energy equations as one pure function of a pair (Monaghan 1992,
//! with the viscosity of [`crate::hydro::viscosity`]):
//!
//! ```text
//! a_i     += -m_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) grad_i W_ij
//! (du/dt)_i +=  m_j (P_i/rho_i^2 + Pi_ij/2) (v_i - v_j) . grad_i W_ij
//! ```
//!
//! The bracket is symmetric in i and j and grad_j W_ji = -grad_i W_ij, so m_i a_i from j and
//! m_j a_j from i cancel: linear momentum is conserved pair by pair.

use super::viscosity::{approach, pi_ij, signal_velocity};

/// What one particle of a pair brings: its fluid velocity, mass, density, pressure, sound
/// speed, viscosity coefficient and Balsara factor (1 without the limiter).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Side<const D: usize> {
    /// Fluid velocity v.
    pub v: [f64; D],
    /// Mass m.
    pub m: f64,
    /// Density rho.
    pub rho: f64,
    /// Pressure P.
    pub p: f64,
    /// Sound speed c.
    pub c: f64,
    /// Viscosity coefficient alpha.
    pub alpha: f64,
    /// Balsara factor f (1 when the limiter is off).
    pub balsara: f64,
}

/// What j does to i.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairTerms<const D: usize> {
    /// The contribution to a_i.
    pub acc: [f64; D],
    /// The contribution to (du/dt)_i.
    pub dudt: f64,
    /// The pair's signal velocity c_i + c_j - beta min(w_ij, 0).
    pub vsig: f64,
}

/// The terms of the pair (i, j): `dx` = x_i - x_j (minimum image), `r` = |dx|, `gw` =
/// grad_i W_ij, `beta` the signal velocity's. alpha_ij = (alpha_i + alpha_j)/2 (f_i + f_j)/2.
#[inline]
pub fn momentum_energy<const D: usize>(
    i: &Side<D>,
    j: &Side<D>,
    dx: &[f64; D],
    r: f64,
    gw: &[f64; D],
    beta: f64,
) -> PairTerms<D> {
    let dv: [f64; D] = std::array::from_fn(|k| i.v[k] - j.v[k]);
    let dv_dx: f64 = (0..D).map(|k| dv[k] * dx[k]).sum();
    let w = approach(dv_dx, r);
    let alpha_ij = 0.25 * (i.alpha + j.alpha) * (i.balsara + j.balsara);
    let visc = pi_ij(alpha_ij, i.c, j.c, w, beta, i.rho, j.rho);
    let pi_term = i.p / (i.rho * i.rho);
    let bracket = pi_term + j.p / (j.rho * j.rho) + visc;
    let dv_gw: f64 = (0..D).map(|k| dv[k] * gw[k]).sum();
    PairTerms {
        acc: std::array::from_fn(|k| -j.m * bracket * gw[k]),
        dudt: j.m * (pi_term + 0.5 * visc) * dv_gw,
        vsig: signal_velocity(i.c, j.c, w, beta),
    }
}
