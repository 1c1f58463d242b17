//! The conserved totals of a state: mass, linear and angular momentum, and energy (kinetic,
//! internal and external potential). Summed in index order (deterministic).

use serde::Serialize;

use super::gravity::PointMass;

/// The totals at one time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Totals {
    /// Time.
    pub t: f64,
    /// sum m.
    pub mass: f64,
    /// sum m v (unused axes zero).
    pub momentum: [f64; 3],
    /// sum m (x - x_c) x v about the reference centre (2D: the z component only).
    pub angular_momentum: [f64; 3],
    /// sum m |v|^2 / 2.
    pub kinetic: f64,
    /// sum m u.
    pub internal: f64,
    /// sum m phi(x) of the external gravity.
    pub potential: f64,
    /// kinetic + internal + potential.
    pub energy: f64,
}

impl Totals {
    /// The totals of particles at `x` (N x D) with masses `m`, fluid velocities `v` (N x D),
    /// specific internal energies `u`, angular momentum about `centre`.
    pub fn of<const D: usize>(
        t: f64,
        x: &[f64],
        m: &[f64],
        v: &[f64],
        u: &[f64],
        gravity: Option<&PointMass>,
        centre: &[f64; D],
    ) -> Self {
        let mut tot = Totals {
            t,
            mass: 0.0,
            momentum: [0.0; 3],
            angular_momentum: [0.0; 3],
            kinetic: 0.0,
            internal: 0.0,
            potential: 0.0,
            energy: 0.0,
        };
        for i in 0..m.len() {
            let xi: [f64; D] = std::array::from_fn(|k| x[i * D + k]);
            let vi = &v[i * D..(i + 1) * D];
            tot.mass += m[i];
            let mut v2 = 0.0;
            for k in 0..D {
                tot.momentum[k] += m[i] * vi[k];
                v2 += vi[k] * vi[k];
            }
            let r: [f64; 3] = std::array::from_fn(|k| if k < D { xi[k] - centre[k] } else { 0.0 });
            let w: [f64; 3] = std::array::from_fn(|k| if k < D { vi[k] } else { 0.0 });
            tot.angular_momentum[0] += m[i] * (r[1] * w[2] - r[2] * w[1]);
            tot.angular_momentum[1] += m[i] * (r[2] * w[0] - r[0] * w[2]);
            tot.angular_momentum[2] += m[i] * (r[0] * w[1] - r[1] * w[0]);
            tot.kinetic += 0.5 * m[i] * v2;
            tot.internal += m[i] * u[i];
            if let Some(g) = gravity {
                tot.potential += m[i] * g.potential(&xi);
            }
        }
        tot.energy = tot.kinetic + tot.internal + tot.potential;
        tot
    }
}

/// The largest drifts of a series of totals from its first entry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Drifts {
    /// max |M(t) - M(0)| / M(0).
    pub mass: f64,
    /// max |P(t) - P(0)| (vector norm), over sum m |v| at t = 0 (absolute when that is zero).
    pub momentum: f64,
    /// max |L(t) - L(0)| (vector norm), absolute.
    pub angular_momentum: f64,
    /// max |E(t) - E(0)| / |E(0)| (absolute when E(0) = 0).
    pub energy: f64,
}

impl Drifts {
    /// The drifts of `series` (empty: zeros). `momentum_scale` is sum m |v| at the start.
    pub fn of(series: &[Totals], momentum_scale: f64) -> Self {
        let Some(first) = series.first() else {
            return Drifts::default();
        };
        let norm = |a: [f64; 3], b: [f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        let rel = |d: f64, s: f64| if s != 0.0 { d / s.abs() } else { d };
        let mut out = Drifts::default();
        for s in series {
            out.mass = out.mass.max(rel((s.mass - first.mass).abs(), first.mass));
            out.momentum = out
                .momentum
                .max(rel(norm(s.momentum, first.momentum), momentum_scale));
            out.angular_momentum = out
                .angular_momentum
                .max(norm(s.angular_momentum, first.angular_momentum));
            out.energy = out
                .energy
                .max(rel((s.energy - first.energy).abs(), first.energy));
        }
        out
    }
}
