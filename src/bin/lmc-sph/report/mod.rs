//! The performance report of `lmc-sph bench`: what a step costs, stage by stage, against the
//! machine's memory bandwidth.
//!
//! In one process it measures
//! 1. a STREAM-style triad ([`triad::triad`]): the machine's GB/s;
//! 2. one mass-conserving step and one standard step per [`cases::Case`], stage by stage
//!    ([`step::measure_step`]), from the previous step of the case ([`cases::prepare`]);
//! 3. one operator application per evaluation strategy ([`apps::measure_applications`]),
//!    and, for 2D N >= 1e5 at the most threads, cached weights and cached neighbours on the
//!    particles shuffled and then Morton-sorted ([`apps::measure_order`]);
//! 4. all of it at every thread count asked for (a rayon pool per count);
//! 5. the memory each strategy holds ([`memory::memory_rows`]).
//!
//! [`run()`] executes [`BenchOptions`] and returns a [`Report`], which renders itself as
//! markdown ([`Report::to_markdown`], [`markdown`]) with its targets ([`targets`]). Nothing
//! here asserts a speed. The files, from the bottom up: [`machine`], [`timing`], [`triad`],
//! [`solve`] (through `lmc_sph::velocity`), [`cases`], [`step`], [`apps`], [`memory`],
//! [`options`], [`results`], [`markdown`], [`targets`], [`peer`] and [`mod@run`]; none imports
//! one above it.

pub mod apps;
pub mod cases;
pub mod hydro;
pub mod machine;
pub mod markdown;
pub mod memory;
pub mod options;
pub mod peer;
pub mod results;
pub mod run;
pub mod solve;
pub mod step;
pub mod targets;
pub mod timing;
pub mod triad;

#[cfg(test)]
mod tests;

pub use apps::probe_vector;
pub use options::{parse_counts, parse_threads, BenchOptions};
pub use results::Report;
pub use run::run;
