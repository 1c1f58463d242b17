//! Right-preconditioned BiCGSTAB (van der Vorst): a short recurrence for nonsymmetric A,
//! two applications per iteration, residual monitored in the weighted norm.

use super::blas::{axpy, for_each};
use super::columns::solve_nonzero;
use super::monitor::Monitor;
use super::tracker::Tracker;
use super::{LinearSystem, SolveStats, SolverOptions, StopReason, Workspace};
use crate::error::Result;
use crate::precond::Preconditioner;

/// Solves `sys` by BiCGSTAB from the initial guess in `x` (overwritten).
///
/// Only the columns with b != 0 are iterated on; the others get x = 0, the exact answer.
pub fn bicgstab(
    sys: &LinearSystem<'_>,
    pc: &dyn Preconditioner,
    x: &mut [f64],
    opts: &SolverOptions,
    ws: &mut Workspace,
    monitor: Option<Monitor<'_>>,
) -> Result<SolveStats> {
    solve_nonzero(on_columns, sys, pc, x, opts, ws, monitor)
}

/// [`bicgstab`] on every column of `sys`.
fn on_columns(
    sys: &LinearSystem<'_>,
    pc: &dyn Preconditioner,
    x: &mut [f64],
    opts: &SolverOptions,
    ws: &mut Workspace,
    monitor: Option<Monitor<'_>>,
) -> Result<SolveStats> {
    let (n, k) = (sys.op.nrows(), sys.ncols);
    ws.ensure(n, k, 8, 0);
    let par = ws.par;
    let w = sys.weights;
    let mut t = Tracker::new("bicgstab", pc, sys, x, opts, &mut ws.reducer, par, monitor)?;
    let [r, rhat, p, v, s, tt, phat, shat] = &mut ws.blocks[..8] else {
        unreachable!()
    };
    let red = &mut ws.reducer;
    let z = |k| vec![0.0; k];
    let (mut rho, mut rho_new, mut alpha, mut omega) = (z(k), z(k), z(k), z(k));
    let (mut coef, mut coef2, mut d1, mut d2, mut norms) = (z(k), z(k), z(k), z(k), z(k));
    let mut half = vec![false; k];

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
        // (Re)start: shadow residual = r, p = v = 0.
        rhat.copy_from_slice(r);
        p.fill(0.0);
        v.fill(0.0);
        rho.fill(1.0);
        alpha.fill(1.0);
        omega.fill(1.0);
        loop {
            if !t.next_iteration() {
                t.check_true(x, r, red);
                return t.finish(StopReason::MaxIterations, x);
            }
            red.dot(rhat, r, w, &mut rho_new);
            red.norm(rhat, w, &mut d1);
            for c in 0..k {
                if !t.active[c] {
                    coef[c] = 0.0;
                    coef2[c] = 0.0;
                    continue;
                }
                if rho_new[c].is_nan() {
                    return t.finish(StopReason::NonFinite, x);
                }
                if rho_new[c].abs() <= f64::EPSILON * f64::EPSILON * d1[c] * norms[c] {
                    t.check_true(x, r, red);
                    return t.finish(StopReason::Breakdown, x);
                }
                coef[c] = (rho_new[c] / rho[c]) * (alpha[c] / omega[c]);
                coef2[c] = omega[c];
                rho[c] = rho_new[c];
            }
            // p = r + beta (p - omega v)
            for_each(par, p, k, |i, c, e| {
                *e = r[i] + coef[c] * (*e - coef2[c] * v[i])
            });
            t.precond(pc, p, phat);
            t.apply(phat, v);
            red.dot(rhat, v, w, &mut d1);
            for c in 0..k {
                if !t.active[c] {
                    alpha[c] = 0.0;
                    continue;
                }
                if d1[c] == 0.0 || !d1[c].is_finite() {
                    t.check_true(x, r, red);
                    return t.finish(StopReason::Breakdown, x);
                }
                alpha[c] = rho[c] / d1[c];
            }
            // s = r - alpha v
            for_each(par, s, k, |i, c, e| *e = r[i] - alpha[c] * v[i]);
            red.norm(s, w, &mut d2);
            // x += alpha phat; columns converged at this half step stop here.
            axpy(par, &alpha, phat, x, k);
            for c in 0..k {
                half[c] = t.active[c] && d2[c] <= t.target[c];
            }
            t.precond(pc, s, shat);
            t.apply(shat, tt);
            red.dot(tt, s, w, &mut d1);
            red.dot(tt, tt, w, &mut coef2);
            for c in 0..k {
                if !t.active[c] || half[c] {
                    omega[c] = 0.0;
                    continue;
                }
                if coef2[c] == 0.0 || !coef2[c].is_finite() {
                    t.check_true(x, r, red);
                    return t.finish(StopReason::Breakdown, x);
                }
                omega[c] = d1[c] / coef2[c];
            }
            axpy(par, &omega, shat, x, k);
            // r = s - omega t
            for_each(par, r, k, |i, c, e| *e = s[i] - omega[c] * tt[i]);
            red.norm(r, w, &mut norms);
            done = t.update(&norms);
            if let Some(reason) = t.record() {
                return t.finish(reason, x);
            }
            if done {
                break;
            }
            for c in 0..k {
                if t.active[c] && omega[c] == 0.0 {
                    t.check_true(x, r, red);
                    return t.finish(StopReason::Breakdown, x);
                }
            }
        }
    }
}
