//! Running the measurements of [`BenchOptions`] into a [`Report`].

use lmc_sph::configuration::Configuration;
use lmc_sph::error::{Error, Result};
use lmc_sph::kernel::KernelKind;
use lmc_sph::operator::CachedWeights;
use lmc_sph::precond::PrecondKind;
use lmc_sph::solver::Workspace;
use lmc_sph::Par;

use super::apps::{measure_applications, measure_order, AppResult};
use super::cases::{prepare, Case};
use super::machine::{cpu_ticks, load_average, peak_rss_bytes, steal_percent};
use super::memory::memory_rows;
use super::options::BenchOptions;
use super::peer::export_case;
use super::results::Report;
use super::step::measure_step;
use super::timing::stage_reps;
use super::triad::triad;

fn pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::invalid("threads", format!("cannot build a pool: {e}")))
}

/// Runs `options`; `progress` hears one line per measurement as it starts.
pub fn run(options: &BenchOptions, progress: &mut dyn FnMut(&str)) -> Result<Report> {
    let pools: Vec<(usize, rayon::ThreadPool)> = options
        .threads
        .iter()
        .map(|&t| pool(t).map(|p| (t, p)))
        .collect::<Result<_>>()?;
    let start = std::time::Instant::now();
    let ticks = cpu_ticks();
    let mut report = Report::new(options);
    for (t, p) in &pools {
        progress(&format!("triad, {t} thread(s)"));
        report.triad.push(p.install(|| {
            triad(
                options.triad_len,
                options.triad_reps,
                options.rep_budget,
                *t,
            )
        }));
    }
    for case in &options.cases {
        match case.dim {
            2 => run_case::<2>(options, *case, &pools, &mut report, progress)?,
            3 => run_case::<3>(options, *case, &pools, &mut report, progress)?,
            d => return Err(Error::invalid("dimension", format!("{d} (2 or 3)"))),
        }
    }
    report.peak_rss_bytes = peak_rss_bytes();
    report.machine.load_at_end = load_average();
    report.machine.steal_percent = steal_percent(ticks, cpu_ticks());
    report.wall_seconds = start.elapsed().as_secs_f64();
    Ok(report)
}

fn run_case<const D: usize>(
    options: &BenchOptions,
    case: Case,
    pools: &[(usize, rayon::ThreadPool)],
    report: &mut Report,
    progress: &mut dyn FnMut(&str),
) -> Result<()> {
    let mut ws = Workspace::new(Par::Rayon);
    // The previous step is solved once, on the largest pool.
    let (_, big) = pools
        .iter()
        .max_by_key(|(t, _)| *t)
        .expect("at least one pool");
    progress(&format!("{}: previous step (cold solve)", case.label()));
    let prep = big.install(|| prepare::<D>(case, &mut ws))?;
    let reps = match options.stage_reps {
        // Two runs of the 2D 1e6 steps too: on a shared machine, the ratio of one sample of
        // each step is a ratio of two lotteries.
        0 if D == 2 && case.n <= 1_000_000 && !options.quick => {
            stage_reps(case.n, options.quick).max(2)
        }
        0 => stage_reps(case.n, options.quick),
        r => r,
    };
    let app_reps = match options.app_reps {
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
    if case.n <= options.block_jacobi_max_n {
        kinds.push(PrecondKind::BlockJacobi);
    }
    let mut memory_done = false;
    let mut kept = None;
    let first = report.steps.len();
    let max_threads = pools.iter().map(|(t, _)| *t).max().unwrap_or(1);
    let all_pools = !(D == 3 && case.n >= options.one_pool_3d_from);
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
                        let apps =
                            p.install(|| applications(case, config, s, *t, app_reps, options));
                        report.apps.extend(apps?);
                    }
                }
                continue;
            }
            progress(&format!(
                "{}: step with {kind}, {t} thread(s)",
                case.label()
            ));
            let (step, config, s) = p.install(|| {
                measure_step::<D>(&prep, kind, *t, reps, options.rep_budget, &mut ws)
            })?;
            if kind == PrecondKind::Ic0 {
                if !memory_done {
                    report.memory.extend(memory_rows(
                        case,
                        config.neighbours().nnz(),
                        s.memory_bytes(),
                        prep.kept_kind(),
                        prep.kept.factor_nnz(),
                        // The measured step's search starts from this factor's shift.
                        prep.kept.shift() == 0.0,
                        ws.memory_bytes(),
                    ));
                    memory_done = true;
                }
                progress(&format!("{}: applications, {t} thread(s)", case.label()));
                let apps = p.install(|| applications(case, &config, &s, *t, app_reps, options));
                report.apps.extend(apps?);
                if D == 2 && case.n >= 100_000 && *t == max_threads {
                    progress(&format!("{}: particle order, {t} thread(s)", case.label()));
                    let rows = p.install(|| {
                        measure_order(
                            case,
                            &config,
                            *t,
                            app_reps,
                            options.rep_budget,
                            options.triad_len,
                        )
                    })?;
                    report.apps.extend(rows);
                }
                kept = Some((config, s));
            }
            report.steps.push(step);
        }
    }
    if let (Some(dir), Some((config, s))) = (&options.export_peer, &kept) {
        if D == 2 && case.kernel == KernelKind::Gaussian {
            let sub = dir.join(format!("{}d-n{}", D, case.n));
            progress(&format!("{}: export to {}", case.label(), sub.display()));
            export_case(&sub, config, s, &prep, &report.steps[first..])?;
        }
    }
    Ok(())
}

/// One application per strategy on `config` ([`measure_applications`]), labelled `case`.
fn applications<const D: usize>(
    case: Case,
    config: &Configuration<D>,
    s: &CachedWeights,
    threads: usize,
    reps: usize,
    options: &BenchOptions,
) -> Result<Vec<AppResult>> {
    let apps = measure_applications(
        config,
        s,
        threads,
        reps,
        options.rep_budget,
        options.triad_len,
    )?;
    Ok(apps
        .into_iter()
        .map(|mut a| {
            a.case = case;
            a
        })
        .collect())
}
