"""wheelgait.distributed on a real Dask cluster: a LocalCluster of 2 worker processes on loopback
(a real scheduler, real workers under nannies, a real wheelgait-server per worker).

Servers start and stop with the workers; a vector env over them is bit for bit one server's;
the distributed sweep writes the bytes of the `wheelgait sweep` CLI, also with a worker killed
mid-sweep; the examples' --dask local:2 gives their numbers without it.
"""
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

import wheelgait  # noqa: E402
import wheelgait.distributed as wd  # noqa: E402
from conftest import BUILD, SERVER  # noqa: E402

CLI = BUILD / "bin" / "wheelgait"
EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"
PACKAGE_ROOT = str(pathlib.Path(wheelgait.__file__).resolve().parents[1])


def _env():
    """This interpreter's wheelgait for the child processes (installed, or the checkout's)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (PACKAGE_ROOT, env.get("PYTHONPATH")) if p)
    env["WHEELGAIT_SERVER"] = str(SERVER)
    return env


def _new_cluster():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                       silence_logs=40)  # no fixed port, not even 8787
    return cluster, distributed.Client(cluster)


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of 2 worker processes with servers (serve()); the workers may see
    WHEELGAIT_SERVER as this test run does, but the servers come from the argument."""
    cluster, client = _new_cluster()
    try:
        client.wait_for_workers(2, timeout=60)
        yield cluster, client, wd.serve(client, server=str(SERVER))
    finally:
        client.close()
        cluster.close()


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (exited, not yet reaped) is not alive
        with open("/proc/%d/stat" % pid) as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _gone_within(pids, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.05)
    return False


def _refuses(endpoint):
    try:
        wheelgait.Client(endpoint, timeout=0.5).close()
    except wheelgait.ServerUnavailable:
        return True
    return False


# ---- finding the binary ---------------------------------------------------------------------

def test_find_server_order(tmp_path, monkeypatch):
    """The argument, then $WHEELGAIT_SERVER, then PATH, then the build tree."""
    def fake(name):
        path = tmp_path / name / "wheelgait-server"
        path.parent.mkdir()
        path.write_text("#!/bin/sh\n")
        path.chmod(0o755)
        return str(path)

    argument, variable, on_path, build = fake("arg"), fake("var"), fake("path"), fake("build")
    monkeypatch.setenv("WHEELGAIT_SERVER", variable)
    monkeypatch.setenv("PATH", os.path.dirname(on_path))
    monkeypatch.setenv("WHEELGAIT_BUILD_DIR", str(tmp_path / "nowhere"))
    assert wd.find_server(argument) == argument
    assert wd.find_server() == variable
    monkeypatch.delenv("WHEELGAIT_SERVER")
    assert wd.find_server() == on_path
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    monkeypatch.setenv("WHEELGAIT_BUILD_DIR", str(pathlib.Path(build).parent.parent))
    (pathlib.Path(build).parent.parent / "bin").mkdir()
    os.rename(build, pathlib.Path(build).parent.parent / "bin" / "wheelgait-server")
    assert wd.find_server() == str(pathlib.Path(build).parent.parent / "bin" / "wheelgait-server")
    with pytest.raises(FileNotFoundError, match="nope"):
        wd.find_server(str(tmp_path / "nope"))


def test_axis_values_and_exact_blocks():
    """The sub-axes a piece asks for reproduce the full axis's values bit for bit."""
    full = wd.axis_values(1.0, 1.4, 100)
    assert full[0] == 1.0 and full[-1] == 1.4 and full[37] == 1.0 + 0.3999999999999999 * 37 / 99
    for start, stop in ((0, 100), (13, 14), (13, 40), (99, 100), (50, 100)):
        got = np.concatenate([wd.axis_values(*axis) for _, _, axis in
                              wd._blocks(1.0, 1.4, 100, start, stop)])
        assert np.array_equal(got.view(np.int64), full[start:stop].view(np.int64))
    assert wd.pieces(5, 10, 25) == [(0, 2, 0, 10), (2, 4, 0, 10), (4, 5, 0, 10)]
    assert wd.pieces(2, 10, 4) == [(0, 1, 0, 4), (0, 1, 4, 8), (0, 1, 8, 10), (1, 2, 0, 4),
                                   (1, 2, 4, 8), (1, 2, 8, 10)]


# ---- servers with the workers ---------------------------------------------------------------

def test_servers_start_and_stop_with_the_workers():
    cluster, client = _new_cluster()
    try:
        client.wait_for_workers(2, timeout=60)
        endpoints = wd.serve(client, server=str(SERVER))
        assert len(endpoints) == 2 and len(set(endpoints)) == 2
        assert endpoints.workers == sorted(client.nthreads())
        assert endpoints.curve is None  # loopback workers: no CURVE
        for e in endpoints:
            assert e.startswith("tcp://127.0.0.1:")
            with wheelgait.Client(e) as c:
                assert c.session
        pids = [p[1] for p in client.run(wd._worker_pids).values()]
        assert all(_alive(p) for p in pids)

        wd.stop(client)
        assert _gone_within(pids, 10)
        assert all(_refuses(e) for e in endpoints)
        assert not wd.served(client)
        wd.stop(client)  # again: nothing to stop

        with pytest.raises(FileNotFoundError, match="no wheelgait-server executable"):
            wd.serve(client, server="/nonexistent/wheelgait-server")
        assert not wd.served(client) and not client.run_on_scheduler(wd._registered)

        # served again: a worker that closes takes its server; one that joins starts one
        endpoints = wd.serve(client, server=str(SERVER))
        pids = dict(client.run(wd._worker_pids))
        cluster.scale(1)  # closes one worker
        deadline = time.monotonic() + 60
        while len(client.nthreads()) != 1 and time.monotonic() < deadline:
            time.sleep(0.1)
        (staying,) = client.nthreads()
        (leaving,) = set(endpoints.workers) - {staying}
        gone = endpoints[endpoints.workers.index(leaving)]
        assert _gone_within([pids[leaving][1]], 10)
        assert _refuses(gone)
        cluster.scale(2)
        client.wait_for_workers(2, timeout=60)
        again = wd.endpoints(client)
        assert len(again) == 2 and gone not in again
        assert endpoints[endpoints.workers.index(staying)] in again
        pids.update(client.run(wd._worker_pids))
    finally:
        client.close()
        cluster.close()
    assert _gone_within([p[1] for p in pids.values()], 10)


def test_curve_servers(cluster):
    """curve=True: CURVE on loopback too; the keys of endpoints.curve are needed and enough."""
    _, client, _ = cluster
    try:
        endpoints = wd.serve(client, server=str(SERVER), curve=True)
        assert endpoints.curve is not None and len(endpoints.curve) == 3
        with wheelgait.WheelGaitVectorEnv(2, endpoints=endpoints, curve=endpoints.curve) as env:
            obs, _ = env.reset(seed=1)
            assert obs.shape == (2, 4)
        with pytest.raises(wheelgait.ServerUnavailable):
            wheelgait.Client(endpoints[0], timeout=1.0)  # no keys: the handshake fails
    finally:
        wd.serve(client, server=str(SERVER))  # back to plain servers for the other tests


# ---- the vector env over the cluster --------------------------------------------------------

def _episode(env, seed, steps=25):
    rng = np.random.default_rng(seed)
    out = [env.reset(seed=seed)[0]]
    for _ in range(steps):
        actions = rng.uniform(1.10, 1.22, size=(env.num_envs, 1))
        obs, reward, terminated, truncated, info = env.step(actions)
        out += [obs, reward, terminated, truncated, info["strides"], info["fz_min"]]
    return out


def test_vector_env_over_the_cluster_equals_one_server(cluster, endpoint):
    _, client, _ = cluster
    endpoints = wd.endpoints(client)
    config = {"start_noise": {"dtheta_minus": 0.1, "dtheta": 0.05}, "max_strides": 12}
    with wheelgait.WheelGaitVectorEnv(9, endpoint, config=config) as one, \
            wheelgait.WheelGaitVectorEnv(9, endpoints=endpoints, config=config) as spread:
        assert len(spread.sessions) == 2
        for a, b in zip(_episode(one, 7), _episode(spread, 7)):
            assert np.array_equal(np.asarray(a).view(np.uint8), np.asarray(b).view(np.uint8))
        # The servers share one state key: blobs of one worker's server continue on the other.
        blobs = spread.get_state()
        with wheelgait.WheelGaitVectorEnv(9, endpoints=endpoints[::-1], config=config) as moved:
            moved.set_state(blobs)
            actions = np.full((9, 1), 1.15)
            a, b = spread.step(actions), moved.step(actions)
            for x, y in zip(a[:4], b[:4]):
                assert np.array_equal(x, y)


# ---- the sweep ------------------------------------------------------------------------------

def _cli_csv(tmp_path, name, *options):
    path = tmp_path / (name + "_cli.csv")
    done = subprocess.run([str(CLI), "sweep", "--threads", "1", "--no-progress", "--out",
                           str(path)] + list(options), capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    return path.read_bytes()


def _distributed_csv(tmp_path, name, where, *options):
    path = tmp_path / (name + "_dask.csv")
    done = subprocess.run([sys.executable, "-m", "wheelgait.distributed", "sweep"] + where +
                          ["--out", str(path)] + list(options), capture_output=True, text=True,
                          timeout=180, env=_env())
    assert done.returncode == 0, done.stdout + done.stderr
    return path.read_bytes(), done.stdout


FIG3 = ["--dtheta1-min", "1.05", "--dtheta1-max", "1.3", "--dtheta1-n", "9", "--tset-min",
        "1.0", "--tset-max", "1.4", "--tset-n", "23", "--alpha", "0.5"]


def test_sweep_cli_writes_the_bytes_of_wheelgait_sweep(cluster, tmp_path):
    """A Fig. 3 grid cut into pieces of whole rows and of part rows (--chunk 40, 10), and a
    Fig. 4 line (--dtheta-minus) with the paper's pinned tip: the CLI's bytes."""
    scheduler = ["--scheduler", cluster[0].scheduler_address]
    want = _cli_csv(tmp_path, "fig3", *FIG3)
    assert want.count(b"\n") == 1 + 9 * 23 and b"nan" in want  # failures are in the grid
    for chunk in ("40", "10"):
        got, stdout = _distributed_csv(tmp_path, "fig3", scheduler, "--chunk", chunk, *FIG3)
        assert got == want
        assert "207 points (9 x 23) on 2 workers" in stdout
    fig4 = ["--dtheta-minus", "1.5", "--tset-min", "0.95", "--tset-max", "1.25", "--tset-n",
            "31", "--lift-off", "ignore", "--early-contact", "impact", "--tol", "1e-9"]
    want = _cli_csv(tmp_path, "fig4", *fig4)
    got, _ = _distributed_csv(tmp_path, "fig4", scheduler, "--chunk", "4", *fig4)
    assert got == want
    # The servers of the fixture are still there: the run reused them.
    assert wd.served(cluster[1])


def test_sweep_cli_on_its_own_local_cluster(tmp_path):
    options = FIG3[:5] + ["3"] + FIG3[6:]
    got, stdout = _distributed_csv(tmp_path, "local", ["--local", "2"], *options)
    assert got == _cli_csv(tmp_path, "local", *options)
    assert "on 2 workers" in stdout


def test_sweep_cli_errors(tmp_path):
    done = subprocess.run([sys.executable, "-m", "wheelgait.distributed", "sweep", "--local",
                           "1", "--out", str(tmp_path / "x.csv"), "--dtheta-minus", "1.5",
                           "--dtheta1-n", "3"], capture_output=True, text=True, timeout=60,
                          env=_env())
    assert done.returncode == 2 and "exclusive" in done.stderr


def test_worker_killed_mid_sweep_leaves_the_result_unchanged(cluster, tmp_path):
    """SIGKILL of a worker process while it computes a piece (its server frozen, so that the
    piece is surely in flight): its server goes with it, the nanny starts a new worker (and
    server), Dask runs the lost piece again, and the CSV is the CLI's."""
    _, client, _ = cluster
    options = ["--dtheta1-min", "1.05", "--dtheta1-max", "1.3", "--dtheta1-n", "24",
               "--tset-min", "1.0", "--tset-max", "1.4", "--tset-n", "25"]
    want = _cli_csv(tmp_path, "kill", *options)
    before = dict(client.run(wd._worker_pids))
    victim = sorted(before)[0]
    worker_pid, server_pid = before[victim]
    killed = {}

    def kill_victim(result, done, total):
        busy = client.processing().get(victim)
        if not killed and busy:
            killed["keys"] = set(busy)
            os.kill(worker_pid, signal.SIGKILL)
            os.kill(server_pid, signal.SIGCONT)  # to take the SIGTERM its parent's death sent

    os.kill(server_pid, signal.SIGSTOP)
    try:
        s = wd.sweep(client, dtheta1_first=(1.05, 1.3, 24), T_set=(1.0, 1.4, 25), chunk=25,
                     parameters={}, simulation={"rtol": 1e-10, "atol": 1e-10,
                                                "early_contact": "fail"}, on_piece=kill_victim)
    finally:
        if _alive(server_pid):
            os.kill(server_pid, signal.SIGCONT)
    assert killed, "the worker with the frozen server never had a piece"
    assert wd.csv(s).encode() == want
    assert _gone_within([worker_pid, server_pid], 10)
    client.wait_for_workers(2, timeout=60)
    assert victim not in client.nthreads()  # the nanny's new worker has a new address
    assert len(wd.endpoints(client)) == 2  # and its own server


# ---- the examples ---------------------------------------------------------------------------

def _example(script, *args):
    done = subprocess.run([sys.executable, str(EXAMPLES / script)] + [str(a) for a in args],
                          capture_output=True, text=True, timeout=300, env=_env())
    assert done.returncode == 0, "%s failed:\n%s\n%s" % (script, done.stdout, done.stderr)
    return done.stdout


def test_baseline_with_dask_local_gives_the_same_numbers(endpoint, tmp_path):
    _example("baseline.py", "--endpoint", endpoint, "--quick", "--gaits", "table2", "--out",
             tmp_path / "one")
    out = _example("baseline.py", "--endpoint", endpoint, "--quick", "--gaits", "table2",
                   "--out", tmp_path / "dask", "--dask", "local:2")
    assert "--dask local:2: walking on 2 servers, tcp://127.0.0.1:" in out
    one = json.loads((tmp_path / "one" / "baseline.json").read_text())
    spread = json.loads((tmp_path / "dask" / "baseline.json").read_text())
    assert len(one["results"]) == 4
    assert spread["results"] == one["results"]
    assert spread["laws"] == one["laws"]


def test_learn_stride_evaluation_with_dask_local_gives_the_same_numbers(endpoint, tmp_path):
    common = ["--endpoint", endpoint, "--quick", "--seed", "5", "--modes", "tset"]
    _example("learn_stride.py", *common, "--out", tmp_path / "one")
    out = _example("learn_stride.py", *common, "--out", tmp_path / "dask", "--dask", "local:2")
    assert "--dask local:2: evaluating on 2 servers, tcp://127.0.0.1:" in out
    one = json.loads((tmp_path / "one" / "learn_stride_results.json").read_text())
    spread = json.loads((tmp_path / "dask" / "learn_stride_results.json").read_text())
    for a, b in ((one["modes"]["tset"]["evaluation"], spread["modes"]["tset"]["evaluation"]),
                 (one["baselines"]["deadbeat"], spread["baselines"]["deadbeat"])):
        for key in ("paper", "unseen"):
            assert a[key] == b[key]
        assert a["walked_cap"] == b["walked_cap"] and a["env_steps"] == b["env_steps"]
    assert (tmp_path / "one" / "learn_stride_tset.json").read_text() == \
        (tmp_path / "dask" / "learn_stride_tset.json").read_text()
