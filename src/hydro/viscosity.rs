//! Artificial viscosity: Monaghan's (1997) signal-velocity form, the Balsara (1995) shear
//! limiter, and the switches that evolve a per-particle alpha (Morris & Monaghan 1997;
//! Cullen & Dehnen 2010). Pure functions of a pair or a particle; the loops are in
//! [`crate::hydro::forces`].

use serde::Serialize;

use crate::error::{Error, Result};

crate::named_enum! {
    /// How the viscosity coefficient alpha is set.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
    pub enum ViscositySwitch("viscosity") {
        /// alpha constant in time and space.
        #[default]
        Constant = "constant",
        /// Constant alpha times the Balsara factor.
        Balsara = "balsara",
        /// Morris & Monaghan (1997): d alpha/dt = -(alpha - alpha_min)/tau + max(-div v, 0)(alpha_max - alpha).
        MorrisMonaghan = "morris-monaghan",
        /// Cullen & Dehnen (2010): alpha raised towards a local target driven by the rate of
        /// compression d(div v)/dt, limited in shear, decaying on tau.
        CullenDehnen = "cullen-dehnen",
    }
}

/// The viscosity's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ViscosityOptions {
    /// The switch.
    #[serde(serialize_with = "crate::named::serialize_name")]
    pub switch: ViscositySwitch,
    /// alpha of the constant and Balsara forms, the initial alpha of the evolving switches;
    /// 0 switches the viscosity off.
    pub alpha: f64,
    /// beta of the signal velocity v_sig = c_i + c_j - beta w_ij.
    pub beta: f64,
    /// The floor of an evolving alpha.
    pub alpha_min: f64,
    /// The ceiling of an evolving alpha.
    pub alpha_max: f64,
    /// The decay constant l of tau = h / (l v): Morris & Monaghan's 0.2 on c, Cullen &
    /// Dehnen's 2 * 0.05 on v_sig (set by [`ViscosityOptions::for_switch`]).
    pub decay: f64,
}

impl Default for ViscosityOptions {
    /// Constant alpha = 1, beta = 3 (Monaghan 1997).
    fn default() -> Self {
        ViscosityOptions::for_switch(ViscositySwitch::Constant)
    }
}

impl ViscosityOptions {
    /// The usual parameters of a switch: constant and Balsara alpha = 1; Morris & Monaghan
    /// alpha in [0.1, 1] with l = 0.2; Cullen & Dehnen alpha in [0, 1.5] with l = 0.1.
    pub fn for_switch(switch: ViscositySwitch) -> Self {
        let (alpha, alpha_min, alpha_max, decay) = match switch {
            ViscositySwitch::Constant | ViscositySwitch::Balsara => (1.0, 0.0, 1.0, 0.0),
            ViscositySwitch::MorrisMonaghan => (0.1, 0.1, 1.0, 0.2),
            ViscositySwitch::CullenDehnen => (0.0, 0.0, 1.5, 0.1),
        };
        ViscosityOptions {
            switch,
            alpha,
            beta: 3.0,
            alpha_min,
            alpha_max,
            decay,
        }
    }

    /// No viscosity (alpha = 0).
    pub fn off() -> Self {
        ViscosityOptions {
            alpha: 0.0,
            ..Self::default()
        }
    }

    /// Checks the parameters: finite, alpha, beta, alpha_min >= 0, alpha_min <= alpha_max,
    /// and a positive decay for the evolving switches.
    pub fn validate(&self) -> Result<()> {
        let nonneg = |name: &'static str, x: f64| {
            if x.is_finite() && x >= 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(name, format!("{x} must be finite and >= 0")))
            }
        };
        nonneg("alpha", self.alpha)?;
        nonneg("beta", self.beta)?;
        nonneg("alpha-min", self.alpha_min)?;
        nonneg("alpha-max", self.alpha_max)?;
        if self.alpha_min > self.alpha_max {
            return Err(Error::invalid(
                "alpha-min",
                format!("{} exceeds alpha-max {}", self.alpha_min, self.alpha_max),
            ));
        }
        if self.evolves() {
            crate::error::check_positive_value("viscosity decay", self.decay)?;
        }
        Ok(())
    }

    /// Whether alpha is a per-particle variable of the state.
    pub fn evolves(&self) -> bool {
        matches!(
            self.switch,
            ViscositySwitch::MorrisMonaghan | ViscositySwitch::CullenDehnen
        )
    }

    /// Whether the pair coefficient carries the Balsara factor.
    pub fn uses_balsara(&self) -> bool {
        matches!(
            self.switch,
            ViscositySwitch::Balsara | ViscositySwitch::MorrisMonaghan
        )
    }
}

/// The approach speed w_ij = (v_i - v_j) . (x_i - x_j) / |x_i - x_j| (negative when the
/// pair approaches); `dv . dx` and `r` as given.
#[inline]
pub fn approach(dv_dot_dx: f64, r: f64) -> f64 {
    if r > 0.0 {
        dv_dot_dx / r
    } else {
        0.0
    }
}

/// The pair's signal velocity v_sig = c_i + c_j - beta min(w_ij, 0).
#[inline]
pub fn signal_velocity(ci: f64, cj: f64, w: f64, beta: f64) -> f64 {
    ci + cj - beta * w.min(0.0)
}

/// Monaghan's (1997) Pi_ij = -alpha_ij v_sig w_ij / rho_bar for an approaching pair (w < 0),
/// zero for a receding one.
#[inline]
pub fn pi_ij(alpha_ij: f64, ci: f64, cj: f64, w: f64, beta: f64, rho_i: f64, rho_j: f64) -> f64 {
    if w < 0.0 && alpha_ij != 0.0 {
        let vsig = signal_velocity(ci, cj, w, beta);
        -alpha_ij * vsig * w / (0.5 * (rho_i + rho_j))
    } else {
        0.0
    }
}

/// Balsara's factor |div v| / (|div v| + |curl v| + 1e-4 c / h): ~1 in compression, ~0 in
/// shear. `curl` is the magnitude of the curl. Zero for a fluid at rest with c = 0.
#[inline]
pub fn balsara(div: f64, curl: f64, c: f64, h: f64) -> f64 {
    let d = div.abs();
    let den = d + curl + 1e-4 * c / h;
    if den > 0.0 {
        d / den
    } else {
        0.0
    }
}

/// div v and |curl v| from a velocity gradient `g[l * D + k] = d v_l / d x_k`.
#[inline]
pub fn div_curl<const D: usize>(g: &[f64]) -> (f64, f64) {
    let div = (0..D).map(|k| g[k * D + k]).sum();
    let curl = match D {
        2 => (g[D] - g[1]).abs(),
        3 => {
            let c = [g[7] - g[5], g[2] - g[6], g[3] - g[1]];
            (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()
        }
        _ => 0.0,
    };
    (div, curl)
}

/// Morris & Monaghan's rate d alpha/dt = -(alpha - alpha_min) / tau + max(-div v, 0)
/// (alpha_max - alpha), tau = h / (l c).
#[inline]
pub fn morris_monaghan_rate(opts: &ViscosityOptions, alpha: f64, div: f64, c: f64, h: f64) -> f64 {
    let decay = opts.decay * c / h;
    -(alpha - opts.alpha_min) * decay + (-div).max(0.0) * (opts.alpha_max - alpha)
}

/// Cullen & Dehnen's local target alpha_loc = alpha_max h^2 A / (h^2 A + v_sig^2), with
/// A = xi max(-d(div v)/dt, 0) and the shear limiter xi = |2 (1 - R)^4 div v|^2 /
/// (|2 (1 - R)^4 div v|^2 + S:S) (R, the neighbours' mean sign of div v; S, the traceless
/// symmetric shear).
#[inline]
pub fn cullen_dehnen_target(
    opts: &ViscosityOptions,
    ddiv_dt: f64,
    div: f64,
    r_sign: f64,
    shear2: f64,
    vsig: f64,
    h: f64,
) -> f64 {
    let q = 2.0 * (1.0 - r_sign).powi(4) * div;
    let q2 = q * q;
    let xi = if q2 + shear2 > 0.0 {
        q2 / (q2 + shear2)
    } else {
        0.0
    };
    let a = xi * (-ddiv_dt).max(0.0);
    let h2a = h * h * a;
    if h2a + vsig * vsig > 0.0 {
        opts.alpha_max * h2a / (h2a + vsig * vsig)
    } else {
        0.0
    }
}

/// Cullen & Dehnen's alpha as a rate: towards alpha_loc on the signal crossing time h /
/// v_sig when below it (their instant raise, made an ODE the integrators can take at a
/// Courant number below 1), decaying to it on tau = h / (l v_sig) when above.
#[inline]
pub fn cullen_dehnen_rate(
    opts: &ViscosityOptions,
    alpha: f64,
    target: f64,
    vsig: f64,
    h: f64,
) -> f64 {
    let target = target.max(opts.alpha_min);
    if alpha < target {
        (target - alpha) * vsig / h
    } else {
        (target - alpha) * opts.decay * vsig / h
    }
}
