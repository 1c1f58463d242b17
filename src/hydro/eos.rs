//! Equations of state: the pressure and sound speed of a particle from its density and
//! specific internal energy.

use serde::Serialize;

use crate::error::{Error, Result};

/// How pressure follows from density (and internal energy).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum EquationOfState {
    /// P = 0, c = 0: the paper's pressureless flow.
    Pressureless,
    /// Ideal gas, P = (gamma - 1) rho u, c = sqrt(gamma P / rho); u is evolved.
    IdealGas {
        /// The adiabatic index, > 1.
        gamma: f64,
    },
    /// P = c_s^2 rho, c = c_s; u is not evolved.
    Isothermal {
        /// The sound speed, > 0.
        sound_speed: f64,
    },
}

impl EquationOfState {
    /// Checks the parameters: gamma > 1 and finite, c_s > 0 and finite.
    pub fn validate(&self) -> Result<()> {
        match *self {
            EquationOfState::Pressureless => Ok(()),
            EquationOfState::IdealGas { gamma } => {
                if gamma.is_finite() && gamma > 1.0 {
                    Ok(())
                } else {
                    Err(Error::invalid(
                        "gamma",
                        format!("{gamma} must be finite and > 1"),
                    ))
                }
            }
            EquationOfState::Isothermal { sound_speed } => {
                crate::error::check_positive_value("sound speed", sound_speed)
            }
        }
    }

    /// Whether the specific internal energy is evolved (the ideal gas only).
    pub fn evolves_energy(&self) -> bool {
        matches!(self, EquationOfState::IdealGas { .. })
    }

    /// The pressure at density `rho` and specific internal energy `u`.
    #[inline]
    pub fn pressure(&self, rho: f64, u: f64) -> f64 {
        match *self {
            EquationOfState::Pressureless => 0.0,
            EquationOfState::IdealGas { gamma } => (gamma - 1.0) * rho * u,
            EquationOfState::Isothermal { sound_speed } => sound_speed * sound_speed * rho,
        }
    }

    /// The sound speed at density `rho` and specific internal energy `u` (u >= 0).
    #[inline]
    pub fn sound_speed(&self, rho: f64, u: f64) -> f64 {
        // Neither law here depends on rho at fixed u; the argument keeps the general form.
        let _ = rho;
        match *self {
            EquationOfState::Pressureless => 0.0,
            // c^2 = gamma P / rho = gamma (gamma - 1) u.
            EquationOfState::IdealGas { gamma } => (gamma * (gamma - 1.0) * u.max(0.0)).sqrt(),
            EquationOfState::Isothermal { sound_speed } => sound_speed,
        }
    }

    /// The specific internal energy of pressure `p` at density `rho` (the ideal gas's
    /// u = P / ((gamma - 1) rho); zero for the others, which do not evolve it).
    pub fn internal_energy(&self, rho: f64, p: f64) -> f64 {
        match *self {
            EquationOfState::IdealGas { gamma } => p / ((gamma - 1.0) * rho),
            _ => 0.0,
        }
    }

    /// Checks a set of specific internal energies: finite and non-negative.
    pub fn check_internal_energy(&self, u: &[f64]) -> Result<()> {
        crate::error::check_finite("internal energy", u)?;
        match u.iter().position(|&x| x < 0.0) {
            Some(index) => Err(Error::invalid(
                "internal energy",
                format!("u[{index}] = {} is negative", u[index]),
            )),
            None => Ok(()),
        }
    }
}
