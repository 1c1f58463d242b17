//! The paper's Cartesian shear test (Fig. 1): box [0, 1]^D periodic, rho = 1, P = 0,
//! v = (0, sin 2 pi x[, 0]), m = 1/N, evolved by the standard and the mass-conserving schemes
//! from the same start. With P = 0 the exact flow is steady; the summation density should stay
//! at its initial value, and in the standard scheme it does not.

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use super::shear_options::ser_display;
pub use super::shear_options::ShearOptions;
pub(crate) use super::shear_options::{ser_schemes, ser_solver};
pub(crate) use super::shear_stepper::shear_snapshot;
use super::shear_stepper::LocalStepper;
pub(crate) use super::shear_stepper::{MakeStepper, ShearStart, ShearStepper};
use crate::diagnostics::{DensityError, SolveRecord, SolveSummary};
use crate::error::{Error, Result};
use crate::geometry::Domain;
use crate::integrate::Integrator;
use crate::io::snapshot::{read_snapshot, write_snapshot, Snapshot};
use crate::io::{
    plot_density_error, plot_fig1, write_json, DensityErrorOptions, DensityErrorSeries,
    Fig1Options, PanelData,
};
use crate::kernel::Kernel;
use crate::par::Par;
use crate::problems::{arrange, glass, shear_velocity, unit_box_particles, Arrangement};
use crate::scheme::{Scheme, SchemeKind, SchemeOptions};

/// One scheme's run.
#[derive(Clone, Debug, Serialize)]
pub struct ShearRun {
    /// The scheme.
    #[serde(serialize_with = "ser_display")]
    pub scheme: SchemeKind,
    /// Density errors at every diagnostic time.
    pub times: Vec<DensityError>,
    /// Summary of the solves (mass-conserving only; zero for the standard scheme).
    pub solves: SolveSummary,
    /// Every solve of the time loop.
    #[serde(skip)]
    pub records: Vec<SolveRecord>,
    /// Largest ||v - A xdot||_inf / ||v||_inf at the diagnostic times, by a fresh
    /// matrix-free application of A (mass-conserving only).
    pub output_residual_inf: f64,
    /// max |xdot_x| / max |xdot| over the diagnostic times (zero to round-off).
    pub max_xdot_x: f64,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
    /// Steps taken.
    pub steps: usize,
    /// Final positions (flat) and densities, and those at the figure time.
    #[serde(skip)]
    pub final_state: Option<Snapshot>,
    #[serde(skip)]
    figure: Option<FigureData>,
}

/// Positions (x, y) and densities for a Fig. 1 panel.
type FigureData = (Vec<[f64; 2]>, Vec<f64>);

/// Result of [`run_shear`].
#[derive(Clone, Debug, Serialize)]
pub struct ShearResult {
    /// One entry per scheme.
    pub runs: Vec<ShearRun>,
    /// The options used.
    pub options: ShearOptions,
    /// Quality of the initial arrangement: max |rho - 1| at t = 0.
    pub initial_max_abs: f64,
    /// Seconds spent making the initial condition.
    pub setup_seconds: f64,
}

/// Progress of a run, for progress bars.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// The scheme running.
    pub scheme: SchemeKind,
    /// Time reached.
    pub t: f64,
    /// End time.
    pub t_end: f64,
}

/// The snapshot file stem, e.g. `mass-conserving_t1.000`.
pub fn snapshot_stem(scheme: SchemeKind, t: f64) -> String {
    format!("{}_t{:.3}", scheme.name(), t)
}

/// The initial positions of the shear test.
pub fn initial_positions<const D: usize>(opts: &ShearOptions) -> Result<Vec<[f64; D]>> {
    match opts.arrangement {
        Arrangement::Glass => {
            let p = glass::<D>(opts.n, opts.seed, opts.kernel, opts.h_factor, &opts.glass)?.0;
            let order = crate::neighbours::hilbert_order(&p)?;
            Ok(order.into_iter().map(|i| p[i]).collect())
        }
        a => arrange::<D>(a, opts.n, opts.seed),
    }
}

/// Runs the shear test for every scheme of `opts`, writing snapshots, `summary.json` and the
/// figures when `opts.out` is set. Errors before any work for bad options; a failure mid-run
/// is [`Error::RunStopped`] with the time, the step and the cause, and keeps what was written.
///
/// ```
/// use lmc_sph::problems::Arrangement;
/// use lmc_sph::run::{run_shear, ShearOptions};
/// use lmc_sph::Par;
/// // The paper's test, small and short: 900 particles to t = 1, nothing written.
/// let opts = ShearOptions {
///     n: 900,
///     arrangement: Arrangement::Perturbed,
///     t_end: 1.0,
///     ..Default::default()
/// };
/// let result = run_shear::<2>(&opts, Par::Rayon, &mut |_| {}).unwrap();
/// let [standard, conserving] = &result.runs[..] else { panic!("two schemes") };
/// // The growth of the mean density error over one dynamical time.
/// let growth = |run: &lmc_sph::run::ShearRun| {
///     run.times.last().unwrap().mean_abs / run.times[0].mean_abs
/// };
/// assert!(growth(standard) > 2.0); // 2.6 for this start
/// assert!(growth(conserving) < 1.2); // 1.09
/// assert!(conserving.solves.max_true_residual <= 1e-10);
/// ```
pub fn run_shear<const D: usize>(
    opts: &ShearOptions,
    par: Par,
    progress: &mut (dyn FnMut(Progress) + Send),
) -> Result<ShearResult> {
    let kernel = Kernel::new(opts.kernel, D)?;
    let domain = Domain::<D>::periodic_unit();
    let concurrent = par == Par::Rayon;
    run_shear_with::<D>(
        opts,
        true,
        concurrent,
        progress,
        &mut |opts, kind, start| {
            let scheme_cfg = SchemeOptions {
                kind,
                velocity: opts.velocity,
                gradient: opts.gradient,
                solver: opts.solver,
            };
            let field: crate::scheme::VelocityField<D> =
                Arc::new(|x: &[f64; D], _t: f64| shear_velocity(x));
            let mut scheme = Scheme::new(
                scheme_cfg,
                domain,
                kernel,
                start.masses.clone(),
                start.h.clone(),
                Some(field),
                par,
            )?;
            scheme.set_particle_velocity(&start.xdot)?;
            let integrator = Integrator::new(opts.integrator, start.x.len(), start.v.len());
            Ok(Box::new(LocalStepper {
                scheme,
                integrator,
                x: start.x.clone(),
                v: start.v.clone(),
            }))
        },
    )
}

/// Up to this many particles the schemes of a run may step at once: one scheme's loops
/// leave cores idle at such sizes (the triangular sweeps and the factorisation run on one
/// thread below 12,500 rows), and two configurations of them are small.
pub const CONCURRENT_SCHEMES_MAX_N: usize = 100_000;

/// [`run_shear`] with the stepper that `make` builds for each scheme; `writes`: whether this
/// process writes the outputs (every process of a distributed run computes the same result,
/// one writes it); `concurrent`: whether the schemes may step at once (on rayon, up to
/// [`CONCURRENT_SCHEMES_MAX_N`] particles; each scheme's bits do not depend on it).
pub(crate) fn run_shear_with<'a, const D: usize>(
    opts: &ShearOptions,
    writes: bool,
    concurrent: bool,
    progress: &mut (dyn FnMut(Progress) + Send),
    make: &mut MakeStepper<'a, D>,
) -> Result<ShearResult> {
    opts.validate_for(D, writes)?;
    let setup = Instant::now();
    // The start: a snapshot, or the initial condition.
    let restart = opts.restart.as_deref().map(read_snapshot).transpose()?;
    let (x0, masses, h, t0, step0, xdot0, schemes) = match &restart {
        Some(s) => {
            if s.meta.dimension != D {
                return Err(Error::invalid(
                    "restart",
                    format!("snapshot is {}-dimensional", s.meta.dimension),
                ));
            }
            let kind: SchemeKind = s.meta.scheme.parse()?;
            (
                s.positions.clone(),
                s.masses.clone(),
                s.h.clone(),
                s.meta.time,
                s.meta.step,
                Some(s.xdot.clone()),
                vec![kind],
            )
        }
        None => {
            let pos = initial_positions::<D>(opts)?;
            let p = unit_box_particles(pos, opts.h_factor)?;
            let x: Vec<f64> = p.positions().iter().flatten().copied().collect();
            (
                x,
                p.masses().to_vec(),
                p.h().to_vec(),
                0.0,
                0,
                None,
                opts.schemes.clone(),
            )
        }
    };
    let setup_seconds = setup.elapsed().as_secs_f64();
    // The preconditioner that runs, named as such in the summary.
    let mut resolved = opts.clone();
    resolved.solver.precond = Some(opts.solver.precond_for(D, masses.len()));
    let opts = &resolved;
    let mut steppers = Vec::with_capacity(schemes.len());
    for &kind in &schemes {
        let v: Vec<f64> = match &restart {
            Some(s) => s.v.clone(),
            None => x0
                .chunks_exact(D)
                .flat_map(|c| shear_velocity::<D>(&std::array::from_fn(|k| c[k])))
                .collect(),
        };
        let start = ShearStart {
            x: x0.clone(),
            xdot: xdot0.clone().unwrap_or_else(|| v.clone()),
            v,
            masses: masses.clone(),
            h: h.clone(),
        };
        steppers.push((kind, make(opts, kind, &start)?));
    }
    let run_one = |(kind, stepper): &mut (SchemeKind, Box<dyn ShearStepper<D> + Send + 'a>),
                   progress: &mut dyn FnMut(Progress)| {
        time_loop::<D>(opts, &mut **stepper, *kind, t0, step0, writes, progress)
    };
    let runs = if concurrent && steppers.len() > 1 && masses.len() <= CONCURRENT_SCHEMES_MAX_N {
        // Every scheme runs to its end; the first error in the schemes' order is the run's.
        let shared = Mutex::new(progress);
        let report = |p: Progress| (*shared.lock().expect("a progress report panicked"))(p);
        let done: Vec<Result<ShearRun>> = steppers
            .par_iter_mut()
            .map(|s| run_one(s, &mut |p| report(p)))
            .collect();
        done.into_iter().collect::<Result<Vec<_>>>()?
    } else {
        let mut runs = Vec::with_capacity(steppers.len());
        for s in &mut steppers {
            runs.push(run_one(s, &mut *progress)?);
        }
        runs
    };
    let initial_max_abs = runs
        .iter()
        .filter_map(|run| run.times.first())
        .find(|first| first.t == 0.0)
        .map_or(f64::NAN, |first| first.max_abs);
    let result = ShearResult {
        runs,
        options: opts.clone(),
        initial_max_abs,
        setup_seconds,
    };
    if let (Some(out), true) = (&opts.out, writes) {
        write_outputs(out, &result)?;
    }
    Ok(result)
}

/// The diagnostic and snapshot times after `t` up to `t_end`, merged.
fn next_output(opts: &ShearOptions, t: f64) -> f64 {
    let eps = 1e-9 * opts.dt;
    let k = ((t + eps) / opts.diag_every).floor() + 1.0;
    let mut next = (k * opts.diag_every).min(opts.t_end);
    for &s in &opts.snapshot_times {
        if s > t + eps && s < next {
            next = s;
        }
    }
    next
}

fn is_snapshot_time(opts: &ShearOptions, t: f64) -> bool {
    let eps = 1e-9 * opts.dt;
    opts.snapshot_times.iter().any(|&s| (s - t).abs() <= eps) || (t - opts.t_end).abs() <= eps
}

#[allow(clippy::too_many_arguments)]
fn time_loop<const D: usize>(
    opts: &ShearOptions,
    stepper: &mut dyn ShearStepper<D>,
    kind: SchemeKind,
    t0: f64,
    step0: usize,
    writes: bool,
    progress: &mut dyn FnMut(Progress),
) -> Result<ShearRun> {
    let start = Instant::now();
    let mut run = ShearRun {
        scheme: kind,
        times: Vec::new(),
        solves: SolveSummary::default(),
        records: Vec::new(),
        output_residual_inf: 0.0,
        max_xdot_x: 0.0,
        seconds: 0.0,
        steps: 0,
        final_state: None,
        figure: None,
    };
    let (mut t, mut step) = (t0, step0);
    let stopped = |t: f64, step: usize, e: Error| Error::RunStopped {
        scheme: kind.name().into(),
        t,
        step,
        source: Box::new(e),
    };
    let eps = 1e-9 * opts.dt;
    loop {
        // Output at this time: diagnostics, snapshot, figure data.
        let snap = stepper
            .output(opts, kind, t, step)
            .map_err(|e| stopped(t, step, e))?;
        run.times.push(DensityError::of(t, &snap.rho, 1.0));
        run.output_residual_inf = run.output_residual_inf.max(snap.meta.true_residual_inf);
        let xmax = snap.xdot.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let xx = snap
            .xdot
            .iter()
            .step_by(D)
            .fold(0.0f64, |a, b| a.max(b.abs()));
        if xmax > 0.0 {
            run.max_xdot_x = run.max_xdot_x.max(xx / xmax);
        }
        if (t - opts.figure_time).abs() <= eps {
            let pos = snap
                .positions
                .chunks_exact(D)
                .map(|c| [c[0], c[1]])
                .collect();
            run.figure = Some((pos, snap.rho.clone()));
        }
        let written = match (&opts.out, writes && is_snapshot_time(opts, t)) {
            (Some(out), true) => {
                let csv = out
                    .join("snapshots")
                    .join(format!("{}.csv", snapshot_stem(kind, t)));
                write_snapshot(&csv, &snap)
            }
            _ => Ok(()),
        };
        stepper.settle(written)?;
        progress(Progress {
            scheme: kind,
            t,
            t_end: opts.t_end,
        });
        let done = t >= opts.t_end - eps;
        if done {
            run.final_state = Some(snap);
            break;
        }
        // Steps up to the next output time, landing on it exactly.
        let target = next_output(opts, t);
        while t < target - eps {
            let mut dt = opts.dt;
            if let Some(c) = opts.courant {
                dt = stepper.courant_dt(c, opts.dt)?;
            }
            let land = t + dt >= target - eps;
            if land {
                dt = target - t;
            }
            stepper.step(t, dt).map_err(|e| stopped(t, step, e))?;
            step += 1;
            run.steps += 1;
            t = if land { target } else { t + dt };
        }
    }
    run.records = stepper.records();
    run.solves = SolveSummary::of(&run.records);
    run.seconds = start.elapsed().as_secs_f64();
    Ok(run)
}

fn write_outputs(out: &Path, r: &ShearResult) -> Result<()> {
    write_json(&out.join("summary.json"), r)?;
    let series: Vec<DensityErrorSeries> = r
        .runs
        .iter()
        .map(|run| DensityErrorSeries {
            label: format!("{} SPH", run.scheme.name()),
            max_abs: run.times.iter().map(|e| (e.t, e.max_abs)).collect(),
            mean_abs: run.times.iter().map(|e| (e.t, e.mean_abs)).collect(),
        })
        .collect();
    plot_density_error(
        &out.join("density_error.png"),
        &series,
        &DensityErrorOptions::default(),
    )?;
    let panels: Vec<(&ShearRun, &FigureData)> = r
        .runs
        .iter()
        .filter_map(|run| run.figure.as_ref().map(|f| (run, f)))
        .collect();
    if let [a, b] = panels.as_slice() {
        let ta = format!("{} SPH", a.0.scheme.name());
        let tb = format!("{} SPH", b.0.scheme.name());
        plot_fig1(
            &out.join("fig1.png"),
            &PanelData {
                title: &ta,
                positions: &a.1 .0,
                values: &a.1 .1,
            },
            &PanelData {
                title: &tb,
                positions: &b.1 .0,
                values: &b.1 .1,
            },
            &Fig1Options {
                time: Some(r.options.figure_time),
                ..Default::default()
            },
        )?;
    }
    Ok(())
}
