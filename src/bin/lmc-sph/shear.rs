//! `lmc-sph shear`: the paper's Cartesian shear test (Fig. 1), both schemes side by side.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use lmc_sph::distributed::{DistributedOptions, Overlap};
use lmc_sph::gradient::GradientKind;
use lmc_sph::integrate::IntegratorKind;
use lmc_sph::prelude::*;
use lmc_sph::problems::Arrangement;
use lmc_sph::run::run_shear_distributed;
use lmc_sph::run::{run_shear, ShearOptions, ShearResult};
use lmc_sph::scheme::VelocityMode;

use crate::configuration::ConfigurationArgs;
use crate::parse::{named, positive};
use crate::solver_args::SolverArgs;
use crate::{speaks, Failure, Processes};

/// Which schemes to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Schemes {
    /// Standard and mass-conserving, side by side.
    Both,
    /// xdot = v only.
    Standard,
    /// xdot = A^-1 v only.
    MassConserving,
}

impl Schemes {
    /// The schemes, in order.
    pub fn kinds(self) -> Vec<SchemeKind> {
        match self {
            Schemes::Both => SchemeKind::ALL.to_vec(),
            Schemes::Standard => vec![SchemeKind::Standard],
            Schemes::MassConserving => vec![SchemeKind::MassConserving],
        }
    }
}

/// Flags of `lmc-sph shear`. The defaults reproduce the paper's Fig. 1.
#[derive(Debug, Clone, Args)]
pub struct ShearArgs {
    #[command(flatten)]
    pub configuration: ConfigurationArgs,
    /// End time (one dynamical time is 1).
    #[arg(long, default_value_t = 2.0, allow_negative_numbers = true, value_parser = positive)]
    pub t_end: f64,
    /// Time step (the largest one with --courant).
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true, value_parser = positive)]
    pub dt: f64,
    /// Courant number C: dt = min(C h / max |xdot|, --dt).
    #[arg(long, allow_negative_numbers = true, value_parser = positive)]
    pub courant: Option<f64>,
    /// Time integrator.
    #[arg(long, default_value = "midpoint", value_parser = named::<IntegratorKind>())]
    pub integrator: IntegratorKind,
    #[command(flatten)]
    pub solve: SolverArgs,
    /// Fluid velocity: sampled from the field, or evolved with the particles.
    #[arg(long, default_value = "prescribed", value_parser = named::<VelocityMode>())]
    pub velocity: VelocityMode,
    /// Velocity gradient of the evolved mode.
    #[arg(long, default_value = "corrected", value_parser = named::<GradientKind>())]
    pub gradient: GradientKind,
    /// Schemes to run.
    #[arg(long, value_enum, default_value_t = Schemes::Both)]
    pub scheme: Schemes,
    /// Interval of the density diagnostics.
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true, value_parser = positive)]
    pub diag_every: f64,
    /// Output directory (summary.json, fig1.png, density_error.png, snapshots/).
    #[arg(long, default_value = "out/shear")]
    pub out: PathBuf,
    /// Restart one scheme from a snapshot CSV written by an earlier run.
    #[arg(long)]
    pub restart: Option<PathBuf>,
    /// Under `mpirun -n P`: how far each process's block of the preconditioner reaches
    /// (none: block Jacobi over processes) [default: additive for cg and minres, restricted
    /// for gmres and bicgstab].
    #[arg(long, value_parser = named::<Overlap>())]
    pub overlap: Option<Overlap>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The library's options for the flags.
pub fn options(args: &ShearArgs) -> ShearOptions {
    let c = &args.configuration;
    let mut snapshot_times = vec![0.0, 1.0, 2.0];
    snapshot_times.retain(|&t| t <= args.t_end);
    ShearOptions {
        n: c.n,
        arrangement: c.arrangement_or(Arrangement::Glass),
        seed: c.seed,
        kernel: c.kernel,
        h_factor: c.h_factor,
        t_end: args.t_end,
        dt: args.dt,
        courant: args.courant,
        integrator: args.integrator,
        solver: args.solve.options(SolverOptions::default().restart),
        velocity: args.velocity,
        gradient: args.gradient,
        schemes: args.scheme.kinds(),
        diag_every: args.diag_every,
        snapshot_times,
        figure_time: 1.0_f64.min(args.t_end),
        out: Some(args.out.clone()),
        restart: args.restart.clone(),
        ..Default::default()
    }
}

/// Runs `lmc-sph shear`.
pub fn run(args: &ShearArgs, procs: &Processes) -> std::result::Result<(), Failure> {
    let opts = options(args);
    let bar = if args.quiet || !speaks(procs) {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(1000)
    };
    bar.set_style(
        ProgressStyle::with_template("{prefix:>16} [{bar:40}] t = {msg} ({elapsed})")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let mut progress = |p: lmc_sph::run::shear::Progress| {
        bar.set_prefix(p.scheme.name());
        bar.set_position((1000.0 * p.t / p.t_end) as u64);
        bar.set_message(format!("{:.3}", p.t));
    };
    let dist = DistributedOptions {
        overlap: args.overlap,
        ..Default::default()
    };
    let result = args
        .solve
        .threads
        .install(|| match (procs, args.configuration.dim) {
            (None, 2) => run_shear::<2>(&opts, Par::Rayon, &mut progress),
            (None, _) => run_shear::<3>(&opts, Par::Rayon, &mut progress),
            (Some(c), 2) => {
                run_shear_distributed::<2>(&opts, c.clone(), &dist, Par::Rayon, &mut progress)
            }
            (Some(c), _) => {
                run_shear_distributed::<3>(&opts, c.clone(), &dist, Par::Rayon, &mut progress)
            }
        });
    bar.finish_and_clear();
    let result = result??;
    if !speaks(procs) {
        return Ok(());
    }
    if let Some(c) = procs {
        println!(
            "{} processes (mpirun), output gathered to process 0",
            c.size()
        );
    }
    print_table(&result);
    println!(
        "wrote {}/summary.json, fig1.png, density_error.png, snapshots/",
        args.out.display()
    );
    Ok(())
}

fn print_table(r: &ShearResult) {
    let c = &r.options;
    println!(
        "Cartesian shear flow: N = {}, {} start (max |rho - 1| = {:.4} at t = 0), {}, h = {} x spacing, {} dt = {}, solver {} + {} ({}), tol {:e}",
        c.n,
        c.arrangement,
        r.initial_max_abs,
        c.kernel,
        c.h_factor,
        c.integrator,
        c.dt,
        c.solver.solver,
        c.solver.precond.map_or("default", |p| p.name()),
        c.solver.strategy,
        c.solver.krylov.rtol
    );
    println!();
    println!("| t | scheme | max abs | mean abs | rms | frac > 0.5 | frac > 1 |");
    println!("|---:|---|---:|---:|---:|---:|---:|");
    let times: Vec<f64> = r.runs[0]
        .times
        .iter()
        .map(|e| e.t)
        .filter(|t| (t * 4.0 - (t * 4.0).round()).abs() < 1e-9)
        .collect();
    for t in times {
        for run in &r.runs {
            if let Some(e) = run.times.iter().find(|e| (e.t - t).abs() < 1e-9) {
                println!(
                    "| {:.2} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} |",
                    t, run.scheme, e.max_abs, e.mean_abs, e.rms, e.frac_over_half, e.frac_over_one
                );
            }
        }
    }
    println!();
    println!(
        "| scheme | steps | solves | iterations mean | max | max true residual | solve s | run s |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for run in &r.runs {
        let s = &run.solves;
        println!(
            "| {} | {} | {} | {:.2} | {} | {:.2e} | {:.2} | {:.2} |",
            run.scheme,
            run.steps,
            s.count,
            s.iterations_mean,
            s.iterations_max,
            s.max_true_residual,
            s.seconds,
            run.seconds
        );
    }
}
