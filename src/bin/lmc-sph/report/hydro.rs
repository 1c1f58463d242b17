//! `lmc-sph bench --hydro`: one hydrodynamic step of each scheme (density, forces and, for the
//! mass-conserving scheme, the solve of Eq. (1) at both stages of midpoint RK2) on a perturbed
//! 2D lattice with a smooth vortical flow, and the ratio the hydrodynamics issue targets
//! (mass-conserving step at most 2x the standard one).

use std::time::Instant;

use lmc_sph::hydro::{Hydro, HydroOptions};
use lmc_sph::integrate::{Integrator, IntegratorKind};
use lmc_sph::prelude::*;
use lmc_sph::problems::{arrange, unit_box_particles, Arrangement};
use lmc_sph::run::hydro::hydro_solver;

/// One scheme's step at one size.
#[derive(Clone, Debug)]
pub struct HydroStepRow {
    /// Particle count.
    pub n: usize,
    /// The scheme.
    pub scheme: SchemeKind,
    /// Best of the repetitions: seconds of one step.
    pub step_s: f64,
    /// The solves' seconds within that step (0 for the standard scheme).
    pub solve_s: f64,
    /// Mean CG iterations of its solves.
    pub iterations: f64,
    /// Whether the solves kept the incomplete Cholesky pattern across solves
    /// (`PrecondOptions::ic_keep_pattern`).
    pub kept_pattern: bool,
}

/// The dropped-entry limit of the kept-pattern variant (a few 1e-3 pays: `ic_keep_pattern`).
const KEEP_PATTERN_LIMIT: f64 = 5e-3;

/// Times `reps` steps (after one warm-up step) of each scheme at each count; the best step.
pub fn measure_hydro(
    counts: &[usize],
    reps: usize,
    log: &mut dyn FnMut(&str),
) -> Result<Vec<HydroStepRow>> {
    let mut rows = Vec::new();
    for &n in counts {
        let pos = arrange::<2>(Arrangement::Perturbed, n, 7)?;
        let p = unit_box_particles(pos, 1.0)?;
        let kernel = Kernel::new(KernelKind::Gaussian, 2)?;
        let x0: Vec<f64> = p.positions().iter().flatten().copied().collect();
        let tau = 2.0 * std::f64::consts::PI;
        let v: Vec<f64> = x0
            .chunks(2)
            .flat_map(|c| [0.3 * (tau * c[1]).sin(), 0.3 * (tau * c[0]).sin()])
            .collect();
        let variants = [
            (SchemeKind::Standard, false),
            (SchemeKind::MassConserving, false),
            (SchemeKind::MassConserving, true),
        ];
        for (kind, kept_pattern) in variants {
            let mut solver = hydro_solver(VelocitySolverOptions::default());
            if kept_pattern {
                solver.precond_options.ic_keep_pattern = Some(KEEP_PATTERN_LIMIT);
            }
            let mut sys = Hydro::<2>::new(
                kind,
                solver,
                HydroOptions::default(),
                Domain::periodic_unit(),
                kernel,
                p.masses().to_vec(),
                p.h().to_vec(),
                Par::Rayon,
            )?;
            let mut block = sys.initial_block(&v, &vec![1.5; n])?;
            sys.scheme_mut().set_particle_velocity(&v)?;
            let mut x = x0.clone();
            let mut integ = Integrator::new(IntegratorKind::Midpoint, x.len(), block.len());
            let dt = 1e-4;
            let mut best = (f64::INFINITY, 0.0, 0.0);
            for s in 0..=reps {
                let before = sys.records().len();
                let start = Instant::now();
                integ.step(&mut sys, s as f64 * dt, dt, &mut x, &mut block)?;
                let secs = start.elapsed().as_secs_f64();
                let recs = &sys.records()[before..];
                let solve: f64 = recs.iter().map(|r| r.seconds).sum();
                let its = if recs.is_empty() {
                    0.0
                } else {
                    recs.iter().map(|r| r.iterations as f64).sum::<f64>() / recs.len() as f64
                };
                if s > 0 && secs < best.0 {
                    best = (secs, solve, its);
                }
            }
            let note = if kept_pattern { " (pattern kept)" } else { "" };
            log(&format!(
                "hydro {kind}{note} N = {n}: {:.3} s a step",
                best.0
            ));
            rows.push(HydroStepRow {
                n,
                scheme: kind,
                step_s: best.0,
                solve_s: best.1,
                iterations: best.2,
                kept_pattern,
            });
        }
    }
    Ok(rows)
}

/// The rows as a markdown table with the mass-conserving / standard ratio per count.
pub fn hydro_markdown(rows: &[HydroStepRow], threads: usize) -> String {
    let mut s = format!(
        "## Hydrodynamic step (2D, Gaussian h = spacing, midpoint RK2, {threads} threads)\n\n\
         Perturbed lattice, v = 0.3 (sin 2 pi y, sin 2 pi x), ideal gas u = 1.5, constant alpha = 1; \
         best of the timed steps. Target: mass-conserving <= 2x standard.\n\n\
         `kept`: the incomplete Cholesky pattern kept from solve to solve and factorised anew on \
         it while at most {KEEP_PATTERN_LIMIT:e} of the entries fall outside.\n\n\
         | N | standard s | mass-conserving s | of which solves s | CG it | ratio | kept s | of which solves s | CG it | ratio kept |\n\
         |---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    );
    let mut counts: Vec<usize> = rows.iter().map(|r| r.n).collect();
    counts.dedup();
    for n in counts {
        let find = |k: SchemeKind, kept: bool| {
            rows.iter()
                .find(|r| r.n == n && r.scheme == k && r.kept_pattern == kept)
        };
        let standard = find(SchemeKind::Standard, false);
        let (fresh, kept) = (
            find(SchemeKind::MassConserving, false),
            find(SchemeKind::MassConserving, true),
        );
        if let (Some(a), Some(b), Some(c)) = (standard, fresh, kept) {
            s.push_str(&format!(
                "| {n} | {:.3} | {:.3} | {:.3} | {:.1} | {:.2} | {:.3} | {:.3} | {:.1} | {:.2} |\n",
                a.step_s,
                b.step_s,
                b.solve_s,
                b.iterations,
                b.step_s / a.step_s,
                c.step_s,
                c.solve_s,
                c.iterations,
                c.step_s / a.step_s
            ));
        }
    }
    s
}
