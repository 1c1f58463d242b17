//! Initial conditions: particle arrangements, glasses, the Cartesian shear flow, a random
//! velocity field, the Sod shock tube, the Gresho–Chan vortex, the Keplerian ring, Hopkins'
//! disc and Kelvin–Helmholtz.

mod arrangement;
mod disc;
mod fields;
mod glass;
mod gresho;
mod kh;
mod ring;
mod shear;
mod sod;

pub use arrangement::{arrange, lattice_dims, Arrangement};
pub use disc::{disc_metrics, DiscMetrics, HopkinsDisc, DISC_FAILURE, DISC_WINDOW};
pub use fields::random_field;
pub use glass::{glass, glass_quality, GlassOptions, GlassQuality, GlassStart};
pub use gresho::{gresho_polar, gresho_pressure, gresho_velocity, gresho_vphi, GRESHO_CENTRE};
pub use kh::{kh_amplitude, kh_profile, KhSetup, KH_PRESSURE, KH_RAMP, KH_RHO, KH_VX};
pub use ring::{ring_metrics, RingMetrics, RingSetup, RING_ACCRETION_RADIUS, RING_WINDOW};
pub use shear::{shear_map, shear_velocity, unit_box_particles};
pub use sod::{sod, InitialState, SodSetup, SOD_LEFT, SOD_RIGHT};

use crate::error::Result;
use crate::kernel::KernelKind;

/// `n` positions in the periodic unit box for any arrangement, the glass included (relaxed for
/// `kernel` at h = `h_factor` N^(-1/D) with the default [`GlassOptions`]).
pub fn initial_positions<const D: usize>(
    arrangement: Arrangement,
    n: usize,
    seed: u64,
    kernel: KernelKind,
    h_factor: f64,
) -> Result<Vec<[f64; D]>> {
    match arrangement {
        Arrangement::Glass => {
            Ok(glass::<D>(n, seed, kernel, h_factor, &GlassOptions::default())?.0)
        }
        other => arrange::<D>(other, n, seed),
    }
}
