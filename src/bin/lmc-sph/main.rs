//! `lmc-sph`: the command line of the lmc-sph library.
//!
//! One file per subcommand; this file only parses the arguments, dispatches on the dimension
//! and turns errors into messages and exit codes (2 for bad input, 1 for a solver failure).
//! There is no physics here: every number comes from the library.

mod bench;
mod bench_mpi;
mod configuration;
mod gresho;
mod hydro_args;
mod kh;
mod operator;
mod parse;
mod report;
mod ring;
mod shear;
mod sod;
mod solve;
mod solver_args;

use std::process::ExitCode;
use std::sync::Arc;

use clap::{Parser, Subcommand};
use lmc_sph::distributed::Comm;
use lmc_sph::error::Error;

/// The processes of a run: `Some` under `mpirun -n P` with P > 1 (built with the `mpi`
/// feature), `None` for one process (the one-process code path, whatever the build).
pub type Processes = Option<Arc<dyn Comm>>;

/// Starts MPI where the build has it; one process needs none of it.
fn processes() -> Result<Processes, Error> {
    #[cfg(feature = "mpi")]
    {
        let comm = lmc_sph::distributed::MpiComm::init()?;
        if comm.size() > 1 {
            return Ok(Some(Arc::new(comm)));
        }
    }
    Ok(None)
}

/// Whether this process prints and writes (the first of a distributed run, or the only one).
pub fn speaks(procs: &Processes) -> bool {
    procs.as_ref().is_none_or(|c| c.rank() == 0)
}

/// Smoothed particle hydrodynamics with local mass conservation (Imaeda & Inutsuka): the
/// Eq. (1) averaging operator A xdot = v and its solvers.
#[derive(Debug, Parser)]
#[command(name = "lmc-sph", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Build a particle configuration and report on the Eq. (1) operator (neighbours, row
    /// sums, symmetry, timings); optionally export it (particles, metadata, A and S in Matrix
    /// Market form).
    Operator(operator::OperatorArgs),
    /// Solve A xdot = v for a shear or random field with one solver / preconditioner pair, or
    /// every applicable pair (--all), and report iterations, timings and true residuals.
    Solve(solve::SolveArgs),
    /// The paper's Cartesian shear test (Fig. 1): standard and mass-conserving SPH from the
    /// same start, density errors against time, figures and snapshots.
    Shear(shear::ShearArgs),
    /// The Sod shock tube with pressure, viscosity and energy: both schemes against the exact
    /// Riemann solution (L1 errors of density, velocity and pressure), figure and snapshots.
    Sod(sod::SodArgs),
    /// The Gresho–Chan vortex: both schemes against the steady exact solution (L1 of v_phi,
    /// density noise, conservation), optionally the convergence with N.
    Gresho(gresho::GreshoArgs),
    /// The cold Keplerian ring (Cullen & Dehnen 2010): both schemes and each viscosity switch,
    /// the orbit at which the ring fails, particle maps and metrics against orbits.
    Ring(ring::RingArgs),
    /// McNally's smooth Kelvin–Helmholtz instability: both schemes, the mode amplitude against
    /// time and its growth rate, density maps.
    Kh(kh::KhArgs),
    /// The performance report: memory-bandwidth triad, every stage of a mass-conserving and a
    /// standard step, one application per operator strategy, 1 and 2 threads, memory per
    /// particle; printed and written as markdown (out/benchmarks.md by default).
    Bench(bench::BenchArgs),
}

/// How a subcommand failed: the error and whether it was the input's fault.
#[derive(Debug)]
pub enum Failure {
    /// The input was invalid (exit code 2).
    Input(Error),
    /// A solver did not reach its tolerance (exit code 1).
    Solver(Error),
}

impl From<Error> for Failure {
    /// Library errors are classified by kind: a solver stop or a failed factorisation is a
    /// solver failure, everything else (names, parameters, files, the box) is bad input.
    fn from(e: Error) -> Self {
        match e {
            Error::Solver { .. } | Error::Factorisation(_) | Error::RunStopped { .. } => {
                Failure::Solver(e)
            }
            e => Failure::Input(e),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let procs = match processes() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Operator(args) => operator::run(&args),
        Command::Solve(args) => solve::run(&args, &procs),
        Command::Shear(args) => shear::run(&args, &procs),
        Command::Sod(args) => sod::run(&args, &procs),
        Command::Gresho(args) => gresho::run(&args, &procs),
        Command::Ring(args) => ring::run(&args, &procs),
        Command::Kh(args) => kh::run(&args, &procs),
        Command::Bench(args) if args.mpi => bench_mpi::run(&args, &procs),
        Command::Bench(args) => bench::run(&args),
    };
    if !speaks(&procs) {
        // One message for the run: the first process reports (every process fails alike).
        return match result {
            Ok(()) => ExitCode::SUCCESS,
            Err(Failure::Input(_)) => ExitCode::from(2),
            Err(Failure::Solver(_)) => ExitCode::from(1),
        };
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        Err(Failure::Solver(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
