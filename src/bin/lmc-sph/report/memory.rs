//! The memory each strategy and the whole step hold, counted from their arrays' lengths.

use serde::{Deserialize, Serialize};

use lmc_sph::precond::PrecondKind;

use super::cases::Case;

/// Memory held by one strategy (or the whole step), from the sizes of its data structures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MemoryRow {
    /// The case.
    pub case: Case,
    /// What holds it.
    pub what: String,
    /// Bytes.
    pub bytes: usize,
}

impl MemoryRow {
    /// Bytes per particle.
    pub fn per_particle(&self) -> f64 {
        self.bytes as f64 / self.case.n as f64
    }
}

/// Memory of each strategy and of the whole step, counted from the lengths of the arrays
/// each one holds (capacity = length here; allocator overhead and the kd-tree's stems
/// not counted; the kd-tree counted as its points and u32 items):
///
/// - particles: positions 8 D, mass 8, h 8, density 8 per particle;
/// - `on-the-fly`: particles + kd-tree (8 D + 4 per particle) + the operator's groups
///   (12 + 8 D per particle) and its m x buffer (8 D per particle, the D columns);
/// - `cached-neighbours`: particles + lists (8 per offset, 4 per nnz; the kd-tree is built
///   only for on-the-fly operators);
/// - `cached-weights`: its own CSR (8 per offset, 12 per nnz) only: an application needs
///   nothing else;
/// - `sprs-spmv`: 8 per offset, 16 per nnz;
/// - step peak: everything alive at once during the preconditioner build: the configuration
///   (particles, lists), the weights, the factor `pc` (named, with `factor_nnz` stored
///   entries: 8 per offset, 12 per entry (u32 column, f64 value), 16 per row for the order
///   and its inverse, 8 per row of scatter; with `in_place` the shift search's first attempt,
///   in place of A's values, was the factor, else 16 more per entry: A's values on the
///   pattern and a second attempt buffer), the CG workspace as the step's solve left it
///   (`workspace_bytes`: 4 blocks of N by the columns with b != 0, and b and x packed on
///   those; one column of the shear field's D) and the vectors v, x, b, weights. The weights
///   add only their values (8 per nnz) to the lists (they share their offsets and indices),
///   and the factor is built from them in place: no sprs copy.
pub fn memory_rows(
    case: Case,
    nnz: usize,
    weights_bytes: usize,
    pc: PrecondKind,
    factor_nnz: usize,
    in_place: bool,
    workspace_bytes: usize,
) -> Vec<MemoryRow> {
    let (n, d) = (case.n, case.dim);
    let particles = n * (8 * d + 24);
    let tree = n * (8 * d + 4);
    let lists = 8 * (n + 1) + 4 * nnz;
    let sprs = 8 * (n + 1) + 16 * nnz;
    let attempts = if in_place { 0 } else { 16 * factor_nnz };
    let factor = 8 * (n + 1) + 12 * factor_nnz + attempts + 24 * n;
    let workspace = workspace_bytes;
    let vectors = 3 * n * d * 8 + 8 * n;
    let step = format!("whole step (peak, {pc})");
    let rows = [
        (
            "on-the-fly",
            particles + tree + n * (12 + 8 * d) + 8 * d * n,
        ),
        // The kd-tree is built only for on-the-fly operators (`Configuration::search`).
        ("cached-neighbours", particles + lists),
        ("cached-weights", weights_bytes),
        ("sprs-spmv", sprs),
        (
            step.as_str(),
            particles + lists + 8 * nnz + factor + workspace + vectors,
        ),
    ];
    rows.into_iter()
        .map(|(what, bytes)| MemoryRow {
            case,
            what: what.to_string(),
            bytes,
        })
        .collect()
}
