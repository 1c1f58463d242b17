//! The distributed code on one process ([`SelfComm`], no MPI): the same path a P-process
//! run takes, which must give the one-process results bit for bit. The P > 1 checks run
//! under mpirun (tests/mpi, feature `mpi`).

use std::sync::Arc;

use lmc_sph::distributed::{
    imbalance, keys_of, run_shear_distributed, Comm, Decomposition, DistributedOperator,
    DistributedOptions, DistributedSolver, LocalSystem, OwnedParticles, SelfComm,
};
use lmc_sph::neighbours::hilbert_keys;
use lmc_sph::operator::{self, Form, Strategy};
use lmc_sph::prelude::*;
use lmc_sph::problems::{arrange, shear_map, shear_velocity, unit_box_particles, Arrangement};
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
