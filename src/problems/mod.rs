//! Initial conditions: particle arrangements and the Cartesian shear flow.

mod arrangement;
mod shear;

pub use arrangement::{arrange, lattice_dims, Arrangement};
pub use shear::{shear_map, shear_velocity, unit_box_particles};
