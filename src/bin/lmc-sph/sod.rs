//! `lmc-sph sod`: the Sod shock tube, both schemes, against the exact Riemann solution.

use clap::Args;
use lmc_sph::prelude::*;
use lmc_sph::run::sod::{run_sod, SodOptions, SOD_H_FACTOR_3D};

use crate::hydro_args::{print_conservation, HydroArgs};
use crate::{speaks, Failure, Processes};

/// Flags of `lmc-sph sod`.
#[derive(Debug, Clone, Args)]
pub struct SodArgs {
    /// Particles along x (the tube is [0, 2]; spacing 2 / nx).
    #[arg(long, default_value_t = 400)]
    pub nx: usize,
    /// Particles across, on each transverse axis.
    #[arg(long, default_value_t = 20)]
    pub ny: usize,
    /// Width of logistic ramps joining the two states at the interfaces, in spacings (0: the
    /// sharp discontinuity).
    #[arg(long, default_value_t = SodOptions::default().smooth, allow_negative_numbers = true)]
    pub smooth: f64,
    /// Dimension (3: a periodic tube of ny x ny particles across).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: u8,
    #[command(flatten)]
    pub hydro: HydroArgs,
}

/// Runs `lmc-sph sod`.
pub fn run(args: &SodArgs, procs: &Processes) -> std::result::Result<(), Failure> {
    args.hydro.single_viscosity("sod")?;
    let mut defaults = SodOptions::default().run;
    if args.dim == 3 {
        defaults.h_factor = SOD_H_FACTOR_3D;
    }
    let opts = SodOptions {
        nx: args.nx,
        ny: args.ny,
        smooth: args.smooth,
        run: args.hydro.options(&defaults, "out/sod", procs),
    };
    let (bar, mut progress) = args.hydro.progress();
    let result = args.hydro.solve.threads.install(|| match args.dim {
        2 => run_sod::<2>(&opts, Par::Rayon, &mut progress),
        _ => run_sod::<3>(&opts, Par::Rayon, &mut progress),
    });
    bar.finish_and_clear();
    let r = result??;
    if !speaks(procs) {
        return Ok(());
    }
    println!(
        "Sod shock tube, {}D: nx = {}, {} across, t = {}, exact p* = {:.5}, v* = {:.5}",
        args.dim, opts.nx, opts.ny, opts.run.t_end, r.star.0, r.star.1
    );
    println!();
    println!("| scheme | L1 density | L1 velocity | L1 pressure |");
    println!("|---|---:|---:|---:|");
    for run in &r.runs {
        println!(
            "| {} | {:.4} | {:.4} | {:.4} |",
            run.run.scheme, run.l1.density, run.l1.velocity_x, run.l1.pressure
        );
    }
    println!();
    print_conservation(&r.runs.iter().map(|r| &r.run).collect::<Vec<_>>());
    if let Some(out) = &opts.run.out {
        println!("wrote {}/summary.json, sod.png, snapshots/", out.display());
    }
    Ok(())
}
