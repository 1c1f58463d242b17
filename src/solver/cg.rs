//! Preconditioned conjugate gradients, one recurrence per column sharing every application.
//!
//! For the symmetric form S xdot = b with the residual weighted by W = (M D)^-1, the monitored
//! ||W r|| is exactly ||v - A xdot||. Non-positive curvature p.Sp <= 0 or r.M^-1 r <= 0 stops
//! the solve with its reason instead of producing garbage.

use super::blas::xpby;
use super::columns::solve_nonzero;
use super::monitor::Monitor;
use super::tracker::Tracker;
use super::{LinearSystem, SolveStats, SolverOptions, StopReason, Workspace};
use crate::error::Result;
use crate::precond::Preconditioner;

/// Solves `sys` by preconditioned CG from the initial guess in `x` (overwritten).
///
/// Only the columns with b != 0 are iterated on; the others get x = 0, the exact answer.
pub fn cg(
    sys: &LinearSystem<'_>,
    pc: &dyn Preconditioner,
    x: &mut [f64],
    opts: &SolverOptions,
    ws: &mut Workspace,
    monitor: Option<Monitor<'_>>,
) -> Result<SolveStats> {
    solve_nonzero(on_columns, sys, pc, x, opts, ws, monitor)
}

/// [`cg`] on every column of `sys`.
fn on_columns(
    sys: &LinearSystem<'_>,
    pc: &dyn Preconditioner,
    x: &mut [f64],
    opts: &SolverOptions,
    ws: &mut Workspace,
    monitor: Option<Monitor<'_>>,
) -> Result<SolveStats> {
    let (n, k) = (sys.op.nrows(), sys.ncols);
    ws.ensure(n, k, 4, 0);
    ws.ensure_packed();
    let par = ws.par;
    let mut t = Tracker::new("cg", pc, sys, x, opts, &mut ws.reducer, par, monitor)?;
    let [r, z, p, q] = &mut ws.blocks[..4] else {
        unreachable!()
    };
    let red = &mut ws.reducer;
    let packed = &mut ws.packed;
    let mut rho = vec![0.0; k];
    let mut rho_new = vec![0.0; k];
    let mut alpha = vec![0.0; k];
    let mut beta = vec![0.0; k];
    let mut pq = vec![0.0; k];
    let mut norms = vec![0.0; k];

    // Outer loop: restart from the fresh residual if the recurrence converged falsely.
    let mut done = match t.start(x, r, red, &mut norms) {
        Ok(done) => done,
        Err(reason) => return t.finish(reason, x),
    };
    loop {
        if done {
            if let Some(reason) = t.confirm(x, r, red) {
                return t.finish(reason, x);
            }
        }
        // (Re)start: z = M^-1 r, p = z.
        t.precond_active(pc, r, z, packed);
        red.dot(r, z, None, &mut rho);
        for c in 0..k {
            if t.active[c] && rho[c] <= 0.0 {
                let reason = if rho[c].is_nan() {
                    StopReason::NonFinite
                } else {
                    StopReason::IndefinitePreconditioner
                };
                return t.finish(reason, x);
            }
        }
        p.copy_from_slice(z);
        loop {
            if !t.next_iteration() {
                t.check_true(x, r, red);
                return t.finish(StopReason::MaxIterations, x);
            }
            t.apply_active(p, q, packed);
            red.dot(p, q, None, &mut pq);
            for c in 0..k {
                if t.active[c] {
                    if pq[c].is_nan() {
                        return t.finish(StopReason::NonFinite, x);
                    }
                    if pq[c] <= 0.0 {
                        t.check_true(x, r, red);
                        return t.finish(StopReason::IndefiniteOperator, x);
                    }
                    alpha[c] = rho[c] / pq[c];
                } else {
                    alpha[c] = 0.0;
                }
            }
            // x += alpha p, r -= alpha q and ||W r|| in one pass.
            red.step_and_norm(&alpha, p, q, x, r, sys.weights, &mut norms);
            done = t.update(&norms);
            if let Some(reason) = t.record() {
                return t.finish(reason, x);
            }
            if done {
                break;
            }
            t.precond_active(pc, r, z, packed);
            red.dot(r, z, None, &mut rho_new);
            for c in 0..k {
                if t.active[c] {
                    if !(rho_new[c] > 0.0) {
                        let reason = if rho_new[c].is_nan() {
                            StopReason::NonFinite
                        } else {
                            StopReason::IndefinitePreconditioner
                        };
                        return t.finish(reason, x);
                    }
                    beta[c] = rho_new[c] / rho[c];
                    rho[c] = rho_new[c];
                } else {
                    beta[c] = 0.0;
                }
            }
            xpby(par, z, &beta, p, k);
        }
    }
}
