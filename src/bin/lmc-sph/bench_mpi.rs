//! `lmc-sph bench --mpi`: the distributed mass-conserving evaluation, stage by stage and
//! process by process (halo size, the exchange, the all-reduce, the solve), for P = 1 (no
//! mpirun: the same code on one process) or under `mpirun -n P`.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;

use lmc_sph::distributed::{
    sum_in_rank_order, Comm, DistributedSolver, LocalSystem, OwnedParticles, SelfComm,
};
use lmc_sph::error::{Error, Result};
use lmc_sph::prelude::*;
use lmc_sph::problems::{arrange, shear_map, shear_velocity, unit_box_particles, Arrangement};

use crate::bench::BenchArgs;
use crate::{speaks, Failure, Processes};

/// A communicator that counts the collectives and exchanges made through it.
#[derive(Debug)]
struct Counting {
    inner: Arc<dyn Comm>,
    gathers: AtomicUsize,
    exchanges: AtomicUsize,
}

impl Comm for Counting {
    fn rank(&self) -> usize {
        self.inner.rank()
    }
    fn size(&self) -> usize {
        self.inner.size()
    }
    fn all_gather(&self, send: &[f64], recv: &mut [f64]) {
        self.gathers.fetch_add(1, Ordering::Relaxed);
        self.inner.all_gather(send, recv)
    }
    fn all_gather_varcount(&self, send: &[f64], recv: &mut Vec<f64>) -> Vec<usize> {
        self.gathers.fetch_add(1, Ordering::Relaxed);
        self.inner.all_gather_varcount(send, recv)
    }
    fn all_to_all_varcount(&self, sends: &[Vec<f64>]) -> Vec<Vec<f64>> {
        self.inner.all_to_all_varcount(sends)
    }
    fn exchange(&self, sends: &[(usize, &[f64])], recvs: &mut [(usize, &mut [f64])]) {
        self.exchanges.fetch_add(1, Ordering::Relaxed);
        self.inner.exchange(sends, recvs)
    }
}

/// The figures of one process (seconds unless said).
const FIELDS: [&str; 14] = [
    "own",
    "halo",
    "peers",
    "config",
    "pc setup",
    "solve",
    "evaluation",
    "iterations",
    "all-reduces",
    "exchanges",
    "exchange ms",
    "all-reduce us",
    "apply ms",
    "threads",
];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs the distributed bench.
pub fn run(args: &BenchArgs, procs: &Processes) -> std::result::Result<(), Failure> {
    let comm: Arc<dyn Comm> = procs.clone().unwrap_or_else(|| Arc::new(SelfComm));
    let n = args
        .n
        .as_ref()
        .and_then(|c| c.0.first().copied())
        .unwrap_or(1_000_000);
    if args.dim.unwrap_or(2) != 2 {
        return Err(Failure::Input(Error::invalid(
            "dim",
            "bench --mpi runs in 2D",
        )));
    }
    // One thread a process under mpirun (ranks bound to cores), the most of --threads alone.
    let threads = if comm.size() > 1 {
        1
    } else {
        args.threads.0.iter().copied().max().unwrap_or(1)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::invalid("threads", e.to_string()))?;
    let reps = if args.quick { 1 } else { 3 };
    let row = pool.install(|| measure(&comm, n, reps, threads))?;
    let mut all = Vec::new();
    comm.all_gather_varcount(&row, &mut all);
    if !speaks(procs) {
        return Ok(());
    }
    let md = markdown(&all, n, comm.size());
    print!("{md}");
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    std::fs::write(&args.out, &md).map_err(|e| Error::io(&args.out, e))?;
    eprintln!("bench: wrote {}", args.out.display());
    Ok(())
}

/// This process's figures, in the order of [`FIELDS`].
fn measure(comm: &Arc<dyn Comm>, n: usize, reps: usize, threads: usize) -> Result<Vec<f64>> {
    // The bench's configuration: the perturbed lattice sheared to T = 1 (seed 1), Gaussian
    // at h = spacing; made whole on every process, then spread.
    let mut pos = arrange::<2>(Arrangement::Perturbed, n, 1)?;
    shear_map(&mut pos, 1.0)?;
    let p = unit_box_particles(pos, 1.0)?;
    let x: Vec<f64> = p.positions().iter().flatten().copied().collect();
    let v: Vec<f64> = p.positions().iter().flat_map(shear_velocity).collect();
    let (own, _) = OwnedParticles::<2>::distribute(
        &**comm,
        &x,
        &v,
        &v,
        p.masses(),
        p.h(),
        &Domain::periodic_unit(),
    )?;
    drop((x, p));
    let kernel = Kernel::new(KernelKind::Gaussian, 2)?;
    let domain = Domain::periodic_unit();
    let counting = Arc::new(Counting {
        inner: comm.clone(),
        gathers: AtomicUsize::new(0),
        exchanges: AtomicUsize::new(0),
    });
    let counted: Arc<dyn Comm> = counting.clone();
    let mut best: Option<Vec<f64>> = None;
    for _ in 0..reps {
        let t = Instant::now();
        let local = LocalSystem::build(&**comm, &own, domain, kernel, Par::Rayon, 4.0)?;
        let config_s = t.elapsed().as_secs_f64();
        let mut solver = DistributedSolver::new(
            VelocitySolverOptions::default(),
            Par::Rayon,
            counted.clone(),
        )?;
        let mut xdot = own.v.clone();
        let (g0, e0) = (
            counting.gathers.load(Ordering::Relaxed),
            counting.exchanges.load(Ordering::Relaxed),
        );
        let stats = solver.solve(&local, &own.v, &mut xdot, 2)?;
        let (g1, e1) = (
            counting.gathers.load(Ordering::Relaxed),
            counting.exchanges.load(Ordering::Relaxed),
        );
        let eval = t.elapsed().as_secs_f64();
        // The exchange and the all-reduce alone.
        let (mut xl, mut recv, mut send) = (Vec::new(), Vec::new(), Vec::new());
        let exch: Vec<f64> = (0..20)
            .map(|_| {
                let t = Instant::now();
                local.fill_local(&**comm, &own.v, 2, &mut xl, &mut recv, &mut send);
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        let red: Vec<f64> = (0..200)
            .map(|_| {
                let mut one = [1.0];
                let t = Instant::now();
                sum_in_rank_order(&**comm, &mut one);
                t.elapsed().as_secs_f64() * 1e6
            })
            .collect();
        let apply_ms = 1e3 * stats.solve_seconds / stats.operator_applications.max(1) as f64;
        let row = vec![
            own.len() as f64,
            local.halo.len() as f64,
            local.halo.peers().len() as f64,
            config_s,
            stats.setup_seconds,
            stats.solve_seconds,
            eval,
            stats.iterations as f64,
            (g1 - g0) as f64,
            (e1 - e0) as f64,
            median(exch),
            median(red),
            apply_ms,
            threads as f64,
        ];
        // Keep the fastest evaluation (the slowest process decides a step: max over ranks).
        let mut e = [eval];
        lmc_sph::distributed::max_over_ranks(&**comm, &mut e);
        if best.as_ref().is_none_or(|b| e[0] < b[6]) {
            best = Some(
                row.into_iter()
                    .enumerate()
                    .map(|(k, x)| if k == 6 { e[0].max(x) } else { x })
                    .collect(),
            );
        }
    }
    Ok(best.expect("at least one repetition"))
}

fn markdown(all: &[f64], n: usize, p: usize) -> String {
    let k = FIELDS.len();
    let mut md = format!(
        "### Distributed mass-conserving evaluation, 2D N = {n}, P = {p}\n\n\
         Perturbed lattice sheared to T = 1, Gaussian h = spacing, CG + the default \
         preconditioner per process (additive Schwarz over own and halo rows), tol 1e-10, \
         from xdot = v. Per process: own and halo particles, peers, the stages (s), CG \
         iterations, all-reduces and halo exchanges of the solve, the local array of a \
         2-column vector filled (own entries copied, the halo's exchanged; ms, median of 20), one all-reduce of one f64 (us, median of 200), \
         solve time per operator application (ms, preconditioner included). `evaluation`: \
         configuration + solve, the slowest process's.\n\n|rank|"
    );
    for f in FIELDS {
        md += &format!("{f}|");
    }
    md += "\n|---:|";
    md += &"---:|".repeat(k);
    md += "\n";
    for (r, row) in all.chunks_exact(k).enumerate() {
        md += &format!("|{r}|");
        for (i, x) in row.iter().enumerate() {
            md += &match i {
                0..=2 | 7..=9 | 13 => format!("{}|", *x as u64),
                10 | 12 => format!("{x:.2}|"),
                11 => format!("{x:.1}|"),
                _ => format!("{x:.3}|"),
            };
        }
        md += "\n";
    }
    let m = crate::report::machine::Machine::detect();
    md += &format!(
        "\nMachine: {}, {} logical CPUs, load {} at the start, {}.\n",
        m.cpu,
        m.cores,
        m.load_at_start,
        crate::report::machine::utc_now()
    );
    md
}
