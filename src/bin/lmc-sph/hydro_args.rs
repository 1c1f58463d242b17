//! The flags every hydrodynamic subcommand shares (`sod`, `gresho`, `ring`), flattened into each,
//! and the progress bar of their runs.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use lmc_sph::distributed::Processes;
use lmc_sph::hydro::{EquationOfState, HydroOptions, ViscosityOptions, ViscositySwitch};
use lmc_sph::integrate::IntegratorKind;
use lmc_sph::prelude::*;
use lmc_sph::run::hydro::hydro_solver;
use lmc_sph::run::hydro::{HydroProgress, HydroRunOptions};
use lmc_sph::solver::SolverOptions;

use crate::parse::{named, positive};
use crate::shear::Schemes;
use crate::solver_args::SolverArgs;

/// Scheme, kernel, integrator, solver, time stepping, viscosity and output of a
/// hydrodynamic run.
#[derive(Debug, Clone, Args)]
pub struct HydroArgs {
    /// Schemes to run.
    #[arg(long, value_enum, default_value_t = Schemes::Both)]
    pub scheme: Schemes,
    /// Kernel [default: wendland-c4 for sod, gaussian for gresho].
    #[arg(long, value_parser = named::<KernelKind>())]
    pub kernel: Option<KernelKind>,
    /// Smoothing length over the particle spacing [default: 1.8 for sod (1.5 in 3D), 1 for
    /// gresho, ring and kh].
    #[arg(long, allow_negative_numbers = true, value_parser = positive)]
    pub h_factor: Option<f64>,
    /// Time integrator.
    #[arg(long, default_value = "midpoint", value_parser = named::<IntegratorKind>())]
    pub integrator: IntegratorKind,
    #[command(flatten)]
    pub solve: SolverArgs,
    /// End time [default: the problem's].
    #[arg(long, allow_negative_numbers = true, value_parser = positive)]
    pub t_end: Option<f64>,
    /// The largest time step (the Courant and acceleration criteria choose smaller ones).
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true, value_parser = positive)]
    pub dt: f64,
    /// Courant number C of dt = C h / max v_sig, in (0, 1].
    #[arg(long, default_value_t = 0.3, allow_negative_numbers = true)]
    pub courant: f64,
    /// Adiabatic index of the ideal gas.
    #[arg(long, default_value_t = 5.0 / 3.0, allow_negative_numbers = true)]
    pub gamma: f64,
    /// Artificial viscosity switch; `ring` takes a comma-separated list and runs each
    /// [default: constant; ring: balsara,cullen-dehnen].
    #[arg(long, value_delimiter = ',', value_parser = named::<ViscositySwitch>())]
    pub viscosity: Vec<ViscositySwitch>,
    /// Viscosity alpha (0 switches it off) [default: the switch's].
    #[arg(long, allow_negative_numbers = true)]
    pub alpha: Option<f64>,
    /// Output directory [default: out/<problem>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write every snapshot as VTK (.vtu, with a .pvd series) for ParaView.
    #[arg(long)]
    pub vtk: bool,
    /// Continue one scheme from a snapshot CSV of an earlier run of the same problem and
    /// flags (it ends bit-identical to that run).
    #[arg(long)]
    pub restart: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl HydroArgs {
    /// The library's options over the problem's `defaults` (its end time, kernel and h factor),
    /// writing to `out` unless --out says otherwise.
    /// Spread over `procs` under mpirun (the first process writes `out`).
    pub fn options(
        &self,
        defaults: &HydroRunOptions,
        out: &str,
        procs: &crate::Processes,
    ) -> HydroRunOptions {
        let t_end = defaults.t_end;
        let viscosity = self.viscosities(&[defaults.hydro.viscosity])[0];
        HydroRunOptions {
            schemes: self.scheme.kinds(),
            kernel: self.kernel.unwrap_or(defaults.kernel),
            h_factor: self.h_factor.unwrap_or(defaults.h_factor),
            integrator: self.integrator,
            solver: hydro_solver(self.solve.options(SolverOptions::default().restart)),
            t_end: self.t_end.unwrap_or(t_end),
            dt_max: self.dt,
            hydro: HydroOptions {
                eos: EquationOfState::IdealGas { gamma: self.gamma },
                viscosity,
                courant: self.courant,
                ..Default::default()
            },
            diag_every: self.t_end.unwrap_or(t_end) / 20.0,
            out: Some(self.out.clone().unwrap_or_else(|| PathBuf::from(out))),
            vtk: self.vtk,
            restart: self.restart.clone(),
            ..defaults.clone()
        }
        .spread_over(procs.clone().map_or_else(Default::default, Processes::over))
    }

    /// The viscosities asked for (`defaults` without --viscosity), each with --alpha when
    /// given.
    pub fn viscosities(&self, defaults: &[ViscosityOptions]) -> Vec<ViscosityOptions> {
        let mut v: Vec<ViscosityOptions> = if self.viscosity.is_empty() {
            defaults.to_vec()
        } else {
            self.viscosity
                .iter()
                .map(|&s| ViscosityOptions::for_switch(s))
                .collect()
        };
        if let Some(a) = self.alpha {
            for o in &mut v {
                o.alpha = a;
            }
        }
        v
    }

    /// Refuses more than one --viscosity for a problem that runs one.
    pub fn single_viscosity(&self, problem: &str) -> std::result::Result<(), crate::Failure> {
        if self.viscosity.len() > 1 {
            return Err(crate::Failure::Input(lmc_sph::error::Error::invalid(
                "viscosity",
                format!("{problem} runs one switch (a list is for ring)"),
            )));
        }
        Ok(())
    }

    /// A progress bar (hidden with --quiet or when stdout is not a terminal) and the
    /// callback that moves it: simulated time, steps per second, mean CG iterations.
    pub fn progress(&self) -> (ProgressBar, impl FnMut(HydroProgress)) {
        let bar = if self.quiet || !std::io::stdout().is_terminal() {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(1000)
        };
        bar.set_style(
            ProgressStyle::with_template("{prefix:>16} [{bar:32}] {msg} ({elapsed})")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        let b = bar.clone();
        let callback = move |p: HydroProgress| {
            b.set_prefix(p.scheme.name());
            b.set_position((1000.0 * p.t / p.t_end) as u64);
            let rate = if p.seconds > 0.0 {
                p.steps as f64 / p.seconds
            } else {
                0.0
            };
            let its = if p.scheme == SchemeKind::MassConserving {
                format!(", {:.1} CG it/solve", p.mean_iterations)
            } else {
                String::new()
            };
            b.set_message(format!("t = {:.3}, {rate:.1} steps/s{its}", p.t));
        };
        (bar, callback)
    }
}

/// Where a run stopped before its end ("—" when it reached it), for the result tables.
pub fn stopped(run: &lmc_sph::run::hydro::HydroRun) -> String {
    run.stopped
        .as_ref()
        .map_or("—".into(), |s| format!("t = {:.3}: {}", s.t, s.reason))
}

/// The conservation table of a set of runs.
pub fn print_conservation(runs: &[&lmc_sph::run::hydro::HydroRun]) {
    println!("| scheme | steps | solves | CG it mean | mass drift | momentum drift | angular momentum drift | energy drift | run s |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in runs {
        println!(
            "| {} | {} | {} | {:.2} | {:.1e} | {:.1e} | {:.1e} | {:.1e} | {:.1} |",
            r.scheme,
            r.steps,
            r.solves.count,
            r.solves.iterations_mean,
            r.drifts.mass,
            r.drifts.momentum,
            r.drifts.angular_momentum,
            r.drifts.energy,
            r.seconds
        );
    }
}
