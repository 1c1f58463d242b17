//! McNally et al.'s (2012) smooth Kelvin–Helmholtz set-up, `../shared/DESIGN.md` §3: the
//! periodic unit box, a dense (rho = 2) band 0.25 < y < 0.75 moving at v_x = -0.5 through a
//! light (rho = 1) medium at +0.5, joined by exponential ramps of width 0.025, P = 2.5, seeded
//! with v_y = 0.01 sin(4 pi x); and the mode amplitude M of the paper's diagnostic.

use crate::error::{Error, Result};
use crate::geometry::Domain;
use crate::io::snapshot::Snapshot;

use super::sod::InitialState;

/// The set-up's parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct KhSetup {
    /// Particles along each axis of the lattice (N = n^2).
    pub n_side: usize,
    /// The adiabatic index.
    pub gamma: f64,
    /// The amplitude of the seed v_y = amplitude sin(4 pi x) (0: unperturbed).
    pub seed: f64,
}

impl Default for KhSetup {
    /// 128^2 particles, gamma = 5/3, seed 0.01.
    fn default() -> Self {
        KhSetup {
            n_side: 128,
            gamma: 5.0 / 3.0,
            seed: 0.01,
        }
    }
}

/// The outer and inner densities and velocities, the ramp width and the pressure.
pub const KH_RHO: (f64, f64) = (1.0, 2.0);
/// v_x outside and inside the band.
pub const KH_VX: (f64, f64) = (0.5, -0.5);
/// The ramps' width L.
pub const KH_RAMP: f64 = 0.025;
/// The uniform pressure.
pub const KH_PRESSURE: f64 = 2.5;

/// McNally's piecewise profile of a quantity worth `outer` outside the band and `inner` in it.
pub fn kh_profile(y: f64, outer: f64, inner: f64) -> f64 {
    let m = 0.5 * (outer - inner);
    let l = KH_RAMP;
    if y < 0.25 {
        outer - m * ((y - 0.25) / l).exp()
    } else if y < 0.5 {
        inner + m * ((0.25 - y) / l).exp()
    } else if y < 0.75 {
        inner + m * ((y - 0.75) / l).exp()
    } else {
        outer - m * ((0.75 - y) / l).exp()
    }
}

impl KhSetup {
    /// The initial state on an n x n lattice of the unit box, densities by masses.
    pub fn initial_state(&self) -> Result<InitialState<2>> {
        if self.n_side < 8 {
            return Err(Error::invalid(
                "n",
                format!("{} per side (at least 8)", self.n_side),
            ));
        }
        if !(self.gamma.is_finite() && self.gamma > 1.0) {
            return Err(Error::invalid(
                "gamma",
                format!("{} must be finite and > 1", self.gamma),
            ));
        }
        if !self.seed.is_finite() {
            return Err(Error::invalid("seed amplitude", format!("{}", self.seed)));
        }
        let n = self.n_side;
        let dx = 1.0 / n as f64;
        let tau = 2.0 * std::f64::consts::PI;
        let (mut positions, mut masses, mut v, mut u) = (
            Vec::with_capacity(2 * n * n),
            Vec::with_capacity(n * n),
            Vec::with_capacity(2 * n * n),
            Vec::with_capacity(n * n),
        );
        for j in 0..n {
            for i in 0..n {
                let (x, y) = ((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx);
                let rho = kh_profile(y, KH_RHO.0, KH_RHO.1);
                positions.extend_from_slice(&[x, y]);
                masses.push(rho * dx * dx);
                v.extend_from_slice(&[
                    kh_profile(y, KH_VX.0, KH_VX.1),
                    self.seed * (2.0 * tau * x).sin(),
                ]);
                u.push(KH_PRESSURE / ((self.gamma - 1.0) * rho));
            }
        }
        Ok(InitialState {
            domain: Domain::periodic_unit(),
            positions,
            masses,
            spacing: dx,
            v,
            u,
        })
    }
}

/// McNally's mode amplitude of a 2D snapshot:
/// M = 2 sqrt[(sum s_i V_i / sum d_i V_i)^2 + (sum c_i V_i / sum d_i V_i)^2], V_i = m_i / rho_i,
/// s_i = v_y sin(4 pi x) e_i, c_i = v_y cos(4 pi x) e_i, d_i = e_i, e_i = exp(-4 pi |y - 0.25|)
/// below y = 0.5 and exp(-4 pi |(1 - y) - 0.25|) above. The one function the run and a reader
/// of its snapshot files use.
pub fn kh_amplitude(snap: &Snapshot) -> Result<f64> {
    let n = snap.masses.len();
    if snap.meta.dimension != 2 || snap.positions.len() != 2 * n || snap.rho.len() != n {
        return Err(Error::invalid("snapshot", "a 2D snapshot with densities"));
    }
    let k = 4.0 * std::f64::consts::PI;
    let (mut s, mut c, mut d) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (x, y) = (snap.positions[2 * i], snap.positions[2 * i + 1]);
        let e = if y < 0.5 {
            (-k * (y - 0.25).abs()).exp()
        } else {
            (-k * ((1.0 - y) - 0.25).abs()).exp()
        };
        let vol = snap.masses[i] / snap.rho[i];
        let vy = snap.v[2 * i + 1];
        let (sn, cs) = (k * x).sin_cos();
        s += vy * sn * e * vol;
        c += vy * cs * e * vol;
        d += e * vol;
    }
    Ok(2.0 * ((s / d).powi(2) + (c / d).powi(2)).sqrt())
}
