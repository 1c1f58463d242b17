//! The distributed code on one process ([`SelfComm`], no MPI): the same path a P-process
//! run takes, which must give the one-process results bit for bit. The P > 1 checks run
//! under mpirun (tests/mpi, feature `mpi`).

use std::sync::Arc;

use lmc_sph::distributed::{
    imbalance, keys_of, Comm, Decomposition, DistributedOperator, DistributedOptions,
    DistributedSolver, LocalSystem, OwnedParticles, Processes, SelfComm,
};
use lmc_sph::hydro::{ViscosityOptions, ViscositySwitch};
use lmc_sph::neighbours::hilbert_keys;
use lmc_sph::operator::{self, Form, Strategy};
use lmc_sph::prelude::*;
use lmc_sph::problems::{arrange, shear_map, shear_velocity, unit_box_particles, Arrangement};
use lmc_sph::problems::{KhSetup, RingSetup};
use lmc_sph::run::hydro::{run_hydro, HydroProblem, HydroRun, HydroRunOptions};
use lmc_sph::run::kh::kh_problem;
use lmc_sph::run::ring::{ring_physics, ring_problem};
use lmc_sph::run::run_shear_distributed;
use lmc_sph::run::{run_shear, ShearOptions};

fn config() -> Configuration<2> {
    let mut pos = arrange::<2>(Arrangement::Perturbed, 900, 5).unwrap();
    shear_map(&mut pos, 0.4).unwrap();
    let p = unit_box_particles(pos, 1.0).unwrap();
    let k = Kernel::new(KernelKind::Gaussian, 2).unwrap();
    Configuration::new(p, Domain::periodic_unit(), k, Par::Rayon).unwrap()
}

fn one_process(c: &Configuration<2>) -> (OwnedParticles<2>, LocalSystem<2>) {
    let x: Vec<f64> = c
        .particles()
        .positions()
        .iter()
        .flatten()
        .copied()
        .collect();
    let zeros = vec![0.0; x.len()];
    let (m, h) = (c.particles().masses(), c.particles().h());
    let (own, d) = OwnedParticles::<2>::distribute(
        &SelfComm,
        &x,
        &zeros,
        &zeros,
        m,
        h,
        &Domain::periodic_unit(),
    )
    .unwrap();
    assert_eq!(d.size(), 1);
    let local =
        LocalSystem::build(&SelfComm, &own, *c.domain(), *c.kernel(), Par::Rayon, 4.0).unwrap();
    (own, local)
}

#[test]
fn one_process_operator_and_solve_are_the_plain_ones_bit_for_bit() {
    let c = config();
    let (own, local) = one_process(&c);
    assert!(own.ids.iter().copied().eq(0..c.len() as u64));
    assert!(local.halo.is_empty());
    let x: Vec<f64> = (0..2 * c.len()).map(|i| (i % 13) as f64 - 6.0).collect();
    for strategy in [Strategy::CachedWeights, Strategy::OnTheFly] {
        let plain = operator::build(&c, strategy, Form::Symmetric).unwrap();
        let inner = operator::build(&local.config, strategy, Form::Symmetric).unwrap();
        let op = DistributedOperator::new(&local, &*inner, &SelfComm);
        let (mut y1, mut y2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        plain.apply(&x, &mut y1, 2);
        op.apply(&x, &mut y2, 2);
        assert!(y1.iter().zip(&y2).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
    let v: Vec<f64> = c
        .particles()
        .positions()
        .iter()
        .flat_map(shear_velocity)
        .collect();
    let opts = VelocitySolverOptions::default();
    let (mut a, mut b) = (v.clone(), v.clone());
    let s1 = VelocitySolver::new(opts, Par::Rayon)
        .unwrap()
        .solve(&c, &v, &mut a, 2)
        .unwrap();
    let comm: Arc<dyn Comm> = Arc::new(SelfComm);
    let mut dist = DistributedSolver::new(opts, Par::Rayon, comm).unwrap();
    let s2 = dist.solve(&local, &v, &mut b, 2).unwrap();
    assert_eq!(s1.iterations, s2.iterations);
    assert_eq!(s1.true_residual.to_bits(), s2.true_residual.to_bits());
    assert!(a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()));
}

#[test]
fn one_process_shear_run_is_the_plain_run_bit_for_bit() {
    let opts = ShearOptions {
        n: 400,
        arrangement: Arrangement::Perturbed,
        t_end: 0.2,
        snapshot_times: vec![],
        figure_time: 0.2,
        ..Default::default()
    };
    let plain = run_shear::<2>(&opts, Par::Rayon, &mut |_| {}).unwrap();
    let comm: Arc<dyn Comm> = Arc::new(SelfComm);
    let dist = run_shear_distributed::<2>(
        &opts,
        comm,
        &DistributedOptions::default(),
        Par::Rayon,
        &mut |_| {},
    )
    .unwrap();
    for (a, b) in plain.runs.iter().zip(&dist.runs) {
        assert_eq!(format!("{:?}", a.times), format!("{:?}", b.times));
        let its =
            |r: &lmc_sph::run::ShearRun| r.records.iter().map(|s| s.iterations).collect::<Vec<_>>();
        assert_eq!(its(a), its(b));
    }
}

#[test]
fn the_decomposition_cuts_the_curve_into_equal_counts() {
    let pos = arrange::<2>(Arrangement::Random, 5000, 2).unwrap();
    let keys = hilbert_keys(&pos, &[1.0, 1.0]).unwrap();
    let d = Decomposition::balanced(&SelfComm, &keys, 2).unwrap();
    assert_eq!(d.cuts(), &[0, u64::MAX]);
    assert!(keys.iter().all(|&k| d.owner(k) == 0));
    // The box-relative keys do not depend on which points are given with them.
    let flat: Vec<f64> = pos[..10].iter().flatten().copied().collect();
    assert_eq!(keys_of::<2>(&flat, &[1.0, 1.0]).unwrap(), keys[..10]);
    assert_eq!(imbalance(&[10, 10, 10]), 0.0);
    assert!((imbalance(&[12, 8, 10]) - 0.2).abs() < 1e-15);
    // More processes than particles is refused, not hung on.
    assert!(Decomposition::balanced(&SelfComm, &[], 2).is_err());
}

/// The runs of `problem` under `opts`, on the plain path and spread over one process.
fn plain_and_spread(problem: &HydroProblem<2>, opts: &HydroRunOptions) -> [Vec<HydroRun>; 2] {
    let spread = opts
        .clone()
        .spread_over(Processes::over(Arc::new(SelfComm)));
    [opts, &spread].map(|o| run_hydro(problem, o, Par::Rayon, &mut |_| {}).unwrap())
}

/// Every final field, the totals and the solves of two runs agree bit for bit.
fn assert_same_runs(a: &[HydroRun], b: &[HydroRun], what: &str) {
    assert_eq!(a.len(), b.len());
    for (a, b) in a.iter().zip(b) {
        let (fa, fb) = (a.last.as_ref().unwrap(), b.last.as_ref().unwrap());
        let scheme = a.scheme;
        assert_eq!(fa.positions, fb.positions, "{what} {scheme}: positions");
        assert_eq!(fa.v, fb.v, "{what} {scheme}: v");
        assert_eq!(fa.u, fb.u, "{what} {scheme}: u");
        assert_eq!(fa.xdot, fb.xdot, "{what} {scheme}: xdot");
        assert_eq!(fa.rho, fb.rho, "{what} {scheme}: rho");
        assert_eq!(fa.p, fb.p, "{what} {scheme}: p");
        assert_eq!(a.steps, b.steps, "{what} {scheme}: steps");
        assert_eq!(a.totals, b.totals, "{what} {scheme}: totals");
        assert_eq!(
            a.solves.iterations_mean, b.solves.iterations_mean,
            "{what} {scheme}: iterations"
        );
        assert_eq!(a.output_residual_inf, b.output_residual_inf);
        assert!(a.steps > 2, "{what} {scheme}: a run of a few steps");
    }
}

#[test]
fn one_process_hydro_runs_are_the_plain_ones_bit_for_bit() {
    // Kelvin–Helmholtz: a periodic box, an ideal gas, constant alpha; both schemes.
    let kh = kh_problem(
        &KhSetup {
            n_side: 24,
            ..Default::default()
        },
        1.0,
    )
    .unwrap();
    let opts = HydroRunOptions {
        t_end: 0.02,
        diag_every: 0.01,
        ..Default::default()
    };
    let [a, b] = plain_and_spread(&kh, &opts);
    assert_same_runs(&a, &b, "kh");
    // A ring: an open box, point-mass gravity, isothermal; alpha evolved by Cullen & Dehnen
    // (the state carries alpha, a neighbour reads grad v and the acceleration) and the
    // Balsara factor.
    let setup = RingSetup {
        n: 400,
        ..Default::default()
    };
    let ring = ring_problem(&setup, 0.8).unwrap();
    for switch in [ViscositySwitch::CullenDehnen, ViscositySwitch::Balsara] {
        let mut opts = HydroRunOptions {
            t_end: 0.01,
            diag_every: 0.005,
            dt_max: 0.002,
            ..Default::default()
        };
        opts.hydro.viscosity = ViscosityOptions::for_switch(switch);
        ring_physics(&setup, &ring, &mut opts);
        let [a, b] = plain_and_spread(&ring, &opts);
        assert_same_runs(&a, &b, switch.name());
    }
}
