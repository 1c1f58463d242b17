//! The exact solution of the Riemann problem for the 1D Euler equations of an ideal gas.
//!
//! Toro, *Riemann Solvers and Numerical Methods for Fluid Dynamics*, ch. 4: the star pressure
//! p* is the root of the pressure function
//!
//! ```text
//!     f(p) = f_L(p) + f_R(p) + (u_R - u_L) = 0,
//! ```
//!
//! found by a safeguarded Newton iteration; the star velocity and densities follow in closed
//! form, and [`RiemannSolution::sample`] evaluates the self-similar solution (rarefaction fans,
//! shocks and the contact) at any (x, t). Used as the reference for shock-tube tests.

use crate::error::{Error, Result};

/// The Newton iteration's cap: it converges in a handful of steps, so hitting it means trouble.
const MAX_ITERATIONS: usize = 100;
/// Relative change in p* at which the iteration stops.
const TOLERANCE: f64 = 1e-14;

/// A primitive state of the 1D Euler equations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State1d {
    /// Density.
    pub rho: f64,
    /// Velocity.
    pub v: f64,
    /// Pressure.
    pub p: f64,
}

impl State1d {
    /// The state with all three fields NaN, for a sample point that is not a number.
    const NAN: State1d = State1d {
        rho: f64::NAN,
        v: f64::NAN,
        p: f64::NAN,
    };

    /// Checks that density and pressure are finite and positive and the velocity finite.
    fn validate(&self, side: Side) -> Result<()> {
        let (rho, v, p) = match side {
            Side::Left => ("left.rho", "left.v", "left.p"),
            Side::Right => ("right.rho", "right.v", "right.p"),
        };
        if !(self.rho.is_finite() && self.rho > 0.0) {
            return Err(Error::invalid(
                rho,
                format!("{} must be finite and positive", self.rho),
            ));
        }
        if !self.v.is_finite() {
            return Err(Error::invalid(v, format!("{} must be finite", self.v)));
        }
        if !(self.p.is_finite() && self.p > 0.0) {
            return Err(Error::invalid(
                p,
                format!("{} must be finite and positive", self.p),
            ));
        }
        Ok(())
    }
}

/// Which side of the contact a wave or state belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    Left,
    Right,
}

/// The exact solution of a Riemann problem, ready to sample.
#[derive(Clone, Copy, Debug)]
pub struct RiemannSolution {
    left: State1d,
    right: State1d,
    gamma: f64,
    p_star: f64,
    v_star: f64,
    rho_star_left: f64,
    rho_star_right: f64,
    x0: f64,
}

impl RiemannSolution {
    /// Solves the Riemann problem with the interface at x0 at t = 0.
    ///
    /// Errors when gamma is not a finite number above 1, a density or pressure is not finite
    /// and positive, a velocity or x0 is not finite, the states generate a vacuum (Toro's
    /// pressure positivity condition, 2 (a_L + a_R) / (gamma - 1) > u_R - u_L, fails), or the
    /// iteration for p* does not converge.
    pub fn new(left: State1d, right: State1d, gamma: f64, x0: f64) -> Result<Self> {
        if !(gamma.is_finite() && gamma > 1.0) {
            return Err(Error::invalid(
                "gamma",
                format!("{gamma} must be finite and greater than 1"),
            ));
        }
        left.validate(Side::Left)?;
        right.validate(Side::Right)?;
        if !x0.is_finite() {
            return Err(Error::invalid("x0", format!("{x0} must be finite")));
        }

        let (a_l, a_r) = (sound_speed(&left, gamma), sound_speed(&right, gamma));
        let du = right.v - left.v;
        let du_crit = 2.0 * (a_l + a_r) / (gamma - 1.0);
        if !(du_crit > du) {
            return Err(Error::invalid(
                "Riemann problem",
                format!(
                    "the states generate a vacuum: u_R - u_L = {du} is not below \
                     2 (a_L + a_R) / (gamma - 1) = {du_crit}"
                ),
            ));
        }

        let p_star = star_pressure(&left, &right, gamma)?;
        let (f_l, _) = wave_function(p_star, &left, gamma);
        let (f_r, _) = wave_function(p_star, &right, gamma);
        let v_star = 0.5 * (left.v + right.v) + 0.5 * (f_r - f_l);
        let rho_star_left = star_density(p_star, &left, gamma);
        let rho_star_right = star_density(p_star, &right, gamma);
        if ![p_star, v_star, rho_star_left, rho_star_right]
            .iter()
            .all(|x| x.is_finite())
        {
            return Err(Error::invalid(
                "Riemann problem",
                "the star state overflows f64".to_string(),
            ));
        }
        Ok(RiemannSolution {
            left,
            right,
            gamma,
            p_star,
            v_star,
            rho_star_left,
            rho_star_right,
            x0,
        })
    }

    /// The pressure p* between the two nonlinear waves.
    pub fn p_star(&self) -> f64 {
        self.p_star
    }

    /// The velocity u* between the two nonlinear waves (the contact's speed).
    pub fn v_star(&self) -> f64 {
        self.v_star
    }

    /// The density between the left wave and the contact.
    pub fn rho_star_left(&self) -> f64 {
        self.rho_star_left
    }

    /// The density between the contact and the right wave.
    pub fn rho_star_right(&self) -> f64 {
        self.rho_star_right
    }

    /// The state at position x and time t > 0 (t = 0: the initial discontinuity).
    ///
    /// At t <= 0 this is the initial data: the left state for x <= x0, the right state
    /// beyond. A point exactly on the contact gets the left star state. A NaN x or t, or
    /// infinite x and t together, give a state of NaNs.
    pub fn sample(&self, x: f64, t: f64) -> State1d {
        if x.is_nan() || t.is_nan() {
            return State1d::NAN;
        }
        if t <= 0.0 {
            return if x <= self.x0 { self.left } else { self.right };
        }
        let s = (x - self.x0) / t;
        if s.is_nan() {
            return State1d::NAN;
        }
        self.sample_speed(s)
    }

    /// The state on the ray (x - x0) / t = s (Toro §4.5).
    fn sample_speed(&self, s: f64) -> State1d {
        let gamma = self.gamma;
        let (outer, rho_star, sign) = if s <= self.v_star {
            (self.left, self.rho_star_left, -1.0)
        } else {
            (self.right, self.rho_star_right, 1.0)
        };
        let star = State1d {
            rho: rho_star,
            v: self.v_star,
            p: self.p_star,
        };
        // Mirroring the right side (sign = +1) onto the left one: with w = -sign * s and
        // velocities likewise, "w below the wave" means "outside the wave" on both sides.
        let w = -sign * s;
        let a = sound_speed(&outer, gamma);
        let u = -sign * outer.v;
        if self.p_star > outer.p {
            // Shock, moving at u - a sqrt(...) in the mirrored frame (Toro 4.52).
            let ratio = self.p_star / outer.p;
            let speed = u - a
                * ((gamma + 1.0) / (2.0 * gamma) * ratio + (gamma - 1.0) / (2.0 * gamma)).sqrt();
            if w <= speed {
                outer
            } else {
                star
            }
        } else {
            // Rarefaction between its head u - a and its tail u* - a* (Toro 4.55).
            let a_star = a * (self.p_star / outer.p).powf((gamma - 1.0) / (2.0 * gamma));
            let head = u - a;
            let tail = -sign * self.v_star - a_star;
            if w <= head {
                outer
            } else if w > tail {
                star
            } else {
                let side = if sign < 0.0 { Side::Left } else { Side::Right };
                fan_state(&outer, gamma, s, side)
            }
        }
    }
}

/// The sound speed sqrt(gamma p / rho).
fn sound_speed(state: &State1d, gamma: f64) -> f64 {
    (gamma * state.p / state.rho).sqrt()
}

/// Toro's f_K(p) and its derivative for one side K: the velocity change across a shock
/// (p > p_K, Rankine–Hugoniot) or a rarefaction (p <= p_K, isentropic) from p_K to p.
fn wave_function(p: f64, state: &State1d, gamma: f64) -> (f64, f64) {
    if p > state.p {
        let a_k = 2.0 / ((gamma + 1.0) * state.rho);
        let b_k = (gamma - 1.0) / (gamma + 1.0) * state.p;
        let root = (a_k / (p + b_k)).sqrt();
        let f = (p - state.p) * root;
        let df = root * (1.0 - 0.5 * (p - state.p) / (p + b_k));
        (f, df)
    } else {
        let a = sound_speed(state, gamma);
        let z = (gamma - 1.0) / (2.0 * gamma);
        let ratio = p / state.p;
        let f = 2.0 * a / (gamma - 1.0) * (ratio.powf(z) - 1.0);
        let df = ratio.powf(-(gamma + 1.0) / (2.0 * gamma)) / (state.rho * a);
        (f, df)
    }
}

/// f(p) = f_L + f_R + (u_R - u_L), its derivative, and the size of its terms (for rounding).
fn pressure_function(p: f64, left: &State1d, right: &State1d, gamma: f64) -> (f64, f64, f64) {
    let (f_l, df_l) = wave_function(p, left, gamma);
    let (f_r, df_r) = wave_function(p, right, gamma);
    let du = right.v - left.v;
    (
        f_l + f_r + du,
        df_l + df_r,
        f_l.abs() + f_r.abs() + du.abs(),
    )
}

/// The two-rarefaction pressure (Toro 4.46): exact when p* <= min(p_L, p_R), an upper bound on
/// p* otherwise.
fn two_rarefaction_pressure(left: &State1d, right: &State1d, gamma: f64) -> f64 {
    let z = (gamma - 1.0) / (2.0 * gamma);
    let (a_l, a_r) = (sound_speed(left, gamma), sound_speed(right, gamma));
    let num = a_l + a_r - 0.5 * (gamma - 1.0) * (right.v - left.v);
    let den = a_l / left.p.powf(z) + a_r / right.p.powf(z);
    (num / den).powf(1.0 / z)
}

/// Toro's adaptive initial guess (§4.3.2 and §9.5.1): the primitive-variable guess when it is
/// safe, else the two-rarefaction or two-shock approximation.
fn initial_guess(left: &State1d, right: &State1d, gamma: f64) -> f64 {
    let (a_l, a_r) = (sound_speed(left, gamma), sound_speed(right, gamma));
    let p_pv = (0.5 * (left.p + right.p)
        - 0.125 * (right.v - left.v) * (left.rho + right.rho) * (a_l + a_r))
        .max(0.0);
    let (p_min, p_max) = (left.p.min(right.p), left.p.max(right.p));
    if p_max / p_min <= 2.0 && p_min <= p_pv && p_pv <= p_max {
        p_pv
    } else if p_pv < p_min {
        two_rarefaction_pressure(left, right, gamma)
    } else {
        let g = |s: &State1d| {
            let a_k = 2.0 / ((gamma + 1.0) * s.rho);
            let b_k = (gamma - 1.0) / (gamma + 1.0) * s.p;
            (a_k / (p_pv + b_k)).sqrt()
        };
        let (g_l, g_r) = (g(left), g(right));
        (g_l * left.p + g_r * right.p - (right.v - left.v)) / (g_l + g_r)
    }
}

/// The root p* of the pressure function, by Newton's method inside a bracket that falls back
/// to bisection, so that it converges from any start.
///
/// f is increasing and f(0) < 0 once the positivity condition holds. If f(min(p_L, p_R)) >= 0
/// both waves are rarefactions and p* lies in (0, min(p_L, p_R)]; otherwise p* lies in
/// (min(p_L, p_R), p_TR], the two-rarefaction pressure bounding it from above.
fn star_pressure(left: &State1d, right: &State1d, gamma: f64) -> Result<f64> {
    let p_min = left.p.min(right.p);
    let (f_min, _, _) = pressure_function(p_min, left, right, gamma);
    let p_tr = two_rarefaction_pressure(left, right, gamma);
    let (mut lo, mut hi, start) = if f_min >= 0.0 {
        (0.0, p_min, p_tr)
    } else {
        // Widen the upper end should rounding leave f(p_TR) below zero.
        let mut hi = p_tr.max(p_min);
        let mut widened = 0;
        while pressure_function(hi, left, right, gamma).0 < 0.0 {
            widened += 1;
            if widened > 2100 || !hi.is_finite() {
                return Err(Error::invalid(
                    "Riemann problem",
                    "no finite upper bound on the star pressure".to_string(),
                ));
            }
            hi *= 2.0;
        }
        (p_min, hi, initial_guess(left, right, gamma))
    };
    let mut p = if start > lo && start < hi {
        start
    } else {
        0.5 * (lo + hi)
    };
    for _ in 0..MAX_ITERATIONS {
        let (f, df, scale) = pressure_function(p, left, right, gamma);
        // At the rounding level of f no step can do better.
        if f.abs() <= 4.0 * f64::EPSILON * scale {
            return Ok(p);
        }
        if f < 0.0 {
            lo = p;
        } else {
            hi = p;
        }
        let newton = p - f / df;
        let next = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if 2.0 * (next - p).abs() <= TOLERANCE * (next + p) || hi - lo <= TOLERANCE * hi {
            return Ok(next);
        }
        p = next;
    }
    Err(Error::invalid(
        "Riemann problem",
        format!("the iteration for p* did not converge in {MAX_ITERATIONS} steps"),
    ))
}

/// The density behind the wave on one side: shock adiabat (Toro 4.50) or isentrope (4.53).
fn star_density(p_star: f64, state: &State1d, gamma: f64) -> f64 {
    let ratio = p_star / state.p;
    if p_star > state.p {
        let g = (gamma - 1.0) / (gamma + 1.0);
        state.rho * (ratio + g) / (g * ratio + 1.0)
    } else {
        state.rho * ratio.powf(1.0 / gamma)
    }
}

/// The state inside a rarefaction fan on the ray x / t = s (Toro 4.56 and 4.63).
fn fan_state(state: &State1d, gamma: f64, s: f64, side: Side) -> State1d {
    let a = sound_speed(state, gamma);
    let sign = match side {
        Side::Left => 1.0,
        Side::Right => -1.0,
    };
    let base = 2.0 / (gamma + 1.0) + sign * (gamma - 1.0) / ((gamma + 1.0) * a) * (state.v - s);
    State1d {
        rho: state.rho * base.powf(2.0 / (gamma - 1.0)),
        v: 2.0 / (gamma + 1.0) * (sign * a + 0.5 * (gamma - 1.0) * state.v + s),
        p: state.p * base.powf(2.0 * gamma / (gamma - 1.0)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn st(rho: f64, v: f64, p: f64) -> State1d {
        State1d { rho, v, p }
    }

    /// The conserved variables (rho, rho u, E) of a state.
    fn conserved(w: &State1d, gamma: f64) -> [f64; 3] {
        [
            w.rho,
            w.rho * w.v,
            w.p / (gamma - 1.0) + 0.5 * w.rho * w.v * w.v,
        ]
    }

    /// The Euler flux (rho u, rho u^2 + p, u (E + p)) of a state.
    fn flux(w: &State1d, gamma: f64) -> [f64; 3] {
        let e = conserved(w, gamma)[2];
        [w.rho * w.v, w.rho * w.v * w.v + w.p, w.v * (e + w.p)]
    }

    fn close(a: &State1d, b: &State1d, tol: f64) -> bool {
        (a.rho - b.rho).abs() <= tol * a.rho.abs().max(1.0)
            && (a.v - b.v).abs() <= tol * a.v.abs().max(1.0)
            && (a.p - b.p).abs() <= tol * a.p.abs().max(1.0)
    }

    /// Toro's five tests (Table 4.1) and his star values (Table 4.2): (left, right,
    /// [p*, u*, rho*_L, rho*_R], the unit in the last digit he gives for each).
    #[allow(clippy::type_complexity)]
    fn toro_tests() -> [(State1d, State1d, [f64; 4], [f64; 4]); 5] {
        [
            (
                st(1.0, 0.0, 1.0),
                st(0.125, 0.0, 0.1),
                [0.30313, 0.92745, 0.42632, 0.26557],
                [1e-5, 1e-5, 1e-5, 1e-5],
            ),
            (
                st(1.0, -2.0, 0.4),
                st(1.0, 2.0, 0.4),
                [0.00189, 0.0, 0.02185, 0.02185],
                [1e-5, 1e-5, 1e-5, 1e-5],
            ),
            (
                st(1.0, 0.0, 1000.0),
                st(1.0, 0.0, 0.01),
                [460.894, 19.5975, 0.57506, 5.99924],
                [1e-3, 1e-4, 1e-5, 1e-5],
            ),
            (
                st(1.0, 0.0, 0.01),
                st(1.0, 0.0, 100.0),
                [46.0950, -6.19633, 5.99242, 0.57511],
                [1e-4, 1e-5, 1e-5, 1e-5],
            ),
            (
                st(5.99924, 19.5975, 460.894),
                st(5.99242, -6.19633, 46.0950),
                [1691.64, 8.68975, 14.2823, 31.0426],
                [1e-2, 1e-5, 1e-4, 1e-4],
            ),
        ]
    }

    #[test]
    fn toro_table_4_2_star_states() {
        for (k, (left, right, expected, unit)) in toro_tests().iter().enumerate() {
            let sol = RiemannSolution::new(*left, *right, 1.4, 0.0).unwrap();
            let got = [
                sol.p_star(),
                sol.v_star(),
                sol.rho_star_left(),
                sol.rho_star_right(),
            ];
            eprintln!("TORO {} {:?}", k + 1, got);
            for i in 0..4 {
                // Half a unit in the last digit: Toro rounds.
                assert!(
                    (got[i] - expected[i]).abs() <= 5.0 * unit[i] * (1.0 + 1e-9),
                    "test {}: quantity {i} is {}, Toro gives {}",
                    k + 1,
                    got[i],
                    expected[i]
                );
            }
        }
    }

    #[test]
    fn far_field_is_the_initial_data() {
        for (left, right, _, _) in toro_tests() {
            let sol = RiemannSolution::new(left, right, 1.4, 0.3).unwrap();
            for t in [1e-3, 0.2, 10.0] {
                assert_eq!(sol.sample(0.3 - 1e6, t), left);
                assert_eq!(sol.sample(0.3 + 1e6, t), right);
                assert_eq!(sol.sample(f64::NEG_INFINITY, t), left);
                assert_eq!(sol.sample(f64::INFINITY, t), right);
            }
            // t = 0: the discontinuity itself.
            assert_eq!(sol.sample(0.3 - 1e-12, 0.0), left);
            assert_eq!(sol.sample(0.3 + 1e-12, 0.0), right);
        }
    }

    #[test]
    fn rarefaction_is_continuous_at_head_and_tail() {
        let gamma = 1.4;
        // Sod (left fan), its mirror (right fan), the 123 problem (both).
        let cases = [
            (st(1.0, 0.0, 1.0), st(0.125, 0.0, 0.1)),
            (st(0.125, 0.0, 0.1), st(1.0, 0.0, 1.0)),
            (st(1.0, -2.0, 0.4), st(1.0, 2.0, 0.4)),
        ];
        let mut fans = 0;
        for (left, right) in cases {
            let sol = RiemannSolution::new(left, right, gamma, 0.0).unwrap();
            for (outer, side, rho_star) in [
                (left, Side::Left, sol.rho_star_left()),
                (right, Side::Right, sol.rho_star_right()),
            ] {
                if sol.p_star() > outer.p {
                    continue;
                }
                fans += 1;
                let sign = if side == Side::Left { -1.0 } else { 1.0 };
                let a = sound_speed(&outer, gamma);
                let a_star = a * (sol.p_star() / outer.p).powf((gamma - 1.0) / (2.0 * gamma));
                let head = outer.v + sign * a;
                let tail = sol.v_star() + sign * a_star;
                let star = st(rho_star, sol.v_star(), sol.p_star());
                // The fan formula meets the adjacent states at the fan's edges ...
                assert!(close(&fan_state(&outer, gamma, head, side), &outer, 1e-12));
                assert!(close(&fan_state(&outer, gamma, tail, side), &star, 1e-12));
                // ... and sampling at and just inside/outside the edges agrees.
                let t = 0.25;
                for (edge, state) in [(head, outer), (tail, star)] {
                    for dx in [0.0, -1e-14, 1e-14] {
                        let w = sol.sample(edge * t + dx, t);
                        assert!(close(&w, &state, 1e-12), "{w:?} vs {state:?}");
                    }
                }
                // Inside, the fan lies strictly between the two.
                let mid = sol.sample(0.5 * (head + tail) * t, t);
                assert!(mid.p > sol.p_star() && mid.p < outer.p);
            }
        }
        assert_eq!(fans, 4);
    }

    #[test]
    fn rankine_hugoniot_across_sod_shock() {
        let gamma = 5.0 / 3.0;
        let (left, right) = (st(1.0, 0.0, 1.0), st(0.125, 0.0, 0.1));
        let sol = RiemannSolution::new(left, right, gamma, 0.5).unwrap();
        assert!(sol.p_star() > right.p, "a right-moving shock");
        let a_r = sound_speed(&right, gamma);
        let speed = right.v
            + a_r
                * ((gamma + 1.0) / (2.0 * gamma) * sol.p_star() / right.p
                    + (gamma - 1.0) / (2.0 * gamma))
                    .sqrt();
        let t = 0.2;
        let x_shock = 0.5 + speed * t;
        let behind = sol.sample(x_shock - 1e-9, t);
        let ahead = sol.sample(x_shock + 1e-9, t);
        assert_eq!(ahead, right);
        assert_eq!(behind, st(sol.rho_star_right(), sol.v_star(), sol.p_star()));
        let (fb, fa) = (flux(&behind, gamma), flux(&ahead, gamma));
        let (ub, ua) = (conserved(&behind, gamma), conserved(&ahead, gamma));
        // Mass, momentum and energy.
        for i in 0..3 {
            assert!(
                ((fb[i] - fa[i]) - speed * (ub[i] - ua[i])).abs() <= 1e-10,
                "component {i}"
            );
        }
    }

    #[test]
    fn pressure_and_velocity_continuous_across_contact() {
        for (left, right, _, _) in toro_tests() {
            let sol = RiemannSolution::new(left, right, 1.4, 0.0).unwrap();
            let t = 0.1;
            let x = sol.v_star() * t;
            let dx = 1e-9 * x.abs().max(1.0);
            let (l, r) = (sol.sample(x - dx, t), sol.sample(x + dx, t));
            assert_eq!(l.p, r.p);
            assert_eq!(l.v, r.v);
            assert_eq!(l.rho, sol.rho_star_left());
            assert_eq!(r.rho, sol.rho_star_right());
        }
    }

    #[test]
    fn sod_gamma_five_thirds_root_of_the_pressure_function() {
        let gamma: f64 = 5.0 / 3.0;
        let (left, right) = (st(1.0, 0.0, 1.0), st(0.125, 0.0, 0.1));
        let sol = RiemannSolution::new(left, right, gamma, 0.0).unwrap();
        let p = sol.p_star();
        // Rarefaction to the left, shock to the right.
        assert!(p > right.p && p < left.p);
        // Toro (4.6)-(4.7), written out again here.
        let a_l = (gamma * left.p / left.rho).sqrt();
        let f_l =
            2.0 * a_l / (gamma - 1.0) * ((p / left.p).powf((gamma - 1.0) / (2.0 * gamma)) - 1.0);
        let big_a = 2.0 / ((gamma + 1.0) * right.rho);
        let big_b = (gamma - 1.0) / (gamma + 1.0) * right.p;
        let f_r = (p - right.p) * (big_a / (p + big_b)).sqrt();
        assert!((f_l + f_r + (right.v - left.v)).abs() <= 1e-12);
        // u* from either side.
        assert!((sol.v_star() - (left.v - f_l)).abs() <= 1e-12);
        assert!((sol.v_star() - (right.v + f_r)).abs() <= 1e-12);
    }

    #[test]
    fn mirrored_problem_mirrors_the_solution() {
        for (left, right, _, _) in toro_tests() {
            let sol = RiemannSolution::new(left, right, 1.4, 0.0).unwrap();
            let mirror = |w: State1d| st(w.rho, -w.v, w.p);
            let mir = RiemannSolution::new(mirror(right), mirror(left), 1.4, 0.0).unwrap();
            let rel = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1.0);
            assert!(rel(sol.p_star(), mir.p_star()));
            assert!(rel(sol.v_star(), -mir.v_star()));
            assert!(rel(sol.rho_star_left(), mir.rho_star_right()));
            for x in [-0.4, -0.2, -0.05, 0.05, 0.2, 0.4] {
                let (a, b) = (sol.sample(x, 0.01), mirror(mir.sample(-x, 0.01)));
                assert!(close(&a, &b, 1e-10), "x = {x}: {a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn hard_cases_converge() {
        let gamma = 1.4;
        let a = sound_speed(&st(1.0, 0.0, 0.4), gamma);
        let du_crit = 4.0 * a / (gamma - 1.0);
        let cases = [
            // Pressure ratios of 1e12 either way.
            (st(1.0, 0.0, 1e6), st(1.0, 0.0, 1e-6)),
            (st(1.0, 0.0, 1e-6), st(1e-3, 0.0, 1e6)),
            // Strong collision.
            (st(1.0, 1e3, 1e-3), st(1.0, -1e3, 1e-3)),
            // Close to vacuum.
            (
                st(1.0, -0.5 * du_crit * (1.0 - 1e-6), 0.4),
                st(1.0, 0.5 * du_crit * (1.0 - 1e-6), 0.4),
            ),
        ];
        for (left, right) in cases {
            let sol = RiemannSolution::new(left, right, gamma, 0.0).unwrap();
            let (f, _, scale) = pressure_function(sol.p_star(), &left, &right, gamma);
            assert!(sol.p_star() > 0.0);
            assert!(f.abs() <= 1e-12 * scale, "{left:?} {right:?}: f = {f}");
        }
    }

    #[test]
    fn bad_input_errors() {
        let (l, r) = (st(1.0, 0.0, 1.0), st(0.125, 0.0, 0.1));
        for gamma in [1.0, 0.5, f64::NAN, f64::INFINITY] {
            assert!(RiemannSolution::new(l, r, gamma, 0.0).is_err());
        }
        let bad = [
            st(0.0, 0.0, 1.0),
            st(-1.0, 0.0, 1.0),
            st(f64::INFINITY, 0.0, 1.0),
            st(1.0, f64::NAN, 1.0),
            st(1.0, f64::INFINITY, 1.0),
            st(1.0, 0.0, f64::NAN),
            st(1.0, 0.0, 0.0),
            st(1.0, 0.0, -1.0),
        ];
        for b in bad {
            assert!(RiemannSolution::new(b, r, 1.4, 0.0).is_err());
            assert!(RiemannSolution::new(l, b, 1.4, 0.0).is_err());
        }
        assert!(RiemannSolution::new(l, r, 1.4, f64::NAN).is_err());
        assert!(RiemannSolution::new(l, r, 1.4, f64::INFINITY).is_err());
    }

    #[test]
    fn vacuum_generation_errors() {
        let gamma = 1.4;
        let a = sound_speed(&st(1.0, 0.0, 0.4), gamma);
        let du_crit = 4.0 * a / (gamma - 1.0);
        for du in [du_crit, 1.5 * du_crit, 20.0] {
            let (l, r) = (st(1.0, -0.5 * du, 0.4), st(1.0, 0.5 * du, 0.4));
            let err = RiemannSolution::new(l, r, gamma, 0.0).unwrap_err();
            assert!(err.to_string().contains("vacuum"), "{err}");
        }
    }

    #[test]
    fn nan_sample_point_gives_nan() {
        let sol = RiemannSolution::new(st(1.0, 0.0, 1.0), st(0.125, 0.0, 0.1), 1.4, 0.0).unwrap();
        assert!(sol.sample(f64::NAN, 0.1).p.is_nan());
        assert!(sol.sample(0.1, f64::NAN).p.is_nan());
        assert!(sol.sample(f64::INFINITY, f64::INFINITY).p.is_nan());
    }
}
