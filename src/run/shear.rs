//! The paper's Cartesian shear test (Fig. 1): box [0, 1]^D periodic, rho = 1, P = 0,
//! v = (0, sin 2 pi x[, 0]), m = 1/N, evolved by the standard and the mass-conserving schemes
//! from the same start. With P = 0 the exact flow is steady; the summation density should stay
//! at its initial value, and in the standard scheme it does not.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use crate::diagnostics::{DensityError, SolveRecord, SolveSummary};
use crate::error::{check_positive_value, Error, Result};
use crate::geometry::Domain;
use crate::gradient::GradientKind;
use crate::integrate::{Integrator, IntegratorKind};
use crate::io::snapshot::{
    read_snapshot, write_snapshot, BoxMeta, KernelMeta, Snapshot, SnapshotMeta,
};
use crate::io::{
    plot_density_error, plot_fig1, write_json, DensityErrorOptions, DensityErrorSeries,
    Fig1Options, PanelData,
};
use crate::kernel::{Kernel, KernelKind};
use crate::operator::Strategy;
use crate::par::Par;
use crate::problems::{
    arrange, glass, shear_velocity, unit_box_particles, Arrangement, GlassOptions,
};
use crate::scheme::{Scheme, SchemeKind, SchemeOptions, VelocityMode};
use crate::velocity::{true_residual, VelocitySolver, VelocitySolverOptions};

/// Everything the shear run uses. The defaults reproduce the paper: N = 4000 in 2D, a glass
/// start, the Gaussian at h = 1/sqrt(N), midpoint RK2 with dt = 0.01 to t = 2.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShearOptions {
    /// Particle count.
    pub n: usize,
    /// Initial arrangement.
    #[serde(serialize_with = "ser_display")]
    pub arrangement: Arrangement,
    /// Seed of the arrangement.
    pub seed: u64,
    /// Kernel.
    #[serde(serialize_with = "ser_display")]
    pub kernel: KernelKind,
    /// h over the mean spacing N^(-1/D).
    pub h_factor: f64,
    /// End time.
    pub t_end: f64,
    /// Time step (the largest, with a Courant number).
    pub dt: f64,
    /// Courant number C for dt = C h / max |xdot| (capped by `dt`); `None`: fixed dt.
    pub courant: Option<f64>,
    /// Integrator.
    #[serde(serialize_with = "ser_display")]
    pub integrator: IntegratorKind,
    /// Eq. (1) solver of the mass-conserving scheme.
    #[serde(serialize_with = "ser_solver")]
    pub solver: VelocitySolverOptions,
    /// Prescribed or evolved fluid velocity.
    #[serde(serialize_with = "ser_display")]
    pub velocity: VelocityMode,
    /// Gradient estimate of the evolved velocity.
    #[serde(serialize_with = "ser_display")]
    pub gradient: GradientKind,
    /// The schemes to run, in order.
    #[serde(serialize_with = "ser_schemes")]
    pub schemes: Vec<SchemeKind>,
    /// Interval of the density diagnostics.
    pub diag_every: f64,
    /// Times of snapshots (t = 0, 1, 2 and the end by default).
    pub snapshot_times: Vec<f64>,
    /// Time of the Fig. 1 panels.
    pub figure_time: f64,
    /// Output directory (`None`: nothing written).
    pub out: Option<PathBuf>,
    /// Restart one scheme from this snapshot CSV instead of the initial condition.
    pub restart: Option<PathBuf>,
    /// Glass relaxation options.
    #[serde(skip)]
    pub glass: GlassOptions,
}

fn ser_display<T: std::fmt::Display, S: serde::Serializer>(
    t: &T,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(&t.to_string())
}
pub(crate) fn ser_schemes<S: serde::Serializer>(
    v: &[SchemeKind],
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeSeq;
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for k in v {
        seq.serialize_element(k.name())?;
    }
    seq.end()
}
pub(crate) fn ser_solver<S: serde::Serializer>(
    c: &VelocitySolverOptions,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(5))?;
    m.serialize_entry("solver", c.solver.name())?;
    m.serialize_entry("precond", &c.precond.map(|p| p.name()))?;
    m.serialize_entry("strategy", c.strategy.name())?;
    m.serialize_entry("tol", &c.krylov.rtol)?;
    m.serialize_entry("max_iter", &c.krylov.max_iter)?;
    m.end()
}

impl Default for ShearOptions {
    fn default() -> Self {
        ShearOptions {
            n: 4000,
            arrangement: Arrangement::Glass,
            seed: 1,
            kernel: KernelKind::Gaussian,
            h_factor: 1.0,
            t_end: 2.0,
            dt: 0.01,
            courant: None,
            integrator: IntegratorKind::Midpoint,
            solver: VelocitySolverOptions::default(),
            velocity: VelocityMode::Prescribed,
            gradient: GradientKind::Corrected,
            schemes: SchemeKind::ALL.to_vec(),
            diag_every: 0.05,
            snapshot_times: vec![0.0, 1.0, 2.0],
            figure_time: 1.0,
            out: None,
            restart: None,
            glass: GlassOptions::default(),
        }
    }
}

impl ShearOptions {
    /// Checks every option before any work is done.
    pub fn validate(&self, dim: usize) -> Result<()> {
        let pos = check_positive_value;
        if !(2..=3).contains(&dim) {
            return Err(Error::invalid("dimension", format!("{dim} (2 or 3)")));
        }
        if self.n == 0 {
            return Err(Error::Empty);
        }
        pos("t-end", self.t_end)?;
        pos("dt", self.dt)?;
        pos("h-factor", self.h_factor)?;
        pos("diagnostics interval", self.diag_every)?;
        if let Some(c) = self.courant {
            pos("Courant number", c)?;
        }
        if self.schemes.is_empty() {
            return Err(Error::invalid("schemes", "at least one"));
        }
        for &t in &self.snapshot_times {
            if !(t.is_finite() && t >= 0.0) {
                return Err(Error::invalid("snapshot time", format!("{t}")));
            }
        }
        VelocitySolver::new(self.solver, Par::Seq)?;
        if let Some(out) = &self.out {
            crate::io::prepare_output(out)?;
        }
        Ok(())
    }
}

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
            Ok(glass::<D>(opts.n, opts.seed, opts.kernel, opts.h_factor, &opts.glass)?.0)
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
    progress: &mut dyn FnMut(Progress),
) -> Result<ShearResult> {
    opts.validate(D)?;
    let setup = Instant::now();
    let kernel = Kernel::new(opts.kernel, D)?;
    let domain = Domain::<D>::periodic_unit();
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
    let field: crate::scheme::VelocityField<D> =
        Arc::new(|x: &[f64; D], _t: f64| shear_velocity(x));
    let mut runs = Vec::new();
    let mut initial_max_abs = f64::NAN;
    for &kind in &schemes {
        let scheme_cfg = SchemeOptions {
            kind,
            velocity: opts.velocity,
            gradient: opts.gradient,
            solver: opts.solver,
        };
        let mut scheme = Scheme::new(
            scheme_cfg,
            domain,
            kernel,
            masses.clone(),
            h.clone(),
            Some(field.clone()),
            par,
        )?;
        let mut x = x0.clone();
        let mut v: Vec<f64> = match &restart {
            Some(s) => s.v.clone(),
            None => x
                .chunks_exact(D)
                .flat_map(|c| shear_velocity::<D>(&std::array::from_fn(|k| c[k])))
                .collect(),
        };
        if let Some(xd) = &xdot0 {
            scheme.set_particle_velocity(xd)?;
        } else {
            scheme.set_particle_velocity(&v)?;
        }
        let run = time_loop(opts, &mut scheme, kind, &mut x, &mut v, t0, step0, progress)?;
        if let Some(first) = run.times.first() {
            if first.t == 0.0 && initial_max_abs.is_nan() {
                initial_max_abs = first.max_abs;
            }
        }
        runs.push(run);
    }
    let result = ShearResult {
        runs,
        options: opts.clone(),
        initial_max_abs,
        setup_seconds,
    };
    if let Some(out) = &opts.out {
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
    scheme: &mut Scheme<D>,
    kind: SchemeKind,
    x: &mut [f64],
    v: &mut [f64],
    t0: f64,
    step0: usize,
    progress: &mut dyn FnMut(Progress),
) -> Result<ShearRun> {
    let start = Instant::now();
    let mut integrator = Integrator::new(opts.integrator, x.len(), v.len());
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
        let snap = output(opts, scheme, kind, x, v, t, step).map_err(|e| stopped(t, step, e))?;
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
        if let Some(out) = &opts.out {
            if is_snapshot_time(opts, t) {
                let csv = out
                    .join("snapshots")
                    .join(format!("{}.csv", snapshot_stem(kind, t)));
                write_snapshot(&csv, &snap)?;
            }
        }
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
                let hmin = scheme
                    .smoothing_lengths()
                    .iter()
                    .copied()
                    .fold(f64::MAX, f64::min);
                dt = crate::integrate::cfl_dt(c, hmin, scheme.particle_velocity(), D, opts.dt)?;
            }
            let land = t + dt >= target - eps;
            if land {
                dt = target - t;
            }
            integrator
                .step(scheme, t, dt, x, v)
                .map_err(|e| stopped(t, step, e))?;
            step += 1;
            run.steps += 1;
            t = if land { target } else { t + dt };
        }
    }
    run.records = scheme.records().to_vec();
    run.solves = SolveSummary::of(&run.records);
    run.seconds = start.elapsed().as_secs_f64();
    Ok(run)
}

/// Evaluates the scheme at the output time (for the mass-conserving scheme a solve, warm
/// started from the last one: it is the first stage of the next step, which then starts at the
/// solution) and packs the state with a fresh residual check.
fn output<const D: usize>(
    opts: &ShearOptions,
    scheme: &mut Scheme<D>,
    kind: SchemeKind,
    x: &[f64],
    v: &[f64],
    t: f64,
    step: usize,
) -> Result<Snapshot> {
    let config = scheme.evaluate_unrecorded(t, x, v)?;
    let fluid = scheme.fluid_velocity().to_vec();
    let xdot = scheme.particle_velocity().to_vec();
    // A fresh matrix-free check of Eq. (1), independent of the strategy the solves used.
    let check = match kind {
        SchemeKind::MassConserving => {
            true_residual(
                &config,
                Strategy::OnTheFly,
                &fluid,
                &xdot,
                D,
                &mut Vec::new(),
            )?
            .inf
        }
        SchemeKind::Standard => 0.0,
    };
    let s = &opts.solver;
    let snapshot = Snapshot {
        meta: SnapshotMeta {
            dimension: D,
            domain: BoxMeta {
                lengths: config.domain().lengths().to_vec(),
                periodic: config.domain().periodic().to_vec(),
            },
            kernel: KernelMeta {
                name: config.kernel().name().into(),
                support_over_h: config.kernel().support_over_h(),
            },
            h: config.particles().h_max(),
            n: config.len(),
            time: t,
            step,
            scheme: kind.name().into(),
            integrator: opts.integrator.name().into(),
            dt: opts.dt,
            solver: s.solver.name().into(),
            precond: s.precond_for(D, config.len()).name().into(),
            tol: s.krylov.rtol,
            true_residual_inf: check,
            viscosity: None,
        },
        positions: config
            .particles()
            .positions()
            .iter()
            .flatten()
            .copied()
            .collect(),
        masses: config.particles().masses().to_vec(),
        h: config.particles().h().to_vec(),
        rho: config.density().to_vec(),
        v: match opts.velocity {
            VelocityMode::Prescribed => fluid,
            VelocityMode::Evolved => v.to_vec(),
        },
        xdot,
        hydro: None,
    };
    scheme.recycle(config);
    Ok(snapshot)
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
