//! The cold Keplerian ring of Cullen & Dehnen (2010), `../shared/DESIGN.md` §3: a point mass
//! GM at the origin, a gas ring of Gaussian surface density about radius R with width sigma,
//! isothermal with a sound speed far below the orbital speed, open boundaries.
//!
//! Particles sit on concentric rings of one spacing Delta (radial and azimuthal), the surface
//! density set by the masses (DESIGN's equal-spacing start, so one h serves the ring), between
//! R - 3 sigma and R + 3 sigma; velocities are circular with the pressure correction.

use crate::error::{Error, Result};
use crate::geometry::Domain;
use crate::io::snapshot::Snapshot;

use super::sod::InitialState;

/// The ring's parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RingSetup {
    /// The target particle count (the spacing is chosen to give about this many).
    pub n: usize,
    /// G times the central mass.
    pub gm: f64,
    /// The Plummer softening of the central mass.
    pub softening: f64,
    /// The ring's radius R.
    pub radius: f64,
    /// The Gaussian width sigma of the surface density.
    pub width: f64,
    /// The surface density at R.
    pub sigma0: f64,
    /// The isothermal sound speed.
    pub sound_speed: f64,
}

impl Default for RingSetup {
    /// Cullen & Dehnen's ring: N = 9745, GM = 1000, R = 10, sigma = 2.5, c_s = 0.01,
    /// softening 0.1.
    fn default() -> Self {
        RingSetup {
            n: 9745,
            gm: 1000.0,
            softening: 0.1,
            radius: 10.0,
            width: 2.5,
            sigma0: 1.0,
            sound_speed: 0.01,
        }
    }
}

/// The annulus the metrics look at, R - 2 < r < R + 2 for the default ring.
pub const RING_WINDOW: (f64, f64) = (8.0, 12.0);

/// The radius inside which mass counts as accreted.
pub const RING_ACCRETION_RADIUS: f64 = 1.0;

impl RingSetup {
    /// Checks the parameters (all positive and finite, the ring inside out of the softening).
    pub fn validate(&self) -> Result<()> {
        let named = [
            ("GM", self.gm),
            ("softening", self.softening),
            ("ring radius", self.radius),
            ("ring width", self.width),
            ("surface density", self.sigma0),
            ("sound speed", self.sound_speed),
        ];
        for (what, x) in named {
            crate::error::check_positive_value(what, x)?;
        }
        if self.n < 16 {
            return Err(Error::invalid("n", format!("{} (at least 16)", self.n)));
        }
        if self.inner() <= 0.0 {
            return Err(Error::invalid(
                "ring width",
                format!("{} reaches the centre (3 sigma < R needed)", self.width),
            ));
        }
        Ok(())
    }

    /// The inner radius of the particle distribution, R - 3 sigma.
    pub fn inner(&self) -> f64 {
        self.radius - 3.0 * self.width
    }

    /// The outer radius, R + 3 sigma.
    pub fn outer(&self) -> f64 {
        self.radius + 3.0 * self.width
    }

    /// The surface density at radius r.
    pub fn surface_density(&self, r: f64) -> f64 {
        let z = (r - self.radius) / self.width;
        self.sigma0 * (-0.5 * z * z).exp()
    }

    /// The circular speed at r: v^2 = r |g(r)| + (r / Sigma) dP/dr with P = c_s^2 Sigma.
    pub fn circular_speed(&self, r: f64) -> f64 {
        let s2 = r * r + self.softening * self.softening;
        let gravity = self.gm * r * r / (s2 * s2.sqrt());
        let pressure = -self.sound_speed.powi(2) * r * (r - self.radius) / self.width.powi(2);
        (gravity + pressure).max(0.0).sqrt()
    }

    /// The orbital period at R.
    pub fn period(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.radius / self.circular_speed(self.radius)
    }

    /// The initial state: rings at r_k = inner + (k + 1/2) Delta, each of round(2 pi r_k /
    /// Delta) particles equally spaced in angle (every other ring turned by half a spacing),
    /// each ring's mass Sigma(r_k) 2 pi r_k Delta; Delta gives about `n` particles. The box is
    /// open, centred on the origin, four widths wider than the ring on every side.
    pub fn initial_state(&self) -> Result<InitialState<2>> {
        self.validate()?;
        let (r0, r1) = (self.inner(), self.outer());
        let tau = 2.0 * std::f64::consts::PI;
        let spacing = (0.5 * tau * (r1 * r1 - r0 * r0) / self.n as f64).sqrt();
        let rings = ((r1 - r0) / spacing).round().max(1.0) as usize;
        let dr = (r1 - r0) / rings as f64;
        let (mut positions, mut masses, mut v) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..rings {
            let r = r0 + (k as f64 + 0.5) * dr;
            let count = ((tau * r / spacing).round() as usize).max(3);
            let mass = self.surface_density(r) * tau * r * dr / count as f64;
            let vc = self.circular_speed(r);
            let offset = if k % 2 == 1 { 0.5 } else { 0.0 };
            for j in 0..count {
                let phi = tau * (j as f64 + offset) / count as f64;
                let (s, c) = phi.sin_cos();
                positions.extend_from_slice(&[r * c, r * s]);
                masses.push(mass);
                v.extend_from_slice(&[-vc * s, vc * c]);
            }
        }
        let n = masses.len();
        let half = r1 + 4.0 * self.width;
        Ok(InitialState {
            domain: Domain::new([2.0 * half; 2], [false; 2])?,
            positions,
            masses,
            spacing,
            v,
            u: vec![0.0; n],
        })
    }
}

/// The ring's metrics at one time (DESIGN §3), from a snapshot.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct RingMetrics {
    /// Mean |v_phi - v_circ(r)| / v_circ(r) over the particles with 8 < r < 12.
    pub l1_vphi_rel: f64,
    /// The fraction of the mass inside 8 < r < 12 at the start that lies outside it now.
    pub mass_outside: f64,
    /// The fraction of the total mass inside r < 1.
    pub accreted: f64,
}

/// The metrics of the snapshot `now` against the start's positions `initial` (N x 2, the
/// same particles, matched by index): the one function the run and a reader of its snapshot
/// files both use.
pub fn ring_metrics(setup: &RingSetup, initial: &[f64], now: &Snapshot) -> Result<RingMetrics> {
    let n = now.masses.len();
    if initial.len() != 2 * n || now.meta.dimension != 2 {
        return Err(Error::invalid(
            "ring snapshots",
            "a 2D snapshot and the start's positions of the same particles",
        ));
    }
    let radius = |p: &[f64], i: usize| p[2 * i].hypot(p[2 * i + 1]);
    let inside = |r: f64| r > RING_WINDOW.0 && r < RING_WINDOW.1;
    let (mut l1, mut counted) = (0.0, 0usize);
    let (mut m_in0, mut m_left, mut m_total, mut m_acc) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let (m, r) = (now.masses[i], radius(&now.positions, i));
        m_total += m;
        if r < RING_ACCRETION_RADIUS {
            m_acc += m;
        }
        if inside(radius(initial, i)) {
            m_in0 += m;
            if !inside(r) {
                m_left += m;
            }
        }
        if inside(r) {
            let (x, y) = (now.positions[2 * i], now.positions[2 * i + 1]);
            let vphi = (x * now.v[2 * i + 1] - y * now.v[2 * i]) / r;
            let vc = setup.circular_speed(r);
            l1 += (vphi - vc).abs() / vc;
            counted += 1;
        }
    }
    Ok(RingMetrics {
        l1_vphi_rel: if counted > 0 {
            l1 / counted as f64
        } else {
            f64::INFINITY
        },
        mass_outside: if m_in0 > 0.0 { m_left / m_in0 } else { 0.0 },
        accreted: if m_total > 0.0 { m_acc / m_total } else { 0.0 },
    })
}
