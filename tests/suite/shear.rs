//! The shear-flow issue's required properties: the paper's effect from a glass, nothing from
//! an aligned lattice, every solve reproducing v, evolved against prescribed velocity,
//! bit-exact restarts and thread counts, and clear errors.

use std::path::PathBuf;

use lmc_sph::error::Error;
use lmc_sph::integrate::IntegratorKind;
use lmc_sph::io::snapshot::read_snapshot;
use lmc_sph::prelude::*;
use lmc_sph::problems::Arrangement;
use lmc_sph::run::shear::snapshot_stem;
use lmc_sph::run::{run_shear, ShearOptions, ShearResult};
use lmc_sph::scheme::{SchemeKind, VelocityMode};
use lmc_sph::solver::{SolverOptions, StopReason};

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lmc-sph-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn at(r: &ShearResult, scheme: SchemeKind, t: f64) -> lmc_sph::diagnostics::DensityError {
    let run = r.runs.iter().find(|run| run.scheme == scheme).unwrap();
    *run.times.iter().find(|e| (e.t - t).abs() < 1e-9).unwrap()
}

/// From a glass (the paper's setup, N = 4000, Gaussian h = 1/sqrt(N)): at t = 1 the standard
/// scheme's density error is several times the mass-conserving one's, at t = 2 it is of order
/// one; every solve of the run reproduces v to the tolerance, and xdot_x = 0.
#[test]
fn glass_start_shows_the_papers_effect_and_every_solve_reproduces_v() {
    let opts = ShearOptions {
        dt: 0.02,
        diag_every: 0.25,
        ..Default::default()
    };
    let r = run_shear::<2>(&opts, Par::Rayon, &mut |_| {}).unwrap();
    let (s1, m1) = (
        at(&r, SchemeKind::Standard, 1.0),
        at(&r, SchemeKind::MassConserving, 1.0),
    );
    let s2 = at(&r, SchemeKind::Standard, 2.0);
    eprintln!("t=1 standard {s1:?}\nt=1 mass-conserving {m1:?}\nt=2 standard {s2:?}");
    // The glass starts within 1% of rho = 1.
    assert!(r.initial_max_abs < 0.02, "initial {}", r.initial_max_abs);
    assert!(
        s1.max_abs >= 3.0 * m1.max_abs,
        "max: {} vs {}",
        s1.max_abs,
        m1.max_abs
    );
    assert!(
        s1.mean_abs >= 3.0 * m1.mean_abs,
        "mean: {} vs {}",
        s1.mean_abs,
        m1.mean_abs
    );
    assert!(
        (0.5..5.0).contains(&s2.max_abs),
        "standard at t = 2: {}",
        s2.max_abs
    );
    let mc = r
        .runs
        .iter()
        .find(|run| run.scheme == SchemeKind::MassConserving)
        .unwrap();
    let tol = opts.solver.krylov.rtol;
    assert_eq!(
        mc.solves.count,
        2 * mc.steps,
        "midpoint: two solves per step"
    );
    assert!(mc
        .records
        .iter()
        .all(|s| s.true_residual_inf <= tol && s.true_residual <= tol));
    assert!(mc.solves.max_true_residual <= tol);
    // Checked again at the output times by the on-the-fly operator, a different strategy:
    // agreement to the tolerance plus round-off.
    assert!(
        mc.output_residual_inf <= tol * (1.0 + 1e-3),
        "{}",
        mc.output_residual_inf
    );
    // v_x = 0 and A is linear: xdot_x = 0 exactly (the column's right-hand side vanishes).
    assert_eq!(mc.max_xdot_x, 0.0);
}

/// On the lattice aligned with the flow (80 x 50), columns slide rigidly and both schemes keep
/// the density at its initial error: a lattice start shows nothing.
#[test]
fn aligned_lattice_keeps_the_density_in_both_schemes() {
    let opts = ShearOptions {
        arrangement: Arrangement::Lattice,
        t_end: 1.0,
        dt: 0.02,
        diag_every: 0.25,
        snapshot_times: vec![],
        ..Default::default()
    };
    let r = run_shear::<2>(&opts, Par::Rayon, &mut |_| {}).unwrap();
    for scheme in SchemeKind::ALL {
        let e0 = at(&r, scheme, 0.0).max_abs;
        let e1 = at(&r, scheme, 1.0).max_abs;
        eprintln!("{scheme}: {e0:e} -> {e1:e}");
        // Columns slide rigidly: the density changes only through the dependence of the
        // lattice sum on the offsets between neighbouring columns, which stays within a factor
        // of two of the initial (lattice-sum) error, against the glass's growth by 100x.
        assert!(e1 <= 2.0 * e0, "{scheme}: max |rho - 1| went {e0} -> {e1}");
    }
}

/// The correction term of the evolved velocity vanishes analytically here (xdot - v is along
/// y, v depends on x only), so evolved and prescribed runs differ only by the SPH gradient's
/// discretisation error.
#[test]
fn evolved_and_prescribed_velocity_agree() {
    let base = ShearOptions {
        n: 1600,
        t_end: 1.0,
        dt: 0.02,
        diag_every: 0.5,
        snapshot_times: vec![],
        schemes: vec![SchemeKind::MassConserving],
        ..Default::default()
    };
    let p = run_shear::<2>(&base, Par::Rayon, &mut |_| {}).unwrap();
    let e = run_shear::<2>(
        &ShearOptions {
            velocity: VelocityMode::Evolved,
            ..base.clone()
        },
        Par::Rayon,
        &mut |_| {},
    )
    .unwrap();
    let (a, b) = (
        at(&p, SchemeKind::MassConserving, 1.0),
        at(&e, SchemeKind::MassConserving, 1.0),
    );
    // How far the evolved fluid velocity drifted from the exact steady field at the particles.
    let fin = e.runs[0].final_state.as_ref().unwrap();
    let drift = fin
        .positions
        .chunks_exact(2)
        .zip(fin.v.chunks_exact(2))
        .map(|(x, v)| {
            let exact = lmc_sph::problems::shear_velocity(&[x[0], x[1]]);
            (v[0] - exact[0]).abs().max((v[1] - exact[1]).abs())
        })
        .fold(0.0, f64::max);
    eprintln!("prescribed {a:?}\nevolved {b:?}\nmax |v - v_exact| at t = 1: {drift:e}");
    // The gradient's error moves v by a few 1e-3 (drift) and so the particles: the mean and
    // RMS errors agree within a few per cent; the max, one particle's value, is noisier.
    assert!(drift < 0.05, "evolved velocity drifted by {drift}");
    assert!(
        (a.mean_abs - b.mean_abs).abs() <= 0.05 * a.mean_abs,
        "{a:?} {b:?}"
    );
    assert!((a.rms - b.rms).abs() <= 0.05 * a.rms, "{a:?} {b:?}");
    assert!(
        (a.max_abs - b.max_abs).abs() <= 0.5 * a.max_abs,
        "{a:?} {b:?}"
    );
}

fn small(dir: &std::path::Path) -> ShearOptions {
    ShearOptions {
        n: 600,
        t_end: 0.2,
        dt: 0.01,
        diag_every: 0.05,
        snapshot_times: vec![0.0, 0.1],
        integrator: IntegratorKind::Rk4,
        solver: lmc_sph::velocity::VelocitySolverOptions {
            precond: Some(lmc_sph::precond::PrecondKind::BlockJacobi),
            ..ShearOptions::default().solver
        },
        out: Some(dir.to_path_buf()),
        ..Default::default()
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// A run restarted from its own snapshot at t = 0.1 ends bit-identical to the uninterrupted
/// run; the same seed gives bit-identical output on 1 and 2 threads; the snapshot round-trips.
#[test]
fn restart_and_thread_count_are_bit_exact() {
    let dir = tmp_dir("restart");
    let opts = small(&dir);
    let full = run_shear::<2>(&opts, Par::Rayon, &mut |_| {}).unwrap();
    for scheme in SchemeKind::ALL {
        let snap = dir
            .join("snapshots")
            .join(format!("{}.csv", snapshot_stem(scheme, 0.1)));
        let s = read_snapshot(&snap).unwrap();
        assert_eq!(s.meta.time, 0.1);
        assert_eq!(s.meta.scheme, scheme.name());
        let rdir = tmp_dir(&format!("restarted-{scheme}"));
        let restarted = run_shear::<2>(
            &ShearOptions {
                restart: Some(snap),
                out: Some(rdir.clone()),
                ..opts.clone()
            },
            Par::Rayon,
            &mut |_| {},
        )
        .unwrap();
        let a = full.runs.iter().find(|r| r.scheme == scheme).unwrap();
        let b = &restarted.runs[0];
        let (fa, fb) = (
            a.final_state.as_ref().unwrap(),
            b.final_state.as_ref().unwrap(),
        );
        assert_eq!(fa.meta.time, fb.meta.time);
        assert_eq!(
            bits(&fa.positions),
            bits(&fb.positions),
            "{scheme}: positions"
        );
        assert_eq!(bits(&fa.v), bits(&fb.v), "{scheme}: velocities");
        assert_eq!(bits(&fa.rho), bits(&fb.rho), "{scheme}: densities");
        // The final snapshot files are identical byte for byte.
        let name = format!("{}.csv", snapshot_stem(scheme, 0.2));
        let f1 = std::fs::read(dir.join("snapshots").join(&name)).unwrap();
        let f2 = std::fs::read(rdir.join("snapshots").join(&name)).unwrap();
        assert!(f1 == f2, "{scheme}: final snapshots differ");
        // The written snapshot reads back to the in-memory state.
        let back = read_snapshot(&dir.join("snapshots").join(&name)).unwrap();
        assert_eq!(bits(&back.positions), bits(&fa.positions));
        assert_eq!(bits(&back.xdot), bits(&fa.xdot));
        let _ = std::fs::remove_dir_all(&rdir);
    }
    // 1 and 2 threads.
    let threads = |k: usize| {
        let d = tmp_dir(&format!("threads{k}"));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(k)
            .build()
            .unwrap();
        let r = pool.install(|| run_shear::<2>(&small(&d), Par::Rayon, &mut |_| {}).unwrap());
        let _ = std::fs::remove_dir_all(&d);
        r.runs
            .iter()
            .map(|run| bits(&run.final_state.as_ref().unwrap().positions))
            .collect::<Vec<_>>()
    };
    assert!(threads(1) == threads(2), "1 and 2 threads differ");
    let _ = std::fs::remove_dir_all(&dir);
}

/// On rayon the two schemes step at once (`CONCURRENT_SCHEMES_MAX_N`); sequentially
/// (`Par::Seq`) one after the other: the same bits and records either way, and every scheme
/// reports its progress at each output time, in time order.
#[test]
fn concurrent_schemes_equal_sequential_ones_and_report_progress() {
    let run = |par: Par, name: &str| {
        let d = tmp_dir(name);
        let mut reports = Vec::new();
        let r = run_shear::<2>(&small(&d), par, &mut |p| reports.push((p.scheme, p.t))).unwrap();
        let _ = std::fs::remove_dir_all(&d);
        (r, reports)
    };
    let (a, ra) = run(Par::Rayon, "concurrent");
    let (b, rb) = run(Par::Seq, "sequential");
    assert_eq!(a.runs.len(), 2);
    for (x, y) in a.runs.iter().zip(&b.runs) {
        assert_eq!(x.scheme, y.scheme);
        let (fx, fy) = (
            x.final_state.as_ref().unwrap(),
            y.final_state.as_ref().unwrap(),
        );
        assert_eq!(bits(&fx.positions), bits(&fy.positions), "{}", x.scheme);
        assert_eq!(bits(&fx.xdot), bits(&fy.xdot), "{}", x.scheme);
        assert_eq!(format!("{:?}", x.times), format!("{:?}", y.times));
        let its =
            |r: &lmc_sph::run::ShearRun| r.records.iter().map(|s| s.iterations).collect::<Vec<_>>();
        assert_eq!(its(x), its(y));
    }
    for reports in [&ra, &rb] {
        for run in &a.runs {
            let ts: Vec<f64> = reports
                .iter()
                .filter(|r| r.0 == run.scheme)
                .map(|r| r.1)
                .collect();
            assert_eq!(ts.len(), run.times.len(), "{}", run.scheme);
            assert!(ts.windows(2).all(|w| w[0] < w[1]));
        }
    }
    // Sequentially, the first scheme reports all its times before the second begins.
    assert!(rb[..a.runs[0].times.len()]
        .iter()
        .all(|r| r.0 == a.runs[0].scheme));
}

#[test]
fn bad_options_fail_before_any_work() {
    let good = ShearOptions {
        n: 400,
        t_end: 0.1,
        ..Default::default()
    };
    let bad = [
        ShearOptions {
            t_end: 0.0,
            ..good.clone()
        },
        ShearOptions {
            t_end: -1.0,
            ..good.clone()
        },
        ShearOptions {
            dt: 0.0,
            ..good.clone()
        },
        ShearOptions {
            dt: f64::NAN,
            ..good.clone()
        },
        ShearOptions {
            h_factor: -1.0,
            ..good.clone()
        },
        ShearOptions {
            n: 0,
            ..good.clone()
        },
        ShearOptions {
            solver: lmc_sph::velocity::VelocitySolverOptions {
                krylov: SolverOptions {
                    rtol: -1.0,
                    ..Default::default()
                },
                ..Default::default()
            },
            ..good.clone()
        },
        // An output directory below a regular file cannot be created.
        ShearOptions {
            out: Some(PathBuf::from("/proc/self/status/out")),
            ..good.clone()
        },
    ];
    for opts in bad {
        let t = std::time::Instant::now();
        let r = run_shear::<2>(&opts, Par::Rayon, &mut |_| panic!("no work may start"));
        assert!(r.is_err(), "{opts:?}");
        assert!(t.elapsed().as_secs_f64() < 1.0);
    }
    assert!(run_shear::<1>(&good, Par::Rayon, &mut |_| {}).is_err());
    assert!("rk5".parse::<IntegratorKind>().is_err());
    assert!("glassy".parse::<Arrangement>().is_err());
}

/// A solver failure mid-run stops the run with the time, the step and the solver's reason,
/// and keeps the snapshots already written. On the aligned 50 x 80 lattice sin 2 pi x is an
/// eigenvector of A at t = 0 (one iteration suffices), once the columns have slid it is not: a
/// cap of one iteration passes the t = 0 output and fails within the first step.
#[test]
fn solver_failure_mid_run_is_reported_with_time_and_step() {
    let dir = tmp_dir("failure");
    let opts = ShearOptions {
        arrangement: Arrangement::Lattice,
        t_end: 1.0,
        dt: 0.05,
        snapshot_times: vec![0.0],
        schemes: vec![SchemeKind::MassConserving],
        solver: lmc_sph::velocity::VelocitySolverOptions {
            precond: Some(lmc_sph::precond::PrecondKind::None),
            krylov: SolverOptions {
                max_iter: 1,
                ..Default::default()
            },
            ..Default::default()
        },
        out: Some(dir.clone()),
        ..Default::default()
    };
    match run_shear::<2>(&opts, Par::Rayon, &mut |_| {}) {
        Err(Error::RunStopped {
            scheme,
            t,
            step,
            source,
        }) => {
            assert_eq!(scheme, "mass-conserving");
            assert!((0.0..1.0).contains(&t));
            eprintln!("stopped at t = {t}, step {step}: {source}");
            match *source {
                Error::Solver { reason, ref stats } => {
                    assert_eq!(reason, StopReason::MaxIterations);
                    assert_eq!(stats.iterations, 1);
                }
                other => panic!("expected a solver failure, got {other}"),
            }
            let snap = dir.join("snapshots").join(format!(
                "{}.csv",
                snapshot_stem(SchemeKind::MassConserving, 0.0)
            ));
            assert!(snap.exists(), "the t = 0 snapshot must survive the failure");
        }
        other => panic!("expected RunStopped, got {other:?}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scheme's time loop builds each configuration into the memory of the last one it was
/// handed back (`System::rates` recycles its own): the rates are bit for bit those of
/// configurations built anew, step after step, for both schemes and both velocity modes.
#[test]
fn scheme_rates_from_recycled_configurations_equal_fresh_ones() {
    use lmc_sph::integrate::System;
    use lmc_sph::problems::{arrange, shear_velocity, unit_box_particles};
    let pos = arrange::<2>(Arrangement::Perturbed, 900, 4).unwrap();
    let p = unit_box_particles(pos, 1.0).unwrap();
    let x0: Vec<f64> = p.positions().iter().flatten().copied().collect();
    let field: lmc_sph::scheme::VelocityField<2> = std::sync::Arc::new(|x, _| shear_velocity(x));
    for kind in SchemeKind::ALL {
        for velocity in [VelocityMode::Prescribed, VelocityMode::Evolved] {
            // The default gradient (corrected) and solver.
            let make = || scheme_of(&p, kind, velocity, &field);
            let (mut recycling, mut fresh) = (make(), make());
            let (mut x, mut v) = (
                x0.clone(),
                p.positions()
                    .iter()
                    .flat_map(shear_velocity)
                    .collect::<Vec<_>>(),
            );
            for step in 0..3 {
                let (mut dx, mut dv) = (vec![0.0; x.len()], vec![0.0; x.len()]);
                recycling
                    .rates(0.01 * step as f64, &x, &v, &mut dx, &mut dv)
                    .unwrap();
                // The fresh scheme's configurations are dropped, never handed back.
                let c = fresh.evaluate(0.01 * step as f64, &x, &v).unwrap();
                drop(c);
                let bits = |a: &[f64]| a.iter().map(|z| z.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&dx),
                    bits(fresh.particle_velocity()),
                    "{kind:?} {velocity:?} step {step}"
                );
                for (xi, d) in x.iter_mut().zip(&dx) {
                    *xi = (*xi + 0.004 * d).rem_euclid(1.0);
                }
                for (vi, a) in v.iter_mut().zip(&dv) {
                    *vi += 0.004 * a;
                }
            }
        }
    }
}

/// A 2D scheme of `kind` for the particles `p` in the periodic unit box, the Gaussian at
/// h = Delta; `field` is the prescribed velocity (taken in that mode only).
fn scheme_of(
    p: &lmc_sph::particles::Particles<2>,
    kind: SchemeKind,
    velocity: VelocityMode,
    field: &lmc_sph::scheme::VelocityField<2>,
) -> lmc_sph::scheme::Scheme<2> {
    let opts = lmc_sph::scheme::SchemeOptions {
        kind,
        velocity,
        ..Default::default()
    };
    let field = (velocity == VelocityMode::Prescribed).then(|| field.clone());
    let kernel = Kernel::new(KernelKind::Gaussian, 2).unwrap();
    let (m, h) = (p.masses().to_vec(), p.h().to_vec());
    lmc_sph::scheme::Scheme::new(
        opts,
        Domain::periodic_unit(),
        kernel,
        m,
        h,
        field,
        Par::Rayon,
    )
    .unwrap()
}

/// An output time's evaluation (`Scheme::evaluate_held`) serves the next stage at the same
/// state: the rates are bit for bit those of a second solve (which, warm started at the
/// solution, stops at zero iterations), and the record is the held solve's. At another
/// state, or after a new warm start, the scheme solves again.
#[test]
fn a_held_evaluation_serves_the_next_stage_at_its_state() {
    use lmc_sph::integrate::System;
    use lmc_sph::problems::{arrange, shear_velocity, unit_box_particles};
    let pos = arrange::<2>(Arrangement::Perturbed, 900, 5).unwrap();
    let p = unit_box_particles(pos, 1.0).unwrap();
    let x: Vec<f64> = p.positions().iter().flatten().copied().collect();
    let v: Vec<f64> = p.positions().iter().flat_map(shear_velocity).collect();
    let field: lmc_sph::scheme::VelocityField<2> = std::sync::Arc::new(|x, _| shear_velocity(x));
    for velocity in [VelocityMode::Prescribed, VelocityMode::Evolved] {
        let make = || scheme_of(&p, SchemeKind::MassConserving, velocity, &field);
        let (mut held, mut plain) = (make(), make());
        let n = x.len();
        let (mut dx, mut dv, mut px, mut pv) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        held.evaluate_held(0.5, &x, &v).unwrap();
        assert!(
            held.records().is_empty(),
            "an output's solve is not recorded yet"
        );
        assert!(held.held_configuration().is_some());
        held.rates(0.5, &x, &v, &mut dx, &mut dv).unwrap();
        assert!(held.held_configuration().is_none());
        drop(plain.evaluate(0.5, &x, &v).unwrap());
        plain.rates(0.5, &x, &v, &mut px, &mut pv).unwrap();
        assert_eq!(bits(&dx), bits(&px), "{velocity:?}");
        assert_eq!(bits(&dv), bits(&pv), "{velocity:?}");
        let (h, q) = (held.records(), plain.records());
        assert_eq!(h.len(), 1);
        assert!(h[0].iterations > 0);
        assert_eq!(h[0].iterations, q[0].iterations);
        assert_eq!(
            q[1].iterations, 0,
            "the second solve has nothing left to do"
        );
        // Another state (not a translation, which leaves A as it was): solved and recorded
        // anew.
        let moved: Vec<f64> = x
            .iter()
            .enumerate()
            .map(|(k, xi)| (xi + 2e-3 * (k as f64).sin()).rem_euclid(1.0))
            .collect();
        held.evaluate_held(0.5, &x, &v).unwrap();
        held.rates(0.5, &moved, &v, &mut dx, &mut dv).unwrap();
        plain.rates(0.5, &moved, &v, &mut px, &mut pv).unwrap();
        assert_eq!(bits(&dx), bits(&px));
        assert_eq!(held.records().len(), 2);
        assert!(held.records()[1].iterations > 0);
        // A new warm start drops what was held: the next stage solves from it.
        held.evaluate_held(0.5, &x, &v).unwrap();
        held.set_particle_velocity(&v).unwrap();
        assert!(held.held_configuration().is_none());
        held.rates(0.5, &x, &v, &mut dx, &mut dv).unwrap();
        assert_eq!(held.records().len(), 3);
        assert!(held.records()[2].iterations > 0);
        plain.set_particle_velocity(&v).unwrap();
        plain.rates(0.5, &x, &v, &mut px, &mut pv).unwrap();
        assert_eq!(bits(&dx), bits(&px));
    }
}

/// The standard scheme's stages build no configuration (xdot = v needs no neighbours): the
/// rates are still those of `Scheme::evaluate` bit for bit, at positions outside the box
/// too (wrapped as a configuration wraps them), and a non-finite position is refused.
#[test]
fn standard_rates_without_a_configuration_equal_evaluated_ones() {
    use lmc_sph::integrate::System;
    use lmc_sph::problems::{arrange, shear_velocity, unit_box_particles};
    let pos = arrange::<2>(Arrangement::Perturbed, 400, 6).unwrap();
    let p = unit_box_particles(pos, 1.0).unwrap();
    // Shifted by whole and partial box lengths: a stage's positions need not lie inside.
    let x: Vec<f64> = p
        .positions()
        .iter()
        .flatten()
        .enumerate()
        .map(|(k, c)| c + [1.0, -0.25, -2.0, 0.5][k % 4])
        .collect();
    let v: Vec<f64> = p.positions().iter().flat_map(shear_velocity).collect();
    let field: lmc_sph::scheme::VelocityField<2> =
        std::sync::Arc::new(|x, t| [0.0, (2.0 * std::f64::consts::PI * x[0]).sin() * (1.0 + t)]);
    for velocity in [VelocityMode::Prescribed, VelocityMode::Evolved] {
        let make = || scheme_of(&p, SchemeKind::Standard, velocity, &field);
        let (mut staged, mut evaluated) = (make(), make());
        let n = x.len();
        let (mut dx, mut dv) = (vec![0.0; n], vec![1.0; n]);
        staged.rates(0.3, &x, &v, &mut dx, &mut dv).unwrap();
        drop(evaluated.evaluate(0.3, &x, &v).unwrap());
        assert_eq!(
            bits(&dx),
            bits(evaluated.particle_velocity()),
            "{velocity:?}"
        );
        assert_eq!(
            bits(staged.fluid_velocity()),
            bits(evaluated.fluid_velocity())
        );
        assert!(dv.iter().all(|&a| a == 0.0));
        assert!(staged.records().is_empty());
        let mut bad = x.clone();
        bad[7] = f64::NAN;
        assert!(staged.rates(0.3, &bad, &v, &mut dx, &mut dv).is_err());
    }
}
