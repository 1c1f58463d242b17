//! The time loop every hydrodynamic problem shares: both schemes from one initial state (or
//! one scheme from a snapshot, bit-identically to the run that wrote it), steps of the
//! hydrodynamic time step landing on the diagnostic times, the conserved totals and density
//! errors at each of them, and snapshots (CSV + JSON, and VTK on request).

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use crate::diagnostics::{DensityError, SolveSummary};
use crate::error::{check_len, check_positive_value, Error, Result};
use crate::geometry::Domain;
use crate::hydro::{Drifts, Hydro, HydroOptions, Totals};
use crate::integrate::{Integrator, IntegratorKind};
use crate::io::snapshot::{
    read_snapshot, write_snapshot, BoxMeta, HydroColumns, KernelMeta, Snapshot, SnapshotMeta,
};
use crate::io::write_json;
use crate::kernel::{Kernel, KernelKind};
use crate::par::Par;
use crate::problems::InitialState;
use crate::scheme::SchemeKind;
use crate::velocity::{VelocitySolver, VelocitySolverOptions};

/// The options every hydrodynamic run shares (the command line's common flags).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HydroRunOptions {
    /// The schemes to run, in order.
    #[serde(serialize_with = "super::shear::ser_schemes")]
    pub schemes: Vec<SchemeKind>,
    /// Kernel.
    #[serde(serialize_with = "crate::named::serialize_name")]
    pub kernel: KernelKind,
    /// h over the particle spacing.
    pub h_factor: f64,
    /// Integrator.
    #[serde(serialize_with = "crate::named::serialize_name")]
    pub integrator: IntegratorKind,
    /// Eq. (1) solver of the mass-conserving scheme.
    #[serde(serialize_with = "super::shear::ser_solver")]
    pub solver: VelocitySolverOptions,
    /// End time.
    pub t_end: f64,
    /// The largest time step (the hydrodynamic criteria choose smaller ones).
    pub dt_max: f64,
    /// The physics.
    pub hydro: HydroOptions,
    /// Interval of the diagnostics.
    pub diag_every: f64,
    /// Output directory (`None`: nothing written).
    pub out: Option<PathBuf>,
    /// Also write every snapshot as VTK (`.vtu`, with a `.pvd` series).
    pub vtk: bool,
    /// Continue from this snapshot of the same problem (its scheme only) instead of starting
    /// at t = 0: the run then ends bit-identical to the one that wrote it.
    pub restart: Option<PathBuf>,
    /// A run whose step falls below this fraction of its first step stops, the flow having
    /// come apart (0: never).
    pub dt_floor: f64,
    /// A scheme's run that stops mid-way (a solver failure, the step below `dt_floor`) ends
    /// there with [`HydroRun::stopped`] set and its diagnostics kept, and the next scheme
    /// runs; otherwise the whole call fails with [`Error::RunStopped`].
    pub keep_stopped: bool,
}

impl Default for HydroRunOptions {
    /// Both schemes, the Gaussian at h = spacing, midpoint RK2, the default solver, an ideal
    /// gas with constant alpha = 1 and C = 0.3, diagnostics every 0.05, nothing written.
    fn default() -> Self {
        HydroRunOptions {
            schemes: SchemeKind::ALL.to_vec(),
            kernel: KernelKind::Gaussian,
            h_factor: 1.0,
            integrator: IntegratorKind::Midpoint,
            solver: hydro_solver(VelocitySolverOptions::default()),
            t_end: 1.0,
            dt_max: 0.01,
            hydro: HydroOptions::default(),
            diag_every: 0.05,
            out: None,
            vtk: false,
            restart: None,
            dt_floor: 0.0,
            keep_stopped: false,
        }
    }
}

/// `solver` with its columns measured against one scale (`SolverOptions::joint`): the
/// components of v share one, and a transverse component that is round-off (Sod's v_y) would
/// otherwise be chased to round-off of itself.
pub fn hydro_solver(mut solver: VelocitySolverOptions) -> VelocitySolverOptions {
    solver.krylov.joint = true;
    solver
}

impl HydroRunOptions {
    /// The adiabatic index of the ideal gas `problem` needs (an error for another equation of
    /// state).
    pub fn ideal_gamma(&self, problem: &str) -> Result<f64> {
        match self.hydro.eos {
            crate::hydro::EquationOfState::IdealGas { gamma } => Ok(gamma),
            _ => Err(Error::invalid(
                "equation of state",
                format!("{problem} needs an ideal gas"),
            )),
        }
    }

    /// Checks every option before any work is done (and that `out` is writable).
    pub fn validate(&self) -> Result<()> {
        if self.schemes.is_empty() {
            return Err(Error::invalid("schemes", "at least one"));
        }
        check_positive_value("t-end", self.t_end)?;
        check_positive_value("dt", self.dt_max)?;
        check_positive_value("h-factor", self.h_factor)?;
        check_positive_value("diagnostics interval", self.diag_every)?;
        if !(0.0..1.0).contains(&self.dt_floor) {
            return Err(Error::invalid(
                "dt floor",
                format!("{} must be a fraction in [0, 1)", self.dt_floor),
            ));
        }
        self.hydro.validate()?;
        VelocitySolver::new(self.solver, Par::Seq)?;
        if let Some(out) = &self.out {
            crate::io::prepare_output(out)?;
        }
        Ok(())
    }
}

/// An initial state: the box, the particles and their fluid state.
#[derive(Clone, Debug)]
pub struct HydroProblem<const D: usize> {
    /// The problem's name (file stems, titles).
    pub name: &'static str,
    /// The box.
    pub domain: Domain<D>,
    /// Positions, N x D.
    pub positions: Vec<f64>,
    /// Masses.
    pub masses: Vec<f64>,
    /// Smoothing lengths.
    pub h: Vec<f64>,
    /// Fluid velocities, N x D.
    pub v: Vec<f64>,
    /// Specific internal energies.
    pub u: Vec<f64>,
    /// The centre of the angular momentum.
    pub centre: [f64; D],
    /// The exact density, when uniform (the density error is then recorded against it).
    pub density: Option<f64>,
    /// Times of snapshots besides the end.
    pub snapshot_times: Vec<f64>,
}

impl<const D: usize> HydroProblem<D> {
    /// A problem from an initial state, every particle's h `h_factor` spacings, no snapshots
    /// but the end's and no exact density.
    pub fn from_initial(
        name: &'static str,
        init: InitialState<D>,
        h_factor: f64,
        centre: [f64; D],
    ) -> Self {
        let n = init.masses.len();
        HydroProblem {
            name,
            domain: init.domain,
            positions: init.positions,
            masses: init.masses,
            h: vec![h_factor * init.spacing; n],
            v: init.v,
            u: init.u,
            centre,
            density: None,
            snapshot_times: Vec::new(),
        }
    }
}

/// The state of a run read back from a snapshot, checked against the problem and options.
struct Restart {
    scheme: SchemeKind,
    t: f64,
    step: usize,
    positions: Vec<f64>,
    v: Vec<f64>,
    u: Vec<f64>,
    alpha: Option<Vec<f64>>,
    xdot: Vec<f64>,
}

impl Restart {
    /// Reads `path` and checks that it is a snapshot of `problem` run with `opts`' kernel and
    /// viscosity: dimension, particle count, masses and smoothing lengths (bitwise), the
    /// hydrodynamic columns, and an alpha column exactly when the switch evolves one.
    fn read<const D: usize>(
        path: &std::path::Path,
        problem: &HydroProblem<D>,
        opts: &HydroRunOptions,
    ) -> Result<Self> {
        let bad = |why: String| Error::invalid("restart", format!("{}: {why}", path.display()));
        let s = read_snapshot(path)?;
        if s.meta.dimension != D {
            return Err(bad(format!("{}-dimensional, not {D}", s.meta.dimension)));
        }
        if s.masses != problem.masses || s.h != problem.h {
            return Err(bad(format!(
                "not a snapshot of this {} problem (masses or smoothing lengths differ)",
                problem.name
            )));
        }
        let kernel = Kernel::new(opts.kernel, D)?;
        if s.meta.kernel.name != kernel.name() {
            return Err(bad(format!(
                "written with the {} kernel, not {}",
                s.meta.kernel.name,
                kernel.name()
            )));
        }
        let switch = opts.hydro.viscosity.switch.name();
        if s.meta.viscosity.as_deref().is_some_and(|v| v != switch) {
            return Err(bad(format!(
                "written with the {} viscosity, not {switch}",
                s.meta.viscosity.as_deref().unwrap_or_default()
            )));
        }
        let Some(hc) = s.hydro else {
            return Err(bad("no hydrodynamic columns (u, P)".into()));
        };
        if hc.alpha.is_some() != opts.hydro.viscosity.evolves() {
            return Err(bad(format!(
                "an alpha column is needed exactly when the switch evolves alpha ({switch})"
            )));
        }
        let scheme: SchemeKind = s.meta.scheme.parse()?;
        if !opts.schemes.contains(&scheme) {
            return Err(bad(format!("a {scheme} snapshot, a scheme not asked for")));
        }
        Ok(Restart {
            scheme,
            t: s.meta.time,
            step: s.meta.step,
            positions: s.positions,
            v: s.v,
            u: hc.u,
            alpha: hc.alpha,
            xdot: s.xdot,
        })
    }
}

/// The state at the end of a run.
#[derive(Clone, Debug)]
pub struct FinalState {
    /// Positions, N x D.
    pub positions: Vec<f64>,
    /// Fluid velocities, N x D.
    pub v: Vec<f64>,
    /// Particle velocities, N x D.
    pub xdot: Vec<f64>,
    /// Specific internal energies.
    pub u: Vec<f64>,
    /// Densities.
    pub rho: Vec<f64>,
    /// Pressures.
    pub p: Vec<f64>,
}

/// One scheme's hydrodynamic run.
#[derive(Clone, Debug, Serialize)]
pub struct HydroRun {
    /// The scheme.
    #[serde(serialize_with = "crate::named::serialize_name")]
    pub scheme: SchemeKind,
    /// Density errors against the exact uniform density (empty if none).
    pub times: Vec<DensityError>,
    /// The conserved totals at each diagnostic time.
    pub totals: Vec<Totals>,
    /// Their largest drifts from the start.
    pub drifts: Drifts,
    /// Summary of the solves (zeros for the standard scheme).
    pub solves: SolveSummary,
    /// Largest ||v - A xdot||_inf / ||v||_inf at the diagnostic times, by a fresh
    /// application of A (mass-conserving only).
    pub output_residual_inf: f64,
    /// Steps taken from t = 0 (a restart counts its snapshot's).
    pub steps: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Where and why the run ended before t_end (with [`HydroRunOptions::keep_stopped`]);
    /// `None` when it reached the end.
    pub stopped: Option<Stopped>,
    /// The final state.
    #[serde(skip)]
    pub last: Option<FinalState>,
}

/// Where a run stopped before its end, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stopped {
    /// Time reached.
    pub t: f64,
    /// Steps taken.
    pub step: usize,
    /// The cause.
    pub reason: String,
}

/// Progress of a hydrodynamic run, for progress bars.
#[derive(Clone, Copy, Debug)]
pub struct HydroProgress {
    /// The scheme running.
    pub scheme: SchemeKind,
    /// Time reached.
    pub t: f64,
    /// End time.
    pub t_end: f64,
    /// Steps taken.
    pub steps: usize,
    /// Wall-clock seconds since the scheme's run began.
    pub seconds: f64,
    /// Mean Krylov iterations per solve so far (0 for the standard scheme).
    pub mean_iterations: f64,
}

/// The snapshot file stem, e.g. `mass-conserving_t0.200`.
pub fn hydro_snapshot_stem(scheme: SchemeKind, t: f64) -> String {
    format!("{}_t{:.3}", scheme.name(), t)
}

/// Runs `problem` with every scheme of `opts`. Errors before any work for bad options or a
/// bad initial state; a failure mid-run is [`Error::RunStopped`].
pub fn run_hydro<const D: usize>(
    problem: &HydroProblem<D>,
    opts: &HydroRunOptions,
    par: Par,
    progress: &mut dyn FnMut(HydroProgress),
) -> Result<Vec<HydroRun>> {
    run_all(problem, opts, par, progress, None)
}

/// [`run_hydro`], handing `observe` the state as a [`Snapshot`] (the one a snapshot file
/// holds) at every diagnostic time and every snapshot time, so that a problem's metrics are
/// computed from the same data in the run as from the files.
pub fn run_hydro_observed<const D: usize>(
    problem: &HydroProblem<D>,
    opts: &HydroRunOptions,
    par: Par,
    progress: &mut dyn FnMut(HydroProgress),
    observe: &mut dyn FnMut(&Snapshot),
) -> Result<Vec<HydroRun>> {
    run_all(problem, opts, par, progress, Some(observe))
}

/// Both entries: a snapshot is built only where it is observed or written.
fn run_all<const D: usize>(
    problem: &HydroProblem<D>,
    opts: &HydroRunOptions,
    par: Par,
    progress: &mut dyn FnMut(HydroProgress),
    mut observe: Option<&mut dyn FnMut(&Snapshot)>,
) -> Result<Vec<HydroRun>> {
    opts.validate()?;
    let n = problem.masses.len();
    if n == 0 {
        return Err(Error::Empty);
    }
    check_len("positions", n * D, problem.positions.len())?;
    check_len("fluid velocities", n * D, problem.v.len())?;
    check_len("internal energies", n, problem.u.len())?;
    let kernel = Kernel::new(opts.kernel, D)?;
    let restart = match &opts.restart {
        Some(path) => Some(Restart::read(path, problem, opts)?),
        None => None,
    };
    let schemes = match &restart {
        Some(r) => vec![r.scheme],
        None => opts.schemes.clone(),
    };
    let mut runs = Vec::new();
    let mut pvd = Vec::new();
    for kind in schemes {
        let mut solver = opts.solver;
        solver.precond = Some(opts.solver.precond_for(D, n));
        let mut hydro = Hydro::new(
            kind,
            solver,
            opts.hydro,
            problem.domain,
            kernel,
            problem.masses.clone(),
            problem.h.clone(),
            par,
        )?;
        // The start: the initial state at t = 0, xdot's first warm start v; or the snapshot's
        // state, its xdot the warm start (converged, so the first solve keeps it).
        let (mut x, mut block, start) = match &restart {
            None => {
                let block = hydro.initial_block(&problem.v, &problem.u)?;
                hydro.scheme_mut().set_particle_velocity(&problem.v)?;
                (problem.positions.clone(), block, (0.0, 0))
            }
            Some(r) => {
                let mut block = hydro.initial_block(&r.v, &r.u)?;
                if let Some(a) = &r.alpha {
                    crate::error::check_finite("viscosity coefficients", a)?;
                    let (_, _, alpha) = hydro.layout().split_mut(&mut block);
                    alpha.copy_from_slice(a);
                }
                hydro.scheme_mut().set_particle_velocity(&r.xdot)?;
                (r.positions.clone(), block, (r.t, r.step))
            }
        };
        hydro.project(&mut x)?;
        let clock = Instant::now();
        let mut run = HydroRun {
            scheme: kind,
            times: Vec::new(),
            totals: Vec::new(),
            drifts: Drifts::default(),
            solves: SolveSummary::default(),
            output_residual_inf: 0.0,
            steps: start.1,
            seconds: 0.0,
            stopped: None,
            last: None,
        };
        let outcome = time_loop(
            problem,
            opts,
            &mut hydro,
            &mut run,
            start.0,
            &mut x,
            &mut block,
            progress,
            observe.as_deref_mut(),
            &mut pvd,
        );
        match outcome {
            Ok(()) => {}
            Err(Error::RunStopped {
                t, step, source, ..
            }) if opts.keep_stopped => {
                run.stopped = Some(Stopped {
                    t,
                    step,
                    reason: source.to_string(),
                })
            }
            Err(e) => return Err(e),
        }
        run.solves = SolveSummary::of(hydro.records());
        run.drifts = Drifts::of(&run.totals, momentum_scale(problem));
        run.seconds = clock.elapsed().as_secs_f64();
        runs.push(run);
    }
    if let (Some(out), true) = (&opts.out, opts.vtk) {
        crate::io::write_pvd(&out.join(format!("{}.pvd", problem.name)), &pvd)?;
    }
    Ok(runs)
}

use crate::integrate::System;

/// The scale of momentum drifts: sum_i m_i |v_i| at the start.
fn momentum_scale<const D: usize>(problem: &HydroProblem<D>) -> f64 {
    (0..problem.masses.len())
        .map(|i| {
            let v = &problem.v[i * D..(i + 1) * D];
            problem.masses[i] * v.iter().map(|a| a * a).sum::<f64>().sqrt()
        })
        .sum()
}

/// Steps `run` from `t0` to the end, filling its diagnostics and final state; a failure
/// mid-run is [`Error::RunStopped`] with `run` holding what came before.
#[allow(clippy::too_many_arguments)]
fn time_loop<const D: usize>(
    problem: &HydroProblem<D>,
    opts: &HydroRunOptions,
    hydro: &mut Hydro<D>,
    run: &mut HydroRun,
    t0: f64,
    x: &mut [f64],
    block: &mut [f64],
    progress: &mut dyn FnMut(HydroProgress),
    mut observe: Option<&mut (dyn FnMut(&Snapshot) + '_)>,
    pvd: &mut Vec<(f64, String)>,
) -> Result<()> {
    let start = Instant::now();
    let kind = run.scheme;
    let mut integrator = Integrator::new(opts.integrator, x.len(), block.len());
    let layout = hydro.layout();
    let stopped = |t: f64, step: usize, e: Error| Error::RunStopped {
        scheme: kind.name().into(),
        t,
        step,
        source: Box::new(e),
    };
    let eps = 1e-9 * opts.dt_max;
    // Diagnostic k at k * diag_every (not a running sum), so a restart lands on the same bits.
    let mut t = t0;
    let mut first_dt = None;
    let mut k_diag = ((t0 - eps) / opts.diag_every).ceil().max(0.0);
    let mut next_diag = k_diag * opts.diag_every;
    let mut snapshots: Vec<f64> = problem.snapshot_times.clone();
    snapshots.push(opts.t_end);
    loop {
        let is_diag = t >= next_diag - eps;
        let is_snap = snapshots.iter().any(|&s| (s - t).abs() <= eps);
        hydro
            .prepare(t, x, block, is_diag)
            .map_err(|e| stopped(t, run.steps, e))?;
        if is_diag {
            let ev = hydro.evaluated();
            run.output_residual_inf = run.output_residual_inf.max(ev.true_residual_inf);
            if let Some(rho0) = problem.density {
                run.times.push(DensityError::of(t, &ev.rho, rho0));
            }
            run.totals.push(hydro.totals(t, x, block, &problem.centre));
            k_diag += 1.0;
            next_diag = k_diag * opts.diag_every;
        }
        let written = is_snap && opts.out.is_some();
        if (is_diag || is_snap) && (observe.is_some() || written) {
            let snap = snapshot(opts, hydro, kind, x, block, t, run.steps);
            if let Some(f) = observe.as_deref_mut() {
                f(&snap);
            }
            if let (true, Some(out)) = (written, &opts.out) {
                let stem = hydro_snapshot_stem(kind, t);
                write_snapshot(&out.join("snapshots").join(format!("{stem}.csv")), &snap)?;
                if opts.vtk {
                    write_vtk(&out.join("snapshots").join(format!("{stem}.vtu")), &snap)?;
                    pvd.push((t, format!("snapshots/{stem}.vtu")));
                }
            }
        }
        let records = hydro.records();
        progress(HydroProgress {
            scheme: kind,
            t,
            t_end: opts.t_end,
            steps: run.steps,
            seconds: start.elapsed().as_secs_f64(),
            mean_iterations: SolveSummary::of(records).iterations_mean,
        });
        if t >= opts.t_end - eps {
            let ev = hydro.evaluated();
            run.last = Some(FinalState {
                positions: x.to_vec(),
                v: layout.velocities(block).to_vec(),
                xdot: ev.xdot.clone(),
                u: layout.energies(block).to_vec(),
                rho: ev.rho.clone(),
                p: ev.p.clone(),
            });
            break;
        }
        // The next landing time: a diagnostic, a snapshot or the end.
        let mut target = next_diag.min(opts.t_end);
        for &s in &snapshots {
            if s > t + eps && s < target {
                target = s;
            }
        }
        let mut dt = hydro.timestep(opts.dt_max);
        let floor = opts.dt_floor * *first_dt.get_or_insert(dt);
        if dt < floor {
            let e = Error::TimeStepCollapse { dt, floor };
            return Err(stopped(t, run.steps, e));
        }
        let land = t + dt >= target - eps;
        if land {
            dt = target - t;
        }
        integrator
            .step(hydro, t, dt, x, block)
            .map_err(|e| stopped(t, run.steps, e))?;
        run.steps += 1;
        t = if land { target } else { t + dt };
    }
    Ok(())
}

/// The prepared state as a snapshot.
fn snapshot<const D: usize>(
    opts: &HydroRunOptions,
    hydro: &Hydro<D>,
    kind: SchemeKind,
    x: &[f64],
    block: &[f64],
    t: f64,
    step: usize,
) -> Snapshot {
    let layout = hydro.layout();
    let ev = hydro.evaluated();
    let domain = hydro.scheme().domain();
    let visc = hydro.options().viscosity;
    let kernel = Kernel::new(opts.kernel, D).expect("checked at the start of the run");
    let n = layout.n;
    Snapshot {
        meta: SnapshotMeta {
            dimension: D,
            domain: BoxMeta {
                lengths: domain.lengths().to_vec(),
                periodic: domain.periodic().to_vec(),
            },
            kernel: KernelMeta {
                name: kernel.name().into(),
                support_over_h: kernel.support_over_h(),
            },
            h: hydro
                .scheme()
                .smoothing_lengths()
                .iter()
                .copied()
                .fold(0.0, f64::max),
            n,
            time: t,
            step,
            scheme: kind.name().into(),
            integrator: opts.integrator.name().into(),
            dt: opts.dt_max,
            solver: opts.solver.solver.name().into(),
            precond: opts.solver.precond_for(D, n).name().into(),
            tol: opts.solver.krylov.rtol,
            true_residual_inf: ev.true_residual_inf,
            viscosity: Some(visc.switch.name().into()),
        },
        positions: x.to_vec(),
        masses: hydro.masses().to_vec(),
        h: hydro.scheme().smoothing_lengths().to_vec(),
        rho: ev.rho.clone(),
        v: layout.velocities(block).to_vec(),
        xdot: ev.xdot.clone(),
        hydro: Some(HydroColumns {
            u: layout.energies(block).to_vec(),
            p: ev.p.clone(),
            alpha: visc.evolves().then(|| layout.alphas(block).to_vec()),
        }),
    }
}

/// A snapshot as VTK point data: rho, P, u, v, xdot.
fn write_vtk(path: &std::path::Path, snap: &Snapshot) -> Result<()> {
    use crate::io::VtkField;
    let d = snap.meta.dimension;
    let hc = snap.hydro.as_ref().expect("hydrodynamic snapshot");
    crate::io::write_vtu(
        path,
        d,
        &snap.positions,
        &[
            VtkField {
                name: "rho",
                components: 1,
                values: &snap.rho,
            },
            VtkField {
                name: "P",
                components: 1,
                values: &hc.p,
            },
            VtkField {
                name: "u",
                components: 1,
                values: &hc.u,
            },
            VtkField {
                name: "v",
                components: d,
                values: &snap.v,
            },
            VtkField {
                name: "xdot",
                components: d,
                values: &snap.xdot,
            },
        ],
    )
}

/// Writes `value` as `OUT/summary.json` when `opts.out` is set.
pub fn write_summary<T: Serialize>(opts: &HydroRunOptions, value: &T) -> Result<()> {
    if let Some(out) = &opts.out {
        write_json(&out.join("summary.json"), value)?;
    }
    Ok(())
}

/// `conservation.png`: the change of total linear momentum |P(t) - P(0)|, angular momentum
/// |L(t) - L(0)| and relative energy |E(t) - E(0)| / |E(0)| against time, one line per run
/// (log axes: the standard scheme's round-off shows as such). Mass, exact in both schemes,
/// is in the summary. Zero and non-finite drifts are left out; with none to draw, no file.
pub fn plot_conservation(path: &std::path::Path, title: &str, runs: &[&HydroRun]) -> Result<()> {
    use crate::io::{plot_panels, PanelsOptions, XyPanel, XySeries, XyStyle};
    let norm = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let names = [
        "linear momentum |P − P₀|",
        "angular momentum |L − L₀|",
        "energy |E − E₀| / |E₀|",
    ];
    let panels: Vec<XyPanel> = (0..3)
        .map(|q| XyPanel {
            title: names[q].into(),
            x_label: "t".into(),
            y_label: "drift".into(),
            log_x: false,
            log_y: true,
            series: runs
                .iter()
                .enumerate()
                .map(|(k, run)| {
                    let points = match run.totals.first() {
                        None => Vec::new(),
                        Some(first) => run
                            .totals
                            .iter()
                            .map(|s| {
                                let y = match q {
                                    0 => norm(s.momentum, first.momentum),
                                    1 => norm(s.angular_momentum, first.angular_momentum),
                                    _ if first.energy != 0.0 => {
                                        (s.energy - first.energy).abs() / first.energy.abs()
                                    }
                                    _ => (s.energy - first.energy).abs(),
                                };
                                (s.t, y)
                            })
                            .collect(),
                    };
                    XySeries {
                        label: format!("{} SPH", run.scheme.name()),
                        // A log axis shows positive, finite drifts; a run stopped at its start,
                        // or blown up, may have none.
                        points: points
                            .into_iter()
                            .filter(|p: &(f64, f64)| p.1.is_finite() && p.1 > 0.0)
                            .collect(),
                        style: XyStyle::Line(2),
                        colour: k,
                    }
                })
                .filter(|s| !s.points.is_empty())
                .collect(),
        })
        .filter(|p| !p.series.is_empty())
        .collect();
    if panels.is_empty() {
        return Ok(());
    }
    plot_panels(
        path,
        &panels,
        &PanelsOptions {
            title: title.into(),
            width: 1500,
            height: 500,
            columns: 3,
        },
    )
}
