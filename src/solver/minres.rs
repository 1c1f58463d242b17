//! Preconditioned MINRES (Paige & Saunders) for symmetric, possibly indefinite operators such
//! as the spline kernels' S. The preconditioner must be symmetric positive definite.
//!
//! The recurrence monitors the residual in the M^-1 norm; the weighted true residual is
//! checked at the end, and the iteration restarts from it with a tighter inner tolerance
//! when the two disagree.

use super::blas::{axpy, for_each};
use super::columns::solve_nonzero;
use super::monitor::Monitor;
use super::tracker::Tracker;
use super::{LinearSystem, SolveStats, SolverOptions, StopReason, Workspace};
use crate::error::Result;
use crate::precond::Preconditioner;

/// Solves `sys` by preconditioned MINRES from the initial guess in `x` (overwritten).
///
/// Only the columns with b != 0 are iterated on; the others get x = 0, the exact answer.
pub fn minres(
    sys: &LinearSystem<'_>,
    pc: &dyn Preconditioner,
    x: &mut [f64],
    opts: &SolverOptions,
    ws: &mut Workspace,
    monitor: Option<Monitor<'_>>,
) -> Result<SolveStats> {
    solve_nonzero(on_columns, sys, pc, x, opts, ws, monitor)
}

/// [`minres`] on every column of `sys`.
fn on_columns(
    sys: &LinearSystem<'_>,
    pc: &dyn Preconditioner,
    x: &mut [f64],
    opts: &SolverOptions,
    ws: &mut Workspace,
    monitor: Option<Monitor<'_>>,
) -> Result<SolveStats> {
    let (n, k) = (sys.op.nrows(), sys.ncols);
    ws.ensure(n, k, 7, 0);
    let par = ws.par;
    let mut t = Tracker::new("minres", pc, sys, x, opts, &mut ws.reducer, par, monitor)?;
    let red = &mut ws.reducer;
    let mut b7 = ws.blocks[..7].iter_mut();
    let mut take = || std::mem::take(b7.next().unwrap());
    let (mut r1, mut r2, mut y, mut v, mut wv, mut w1, mut w2) =
        (take(), take(), take(), take(), take(), take(), take());
    let result = (|| {
        let z = |k| vec![0.0; k];
        let (mut beta1, mut beta, mut oldb, mut dbar, mut epsln) = (z(k), z(k), z(k), z(k), z(k));
        let (mut phibar, mut cs, mut sn, mut coef, mut alfa) = (z(k), z(k), z(k), z(k), z(k));
        let (mut delta, mut oldeps) = (z(k), z(k));
        let mut norms = z(k);
        // Weighted norm of the residual each cycle starts from: phibar / beta1 is relative to
        // it, not to b, once the iteration has restarted (or was warm-started).
        let mut rnorm0 = z(k);
        // Inner tolerance factor: tightened when the recurrence claims more than is true.
        let mut factor = 1.0;
        let mut done = match t.start(x, &mut r1, red, &mut norms) {
            Ok(done) => done,
            Err(reason) => return reason,
        };
        loop {
            if done {
                if let Some(reason) = t.confirm(x, &mut r1, red) {
                    return reason;
                }
                factor *= 0.1;
            }
            // (Re)start from r1 = b - A x.
            red.norm(&r1, sys.weights, &mut rnorm0);
            r2.copy_from_slice(&r1);
            t.precond(pc, &r1, &mut y);
            red.dot(&r1, &y, None, &mut beta1);
            for c in 0..k {
                if t.active[c] && !(beta1[c] > 0.0) {
                    return if beta1[c].is_nan() {
                        StopReason::NonFinite
                    } else {
                        StopReason::IndefinitePreconditioner
                    };
                }
                beta1[c] = if t.active[c] { beta1[c].sqrt() } else { 0.0 };
                beta[c] = beta1[c];
                oldb[c] = 0.0;
                dbar[c] = 0.0;
                epsln[c] = 0.0;
                phibar[c] = beta1[c];
                cs[c] = -1.0;
                sn[c] = 0.0;
            }
            wv.fill(0.0);
            w2.fill(0.0);
            let mut first = true;
            loop {
                if !t.next_iteration() {
                    t.check_true(x, &mut r1, red);
                    return StopReason::MaxIterations;
                }
                for c in 0..k {
                    coef[c] = if t.active[c] { 1.0 / beta[c] } else { 0.0 };
                }
                for_each(par, &mut v, k, |i, c, e| *e = coef[c] * y[i]);
                t.apply(&v, &mut y);
                if !first {
                    for c in 0..k {
                        coef[c] = if t.active[c] { -beta[c] / oldb[c] } else { 0.0 };
                    }
                    axpy(par, &coef, &r1, &mut y, k);
                }
                first = false;
                red.dot(&v, &y, None, &mut alfa);
                for c in 0..k {
                    coef[c] = if t.active[c] { -alfa[c] / beta[c] } else { 0.0 };
                }
                axpy(par, &coef, &r2, &mut y, k);
                // r1 <- r2, r2 <- y; y's buffer is reused for M^-1 r2.
                std::mem::swap(&mut r1, &mut r2);
                std::mem::swap(&mut r2, &mut y);
                t.precond(pc, &r2, &mut y);
                oldb.copy_from_slice(&beta);
                red.dot(&r2, &y, None, &mut beta);
                for c in 0..k {
                    if !t.active[c] {
                        beta[c] = oldb[c];
                        coef[c] = 0.0;
                        delta[c] = 0.0;
                        oldeps[c] = 0.0;
                        continue;
                    }
                    if beta[c].is_nan() || alfa[c].is_nan() {
                        return StopReason::NonFinite;
                    }
                    if beta[c] < 0.0 {
                        return StopReason::IndefinitePreconditioner;
                    }
                    beta[c] = beta[c].sqrt();
                    oldeps[c] = epsln[c];
                    delta[c] = cs[c] * dbar[c] + sn[c] * alfa[c];
                    let gbar = sn[c] * dbar[c] - cs[c] * alfa[c];
                    epsln[c] = sn[c] * beta[c];
                    dbar[c] = -cs[c] * beta[c];
                    let gamma = gbar.hypot(beta[c]).max(f64::EPSILON);
                    cs[c] = gbar / gamma;
                    sn[c] = beta[c] / gamma;
                    let phi_c = cs[c] * phibar[c];
                    phibar[c] *= sn[c];
                    // coef carries 1/gamma; alfa is free now and carries phi.
                    coef[c] = 1.0 / gamma;
                    alfa[c] = phi_c;
                }
                // w1 <- w2, w2 <- w, w <- (v - oldeps w1 - delta w2) / gamma.
                std::mem::swap(&mut w1, &mut w2);
                std::mem::swap(&mut w2, &mut wv);
                for_each(par, &mut wv, k, |i, c, e| {
                    *e = coef[c] * (v[i] - oldeps[c] * w1[i] - delta[c] * w2[i])
                });
                for c in 0..k {
                    if !t.active[c] {
                        alfa[c] = 0.0;
                    }
                }
                axpy(par, &alfa, &wv, x, k);
                // phibar / beta1 estimates the residual relative to this cycle's starting
                // residual; map it onto the weighted norm's scale for the stopping test
                // (verified by the true residual).
                for c in 0..k {
                    norms[c] = if t.active[c] {
                        phibar[c] / beta1[c] * rnorm0[c] / factor
                    } else {
                        0.0
                    };
                    // Lanczos breakdown (beta = 0): the Krylov space is invariant.
                    if t.active[c] && beta[c] == 0.0 {
                        norms[c] = 0.0;
                    }
                }
                done = t.update(&norms);
                if let Some(reason) = t.record() {
                    return reason;
                }
                if done {
                    break;
                }
            }
        }
    })();
    for (slot, blk) in ws.blocks[..7].iter_mut().zip([r1, r2, y, v, wv, w1, w2]) {
        *slot = blk;
    }
    t.finish(result, x)
}
