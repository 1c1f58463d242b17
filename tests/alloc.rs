//! An iteration allocates nothing: a counting global allocator sees the same number of
//! allocations for a solve capped at 3 iterations and one capped at 40 (same workspace).
//! Only the solving thread and, for parallel solves, rayon's workers are counted (libtest's
//! threads allocate on their own schedule), and this file holds a single test so nothing else
//! runs beside it. Rayon's workers also allocate asynchronously now and then (crossbeam's
//! epoch bags), which only ever adds to a count: so each count is the minimum of a few runs,
//! and a single allocation per iteration would still show as 37 more in the long solve.

// The suite's helpers and the library's generator (private to it), the very same files.
#[path = "suite/common.rs"]
mod common;
#[allow(dead_code, reason = "only `common::random_field` draws numbers here")]
#[path = "../src/rng.rs"]
mod rng;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{config2_par, random_field};
use lmc_sph::operator::CachedWeights;
use lmc_sph::precond::{self, PrecondKind, PrecondOptions};
use lmc_sph::prelude::*;
use lmc_sph::problems::Arrangement;
use lmc_sph::solver::{krylov, LinearSystem, SolverKind, SolverOptions, Workspace};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

static POOL: std::sync::LazyLock<rayon::ThreadPool> = std::sync::LazyLock::new(|| {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
});

thread_local! {
    static COUNT_HERE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Counts the solving thread and rayon's workers (where the solve runs); never libtest's own
/// threads.
fn counted() -> bool {
    COUNT_HERE.with(|c| c.get()) || rayon::current_thread_index().is_some()
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if counted() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, s: usize) -> *mut u8 {
        if counted() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(p, l, s) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by one capped solve (the cap is reached: the error path is included,
/// the same for both caps).
fn allocations(
    method: SolverKind,
    pc: &dyn lmc_sph::precond::Preconditioner,
    op: &CachedWeights,
    b: &[f64],
    w: &[f64],
    cap: usize,
    ws: &mut Workspace,
) -> usize {
    let sys = LinearSystem {
        op,
        b,
        ncols: 2,
        weights: Some(w),
    };
    let opts = SolverOptions {
        rtol: 1e-300_f64.max(f64::MIN_POSITIVE),
        max_iter: cap,
        restart: 10,
        ..Default::default()
    };
    let mut x = vec![0.0; b.len()];
    COUNT_HERE.with(|c| c.set(true));
    let before = ALLOCS.load(Ordering::SeqCst);
    // Inside the pool, so the solving thread is a rayon worker: a thread outside the pool
    // hands each parallel loop to rayon's injector queue, whose blocks of 63 jobs are
    // allocated as it fills (one allocation per 63 parallel loops, rayon's, not ours).
    let r = POOL.install(|| krylov(method, &sys, pc, &mut x, &opts, ws, None));
    let after = ALLOCS.load(Ordering::SeqCst);
    COUNT_HERE.with(|c| c.set(false));
    assert!(r.is_err(), "{method} should hit its cap");
    drop(r);
    after - before
}

#[test]
fn iterations_allocate_nothing() {
    for par in [Par::Seq, Par::Rayon] {
        let c = config2_par(
            Arrangement::Perturbed,
            2000,
            KernelKind::Gaussian,
            1.0,
            1.0,
            par,
        );
        let form = Form::Symmetric;
        let op = CachedWeights::new(&c, form);
        let n = c.len();
        // Two columns, then the same with the first zero (the solvers pack the other).
        let full = random_field(n, 2, 2);
        let mut half = full.clone();
        half.iter_mut().step_by(2).for_each(|v| *v = 0.0);
        let w: Vec<f64> = (0..n)
            .map(|i| 1.0 / (c.particles().masses()[i] * c.density()[i]))
            .collect();
        let pmat = lmc_sph::operator::assemble_sparse(&c, form);
        for pk in [
            PrecondKind::None,
            PrecondKind::Ic0,
            PrecondKind::BlockJacobi,
            PrecondKind::Chebyshev,
            PrecondKind::Ssor,
        ] {
            let blocks = (pk == PrecondKind::BlockJacobi).then(|| {
                lmc_sph::neighbours::spatial_blocks(c.particles().positions(), c.domain(), 64)
            });
            let pc =
                precond::build(pk, &pmat, true, blocks, &PrecondOptions::default(), par).unwrap();
            for (method, b) in [
                SolverKind::Cg,
                SolverKind::Gmres,
                SolverKind::Minres,
                SolverKind::Bicgstab,
            ]
            .into_iter()
            .flat_map(|m| [(m, &full), (m, &half)])
            {
                let mut ws = Workspace::new(par);
                // Warm up: sizes the workspace and any lazily sized preconditioner scratch.
                allocations(method, &pc, &op, b, &w, 3, &mut ws);
                let mut count = |cap| {
                    (0..3)
                        .map(|_| allocations(method, &pc, &op, b, &w, cap, &mut ws))
                        .min()
                        .unwrap()
                };
                let short = count(3);
                let long = count(40);
                assert!(
                    long <= short,
                    "{method}+{pk} ({par:?}, first column zero: {}): {} allocations in 37 extra iterations",
                    std::ptr::eq(b, &half),
                    long as i64 - short as i64
                );
            }
        }
    }
}
