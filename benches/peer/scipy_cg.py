#!/usr/bin/env python3
"""Peer comparison for docs/benchmarks.md: scipy's CG on the same system as lmc-sph's.

Reads a directory written by `lmc-sph bench --export-peer DIR` (one sub-directory per case):

    S.mtx          the symmetric form S = M W M of the measured step (Matrix Market)
    particles.csv  id, x, y, mass, h, rho, vx, vy, x0_x, x0_y  (v: fluid velocity,
                   x0: the warm start, the previous step's particle velocity)
    ours.json      lmc-sph's CG + ic0 or ic1 (the faster) on the same system, one run per
                   thread count: preconditioner, setup and solve seconds, iterations, true
                   residual

and solves S x = b, b_i = m_i rho_i v_i, column by column (columns with v = 0 are skipped:
their solution is 0, as lmc-sph's solver also sets), from the same warm start, with
scipy.sparse.linalg.cg and

  - no preconditioner,
  - pyamg smoothed aggregation (one V-cycle as preconditioner), if pyamg is installed,

stopping on the same relative residual measured the same way: ||v - A x||_2 / ||v||_2 with
A x = (S x)_i / (m_i rho_i). scipy stops on the unweighted ||b - S x|| / ||b||; after its stop
the true weighted residual is measured and, if it is above the tolerance, CG continues from
where it stopped with the tolerance tightened by the factor missed (the time of every attempt
counted), as lmc-sph's solver does.

Usage:
    python3 benches/peer/scipy_cg.py DIR [--rtol 1e-10] [--out benches/peer/results.md]
"""

import argparse
import csv
import json
import os
import sys
import time

import numpy as np
import scipy
import scipy.io
import scipy.sparse.linalg as spla

try:
    import pyamg
except ImportError:  # pragma: no cover
    pyamg = None


def load(case_dir):
    s = scipy.io.mmread(os.path.join(case_dir, "S.mtx")).tocsr()
    with open(os.path.join(case_dir, "particles.csv")) as f:
        rows = list(csv.DictReader(f))
    col = lambda name: np.array([float(r[name]) for r in rows])
    m, rho = col("mass"), col("rho")
    axes = [a for a in ("x", "y", "z") if "v" + a in rows[0]]
    v = np.stack([col("v" + a) for a in axes], axis=1)
    x0 = np.stack([col("x0_" + a) for a in axes], axis=1)
    with open(os.path.join(case_dir, "ours.json")) as f:
        ours = json.load(f)
    return s, m, rho, v, x0, ours


def true_residual(s, w, b, v, x):
    r = (b - s @ x) * w
    return np.linalg.norm(r) / np.linalg.norm(v)


class OutOfTime(Exception):
    pass


def solve(s, w, b, v, x0, rtol, m_pc, limit):
    """CG from x0 until ||v - A x|| / ||v|| <= rtol or `limit` seconds have passed; returns
    x, iterations, seconds, true residual, whether it was stopped by the time limit."""
    iters = 0
    x = x0.copy()
    tol = rtol
    total = 0.0
    start = time.perf_counter()
    last = [x]

    def count(xk):
        nonlocal iters
        iters += 1
        if time.perf_counter() - start > limit:
            last[0] = xk.copy()
            raise OutOfTime()

    for _attempt in range(4):
        t = time.perf_counter()
        try:
            x, info = spla.cg(s, b, x0=x, rtol=tol, atol=0.0, maxiter=20000, M=m_pc, callback=count)
        except OutOfTime:
            total += time.perf_counter() - t
            return last[0], iters, total, true_residual(s, w, b, v, last[0]), True
        total += time.perf_counter() - t
        res = true_residual(s, w, b, v, x)
        if res <= rtol or info != 0:
            break
        tol = max(tol * 0.5 * rtol / res, 1e-16)
    return x, iters, total, res, False


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", help="directory written by lmc-sph bench --export-peer")
    ap.add_argument("--rtol", type=float, default=1e-10)
    ap.add_argument("--time-limit", type=float, default=60.0,
                    help="stop a solve after this many seconds (the row then gives lower bounds)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results.md"))
    args = ap.parse_args()

    cases = sorted(
        (d for d in os.listdir(args.dir) if os.path.exists(os.path.join(args.dir, d, "S.mtx"))),
        key=lambda d: int(json.load(open(os.path.join(args.dir, d, "ours.json")))["n"]),
    )
    if not cases:
        sys.exit(f"no S.mtx under {args.dir}")
    lines = [
        "## 7. Peer comparison: scipy.sparse.linalg.cg on the same system",
        "",
        f"`benches/peer/scipy_cg.py` (scipy {scipy.__version__}, numpy {np.__version__}"
        + (f", pyamg {pyamg.__version__}" if pyamg else ", pyamg not installed")
        + f"), run separately on the systems exported by `lmc-sph bench --export-peer`: the "
        "measured step's S, b = m ρ v, the same warm start, the same tolerance "
        f"||v − A x||₂/||v||₂ ≤ {args.rtol:g} (measured after the solve, continued if missed). "
        "Both solve the one non-zero column (v_x = 0 in the shear flow; lmc-sph's solvers drop "
        "the columns with b = 0). scipy's sparse products and pyamg run on one thread. "
        f"A solve still running after {args.time_limit:g} s is stopped: its row gives lower "
        "bounds (`>`) and its true residual when stopped. "
        "`setup` = preconditioner build; the ratios are scipy's time to solution (setup + solve) "
        "over ours on 1 thread (like for like) and on the most threads measured.",
        "",
        "| case | solver | setup s | solve s | iters | res | time to solution s "
        "| / ours (1 thr) | / ours (most thr) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    verdicts = []
    for d in cases:
        s, m, rho, v, x0, ours = load(os.path.join(args.dir, d))
        w = 1.0 / (m * rho)
        label = ours["label"]
        runs = sorted(ours["runs"], key=lambda r: r["threads"])
        tot = lambda r: r["precond_seconds"] + r["solve_seconds"]
        one, most = tot(runs[0]), tot(runs[-1])
        for r in runs:
            lines.append(
                f"| {label} | lmc-sph CG + {r.get('precond', 'ic0')} ({r['threads']} thr) | {r['precond_seconds']:.3f} "
                f"| {r['solve_seconds']:.3f} | {r['iterations']} | {r['true_residual']:.1e} "
                f"| {tot(r):.3f} | {tot(r) / one:.2f} | {tot(r) / most:.2f} |"
            )
        best_scipy = float("inf")
        any_stopped = False
        variants = [("scipy CG, none", None)]
        if pyamg is not None:
            variants.append(("scipy CG + pyamg SA V-cycle", "amg"))
        for name, kind in variants:
            t = time.perf_counter()
            m_pc = None
            if kind == "amg":
                ml = pyamg.smoothed_aggregation_solver(s, symmetry="symmetric")
                m_pc = ml.aspreconditioner(cycle="V")
            setup = time.perf_counter() - t
            solve_s, iters, worst, stopped = 0.0, 0, 0.0, False
            for c in range(v.shape[1]):
                if not np.any(v[:, c]):
                    continue
                b = m * rho * v[:, c]
                _, it, sec, res, cut = solve(
                    s, w, b, v[:, c], x0[:, c], args.rtol, m_pc, args.time_limit
                )
                stopped = stopped or cut
                solve_s += sec
                iters = max(iters, it)
                worst = max(worst, res)
            total = setup + solve_s
            best_scipy = min(best_scipy, total)
            if stopped:
                any_stopped = True
            gt = "> " if stopped else ""
            lines.append(
                f"| {label} | {name}{' (stopped by the time limit)' if stopped else ''} "
                f"| {setup:.3f} | {gt}{solve_s:.3f} | {gt}{iters} | {worst:.1e} "
                f"| {gt}{total:.3f} | {gt}{total / one:.2f} | {gt}{total / most:.2f} |"
            )
            print(lines[-1], flush=True)
        r1, r2 = best_scipy / one, best_scipy / most
        verdicts.append(
            f"- {label}: scipy's fastest CG takes {r1:.2f}× our 1-thread time and {r2:.2f}× our "
            f"{runs[-1]['threads']}-thread time"
            + (" (at least: a scipy solve was stopped by the time limit)" if any_stopped else "")
            + " — target (ours ≥ 3× faster at N = 1e6) "
            + ("**met**" if r2 >= 3.0 else ("**not decided**" if any_stopped else "**missed**"))
            + (" (this N)" if ours["n"] != 1000000 else "")
        )
    lines += ["", "Target: our CG time to solution at least 3× faster than scipy's.", ""] + verdicts
    text = "\n".join(lines) + "\n"
    with open(args.out, "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
