//! The hydrodynamic problems end to end: the Sod tube against the exact Riemann solution, the
//! Gresho vortex's convergence, every integrator with forces, and the `sod` / `gresho` subcommands'
//! files (summary, snapshots that read back bit-exact, VTK that reads back, bad flags refused).

use lmc_sph::integrate::IntegratorKind;
use lmc_sph::io::read_vtu;
use lmc_sph::io::snapshot::read_snapshot;
use lmc_sph::prelude::*;
use lmc_sph::run::gresho::{run_gresho, GreshoOptions};
use lmc_sph::run::hydro::HydroRunOptions;
use lmc_sph::run::sod::{run_sod, SodOptions};

use crate::common::{lmc, run_ok, scratch};

/// Must-show 3: each scheme at n_x = 400 within 5 % of the exact solution in every relative
/// L1 of the window; the mass is a sum of fixed masses, so it drifts by nothing at all. The
/// mass-conserving scheme runs at the subcommand's defaults (Wendland C4, h = 1.8 spacings,
/// ramps of 2 spacings); the standard scheme misses the bound there (its constant h
/// under-resolves the rarefied star region, where the spacing doubles) and meets it with the
/// Gaussian at h = 1.5 spacings and sharp states, a kernel whose symmetric form is indefinite
/// at that h, so the mass-conserving scheme cannot use it. docs/hydro.md has both tables.
fn sod_cases(ny_standard: usize, ny_mc: usize, h_mc: f64) -> [SodOptions; 2] {
    let mc = SodOptions {
        ny: ny_mc,
        run: HydroRunOptions {
            schemes: vec![SchemeKind::MassConserving],
            h_factor: h_mc,
            ..SodOptions::default().run
        },
        ..Default::default()
    };
    let standard = SodOptions {
        ny: ny_standard,
        smooth: 0.0,
        run: HydroRunOptions {
            schemes: vec![SchemeKind::Standard],
            kernel: KernelKind::Gaussian,
            h_factor: 1.5,
            ..SodOptions::default().run
        },
        ..Default::default()
    };
    [standard, mc]
}

fn assert_sod_bound<const D: usize>(ny_standard: usize, ny_mc: usize, h_mc: f64) {
    for opts in sod_cases(ny_standard, ny_mc, h_mc) {
        let r = run_sod::<D>(&opts, Par::Rayon, &mut |_| {}).unwrap();
        let run = &r.runs[0];
        let (l1, s) = (run.l1, run.run.scheme);
        assert!(l1.density < 0.05, "{D}D {s}: density {}", l1.density);
        assert!(l1.velocity_x < 0.05, "{D}D {s}: velocity {}", l1.velocity_x);
        assert!(l1.pressure < 0.05, "{D}D {s}: pressure {}", l1.pressure);
        assert_eq!(run.run.drifts.mass, 0.0, "{D}D {s}");
    }
}

#[test]
fn sod_at_nx_400_meets_the_l1_bound_in_both_schemes() {
    assert_sod_bound::<2>(20, 20, SodOptions::default().run.h_factor);
}

/// The thin periodic 3D tube meets the 2D bound: 10 x 10 across for the standard scheme (the
/// Gaussian's support of 4.5 spacings must stay below half the width), 8 x 8 for the
/// mass-conserving one, at the 3D tube's h = 1.5 spacings (Wendland C4's support 3 spacings).
/// Tens of minutes in release, so run with `--ignored`; docs/hydro.md has the figures.
#[test]
#[ignore = "minutes: cargo test --release --test suite -- --ignored hydro_runs::"]
fn sod_in_a_thin_3d_tube_meets_the_same_bound() {
    assert_sod_bound::<3>(10, 8, lmc_sph::run::sod::SOD_H_FACTOR_3D);
}

/// Must-show 4: L1(v_phi) falls from 32^2 to 64^2 to 128^2 in both schemes (minutes: run
/// with `--ignored`; `lmc-sph gresho --convergence` prints the same study).
#[test]
#[ignore = "minutes: cargo test --release --test suite -- --ignored hydro_runs::"]
fn gresho_converges_from_32_squared_to_128_squared() {
    let mut by_scheme = std::collections::BTreeMap::<String, Vec<(usize, f64)>>::new();
    for n in [1024, 4096, 16384] {
        let opts = GreshoOptions {
            n,
            ..Default::default()
        };
        let r = run_gresho(&opts, Par::Rayon, &mut |_| {}).unwrap();
        for run in &r.runs {
            by_scheme
                .entry(run.run.scheme.to_string())
                .or_default()
                .push((n, run.l1_vphi));
        }
    }
    for (s, pts) in by_scheme {
        assert!(pts[2].1 < pts[1].1 && pts[1].1 < pts[0].1, "{s}: {pts:?}");
    }
}

/// The subcommand's files: the summary's fields, snapshots with the hydro columns that read
/// back bit-exact, and VTK files (with their series) whose arrays equal the snapshot's.
#[test]
fn sod_writes_its_summary_snapshots_and_vtk() {
    let out = scratch("hydro-sod");
    let summary = run_ok(&[
        "sod",
        "--nx",
        "40",
        "--ny",
        "10",
        "--t-end",
        "0.02",
        "--vtk",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let runs = summary["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for (run, scheme) in runs.iter().zip(["standard", "mass-conserving"]) {
        assert_eq!(run["scheme"], scheme);
        for q in ["density", "velocity_x", "pressure"] {
            assert!(run["l1"][q].as_f64().unwrap().is_finite(), "{q}");
        }
        for q in ["mass", "momentum", "angular_momentum", "energy"] {
            assert!(run["drifts"][q].as_f64().unwrap().is_finite(), "{q}");
        }
        let csv = out.join(format!("snapshots/{scheme}_t0.020.csv"));
        let snap = read_snapshot(&csv).unwrap();
        let header = std::fs::read_to_string(&csv).unwrap();
        assert!(header.starts_with("id,x,y,mass,h,rho,vx,vy,xdot_x,xdot_y,u,P\n"));
        let hc = snap.hydro.as_ref().expect("hydro columns");
        assert_eq!(snap.masses.len(), 400);
        let vtu = read_vtu(&csv.with_extension("vtu")).unwrap();
        assert_eq!(vtu.len(), 400);
        let field = |name: &str| {
            let f = vtu.fields.iter().find(|f| f.0 == name).unwrap();
            f.2.clone()
        };
        // Binary Float64 in the VTK file: the very bits of the CSV.
        assert_eq!(field("rho"), snap.rho);
        assert_eq!(field("P"), hc.p);
        assert_eq!(field("u"), hc.u);
        let v3: Vec<f64> = snap.v.chunks(2).flat_map(|c| [c[0], c[1], 0.0]).collect();
        assert_eq!(field("v"), v3);
        for i in 0..400 {
            assert_eq!(vtu.points[3 * i], snap.positions[2 * i]);
        }
    }
    let pvd = std::fs::read_to_string(out.join("sod.pvd")).unwrap();
    assert!(pvd.contains("snapshots/standard_t0.020.vtu"), "{pvd}");
    for f in ["sod.png", "conservation.png"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 0, "{f}");
    }
}

#[test]
fn gresho_writes_its_summary() {
    let out = scratch("hydro-gresho");
    let summary = run_ok(&[
        "gresho",
        "--n",
        "256",
        "--t-end",
        "0.02",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    for run in summary["runs"].as_array().unwrap() {
        assert_eq!(run["n"], 256);
        let l1 = run["l1_vphi"].as_f64().unwrap();
        // Early on the vortex is still close to its exact profile (v_phi up to 1).
        assert!(l1.is_finite() && l1 < 0.05, "{l1}");
        let times = run["times"].as_array().unwrap();
        assert!(times.len() >= 2);
        assert!(times[0]["max_abs"].as_f64().unwrap() >= 0.0);
    }
    assert!(std::fs::metadata(out.join("gresho.png")).unwrap().len() > 0);
    let snap = read_snapshot(&out.join("snapshots/standard_t0.020.csv")).unwrap();
    assert!(snap.hydro.is_some());
}

/// Must-show 6 at the command line: bad physics is refused before any work, with the flag's
/// name, exit code 2 and no panic.
#[test]
fn bad_physics_flags_are_refused() {
    for (flag, value, says) in [
        ("--courant", "0", "courant"),
        ("--courant", "1.5", "courant"),
        ("--gamma", "1", "gamma"),
        ("--gamma", "nan", "gamma"),
        ("--alpha", "-1", "alpha"),
        ("--smooth", "-1", "smooth"),
    ] {
        let out = scratch("hydro-bad");
        let o = lmc(&[
            "sod",
            "--nx",
            "40",
            flag,
            value,
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr).to_lowercase();
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(err.contains(says), "{flag} {value}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.join("summary.json").exists());
    }
}

/// Every integrator moves a shock tube with forces: the run finishes, mass is exact, and in
/// the standard scheme (which conserves energy pair by pair) the total energy drifts only by
/// the integrator's error, far below the 1e-3 a broken stage would leave.
#[test]
fn every_integrator_runs_the_shock_tube() {
    for integrator in IntegratorKind::ALL {
        let mut opts = SodOptions {
            nx: 40,
            ny: 10,
            ..Default::default()
        };
        opts.run.t_end = 0.05;
        opts.run.integrator = integrator;
        let r = run_sod::<2>(&opts, Par::Rayon, &mut |_| {}).unwrap();
        for run in &r.runs {
            let d = run.run.drifts;
            assert_eq!(d.mass, 0.0, "{integrator}");
            if run.run.scheme == SchemeKind::Standard {
                assert!(
                    d.energy.abs() < 1e-3,
                    "{integrator}: energy drift {}",
                    d.energy
                );
            }
        }
    }
}
