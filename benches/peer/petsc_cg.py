#!/usr/bin/python3
"""Peer comparison for docs/benchmarks.md: PETSc's KSP CG on the same system as lmc-sph's.

Run it (not part of CI: it needs Debian's petsc4py and takes minutes at N = 1e6):

    apt-get install -y python3-petsc4py          # PETSc 3.18 + petsc4py (real), hypre
    lmc-sph bench --dim 2 --n 1e6 --threads 1,2 --export-peer /tmp/peer --json /tmp/bench.json
    PYTHONPATH=/usr/lib/petscdir/petsc3.18/x86_64-linux-gnu-real/lib/python3/dist-packages \\
        /usr/bin/python3 benches/peer/petsc_cg.py /tmp/peer

The PYTHONPATH is where `dpkg -L python3-petsc4py-real3.18` puts the package; it has to be the
system Python (/usr/bin/python3, with Debian's numpy), not a pyenv or venv one. Only numpy and
petsc4py are needed (no scipy: the Matrix Market file is parsed with numpy).

Reads a directory written by `lmc-sph bench --export-peer DIR` (one sub-directory per case; the
files are described in benches/peer/scipy_cg.py) and solves S x = b, b_i = m_i rho_i v_i,
column by column (columns with v = 0 are skipped, as lmc-sph and scipy_cg.py do), from the
same warm start, with PETSc KSP CG on one process (PETSc's sequential AIJ matrix) and the
preconditioners

  - ICC(0) and ICC(1) (`-pc_factor_levels 1`), PETSc's defaults otherwise (natural ordering,
    i.e. the exported Morton order; positive-definite shift),
  - Jacobi,
  - GAMG (smoothed aggregation, PETSc's defaults),
  - hypre BoomerAMG (PETSc's defaults), if this PETSc build has hypre (Debian's has),

stopping on the same criterion as lmc-sph's CG and scipy_cg.py: the true weighted residual
||v - A x||_2 / ||v||_2 <= rtol with A x = (S x)_i / (m_i rho_i). The KSP's convergence test
is a custom one: while the CG recurrence's (unpreconditioned) ||r|| is above tol * ||b|| it
continues; once it is below, the true weighted residual is computed from the current x (one
product with S, counted in the solve time, as lmc-sph's confirmation is); if that misses,
tol is tightened by the factor missed (times 0.5, as scipy_cg.py does) and CG goes on without
a restart. The final true residual is measured again after the solve.

Timing: `setup` = KSPSetUp (the preconditioner's build: the factorisation, the AMG
hierarchy); the matrix's assembly into PETSc is not counted (lmc-sph's S is built before its
preconditioner, and its time is not in its figures either). `solve` = KSPSolve; ours, CG's
own time from `ours.json` (`cg_seconds`: its confirming product included, the right-hand side
and the bench's final check by the neighbour lists not, as KSPSolve holds neither). Each
preconditioner is set up and solved from scratch `--repeat` times (default 3 for ICC(1), the
comparison's subject, 1 for the others, which run for tens of seconds) and the fastest run
(setup + solve) is reported, as lmc-sph's bench reports the fastest of its runs. A solve still
running after `--time-limit` seconds is stopped: its row gives lower bounds (`>`).

For ICC(1) one more, untimed, solve records the true weighted residual after every iteration
(`--no-trace` skips it), so the first iteration that meets rtol is known independently of the
stopping test, and PETSc's event log gives the time of one MatMult and one MatSolve (both
triangular sweeps) on this system.

Usage:
    petsc_cg.py DIR [--rtol 1e-10] [--time-limit 120] [--repeat 3] [--pc icc1,icc0,...]
                    [--out benches/peer/petsc_results.md]
"""

import argparse
import json
import os
import sys
import time

import numpy as np

try:
    import petsc4py
except ImportError:  # pragma: no cover
    sys.exit("petsc4py not found: run with /usr/bin/python3 and PYTHONPATH set to the "
             "dist-packages folder of `dpkg -L python3-petsc4py-real3.18` (see the top of this file)")

petsc4py.init([sys.argv[0]])
from petsc4py import PETSc  # noqa: E402


def read_mtx(path):
    """A `coordinate real general` Matrix Market file (as lmc-sph writes it) into CSR arrays
    (indptr, indices, data), duplicates summed."""
    with open(path, "rb") as f:
        header = f.readline().decode().lower().split()
        if header[:4] != ["%%matrixmarket", "matrix", "coordinate", "real"]:
            sys.exit(f"{path}: unsupported header {header}")
        symmetric = header[4] == "symmetric"
        line = f.readline()
        while line.startswith(b"%"):
            line = f.readline()
        nrows, ncols, nnz = (int(t) for t in line.split())
        flat = np.fromstring(f.read().decode(), sep=" ")
        if flat.size != 3 * nnz:
            sys.exit(f"{path}: expected {nnz} entries")
    ij = flat.reshape(nnz, 3)
    rows = ij[:, 0].astype(np.int64) - 1
    cols = ij[:, 1].astype(np.int64) - 1
    vals = ij[:, 2].copy()
    if symmetric:
        off = rows != cols
        rows, cols, vals = (
            np.concatenate([rows, cols[off]]),
            np.concatenate([cols, rows[off]]),
            np.concatenate([vals, vals[off]]),
        )
    order = np.lexsort((cols, rows))
    rows, cols, vals = rows[order], cols[order], vals[order]
    indptr = np.zeros(nrows + 1, dtype=np.int64)
    np.add.at(indptr, rows + 1, 1)
    indptr = np.cumsum(indptr)
    assert nrows == ncols
    return nrows, indptr, cols, vals


def load(case_dir):
    n, indptr, indices, data = read_mtx(os.path.join(case_dir, "S.mtx"))
    with open(os.path.join(case_dir, "particles.csv")) as f:
        header = f.readline().strip().split(",")
        body = f.read().replace(",", " ")
    table = np.fromstring(body, sep=" ").reshape(-1, len(header))
    col = lambda name: table[:, header.index(name)]
    axes = [a for a in ("x", "y", "z") if "v" + a in header]
    v = np.stack([col("v" + a) for a in axes], axis=1)
    x0 = np.stack([col("x0_" + a) for a in axes], axis=1)
    with open(os.path.join(case_dir, "ours.json")) as f:
        ours = json.load(f)
    return n, (indptr, indices, data), col("mass"), col("rho"), v, x0, ours


def petsc_matrix(n, csr):
    indptr, indices, data = csr
    it = PETSc.IntType
    a = PETSc.Mat().createAIJ(
        size=(n, n),
        csr=(indptr.astype(it), indices.astype(it), data),
        comm=PETSc.COMM_SELF,
    )
    a.assemble()
    a.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    a.setOption(PETSc.Mat.Option.SPD, True)
    return a


def asymmetry(n, csr):
    """max |S_ij - S_ji| / max |S_ij| (the ICC factorisations read the upper triangle only)."""
    indptr, indices, data = csr
    rows = np.repeat(np.arange(n), np.diff(indptr))
    key = rows * n + indices
    tkey = indices * n + rows
    order = np.argsort(key)
    pos = np.searchsorted(key[order], tkey)
    pos = np.minimum(pos, len(key) - 1)
    found = key[order][pos] == tkey
    diff = np.where(found, np.abs(data - data[order][pos]), np.abs(data))
    return diff.max() / np.abs(data).max()


PCS = {
    "icc1": ("ICC(1)", lambda pc: (pc.setType("icc"), pc.setFactorLevels(1))),
    "icc0": ("ICC(0)", lambda pc: (pc.setType("icc"), pc.setFactorLevels(0))),
    "jacobi": ("Jacobi", lambda pc: pc.setType("jacobi")),
    "gamg": ("GAMG", lambda pc: pc.setType("gamg")),
    "boomeramg": ("hypre BoomerAMG", lambda pc: (pc.setType("hypre"), pc.setHYPREType("boomeramg"))),
}


def has_hypre():
    try:
        pc = PETSc.PC().create(comm=PETSc.COMM_SELF)
        pc.setType("hypre")
        pc.destroy()
        return True
    except PETSc.Error:
        return False


class System:
    """S, and per column b, v, x0 as PETSc vectors; the true weighted residual."""

    def __init__(self, a, m, rho, v, x0):
        self.a = a
        self.w = a.createVecLeft()
        self.w.setArray(1.0 / (m * rho))
        self.cols = []
        for c in range(v.shape[1]):
            if not np.any(v[:, c]):
                continue
            b = a.createVecLeft()
            b.setArray(m * rho * v[:, c])
            self.cols.append((c, b, float(np.linalg.norm(v[:, c])), x0[:, c].copy()))
        self.tmp = a.createVecLeft()

    def true_residual(self, b, vnorm, x):
        self.a.mult(x, self.tmp)  # tmp = S x
        self.tmp.aypx(-1.0, b)  # tmp = b - S x
        self.tmp.pointwiseMult(self.tmp, self.w)  # W (b - S x) = v - A x
        return self.tmp.norm() / vnorm


def make_ksp(a, key):
    ksp = PETSc.KSP().create(comm=PETSc.COMM_SELF)
    ksp.setOperators(a)
    ksp.setType("cg")
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    ksp.setInitialGuessNonzero(True)
    ksp.setTolerances(rtol=0.0, atol=0.0, max_it=100000)
    PCS[key][1](ksp.getPC())
    return ksp


def run(sysm, key, rtol, limit, trace=False):
    """One build and solve of every non-zero column; returns setup s, solve s, iterations (the
    most over the columns), worst final true residual, stopped by the time limit, and per
    column the true residual after each iteration when `trace`."""
    ksp = make_ksp(sysm.a, key)
    t = time.perf_counter()
    ksp.setUp()
    setup = time.perf_counter() - t
    solve_s, iters, worst, stopped, traces = 0.0, 0, 0.0, False, []
    x = sysm.a.createVecRight()
    for _c, b, vnorm, x0 in sysm.cols:
        bnorm = b.norm()
        state = {"tol": rtol, "start": None, "cut": False, "hist": []}

        def converged(ksp, its, rnorm):
            if trace:
                state["hist"].append(sysm.true_residual(b, vnorm, ksp.buildSolution()))
            if time.perf_counter() - state["start"] > limit:
                state["cut"] = True
                return PETSc.KSP.ConvergedReason.DIVERGED_ITS
            if rnorm > state["tol"] * bnorm:
                return PETSc.KSP.ConvergedReason.ITERATING
            res = sysm.true_residual(b, vnorm, ksp.buildSolution())
            if res <= rtol:
                return PETSc.KSP.ConvergedReason.CONVERGED_RTOL
            state["tol"] = max(state["tol"] * 0.5 * rtol / res, 1e-16)
            return PETSc.KSP.ConvergedReason.ITERATING

        ksp.setConvergenceTest(converged)
        x.setArray(x0)
        state["start"] = time.perf_counter()
        ksp.solve(b, x)
        solve_s += time.perf_counter() - state["start"]
        stopped = stopped or state["cut"]
        iters = max(iters, ksp.getIterationNumber())
        worst = max(worst, sysm.true_residual(b, vnorm, x))
        traces.append(state["hist"])
    info = {}
    if key.startswith("icc"):
        f = ksp.getPC().getFactorMatrix().getInfo()
        info["factor_nnz"] = f["nz_used"]
    ksp.destroy()
    return setup, solve_s, iters, worst, stopped, traces, info


def event_seconds(names):
    """Seconds and calls of PETSc events (from the log started at the beginning)."""
    out = {}
    for name in names:
        try:
            ev = PETSc.Log.Event(name)
            perf = ev.getPerfInfo()
            out[name] = (perf["time"], perf["count"])
        except Exception:  # pragma: no cover - older petsc4py without getPerfInfo
            pass
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", help="directory written by lmc-sph bench --export-peer")
    ap.add_argument("--rtol", type=float, default=1e-10)
    ap.add_argument("--time-limit", type=float, default=120.0,
                    help="stop a solve after this many seconds (the row then gives lower bounds)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of ICC(1); the fastest is reported")
    ap.add_argument("--pc", default="icc1,icc0,jacobi,gamg,boomeramg",
                    help="comma-separated, of " + ", ".join(PCS))
    ap.add_argument("--no-trace", action="store_true", help="skip ICC(1)'s per-iteration trace")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "petsc_results.md"))
    args = ap.parse_args()

    keys = [k.strip() for k in args.pc.split(",") if k.strip()]
    for k in keys:
        if k not in PCS:
            sys.exit(f"unknown --pc {k}: one of {', '.join(PCS)}")
    hypre = has_hypre()
    if not hypre and "boomeramg" in keys:
        print("this PETSc has no hypre: BoomerAMG skipped", file=sys.stderr)
        keys.remove("boomeramg")
    cases = sorted(
        (d for d in os.listdir(args.dir) if os.path.exists(os.path.join(args.dir, d, "S.mtx"))),
        key=lambda d: int(json.load(open(os.path.join(args.dir, d, "ours.json")))["n"]),
    )
    if not cases:
        sys.exit(f"no S.mtx under {args.dir}")
    PETSc.Log.begin()
    version = "%d.%d.%d" % PETSc.Sys.getVersion()
    lines = [
        "### PETSc KSP CG on the same system (issue 26, target 4)",
        "",
        f"`benches/peer/petsc_cg.py` (PETSc {version}, petsc4py {petsc4py.__version__}, numpy "
        f"{np.__version__}; one process, sequential AIJ; hypre {'yes' if hypre else 'not in this build'}), "
        "on the systems exported by `lmc-sph bench --export-peer`: the measured step's S, "
        "b = m ρ v, the same warm start, stopped on the same true weighted residual "
        f"||v − A x||₂/||v||₂ ≤ {args.rtol:g} (checked whenever CG's recurrence ||r||/||b|| "
        "reaches the tolerance; tightened and continued if it misses). `setup` = KSPSetUp "
        f"(factorisation / AMG hierarchy), fastest of {args.repeat} runs for ICC(1), one run "
        f"for the others; a solve running past {args.time_limit:g} s is stopped (`>`). "
        "`ms / iter` = solve s / iterations. Ours: `solve` is CG's own time (its "
        "confirming product included), like KSPSolve's; the bench's `solve` column also holds "
        "the right-hand side and the final check by the neighbour lists.",
        "",
        "| case | solver | setup s | solve s | iters | ms / iter | res | time to solution s "
        "| / ours (1 thr) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    notes = []
    for d in cases:
        t = time.perf_counter()
        n, csr, m, rho, v, x0, ours = load(os.path.join(args.dir, d))
        asym = asymmetry(n, csr)
        a = petsc_matrix(n, csr)
        sysm = System(a, m, rho, v, x0)
        print(f"{d}: loaded n = {n}, nnz = {len(csr[2])} in {time.perf_counter() - t:.1f} s; "
              f"asymmetry {asym:.1e}", flush=True)
        label = ours["label"]
        runs = sorted(ours["runs"], key=lambda r: r["threads"])
        for r in runs:
            # CG's own time, like KSPSolve's (the bench's solve also times the right-hand side
            # and the final check by the neighbour lists); older exports lack it.
            r["solve_seconds"] = r.get("cg_seconds") or r["solve_seconds"]
        tot = lambda r: r["precond_seconds"] + r["solve_seconds"]
        one = tot(runs[0])
        for r in runs:
            lines.append(
                f"| {label} | lmc-sph CG + {r.get('precond', 'ic0')} ({r['threads']} thr) "
                f"| {r['precond_seconds']:.3f} | {r['solve_seconds']:.3f} | {r['iterations']} "
                f"| {1e3 * r['solve_seconds'] / max(r['iterations'], 1):.1f} "
                f"| {r['true_residual']:.1e} | {tot(r):.3f} | {tot(r) / one:.2f} |"
            )
        results = {}
        for key in keys:
            name = PCS[key][0]
            reps = args.repeat if key == "icc1" else 1
            best = None
            for _ in range(reps):
                out = run(sysm, key, args.rtol, args.time_limit)
                if best is None or out[0] + out[1] < best[0] + best[1]:
                    best = out
                print(f"  {name}: setup {out[0]:.3f} s, solve {out[1]:.3f} s, {out[2]} iterations, "
                      f"res {out[3]:.1e}{' (stopped)' if out[4] else ''}", flush=True)
            setup, solve_s, iters, worst, stopped, _, info = best
            results[key] = best
            gt = "> " if stopped else ""
            total = setup + solve_s
            lines.append(
                f"| {label} | PETSc CG + {name}{' (stopped by the time limit)' if stopped else ''} "
                f"| {setup:.3f} | {gt}{solve_s:.3f} | {gt}{iters} "
                f"| {1e3 * solve_s / max(iters, 1):.1f} | {worst:.1e} | {gt}{total:.3f} "
                f"| {gt}{total / one:.2f} |"
            )
            if "factor_nnz" in info:
                notes.append(f"- {label}: PETSc {name} factor: {info['factor_nnz']:.0f} stored entries "
                             f"({info['factor_nnz'] / n:.1f} a row)")
        if "icc1" in keys and not args.no_trace:
            before = event_seconds(["MatMult", "MatSolve"])
            _, _, iters, _, _, traces, _ = run(sysm, "icc1", args.rtol, args.time_limit, trace=True)
            after = event_seconds(["MatMult", "MatSolve"])
            for hist in traces:
                first = next((i for i, r in enumerate(hist) if r <= args.rtol), None)
                notes.append(
                    f"- {label}: PETSc ICC(1), true weighted residual after each iteration: "
                    + ", ".join(f"{r:.1e}" for r in hist)
                    + f" (first ≤ {args.rtol:g} at iteration {first}; it stopped at {iters})"
                )
            for ev in ("MatMult", "MatSolve"):
                if ev in before and ev in after:
                    sec = after[ev][0] - before[ev][0]
                    calls = after[ev][1] - before[ev][1]
                    if calls:
                        notes.append(f"- {label}: PETSc {ev} (ICC(1) traced run): "
                                     f"{1e3 * sec / calls:.1f} ms a call ({calls:.0f} calls)")
        if "icc1" in keys:
            mine = runs[0]
            setup, solve_s, iters, *_ = results["icc1"]
            ok_it = mine["iterations"] <= iters + 1
            ours_it = mine["solve_seconds"] / max(mine["iterations"], 1)
            theirs_it = solve_s / max(iters, 1)
            ok_per = ours_it <= theirs_it
            ok_tot = tot(mine) <= setup + solve_s
            verdict = lambda ok: "**met**" if ok else "**missed**"
            notes += [
                f"- {label}, target 4 (ours on 1 thread vs PETSc CG + ICC(1)): iterations "
                f"{mine['iterations']} vs {iters} + 1 {verdict(ok_it)}; time per iteration "
                f"{1e3 * ours_it:.1f} vs {1e3 * theirs_it:.1f} ms {verdict(ok_per)}; time to "
                f"solution {tot(mine):.3f} vs {setup + solve_s:.3f} s "
                f"({tot(mine) / (setup + solve_s):.2f}×) {verdict(ok_tot)}",
            ]
        a.destroy()
        print(f"{d}: symmetric to {asym:.1e}", flush=True)
        notes.append(f"- {label}: S symmetric to {asym:.1e} (max |S_ij − S_ji| / max |S_ij|)")
    text = "\n".join(lines + [""] + notes) + "\n"
    with open(args.out, "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
