//! `lmc-sph gresho`: the Gresho–Chan vortex, both schemes, against its steady solution.

use clap::Args;
use lmc_sph::prelude::*;
use lmc_sph::run::gresho::{run_gresho, GreshoOptions};

use crate::hydro_args::{print_conservation, HydroArgs};
use crate::parse::count;
use crate::{speaks, Failure, Processes};

/// Flags of `lmc-sph gresho`.
#[derive(Debug, Clone, Args)]
pub struct GreshoArgs {
    /// Particles (a glass in the unit box).
    #[arg(long, default_value_t = 4096, value_parser = count)]
    pub n: usize,
    /// Seed of the glass.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also run N = 32^2, 64^2, 128^2 (and 256^2 with --n-max 65536) and fit the slope.
    #[arg(long)]
    pub convergence: bool,
    /// The largest N of the convergence study.
    #[arg(long, default_value_t = 16384, value_parser = count)]
    pub n_max: usize,
    #[command(flatten)]
    pub hydro: HydroArgs,
}

/// Runs `lmc-sph gresho`.
pub fn run(args: &GreshoArgs, procs: &Processes) -> std::result::Result<(), Failure> {
    args.hydro.single_viscosity("gresho")?;
    let opts = GreshoOptions {
        n: args.n,
        seed: args.seed,
        convergence: args.convergence,
        n_max: args.n_max,
        run: args
            .hydro
            .options(&GreshoOptions::default().run, "out/gresho", procs),
    };
    let (bar, mut progress) = args.hydro.progress();
    let result = args
        .hydro
        .solve
        .threads
        .install(|| run_gresho(&opts, Par::Rayon, &mut progress));
    bar.finish_and_clear();
    let r = result??;
    if !speaks(procs) {
        return Ok(());
    }
    println!("Gresho–Chan vortex: N = {}, t = {}", opts.n, opts.run.t_end);
    println!();
    println!(
        "| scheme | L1(v_phi) | max abs rho - 1 at t = 0 | at the end | mean abs at the end |"
    );
    println!("|---|---:|---:|---:|---:|");
    for run in &r.runs {
        let (first, last) = (run.run.times.first(), run.run.times.last());
        println!(
            "| {} | {:.4e} | {:.4} | {:.4} | {:.4} |",
            run.run.scheme,
            run.l1_vphi,
            first.map_or(f64::NAN, |e| e.max_abs),
            last.map_or(f64::NAN, |e| e.max_abs),
            last.map_or(f64::NAN, |e| e.mean_abs),
        );
    }
    println!();
    print_conservation(&r.runs.iter().map(|r| &r.run).collect::<Vec<_>>());
    if !r.convergence.is_empty() {
        println!();
        println!("| scheme | N | L1(v_phi) | seconds |");
        println!("|---|---:|---:|---:|");
        for c in &r.convergence {
            println!(
                "| {} | {} | {:.4e} | {:.1} |",
                c.scheme, c.n, c.l1_vphi, c.seconds
            );
        }
        for (scheme, slope) in &r.slopes {
            println!("slope of L1 against N^(1/2), {scheme}: {slope:.2}");
        }
    }
    if let Some(out) = &opts.run.out {
        println!(
            "wrote {}/summary.json, gresho.png, snapshots/",
            out.display()
        );
    }
    Ok(())
}
