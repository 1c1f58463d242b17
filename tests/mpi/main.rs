//! The distributed code under `mpirun -n P` (P = 1, 2, 4): every check runs on every
//! process in one fixed order (the checks are collective), and a failed check panics, which
//! ends the run with a non-zero status (`.ci/run` runs this binary under a timeout, so a
//! deadlock fails too). Built only with the `mpi` feature.

use std::sync::Arc;

use lmc_sph::distributed::{
    gather_counts, keys_of, Comm, DistributedOperator, DistributedOptions, DistributedSolver,
    LocalSystem, MpiComm, OwnedParticles, Processes,
};
use lmc_sph::hydro::{ViscosityOptions, ViscositySwitch};
use lmc_sph::operator::{self, Form, Strategy};
use lmc_sph::prelude::*;
use lmc_sph::problems::{arrange, shear_map, shear_velocity, unit_box_particles, Arrangement};
use lmc_sph::problems::{KhSetup, RingSetup};
use lmc_sph::run::hydro::{run_hydro, HydroProblem, HydroRunOptions};
use lmc_sph::run::kh::kh_problem;
use lmc_sph::run::ring::{ring_physics, ring_problem};
use lmc_sph::run::{run_shear, ShearOptions};
use lmc_sph::run::{run_shear_distributed, DistributedStepper};
use lmc_sph::scheme::SchemeKind;

type Check = fn(&Arc<dyn Comm>);

fn main() {
    let comm: Arc<dyn Comm> = Arc::new(MpiComm::init().expect("MPI starts"));
    let checks: [(&str, Check); 8] = [
        ("operator_rows_equal_the_one_process_rows", operator_rows),
        ("solve_meets_the_tolerance_and_matches_one_process", solve),
        (
            "a_column_zero_on_some_processes_is_solved",
            column_zero_on_some_processes,
        ),
        ("particles_migrate_without_loss_or_duplicate", migration),
        (
            "shear_run_matches_one_process_and_repeats_bit_for_bit",
            shear,
        ),
        (
            "more_processes_than_particles_fails_everywhere",
            too_many_processes,
        ),
        ("a_halo_too_wide_fails_everywhere", halo_too_wide),
        ("hydro_runs_match_one_process", hydro),
    ];
    for (name, check) in checks {
        check(&comm);
        if comm.rank() == 0 {
            println!("ok {name} (P = {})", comm.size());
        }
    }
}

/// A perturbed lattice sheared to `t`: the ill-conditioned configurations the solves meet. With it
/// the positions as the shear map left them (not wrapped into the box: `distribute` must).
fn whole<const D: usize>(n: usize, kernel: KernelKind, t: f64) -> (Configuration<D>, Vec<f64>) {
    let mut pos = arrange::<D>(Arrangement::Perturbed, n, 3).unwrap();
    shear_map(&mut pos, t).unwrap();
    let raw: Vec<f64> = pos.iter().flatten().copied().collect();
    let p = unit_box_particles(pos, 1.0).unwrap();
    let k = Kernel::new(kernel, D).unwrap();
    (
        Configuration::new(p, Domain::periodic_unit(), k, Par::Rayon).unwrap(),
        raw,
    )
}

/// This process's share of `config` and its local system.
fn share<const D: usize>(
    comm: &Arc<dyn Comm>,
    (config, x): &(Configuration<D>, Vec<f64>),
) -> (OwnedParticles<D>, LocalSystem<D>) {
    let zeros = vec![0.0; x.len()];
    let (own, _) = OwnedParticles::<D>::distribute(
        &**comm,
        x,
        &zeros,
        &zeros,
        config.particles().masses(),
        config.particles().h(),
        config.domain(),
    )
    .unwrap();
    let local = LocalSystem::build(
        &**comm,
        &own,
        *config.domain(),
        *config.kernel(),
        Par::Rayon,
        DistributedOptions::default().max_halo_ratio,
    )
    .unwrap();
    (own, local)
}

/// A value per particle and column, from its id alone (the same on every process).
fn values(ids: impl Iterator<Item = u64>, k: usize) -> Vec<f64> {
    ids.flat_map(|i| (0..k).map(move |c| ((i * 7 + c as u64 * 3) % 11) as f64 / 11.0 - 0.4))
        .collect()
}

/// The rows of a two-column field `v` (in id order) that this process owns, in its order.
fn own_rows(ids: &[u64], v: &[f64]) -> Vec<f64> {
    ids.iter()
        .flat_map(|&i| v[2 * i as usize..2 * i as usize + 2].to_vec())
        .collect()
}

/// Every own row of `xo` within `bound` of the one-process solution `xdot` (id order).
fn assert_near_one_process(ids: &[u64], xo: &[f64], xdot: &[f64], bound: f64) {
    for (r, &id) in ids.iter().enumerate() {
        for c in 0..2 {
            let d = (xo[2 * r + c] - xdot[2 * id as usize + c]).abs();
            assert!(d <= bound, "xdot of {id} differs by {d}");
        }
    }
}

fn operator_rows(comm: &Arc<dyn Comm>) {
    fn check<const D: usize>(comm: &Arc<dyn Comm>, n: usize, kernel: KernelKind) {
        let made = whole::<D>(n, kernel, 1.0); // sheared to T = 1: far outside the box
        let (own, local) = share(comm, &made);
        let config = &made.0;
        for form in [Form::Average, Form::Symmetric] {
            for strategy in [
                Strategy::CachedWeights,
                Strategy::CachedNeighbours,
                Strategy::OnTheFly,
            ] {
                let k = 2;
                let global = operator::build(config, strategy, form).unwrap();
                let x = values(0..n as u64, k);
                let mut y = vec![0.0; x.len()];
                global.apply(&x, &mut y, k);
                let inner = operator::build(&local.config, strategy, form).unwrap();
                let op = DistributedOperator::new(&local, &*inner, &**comm);
                let xo = values(own.ids.iter().copied(), k);
                let mut yo = vec![0.0; xo.len()];
                op.apply(&xo, &mut yo, k);
                let scale = y.iter().fold(0.0f64, |a, b| a.max(b.abs()));
                for (r, &id) in own.ids.iter().enumerate() {
                    for c in 0..k {
                        let (a, b) = (yo[r * k + c], y[id as usize * k + c]);
                        if strategy == Strategy::OnTheFly {
                            // Summed in the order of its group's kd-tree query, which
                            // depends on the local tree: equal to round-off only.
                            assert!(
                                (a - b).abs() <= 64.0 * f64::EPSILON * scale,
                                "{strategy} {form}: {a} vs {b}"
                            );
                        } else {
                            assert_eq!(
                                a.to_bits(),
                                b.to_bits(),
                                "{strategy} {form} row {id}: {a} vs {b}"
                            );
                        }
                    }
                }
            }
        }
        // Every particle is owned once.
        let counts = gather_counts(&**comm, own.len());
        assert_eq!(counts.iter().sum::<usize>(), n);
    }
    check::<2>(comm, 2500, KernelKind::Gaussian);
    check::<3>(comm, 1728, KernelKind::WendlandC4);
}

fn solve(comm: &Arc<dyn Comm>) {
    use lmc_sph::solver::SolverKind::{Cg, Gmres, Minres};
    let n = 3000;
    let made = whole::<2>(n, KernelKind::Gaussian, 0.3);
    let config = &made.0;
    let v: Vec<f64> = config
        .particles()
        .positions()
        .iter()
        .flat_map(shear_velocity)
        .collect();
    let (own, local) = share(comm, &made);
    for (method, pc) in [
        (Cg, PrecondKind::Jacobi),
        (Cg, PrecondKind::Ic0),
        (Cg, PrecondKind::Ic1),
        (Minres, PrecondKind::Ic0),
        (Gmres, PrecondKind::Ilu0),
    ] {
        let opts = VelocitySolverOptions {
            solver: method,
            precond: Some(pc),
            ..Default::default()
        };
        let mut one = VelocitySolver::new(opts, Par::Rayon).unwrap();
        let mut xdot = v.clone();
        let reference = one.solve(config, &v, &mut xdot, 2).unwrap();
        let mut dist = DistributedSolver::new(opts, Par::Rayon, comm.clone()).unwrap();
        let vo = own_rows(&own.ids, &v);
        let mut xo = vo.clone();
        let stats = dist.solve(&local, &vo, &mut xo, 2).unwrap();
        let tol = opts.krylov.rtol;
        assert!(
            stats.true_residual <= tol && stats.true_residual_inf <= tol,
            "{stats:?}"
        );
        if comm.size() == 1 || pc == PrecondKind::Jacobi {
            // One process, or a diagonal (no coupling to drop): the one-process iterations.
            assert_eq!(stats.iterations, reference.iterations, "{method} {pc}");
        }
        if comm.size() == 1 {
            // ...and the one-process solve bit for bit.
            assert!(xo
                .iter()
                .zip(&xdot)
                .all(|(a, b)| a.to_bits() == b.to_bits()));
            continue;
        }
        // Overlapping Schwarz over processes: more iterations than the one-process
        // factorisation (block Jacobi without overlap takes 7x, docs/scaling.md), bounded
        // here by 4x + 4; the same solution to the tolerance (this A is well conditioned: a
        // residual of tol moves xdot by a few hundred tol at most).
        let cap = 4 * reference.iterations + 4;
        assert!(
            stats.iterations <= cap,
            "{method} {pc}: {} vs {}",
            stats.iterations,
            reference.iterations
        );
        assert_near_one_process(&own.ids, &xo, &xdot, 1e3 * tol);
        if comm.rank() == 0 {
            println!(
                "   {method} + {pc}: {} iterations ({} on one process)",
                stats.iterations, reference.iterations
            );
        }
    }
}

/// A column whose right-hand side is zero on some processes only (a point source at
/// particle 0, owned by one process) is still solved: the solvers drop a column only when it
/// is zero on every process.
fn column_zero_on_some_processes(comm: &Arc<dyn Comm>) {
    let n = 3000;
    let made = whole::<2>(n, KernelKind::Gaussian, 0.3);
    let config = &made.0;
    let mut v: Vec<f64> = config
        .particles()
        .positions()
        .iter()
        .flat_map(shear_velocity)
        .collect();
    v[0] = 1.0;
    let (own, local) = share(comm, &made);
    let opts = VelocitySolverOptions {
        precond: Some(PrecondKind::Ic0),
        ..Default::default()
    };
    let mut xdot = v.clone();
    VelocitySolver::new(opts, Par::Rayon)
        .unwrap()
        .solve(config, &v, &mut xdot, 2)
        .unwrap();
    let vo = own_rows(&own.ids, &v);
    if comm.size() > 1 {
        assert_eq!(
            gather_counts(
                comm.as_ref(),
                vo.iter().step_by(2).any(|&a| a != 0.0) as usize
            )
            .iter()
            .sum::<usize>(),
            1,
            "v_x is not zero on one process only"
        );
    }
    let mut xo = vo.clone();
    let mut dist = DistributedSolver::new(opts, Par::Rayon, comm.clone()).unwrap();
    let stats = dist.solve(&local, &vo, &mut xo, 2).unwrap();
    let tol = opts.krylov.rtol;
    assert!(stats.true_residual <= tol, "{stats:?}");
    // As in `solve`: the same solution to the tolerance, a few hundred tol at most.
    let scale = xdot.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    assert_near_one_process(&own.ids, &xo, &xdot, 1e3 * tol * scale);
}

fn migration(comm: &Arc<dyn Comm>) {
    let opts = ShearOptions {
        n: 1600,
        arrangement: Arrangement::Perturbed,
        ..Default::default()
    };
    let mut run = DistributedStepper::<2>::for_shear(
        comm.clone(),
        &opts,
        SchemeKind::Standard,
        DistributedOptions::default(),
        Par::Rayon,
    )
    .unwrap();
    // To t = 1: the flow carries particles a full box length in y, across every cut.
    let dt = 0.05;
    for s in 0..20 {
        run.advance(s as f64 * dt, dt).unwrap();
        let own = run.owned();
        // Each owns exactly the particles whose keys fall in its range...
        let keys = keys_of::<2>(&own.x, &[1.0, 1.0]).unwrap();
        assert!(keys
            .iter()
            .all(|&k| run.decomposition().owner(k) == comm.rank()));
        // ...and together they hold every id once.
        let mine: Vec<f64> = own.ids.iter().map(|&i| i as f64).collect();
        let mut all = Vec::new();
        comm.all_gather_varcount(&mine, &mut all);
        let mut ids: Vec<u64> = all.iter().map(|&i| i as u64).collect();
        ids.sort_unstable();
        assert!(
            ids.iter().copied().eq(0..opts.n as u64),
            "ids lost or duplicated"
        );
    }
    if comm.size() > 1 {
        assert!(
            run.migration().migrated > 0,
            "the flow moved no particle across a cut"
        );
    }
}

fn shear(comm: &Arc<dyn Comm>) {
    let opts = ShearOptions {
        n: 1000,
        arrangement: Arrangement::Perturbed,
        t_end: 0.3,
        diag_every: 0.1,
        snapshot_times: vec![],
        figure_time: 0.3,
        ..Default::default()
    };
    let one = run_shear::<2>(&opts, Par::Rayon, &mut |_| {}).unwrap();
    // How far the table moves on one process when only the preconditioner changes (ic1 for
    // ic0, the same tolerance): the mass-conserving flow carries the solves' differences
    // (xdot is fixed to tol times the condition number of A) into the densities.
    let mut other = opts.clone();
    other.solver.precond = Some(PrecondKind::Ic1);
    let one_ic1 = run_shear::<2>(&other, Par::Rayon, &mut |_| {}).unwrap();
    let dist = DistributedOptions::default();
    let a =
        run_shear_distributed::<2>(&opts, comm.clone(), &dist, Par::Rayon, &mut |_| {}).unwrap();
    let b =
        run_shear_distributed::<2>(&opts, comm.clone(), &dist, Par::Rayon, &mut |_| {}).unwrap();
    let entries = |e: &lmc_sph::diagnostics::DensityError| [e.max_abs, e.mean_abs, e.rms];
    for (((ra, rb), r1), r2) in a.runs.iter().zip(&b.runs).zip(&one.runs).zip(&one_ic1.runs) {
        assert_eq!(ra.times.len(), r1.times.len());
        let (mut dist_dev, mut pc_dev) = (0.0f64, 0.0f64);
        for (((ea, eb), e1), e2) in ra.times.iter().zip(&rb.times).zip(&r1.times).zip(&r2.times) {
            // The same P twice: the same bits.
            assert_eq!(format!("{ea:?}"), format!("{eb:?}"));
            for ((x, y), z) in entries(ea).iter().zip(entries(e1)).zip(entries(e2)) {
                dist_dev = dist_dev.max((x - y).abs());
                pc_dev = pc_dev.max((z - y).abs());
            }
        }
        for (sa, sb) in ra.records.iter().zip(&rb.records) {
            assert_eq!(sa.iterations, sb.iterations);
        }
        assert!(ra.solves.max_true_residual <= 1e-10);
        if comm.size() == 1 || ra.scheme == SchemeKind::Standard {
            // No solve, or the one-process solves: the one-process table to 1e-9 (in fact
            // bit for bit: the densities are the one-process rows).
            assert!(dist_dev <= 1e-9, "{}: {dist_dev}", ra.scheme);
        } else {
            // Other iterates of the same solves: no farther from one process than a change
            // of preconditioner takes the one-process run (with a factor for the luck of
            // one entry).
            assert!(dist_dev <= 10.0 * pc_dev + 1e-9, "{dist_dev} vs {pc_dev}");
        }
        if comm.size() == 1 {
            for (sa, s1) in ra.records.iter().zip(&r1.records) {
                assert_eq!(sa.iterations, s1.iterations);
            }
        }
        if comm.rank() == 0 {
            println!("   {}: |table - one process| = {dist_dev:.2e} (ic1 for ic0 on one process: {pc_dev:.2e})", ra.scheme);
        }
    }
}

fn too_many_processes(comm: &Arc<dyn Comm>) {
    let opts = ShearOptions {
        n: comm.size() - 1,
        arrangement: Arrangement::Random,
        t_end: 0.01,
        ..Default::default()
    };
    let r = run_shear_distributed::<2>(
        &opts,
        comm.clone(),
        &DistributedOptions::default(),
        Par::Rayon,
        &mut |_| {},
    );
    let e = r.expect_err("refused on every process");
    if comm.size() > 1 {
        assert!(e.to_string().contains("process"), "{e}");
    }
}

fn halo_too_wide(comm: &Arc<dyn Comm>) {
    if comm.size() == 1 {
        return; // one process has no halo
    }
    let opts = ShearOptions {
        n: 400,
        arrangement: Arrangement::Perturbed,
        h_factor: 1.5,
        t_end: 0.01,
        ..Default::default()
    };
    let dist = DistributedOptions {
        max_halo_ratio: 0.25,
        ..Default::default()
    };
    let r = run_shear_distributed::<2>(&opts, comm.clone(), &dist, Par::Rayon, &mut |_| {});
    let e = r.expect_err("refused on every process");
    assert!(e.to_string().contains("halo"), "{e}");
}

/// The hydrodynamic runs spread over the processes against the one-process runs: the
/// standard scheme's final state and totals bit for bit (the rows are the one-process rows
/// and the time step the one-process rule on exact maxima); the mass-conserving scheme's
/// solves within the tolerance, its final densities no farther from one process than a
/// change of preconditioner takes the one-process run; a rerun with the same P the same bits.
fn hydro(comm: &Arc<dyn Comm>) {
    fn compare(
        comm: &Arc<dyn Comm>,
        what: &str,
        problem: &HydroProblem<2>,
        opts: &HydroRunOptions,
    ) {
        let go = |o: &HydroRunOptions| run_hydro(problem, o, Par::Rayon, &mut |_| {}).unwrap();
        let one = go(opts);
        let mut other = opts.clone();
        other.solver.precond = Some(PrecondKind::Ic1);
        let one_ic1 = go(&other);
        let spread = opts.clone().spread_over(Processes::over(comm.clone()));
        let (a, b) = (go(&spread), go(&spread));
        let tol = opts.solver.krylov.rtol;
        for (((ra, rb), r1), r2) in a.iter().zip(&b).zip(&one).zip(&one_ic1) {
            let (fa, fb) = (ra.last.as_ref().unwrap(), rb.last.as_ref().unwrap());
            let (f1, f2) = (r1.last.as_ref().unwrap(), r2.last.as_ref().unwrap());
            assert_eq!(
                (&fa.positions, &fa.rho, &fa.v),
                (&fb.positions, &fb.rho, &fb.v)
            );
            assert_eq!(ra.steps, r1.steps, "{what} {}: steps", ra.scheme);
            assert!(ra.steps > 2);
            let dev = |x: &[f64], y: &[f64]| {
                x.iter()
                    .zip(y)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            };
            let (dist_dev, pc_dev) = (dev(&fa.rho, &f1.rho), dev(&f2.rho, &f1.rho));
            if comm.size() == 1 || ra.scheme == SchemeKind::Standard {
                assert_eq!(fa.positions, f1.positions, "{what} {}", ra.scheme);
                assert_eq!((&fa.v, &fa.u), (&f1.v, &f1.u), "{what} {}", ra.scheme);
                assert_eq!(fa.rho, f1.rho, "{what} {}", ra.scheme);
                assert_eq!(ra.totals, r1.totals, "{what} {}", ra.scheme);
            } else {
                assert!(ra.solves.max_true_residual <= tol, "{what}");
                assert!(ra.output_residual_inf <= tol, "{what}");
                assert!(
                    dist_dev <= 10.0 * pc_dev + 1e-12,
                    "{what}: {dist_dev} vs {pc_dev}"
                );
            }
            if comm.rank() == 0 {
                println!(
                    "   {what} {}: |rho - one process| = {dist_dev:.2e} (ic1 for ic0: {pc_dev:.2e}), \
                     iterations {:.2} (one process {:.2})",
                    ra.scheme, ra.solves.iterations_mean, r1.solves.iterations_mean
                );
            }
        }
    }
    // Kelvin–Helmholtz: periodic, an ideal gas, constant alpha.
    let kh = kh_problem(
        &KhSetup {
            n_side: 32,
            ..Default::default()
        },
        1.0,
    )
    .unwrap();
    let opts = HydroRunOptions {
        t_end: 0.03,
        diag_every: 0.01,
        ..Default::default()
    };
    compare(comm, "kh", &kh, &opts);
    // A ring: an open box, gravity, Cullen & Dehnen's switch (alpha in the state; a
    // neighbour reads grad v and the acceleration).
    let setup = RingSetup {
        n: 600,
        ..Default::default()
    };
    let ring = ring_problem(&setup, 0.8).unwrap();
    let mut opts = HydroRunOptions {
        t_end: 0.02,
        diag_every: 0.01,
        dt_max: 0.002,
        ..Default::default()
    };
    opts.hydro.viscosity = ViscosityOptions::for_switch(ViscositySwitch::CullenDehnen);
    ring_physics(&setup, &ring, &mut opts);
    compare(comm, "ring (Cullen-Dehnen)", &ring, &opts);
}
