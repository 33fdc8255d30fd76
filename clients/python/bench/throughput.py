#!/usr/bin/env python3
"""Python client throughput next to the C++ client's, on one wheelgait-server, in one run.

For each mode (tick, stride) and batch (1, 16, 256, 1024) it alternates rounds of the C++ step
loop (build/bin/client_step_bench) and of WheelGaitVectorEnv.step on the same server with the
same configuration (next-step autoreset, full info, constant actions), and prints the median
call time of each, the env steps per second, the ratio Python / C++ of the throughputs (median
of the per-round ratios) and each client's CPU time per call (its process, all threads).

Usage: /usr/bin/python3 clients/python/bench/throughput.py [--build build] [--rounds 3]
       [--seconds 1.5] [--batches 1,16,256,1024] [--modes tick,stride] [--json out.json]
"""
import argparse
import json
import pathlib
import resource
import socket
import statistics
import subprocess
import sys
import time

import numpy as np

import wheelgait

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


def cpp_round(binary, endpoint, mode, batch, seconds):
    out = subprocess.run([str(binary), endpoint, mode, str(batch), str(seconds)],
                         capture_output=True, text=True, check=True, timeout=600)
    result = json.loads(out.stdout)
    return result["median_call_us"], result["cpu_us_per_call"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--build", default=str(REPO / "build"))
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=1.5)
    parser.add_argument("--batches", default="1,16,256,1024")
    parser.add_argument("--modes", default="tick,stride")
    parser.add_argument("--json")
    args = parser.parse_args()
    build = pathlib.Path(args.build)
    server_bin, cpp_bin = build / "bin" / "wheelgait-server", build / "bin" / "client_step_bench"
    for path in (server_bin, cpp_bin):
        if not path.exists():
            sys.exit("%s is not built" % path)
    endpoint = free_endpoint()
    server = subprocess.Popen([str(server_bin), "--bind", endpoint, "--log-level", "warn"])
    rows = []
    try:
        wheelgait.Client(endpoint, timeout=10).close()
        print("%-6s %5s %11s %11s %11s %11s %7s %9s %9s" % (
            "mode", "batch", "C++ us/call", "Py us/call", "C++ steps/s", "Py steps/s", "Py/C++",
            "C++ cpu", "Py cpu"))
        for mode in args.modes.split(","):
            for batch in (int(b) for b in args.batches.split(",")):
                cpp, py, ratios, cpp_cpu, py_cpu = [], [], [], [], []
                for _ in range(args.rounds):
                    c, c_cpu = cpp_round(cpp_bin, endpoint, mode, batch, args.seconds)
                    p, p_cpu = python_round(endpoint, mode, batch, args.seconds)
                    cpp.append(c)
                    py.append(p)
                    cpp_cpu.append(c_cpu)
                    py_cpu.append(p_cpu)
                    ratios.append(c / p)  # throughput ratio Python / C++
                row = {"mode": mode, "batch": batch, "cpp_call_us": statistics.median(cpp),
                       "python_call_us": statistics.median(py),
                       "cpp_steps_per_s": batch / statistics.median(cpp) * 1e6,
                       "python_steps_per_s": batch / statistics.median(py) * 1e6,
                       "python_over_cpp": statistics.median(ratios),
                       "cpp_cpu_us_per_call": statistics.median(cpp_cpu),
                       "python_cpu_us_per_call": statistics.median(py_cpu),
                       "rounds": args.rounds, "seconds_per_round": args.seconds}
                rows.append(row)
                print("%-6s %5d %11.1f %11.1f %11.0f %11.0f %6.1f%% %9.1f %9.1f" % (
                    mode, batch, row["cpp_call_us"], row["python_call_us"],
                    row["cpp_steps_per_s"], row["python_steps_per_s"],
                    100 * row["python_over_cpp"], row["cpp_cpu_us_per_call"],
                    row["python_cpu_us_per_call"]), flush=True)
    finally:
        server.terminate()
        server.wait(timeout=10)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
