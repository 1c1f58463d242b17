//! The physics options of a hydrodynamic run ([`HydroOptions`]), which both schemes share.

use serde::Serialize;

use super::eos::EquationOfState;
use super::gravity::PointMass;
use super::viscosity::ViscosityOptions;
use crate::error::{check_positive_value, Error, Result};
use crate::gradient::GradientKind;

/// The physics of a hydrodynamic run (both schemes share it).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HydroOptions {
    /// The equation of state.
    pub eos: EquationOfState,
    /// The artificial viscosity.
    pub viscosity: ViscosityOptions,
    /// External gravity, if any.
    pub gravity: Option<PointMass>,
    /// The gradient estimate of the switches and of the advection terms.
    #[serde(serialize_with = "crate::named::serialize_name")]
    pub gradient: GradientKind,
    /// The Courant number C of dt = C h / max v_sig, in (0, 1].
    pub courant: f64,
    /// C_a of dt <= C_a sqrt(h / |a|).
    pub accel_factor: f64,
}

impl Default for HydroOptions {
    /// An ideal gas with gamma = 5/3, constant alpha = 1, no gravity, C = 0.3, C_a = 0.3.
    fn default() -> Self {
        HydroOptions {
            eos: EquationOfState::IdealGas { gamma: 5.0 / 3.0 },
            viscosity: ViscosityOptions::default(),
            gravity: None,
            gradient: GradientKind::Corrected,
            courant: 0.3,
            accel_factor: 0.3,
        }
    }
}

impl HydroOptions {
    /// Checks every parameter (equation of state, viscosity, gravity, Courant number in
    /// (0, 1], C_a > 0).
    pub fn validate(&self) -> Result<()> {
        self.eos.validate()?;
        self.viscosity.validate()?;
        if let Some(g) = &self.gravity {
            g.validate()?;
        }
        if !(self.courant.is_finite() && self.courant > 0.0 && self.courant <= 1.0) {
            return Err(Error::invalid(
                "courant",
                format!("{} must lie in (0, 1]", self.courant),
            ));
        }
        check_positive_value("acceleration factor", self.accel_factor)
    }
}

/// The point mass of `opts` when it has a sink.
pub(crate) fn sink_of(opts: &HydroOptions) -> Option<PointMass> {
    opts.gravity.filter(|g| g.sink_radius > 0.0)
}
