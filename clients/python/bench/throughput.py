#!/usr/bin/env python3
"""Python client throughput next to the C++ client's, on one wheelgait-server, in one run.

For each mode (tick, stride) and batch (1, 16, 256, 1024) it alternates rounds of the C++ step
loop (build/bin/client_step_bench) and of WheelGaitVectorEnv.step on the same server with the
same configuration (next-step autoreset, full info, constant actions), and prints the median
call time of each, the env steps per second, the ratio Python / C++ of the throughputs (median
of the per-round ratios) and each client's CPU time per call (its process, all threads). Each
loop goes first in turn; --json also keeps every round's (median call, CPU per call) [us]. On a
shared machine single rounds vary by 2x: take many short rounds (e.g. --rounds 20 --seconds
0.8) and read the ratios as medians.

--baseline DIR adds, in the same interleaved rounds, the Python client imported from DIR (a
directory holding another copy of the `wheelgait` package, e.g. an earlier commit's installed
package), run in a subprocess of the same interpreter: its ratio to C++ is printed next to this
one's, so a change is measured before and after on the same machine load.

Usage: /usr/bin/python3 clients/python/bench/throughput.py [--build build] [--rounds 3]
       [--seconds 1.5] [--batches 1,16,256,1024] [--modes tick,stride] [--json out.json]
       [--endpoint tcp://127.0.0.1:PORT] [--baseline DIR]
"""
import argparse
import json
import os
import pathlib
import resource
import socket
import statistics
import subprocess
import sys
import time

import numpy as np

if __name__ == "__main__" and "--worker" in sys.argv:  # a baseline round: import from DIR
    sys.path.insert(0, sys.argv[sys.argv.index("--worker") + 1])
import wheelgait  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[3]


def free_endpoint():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return "tcp://127.0.0.1:%d" % s.getsockname()[1]


def python_round(endpoint, mode, batch, seconds):
    with wheelgait.WheelGaitVectorEnv(batch, endpoint, mode, request_timeout=600) as envs:
        envs.reset(seed=list(range(1, batch + 1)))
        actions = np.full((batch, 1), 0.0 if mode == "tick" else 1.12842)
        times = []
        cpu0 = _cpu_seconds()
        end = time.perf_counter() + seconds
        while time.perf_counter() < end or len(times) < 5:
            t0 = time.perf_counter()
            envs.step(actions)
            times.append(time.perf_counter() - t0)
        cpu = _cpu_seconds() - cpu0
    return statistics.median(times) * 1e6, 1e6 * cpu / len(times)


def _cpu_seconds():
    """This process's CPU time, all threads (ZeroMQ's I/O thread included), user + system."""
    u = resource.getrusage(resource.RUSAGE_SELF)
    return u.ru_utime + u.ru_stime


def baseline_round(directory, endpoint, mode, batch, seconds):
    """python_round with the package in `directory`, in a fresh interpreter."""
    env = dict(os.environ, PYTHONNOUSERSITE="1")
    env.pop("PYTHONPATH", None)
    out = subprocess.run([sys.executable, __file__, "--worker", str(directory), endpoint, mode,
                          str(batch), str(seconds)], capture_output=True, text=True, check=True,
                         timeout=600, env=env)
    return tuple(json.loads(out.stdout))


def cpp_round(binary, endpoint, mode, batch, seconds):
    out = subprocess.run([str(binary), endpoint, mode, str(batch), str(seconds)],
                         capture_output=True, text=True, check=True, timeout=600)
    result = json.loads(out.stdout)
    return result["median_call_us"], result["cpu_us_per_call"]


def main():
    if "--worker" in sys.argv:
        directory, endpoint, mode, batch, seconds = sys.argv[sys.argv.index("--worker") + 1:]
        if not wheelgait.__file__.startswith(str(pathlib.Path(directory).resolve())):
            sys.exit("the baseline imported %s, not the one in %s" % (wheelgait.__file__,
                                                                       directory))
        print(json.dumps(python_round(endpoint, mode, int(batch), float(seconds))))
        return
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--build", default=str(REPO / "build"))
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=1.5)
    parser.add_argument("--batches", default="1,16,256,1024")
    parser.add_argument("--modes", default="tick,stride")
    parser.add_argument("--json")
    parser.add_argument("--endpoint", help="where to start the server (default: a free port)")
    parser.add_argument("--baseline", help="a directory with another wheelgait package to time "
                        "in the same rounds")
    args = parser.parse_args()
    if args.baseline:
        args.baseline = pathlib.Path(args.baseline).resolve()
        if not (args.baseline / "wheelgait" / "__init__.py").exists():
            sys.exit("%s holds no wheelgait package" % args.baseline)
    build = pathlib.Path(args.build)
    server_bin, cpp_bin = build / "bin" / "wheelgait-server", build / "bin" / "client_step_bench"
    for path in (server_bin, cpp_bin):
        if not path.exists():
            sys.exit("%s is not built" % path)
    endpoint = args.endpoint or free_endpoint()
    server = subprocess.Popen([str(server_bin), "--bind", endpoint, "--log-level", "warn"])
    rows = []
    try:
        wheelgait.Client(endpoint, timeout=10).close()
        head = "%-6s %5s %11s %11s %11s %11s %7s %9s %9s" % (
            "mode", "batch", "C++ us/call", "Py us/call", "C++ steps/s", "Py steps/s", "Py/C++",
            "C++ cpu", "Py cpu")
        print(head + ("  %11s %7s %9s" % ("base us/call", "base/C++", "base cpu")
                      if args.baseline else ""))
        for mode in args.modes.split(","):
            for batch in (int(b) for b in args.batches.split(",")):
                rows.append(measure(args, cpp_bin, endpoint, mode, batch))
    finally:
        server.terminate()
        server.wait(timeout=10)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(rows, indent=1))


def measure(args, cpp_bin, endpoint, mode, batch):
    """args.rounds rounds of C++, Python (and baseline) loops, in turn; prints and returns the
    row of medians."""
    runs = {"cpp": [], "python": []}
    if args.baseline:
        runs["baseline"] = []
    loops = {"cpp": lambda: cpp_round(cpp_bin, endpoint, mode, batch, args.seconds),
             "python": lambda: python_round(endpoint, mode, batch, args.seconds),
             "baseline": lambda: baseline_round(args.baseline, endpoint, mode, batch,
                                                args.seconds)}
    order = list(runs)
    for k in range(args.rounds):
        for name in order[k % len(order):] + order[:k % len(order)]:  # each goes first in turn
            runs[name].append(loops[name]())
    cpp = [r[0] for r in runs["cpp"]]
    row = {"mode": mode, "batch": batch, "rounds": args.rounds,
           "seconds_per_round": args.seconds, "cpp_call_us": statistics.median(cpp),
           "cpp_steps_per_s": batch / statistics.median(cpp) * 1e6,
           "cpp_cpu_us_per_call": statistics.median(r[1] for r in runs["cpp"]),
           "per_round": {name: [list(r) for r in rounds] for name, rounds in runs.items()}}
    for name in runs:
        if name == "cpp":
            continue
        calls = [r[0] for r in runs[name]]
        row[name + "_call_us"] = statistics.median(calls)
        row[name + "_steps_per_s"] = batch / statistics.median(calls) * 1e6
        # the throughput ratio to C++, per round
        row[name + "_over_cpp"] = statistics.median(c / p for c, p in zip(cpp, calls))
        row[name + "_cpu_us_per_call"] = statistics.median(r[1] for r in runs[name])
    line = "%-6s %5d %11.1f %11.1f %11.0f %11.0f %6.1f%% %9.1f %9.1f" % (
        mode, batch, row["cpp_call_us"], row["python_call_us"], row["cpp_steps_per_s"],
        row["python_steps_per_s"], 100 * row["python_over_cpp"], row["cpp_cpu_us_per_call"],
        row["python_cpu_us_per_call"])
    if args.baseline:
        line += "  %11.1f %6.1f%% %9.1f" % (row["baseline_call_us"],
                                             100 * row["baseline_over_cpp"],
                                             row["baseline_cpu_us_per_call"])
    print(line, flush=True)
    return row


if __name__ == "__main__":
    main()
