//! The hydrodynamic time step: the Courant condition on the signal velocity and the
//! acceleration criterion.

/// dt = min(C h / max v_sig, C_a sqrt(h / max |a|), dt_max); a criterion whose speed or
/// acceleration is zero does not limit.
pub fn hydro_dt(
    courant: f64,
    accel_factor: f64,
    h: f64,
    vsig_max: f64,
    acc_max: f64,
    dt_max: f64,
) -> f64 {
    let mut dt = dt_max;
    if vsig_max > 0.0 {
        dt = dt.min(courant * h / vsig_max);
    }
    if acc_max > 0.0 {
        dt = dt.min(accel_factor * (h / acc_max).sqrt());
    }
    dt
}
