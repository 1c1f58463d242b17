//! The Gresho–Chan vortex of `../shared/DESIGN.md` §3: a steady rotating flow in the periodic
//! unit box, rho = 1, centre (0.5, 0.5), pressure balancing the centrifugal force.

/// The vortex centre.
pub const GRESHO_CENTRE: [f64; 2] = [0.5, 0.5];

/// The exact azimuthal velocity at radius r: 5r below 0.2, 2 - 5r below 0.4, zero beyond.
pub fn gresho_vphi(r: f64) -> f64 {
    if r < 0.2 {
        5.0 * r
    } else if r < 0.4 {
        2.0 - 5.0 * r
    } else {
        0.0
    }
}

/// The exact pressure at radius r.
pub fn gresho_pressure(r: f64) -> f64 {
    if r < 0.2 {
        5.0 + 12.5 * r * r
    } else if r < 0.4 {
        9.0 + 12.5 * r * r - 20.0 * r + 4.0 * (r / 0.2).ln()
    } else {
        3.0 + 4.0 * std::f64::consts::LN_2
    }
}

/// The radius from the centre and the unit azimuthal direction at a point of the box.
pub fn gresho_polar(x: &[f64; 2]) -> (f64, [f64; 2]) {
    let d = [x[0] - GRESHO_CENTRE[0], x[1] - GRESHO_CENTRE[1]];
    let r = (d[0] * d[0] + d[1] * d[1]).sqrt();
    let e = if r > 0.0 {
        [-d[1] / r, d[0] / r]
    } else {
        [0.0, 0.0]
    };
    (r, e)
}

/// The exact velocity at a point.
pub fn gresho_velocity(x: &[f64; 2]) -> [f64; 2] {
    let (r, e) = gresho_polar(x);
    let v = gresho_vphi(r);
    [v * e[0], v * e[1]]
}
