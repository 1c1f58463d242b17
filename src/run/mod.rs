//! Drivers that tie a scheme, an integrator, diagnostics and output together.

pub mod conservation;
pub mod disc;
pub mod gresho;
pub mod hydro;
mod hydro_distributed;
mod hydro_problem;
mod hydro_stepper;
pub mod kh;
mod restart;
pub mod ring;
pub mod shear;
mod shear_distributed;
mod shear_options;
mod shear_stepper;
pub mod sod;

pub use shear::{run_shear, ShearOptions, ShearResult, ShearRun};
pub use shear_distributed::{run_shear_distributed, DistributedStepper};
