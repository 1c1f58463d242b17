//! The `lmc-sph` command line, run as a user runs it: exports that read back bit-exact and
//! agree with the library, JSON that parses, solves that meet their tolerance, and bad input
//! that gets a clear message and a non-zero exit (never a panic).

use std::process::Output;

use lmc_sph::io::{read_csv, read_matrix_market};
use lmc_sph::kernel::KernelKind;
use lmc_sph::precond::PrecondKind;
use lmc_sph::prelude::*;
use lmc_sph::problems::{arrange, shear_map, unit_box_particles, Arrangement};
use lmc_sph::solver::SolverKind;
use serde_json::Value;

use crate::common::{lmc, scratch};

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The configuration the CLI builds for these flags, built here through the library.
fn library_config<const D: usize>(
    arrangement: Arrangement,
    n: usize,
    seed: u64,
    kernel: KernelKind,
    h_factor: f64,
    sheared_to: f64,
) -> Configuration<D> {
    let mut pos = arrange::<D>(arrangement, n, seed).unwrap();
    if sheared_to != 0.0 {
        shear_map(&mut pos, sheared_to).unwrap();
    }
    let domain = Domain::<D>::periodic_unit();
    domain.wrap_all(&mut pos).unwrap();
    let particles = unit_box_particles(pos, h_factor).unwrap();
    Configuration::new(
        particles,
        domain,
        Kernel::new(kernel, D).unwrap(),
        Par::Rayon,
    )
    .unwrap()
}

/// Asserts that a command failed with a clean message, not a panic.
fn assert_clean_failure(o: &Output, code: i32) -> String {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "stderr: {err}");
    assert!(err.starts_with("error:"), "stderr: {err}");
    assert!(!err.contains("panicked"), "stderr: {err}");
    err
}

fn assert_same_matrix(a: &sprs::CsMat<f64>, b: &sprs::CsMat<f64>) {
    assert_eq!(a.shape(), b.shape());
    assert_eq!(a.indptr().raw_storage(), b.indptr().raw_storage());
    assert_eq!(a.indices(), b.indices());
    let bits = |m: &sprs::CsMat<f64>| m.data().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(a), bits(b));
}

#[test]
fn operator_export_reads_back_bit_exact() {
    let dir = scratch("operator-2d");
    let d = dir.to_str().unwrap();
    let o = lmc(&[
        "operator",
        "--n",
        "400",
        "--seed",
        "3",
        "--kernel",
        "wendland-c4",
        "--h-factor",
        "1.2",
        "--export",
        d,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for what in [
        "N = 400",
        "neighbours",
        "nnz",
        "row sums",
        "symmetry",
        "kd-tree",
    ] {
        assert!(text.contains(what), "missing '{what}' in:\n{text}");
    }
    for f in ["particles.csv", "meta.json", "A.mtx", "S.mtx"] {
        assert!(dir.join(f).is_file(), "{f} not written");
    }
    let c = library_config::<2>(
        Arrangement::Perturbed,
        400,
        3,
        KernelKind::WendlandC4,
        1.2,
        0.0,
    );

    // particles.csv: exact header, positions, masses and h bit-exact.
    let raw = std::fs::read_to_string(dir.join("particles.csv")).unwrap();
    assert_eq!(raw.lines().next(), Some("id,x,y,mass,h"));
    let table = read_csv(&dir.join("particles.csv")).unwrap();
    assert_eq!(table.rows.len(), 400);
    let p = c.particles();
    for (i, row) in table.rows.iter().enumerate() {
        assert_eq!(row[0], i as f64);
        assert_eq!(row[1].to_bits(), p.positions()[i][0].to_bits());
        assert_eq!(row[2].to_bits(), p.positions()[i][1].to_bits());
        assert_eq!(row[3].to_bits(), p.masses()[i].to_bits());
        assert_eq!(row[4].to_bits(), p.h()[i].to_bits());
    }

    // meta.json: the keys and their values.
    let meta: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["dimension"], 2);
    assert_eq!(meta["n"], 400);
    assert_eq!(meta["box"]["lengths"], serde_json::json!([1.0, 1.0]));
    assert_eq!(meta["box"]["periodic"], serde_json::json!([true, true]));
    assert_eq!(meta["kernel"]["name"], "wendland-c4");
    assert_eq!(
        meta["kernel"]["support_over_h"].as_f64(),
        Some(c.kernel().support_over_h())
    );
    assert_eq!(
        meta["h"].as_f64().map(f64::to_bits),
        Some(p.h()[0].to_bits())
    );

    // A.mtx and S.mtx: the assembled operators, bit for bit.
    let a = read_matrix_market(&dir.join("A.mtx")).unwrap();
    assert_same_matrix(&a, &lmc_sph::operator::assemble_sparse(&c, Form::Average));
    let s = read_matrix_market(&dir.join("S.mtx")).unwrap();
    assert_same_matrix(&s, &lmc_sph::operator::assemble_sparse(&c, Form::Symmetric));
    // And what the report claims about them holds: rows of A sum to one, S is symmetric.
    for (i, row) in a.outer_iterator().enumerate() {
        let sum: f64 = row.data().iter().sum();
        assert!((sum - 1.0).abs() < 1e-13, "row {i} sums to {sum}");
    }
    for (&v, (i, j)) in s.iter() {
        assert_eq!(s.get(j, i), Some(&v));
    }
}

#[test]
fn operator_export_in_3d_has_a_z_column() {
    let dir = scratch("operator-3d");
    let o = lmc(&[
        "operator",
        "--dim",
        "3",
        "--n",
        "512",
        "--arrangement",
        "lattice",
        "--export",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let raw = std::fs::read_to_string(dir.join("particles.csv")).unwrap();
    assert_eq!(raw.lines().next(), Some("id,x,y,z,mass,h"));
    let meta: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["dimension"], 3);
    assert_eq!(meta["box"]["lengths"].as_array().unwrap().len(), 3);
    let c = library_config::<3>(Arrangement::Lattice, 512, 1, KernelKind::Gaussian, 1.0, 0.0);
    let a = read_matrix_market(&dir.join("A.mtx")).unwrap();
    assert_same_matrix(&a, &lmc_sph::operator::assemble_sparse(&c, Form::Average));
}

/// Every pair `SolverKind::accepts`.
fn applicable_pairs() -> Vec<(SolverKind, PrecondKind)> {
    lmc_sph::solver::sound_pairs()
}

#[test]
fn solve_all_json_every_pair_converges_on_an_spd_case() {
    // Gaussian h = spacing on a perturbed lattice: S is SPD and well conditioned.
    let tol = 1e-10;
    let o = lmc(&[
        "solve", "--n", "400", "--all", "--json", "--tol", "1e-10", "--seed", "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: Value = serde_json::from_str(&stdout(&o)).expect("--json prints JSON only");
    let rows = rows.as_array().expect("an array");
    let pairs = applicable_pairs();
    assert_eq!(rows.len(), pairs.len());
    let keys = [
        "solver",
        "precond",
        "iterations",
        "applications",
        "setup_s",
        "solve_s",
        "true_residual",
        "reason",
    ];
    for (row, (m, p)) in rows.iter().zip(&pairs) {
        let obj = row.as_object().unwrap();
        let mut got: Vec<&str> = obj.keys().map(|k| k.as_str()).collect();
        let mut want = keys.to_vec();
        got.sort_unstable();
        want.sort_unstable();
        assert_eq!(got, want, "keys of {row}");
        assert_eq!(row["solver"], m.name());
        if *m != SolverKind::Direct {
            assert_eq!(row["precond"], p.name());
        }
        assert_eq!(row["reason"], "converged", "{row}");
        let res = row["true_residual"].as_f64().unwrap();
        assert!(res <= tol, "{row}");
        assert!(row["setup_s"].as_f64().unwrap() >= 0.0);
        assert!(row["solve_s"].as_f64().unwrap() >= 0.0);
        // The final fresh check is one application at least.
        assert!(row["applications"].as_u64().unwrap() >= 1);
    }
}

#[test]
fn solve_export_satisfies_eq1_and_the_shear_symmetry() {
    let dir = scratch("solve-export");
    let tol = 1e-10;
    let o = lmc(&[
        "solve",
        "--n",
        "900",
        "--sheared-to",
        "1",
        "--kernel",
        "wendland-c4",
        "--h-factor",
        "1.2",
        "--solver",
        "cg",
        "--precond",
        "ic0",
        "--export",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["particles.csv", "meta.json", "stats.json"] {
        assert!(dir.join(f).is_file(), "{f} not written");
    }
    let raw = std::fs::read_to_string(dir.join("particles.csv")).unwrap();
    assert_eq!(
        raw.lines().next(),
        Some("id,x,y,mass,h,rho,vx,vy,xdot_x,xdot_y")
    );
    let t = read_csv(&dir.join("particles.csv")).unwrap();
    let c = library_config::<2>(
        Arrangement::Perturbed,
        900,
        1,
        KernelKind::WendlandC4,
        1.2,
        1.0,
    );
    let n = c.len();
    let col = |name: &str| t.values(name).unwrap();
    let (x, y, rho) = (col("x"), col("y"), col("rho"));
    for i in 0..n {
        assert_eq!(x[i].to_bits(), c.particles().positions()[i][0].to_bits());
        assert_eq!(y[i].to_bits(), c.particles().positions()[i][1].to_bits());
        assert_eq!(rho[i].to_bits(), c.density()[i].to_bits());
    }
    let (vx, vy, xx, xy) = (col("vx"), col("vy"), col("xdot_x"), col("xdot_y"));
    // The shear field: v = (0, sin 2 pi x).
    for i in 0..n {
        assert_eq!(vx[i], 0.0);
        assert_eq!(
            vy[i].to_bits(),
            (2.0 * std::f64::consts::PI * x[i]).sin().to_bits()
        );
    }
    // v_x = 0 and A is linear, so xdot_x is zero to round-off.
    let vy_max = vy.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    assert!(xx.iter().all(|v| v.abs() <= 1e-12 * vy_max), "xdot_x");
    // The exported xdot solves Eq. (1): a fresh matrix-free A xdot reproduces v.
    let xdot: Vec<f64> = (0..n).flat_map(|i| [xx[i], xy[i]]).collect();
    let v: Vec<f64> = (0..n).flat_map(|i| [vx[i], vy[i]]).collect();
    let mut av = vec![0.0; 2 * n];
    lmc_sph::operator::build(&c, Strategy::OnTheFly, Form::Average)
        .unwrap()
        .apply(&xdot, &mut av, 2);
    let rn: f64 = av.iter().zip(&v).map(|(a, b)| (a - b) * (a - b)).sum();
    let vn: f64 = v.iter().map(|b| b * b).sum();
    // The solver measured <= tol with the cached-weights operator; the on-the-fly one agrees
    // to round-off, far below the tolerance.
    assert!((rn / vn).sqrt() <= 1.01 * tol, "{}", (rn / vn).sqrt());

    let stats: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["exported"]["solver"], "cg");
    assert_eq!(stats["exported"]["precond"], "ic0");
    let run = &stats["runs"][0];
    assert_eq!(run["row"]["reason"], "converged");
    assert!(run["stats"]["true_residual"].as_f64().unwrap() <= tol);
    assert!(!run["stats"]["residual_history"]
        .as_array()
        .unwrap()
        .is_empty());
    let meta: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["n"], 900);
    assert_eq!(meta["kernel"]["name"], "wendland-c4");
    assert_eq!(meta["sheared_to"].as_f64(), Some(1.0));
}

#[test]
fn random_field_is_seeded_and_fills_every_component() {
    let run = |seed: &str, name: &str| {
        let dir = scratch(name);
        let o = lmc(&[
            "solve",
            "--field",
            "random",
            "--seed",
            seed,
            "--dim",
            "3",
            "--n",
            "512",
            "--export",
            dir.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        read_csv(&dir.join("particles.csv")).unwrap()
    };
    let a = run("5", "random-a");
    let b = run("5", "random-b");
    let c = run("6", "random-c");
    assert_eq!(
        a.header,
        ["id", "x", "y", "z", "mass", "h", "rho", "vx", "vy", "vz", "xdot_x", "xdot_y", "xdot_z"]
    );
    assert_eq!(a, b, "same seed, same field and solution");
    for name in ["vx", "vy", "vz"] {
        let v = a.values(name).unwrap();
        assert!(v.iter().all(|x| x.abs() <= 1.0), "{name} in [-1, 1]");
        assert!(v.iter().filter(|x| **x != 0.0).count() == v.len(), "{name}");
        assert_ne!(v, c.values(name).unwrap(), "{name} depends on the seed");
    }
}

#[test]
fn all_exits_zero_when_pairs_fail_but_a_single_failure_exits_one() {
    // One iteration is not enough for an iterative method on this system (only the direct
    // solve and the exact preconditioner can finish in one).
    let o = lmc(&["solve", "--n", "400", "--all", "--json", "--max-iter", "1"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rows: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let rows = rows.as_array().unwrap();
    let failed: Vec<&Value> = rows.iter().filter(|r| r["reason"] != "converged").collect();
    assert!(!failed.is_empty());
    for r in &failed {
        assert_eq!(r["reason"], "max-iterations", "{r}");
        assert!(r["precond"] != "exact" && r["solver"] != "direct", "{r}");
    }
    let o = lmc(&[
        "solve",
        "--n",
        "400",
        "--max-iter",
        "1",
        "--precond",
        "none",
    ]);
    let err = assert_clean_failure(&o, 1);
    assert!(err.contains("max-iterations"), "{err}");
    // The row is still printed, so a user sees how far it got.
    assert!(stdout(&o).contains("max-iterations"));
}

#[test]
fn cg_on_an_indefinite_spline_system_says_so() {
    // The cubic spline at h = 1.5 spacing makes S indefinite: CG must stop with that reason.
    let o = lmc(&[
        "solve",
        "--n",
        "1600",
        "--kernel",
        "cubic-spline",
        "--h-factor",
        "1.5",
        "--solver",
        "cg",
        "--precond",
        "none",
        "--json",
    ]);
    assert_clean_failure(&o, 1);
    let rows: Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(rows[0]["reason"], "indefinite-operator");
    assert!(rows[0]["true_residual"].as_f64().unwrap() > 1e-10);
}

#[test]
fn unknown_names_list_the_valid_ones() {
    let o = lmc(&["operator", "--n", "400", "--kernel", "sinc"]);
    let err = assert_clean_failure(&o, 2);
    assert!(err.contains("sinc"));
    for k in KernelKind::ALL {
        assert!(err.contains(k.name()), "{} not listed in: {err}", k.name());
    }
    let o = lmc(&["operator", "--arrangement", "honeycomb"]);
    let err = assert_clean_failure(&o, 2);
    for a in Arrangement::ALL {
        assert!(err.contains(a.name()), "{err}");
    }
    let o = lmc(&["solve", "--solver", "jacobi-richardson"]);
    let err = assert_clean_failure(&o, 2);
    for m in SolverKind::ALL {
        assert!(err.contains(m.name()), "{err}");
    }
    let o = lmc(&["solve", "--precond", "amg"]);
    let err = assert_clean_failure(&o, 2);
    for p in PrecondKind::ALL {
        assert!(err.contains(p.name()), "{err}");
    }
    let o = lmc(&["solve", "--field", "vortex"]);
    let err = assert_clean_failure(&o, 2);
    assert!(err.contains("shear") && err.contains("random"), "{err}");
}

#[test]
fn an_unsound_pair_is_refused_with_the_sound_ones() {
    let o = lmc(&["solve", "--n", "400", "--solver", "cg", "--precond", "ilu0"]);
    let err = assert_clean_failure(&o, 2);
    for p in PrecondKind::ALL
        .into_iter()
        .filter(|&p| SolverKind::Cg.accepts(p))
    {
        assert!(err.contains(p.name()), "{err}");
    }
}

#[test]
fn a_count_without_a_lattice_factorisation_is_refused() {
    // 4001 = 1 x 4001 (prime): no factorisation of aspect <= 2.
    for arrangement in ["lattice", "perturbed"] {
        let o = lmc(&["operator", "--n", "4001", "--arrangement", arrangement]);
        let err = assert_clean_failure(&o, 2);
        assert!(
            err.contains("4001") && err.contains("factorisation"),
            "{err}"
        );
    }
    // Random points need no lattice.
    let o = lmc(&["operator", "--n", "401", "--arrangement", "random"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_support_larger_than_half_the_box_is_refused() {
    // N = 400: spacing 0.05, Gaussian support 3h = 0.15 F; F = 4 gives 0.6 > 0.5.
    let o = lmc(&["operator", "--n", "400", "--h-factor", "4"]);
    let err = assert_clean_failure(&o, 2);
    assert!(
        err.contains("support") && err.contains("half the box"),
        "{err}"
    );
    let o = lmc(&["solve", "--n", "400", "--h-factor", "4"]);
    assert_clean_failure(&o, 2);
}

#[test]
fn bad_numbers_are_refused() {
    let cases: &[&[&str]] = &[
        &["solve", "--n", "400", "--tol", "-1"],
        &["solve", "--n", "400", "--tol", "nan"],
        &["solve", "--n", "400", "--tol", "0"],
        &["solve", "--n", "400", "--tol", "inf"],
        &["solve", "--n", "400", "--max-iter", "0"],
        &["solve", "--n", "400", "--keep-pattern", "-1e-3"],
        &["solve", "--n", "400", "--keep-pattern", "nan"],
        &["solve", "--n", "400", "--restart", "0"],
        &["solve", "--n", "400", "--sheared-to", "nan"],
        &["operator", "--n", "400", "--h-factor", "nan"],
        &["operator", "--n", "400", "--h-factor", "-1"],
        &["operator", "--n", "400", "--h-factor", "0"],
        &["operator", "--n", "0"],
        &["operator", "--n", "-5"],
        &["operator", "--dim", "4"],
        &["operator", "--dim", "1"],
        &["operator", "--seed", "x"],
    ];
    for args in cases {
        let o = lmc(args);
        assert_clean_failure(&o, 2);
    }
}

#[test]
fn help_names_the_subcommands_and_flags() {
    let o = lmc(&["--help"]);
    assert!(o.status.success());
    let text = stdout(&o);
    assert!(text.contains("operator") && text.contains("solve"));
    let o = lmc(&["solve", "--help"]);
    let text = stdout(&o);
    for flag in [
        "--dim",
        "--n",
        "--arrangement",
        "--seed",
        "--kernel",
        "--h-factor",
        "--sheared-to",
        "--solver",
        "--precond",
        "--tol",
        "--max-iter",
        "--restart",
        "--field",
        "--all",
        "--export",
        "--json",
    ] {
        assert!(text.contains(flag), "{flag} missing from solve --help");
    }
}

/// Every run subcommand takes the shared solver flags, and every flag that takes a name
/// lists its names in `--help`.
#[test]
fn run_subcommands_share_the_solver_flags_and_list_names() {
    for sub in ["solve", "shear"] {
        let text = stdout(&lmc(&[sub, "--help"]));
        for flag in [
            "--solver",
            "--precond",
            "--strategy",
            "--tol",
            "--max-iter",
            "--keep-pattern",
            "--threads",
            "--kernel",
            "--arrangement",
        ] {
            assert!(text.contains(flag), "{flag} missing from {sub} --help");
        }
        for name in KernelKind::ALL.iter().map(|k| k.name()) {
            assert!(
                text.contains(name),
                "kernel {name} missing from {sub} --help"
            );
        }
        for name in Strategy::ALL.iter().map(|s| s.name()) {
            assert!(
                text.contains(name),
                "strategy {name} missing from {sub} --help"
            );
        }
        for name in PrecondKind::ALL.iter().map(|p| p.name()) {
            assert!(text.contains(name), "{name} missing from {sub} --help");
        }
    }
    let text = stdout(&lmc(&["shear", "--help"]));
    for name in lmc_sph::integrate::IntegratorKind::ALL
        .iter()
        .map(|m| m.name())
    {
        assert!(
            text.contains(name),
            "integrator {name} missing from shear --help"
        );
    }
    assert!(stdout(&lmc(&["operator", "--help"])).contains("--threads"));
}

/// `shear` on one thread gives the bits of the default run, and on the matrix-free
/// strategies its density table to 1e-9, every solve within the tolerance (with ic0 kept on
/// its pattern, `--keep-pattern`, too). The strategies sum
/// the same pairs in other orders: round-off, 4e-13 at most here (a glass start to t = 1).
/// From a perturbed lattice the mass-conserving scheme amplifies such differences e-fold
/// every 0.02 time units (docs/shear-flow.md), so this run starts from the glass.
#[test]
fn shear_strategies_and_thread_counts_agree() {
    let run = |name: &str, extra: &[&str]| -> Value {
        let dir = scratch(&format!("shear-{name}"));
        let d = dir.to_str().unwrap();
        let mut args = vec!["shear", "--n", "900", "--t-end", "1", "--quiet", "--out", d];
        args.extend_from_slice(extra);
        let o = lmc(&args);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
        serde_json::from_str(&text).unwrap()
    };
    let table = |v: &Value| -> Vec<f64> {
        let mut out = Vec::new();
        for run in v["runs"].as_array().unwrap() {
            for t in run["times"].as_array().unwrap() {
                for key in [
                    "max_abs",
                    "mean_abs",
                    "rms",
                    "frac_over_half",
                    "frac_over_one",
                ] {
                    out.push(t[key].as_f64().unwrap());
                }
            }
        }
        out
    };
    let residuals = |v: &Value| -> Vec<f64> {
        let mc = &v["runs"][1];
        assert_eq!(mc["scheme"], "mass-conserving");
        vec![
            mc["solves"]["max_true_residual"].as_f64().unwrap(),
            mc["output_residual_inf"].as_f64().unwrap(),
        ]
    };
    let base = run("default", &[]);
    let one = run("one-thread", &["--threads", "1"]);
    let bits = |v: &Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&table(&base)), bits(&table(&one)));
    assert_eq!(bits(&residuals(&base)), bits(&residuals(&one)));
    for strategy in ["on-the-fly", "cached-neighbours"] {
        let other = run(strategy, &["--strategy", strategy]);
        let worst = table(&base)
            .iter()
            .zip(table(&other))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-9, "{strategy}: {worst:e}");
        for r in residuals(&other) {
            assert!(r <= 1e-10, "{strategy}: residual {r:e}");
        }
    }
    // ic0 refactorised on the kept pattern: another preconditioner, the same tolerance.
    for r in residuals(&run("kept-pattern", &["--keep-pattern", "5e-3"])) {
        assert!(r <= 1e-10, "kept pattern: residual {r:e}");
    }
}

/// The software prefetch (`LMC_SPH_PREFETCH`, chosen by CPU otherwise) is a hint to the
/// memory system: forced off and forced on, the shear run's summary is the same bits but for
/// its timings and output path (the product and the IC sweeps run both ways).
#[test]
fn shear_bits_do_not_depend_on_the_prefetch() {
    fn strip(v: &mut Value) {
        match v {
            Value::Object(m) => {
                m.retain(|k, _| !k.contains("second") && k != "out");
                m.values_mut().for_each(strip);
            }
            Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let run = |setting: &str| -> Value {
        let dir = scratch(&format!("prefetch-{setting}"));
        let d = dir.to_str().unwrap();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_lmc-sph"))
            .args([
                "shear", "--n", "900", "--t-end", "0.5", "--quiet", "--out", d,
            ])
            .env("LMC_SPH_PREFETCH", setting)
            .output()
            .expect("the binary runs");
        assert!(o.status.success(), "{setting}: {}", stderr(&o));
        let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
        let mut v: Value = serde_json::from_str(&text).unwrap();
        strip(&mut v);
        v
    };
    let (off, on) = (run("0"), run("1"));
    assert_eq!(off["runs"][1]["scheme"], "mass-conserving");
    assert!(off["runs"][1]["solves"]["count"].as_u64().unwrap() > 0);
    assert_eq!(off, on);
}
