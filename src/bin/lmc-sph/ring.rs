//! `lmc-sph ring`: the cold Keplerian ring, both schemes and each viscosity switch asked for.

use clap::Args;
use lmc_sph::prelude::*;
use lmc_sph::problems::RingSetup;
use lmc_sph::run::ring::{run_ring, RingOptions};

use crate::hydro_args::{print_conservation, stopped, HydroArgs};
use crate::parse::count;
use crate::Failure;

/// Flags of `lmc-sph ring`.
#[derive(Debug, Clone, Args)]
pub struct RingArgs {
    /// Particles (about: whole rings of one spacing).
    #[arg(long, default_value_t = RingSetup::default().n, value_parser = count)]
    pub n: usize,
    /// Orbits at the ring's radius to run.
    #[arg(long, default_value_t = RingOptions::default().orbits, value_parser = count)]
    pub orbits: usize,
    #[command(flatten)]
    pub hydro: HydroArgs,
}

/// Runs `lmc-sph ring`.
pub fn run(args: &RingArgs) -> std::result::Result<(), Failure> {
    if args.hydro.t_end.is_some() {
        return Err(Failure::Input(lmc_sph::error::Error::invalid(
            "t-end",
            "the ring runs --orbits periods",
        )));
    }
    let defaults = RingOptions::default();
    let opts = RingOptions {
        setup: RingSetup {
            n: args.n,
            ..defaults.setup
        },
        orbits: args.orbits,
        viscosities: args.hydro.viscosities(&defaults.viscosities),
        run: args.hydro.options(&defaults.run, "out/ring"),
    };
    let (bar, mut progress) = args.hydro.progress();
    let result = args
        .hydro
        .solve
        .threads
        .install(|| run_ring(&opts, Par::Rayon, &mut progress));
    bar.finish_and_clear();
    let r = result??;
    println!(
        "Keplerian ring: N = {}, {} orbits of period {:.4}",
        r.n, opts.orbits, r.period
    );
    println!();
    println!("| scheme | viscosity | survived orbits | L1 v_phi rel at the end | mass left | accreted | CG it mean | run s | stopped |");
    println!("|---|---|---:|---:|---:|---:|---:|---:|---|");
    for run in &r.runs {
        let last = run.orbits.last().map(|o| o.metrics).unwrap_or_default();
        println!(
            "| {} | {} | {} | {:.3e} | {:.3e} | {:.3e} | {:.2} | {:.1} | {} |",
            run.run.scheme,
            run.viscosity,
            run.survived_orbits,
            last.l1_vphi_rel,
            last.mass_outside,
            last.accreted,
            run.run.solves.iterations_mean,
            run.run.seconds,
            stopped(&run.run)
        );
    }
    println!();
    print_conservation(&r.runs.iter().map(|r| &r.run).collect::<Vec<_>>());
    if let Some(out) = &opts.run.out {
        println!(
            "wrote {}/summary.json, ring.png, ring_metrics.png, <viscosity>/snapshots/",
            out.display()
        );
    }
    Ok(())
}
