//! `lmc-sph solve`: solve A xdot = v with one solver / preconditioner pair or all of them.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use lmc_sph::io::write_json;
use lmc_sph::prelude::*;
use lmc_sph::problems::{random_field, shear_velocity};
use lmc_sph::velocity::default_preconditioner;
use serde::Serialize;
use serde_json::json;

use crate::configuration::{self, ConfigurationArgs};
use crate::parse::finite;
use crate::solver_args::SolverArgs;
use crate::{speaks, Failure, Processes};
use lmc_sph::distributed::{
    Comm, DistributedOptions, DistributedSolver, LocalSystem, OwnedParticles,
};

/// The fluid velocity the system is solved for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Field {
    /// The paper's shear flow v = (0, sin 2 pi x[, 0]).
    Shear,
    /// Every component uniform in [-1, 1), seeded by --seed (the hard case for a solver).
    Random,
}

/// Flags of `lmc-sph solve`.
#[derive(Debug, Clone, Args)]
pub struct SolveArgs {
    #[command(flatten)]
    pub configuration: ConfigurationArgs,
    /// Move the particles along the exact shear map y <- y + T sin(2 pi x) first (the
    /// ill-conditioned configurations met in practice).
    #[arg(long, value_name = "T", default_value_t = 0.0, allow_negative_numbers = true, value_parser = finite)]
    pub sheared_to: f64,
    #[command(flatten)]
    pub solve: SolverArgs,
    /// Restart length of GMRES(m).
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..))]
    pub restart: u64,
    /// The fluid velocity v.
    #[arg(long, value_enum, default_value_t = Field::Shear)]
    pub field: Field,
    /// Run every applicable solver x preconditioner pair (exits 0 even if some fail).
    #[arg(long)]
    pub all: bool,
    /// Write particles.csv (with rho, v, xdot), meta.json and stats.json into this directory.
    #[arg(long, value_name = "DIR")]
    pub export: Option<PathBuf>,
    /// Print the rows as a JSON array instead of a table.
    #[arg(long)]
    pub json: bool,
}

impl Field {
    /// The command-line name.
    fn name(self) -> &'static str {
        match self {
            Field::Shear => "shear",
            Field::Random => "random",
        }
    }
}

/// One row of the table / of the `--json` array.
#[derive(Debug, Clone, Serialize)]
struct Row {
    solver: String,
    precond: String,
    iterations: usize,
    applications: usize,
    setup_s: f64,
    solve_s: f64,
    true_residual: f64,
    reason: String,
    /// The max-norm residual, shown in the table only.
    #[serde(skip)]
    true_residual_inf: f64,
    /// Only for a pair that failed before its solver ran (a failed factorisation, say).
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

/// The outcome of one pair.
struct Run {
    row: Row,
    stats: Option<SolveStats>,
    xdot: Option<Vec<f64>>,
    failure: Option<Error>,
}

/// Runs the subcommand in the dimension asked for.
pub fn run(args: &SolveArgs, procs: &Processes) -> std::result::Result<(), Failure> {
    args.solve
        .threads
        .install(|| match args.configuration.dim {
            2 => run_dim::<2>(args, procs),
            3 => run_dim::<3>(args, procs),
            d => Err(Failure::Input(Error::invalid(
                "dimension",
                format!("{d} (2 or 3)"),
            ))),
        })?
}

/// The fluid velocity at every particle, row-major N x D.
fn velocity<const D: usize>(config: &Configuration<D>, field: Field, seed: u64) -> Vec<f64> {
    match field {
        Field::Shear => config
            .particles()
            .positions()
            .iter()
            .flat_map(shear_velocity)
            .collect(),
        Field::Random => random_field(config.len() * D, seed),
    }
}

/// This process's part of a distributed solve: its particles and local system.
type Share<const D: usize> = (std::sync::Arc<dyn Comm>, OwnedParticles<D>, LocalSystem<D>);

/// The configuration spread over the processes (ids: the configuration's indices).
fn share<const D: usize>(
    comm: &std::sync::Arc<dyn Comm>,
    c: &Configuration<D>,
) -> Result<Share<D>> {
    let x: Vec<f64> = c
        .particles()
        .positions()
        .iter()
        .flatten()
        .copied()
        .collect();
    let zeros = vec![0.0; x.len()];
    let (m, h) = (c.particles().masses(), c.particles().h());
    let (own, _) = OwnedParticles::<D>::distribute(&**comm, &x, &zeros, &zeros, m, h, c.domain())?;
    let local = LocalSystem::build(
        &**comm,
        &own,
        *c.domain(),
        *c.kernel(),
        Par::Rayon,
        DistributedOptions::default().max_halo_ratio,
    )?;
    Ok((comm.clone(), own, local))
}

/// The distributed solve of `v` (whole, replicated) from zero; xdot gathered whole.
fn solve_shared<const D: usize>(
    (comm, own, local): &Share<D>,
    opts: VelocitySolverOptions,
    v: &[f64],
    xdot: &mut [f64],
) -> Result<SolveStats> {
    let mut solver = DistributedSolver::new(opts, Par::Rayon, comm.clone())?;
    let vo: Vec<f64> = own
        .ids
        .iter()
        .flat_map(|&i| v[i as usize * D..(i as usize + 1) * D].iter().copied())
        .collect();
    let mut xo = vec![0.0; vo.len()];
    let result = solver.solve(local, &vo, &mut xo, D);
    let mine: Vec<f64> = own
        .ids
        .iter()
        .enumerate()
        .flat_map(|(k, &i)| std::iter::once(i as f64).chain(xo[k * D..(k + 1) * D].iter().copied()))
        .collect();
    let mut all = Vec::new();
    comm.all_gather_varcount(&mine, &mut all);
    for rec in all.chunks_exact(D + 1) {
        let i = rec[0] as usize;
        xdot[i * D..(i + 1) * D].copy_from_slice(&rec[1..]);
    }
    result
}

fn solve_pair<const D: usize>(
    config: &Configuration<D>,
    args: &SolveArgs,
    v: &[f64],
    method: SolverKind,
    precond: PrecondKind,
    shared: Option<&Share<D>>,
) -> Result<Run> {
    let opts = VelocitySolverOptions {
        solver: method,
        precond: Some(precond),
        ..args.solve.options(args.restart as usize)
    };
    // Invalid options or an unsound pair are input errors, not rows.
    let mut solver = VelocitySolver::new(opts, Par::Rayon)?;
    let mut xdot = vec![0.0; v.len()];
    // Over processes every method but the direct one (a factorisation of the whole matrix:
    // it runs on each process's copy of the configuration).
    let outcome = match shared {
        Some(s) if method != SolverKind::Direct => solve_shared(s, opts, v, &mut xdot),
        _ => solver.solve(config, v, &mut xdot, D),
    };
    let row_of = |s: &SolveStats, reason: String| Row {
        solver: method.name().into(),
        precond: if method == SolverKind::Direct {
            s.precond.clone()
        } else {
            precond.name().into()
        },
        iterations: s.iterations,
        applications: s.operator_applications,
        setup_s: s.setup_seconds,
        solve_s: s.solve_seconds,
        true_residual: s.true_residual,
        reason,
        true_residual_inf: s.true_residual_inf,
        error: None,
    };
    Ok(match outcome {
        Ok(stats) => Run {
            row: row_of(
                &stats,
                stats.reason.map_or("converged", |r| r.name()).into(),
            ),
            stats: Some(stats),
            xdot: Some(xdot),
            failure: None,
        },
        Err(Error::Solver { reason, stats }) => Run {
            row: row_of(&stats, reason.name().into()),
            stats: Some(*stats.clone()),
            xdot: None,
            failure: Some(Error::Solver { reason, stats }),
        },
        Err(e) => Run {
            row: Row {
                solver: method.name().into(),
                precond: precond.name().into(),
                iterations: 0,
                applications: 0,
                setup_s: 0.0,
                solve_s: 0.0,
                true_residual: f64::NAN,
                reason: "error".into(),
                true_residual_inf: f64::NAN,
                error: Some(e.to_string()),
            },
            stats: None,
            xdot: None,
            failure: Some(e),
        },
    })
}

/// The table of the pairs, and what its columns mean.
fn print_table<const D: usize>(rows: &[Row], config: &Configuration<D>) {
    println!(
        "{:<9} {:<13} {:>6} {:>6} {:>9} {:>9} {:>10} {:>10}  reason",
        "solver", "precond", "iters", "apps", "setup s", "solve s", "res (2)", "res (max)"
    );
    for r in rows {
        println!(
            "{:<9} {:<13} {:>6} {:>6} {:>9.4} {:>9.4} {:>10.3e} {:>10.3e}  {}",
            r.solver,
            r.precond,
            r.iterations,
            r.applications,
            r.setup_s,
            r.solve_s,
            r.true_residual,
            r.true_residual_inf,
            match &r.error {
                Some(e) => format!("{}: {e}", r.reason),
                None => r.reason.clone(),
            }
        );
    }
    println!(
        "iters: Krylov iterations; apps: operator applications, the final check included \
         (GMRES and BiCGSTAB apply it more than once an iteration); res: the relative residual \
         ||v - A xdot|| / ||v|| by a fresh application of A, in the 2-norm and the max norm"
    );
    let symmetric = |r: &Row| r.solver == "cg" || r.solver == "minres";
    let jacobi_is_none = rows.iter().any(|r| r.precond == "jacobi" && symmetric(r))
        && config.particles().uniform_mass().is_some()
        && config.particles().has_uniform_h();
    if jacobi_is_none {
        println!(
            "cg and minres + jacobi do what they do with none here: with equal masses and one \
             h, the diagonal of S, m_i^2 W(0), is one constant, and a constant scaling changes \
             neither method's iterates"
        );
    }
}

fn run_dim<const D: usize>(
    args: &SolveArgs,
    procs: &Processes,
) -> std::result::Result<(), Failure> {
    // Check the single pair before building anything.
    let solver = args.solve.solver;
    let single = args
        .solve
        .precond
        .unwrap_or_else(|| default_preconditioner(solver, D, args.configuration.n));
    if !args.all && !solver.accepts(single) {
        let ok: Vec<&str> = PrecondKind::ALL
            .into_iter()
            .filter(|&p| solver.accepts(p))
            .map(|p| p.name())
            .collect();
        return Err(Failure::Input(Error::invalid(
            "preconditioner",
            format!(
                "{single} does not suit {} (it accepts: {})",
                solver,
                ok.join(", ")
            ),
        )));
    }
    let built = configuration::build::<D>(&args.configuration, args.sheared_to)?;
    let c = &built.config;
    let v = velocity(c, args.field, args.configuration.seed);

    let pairs: Vec<(SolverKind, PrecondKind)> = if args.all {
        lmc_sph::solver::sound_pairs()
    } else {
        vec![(solver, single)]
    };

    let shared = procs.as_ref().map(|comm| share(comm, c)).transpose()?;
    let speak = speaks(procs);
    if !args.json && speak {
        if let Some(comm) = procs {
            println!(
                "{} processes (mpirun): the Krylov solves distributed (each process's block of \
                 the preconditioner with its halo), the direct one on every process",
                comm.size()
            );
        }
        let (nmin, nmean, nmax) = c.neighbours().count_stats();
        println!(
            "{D}D, N = {}, {} (seed {}), sheared to T = {}, kernel {}, h = {} ({} x spacing), \
             neighbours a particle (itself included) min/mean/max {nmin}/{nmean:.1}/{nmax}, \
             field {}, tol {:e}, operator {}",
            c.len(),
            args.configuration
                .arrangement_or(configuration::DEFAULT_ARRANGEMENT),
            args.configuration.seed,
            args.sheared_to,
            c.kernel().name(),
            c.particles().h()[0],
            args.configuration.h_factor,
            args.field.name(),
            args.solve.tol,
            args.solve.strategy,
        );
    }
    let mut runs = Vec::with_capacity(pairs.len());
    for (m, p) in pairs {
        runs.push(solve_pair(c, args, &v, m, p, shared.as_ref())?);
    }
    let rows: Vec<Row> = runs.iter().map(|r| r.row.clone()).collect();
    if !speak {
    } else if args.json {
        let text = serde_json::to_string_pretty(&rows)
            .map_err(|e| Failure::Input(Error::invalid("json", e.to_string())))?;
        println!("{text}");
    } else {
        print_table(&rows, c);
    }

    if let (Some(dir), true) = (&args.export, speak) {
        // The exported xdot: the single pair's, or with --all the first pair that converged.
        let chosen = runs.iter().position(|r| r.xdot.is_some());
        let xdot = chosen.and_then(|k| runs[k].xdot.clone());
        let axes = configuration::axis_names::<D>();
        let mut extra = vec![("rho".to_string(), c.density().to_vec())];
        for (k, a) in axes.iter().enumerate() {
            extra.push((
                format!("v{a}"),
                (0..c.len()).map(|i| v[i * D + k]).collect(),
            ));
        }
        for (k, a) in axes.iter().enumerate() {
            let col = match &xdot {
                Some(x) => (0..c.len()).map(|i| x[i * D + k]).collect(),
                None => vec![f64::NAN; c.len()],
            };
            extra.push((format!("xdot_{a}"), col));
        }
        let mut meta = configuration::meta(c, &args.configuration);
        meta["sheared_to"] = json!(args.sheared_to);
        meta["field"] = json!(args.field.name());
        meta["tol"] = json!(args.solve.tol);
        configuration::export_common(dir, c, &meta, &extra)?;
        let stats = json!({
            "exported": chosen.map(|k| json!({
                "solver": runs[k].row.solver,
                "precond": runs[k].row.precond,
            })),
            "runs": runs.iter().map(|r| json!({
                "row": r.row,
                "stats": r.stats,
            })).collect::<Vec<_>>(),
        });
        write_json(&dir.join("stats.json"), &stats)?;
        if !args.json {
            println!(
                "exported particles.csv, meta.json, stats.json to {}",
                dir.display()
            );
        }
    }

    if !args.all {
        if let Some(e) = runs.into_iter().next().and_then(|r| r.failure) {
            return Err(e.into());
        }
    }
    Ok(())
}
