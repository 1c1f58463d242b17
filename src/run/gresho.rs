//! The Gresho–Chan vortex, both schemes, against its steady exact solution: the L1 error of
//! v_phi over 0.02 < r < 0.6 at t = 1, the density noise against time, and (on request) the
//! convergence of L1 with N.

use serde::Serialize;

use super::conservation::plot_conservation;
use super::hydro::{
    run_hydro, write_summary, HydroProblem, HydroProgress, HydroRun, HydroRunOptions,
};
use crate::error::{Error, Result};
use crate::geometry::Domain;
use crate::io::{plot_panels, PanelsOptions, XyPanel, XySeries, XyStyle};
use crate::par::Par;
use crate::problems::{
    glass, gresho_polar, gresho_pressure, gresho_velocity, gresho_vphi, GlassOptions, GRESHO_CENTRE,
};
use crate::scheme::SchemeKind;

/// The vortex's options.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GreshoOptions {
    /// Particle count of the main run.
    pub n: usize,
    /// Seed of the glass.
    pub seed: u64,
    /// Also run N = 32^2, 64^2, 128^2 (and up to `n_max`) and fit the slope.
    pub convergence: bool,
    /// The largest N of the convergence study (256^2 = 65536 adds that run).
    pub n_max: usize,
    /// The run's shared options (t_end 1 by default; an ideal gas).
    pub run: HydroRunOptions,
}

impl Default for GreshoOptions {
    /// N = 4096, gamma = 5/3, to t = 1, no convergence study.
    fn default() -> Self {
        GreshoOptions {
            n: 4096,
            seed: 1,
            convergence: false,
            n_max: 16384,
            run: HydroRunOptions {
                t_end: 1.0,
                ..Default::default()
            },
        }
    }
}

/// One scheme's vortex.
#[derive(Clone, Debug, Serialize)]
pub struct GreshoRun {
    /// The run (scheme, density errors against time, totals, drifts, solves).
    #[serde(flatten)]
    pub run: HydroRun,
    /// Particle count.
    pub n: usize,
    /// The mean |v_phi - v_phi,exact| over 0.02 < r < 0.6 at the end.
    pub l1_vphi: f64,
}

/// One point of the convergence study.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ConvergencePoint {
    /// The scheme.
    #[serde(serialize_with = "crate::named::serialize_name")]
    pub scheme: SchemeKind,
    /// Particle count.
    pub n: usize,
    /// L1(v_phi) at the end.
    pub l1_vphi: f64,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
}

/// The result of [`run_gresho`].
#[derive(Clone, Debug, Serialize)]
pub struct GreshoResult {
    /// The main run, one entry per scheme.
    pub runs: Vec<GreshoRun>,
    /// The convergence study (empty without it).
    pub convergence: Vec<ConvergencePoint>,
    /// The fitted slope of log L1 against log N^(1/2), per scheme (convergence study only).
    pub slopes: Vec<(String, f64)>,
    /// The options used.
    pub options: GreshoOptions,
}

/// The particles whose radius the metric counts.
pub const GRESHO_WINDOW: (f64, f64) = (0.02, 0.6);

/// L1(v_phi): the mean over particles with 0.02 < r < 0.6 of |v_phi,i - v_phi,exact(r_i)|.
pub fn gresho_l1(positions: &[f64], v: &[f64]) -> f64 {
    let (mut s, mut k) = (0.0, 0usize);
    for (x, vi) in positions.chunks_exact(2).zip(v.chunks_exact(2)) {
        let (r, e) = gresho_polar(&[x[0], x[1]]);
        if r > GRESHO_WINDOW.0 && r < GRESHO_WINDOW.1 {
            s += (vi[0] * e[0] + vi[1] * e[1] - gresho_vphi(r)).abs();
            k += 1;
        }
    }
    s / k.max(1) as f64
}

/// The vortex's initial state on a glass of `n` particles.
fn problem(n: usize, opts: &GreshoOptions, gamma: f64) -> Result<HydroProblem<2>> {
    let (pos, _) = glass::<2>(
        n,
        opts.seed,
        opts.run.kernel,
        opts.run.h_factor,
        &GlassOptions::default(),
    )?;
    let h = opts.run.h_factor / (n as f64).sqrt();
    let positions: Vec<f64> = pos.iter().flatten().copied().collect();
    let v = pos.iter().flat_map(gresho_velocity).collect();
    let u = pos
        .iter()
        .map(|x| gresho_pressure(gresho_polar(x).0) / (gamma - 1.0))
        .collect();
    Ok(HydroProblem {
        name: "gresho",
        domain: Domain::periodic_unit(),
        positions,
        masses: vec![1.0 / n as f64; n],
        h: vec![h; n],
        v,
        u,
        centre: GRESHO_CENTRE,
        density: Some(1.0),
        snapshot_times: Vec::new(),
    })
}

/// Runs the vortex for every scheme of `opts` (and the convergence study with
/// `opts.convergence`), writing `summary.json`, `gresho.png`, the final snapshots and
/// `convergence.png` when `opts.run.out` is set.
pub fn run_gresho(
    opts: &GreshoOptions,
    par: Par,
    progress: &mut dyn FnMut(HydroProgress),
) -> Result<GreshoResult> {
    let gamma = opts.run.ideal_gamma("the vortex")?;
    if opts.n < 16 {
        return Err(Error::invalid("n", format!("{} (at least 16)", opts.n)));
    }
    opts.run.validate()?;
    let main = problem(opts.n, opts, gamma)?;
    let runs: Vec<GreshoRun> = run_hydro(&main, &opts.run, par, progress)?
        .into_iter()
        .map(|run| finish(run, opts.n))
        .collect();
    let mut convergence = Vec::new();
    let mut slopes = Vec::new();
    if opts.convergence {
        let quiet = HydroRunOptions {
            out: None,
            vtk: false,
            ..opts.run.clone()
        };
        let mut n = 1024;
        while n <= opts.n_max.max(16384) {
            let p = problem(n, opts, gamma)?;
            for run in run_hydro(&p, &quiet, par, progress)? {
                let seconds = run.seconds;
                let g = finish(run, n);
                convergence.push(ConvergencePoint {
                    scheme: g.run.scheme,
                    n,
                    l1_vphi: g.l1_vphi,
                    seconds,
                });
            }
            n *= 4;
        }
        for &kind in &opts.run.schemes {
            let pts: Vec<(f64, f64)> = convergence
                .iter()
                .filter(|c| c.scheme == kind)
                .map(|c| ((c.n as f64).sqrt().ln(), c.l1_vphi.ln()))
                .collect();
            slopes.push((kind.name().to_string(), fit_slope(&pts)));
        }
    }
    let result = GreshoResult {
        runs,
        convergence,
        slopes,
        options: opts.clone(),
    };
    write_summary(&opts.run, &result)?;
    if let Some(out) = &opts.run.out {
        plot_gresho(&out.join("gresho.png"), &result)?;
        let runs: Vec<&HydroRun> = result.runs.iter().map(|r| &r.run).collect();
        let title = "Gresho–Chan vortex: conservation";
        plot_conservation(&out.join("conservation.png"), title, &runs)?;
        if opts.convergence {
            plot_convergence(&out.join("convergence.png"), &result)?;
        }
    }
    Ok(result)
}

fn finish(run: HydroRun, n: usize) -> GreshoRun {
    let last = run
        .last
        .as_ref()
        .expect("a finished run has its final state");
    let l1_vphi = gresho_l1(&last.positions, &last.v);
    GreshoRun { run, n, l1_vphi }
}

/// The least-squares slope of y against x (NaN for fewer than two points).
pub fn fit_slope(pts: &[(f64, f64)]) -> f64 {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return f64::NAN;
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

fn plot_gresho(path: &std::path::Path, r: &GreshoResult) -> Result<()> {
    let mut series: Vec<XySeries> = r
        .runs
        .iter()
        .enumerate()
        .map(|(k, run)| {
            let last = run.run.last.as_ref().expect("final state");
            let points = last
                .positions
                .chunks_exact(2)
                .zip(last.v.chunks_exact(2))
                .map(|(x, v)| {
                    let (rad, e) = gresho_polar(&[x[0], x[1]]);
                    (rad, v[0] * e[0] + v[1] * e[1])
                })
                .filter(|p| p.0 < 0.7)
                .collect();
            XySeries {
                label: format!("{} SPH (L1 = {:.2e})", run.run.scheme.name(), run.l1_vphi),
                points,
                style: XyStyle::Points(1),
                colour: k,
            }
        })
        .collect();
    series.push(XySeries {
        label: "exact".into(),
        points: (0..=700)
            .map(|k| k as f64 / 1000.0)
            .map(|x| (x, gresho_vphi(x)))
            .collect(),
        style: XyStyle::Line(2),
        colour: 2,
    });
    plot_panels(
        path,
        &[XyPanel {
            title: format!(
                "Gresho–Chan vortex, N = {}, t = {}",
                r.options.n, r.options.run.t_end
            ),
            x_label: "r".into(),
            y_label: "v_φ".into(),
            log_x: false,
            log_y: false,
            series,
        }],
        &PanelsOptions {
            width: 1100,
            height: 750,
            columns: 1,
            ..Default::default()
        },
    )
}

fn plot_convergence(path: &std::path::Path, r: &GreshoResult) -> Result<()> {
    let series = r
        .options
        .run
        .schemes
        .iter()
        .enumerate()
        .map(|(k, &kind)| {
            let slope = r
                .slopes
                .iter()
                .find(|s| s.0 == kind.name())
                .map_or(f64::NAN, |s| s.1);
            XySeries {
                label: format!("{} SPH (slope {slope:.2})", kind.name()),
                points: r
                    .convergence
                    .iter()
                    .filter(|c| c.scheme == kind)
                    .map(|c| ((c.n as f64).sqrt(), c.l1_vphi))
                    .collect(),
                style: XyStyle::Line(2),
                colour: k,
            }
        })
        .collect();
    plot_panels(
        path,
        &[XyPanel {
            title: "Gresho–Chan vortex: L1(v_φ) at t = 1".into(),
            x_label: "N^(1/2)".into(),
            y_label: "L1(v_φ)".into(),
            log_x: true,
            log_y: true,
            series,
        }],
        &PanelsOptions {
            width: 1000,
            height: 700,
            columns: 1,
            ..Default::default()
        },
    )
}
