//! The system of a measured step written out for an outside solver (the scipy comparison in
//! `benches/peer/scipy_cg.py`): S, the particles with rho, v and the warm start, and our own
//! CG figures on that system.

use std::path::Path;

use serde_json::json;

use lmc_sph::configuration::Configuration;
use lmc_sph::error::Result;
use lmc_sph::io::{create_dir, write_csv, write_json, write_matrix_market, CsvTable};
use lmc_sph::operator::CachedWeights;

use super::cases::{Prepared, IC_KINDS};
use super::step::StepResult;

/// Writes `dir/S.mtx`, `dir/particles.csv` (id, x.., mass, h, rho, v.., x0_..) and
/// `dir/ours.json` (our CG + ic0 runs on this system, one per thread count).
pub fn export_case<const D: usize>(
    dir: &Path,
    config: &Configuration<D>,
    s: &CachedWeights,
    prep: &Prepared<D>,
    steps: &[StepResult],
) -> Result<()> {
    create_dir(dir)?;
    write_matrix_market(&dir.join("S.mtx"), &s.to_csr())?;
    let axes = &["x", "y", "z"][..D];
    let mut header = vec!["id".to_string()];
    header.extend(axes.iter().map(|a| a.to_string()));
    header.extend(["mass".to_string(), "h".to_string(), "rho".to_string()]);
    header.extend(axes.iter().map(|a| format!("v{a}")));
    header.extend(axes.iter().map(|a| format!("x0_{a}")));
    let p = config.particles();
    let rows = (0..config.len())
        .map(|i| {
            let mut row = vec![i as f64];
            row.extend_from_slice(&p.positions()[i]);
            row.extend([p.masses()[i], p.h()[i], config.density()[i]]);
            row.extend_from_slice(&prep.v[i * D..(i + 1) * D]);
            row.extend_from_slice(&prep.xdot_prev[i * D..(i + 1) * D]);
            row
        })
        .collect();
    write_csv(&dir.join("particles.csv"), &CsvTable { header, rows })?;
    // Per thread count, the faster incomplete Cholesky (ic0, or ic1 where it ran): ours at
    // its best against scipy's at its best.
    let time = |r: &StepResult| r.precond_seconds + r.solve_seconds;
    let mut threads: Vec<usize> = steps.iter().map(|r| r.threads).collect();
    threads.sort_unstable();
    threads.dedup();
    let runs: Vec<_> = threads
        .iter()
        .filter_map(|&t| {
            steps
                .iter()
                .filter(|r| r.threads == t && IC_KINDS.iter().any(|k| r.precond == k.name()))
                .min_by(|a, b| time(a).total_cmp(&time(b)))
        })
        .map(|r| {
            json!({
                "threads": r.threads,
                "precond": r.precond,
                "precond_seconds": r.precond_seconds,
                "solve_seconds": r.solve_seconds,
                "cg_seconds": r.cg_seconds,
                "iterations": r.iterations,
                "true_residual": r.true_residual,
            })
        })
        .collect();
    write_json(
        &dir.join("ours.json"),
        &json!({
            "n": config.len(),
            "label": prep.case.label(),
            "nnz": config.neighbours().nnz(),
            "runs": runs,
        }),
    )
}
