//! The integration tests, one module per subject, in a single test binary: one crate to
//! compile and link instead of one per file. Run one subject with `cargo test --release --test
//! suite -- cli::`, one test with its full path (`cli::help_names_the_subcommands_and_flags`).
//!
//! All the modules share one process, so none may change process-wide state: no environment
//! variables (the library reads `LMC_SPH_PORTABLE` once per process), no global rayon pool (a
//! test that wants a thread count builds a local pool and `install`s into it), no current
//! directory, and files only under a directory named after the module (`cli-*`, `io-*`,
//! `plot-tests` under `CARGO_TARGET_TMPDIR`, `lmc-sph-test-<pid>-*` in the system's temp dir).
//! `tests/alloc.rs` stays a binary of its own: it installs a counting global allocator.
//!
//! A new subject goes here as a module (`Cargo.toml` sets `autotests = false`: a file put
//! directly in `tests/` is not compiled unless listed there as a `[[test]]`).

mod common;
// The library's generator, the very same file: `lmc_sph::rng` is private to the library.
#[path = "../../src/rng.rs"]
mod rng;

mod cli;
mod distributed;
mod glass;
mod gradient;
mod hydro;
mod hydro_runs;
mod ic_clusters;
mod ic_fill;
mod ic_refactor;
mod ic_shift_search;
mod integrators;
mod io;
mod kernels;
mod neighbours;
mod operator_identities;
mod plot;
mod shear;
mod shear3d;
mod shear_tests;
mod smoke_core;
mod solvers;
