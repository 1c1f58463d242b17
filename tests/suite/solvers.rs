//! The solver issue's required properties: convergence of every applicable solver and
//! preconditioner pair, agreement with a dense faer solve, residuals measured afresh, the
//! indefinite spline case, failure reporting, and determinism.

use crate::common::{config2, random_field, rel_inf, rel_two, shear_field};
use faer::linalg::solvers::Solve;
use faer::Mat;
use lmc_sph::error::Error;
use lmc_sph::precond::PrecondKind;
use lmc_sph::prelude::*;
use lmc_sph::problems::Arrangement;
use lmc_sph::solver::{SolverKind, SolverOptions, StopReason};
use lmc_sph::velocity::{VelocitySolver, VelocitySolverOptions};

const TOL: f64 = 1e-10;

fn solver(method: SolverKind, precond: PrecondKind, strategy: Strategy) -> VelocitySolver {
    let opts = VelocitySolverOptions {
        solver: method,
        precond: Some(precond),
        strategy,
        krylov: SolverOptions {
            rtol: TOL,
            max_iter: 5000,
            ..Default::default()
        },
        ..Default::default()
    };
    VelocitySolver::new(opts, Par::Rayon).unwrap()
}

/// Dense reference: x = A^-1 v by faer's LU, and kappa_2(A) from its singular values.
fn dense_reference(c: &Configuration<2>, v: &[f64], k: usize) -> (Vec<f64>, f64) {
    let a = lmc_sph::operator::assemble_dense(c, Form::Average);
    let n = c.len();
    let rhs = Mat::<f64>::from_fn(n, k, |i, j| v[i * k + j]);
    let x = a.partial_piv_lu().solve(&rhs);
    let s = a.singular_values().unwrap();
    let (smax, smin) = s
        .iter()
        .fold((0.0f64, f64::MAX), |(a, b), &v| (a.max(v), b.min(v)));
    let mut out = vec![0.0; n * k];
    for i in 0..n {
        for j in 0..k {
            out[i * k + j] = x[(i, j)];
        }
    }
    (out, smax / smin)
}

/// Every pair that applies, on SPD problems: Gaussian h = Delta and Wendland C4 h = 1.2 Delta,
/// on a perturbed lattice and the same lattice sheared to T = 1; shear and random fields.
#[test]
fn every_pair_converges_and_matches_the_dense_solve() {
    for (kind, hf) in [(KernelKind::Gaussian, 1.0), (KernelKind::WendlandC4, 1.2)] {
        for t in [0.0, 1.0] {
            let c = config2(Arrangement::Perturbed, 900, kind, hf, t);
            let n = c.len();
            for (field, v) in [
                ("shear", shear_field(&c)),
                ("random", random_field(n, 2, 5)),
            ] {
                let (xref, kappa) = dense_reference(&c, &v, 2);
                for method in SolverKind::ALL {
                    for pc in PrecondKind::ALL {
                        if !method.accepts(pc) {
                            continue;
                        }
                        let mut s = solver(method, pc, Strategy::CachedWeights);
                        let mut x = vec![0.0; 2 * n];
                        let what = format!("{kind} T={t} {field} {method}+{pc}");
                        let st = s
                            .solve(&c, &v, &mut x, 2)
                            .unwrap_or_else(|e| panic!("{what}: {e}"));
                        assert_eq!(st.reason, Some(StopReason::Converged), "{what}");
                        assert!(st.true_residual <= TOL, "{what}: {}", st.true_residual);
                        assert!(
                            st.true_residual_inf <= TOL,
                            "{what}: {}",
                            st.true_residual_inf
                        );
                        // ||x - x*|| / ||x*|| <= kappa ||r|| / ||v|| per column, plus the dense
                        // solve's own round-off (kappa * eps * a few).
                        for col in 0..2 {
                            let xc: Vec<f64> = x.iter().skip(col).step_by(2).copied().collect();
                            let rc: Vec<f64> = xref.iter().skip(col).step_by(2).copied().collect();
                            if rc.iter().all(|&z| z == 0.0) {
                                assert!(xc.iter().all(|&z| z == 0.0), "{what}");
                                continue;
                            }
                            let err = rel_two(&xc, &rc);
                            let bound = kappa * (TOL + 1e-14);
                            assert!(err <= bound, "{what} col {col}: error {err:e} > {bound:e}");
                        }
                    }
                }
            }
        }
    }
}

/// The kernel-weighted average of the solved xdot reproduces v, for every evaluation
/// strategy, measured by a fresh application of the matrix-free operator.
#[test]
fn kernel_weighted_average_of_xdot_reproduces_v_for_every_strategy() {
    let c = config2(Arrangement::Perturbed, 1600, KernelKind::Gaussian, 1.0, 1.0);
    let v = shear_field(&c);
    for strategy in Strategy::ALL {
        let mut s = solver(SolverKind::Cg, PrecondKind::BlockJacobi, strategy);
        let mut x = v.clone();
        s.solve(&c, &v, &mut x, 2).unwrap();
        for check in [Strategy::OnTheFly, strategy] {
            let mut ax = vec![0.0; v.len()];
            lmc_sph::operator::build(&c, check, Form::Average)
                .unwrap()
                .apply(&x, &mut ax, 2);
            let r = rel_inf(&ax, &v);
            assert!(r <= TOL, "{strategy} checked by {check}: {r:e}");
        }
    }
}

/// v_x = 0 and A is linear, so xdot_x = 0 (to round-off; here exactly, as the column's
/// right-hand side vanishes) whatever the method.
#[test]
fn shear_field_gives_zero_x_component() {
    let c = config2(Arrangement::Perturbed, 900, KernelKind::Gaussian, 1.0, 1.0);
    let v = shear_field(&c);
    for (m, pc) in [
        (SolverKind::Cg, PrecondKind::Ic0),
        (SolverKind::Gmres, PrecondKind::Ilu0),
        (SolverKind::Minres, PrecondKind::None),
        (SolverKind::Bicgstab, PrecondKind::BlockJacobi),
    ] {
        let mut s = solver(m, pc, Strategy::CachedNeighbours);
        let mut x = v.clone();
        s.solve(&c, &v, &mut x, 2).unwrap();
        let worst = x.iter().step_by(2).fold(0.0f64, |a, b| a.max(b.abs()));
        let scale = x
            .iter()
            .skip(1)
            .step_by(2)
            .fold(0.0f64, |a, b| a.max(b.abs()));
        assert!(worst <= 1e-14 * scale, "{m}: max |xdot_x| = {worst:e}");
    }
}

/// Cubic spline at h = 1.5 Delta on a perturbed lattice: S has negative eigenvalues, CG must
/// stop with the indefinite-operator reason (never a converged wrong answer), while GMRES and
/// MINRES converge.
///
/// The system is also nearly singular (the lattice symbol of M4 crosses zero near this h, so
/// on a perturbed lattice some eigenvalues of S come within 1e-4 of zero relative to the
/// largest): restarted GMRES(50) stagnates near 1e-5, so GMRES runs unrestarted (m = N, where
/// it must terminate by N iterations) and MINRES gets a generous cap.
#[test]
fn cubic_spline_is_indefinite_cg_says_so_gmres_and_minres_converge() {
    let c = config2(
        Arrangement::Perturbed,
        400,
        KernelKind::CubicSpline,
        1.5,
        0.0,
    );
    let n = c.len();
    let s_dense = lmc_sph::operator::assemble_dense(&c, Form::Symmetric);
    let eig = s_dense.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
    let lmin = eig.iter().copied().fold(f64::MAX, f64::min);
    assert!(
        lmin < 0.0,
        "S should be indefinite here, lambda_min = {lmin:e}"
    );
    let v = shear_field(&c);
    let mut x = vec![0.0; 2 * n];
    match solver(SolverKind::Cg, PrecondKind::None, Strategy::CachedWeights)
        .solve(&c, &v, &mut x, 2)
    {
        Err(Error::Solver { reason, stats }) => {
            assert_eq!(reason, StopReason::IndefiniteOperator);
            assert!(stats.iterations > 0);
        }
        other => panic!("CG must report the indefinite operator, got {other:?}"),
    }
    for (method, restart) in [(SolverKind::Gmres, n), (SolverKind::Minres, 1)] {
        let opts = VelocitySolverOptions {
            solver: method,
            precond: Some(PrecondKind::None),
            krylov: SolverOptions {
                rtol: TOL,
                max_iter: 10 * n,
                restart,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut x = vec![0.0; 2 * n];
        let st = VelocitySolver::new(opts, Par::Rayon)
            .unwrap()
            .solve(&c, &v, &mut x, 2)
            .unwrap_or_else(|e| panic!("{method}: {e}"));
        assert!(
            st.true_residual <= TOL && st.true_residual_inf <= TOL,
            "{method}"
        );
    }
}

#[test]
fn iteration_cap_is_an_error_with_the_statistics_so_far() {
    let c = config2(Arrangement::Perturbed, 900, KernelKind::Gaussian, 1.0, 1.0);
    let v = shear_field(&c);
    for m in [
        SolverKind::Cg,
        SolverKind::Gmres,
        SolverKind::Minres,
        SolverKind::Bicgstab,
    ] {
        let opts = VelocitySolverOptions {
            solver: m,
            precond: Some(PrecondKind::None),
            krylov: SolverOptions {
                max_iter: 5,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut s = VelocitySolver::new(opts, Par::Rayon).unwrap();
        let mut x = vec![0.0; v.len()];
        match s.solve(&c, &v, &mut x, 2) {
            Err(Error::Solver { reason, stats }) => {
                assert_eq!(reason, StopReason::MaxIterations, "{m}");
                assert_eq!(stats.iterations, 5, "{m}");
                assert_eq!(stats.residual_history.len(), 6, "{m}");
                assert!(
                    stats.true_residual > TOL && stats.true_residual.is_finite(),
                    "{m}"
                );
            }
            other => panic!("{m}: expected the iteration cap, got {other:?}"),
        }
    }
}

#[test]
fn nan_zero_and_warm_start_inputs() {
    let c = config2(
        Arrangement::Perturbed,
        400,
        KernelKind::WendlandC4,
        1.2,
        0.5,
    );
    let n = c.len();
    let mut s = solver(SolverKind::Cg, PrecondKind::Ic0, Strategy::CachedWeights);
    // NaN in v: an error naming the non-finite input, before any iteration.
    let mut v = shear_field(&c);
    v[17] = f64::NAN;
    let mut x = vec![0.0; 2 * n];
    match s.solve(&c, &v, &mut x, 2) {
        Err(Error::NonFinite { what, index, .. }) => {
            assert_eq!(what, "fluid velocity");
            assert_eq!(index, 17);
        }
        other => panic!("expected a non-finite input error, got {other:?}"),
    }
    // v = 0: xdot = 0 in zero iterations, whatever the start.
    let zero = vec![0.0; 2 * n];
    let mut x = random_field(n, 2, 9);
    let st = s.solve(&c, &zero, &mut x, 2).unwrap();
    assert_eq!(st.iterations, 0);
    assert!(x.iter().all(|&e| e == 0.0));
    // Warm start at the solution: zero iterations.
    let v = random_field(n, 2, 4);
    let mut x = vec![0.0; 2 * n];
    let first = s.solve(&c, &v, &mut x, 2).unwrap();
    assert!(first.iterations > 0);
    let again = s.solve(&c, &v, &mut x, 2).unwrap();
    assert_eq!(again.iterations, 0);
    // Mismatched lengths are an error, not a panic.
    let mut short = vec![0.0; n];
    assert!(matches!(
        s.solve(&c, &v, &mut short, 2),
        Err(Error::LengthMismatch { .. })
    ));
}

#[test]
fn bad_options_and_unsound_pairs_are_refused() {
    let bad = [
        SolverOptions {
            rtol: -1.0,
            ..Default::default()
        },
        SolverOptions {
            rtol: f64::NAN,
            ..Default::default()
        },
        SolverOptions {
            max_iter: 0,
            ..Default::default()
        },
        SolverOptions {
            rtol: 0.0,
            atol: 0.0,
            ..Default::default()
        },
    ];
    for options in bad {
        let opts = VelocitySolverOptions {
            krylov: options,
            ..Default::default()
        };
        assert!(VelocitySolver::new(opts, Par::Seq).is_err(), "{options:?}");
    }
    for (method, precond) in [
        (SolverKind::Cg, PrecondKind::Ilu0),
        (SolverKind::Gmres, PrecondKind::Ic0),
    ] {
        let opts = VelocitySolverOptions {
            solver: method,
            precond: Some(precond),
            ..Default::default()
        };
        assert!(
            VelocitySolver::new(opts, Par::Seq).is_err(),
            "{method}+{precond}"
        );
    }
}

/// Same input, 1 and 2 rayon threads: bit-identical xdot and identical statistics.
#[test]
fn deterministic_across_thread_counts() {
    let run = |threads: usize, m: SolverKind, pc: PrecondKind| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let c = config2(Arrangement::Perturbed, 3000, KernelKind::Gaussian, 1.0, 1.0);
            let v = random_field(c.len(), 2, 1);
            let mut x = vec![0.0; v.len()];
            let st = solver(m, pc, Strategy::CachedNeighbours)
                .solve(&c, &v, &mut x, 2)
                .unwrap();
            (
                x.iter().map(|e| e.to_bits()).collect::<Vec<_>>(),
                st.iterations,
                st.residual_history,
            )
        })
    };
    for (m, pc) in [
        (SolverKind::Cg, PrecondKind::BlockJacobi),
        (SolverKind::Gmres, PrecondKind::Chebyshev),
        (SolverKind::Minres, PrecondKind::Ssor),
        (SolverKind::Bicgstab, PrecondKind::Ilu0),
    ] {
        let a = run(1, m, pc);
        let b = run(2, m, pc);
        assert_eq!(a.1, b.1, "{m}: iterations");
        assert!(a.0 == b.0, "{m}: xdot differs between 1 and 2 threads");
        let ha: Vec<u64> = a.2.iter().map(|e| e.to_bits()).collect();
        let hb: Vec<u64> = b.2.iter().map(|e| e.to_bits()).collect();
        assert_eq!(ha, hb, "{m}: residual history");
    }
}

/// The overlapping block Jacobi (additive Schwarz) preconditioner as a dense matrix:
/// column j is M^-1 e_j.
fn preconditioner_matrix(pc: &dyn lmc_sph::precond::Preconditioner, n: usize) -> Mat<f64> {
    let mut m = Mat::<f64>::zeros(n, n);
    let mut e = vec![0.0; n];
    let mut z = vec![0.0; n];
    for j in 0..n {
        e[j] = 1.0;
        pc.apply(&e, &mut z, 1);
        e[j] = 0.0;
        for i in 0..n {
            m[(i, j)] = z[i];
        }
    }
    m
}

/// Additive Schwarz on a sheared lattice: M^-1 = sum_b R_b^T S_b^-1 R_b is symmetric to
/// round-off and positive definite (smallest eigenvalue > 0, r.M^-1 r > 0 on random
/// vectors), and equals that sum computed independently with faer's dense solves.
#[test]
fn overlapping_block_jacobi_is_additive_schwarz_and_spd() {
    use lmc_sph::precond::{BlockJacobi, Overlap, Preconditioner};
    let c = config2(Arrangement::Perturbed, 900, KernelKind::Gaussian, 1.0, 1.0);
    let n = c.len();
    let s = lmc_sph::operator::assemble_sparse(&c, Form::Symmetric);
    for overlap in [
        Overlap {
            layers: 1,
            coupling: 0.2,
        },
        Overlap {
            layers: 2,
            coupling: 0.0,
        },
    ] {
        let pc = BlockJacobi::with_overlap(
            &s,
            lmc_sph::neighbours::spatial_blocks(c.particles().positions(), c.domain(), 64),
            overlap,
            Par::Rayon,
        )
        .unwrap();
        // Every extended block is larger than its core for a sheared lattice.
        let sizes: usize = pc.blocks().iter().map(|b| b.len()).sum();
        assert!(sizes > n, "{overlap:?}: the blocks do not overlap");
        let m = preconditioner_matrix(&pc, n);
        let scale = (0..n).map(|i| m[(i, i)].abs()).fold(0.0, f64::max);
        for i in 0..n {
            for j in 0..i {
                assert!(
                    (m[(i, j)] - m[(j, i)]).abs() <= 1e-12 * scale,
                    "{overlap:?}: M^-1 not symmetric at ({i}, {j})"
                );
            }
        }
        let eig = m.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
        assert!(eig[0] > 0.0, "{overlap:?}: smallest eigenvalue {}", eig[0]);
        let r = random_field(n, 1, 5);
        let mut z = vec![0.0; n];
        pc.apply(&r, &mut z, 1);
        let rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        assert!(rz > 0.0);

        // The independent sum over blocks.
        let dense = lmc_sph::operator::assemble_dense(&c, Form::Symmetric);
        let mut reference = vec![0.0; n];
        for b in pc.blocks() {
            let sb = Mat::<f64>::from_fn(b.len(), b.len(), |p, q| dense[(b[p], b[q])]);
            let rb = Mat::<f64>::from_fn(b.len(), 1, |p, _| r[b[p]]);
            let xb = sb.partial_piv_lu().solve(&rb);
            for (p, &i) in b.iter().enumerate() {
                reference[i] += xb[(p, 0)];
            }
        }
        assert!(
            rel_inf(&z, &reference) < 1e-9,
            "{overlap:?}: {:e}",
            rel_inf(&z, &reference)
        );
    }
}

/// No overlap, or an overlap whose coupling threshold admits no neighbour (an unsheared
/// perturbed lattice has no pair closer than half a spacing, coupling exp(-0.25) < 0.99),
/// reproduces plain block Jacobi bit for bit, on two columns.
#[test]
fn block_jacobi_without_effective_overlap_is_plain_block_jacobi_bit_for_bit() {
    use lmc_sph::precond::{BlockJacobi, Overlap, Preconditioner};
    let c = config2(Arrangement::Perturbed, 900, KernelKind::Gaussian, 1.0, 0.0);
    let s = lmc_sph::operator::assemble_sparse(&c, Form::Symmetric);
    let plain = BlockJacobi::new(
        &s,
        lmc_sph::neighbours::spatial_blocks(c.particles().positions(), c.domain(), 64),
        Par::Rayon,
    )
    .unwrap();
    let r = random_field(c.len(), 2, 9);
    let mut z0 = vec![0.0; r.len()];
    plain.apply(&r, &mut z0, 2);
    for overlap in [
        Overlap::NONE,
        Overlap {
            layers: 0,
            coupling: 0.5,
        },
        Overlap {
            layers: 3,
            coupling: 0.99,
        },
    ] {
        let pc = BlockJacobi::with_overlap(
            &s,
            lmc_sph::neighbours::spatial_blocks(c.particles().positions(), c.domain(), 64),
            overlap,
            Par::Seq,
        )
        .unwrap();
        assert_eq!(pc.blocks(), plain.blocks(), "{overlap:?}");
        let mut z = vec![0.0; r.len()];
        pc.apply(&r, &mut z, 2);
        let bits = |v: &[f64]| v.iter().map(|e| e.to_bits()).collect::<Vec<_>>();
        assert!(bits(&z) == bits(&z0), "{overlap:?}: differs from plain");
    }
    // A coupling threshold outside [0, 1) is refused.
    for coupling in [-0.1, 1.0, f64::NAN] {
        let o = Overlap {
            layers: 1,
            coupling,
        };
        assert!(BlockJacobi::with_overlap(
            &s,
            lmc_sph::neighbours::spatial_blocks(c.particles().positions(), c.domain(), 64),
            o,
            Par::Seq
        )
        .is_err());
    }
}

/// The point of the overlap: on the sheared lattice, plain block Jacobi's iteration count
/// grows with N (a close pair cut by a block boundary is missed, and their number grows like
/// N), the overlapping one's does not. Deterministic counts (no timing); the margins are
/// wide: measured (seed 11, through `VelocitySolver`) 147 -> 202 iterations plain and 28 -> 31
/// with the default overlap, from N = 2500 to 10^4.
#[test]
fn overlapping_block_jacobi_iterations_do_not_grow_with_n() {
    let iters = |n: usize, overlap: usize| {
        let c = config2(Arrangement::Perturbed, n, KernelKind::Gaussian, 1.0, 1.0);
        let v = shear_field(&c);
        let mut opts = VelocitySolverOptions {
            solver: SolverKind::Cg,
            precond: Some(PrecondKind::BlockJacobi),
            krylov: SolverOptions {
                rtol: TOL,
                max_iter: 5000,
                ..Default::default()
            },
            ..Default::default()
        };
        opts.precond_options.block_overlap = overlap;
        let mut x = vec![0.0; v.len()];
        VelocitySolver::new(opts, Par::Rayon)
            .unwrap()
            .solve(&c, &v, &mut x, 2)
            .unwrap()
            .iterations
    };
    let (small, large) = (iters(2500, 1), iters(10000, 1));
    let (plain_small, plain_large) = (iters(2500, 0), iters(10000, 0));
    eprintln!("overlap: {small} -> {large}; plain: {plain_small} -> {plain_large}");
    assert!(
        (large as f64) <= 1.3 * small as f64,
        "overlap {small} -> {large}"
    );
    assert!(3 * large < plain_large, "{large} vs plain {plain_large}");
}

/// A symmetric matrix on which IC(0) drops no fill in the natural, the strong-first and the
/// reverse Cuthill-McKee order: two strongly coupled pairs (coupling 0.9, eliminated first
/// by `StrongFirst { threshold: 0.75 }`) on interleaved indices, and a weakly coupled path
/// (coupling 0.25) through the other rows in increasing order. Eliminating a pair row or a
/// path end creates no new edge, so every order that keeps the path's rows in path order
/// (natural, strong-first: a stable partition; RCM: breadth first from a path end) factors
/// exactly.
fn pairs_and_path() -> sprs::CsMat<f64> {
    let n = 12;
    let mut t = sprs::TriMat::new((n, n));
    for i in 0..n {
        t.add_triplet(i, i, 2.0 + 0.1 * i as f64);
    }
    let mut couple = |i: usize, j: usize, c: f64| {
        let a = c * ((2.0 + 0.1 * i as f64) * (2.0 + 0.1 * j as f64)).sqrt();
        t.add_triplet(i, j, a);
        t.add_triplet(j, i, a);
    };
    couple(1, 6, 0.9);
    couple(3, 9, 0.9);
    let path = [0, 2, 4, 5, 7, 8, 10, 11];
    for w in path.windows(2) {
        couple(w[0], w[1], 0.25);
    }
    t.to_csr()
}

/// P^T L L^T P as a dense matrix in the original indices.
fn reassembled(pc: &lmc_sph::precond::IncompleteCholesky, n: usize) -> Vec<f64> {
    let l = pc.factor();
    let perm: Vec<usize> = pc
        .permutation()
        .map_or_else(|| (0..n).collect(), |p| p.to_vec());
    let mut dense_l = vec![0.0; n * n];
    for (i, row) in l.outer_iterator().enumerate() {
        for (j, &v) in row.iter() {
            dense_l[i * n + j] = v;
        }
    }
    let mut out = vec![0.0; n * n];
    for a in 0..n {
        for b in 0..n {
            let s: f64 = (0..n)
                .map(|k| dense_l[a * n + k] * dense_l[b * n + k])
                .sum();
            out[perm[a] * n + perm[b]] = s;
        }
    }
    out
}

/// Without dropped fill, IC(0) is the exact Cholesky factor of P A P^T, whatever the order:
/// P^T L L^T P = A to rounding (entries O(1), n = 12: 1e-14 leaves a margin of ~20 ulps),
/// with no shift, and the strong pairs do come first.
#[test]
fn ic0_reordered_factor_is_exact_without_fill() {
    use lmc_sph::precond::{IcOptions, IcOrdering, IncompleteCholesky};
    let a = pairs_and_path();
    let n = a.rows();
    for ordering in [
        IcOrdering::Natural,
        IcOrdering::DEFAULT,
        IcOrdering::ReverseCuthillMcKee,
    ] {
        let pc = IncompleteCholesky::with_options(
            &a,
            &IcOptions {
                ordering,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(pc.shift(), 0.0, "{ordering:?}");
        assert_eq!(pc.attempts(), 1, "{ordering:?}");
        let llt = reassembled(&pc, n);
        for i in 0..n {
            for j in 0..n {
                let aij = *a.get(i, j).unwrap_or(&0.0);
                assert!(
                    (llt[i * n + j] - aij).abs() <= 1e-14,
                    "{ordering:?}: ({i}, {j}) {} vs {aij}",
                    llt[i * n + j]
                );
            }
        }
        match ordering {
            IcOrdering::Natural => assert!(pc.permutation().is_none()),
            IcOrdering::StrongFirst { .. } => {
                assert_eq!(&pc.permutation().unwrap()[..4], &[1, 3, 6, 9])
            }
            _ => {
                let mut p = pc.permutation().unwrap().to_vec();
                p.sort_unstable();
                assert_eq!(p, (0..n).collect::<Vec<_>>());
            }
        }
    }
}

/// A reordered IC(0) is the natural-order IC(0) of the permuted matrix P A P^T: the same
/// factor and, applied to r, the same z up to the permutation, bit for bit (the same
/// operations in the same order), the partitioned order's parallel parts included. On the
/// sheared lattice (N = 900), so that dropped fill and the shift are exercised.
#[test]
fn ic0_permuted_application_equals_the_permuted_matrix_bit_for_bit() {
    use lmc_sph::precond::{IcOptions, IcOrdering, IncompleteCholesky, Preconditioner};
    let c = config2(Arrangement::Perturbed, 900, KernelKind::Gaussian, 1.0, 1.0);
    let a = lmc_sph::operator::assemble_sparse(&c, Form::Symmetric);
    let n = a.rows();
    let partitioned = IcOrdering::Partitioned {
        parts: 4,
        threshold: 0.75,
    };
    for ordering in [
        IcOrdering::DEFAULT,
        IcOrdering::ReverseCuthillMcKee,
        partitioned,
    ] {
        let pc = IncompleteCholesky::with_options(
            &a,
            &IcOptions {
                ordering,
                ..Default::default()
            },
        )
        .unwrap();
        let perm = pc.permutation().unwrap().to_vec();
        assert!(
            perm.iter().enumerate().any(|(i, &p)| i != p),
            "{ordering:?}"
        );
        if ordering == partitioned {
            // Four non-empty parts, a third of the rows at least in them (at N = 900 the
            // couplings reach far across the box).
            let parts = pc.parts();
            assert_eq!(parts.len(), 5);
            assert!(parts.windows(2).all(|w| w[0] < w[1]), "{parts:?}");
            assert!(parts[4] - parts[0] > n / 3, "{parts:?}");
        }
        let mut inv = vec![0; n];
        for (new, &old) in perm.iter().enumerate() {
            inv[old] = new;
        }
        let mut t = sprs::TriMat::new((n, n));
        for (i, row) in a.outer_iterator().enumerate() {
            for (j, &v) in row.iter() {
                t.add_triplet(inv[i], inv[j], v);
            }
        }
        let b: sprs::CsMat<f64> = t.to_csr();
        let natural_order = IcOptions {
            ordering: IcOrdering::Natural,
            ..Default::default()
        };
        let natural = IncompleteCholesky::with_shift(&b, &natural_order, pc.shift()).unwrap();
        let (l1, l2) = (pc.factor(), natural.factor());
        assert_eq!(l1.indptr().raw_storage(), l2.indptr().raw_storage());
        assert_eq!(l1.indices(), l2.indices());
        assert!(l1
            .data()
            .iter()
            .zip(l2.data())
            .all(|(x, y)| x.to_bits() == y.to_bits()));
        let k = 2;
        let r = random_field(n, k, 5);
        let mut z = vec![0.0; n * k];
        pc.apply(&r, &mut z, k);
        let rp: Vec<f64> = (0..n * k).map(|q| r[perm[q / k] * k + q % k]).collect();
        let mut zp = vec![0.0; n * k];
        natural.apply(&rp, &mut zp, k);
        for q in 0..n * k {
            assert_eq!(
                z[perm[q / k] * k + q % k].to_bits(),
                zp[q].to_bits(),
                "{ordering:?} entry {q}"
            );
        }
    }
}

/// The shift search finds the smallest grid shift that works (the grid point below it
/// fails), whatever the hint, with the same factor bit for bit; a hint at the answer costs
/// two factorisations. The natural order on the sheared lattice (N = 10^4, seed 1) needs a
/// shift.
#[test]
fn ic0_shift_search_is_independent_of_the_hint() {
    use lmc_sph::precond::{IcOptions, IcOrdering, IncompleteCholesky};
    // The problem (seed 1; config2 uses seed 11, on which no shift is needed).
    let mut pos = lmc_sph::problems::arrange::<2>(Arrangement::Perturbed, 10000, 1).unwrap();
    lmc_sph::problems::shear_map(&mut pos, 1.0).unwrap();
    let domain = Domain::periodic_unit();
    domain.wrap_all(&mut pos).unwrap();
    let p = lmc_sph::problems::unit_box_particles(pos, 1.0).unwrap();
    let kernel = Kernel::new(KernelKind::Gaussian, 2).unwrap();
    let c = Configuration::new(p, domain, kernel, Par::Rayon).unwrap();
    let a = lmc_sph::operator::assemble_sparse(&c, Form::Symmetric);
    // Pointwise IC(0): in blocks of the strong clusters, the natural order needs no shift.
    let natural_order = IcOptions {
        ordering: IcOrdering::Natural,
        cluster_coupling: None,
        ..Default::default()
    };
    let build = |hint| {
        IncompleteCholesky::with_options(
            &a,
            &IcOptions {
                shift_hint: hint,
                ..natural_order
            },
        )
        .unwrap()
    };
    let reference = build(None);
    let shift = reference.shift();
    assert!(shift > 0.0, "the natural order should need a shift here");
    // The grid point below must fail: one a decade up to 1e-4, eight a decade above.
    let below = if shift > 1e-4 {
        shift / 10f64.powf(1.0 / 8.0)
    } else {
        shift / 10.0
    };
    assert!(IncompleteCholesky::with_shift(&a, &natural_order, below * (1.0 + 1e-9)).is_err());
    for hint in [1e-6, 1e-4, shift, 0.1, 1.0] {
        let pc = build(Some(hint));
        assert_eq!(pc.shift(), shift, "hint {hint}");
        assert_eq!(pc.factor().data(), reference.factor().data(), "hint {hint}");
        if hint == shift {
            assert_eq!(pc.attempts(), 2);
        }
    }
}

/// The partitioned IC(0) is the same, bit for bit, on one thread, on two, on four and without
/// rayon: its parts depend on the matrix only, and each row sees the same operations
/// whichever thread runs it. The sheared 10^4 lattice (8 parts, index ranges or shells).
#[test]
fn ic0_partitioned_is_independent_of_the_threads() {
    use lmc_sph::precond::{IcOptions, IcOrdering, IncompleteCholesky, Preconditioner};
    let c = config2(
        Arrangement::Perturbed,
        10000,
        KernelKind::Gaussian,
        1.0,
        1.0,
    );
    let a = lmc_sph::operator::assemble_sparse(&c, Form::Symmetric);
    let n = a.rows();
    let r = random_field(n, 2, 9);
    let r3 = random_field(n, 3, 10);
    let run = |par: Par, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let pc = IncompleteCholesky::with_options(
                &a,
                &IcOptions {
                    ordering: IcOrdering::Partitioned {
                        parts: 8,
                        threshold: 0.75,
                    },
                    par,
                    ..Default::default()
                },
            )
            .unwrap();
            let (mut z, mut z3) = (vec![0.0; 2 * n], vec![0.0; 3 * n]);
            pc.apply(&r, &mut z, 2);
            pc.apply(&r3, &mut z3, 3);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            (
                pc.parts().to_vec(),
                bits(pc.factor().data()),
                bits(&z),
                bits(&z3),
            )
        })
    };
    let reference = run(Par::Seq, 1);
    assert_eq!(reference.0.len(), 9);
    assert!(reference.0[8] - reference.0[0] > n / 2, "{:?}", reference.0);
    for (par, threads) in [(Par::Rayon, 1), (Par::Rayon, 2), (Par::Rayon, 4)] {
        assert!(
            run(par, threads) == reference,
            "{par:?} on {threads} threads"
        );
    }
}

/// An operator or preconditioner that records the column count of every application.
struct Recording<T> {
    inner: T,
    ncols: std::sync::Mutex<Vec<usize>>,
}

impl<T> Recording<T> {
    fn new(inner: T) -> Self {
        Recording {
            inner,
            ncols: std::sync::Mutex::new(Vec::new()),
        }
    }
    fn counts(&self) -> Vec<usize> {
        self.ncols.lock().unwrap().clone()
    }
}

impl<T: LinearOperator> LinearOperator for Recording<T> {
    fn nrows(&self) -> usize {
        self.inner.nrows()
    }
    fn apply(&self, x: &[f64], y: &mut [f64], ncols: usize) {
        self.ncols.lock().unwrap().push(ncols);
        self.inner.apply(x, y, ncols)
    }
}

impl<T: lmc_sph::precond::Preconditioner> lmc_sph::precond::Preconditioner for Recording<T> {
    fn apply(&self, r: &[f64], z: &mut [f64], ncols: usize) {
        self.ncols.lock().unwrap().push(ncols);
        self.inner.apply(r, z, ncols)
    }
    fn name(&self) -> &str {
        self.inner.name()
    }
}

/// The columns with b = 0 are never iterated on, and CG skips the work of the columns that
/// converged earlier than the others: S and the preconditioner see only the columns with
/// b != 0, then only those still active. Each column's answer is still bit for bit that of a
/// solve of that column alone (every operator and preconditioner acts on each column by
/// itself, and every reduction is per column), the b = 0 column is exactly zero whatever the
/// initial guess, and a monitor sees every column (the zero one at residual 0).
#[test]
fn solvers_iterate_only_on_the_columns_that_need_it() {
    use lmc_sph::operator::CachedWeights;
    use lmc_sph::precond::{IcOptions, IncompleteCholesky};
    use lmc_sph::solver::{krylov, Control, LinearSystem, Workspace};
    let c = config2(Arrangement::Perturbed, 900, KernelKind::Gaussian, 1.0, 1.0);
    let n = c.len();
    let k = 3;
    // Columns: the shear field's y component (smooth: converges first), zero, random.
    let shear = shear_field(&c);
    let rand = random_field(n, 1, 5);
    let mut v = vec![0.0; n * k];
    for i in 0..n {
        v[i * k] = shear[2 * i + 1];
        v[i * k + 2] = rand[i];
    }
    let mut b = vec![0.0; n * k];
    lmc_sph::velocity::symmetric_rhs(&c, &v, k, &mut b);
    let (m, rho) = (c.particles().masses(), c.density());
    let w: Vec<f64> = (0..n).map(|i| 1.0 / (m[i] * rho[i])).collect();
    let s = CachedWeights::new(&c, Form::Symmetric);
    let ic = IncompleteCholesky::from_weights(&s, &IcOptions::default()).unwrap();
    let opts = SolverOptions {
        rtol: TOL,
        max_iter: 500,
        ..Default::default()
    };
    for method in [
        SolverKind::Cg,
        SolverKind::Gmres,
        SolverKind::Minres,
        SolverKind::Bicgstab,
    ] {
        let op = Recording::new(&s);
        let pc = Recording::new(&ic);
        let sys = LinearSystem {
            op: &op,
            b: &b,
            ncols: k,
            weights: Some(&w),
        };
        let mut x = vec![1.0; n * k];
        let mut ws = Workspace::new(Par::Rayon);
        let mut seen = Vec::new();
        let mut monitor = |p: &lmc_sph::solver::Progress<'_>| {
            seen.push(p.column_residuals.to_vec());
            Control::Continue
        };
        let stats = krylov(
            method,
            &sys,
            &pc,
            &mut x,
            &opts,
            &mut ws,
            Some(&mut monitor),
        )
        .unwrap();
        assert!(
            stats.true_residual <= TOL,
            "{method}: {}",
            stats.true_residual
        );
        assert!(
            (0..n).all(|i| x[i * k + 1] == 0.0),
            "{method}: the b = 0 column is exactly zero"
        );
        assert!(
            seen.iter()
                .all(|r| r.len() == k && r[1] == 0.0 && r[2] > 0.0),
            "{method}: the monitor sees every column"
        );
        let ops = op.counts();
        assert_eq!(ops.len(), stats.operator_applications);
        assert!(ops.iter().all(|&c| c == 1 || c == 2), "{method}: {ops:?}");
        assert!(pc.counts().iter().all(|&c| c == 1 || c == 2), "{method}");

        // Input refused (a weight too few): an error, and x left as it was.
        let bad = LinearSystem {
            weights: Some(&w[1..]),
            ..sys
        };
        let mut xb = vec![1.0; n * k];
        let refused = krylov(method, &bad, &pc, &mut xb, &opts, &mut ws, None);
        assert!(refused.is_err(), "{method}");
        assert!(xb.iter().all(|&v| v == 1.0), "{method}: x untouched");

        // Each column alone, from the same start.
        let mut alone_its = Vec::new();
        for col in [0, 2] {
            let bc: Vec<f64> = (0..n).map(|i| b[i * k + col]).collect();
            let sys1 = LinearSystem {
                op: &s,
                b: &bc,
                ncols: 1,
                weights: Some(&w),
            };
            let mut x1 = vec![1.0; n];
            let mut ws1 = Workspace::new(Par::Rayon);
            let st = krylov(method, &sys1, &ic, &mut x1, &opts, &mut ws1, None).unwrap();
            alone_its.push(st.iterations);
            assert!(
                (0..n).all(|i| x1[i].to_bits() == x[i * k + col].to_bits()),
                "{method}, column {col}: the bits of its solve alone"
            );
        }
        assert_eq!(stats.iterations, alone_its[0].max(alone_its[1]), "{method}");
        if method != SolverKind::Cg {
            continue;
        }
        assert!(
            alone_its[0] < alone_its[1],
            "columns converge apart: {alone_its:?}"
        );
        // CG's applications: the first residual and the final check on both columns with
        // b != 0; in between two columns, then one once the smooth column has converged.
        assert_eq!((ops[0], *ops.last().unwrap()), (2, 2), "{ops:?}");
        let inner = &ops[1..ops.len() - 1];
        assert_eq!(inner.len(), stats.iterations, "{ops:?}");
        assert!(inner[..alone_its[0]].iter().all(|&c| c == 2), "{ops:?}");
        assert!(inner[alone_its[0]..].iter().all(|&c| c == 1), "{ops:?}");
        let pcs = pc.counts();
        assert_eq!(pcs.len(), stats.precond_applications);
        assert_eq!(
            pcs.iter().filter(|&&c| c == 2).count(),
            alone_its[0],
            "{pcs:?}"
        );
    }
}
