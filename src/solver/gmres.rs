//! Restarted GMRES(m), right-preconditioned: the minimised residual is the true residual of
//! the operator (in the weighted norm ||W r|| when weights are given, by running Arnoldi in
//! the W^2 inner product). Modified Gram-Schmidt, Givens rotations, happy breakdown.

use super::blas::{axpy, for_each};
use super::columns::solve_nonzero;
use super::monitor::Monitor;
use super::tracker::Tracker;
use super::{LinearSystem, SolveStats, SolverOptions, StopReason, Workspace};
use crate::error::Result;
use crate::precond::Preconditioner;

/// Solves `sys` by GMRES(`opts.restart`) from the initial guess in `x` (overwritten).
///
/// Only the columns with b != 0 are iterated on; the others get x = 0, the exact answer.
pub fn gmres(
    sys: &LinearSystem<'_>,
    pc: &dyn Preconditioner,
    x: &mut [f64],
    opts: &SolverOptions,
    ws: &mut Workspace,
    monitor: Option<Monitor<'_>>,
) -> Result<SolveStats> {
    solve_nonzero(on_columns, sys, pc, x, opts, ws, monitor)
}

/// [`gmres`] on every column of `sys`.
fn on_columns(
    sys: &LinearSystem<'_>,
    pc: &dyn Preconditioner,
    x: &mut [f64],
    opts: &SolverOptions,
    ws: &mut Workspace,
    monitor: Option<Monitor<'_>>,
) -> Result<SolveStats> {
    let (n, k) = (sys.op.nrows(), sys.ncols);
    let m = opts.restart.min(n.max(1));
    ws.ensure(n, k, 2, m + 1);
    let par = ws.par;
    let w = sys.weights;
    let mut t = Tracker::new("gmres", pc, sys, x, opts, &mut ws.reducer, par, monitor)?;
    let [r, tmp] = &mut ws.blocks[..2] else {
        unreachable!()
    };
    let basis = &mut ws.basis;
    let red = &mut ws.reducer;
    // Per column: Hessenberg (column-major, (m+1) x m), rotations, rhs g, solution y.
    let mut hess = vec![0.0; k * (m + 1) * m];
    let mut cs = vec![0.0; k * m];
    let mut sn = vec![0.0; k * m];
    let mut g = vec![0.0; k * (m + 1)];
    let mut y = vec![0.0; k * m];
    let mut len = vec![0usize; k];
    let mut in_cycle = vec![false; k];
    let mut hcol = vec![0.0; k];
    let mut coef = vec![0.0; k];
    let mut norms = vec![0.0; k];
    let hidx = |c: usize, i: usize, j: usize| c * (m + 1) * m + j * (m + 1) + i;

    let mut done = match t.start(x, r, red, &mut norms) {
        Ok(done) => done,
        Err(reason) => return t.finish(reason, x),
    };
    loop {
        if done {
            if let Some(reason) = t.confirm(x, r, red) {
                return t.finish(reason, x);
            }
            red.norm(r, w, &mut norms);
        }
        // Start a cycle from r (the true residual): V_0 = r / beta.
        for c in 0..k {
            in_cycle[c] = t.active[c];
            len[c] = 0;
            g[c * (m + 1)..(c + 1) * (m + 1)].fill(0.0);
            g[c * (m + 1)] = norms[c];
            coef[c] = if in_cycle[c] { 1.0 / norms[c] } else { 0.0 };
        }
        let v0 = &mut basis[0];
        for_each(par, v0, k, |i, c, v| *v = coef[c] * r[i]);
        let mut j = 0;
        let mut failure = None;
        while j < m && in_cycle.iter().any(|&a| a) {
            if !t.next_iteration() {
                failure = Some(StopReason::MaxIterations);
                break;
            }
            // w = A M^-1 V_j, into V_{j+1}.
            let (head, tail) = basis.split_at_mut(j + 1);
            let wv = &mut tail[0];
            t.precond(pc, &head[j], tmp);
            t.apply(tmp, wv);
            for (i, vi) in head.iter().enumerate() {
                red.dot(vi, wv, w, &mut hcol);
                for c in 0..k {
                    hess[hidx(c, i, j)] = if in_cycle[c] { hcol[c] } else { 0.0 };
                    coef[c] = -hess[hidx(c, i, j)];
                }
                axpy(par, &coef, vi, wv, k);
            }
            red.norm(wv, w, &mut hcol);
            for c in 0..k {
                coef[c] = 0.0;
                if !in_cycle[c] {
                    continue;
                }
                let hn = hcol[c];
                hess[hidx(c, j + 1, j)] = hn;
                // Apply the earlier rotations, then make a new one.
                for i in 0..j {
                    let (a, b) = (hess[hidx(c, i, j)], hess[hidx(c, i + 1, j)]);
                    let (ci, si) = (cs[c * m + i], sn[c * m + i]);
                    hess[hidx(c, i, j)] = ci * a + si * b;
                    hess[hidx(c, i + 1, j)] = -si * a + ci * b;
                }
                let (a, b) = (hess[hidx(c, j, j)], hess[hidx(c, j + 1, j)]);
                let d = a.hypot(b);
                if !d.is_finite() {
                    failure = Some(StopReason::NonFinite);
                    continue;
                }
                if d == 0.0 {
                    failure = Some(StopReason::Breakdown);
                    continue;
                }
                let (cj, sj) = (a / d, b / d);
                cs[c * m + j] = cj;
                sn[c * m + j] = sj;
                hess[hidx(c, j, j)] = d;
                hess[hidx(c, j + 1, j)] = 0.0;
                let gj = g[c * (m + 1) + j];
                g[c * (m + 1) + j] = cj * gj;
                g[c * (m + 1) + j + 1] = -sj * gj;
                len[c] = j + 1;
                norms[c] = g[c * (m + 1) + j + 1].abs();
                // Happy breakdown: the Krylov space is invariant, the solution is exact.
                let happy = hn <= f64::EPSILON * d;
                if happy || norms[c] <= t.target[c] {
                    in_cycle[c] = false;
                    if happy {
                        norms[c] = 0.0;
                    }
                } else {
                    coef[c] = 1.0 / hn;
                }
            }
            for_each(par, wv, k, |_, c, v| *v *= coef[c]);
            t.update(&norms);
            if let Some(reason) = t.record() {
                failure = Some(reason);
            }
            j += 1;
            if failure.is_some() {
                break;
            }
        }
        // x += M^-1 V y, y from the triangular systems of each column.
        for c in 0..k {
            let l = len[c];
            for i in (0..l).rev() {
                let mut s = g[c * (m + 1) + i];
                for jj in i + 1..l {
                    s -= hess[hidx(c, i, jj)] * y[c * m + jj];
                }
                y[c * m + i] = s / hess[hidx(c, i, i)];
            }
        }
        tmp.fill(0.0);
        for i in 0..j {
            for c in 0..k {
                coef[c] = if i < len[c] { y[c * m + i] } else { 0.0 };
            }
            axpy(par, &coef, &basis[i], tmp, k);
        }
        let upd = &mut basis[m];
        // The last basis block is free once y is formed: use it for M^-1 (V y).
        t.precond(pc, tmp, upd);
        for_each(par, x, k, |i, _, v| *v += upd[i]);
        if let Some(reason) = failure {
            t.check_true(x, r, red);
            return t.finish(reason, x);
        }
        done = true;
    }
}
