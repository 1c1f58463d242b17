//! Hopkins' (2015) Keplerian disc, `../shared/DESIGN.md` §3's second ring: surface density 1
//! for 0.5 <= r <= 2 about a softened point mass GM = 1, uniform pressure 1e-6 (isothermal
//! here, c_s^2 = P / Sigma), particles on a square lattice of spacing 4/256, circular
//! velocities, open boundaries. SWIFT's metrics: the relative L1 of the velocity and of the
//! surface density away from the edges.

use crate::error::{check_positive_value, Error, Result};
use crate::geometry::Domain;
use crate::io::snapshot::Snapshot;

use super::sod::InitialState;

/// The disc's parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HopkinsDisc {
    /// The lattice spacing.
    pub spacing: f64,
    /// G times the central mass.
    pub gm: f64,
    /// The Plummer softening of the central mass.
    pub softening: f64,
    /// The inner radius of the disc.
    pub inner: f64,
    /// The outer radius.
    pub outer: f64,
    /// The surface density.
    pub sigma: f64,
    /// The pressure.
    pub pressure: f64,
}

impl Default for HopkinsDisc {
    /// Hopkins' disc: spacing 4/256 (about 48,000 particles), GM = 1, softening 0.05,
    /// Sigma = 1 on 0.5 <= r <= 2, P = 1e-6.
    fn default() -> Self {
        HopkinsDisc {
            spacing: 4.0 / 256.0,
            gm: 1.0,
            softening: 0.05,
            inner: 0.5,
            outer: 2.0,
            sigma: 1.0,
            pressure: 1e-6,
        }
    }
}

/// The annulus the metrics look at: the disc away from its edges, where the summation
/// density of a truncated disc is not its surface density.
pub const DISC_WINDOW: (f64, f64) = (0.7, 1.8);

/// SWIFT's failure thresholds: L1(v) and L1(Sigma).
pub const DISC_FAILURE: (f64, f64) = (0.01, 0.25);

impl HopkinsDisc {
    /// Checks the parameters (positive and finite, inner < outer).
    pub fn validate(&self) -> Result<()> {
        for (what, x) in [
            ("spacing", self.spacing),
            ("GM", self.gm),
            ("softening", self.softening),
            ("inner radius", self.inner),
            ("outer radius", self.outer),
            ("surface density", self.sigma),
            ("pressure", self.pressure),
        ] {
            check_positive_value(what, x)?;
        }
        if self.inner >= self.outer || self.spacing >= self.outer - self.inner {
            return Err(Error::invalid(
                "disc",
                format!(
                    "inner radius {} must lie below the outer {} by more than a spacing {}",
                    self.inner, self.outer, self.spacing
                ),
            ));
        }
        Ok(())
    }

    /// The isothermal sound speed sqrt(P / Sigma).
    pub fn sound_speed(&self) -> f64 {
        (self.pressure / self.sigma).sqrt()
    }

    /// The circular speed at r in the softened potential (the pressure is uniform).
    pub fn circular_speed(&self, r: f64) -> f64 {
        let s2 = r * r + self.softening * self.softening;
        (self.gm * r * r / (s2 * s2.sqrt())).sqrt()
    }

    /// The orbital period at r = 1.
    pub fn period(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.circular_speed(1.0)
    }

    /// The initial state: the cell centres of a square lattice of `spacing` over
    /// [-outer, outer]^2 with inner <= r <= outer, masses Sigma spacing^2, circular velocities;
    /// an open box one outer radius wider on every side.
    pub fn initial_state(&self) -> Result<InitialState<2>> {
        self.validate()?;
        let cells = (2.0 * self.outer / self.spacing).ceil() as usize;
        let origin = -0.5 * cells as f64 * self.spacing;
        let (mut positions, mut v) = (Vec::new(), Vec::new());
        for j in 0..cells {
            for i in 0..cells {
                let x = origin + (i as f64 + 0.5) * self.spacing;
                let y = origin + (j as f64 + 0.5) * self.spacing;
                let r = x.hypot(y);
                if r < self.inner || r > self.outer {
                    continue;
                }
                let vc = self.circular_speed(r);
                positions.extend_from_slice(&[x, y]);
                v.extend_from_slice(&[-vc * y / r, vc * x / r]);
            }
        }
        let n = positions.len() / 2;
        Ok(InitialState {
            domain: Domain::new([4.0 * self.outer; 2], [false; 2])?,
            positions,
            masses: vec![self.sigma * self.spacing * self.spacing; n],
            spacing: self.spacing,
            v,
            u: vec![0.0; n],
        })
    }
}

/// The disc's metrics at one time.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct DiscMetrics {
    /// Mean |v - v_circ(r) e_phi| / v_circ(r) over the particles in [`DISC_WINDOW`].
    pub l1_v: f64,
    /// Mean |Sigma_i - Sigma| / Sigma over the same particles (Sigma_i the summation density).
    pub l1_sigma: f64,
}

/// The metrics of a 2D snapshot of the disc: the one function the run and a reader of its
/// snapshot files both use. No particle in the window gives infinite metrics.
pub fn disc_metrics(setup: &HopkinsDisc, snap: &Snapshot) -> Result<DiscMetrics> {
    if snap.meta.dimension != 2 {
        return Err(Error::invalid("disc snapshot", "must be 2D"));
    }
    let (mut l1_v, mut l1_sigma, mut counted) = (0.0, 0.0, 0usize);
    for i in 0..snap.masses.len() {
        let (x, y) = (snap.positions[2 * i], snap.positions[2 * i + 1]);
        let r = x.hypot(y);
        if !(r > DISC_WINDOW.0 && r < DISC_WINDOW.1) {
            continue;
        }
        let vc = setup.circular_speed(r);
        let (ex, ey) = (-y / r, x / r);
        let dv = (snap.v[2 * i] - vc * ex).hypot(snap.v[2 * i + 1] - vc * ey);
        l1_v += dv / vc;
        l1_sigma += (snap.rho[i] - setup.sigma).abs() / setup.sigma;
        counted += 1;
    }
    if counted == 0 {
        return Ok(DiscMetrics {
            l1_v: f64::INFINITY,
            l1_sigma: f64::INFINITY,
        });
    }
    Ok(DiscMetrics {
        l1_v: l1_v / counted as f64,
        l1_sigma: l1_sigma / counted as f64,
    })
}
