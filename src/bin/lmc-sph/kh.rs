//! `lmc-sph kh`: McNally's smooth Kelvin–Helmholtz instability, both schemes.

use clap::Args;
use lmc_sph::prelude::*;
use lmc_sph::problems::KhSetup;
use lmc_sph::run::kh::{run_kh, KhOptions, KH_FIT};

use crate::hydro_args::{print_conservation, stopped, HydroArgs};
use crate::parse::count;
use crate::{speaks, Failure, Processes};

/// Flags of `lmc-sph kh`.
#[derive(Debug, Clone, Args)]
pub struct KhArgs {
    /// Particles, a square count (a lattice of sqrt(N) a side).
    #[arg(long, default_value_t = 16384, value_parser = count)]
    pub n: usize,
    /// Amplitude of the seed v_y = A sin(4 pi x) (0: unperturbed).
    #[arg(long, default_value_t = KhSetup::default().seed, allow_negative_numbers = true)]
    pub seed_amplitude: f64,
    #[command(flatten)]
    pub hydro: HydroArgs,
}

/// Runs `lmc-sph kh`.
pub fn run(args: &KhArgs, procs: &Processes) -> std::result::Result<(), Failure> {
    args.hydro.single_viscosity("kh")?;
    let side = (args.n as f64).sqrt().round() as usize;
    if side * side != args.n {
        return Err(Failure::Input(lmc_sph::error::Error::invalid(
            "n",
            format!("{} is not a square count", args.n),
        )));
    }
    let defaults = KhOptions::default();
    let mut run = args.hydro.options(&defaults.run, "out/kh", procs);
    run.diag_every = defaults.run.diag_every;
    let opts = KhOptions {
        setup: KhSetup {
            n_side: side,
            gamma: args.hydro.gamma,
            seed: args.seed_amplitude,
        },
        run,
    };
    let (bar, mut progress) = args.hydro.progress();
    let result = args
        .hydro
        .solve
        .threads
        .install(|| run_kh(&opts, Par::Rayon, &mut progress));
    bar.finish_and_clear();
    let r = result??;
    if !speaks(procs) {
        return Ok(());
    }
    println!(
        "Kelvin–Helmholtz: N = {}, t = {}, growth rate fitted over {:?}",
        r.n, opts.run.t_end, KH_FIT
    );
    if let Some(rate) = r.reference_rate {
        println!("linear theory, fitted the same way: {rate:.3}");
    }
    println!();
    println!("| scheme | growth rate | M at the end | CG it mean | run s | stopped |");
    println!("|---|---:|---:|---:|---:|---|");
    for run in &r.runs {
        println!(
            "| {} | {:.3} | {:.3e} | {:.2} | {:.1} | {} |",
            run.run.scheme,
            run.growth_rate,
            run.amplitude.last().map_or(f64::NAN, |a| a.m),
            run.run.solves.iterations_mean,
            run.run.seconds,
            stopped(&run.run)
        );
    }
    println!();
    print_conservation(&r.runs.iter().map(|r| &r.run).collect::<Vec<_>>());
    if let Some(out) = &opts.run.out {
        println!(
            "wrote {}/summary.json, kh.png, kh_amplitude.png, snapshots/",
            out.display()
        );
    }
    Ok(())
}
