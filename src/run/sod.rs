//! The Sod shock tube, both schemes, against the exact Riemann solution: the relative L1
//! errors of density, velocity and pressure over 0.7 <= x <= 1.3 at t = 0.2.

use serde::Serialize;

use super::conservation::plot_conservation;
use super::hydro::{
    run_hydro, write_summary, HydroProblem, HydroProgress, HydroRun, HydroRunOptions,
};
use crate::error::Result;
use crate::hydro::riemann::{RiemannSolution, State1d};
use crate::hydro::EquationOfState;
use crate::io::{plot_panels, PanelsOptions, XyPanel, XySeries, XyStyle};
use crate::kernel::KernelKind;
use crate::par::Par;
use crate::problems::{sod, SodSetup, SOD_LEFT, SOD_RIGHT};

/// The shock tube's options.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SodOptions {
    /// Particles along x.
    pub nx: usize,
    /// Particles across (each transverse axis); 20 in the DESIGN's 2D tube.
    pub ny: usize,
    /// Width of the initial ramps between the states, in spacings (0: sharp, DESIGN §3).
    pub smooth: f64,
    /// The run's shared options (t_end 0.2 by default; the equation of state must be an
    /// ideal gas).
    pub run: HydroRunOptions,
}

/// h over the spacing of the 3D tube (the default's 1.8 is 2D's): at 1.8 the shock
/// compresses the lattice along x to 3.8 spacings of h, A's smallest eigenvalue falls to
/// round-off, xdot = A^-1 v departs from v by 250 behind the shock at t = 0.07 and the step
/// collapses; at 1.5 |xdot - v| stays below 0.5 and the bound is met. docs/hydro.md.
pub const SOD_H_FACTOR_3D: f64 = 1.5;

impl Default for SodOptions {
    /// n_x = 400, 20 across, gamma = 5/3, to t = 0.2; Wendland C4 at h = 1.8 spacings and
    /// ramps of 2 spacings between the states. The mass-conserving scheme needs both: the
    /// truncated Gaussian's symmetric form loses definiteness at h = 1.5 spacings, C4's
    /// stays definite, and CG's iterations grow so fast with h that h = 2 no longer finishes
    /// in minutes; a sharp contact (8:1 in mass) makes xdot = A^-1 v ring until the solve
    /// fails. docs/hydro.md has the figures.
    fn default() -> Self {
        SodOptions {
            nx: 400,
            ny: 20,
            smooth: 2.0,
            run: HydroRunOptions {
                kernel: KernelKind::WendlandC4,
                h_factor: 1.8,
                t_end: 0.2,
                diag_every: 0.02,
                ..Default::default()
            },
        }
    }
}

/// The relative L1 errors of the window.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SodL1 {
    /// Of rho.
    pub density: f64,
    /// Of v_x.
    pub velocity_x: f64,
    /// Of P.
    pub pressure: f64,
}

/// One scheme's shock tube.
#[derive(Clone, Debug, Serialize)]
pub struct SodRun {
    /// The run (scheme, totals, solves, timings).
    #[serde(flatten)]
    pub run: HydroRun,
    /// The L1 errors at the end.
    pub l1: SodL1,
}

/// The result of [`run_sod`].
#[derive(Clone, Debug, Serialize)]
pub struct SodResult {
    /// One entry per scheme.
    pub runs: Vec<SodRun>,
    /// The options used.
    pub options: SodOptions,
    /// The exact star state (p*, v*).
    pub star: (f64, f64),
}

/// The window of the metric.
pub const SOD_WINDOW: (f64, f64) = (0.7, 1.3);

/// The relative L1 errors of particles at x (first coordinate of each) with (rho, v_x, P)
/// against the exact solution at time t, over [`SOD_WINDOW`].
pub fn sod_l1<const D: usize>(
    exact: &RiemannSolution,
    t: f64,
    positions: &[f64],
    rho: &[f64],
    v: &[f64],
    p: &[f64],
) -> SodL1 {
    let mut num = [0.0; 3];
    let mut den = [0.0; 3];
    for i in 0..rho.len() {
        let x = positions[i * D];
        if !(SOD_WINDOW.0..=SOD_WINDOW.1).contains(&x) {
            continue;
        }
        let e = exact.sample(x, t);
        for (k, (q, qe)) in [(rho[i], e.rho), (v[i * D], e.v), (p[i], e.p)]
            .into_iter()
            .enumerate()
        {
            num[k] += (q - qe).abs();
            den[k] += qe.abs();
        }
    }
    let rel = |k: usize| {
        if den[k] > 0.0 {
            num[k] / den[k]
        } else {
            num[k]
        }
    };
    SodL1 {
        density: rel(0),
        velocity_x: rel(1),
        pressure: rel(2),
    }
}

/// Runs the shock tube for every scheme of `opts`, writing `summary.json`, `sod.png` and the
/// final snapshots when `opts.run.out` is set.
pub fn run_sod<const D: usize>(
    opts: &SodOptions,
    par: Par,
    progress: &mut dyn FnMut(HydroProgress),
) -> Result<SodResult> {
    let gamma = opts.run.ideal_gamma("the shock tube")?;
    opts.run.validate()?;
    let init = sod::<D>(&SodSetup {
        nx: opts.nx,
        ny: opts.ny,
        gamma,
        smooth: opts.smooth,
    })?;
    let state = |s: (f64, f64, f64)| State1d {
        rho: s.0,
        v: s.1,
        p: s.2,
    };
    let exact = RiemannSolution::new(state(SOD_LEFT), state(SOD_RIGHT), gamma, 1.0)?;
    let centre = std::array::from_fn(|k| init.domain.lengths()[k] / 2.0);
    let problem = HydroProblem::from_initial("sod", init, opts.run.h_factor, centre);
    problem.domain.check_support(
        crate::kernel::Kernel::new(opts.run.kernel, D)?.support_over_h() * problem.h[0],
    )?;
    let runs = run_hydro(&problem, &opts.run, par, progress)?;
    let t = opts.run.t_end;
    let runs: Vec<SodRun> = runs
        .into_iter()
        .map(|run| {
            let last = run
                .last
                .as_ref()
                .expect("a finished run has its final state");
            let l1 = sod_l1::<D>(&exact, t, &last.positions, &last.rho, &last.v, &last.p);
            SodRun { run, l1 }
        })
        .collect();
    let result = SodResult {
        runs,
        options: opts.clone(),
        star: (exact.p_star(), exact.v_star()),
    };
    write_summary(&opts.run, &result)?;
    if let Some(out) = &opts.run.out {
        plot_sod::<D>(&out.join("sod.png"), &result, &exact)?;
        let runs: Vec<&HydroRun> = result.runs.iter().map(|r| &r.run).collect();
        plot_conservation(
            &out.join("conservation.png"),
            "Sod shock tube: conservation",
            &runs,
        )?;
    }
    Ok(result)
}

/// rho, v_x, P and u against x for each scheme, with the exact solution.
fn plot_sod<const D: usize>(
    path: &std::path::Path,
    r: &SodResult,
    exact: &RiemannSolution,
) -> Result<()> {
    let t = r.options.run.t_end;
    let len = 2.0;
    let xs: Vec<f64> = (0..=2000).map(|k| k as f64 * len / 2000.0).collect();
    let EquationOfState::IdealGas { gamma } = r.options.run.hydro.eos else {
        unreachable!("checked by run_sod")
    };
    let exact_of = |q: usize| -> Vec<(f64, f64)> {
        xs.iter()
            .map(|&x| {
                let s = exact.sample(x, t);
                let y = match q {
                    0 => s.rho,
                    1 => s.v,
                    2 => s.p,
                    _ => s.p / ((gamma - 1.0) * s.rho),
                };
                (x, y)
            })
            .collect()
    };
    let names = [
        "density ρ",
        "velocity v_x",
        "pressure P",
        "internal energy u",
    ];
    let panels = (0..4)
        .map(|q| {
            let mut series: Vec<XySeries> = r
                .runs
                .iter()
                .enumerate()
                .map(|(k, run)| {
                    let last = run.run.last.as_ref().expect("final state");
                    let points = (0..last.rho.len())
                        .map(|i| {
                            let y = match q {
                                0 => last.rho[i],
                                1 => last.v[i * D],
                                2 => last.p[i],
                                _ => last.u[i],
                            };
                            (last.positions[i * D], y)
                        })
                        .collect();
                    XySeries {
                        label: format!("{} SPH", run.run.scheme.name()),
                        points,
                        style: XyStyle::Points(2),
                        colour: k,
                    }
                })
                .collect();
            series.push(XySeries {
                label: "exact".into(),
                points: exact_of(q),
                style: XyStyle::Line(2),
                colour: 2,
            });
            XyPanel {
                title: names[q].into(),
                x_label: "x".into(),
                y_label: names[q].split(' ').next_back().unwrap_or("").into(),
                log_x: false,
                log_y: false,
                series,
            }
        })
        .collect::<Vec<_>>();
    plot_panels(
        path,
        &panels,
        &PanelsOptions {
            title: format!("Sod shock tube at t = {t}"),
            ..Default::default()
        },
    )
}
