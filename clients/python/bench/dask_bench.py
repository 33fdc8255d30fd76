#!/usr/bin/env python3
"""wheelgait.distributed on this machine: 1 against 2 Dask workers, and what a task costs.

Two LocalClusters live side by side (1 worker and 2 workers, one thread each, a server each) and
the rounds alternate between them, so both see the same load; medians over --rounds.

  sweep        the distributed sweep of a --rows x --columns grid at tol 1e-10, default chunk
  cli          `wheelgait sweep --threads 1 / 2` on the same grid (no Dask)
  vector env   WheelGaitVectorEnv(--envs) over the cluster's servers: --steps stride steps
  per task     --tasks empty Dask tasks (client.map, gather): the scheduler's cost of one task;
               and the sweep of one grid at chunk 25..the default: seconds per extra piece
  csv          the driver's formatting of the CSV, per point

Usage: python clients/python/bench/dask_bench.py [--server build/bin/wheelgait-server]
       [--cli build/bin/wheelgait] [--rounds 5] [--json FILE]
"""
import argparse
import json
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

try:
    import wheelgait
except ImportError:
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
    import wheelgait
import distributed  # noqa: E402

import wheelgait.distributed as wd  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[3]
SIM = {"rtol": 1e-10, "atol": 1e-10, "early_contact": "fail"}


def noop(i):
    return i


def timed(function):
    t0 = time.perf_counter()
    function()
    return time.perf_counter() - t0


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--server", default=str(REPO / "build" / "bin" / "wheelgait-server"))
    p.add_argument("--cli", default=str(REPO / "build" / "bin" / "wheelgait"))
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--rows", type=int, default=200)
    p.add_argument("--columns", type=int, default=100)
    p.add_argument("--envs", type=int, default=256)
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--tasks", type=int, default=1000)
    p.add_argument("--json", type=pathlib.Path)
    args = p.parse_args()
    grid = {"dtheta1_first": (1.0, 1.3, args.rows), "T_set": (1.0, 1.4, args.columns)}
    points = args.rows * args.columns
    clusters = {}
    for n in (1, 2):
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                           silence_logs=40)
        client = distributed.Client(cluster)
        client.wait_for_workers(n, timeout=60)
        clusters[n] = (cluster, client, wd.serve(client, server=args.server))
    times = {k: {1: [], 2: []} for k in ("sweep", "cli", "vector_env", "noop")}
    chunks = [25, 100, 400, wd.default_chunk(points, 2)]
    chunk_times = {c: [] for c in chunks}
    csv_times = []
    config = {"start_noise": {"dtheta_minus": 0.1, "dtheta": 0.05}, "max_strides": 1000}
    try:
        for r in range(args.rounds):
            for n in (1, 2):
                _, client, endpoints = clusters[n]
                times["sweep"][n].append(timed(lambda: wd.sweep(client, simulation=SIM,
                                                                **grid)))
                with tempfile.NamedTemporaryFile() as out:
                    command = [args.cli, "sweep", "--threads", str(n), "--no-progress",
                               "--out", out.name, "--dtheta1-n", str(args.rows), "--tset-n",
                               str(args.columns)]
                    times["cli"][n].append(timed(lambda: subprocess.run(command, check=True,
                                                                        capture_output=True)))
                with wheelgait.WheelGaitVectorEnv(args.envs, endpoints=endpoints,
                                                  config=config) as env:
                    env.reset(seed=r)
                    actions = np.full((args.envs, 1), 1.16)
                    times["vector_env"][n].append(timed(
                        lambda: [env.step(actions) for _ in range(args.steps)]))
                times["noop"][n].append(timed(
                    lambda: client.gather(client.map(noop, range(args.tasks), pure=False))))
            _, client, _ = clusters[2]
            for c in chunks:
                chunk_times[c].append(timed(lambda: wd.sweep(client, simulation=SIM, chunk=c,
                                                             **grid)))
            s = wd.sweep(client, simulation=SIM, **grid)
            csv_times.append(timed(lambda: wd.csv(s)))
            print("round %d of %d done" % (r + 1, args.rounds), flush=True)
    finally:
        for cluster, client, _ in clusters.values():
            client.close()
            cluster.close()
    med = {k: {n: statistics.median(v) for n, v in d.items()} for k, d in times.items()}
    ratio = {k: [a / b for a, b in zip(d[1], d[2])] for k, d in times.items()}
    pieces = {c: len(wd.pieces(args.rows, args.columns, c)) for c in chunks}
    big = chunks[-1]
    per_piece = statistics.median(
        (chunk_times[25][i] - chunk_times[big][i]) / (pieces[25] - pieces[big])
        for i in range(args.rounds))
    result = {
        "grid": [args.rows, args.columns], "rounds": args.rounds,
        "sweep_s": med["sweep"], "sweep_points_per_s": {n: points / t for n, t in
                                                         med["sweep"].items()},
        "sweep_1_over_2_workers": statistics.median(ratio["sweep"]),
        "cli_s": med["cli"], "cli_1_over_2_threads": statistics.median(ratio["cli"]),
        "vector_env_strides_per_s": {n: args.envs * args.steps / t for n, t in
                                     med["vector_env"].items()},
        "vector_env_1_over_2_workers": statistics.median(ratio["vector_env"]),
        "noop_task_ms": {n: 1000 * t / args.tasks for n, t in med["noop"].items()},
        "chunk_s": {c: statistics.median(v) for c, v in chunk_times.items()},
        "pieces": pieces, "per_extra_piece_ms": 1000 * per_piece,
        "default_chunk": big,
        "csv_us_per_point": 1e6 * statistics.median(csv_times) / points,
        "load_average": list(open("/proc/loadavg").read().split()[:3]),
    }
    print(json.dumps(result, indent=1))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
