#!/usr/bin/env python3
"""Compares the outputs of a distributed run with a one-process run (issue 25).

  mpi_compare.py shear ONE_DIR DIST_DIR [DIST_AGAIN_DIR]
      The density tables: the standard scheme's to 1e-9 in every entry, every solve's true
      residual within the tolerance; a second run with the same P byte-identical (timings
      aside). Prints the largest difference of the mass-conserving table.
  mpi_compare.py solve ONE.json DIST.json
      `lmc-sph solve --all --json`: the same pairs, every one converged where it did on one
      process, with the same stop reason.
  mpi_compare.py hydro ONE_DIR DIST_DIR
      A hydrodynamic subcommand (sod, gresho, ring, kh): the standard scheme's snapshot files
      byte-identical to one process's, the same steps; the mass-conserving scheme's solves
      and output checks within the tolerance. Prints the largest difference of the totals.
"""
import glob
import os
import json
import sys


def strip_times(x):
    if isinstance(x, dict):
        return {k: strip_times(v) for k, v in x.items() if "seconds" not in k and k != "out"}
    if isinstance(x, list):
        return [strip_times(v) for v in x]
    return x


def shear(one_dir, dist_dir, again_dir=None):
    one = json.load(open(f"{one_dir}/summary.json"))
    dist = json.load(open(f"{dist_dir}/summary.json"))
    tol = one["options"]["solver"]["tol"]
    ok = True
    for r1, rd in zip(one["runs"], dist["runs"]):
        worst = 0.0
        for e1, ed in zip(r1["times"], rd["times"]):
            for k in ("max_abs", "mean_abs", "rms", "frac_over_half", "frac_over_one"):
                worst = max(worst, abs(e1[k] - ed[k]))
        s1, sd = r1["solves"], rd["solves"]
        print(f"{rd['scheme']}: largest table difference {worst:.2e}; iterations a solve "
              f"{s1['iterations_mean']:.2f} one process, {sd['iterations_mean']:.2f} distributed; "
              f"max true residual {sd['max_true_residual']:.2e}")
        if rd["scheme"] == "standard" and worst > 1e-9:
            print("  the standard scheme's table differs by more than 1e-9")
            ok = False
        if sd["max_true_residual"] > tol or len(r1["times"]) != len(rd["times"]):
            print("  a solve above the tolerance, or other output times")
            ok = False
    if again_dir:
        again = json.load(open(f"{again_dir}/summary.json"))
        same = strip_times(again) == strip_times(dist)
        print("rerun with the same P:", "identical" if same else "DIFFERENT")
        ok &= same
    return ok


def runs_of(x):
    """Every scheme's run in a summary (the dicts with a scheme and its solves)."""
    if isinstance(x, dict):
        if "scheme" in x and "solves" in x:
            yield x
        for v in x.values():
            yield from runs_of(v)
    elif isinstance(x, list):
        for v in x:
            yield from runs_of(v)


def hydro(one_dir, dist_dir):
    one = json.load(open(f"{one_dir}/summary.json"))
    dist = json.load(open(f"{dist_dir}/summary.json"))
    tol = one["options"]["run"]["solver"]["tol"]
    ok = True
    files = sorted(glob.glob(f"{one_dir}/**/snapshots/standard_*", recursive=True))
    for f in files:
        g = os.path.join(dist_dir, os.path.relpath(f, one_dir))
        same = os.path.exists(g) and open(f, "rb").read() == open(g, "rb").read()
        ok &= same
        if not same:
            print(f"  {os.path.relpath(f, one_dir)} differs")
    print(f"standard: {len(files)} snapshot files, {'byte-identical' if ok else 'DIFFERENT'}")
    ok &= len(files) > 0
    for r1, rd in zip(runs_of(one), runs_of(dist)):
        worst = max(
            (abs(a - b) for t1, td in zip(r1["totals"], rd["totals"])
             for k in ("mass", "energy") for a, b in [(t1[k], td[k])]),
            default=0.0,
        )
        s1, sd = r1["solves"], rd["solves"]
        print(f"{rd['scheme']}: steps {r1['steps']} / {rd['steps']}, largest totals difference "
              f"{worst:.2e}, iterations a solve {s1['iterations_mean']:.2f} / "
              f"{sd['iterations_mean']:.2f}, max true residual {sd['max_true_residual']:.2e}")
        if rd["scheme"] == "standard" and (r1["steps"] != rd["steps"] or worst != 0.0):
            ok = False
        if max(sd["max_true_residual"], rd["output_residual_inf"]) > tol:
            print("  a solve above the tolerance")
            ok = False
    return ok


def solve(one_path, dist_path):
    one, dist = json.load(open(one_path)), json.load(open(dist_path))
    ok = len(one) == len(dist)
    for a, b in zip(one, dist):
        same = (a["solver"], a["precond"], a["reason"]) == (b["solver"], b["precond"], b["reason"])
        ok &= same
        print(f"{a['solver']:9} {a['precond']:13} {a['iterations']:5} {b['iterations']:5} "
              f"{a['reason']} / {b['reason']}{'' if same else '  <- differs'}")
    return ok


if __name__ == "__main__":
    mode, *paths = sys.argv[1:]
    good = {"shear": shear, "solve": solve, "hydro": hydro}[mode](*paths)
    sys.exit(0 if good else 1)
