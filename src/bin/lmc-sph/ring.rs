//! `lmc-sph ring`: the cold Keplerian ring (or, with `--disc hopkins`, Hopkins' disc), both
//! schemes and each viscosity switch asked for.

use clap::{Args, ValueEnum};
use lmc_sph::prelude::*;
use lmc_sph::problems::RingSetup;
use lmc_sph::run::disc::{run_disc, DiscOptions};
use lmc_sph::run::ring::{run_ring, RingOptions};

use crate::hydro_args::{print_conservation, stopped, HydroArgs};
use crate::parse::count;
use crate::{speaks, Failure, Processes};

/// Which disc `ring` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Disc {
    /// Cullen & Dehnen's Gaussian ring at r = 10 (GM = 1000, c_s = 0.01), run for --orbits.
    CullenDehnen,
    /// Hopkins' uniform disc on 0.5 <= r <= 2 (GM = 1, P = 1e-6), run to --t-end (120).
    Hopkins,
}

/// Flags of `lmc-sph ring`.
#[derive(Debug, Clone, Args)]
pub struct RingArgs {
    /// The disc.
    #[arg(long, value_enum, default_value_t = Disc::CullenDehnen)]
    pub disc: Disc,
    /// Particles, about [default: 9745 for the ring; Hopkins' disc: its spacing 4/256,
    /// about 48,000].
    #[arg(long, value_parser = count)]
    pub n: Option<usize>,
    /// Orbits at the ring's radius to run (the ring only) [default: 10].
    #[arg(long, value_parser = count)]
    pub orbits: Option<usize>,
    #[command(flatten)]
    pub hydro: HydroArgs,
}

/// Runs `lmc-sph ring`.
pub fn run(args: &RingArgs, procs: &Processes) -> std::result::Result<(), Failure> {
    if args.disc == Disc::Hopkins {
        return run_hopkins(args, procs);
    }
    if args.hydro.t_end.is_some() {
        return Err(Failure::Input(lmc_sph::error::Error::invalid(
            "t-end",
            "the ring runs --orbits periods",
        )));
    }
    let defaults = RingOptions::default();
    let opts = RingOptions {
        setup: RingSetup {
            n: args.n.unwrap_or(defaults.setup.n),
            ..defaults.setup
        },
        orbits: args.orbits.unwrap_or(defaults.orbits),
        viscosities: args.hydro.viscosities(&defaults.viscosities),
        run: args.hydro.options(&defaults.run, "out/ring", procs),
    };
    let (bar, mut progress) = args.hydro.progress();
    let result = args
        .hydro
        .solve
        .threads
        .install(|| run_ring(&opts, Par::Rayon, &mut progress));
    bar.finish_and_clear();
    let r = result??;
    if !speaks(procs) {
        return Ok(());
    }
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

/// Runs `lmc-sph ring --disc hopkins`.
fn run_hopkins(args: &RingArgs, procs: &Processes) -> std::result::Result<(), Failure> {
    if args.orbits.is_some() {
        return Err(Failure::Input(lmc_sph::error::Error::invalid(
            "orbits",
            "Hopkins' disc runs to --t-end",
        )));
    }
    let defaults = DiscOptions::default();
    let mut setup = defaults.setup;
    if let Some(n) = args.n {
        // The spacing of about n particles on the annulus.
        let area = std::f64::consts::PI * (setup.outer.powi(2) - setup.inner.powi(2));
        setup.spacing = (area / n as f64).sqrt();
    }
    let mut run = args.hydro.options(&defaults.run, "out/disc", procs);
    run.diag_every = (run.t_end / 20.0).min(defaults.run.diag_every);
    let opts = DiscOptions {
        setup,
        viscosities: args.hydro.viscosities(&defaults.viscosities),
        run,
    };
    let (bar, mut progress) = args.hydro.progress();
    let result = args
        .hydro
        .solve
        .threads
        .install(|| run_disc(&opts, Par::Rayon, &mut progress));
    bar.finish_and_clear();
    let r = result??;
    if !speaks(procs) {
        return Ok(());
    }
    println!(
        "Hopkins disc: N = {}, t = {} ({:.1} orbits at r = 1)",
        r.n,
        opts.run.t_end,
        opts.run.t_end / r.period
    );
    println!();
    println!("| scheme | viscosity | L1(v) > 0.01 at t | L1(Σ) > 0.25 at t | L1(v) at the end | L1(Σ) at the end | CG it mean | run s | stopped |");
    println!("|---|---|---:|---:|---:|---:|---:|---:|---|");
    let when = |t: Option<f64>| t.map_or("—".to_string(), |t| format!("{t:.1}"));
    for run in &r.runs {
        let last = run.metrics.last().map(|s| s.metrics).unwrap_or_default();
        println!(
            "| {} | {} | {} | {} | {:.3e} | {:.3e} | {:.2} | {:.1} | {} |",
            run.run.scheme,
            run.viscosity,
            when(run.t_fail_velocity),
            when(run.t_fail_density),
            last.l1_v,
            last.l1_sigma,
            run.run.solves.iterations_mean,
            run.run.seconds,
            stopped(&run.run)
        );
    }
    println!();
    print_conservation(&r.runs.iter().map(|r| &r.run).collect::<Vec<_>>());
    if let Some(out) = &opts.run.out {
        println!(
            "wrote {}/summary.json, disc.png, disc_metrics.png, <viscosity>/snapshots/",
            out.display()
        );
    }
    Ok(())
}
