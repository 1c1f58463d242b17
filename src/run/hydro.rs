//! The time loop every hydrodynamic problem shares: both schemes from one initial state (or
//! one scheme from a snapshot, bit-identically to the run that wrote it), steps of the
//! hydrodynamic time step landing on the diagnostic times, the conserved totals and density
//! errors at each of them, and snapshots (CSV + JSON, and VTK on request).

use std::time::Instant;

use serde::Serialize;

use crate::diagnostics::{DensityError, SolveSummary};
use crate::error::{check_len, Error, Result};
use crate::hydro::system::initial_block;
use crate::hydro::{Drifts, Hydro, Layout, Totals};
use crate::io::snapshot::{
    write_snapshot, BoxMeta, HydroColumns, KernelMeta, Snapshot, SnapshotMeta,
};
use crate::io::write_json;
use crate::kernel::Kernel;
use crate::par::Par;
use crate::scheme::SchemeKind;

use super::hydro_distributed::DistributedHydro;
pub use super::hydro_problem::{hydro_solver, HydroProblem, HydroRunOptions};
use super::hydro_stepper::{HydroStart, HydroStepper, HydroView, LocalHydro};
use super::restart::Restart;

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
    let layout = Layout {
        n,
        dim: D,
        alpha: opts.hydro.viscosity.evolves(),
    };
    for kind in schemes {
        let mut solver = opts.solver;
        solver.precond = Some(opts.solver.precond_for(D, n));
        // The start: the initial state at t = 0, xdot's first warm start v; or the snapshot's
        // state, its xdot the warm start (converged, so the first solve keeps it).
        let (start, t_step) = match &restart {
            None => (
                HydroStart {
                    x: problem.positions.clone(),
                    block: initial_block(&opts.hydro, layout, &problem.v, &problem.u)?,
                    xdot: problem.v.clone(),
                },
                (0.0, 0),
            ),
            Some(r) => {
                let mut block = initial_block(&opts.hydro, layout, &r.v, &r.u)?;
                if let Some(a) = &r.alpha {
                    crate::error::check_finite("viscosity coefficients", a)?;
                    let (_, _, alpha) = layout.split_mut(&mut block);
                    alpha.copy_from_slice(a);
                }
                let start = HydroStart {
                    x: r.positions.clone(),
                    block,
                    xdot: r.xdot.clone(),
                };
                (start, (r.t, r.step))
            }
        };
        let mut stepper: Box<dyn HydroStepper<D>> = match &opts.processes.comm {
            None => {
                let hydro = Hydro::new(
                    kind,
                    solver,
                    opts.hydro,
                    problem.domain,
                    kernel,
                    problem.masses.clone(),
                    problem.h.clone(),
                    par,
                )?;
                Box::new(LocalHydro::new(hydro, opts.integrator, start)?)
            }
            Some(comm) => Box::new(DistributedHydro::new(
                comm.clone(),
                opts.processes.options,
                kind,
                solver,
                opts,
                problem,
                kernel,
                par,
                start,
            )?),
        };
        let start = t_step;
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
            &mut *stepper,
            &mut run,
            start.0,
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
        run.solves = SolveSummary::of(stepper.records());
        run.drifts = Drifts::of(&run.totals, momentum_scale(problem));
        run.seconds = clock.elapsed().as_secs_f64();
        runs.push(run);
    }
    if let (Some(out), true) = (&opts.out, opts.vtk) {
        crate::io::write_pvd(&out.join(format!("{}.pvd", problem.name)), &pvd)?;
    }
    Ok(runs)
}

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
    stepper: &mut dyn HydroStepper<D>,
    run: &mut HydroRun,
    t0: f64,
    progress: &mut dyn FnMut(HydroProgress),
    mut observe: Option<&mut (dyn FnMut(&Snapshot) + '_)>,
    pvd: &mut Vec<(f64, String)>,
) -> Result<()> {
    let start = Instant::now();
    let kind = run.scheme;
    let layout = Layout {
        n: problem.masses.len(),
        dim: D,
        alpha: opts.hydro.viscosity.evolves(),
    };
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
        let is_last = t >= opts.t_end - eps;
        stepper
            .prepare(t, is_diag)
            .map_err(|e| stopped(t, run.steps, e))?;
        let view = if is_diag || is_snap || is_last {
            Some(stepper.view()?)
        } else {
            None
        };
        if let (true, Some(view)) = (is_diag, &view) {
            run.output_residual_inf = run.output_residual_inf.max(stepper.residual_inf());
            if let Some(rho0) = problem.density {
                run.times.push(DensityError::of(t, &view.rho, rho0));
            }
            run.totals.push(Totals::of::<D>(
                t,
                &view.x,
                &problem.masses,
                layout.velocities(&view.block),
                layout.energies(&view.block),
                opts.hydro.gravity.as_ref(),
                &problem.centre,
            ));
            k_diag += 1.0;
            next_diag = k_diag * opts.diag_every;
        }
        if let (true, Some(view)) = (is_diag || is_snap, &view) {
            let written = is_snap && opts.out.is_some();
            let mut wrote = Ok(());
            if observe.is_some() || written {
                let residual = stepper.residual_inf();
                let snap = snapshot(opts, problem, layout, kind, view, (t, run.steps, residual));
                if let Some(f) = observe.as_deref_mut() {
                    f(&snap);
                }
                if let (true, Some(out)) = (written, &opts.out) {
                    wrote = write_all(out, opts.vtk, kind, t, &snap, pvd);
                }
            }
            // Only the first process writes; every process learns how that went.
            stepper.settle(wrote)?;
        }
        progress(HydroProgress {
            scheme: kind,
            t,
            t_end: opts.t_end,
            steps: run.steps,
            seconds: start.elapsed().as_secs_f64(),
            mean_iterations: SolveSummary::of(stepper.records()).iterations_mean,
        });
        if is_last {
            let view = view.expect("taken at the end");
            run.last = Some(FinalState {
                v: layout.velocities(&view.block).to_vec(),
                u: layout.energies(&view.block).to_vec(),
                positions: view.x,
                xdot: view.xdot,
                rho: view.rho,
                p: view.p,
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
        let mut dt = stepper.timestep(opts.dt_max)?;
        let floor = opts.dt_floor * *first_dt.get_or_insert(dt);
        if dt < floor {
            let e = Error::TimeStepCollapse { dt, floor };
            return Err(stopped(t, run.steps, e));
        }
        let land = t + dt >= target - eps;
        if land {
            dt = target - t;
        }
        stepper.step(t, dt).map_err(|e| stopped(t, run.steps, e))?;
        run.steps += 1;
        t = if land { target } else { t + dt };
    }
    Ok(())
}

/// Writes a snapshot time's files: the CSV (and VTK, listed in `pvd`).
fn write_all(
    out: &std::path::Path,
    vtk: bool,
    kind: SchemeKind,
    t: f64,
    snap: &Snapshot,
    pvd: &mut Vec<(f64, String)>,
) -> Result<()> {
    let stem = hydro_snapshot_stem(kind, t);
    write_snapshot(&out.join("snapshots").join(format!("{stem}.csv")), snap)?;
    if vtk {
        write_vtk(&out.join("snapshots").join(format!("{stem}.vtu")), snap)?;
        pvd.push((t, format!("snapshots/{stem}.vtu")));
    }
    Ok(())
}

/// The whole state at (t, step) as a snapshot, with the true residual of its evaluation.
fn snapshot<const D: usize>(
    opts: &HydroRunOptions,
    problem: &HydroProblem<D>,
    layout: Layout,
    kind: SchemeKind,
    view: &HydroView,
    (t, step, residual): (f64, usize, f64),
) -> Snapshot {
    let domain = &problem.domain;
    let visc = opts.hydro.viscosity;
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
            h: problem.h.iter().copied().fold(0.0, f64::max),
            n,
            time: t,
            step,
            scheme: kind.name().into(),
            integrator: opts.integrator.name().into(),
            dt: opts.dt_max,
            solver: opts.solver.solver.name().into(),
            precond: opts.solver.precond_for(D, n).name().into(),
            tol: opts.solver.krylov.rtol,
            true_residual_inf: residual,
            viscosity: Some(visc.switch.name().into()),
        },
        positions: view.x.clone(),
        masses: problem.masses.clone(),
        h: problem.h.clone(),
        rho: view.rho.clone(),
        v: layout.velocities(&view.block).to_vec(),
        xdot: view.xdot.clone(),
        hydro: Some(HydroColumns {
            u: layout.energies(&view.block).to_vec(),
            p: view.p.clone(),
            alpha: visc.evolves().then(|| layout.alphas(&view.block).to_vec()),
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
