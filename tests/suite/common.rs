//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

use lmc_sph::prelude::*;
use lmc_sph::problems::{arrange, shear_map, shear_velocity, unit_box_particles, Arrangement};

/// Runs the `lmc-sph` binary with `args`.
pub fn lmc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lmc-sph"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// A fresh directory `cli-<name>` under cargo's per-target scratch space.
pub fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("cli-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Runs the subcommand `args` (whose `--out` is their last value), which must succeed, and
/// returns the summary it wrote.
pub fn run_ok(args: &[&str]) -> serde_json::Value {
    let o = lmc(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = PathBuf::from(args.last().expect("--out DIR last"));
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// A configuration in the periodic unit box: `arrangement`, N, kernel, h = factor * spacing,
/// optionally moved along the exact shear map to time `sheared_to`.
pub fn config2(
    arrangement: Arrangement,
    n: usize,
    kind: KernelKind,
    h_factor: f64,
    sheared_to: f64,
) -> Configuration<2> {
    config2_par(arrangement, n, kind, h_factor, sheared_to, Par::Rayon)
}

/// [`config2`] with the parallelism its loops use.
pub fn config2_par(
    arrangement: Arrangement,
    n: usize,
    kind: KernelKind,
    h_factor: f64,
    sheared_to: f64,
    par: Par,
) -> Configuration<2> {
    let mut pos = arrange::<2>(arrangement, n, 11).unwrap();
    shear_map(&mut pos, sheared_to).unwrap();
    let domain = Domain::periodic_unit();
    domain.wrap_all(&mut pos).unwrap();
    let p = unit_box_particles(pos, h_factor).unwrap();
    Configuration::new(p, domain, Kernel::new(kind, 2).unwrap(), par).unwrap()
}

/// The sheared lattice of `lmc-sph solve --n N --sheared-to 1` (perturbed, seed 1, moved to
/// T = 1, Gaussian h = spacing), on which the growth targets are stated.
pub fn solve_cli_lattice(n: usize) -> Configuration<2> {
    let mut pos = arrange::<2>(Arrangement::Perturbed, n, 1).unwrap();
    shear_map(&mut pos, 1.0).unwrap();
    let domain = Domain::<2>::periodic_unit();
    domain.wrap_all(&mut pos).unwrap();
    let p = unit_box_particles(pos, 1.0).unwrap();
    let kernel = Kernel::new(KernelKind::Gaussian, 2).unwrap();
    Configuration::new(p, domain, kernel, Par::Rayon).unwrap()
}

/// Iterations of CG with `precond` (and `settings`) through `VelocitySolver` on the shear
/// field of `c`, from zero to 1e-10 (cap 500): the count `lmc-sph solve` reports.
pub fn cg_shear_iterations(
    c: &Configuration<2>,
    precond: lmc_sph::precond::PrecondKind,
    settings: lmc_sph::precond::PrecondOptions,
) -> usize {
    use lmc_sph::solver::{SolverKind, SolverOptions};
    use lmc_sph::velocity::{VelocitySolver, VelocitySolverOptions};
    let v = shear_field(c);
    let opts = VelocitySolverOptions {
        solver: SolverKind::Cg,
        precond: Some(precond),
        krylov: SolverOptions {
            rtol: 1e-10,
            max_iter: 500,
            ..Default::default()
        },
        precond_options: settings,
        ..Default::default()
    };
    let mut x = vec![0.0; v.len()];
    VelocitySolver::new(opts, Par::Rayon)
        .unwrap()
        .solve(c, &v, &mut x, 2)
        .unwrap()
        .iterations
}

/// The shear field v = (0, sin 2 pi x) at the particles, row-major.
pub fn shear_field(c: &Configuration<2>) -> Vec<f64> {
    c.particles()
        .positions()
        .iter()
        .flat_map(shear_velocity)
        .collect()
}

/// A seeded random field in every component.
pub fn random_field(n: usize, ncols: usize, seed: u64) -> Vec<f64> {
    let mut rng = crate::rng::Rng::new(seed);
    (0..n * ncols).map(|_| rng.uniform_in(-1.0, 1.0)).collect()
}

/// max_i |a_i - b_i| / max_i |b_i|.
pub fn rel_inf(a: &[f64], b: &[f64]) -> f64 {
    let d = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    d / b.iter().map(|x| x.abs()).fold(0.0, f64::max)
}

/// ||a - b||_2 / ||b||_2.
pub fn rel_two(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let n: f64 = b.iter().map(|x| x * x).sum();
    (d / n).sqrt()
}

/// P A P^T as a dense row-major matrix, for the elimination order `perm` (new -> old).
pub fn dense_permuted(a: &sprs::CsMat<f64>, perm: &[usize]) -> Vec<f64> {
    let n = a.rows();
    let mut inv = vec![0; n];
    for (new, &old) in perm.iter().enumerate() {
        inv[old] = new;
    }
    let mut b = vec![0.0; n * n];
    for (i, row) in a.outer_iterator().enumerate() {
        for (j, &v) in row.iter() {
            b[inv[i] * n + inv[j]] = v;
        }
    }
    b
}

/// Incomplete Cholesky of the dense `b` on `mask` (row by row, the textbook formula):
/// L_ij = (b_ij - sum_{k<j} L_ik L_jk) / L_jj on the mask, L_ii = sqrt(b_ii - sum L_ik^2).
pub fn dense_ic(b: &[f64], mask: &[bool], n: usize) -> Vec<f64> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..i {
            if mask[i * n + j] {
                let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
                l[i * n + j] = (b[i * n + j] - s) / l[j * n + j];
            }
        }
        let s: f64 = (0..i).map(|k| l[i * n + k] * l[i * n + k]).sum();
        let d = b[i * n + i] - s;
        assert!(d > 0.0, "the reference fails at row {i}: {d}");
        l[i * n + i] = d.sqrt();
    }
    l
}
