"""Issue 27's speed check: a 2D configuration of 1e6 particles built and applied from Python
against the Rust bench's times for the same stages, on the same machine, one after the other.

The Rust side is `lmc-sph bench --dim 2 --n N --threads T --quick --json FILE` (run here
unless `--bench-json` names the JSON of a run already made): its configuration (perturbed
lattice, sheared to T = 1, Morton order, one time step on; the Gaussian at h = N^(-1/2)),
stage by stage. The Python side builds the same kind of configuration through `lmc_sph` and
times, best of a few:

- `Configuration(...)`: from numpy arrays (the positions copied into the Rust particles,
  checked, wrapped), the cell grid, the neighbour lists and the density, against the bench's
  `lists` + `density` (each timed alone);
- `config.operator("symmetric", "cached-weights")`: S stored as CSR, against `weights`;
- `op.matmat(X)` with X of shape (N, 2) (and `matvec` on one column), each strategy,
  against the bench's application of the same strategy and column count; Python's time
  includes taking the array and handing back a new one (rows `out=`: writing into an array
  given, as the bench writes into its own).

Prints a markdown table (milliseconds, Python / Rust).

    python python/examples/report_speed.py [--n 1e6] [--threads 2] [--bench target/release/lmc-sph | --bench-json FILE]
"""

import argparse
import json
import os
import subprocess
import tempfile
import time

import numpy as np

import lmc_sph


def best(f, reps, budget=0.4):
    """Seconds of the fastest call: at least `reps` calls, then more until `budget` seconds
    were spent (at most 64), as the Rust bench's `best_within` samples."""
    times = []
    while len(times) < reps or (sum(times) < budget and len(times) < 64):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def rust_bench(args):
    if args.bench_json:
        with open(args.bench_json) as f:
            return json.load(f)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bench.json")
        cmd = [args.bench, "bench", "--dim", "2", "--n", f"{args.n:.0e}".replace("+0", "").replace("+", ""),
               "--threads", str(args.threads), "--quick", "--json", path, "--out", os.path.join(tmp, "b.md")]
        print("running", " ".join(cmd), flush=True)
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(path) as f:
            return json.load(f)


def rust_times(report, n, threads):
    """The bench's stage times (seconds) of the 2D Gaussian case at h = spacing."""
    def ours(case):
        return case["dim"] == 2 and case["n"] == n and case["kernel"] == "gaussian" and case["h_factor"] == 1.0

    steps = [s for s in report["steps"] if ours(s["case"]) and s["threads"] == threads]
    apps = [a for a in report["apps"] if ours(a["case"]) and a["threads"] == threads]
    if not steps or not apps:
        raise SystemExit(f"the bench report has no 2D gaussian N = {n} case on {threads} threads")
    t = {
        "configuration": min(s["lists_seconds"] + s["density_seconds"] for s in steps),
        "weights": min(s["weights_seconds"] for s in steps),
    }
    for a in apps:
        key = f"{a['strategy']} × {a['ncols']}"
        t[key] = min(t.get(key, np.inf), a["seconds"])
    return t, report.get("machine", {})


def python_times(n, reps):
    pos = lmc_sph.shear_map(lmc_sph.arrange("perturbed", n, dim=2, seed=1), 1.0)
    config = lmc_sph.Configuration(pos, 1.0 / n, n**-0.5)
    pos = config.positions[lmc_sph.spatial_order(config.positions, "morton")]
    m, h = 1.0 / n, n**-0.5
    t = {"configuration": best(lambda: lmc_sph.Configuration(pos, m, h), reps)}
    config = lmc_sph.Configuration(pos, m, h)
    t["weights"] = best(lambda: config.operator("symmetric", "cached-weights"), reps)
    x2 = np.random.default_rng(1).standard_normal((n, 2))
    x1 = np.ascontiguousarray(x2[:, 0])
    y2, y1 = np.empty_like(x2), np.empty_like(x1)
    for strategy in ["cached-weights", "cached-neighbours", "on-the-fly"]:
        op = config.operator("symmetric", strategy)
        t[f"{strategy} × 2"] = best(lambda: op.matmat(x2), reps)
        t[f"{strategy} × 2, out="] = best(lambda: op.matmat(x2, out=y2), reps)
        if strategy == "cached-weights":
            t[f"{strategy} × 1"] = best(lambda: op.matvec(x1), reps)
            t[f"{strategy} × 1, out="] = best(lambda: op.matvec(x1, out=y1), reps)
    return t


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=float, default=1e6)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--bench", default="target/release/lmc-sph")
    p.add_argument("--bench-json")
    args = p.parse_args()
    args.n = int(args.n)
    lmc_sph.set_threads(args.threads)
    start = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    report = rust_bench(args)
    rust, machine = rust_times(report, args.n, args.threads)
    py = python_times(args.n, args.reps)
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"- **Date:** {start}")
    print(f"- **Machine:** {machine.get('cpu', '?')}, {machine.get('cores', '?')} logical CPUs; load average "
          f"(1, 5, 15 min) {machine.get('load_at_start', '?')} at the bench's start, {load} after the Python side")
    print(f"- **Case:** 2D N = {args.n:.0e}, Gaussian at h = N^(-1/2), {args.threads} threads; lmc_sph {lmc_sph.__version__}")
    print()
    print("| stage | Rust bench ms | from Python ms | Python / Rust |")
    print("|---|---:|---:|---:|")
    for key in ["configuration", "weights", "cached-weights × 2", "cached-weights × 1",
                "cached-neighbours × 2", "on-the-fly × 2"]:
        for variant in [key, f"{key}, out="]:
            if key in rust and variant in py:
                print(f"| {variant} | {1e3 * rust[key]:.1f} | {1e3 * py[variant]:.1f} | "
                      f"{py[variant] / rust[key]:.2f} |")


if __name__ == "__main__":
    main()
