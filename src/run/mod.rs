//! Drivers that tie a scheme, an integrator, diagnostics and output together.

pub mod disc;
pub mod gresho;
pub mod hydro;
pub mod kh;
pub mod ring;
pub mod shear;
pub mod sod;

pub use shear::{run_shear, ShearOptions, ShearResult, ShearRun};
