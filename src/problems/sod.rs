//! The Sod shock tube of `../shared/DESIGN.md` §3: box [0, 2] x [0, L]^(D-1), periodic on every
//! axis, a lattice of spacing Delta = 2 / n_x, left state (rho, v_x, P) = (1, 0, 1) for
//! x < 1 and right state (0.125, 0, 0.1), densities set by masses rho Delta^D.

use crate::error::{Error, Result};
use crate::geometry::Domain;

/// The shock tube's geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SodSetup {
    /// Particles along x.
    pub nx: usize,
    /// Particles along each transverse axis.
    pub ny: usize,
    /// The adiabatic index.
    pub gamma: f64,
    /// Width of a logistic ramp joining the states at both interfaces, in units of the spacing
    /// (0: the sharp discontinuity of DESIGN §3).
    pub smooth: f64,
}

/// The left and right states (rho, v_x, P).
pub const SOD_LEFT: (f64, f64, f64) = (1.0, 0.0, 1.0);
/// The right state.
pub const SOD_RIGHT: (f64, f64, f64) = (0.125, 0.0, 0.1);

/// A hydrodynamic initial state: box, positions (N x D), masses, spacing, fluid velocities
/// (N x D), specific internal energies.
#[derive(Clone, Debug)]
pub struct InitialState<const D: usize> {
    /// The box.
    pub domain: Domain<D>,
    /// Positions, N x D.
    pub positions: Vec<f64>,
    /// Masses.
    pub masses: Vec<f64>,
    /// The mean particle spacing.
    pub spacing: f64,
    /// Fluid velocities, N x D.
    pub v: Vec<f64>,
    /// Specific internal energies.
    pub u: Vec<f64>,
}

/// (rho, P) at x: the left state on (0, 1), the right one on (1, 2), joined at x = 1 and at the
/// periodic interface x = 0 = 2 by logistic ramps of width `width` (sharp when 0).
fn state_at(x: f64, width: f64) -> (f64, f64) {
    let (l, r) = (SOD_LEFT, SOD_RIGHT);
    if width == 0.0 {
        return if x < 1.0 { (l.0, l.2) } else { (r.0, r.2) };
    }
    // Weight of the left state: near 1 inside (0, 1), falling across x = 1 and x = 0 (= 2).
    let f = |d: f64| 1.0 / (1.0 + (d / width).exp());
    let wl = f(x - 1.0) - f(x) + 1.0 - f(x - 2.0);
    (r.0 + (l.0 - r.0) * wl, r.2 + (l.2 - r.2) * wl)
}

/// The shock tube's initial state.
pub fn sod<const D: usize>(setup: &SodSetup) -> Result<InitialState<D>> {
    if setup.nx < 4 || !setup.nx.is_multiple_of(2) {
        return Err(Error::invalid(
            "nx",
            format!("{} (an even count >= 4)", setup.nx),
        ));
    }
    if setup.ny == 0 {
        return Err(Error::invalid("ny", "at least 1"));
    }
    if !(setup.gamma.is_finite() && setup.gamma > 1.0) {
        return Err(Error::invalid(
            "gamma",
            format!("{} must be finite and > 1", setup.gamma),
        ));
    }
    if !(setup.smooth.is_finite() && setup.smooth >= 0.0) {
        return Err(Error::invalid(
            "smooth",
            format!("{} must be finite and >= 0", setup.smooth),
        ));
    }
    let dx = 2.0 / setup.nx as f64;
    let width = setup.smooth * dx;
    let lengths: [f64; D] =
        std::array::from_fn(|k| if k == 0 { 2.0 } else { setup.ny as f64 * dx });
    let domain = Domain::new(lengths, [true; D])?;
    let cross = setup.ny.pow(D as u32 - 1);
    let n = setup.nx * cross;
    let (mut positions, mut masses, mut u) = (
        Vec::with_capacity(n * D),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for c in 0..cross {
        for i in 0..setup.nx {
            let x = (i as f64 + 0.5) * dx;
            positions.push(x);
            let mut rest = c;
            for _ in 1..D {
                positions.push(((rest % setup.ny) as f64 + 0.5) * dx);
                rest /= setup.ny;
            }
            let (rho, p) = state_at(x, width);
            masses.push(rho * dx.powi(D as i32));
            u.push(p / ((setup.gamma - 1.0) * rho));
        }
    }
    Ok(InitialState {
        domain,
        positions,
        masses,
        spacing: dx,
        v: vec![0.0; n * D],
        u,
    })
}
