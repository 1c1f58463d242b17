//! Hydrodynamics with pressure, in both schemes (`../shared/DESIGN.md` §3): equations of
//! state, the SPH momentum and energy equations as pure pair functions, artificial viscosity
//! and its switches, external gravity, the time step, conservation diagnostics, and the
//! [`Hydro`] system the integrators step.
//!
//! | file | what |
//! |---|---|
//! | `options.rs` | [`HydroOptions`]: the physics of a run |
//! | `eos.rs` | [`EquationOfState`]: pressureless, ideal gas, isothermal |
//! | `viscosity.rs` | Monaghan's Pi_ij, Balsara, Morris & Monaghan, Cullen & Dehnen |
//! | `gravity.rs` | [`PointMass`] with Plummer softening |
//! | `pair.rs` | [`momentum_energy`]: what particle j does to i |
//! | `forces.rs` | the neighbour-list loop and its O(N^2) reference |
//! | `state.rs` | the [`Layout`] of (v, u, alpha) in the integrators' second block |
//! | `timestep.rs` | [`hydro_dt`]: Courant and acceleration criteria |
//! | `conservation.rs` | [`Totals`] and their [`Drifts`] |
//! | `rates.rs` | the rates at a configuration, own rows of a distributed run too |
//! | `system.rs` | [`Hydro`]: both schemes as a system the integrators step |
//! | `riemann.rs` | the exact Riemann solution (Toro) for the shock tube |

pub mod conservation;
pub mod eos;
pub mod forces;
pub mod gravity;
pub mod options;
pub mod pair;
pub(crate) mod rates;
pub mod riemann;
pub mod state;
pub mod system;
pub mod timestep;
pub mod viscosity;

pub use conservation::{Drifts, Totals};
pub use eos::EquationOfState;
pub use forces::{hydro_forces, hydro_forces_reference, hydro_forces_with_gradients, HydroFields};
pub use gravity::{PointMass, SINK_PARKING};
pub use options::HydroOptions;
pub use pair::{momentum_energy, PairTerms, Side};
pub use state::Layout;
pub use system::{Evaluated, Hydro};
pub use timestep::hydro_dt;
pub use viscosity::{ViscosityOptions, ViscositySwitch};
