//! Initial conditions: particle arrangements, glasses and the Cartesian shear flow.

mod arrangement;
mod glass;
mod shear;

pub use arrangement::{arrange, lattice_dims, Arrangement};
pub use glass::{glass, glass_quality, GlassOptions, GlassQuality, GlassStart};
pub use shear::{shear_map, shear_velocity, unit_box_particles};
