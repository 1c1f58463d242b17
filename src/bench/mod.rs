//! The performance report of `lmc-sph bench`: what a step costs, stage by stage, against the
//! machine's memory bandwidth.
//!
//! In one process it measures
//! 1. a STREAM-style triad ([`triad::triad`]): the machine's GB/s;
//! 2. one mass-conserving step and one standard step per [`Case`], stage by stage
//!    ([`stages::measure_step`]);
//! 3. one operator application per evaluation strategy ([`stages::measure_applications`]),
//!    and, for 2D N >= 1e5 at the most threads, cached weights and cached neighbours on the
//!    particles shuffled and then Morton-sorted ([`stages::measure_order`]);
//! 4. all of it at every thread count asked for (a rayon pool per count);
//! 5. the memory each strategy holds ([`stages::memory_rows`]).
//!
//! [`run`] executes a [`Plan`] and returns a [`Report`], which renders itself as markdown
//! ([`Report::to_markdown`]). Nothing here asserts a speed.

pub mod peer;
pub mod report;
pub mod stages;
pub mod triad;

pub use report::{Machine, Report};
pub use stages::{AppResult, Case, MemoryRow, StepResult};
pub use triad::TriadResult;

use crate::error::{Error, Result};
use crate::kernel::KernelKind;
use crate::precond::PrecondKind;
use crate::solver::Workspace;

/// What to measure.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The configurations.
    pub cases: Vec<Case>,
    /// Rayon thread counts (each gets its own pool).
    pub threads: Vec<usize>,
    /// Entries per triad array.
    pub triad_len: usize,
    /// Triad repetitions (best kept).
    pub triad_reps: usize,
    /// Repetitions of applications (best kept); 0 picks by size.
    pub app_reps: usize,
    /// Seconds over which the triad and each application are repeated after their minimum
    /// repetitions ([`stages::best_within`]): a cheap application is sampled many times.
    pub rep_budget: f64,
    /// Repetitions of the cheap stages (tree, lists, density, standard step); 0 picks by size.
    pub stage_reps: usize,
    /// Block Jacobi is measured beside ic0 up to this N (its solves are ~5x longer).
    pub block_jacobi_max_n: usize,
    /// The quick variant (fewer repetitions).
    pub quick: bool,
    /// What was left out of the default plan, and why (printed under the table).
    pub skipped: Vec<String>,
    /// 3D cases with at least this N measure their steps on the largest pool only.
    pub one_pool_3d_from: usize,
    /// Write each 2D Gaussian case's system here for the scipy comparison ([`peer`]).
    pub export_peer: Option<std::path::PathBuf>,
}

/// 3D cases from this N measure their steps on the largest pool only (full plan).
pub const ONE_POOL_3D_FROM: usize = 1_000_000;

/// The kernels every case is run with: Gaussian at h = Δ, Wendland C4 at h = 1.2Δ.
pub const KERNELS: [(KernelKind, f64); 2] =
    [(KernelKind::Gaussian, 1.0), (KernelKind::WendlandC4, 1.2)];

impl Plan {
    /// The plan of issue 5: N = 1e4, 1e5, 1e6 in 2D and 1e5 (and 1e6 unless `quick`) in 3D,
    /// both kernels, unless `dim` or `n` narrow it; `threads` as given (1 and 2 by default).
    /// Refuses an empty thread list, a zero thread count, an empty or zero N and a dimension
    /// other than 2 or 3.
    pub fn new(
        quick: bool,
        dim: Option<usize>,
        n: Option<Vec<usize>>,
        threads: Vec<usize>,
    ) -> Result<Self> {
        if threads.is_empty() || threads.contains(&0) {
            return Err(Error::invalid(
                "threads",
                "give one or more thread counts, each at least 1",
            ));
        }
        let dims: Vec<usize> = match dim {
            None => vec![2, 3],
            Some(d @ (2 | 3)) => vec![d],
            Some(d) => return Err(Error::invalid("dimension", format!("{d} (2 or 3)"))),
        };
        if let Some(list) = &n {
            if list.is_empty() || list.contains(&0) {
                return Err(Error::invalid(
                    "n",
                    "give one or more particle counts, each at least 1",
                ));
            }
        }
        let mut skipped = Vec::new();
        let mut cases = Vec::new();
        for &d in &dims {
            let sizes = match (&n, d) {
                (Some(list), _) => list.clone(),
                (None, 2) => vec![10_000, 100_000, 1_000_000],
                (None, _) => {
                    if quick {
                        skipped.push("3D N = 1e6 (left out by --quick)".to_string());
                        vec![100_000]
                    } else {
                        vec![100_000, 1_000_000]
                    }
                }
            };
            let mut sizes = sizes;
            if quick && n.is_none() && d == 2 {
                sizes.retain(|&s| s < 1_000_000);
                skipped.push(
                    "2D N = 1e6 (left out by --quick: its steps alone take about three minutes \
                     on this 2-core machine; run without --quick)"
                        .to_string(),
                );
            }
            if !quick && d == 3 && sizes.iter().any(|&s| s >= ONE_POOL_3D_FROM) {
                skipped.push(format!(
                    "3D N ≥ {}: the steps measured at the most threads only (the 1-thread steps \
                     would not fit the 15 minutes); applications at every thread count",
                    stages::fmt_count(ONE_POOL_3D_FROM)
                ));
            }
            for &size in &sizes {
                for (kernel, h_factor) in KERNELS {
                    cases.push(Case {
                        dim: d,
                        n: size,
                        kernel,
                        h_factor,
                    });
                }
            }
        }
        Ok(Plan {
            cases,
            threads,
            triad_len: 16 << 20,
            triad_reps: if quick { 3 } else { 5 },
            app_reps: 0,
            rep_budget: if quick { 0.1 } else { 0.4 },
            stage_reps: 0,
            block_jacobi_max_n: if quick { 10_000 } else { 100_000 },
            quick,
            skipped,
            one_pool_3d_from: ONE_POOL_3D_FROM,
            export_peer: None,
        })
    }
}

/// Parses a comma-separated list of particle counts (`1e4,1e5,250000`).
pub fn parse_counts(s: &str) -> Result<Vec<usize>> {
    let bad = |item: &str, why: &str| Error::invalid("n", format!("'{item}' {why}"));
    let list: Result<Vec<usize>> = s
        .split(',')
        .map(|item| {
            let item = item.trim();
            let n = if let Ok(n) = item.parse::<usize>() {
                n
            } else {
                let f: f64 = item
                    .parse()
                    .map_err(|_| bad(item, "is not a particle count"))?;
                if !(f.is_finite() && f >= 1.0 && f.fract() == 0.0 && f <= 1e9) {
                    return Err(bad(item, "is not a whole number between 1 and 1e9"));
                }
                f as usize
            };
            if n == 0 {
                return Err(bad(item, "must be at least 1"));
            }
            Ok(n)
        })
        .collect();
    let list = list?;
    if list.is_empty() {
        return Err(Error::invalid("n", "the list is empty"));
    }
    Ok(list)
}

/// Parses a comma-separated list of thread counts (`1,2`).
pub fn parse_threads(s: &str) -> Result<Vec<usize>> {
    s.split(',')
        .map(|item| {
            let item = item.trim();
            match item.parse::<usize>() {
                Ok(0) => Err(Error::invalid(
                    "threads",
                    "a thread count must be at least 1",
                )),
                Ok(k) if k > 1024 => Err(Error::invalid("threads", format!("{k} is too many"))),
                Ok(k) => Ok(k),
                Err(_) => Err(Error::invalid(
                    "threads",
                    format!("'{item}' is not a thread count"),
                )),
            }
        })
        .collect()
}

fn pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::invalid("threads", format!("cannot build a pool: {e}")))
}

/// Runs `plan`; `progress` hears one line per measurement as it starts.
pub fn run(plan: &Plan, progress: &mut dyn FnMut(&str)) -> Result<Report> {
    let pools: Vec<(usize, rayon::ThreadPool)> = plan
        .threads
        .iter()
        .map(|&t| pool(t).map(|p| (t, p)))
        .collect::<Result<_>>()?;
    let start = std::time::Instant::now();
    let ticks = report::cpu_ticks();
    let mut report = Report::new(plan);
    for (t, p) in &pools {
        progress(&format!("triad, {t} thread(s)"));
        report
            .triad
            .push(p.install(|| triad::triad(plan.triad_len, plan.triad_reps, plan.rep_budget, *t)));
    }
    for case in &plan.cases {
        match case.dim {
            2 => run_case::<2>(plan, *case, &pools, &mut report, progress)?,
            3 => run_case::<3>(plan, *case, &pools, &mut report, progress)?,
            d => return Err(Error::invalid("dimension", format!("{d} (2 or 3)"))),
        }
    }
    report.peak_rss_bytes = report::peak_rss_bytes();
    report.machine.load_at_end = report::load_average();
    report.machine.steal_percent = report::steal_percent(ticks, report::cpu_ticks());
    report.wall_seconds = start.elapsed().as_secs_f64();
    Ok(report)
}

fn run_case<const D: usize>(
    plan: &Plan,
    case: Case,
    pools: &[(usize, rayon::ThreadPool)],
    report: &mut Report,
    progress: &mut dyn FnMut(&str),
) -> Result<()> {
    let mut ws = Workspace::new(crate::par::Par::Rayon);
    // The previous step is solved once, on the largest pool.
    let (_, big) = pools
        .iter()
        .max_by_key(|(t, _)| *t)
        .expect("at least one pool");
    progress(&format!("{}: previous step (cold solve)", case.label()));
    let prep = big.install(|| stages::prepare::<D>(case, &mut ws))?;
    let reps = match plan.stage_reps {
        // Two runs of the 2D 1e6 steps too: one sample of each step was a ratio of two
        // lotteries there (the same standard step took 605 and 815 ms in one run).
        0 if D == 2 && case.n <= 1_000_000 && !plan.quick => {
            stages::stage_reps(case.n, plan.quick).max(2)
        }
        0 => stages::stage_reps(case.n, plan.quick),
        r => r,
    };
    let app_reps = match plan.app_reps {
        0 if case.n >= 500_000 => 2,
        0 => 5,
        r => r,
    };
    let mut kinds = vec![PrecondKind::Ic0];
    if D == 2 {
        // In 3D the level-1 fill makes the factor several times IC(0)'s and its setup
        // dearer than the iterations it saves (docs/solvers.md §5).
        kinds.push(PrecondKind::Ic1);
    }
    if case.n <= plan.block_jacobi_max_n {
        kinds.push(PrecondKind::BlockJacobi);
    }
    let mut memory_done = false;
    let mut kept = None;
    let first = report.steps.len();
    let max_threads = pools.iter().map(|(t, _)| *t).max().unwrap_or(1);
    let all_pools = !(D == 3 && case.n >= plan.one_pool_3d_from);
    // With one pool for the steps, that pool goes first so the others can reuse its
    // configuration for their applications.
    let mut order: Vec<&(usize, rayon::ThreadPool)> = pools.iter().collect();
    if !all_pools {
        order.sort_by_key(|(t, _)| std::cmp::Reverse(*t));
    }
    for (t, p) in order {
        let steps_here = all_pools || *t == max_threads;
        for &kind in &kinds {
            if !steps_here {
                if kind == PrecondKind::Ic0 {
                    // The applications still run here, on the configuration of the last step.
                    if let Some((config, s)) = &kept {
                        progress(&format!("{}: applications, {t} thread(s)", case.label()));
                        let apps: Vec<AppResult> = p.install(|| {
                            stages::measure_applications(
                                config,
                                s,
                                *t,
                                app_reps,
                                plan.rep_budget,
                                plan.triad_len,
                            )
                        })?;
                        report.apps.extend(apps.into_iter().map(|mut a| {
                            a.case = case;
                            a
                        }));
                    }
                }
                continue;
            }
            progress(&format!(
                "{}: step with {kind}, {t} thread(s)",
                case.label()
            ));
            let (step, config, s) = p.install(|| {
                stages::measure_step::<D>(&prep, kind, *t, reps, plan.rep_budget, &mut ws)
            })?;
            if kind == PrecondKind::Ic0 {
                if !memory_done {
                    report.memory.extend(stages::memory_rows(
                        case,
                        config.neighbours().nnz(),
                        s.memory_bytes(),
                        prep.kept_kind(),
                        prep.kept.factor_nnz(),
                    ));
                    memory_done = true;
                }
                progress(&format!("{}: applications, {t} thread(s)", case.label()));
                let apps = p.install(|| {
                    stages::measure_applications(
                        &config,
                        &s,
                        *t,
                        app_reps,
                        plan.rep_budget,
                        plan.triad_len,
                    )
                })?;
                report.apps.extend(apps.into_iter().map(|mut a| {
                    a.case = case;
                    a
                }));
                if D == 2 && case.n >= 100_000 && *t == max_threads {
                    progress(&format!("{}: particle order, {t} thread(s)", case.label()));
                    let rows = p.install(|| {
                        stages::measure_order(
                            case,
                            &config,
                            *t,
                            app_reps,
                            plan.rep_budget,
                            plan.triad_len,
                        )
                    })?;
                    report.apps.extend(rows);
                }
                kept = Some((config, s));
            }
            report.steps.push(step);
        }
    }
    if let (Some(dir), Some((config, s))) = (&plan.export_peer, &kept) {
        if D == 2 && case.kernel == KernelKind::Gaussian {
            let sub = dir.join(format!("{}d-n{}", D, case.n));
            progress(&format!("{}: export to {}", case.label(), sub.display()));
            peer::export_case(&sub, config, s, &prep, &report.steps[first..])?;
        }
    }
    Ok(())
}
