#!/usr/bin/python3
"""Work-precision of the stance integration at equal error: the project's paths against SciPy.

Usage: /usr/bin/python3 scripts/work_precision.py [--quick] [--bench build/bin/work_precision_bench]

Runs the already built work_precision_bench (it builds nothing: `bash scripts/build.sh` first),
which walks the Fig. 7 gait 20 strides and the Table II gait 9 strides from Eq. (20) on every path
(DOPRI5, DOP853 and the Taylor stepper on the full model, the Taylor stepper on the zero dynamics) and SciPy's DOP853
(scripts/work_precision_scipy.py) at rtol = atol = 1e-4 ... 1e-12, against the full model on
DOP853 at 1e-14. Prints the raw rows, then for each case and each target error the cost of a stride
(CPU µs, one core) at the cheapest tolerance whose post-impact error after the last stride is at
most the target, and SciPy's cost over the project's fastest path at that error.
"""
import argparse
import os
import subprocess
import sys

TARGETS = {"fig7": [1e-5, 1e-6, 1e-7, 1e-8, 2e-9, 1e-9], "table2": [1e-3, 1e-4, 1e-5, 1e-6, 1e-7]}
PATHS = ["dopri5", "dop853", "taylor", "zero", "scipy853"]


def parse(lines):
    """(path, case) -> [(tol, err_n, us_per_stride)] from the bench's stride rows."""
    rows = {}
    for line in lines:
        f = line.split()
        if len(f) < 6 or f[0] not in PATHS or f[1] not in TARGETS:
            continue
        try:
            tol, err_n = float(f[2]), float(f[4])
            us = float(f[6]) if f[0] != "scipy853" else float(f[5])
        except ValueError:
            continue
        rows.setdefault((f[0], f[1]), []).append((tol, err_n, us))
    return rows


def cost_at(rows, target):
    """Cheapest µs per stride with err_n <= target, and its tolerance (None if none reaches it)."""
    best = None
    for tol, err, us in rows:
        if err == err and err <= target and (best is None or us < best[0]):
            best = (us, tol)
    return best


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", default=os.path.join(here, "..", "build", "bin",
                                                    "work_precision_bench"))
    ap.add_argument("--quick", action="store_true", help="3 repeats per timing instead of 9")
    args = ap.parse_args()
    if not os.path.exists(args.bench):
        sys.exit("work_precision.py: %s not found: build first (bash scripts/build.sh)" % args.bench)
    cmd = [args.bench] + (["--quick"] if args.quick else [])
    out = subprocess.run(cmd, stdout=subprocess.PIPE, universal_newlines=True, check=True).stdout
    print(out)
    rows = parse(out.splitlines())
    print("Cost of a stride at equal error (CPU µs on one core; in brackets the tolerance that "
          "reaches it)")
    print("%-7s %-9s" % ("case", "err_n <=") + "".join("%20s" % p for p in PATHS) +
          "%14s" % "scipy/best")
    for case, targets in TARGETS.items():
        for target in targets:
            cells, best = [], None
            for p in PATHS:
                c = cost_at(rows.get((p, case), []), target)
                cells.append("%20s" % ("-" if c is None else "%.1f [%.0e]" % c))
                if c is not None and p != "scipy853" and (best is None or c[0] < best):
                    best = c[0]
            s = cost_at(rows.get(("scipy853", case), []), target)
            ratio = "%.0fx" % (s[0] / best) if s is not None and best else "-"
            print("%-7s %-9.0e" % (case, target) + "".join(cells) + "%14s" % ratio)


if __name__ == "__main__":
    main()
