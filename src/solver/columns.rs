//! Solving only the columns whose right-hand side is not zero.
//!
//! A column with b = 0 has the exact answer x = 0 (the operator is nonsingular), so no method
//! needs to iterate on it; yet carried through a block solve it costs every vector operation
//! of every iteration (the shear flow's v_x = 0 is one column of two in 2D, two of three in
//! 3D). Each method therefore packs the columns with b != 0 into a block of their own at
//! entry, solves that block, and unpacks x with zeros in the other columns. Every operator,
//! preconditioner and reduction acts on each column alone, so the packed solve does on its
//! columns what the full one would; the statistics are the same (a zero column's residual
//! counts as 0), and the monitor sees every column, the zero ones at 0.

use super::blas::{all_finite, gather_cols, scatter_cols};
use super::monitor::{Control, Monitor, Progress};
use super::{LinearSystem, SolveStats, SolverOptions, Workspace};
use crate::error::{Error, Result};
use crate::precond::Preconditioner;

/// A method's solve on every column of a block (the methods' own signature).
pub(crate) type Method = fn(
    &LinearSystem<'_>,
    &dyn Preconditioner,
    &mut [f64],
    &SolverOptions,
    &mut Workspace,
    Option<Monitor<'_>>,
) -> Result<SolveStats>;

/// Runs `method` on the columns of `sys` with b != 0 only (all of them when every column, or
/// none, has b != 0, or when the input's shape is wrong and the method will say so).
///
/// In a distributed solve a column is zero only when it is zero on every process: the test
/// is completed by the workspace's reduction (one collective call, on every process alike).
pub(crate) fn solve_nonzero(
    method: Method,
    sys: &LinearSystem<'_>,
    pc: &dyn Preconditioner,
    x: &mut [f64],
    opts: &SolverOptions,
    ws: &mut Workspace,
    monitor: Option<Monitor<'_>>,
) -> Result<SolveStats> {
    let (n, k) = (sys.op.nrows(), sys.ncols);
    // A wrong shape or a non-finite guess: the method reports it on the full input.
    if k < 2 || n == 0 || sys.b.len() != n * k || x.len() != n * k || !all_finite(x) {
        return method(sys, pc, x, opts, ws, monitor);
    }
    // Per column: 1 where some entry of b is not zero, summed over processes.
    let mut nonzero = vec![0.0; k];
    for row in sys.b.chunks_exact(k) {
        for (flag, &v) in nonzero.iter_mut().zip(row) {
            if v != 0.0 {
                *flag = 1.0;
            }
        }
    }
    if let Some(g) = &ws.global {
        g.sum(&mut nonzero);
    }
    let cols: Vec<usize> = (0..k).filter(|&c| nonzero[c] != 0.0).collect();
    let ka = cols.len();
    if ka == k || ka == 0 {
        return method(sys, pc, x, opts, ws, monitor);
    }

    let par = ws.par;
    let [mut bp, mut xp] = std::mem::take(&mut ws.columns);
    for block in [&mut bp, &mut xp] {
        block.resize(n * ka, 0.0);
    }
    gather_cols(par, sys.b, k, &cols, &mut bp);
    gather_cols(par, x, k, &cols, &mut xp);
    let packed = LinearSystem {
        op: sys.op,
        b: &bp,
        ncols: ka,
        weights: sys.weights,
    };
    let result = match monitor {
        None => method(&packed, pc, &mut xp, opts, ws, None),
        Some(user) => {
            // The user's monitor sees all k columns: the packed ones in their places.
            let mut full = vec![0.0; k];
            let mut expand = |p: &Progress<'_>| -> Control {
                for (&c, &r) in cols.iter().zip(p.column_residuals) {
                    full[c] = r;
                }
                user(&Progress {
                    iteration: p.iteration,
                    residual: p.residual,
                    column_residuals: &full,
                })
            };
            method(&packed, pc, &mut xp, opts, ws, Some(&mut expand))
        }
    };
    // The answer (or the last iterate of a solve that failed), zero in the columns with
    // b = 0; x as it was when the input was refused.
    if !matches!(&result, Err(e) if !matches!(e, Error::Solver { .. })) {
        scatter_cols(par, &xp, &cols, x, k);
    }
    ws.columns = [bp, xp];
    result
}
