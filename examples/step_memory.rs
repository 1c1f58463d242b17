//! The memory of one mass-conserving step, measured: a report program with a global
//! allocator that tracks the live heap bytes and their peak, and the process's peak
//! resident set (`VmHWM`). The step is the bench's (docs/benchmarks.md §5 counts it from
//! the arrays' lengths): the sheared perturbed lattice in Morton order, its configuration
//! (lists, density), the weights of S, ic0 from the weights in place (in 3D in the bench's
//! two parallel slabs), CG from xdot = v to ||v - A xdot|| / ||v|| <= 1e-10 and the check of
//! that residual through the lists. The table gives, per part, the live heap after it and its
//! peak within it, per particle; the process holds nothing else but the positions and v.
//!
//! ```text
//! cargo run --release --example step_memory --features examples            # 3D, N = 1e6, Gaussian h = Δ
//! cargo run --release --example step_memory --features examples -- 2 1000000 # dimension, N
//! cargo run --release --example step_memory --features examples -- 3 1000000 wendland-c4 1.2
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
use std::time::Instant;

use lmc_sph::operator::{CachedWeights, Strategy};
use lmc_sph::precond::{IcOptions, IcOrdering, IncompleteCholesky};
use lmc_sph::prelude::*;
use lmc_sph::problems::{arrange, shear_map, shear_velocity, unit_box_particles, Arrangement};
use lmc_sph::solver::{cg, LinearSystem, Workspace};
use lmc_sph::velocity::{residual_weights, symmetric_rhs, true_residual};

/// The system allocator, tracking the live bytes and their peak since the last reset.
struct Tracking;
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(by: usize) {
    let live = LIVE.fetch_add(by, Relaxed) + by;
    PEAK.fetch_max(live, Relaxed);
}

// SAFETY: forwards to the system allocator unchanged.
unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        grew(l.size());
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        grew(l.size());
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size(), Relaxed);
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, size: usize) -> *mut u8 {
        // The old and the new block are both live while the contents move.
        grew(size);
        LIVE.fetch_sub(l.size(), Relaxed);
        unsafe { System.realloc(p, l, size) }
    }
}

#[global_allocator]
static GLOBAL: Tracking = Tracking;

/// A field of /proc/self/status in kB (0 where it cannot be read).
fn status_kb(field: &str) -> usize {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(field))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dim: usize = args.next().map_or(Ok(3), |a| a.parse())?;
    let n: usize = args.next().map_or(Ok(1_000_000), |a| a.parse())?;
    let kind: KernelKind = args
        .next()
        .map_or(Ok(KernelKind::Gaussian), |a| a.parse())?;
    let h_factor: f64 = args.next().map_or(Ok(1.0), |a| a.parse())?;
    match dim {
        2 => step::<2>(n, kind, h_factor),
        3 => step::<3>(n, kind, h_factor),
        _ => Err(format!("dimension {dim}: 2 or 3").into()),
    }
}

fn step<const D: usize>(
    n: usize,
    kind: KernelKind,
    h_factor: f64,
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    let domain = Domain::<D>::periodic_unit();
    let mut pos = arrange::<D>(Arrangement::Perturbed, n, 1)?;
    shear_map(&mut pos, 1.0)?;
    domain.wrap_all(&mut pos)?;
    let order = lmc_sph::neighbours::morton_order(&pos)?;
    let pos: Vec<[f64; D]> = order.iter().map(|&k| pos[k]).collect();
    drop(order);
    let v: Vec<f64> = pos.iter().flat_map(shear_velocity).collect();
    let mut x = v.clone();
    let kernel = Kernel::new(kind, D)?;
    println!("{D}D N = {n}, {kind} h = {h_factor}Δ: one mass-conserving step (CG + ic0)\n");
    println!(
        "| part | seconds | live after, B/particle | peak within, B/particle | resident after | peak resident |"
    );
    println!("|---|---:|---:|---:|---:|---:|");
    let per = |b: usize| b as f64 / n as f64;
    let row = |part: &str, s: f64| {
        let (live, peak) = (LIVE.load(Relaxed), PEAK.load(Relaxed));
        println!(
            "| {part} | {s:.2} | {:.0} | {:.0} | {:.0} | {:.0} |",
            per(live),
            per(peak),
            per(status_kb("VmRSS:") * 1024),
            per(status_kb("VmHWM:") * 1024)
        );
        PEAK.store(live, Relaxed);
    };
    row("positions, v, xdot", 0.0);
    let t = Instant::now();
    let config = Configuration::new(
        unit_box_particles(pos, h_factor)?,
        domain,
        kernel,
        Par::Rayon,
    )?;
    row("configuration (lists, density)", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let s = CachedWeights::new(&config, Form::Symmetric);
    row("weights of S", t.elapsed().as_secs_f64());
    let t = Instant::now();
    // The bench's ic0: in 3D two parallel slabs, strongly coupled rows first in each.
    let options = IcOptions {
        ordering: if D == 3 {
            IcOrdering::Partitioned {
                parts: 2,
                threshold: 0.75,
            }
        } else {
            IcOrdering::DEFAULT
        },
        ..Default::default()
    };
    let pc = IncompleteCholesky::from_weights(&s, &options)?;
    row(
        &format!(
            "ic0 ({} entries a row, shift {}, {} attempt(s))",
            pc.factor_nnz() / n,
            pc.shift(),
            pc.attempts()
        ),
        t.elapsed().as_secs_f64(),
    );
    let t = Instant::now();
    let mut b = vec![0.0; n * D];
    symmetric_rhs(&config, &v, D, &mut b);
    let mut w = Vec::new();
    residual_weights(&config, &mut w);
    let sys = LinearSystem {
        op: &s,
        b: &b,
        ncols: D,
        weights: Some(&w),
    };
    let opts = SolverOptions {
        rtol: 1e-10,
        record_history: false,
        ..Default::default()
    };
    let mut ws = Workspace::new(Par::Rayon);
    let stats = cg(&sys, &pc, &mut x, &opts, &mut ws, None)?;
    let check = true_residual(&config, Strategy::CachedWeights, &v, &x, D, &mut b)?;
    row(
        &format!(
            "CG ({} iterations, residual {:.1e}) and its check",
            stats.iterations, check.two
        ),
        t.elapsed().as_secs_f64(),
    );
    println!(
        "\npeak resident set of the process: {:.0} B/particle ({:.2} GiB)",
        status_kb("VmHWM:") as f64 * 1024.0 / n as f64,
        status_kb("VmHWM:") as f64 / (1u64 << 20) as f64
    );
    Ok(())
}
