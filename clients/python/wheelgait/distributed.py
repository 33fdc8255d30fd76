"""Beyond one machine, on Dask distributed: a wheelgait-server on every worker of a cluster, and
first-return sweeps split over the workers. Dask (Debian's python3-distributed) is an optional
dependency: only this module needs it.

    import distributed, wheelgait, wheelgait.distributed as wd
    client = distributed.Client("tcp://scheduler-host:8786")     # or distributed.LocalCluster()
    endpoints = wd.serve(client)             # one server per worker, all with one --state-key
    envs = wheelgait.WheelGaitVectorEnv(4096, endpoints=endpoints, curve=endpoints.curve)
    s = wd.sweep(client, dtheta1_first=(1.0, 1.3, 1000), T_set=(1.0, 1.4, 1000))
    wd.stop(client)                          # or close the workers: their servers stop with them

    python -m wheelgait.distributed sweep --scheduler tcp://host:8786 --out fig3a.csv [...]
    python -m wheelgait.distributed sweep --local 2 --out fig3a.csv [the options of wheelgait sweep]

Servers. serve() registers a Dask worker plugin ("wheelgait-server"): each worker, and every
worker that joins later (or is restarted by its nanny), starts one wheelgait-server bound to the
worker's own host on a port the kernel picks (`--bind tcp://HOST:*`), with `--threads` = the
worker's thread count unless `threads` says otherwise. The plugin's teardown stops the server
(SIGTERM) when the worker closes or on stop(); a worker killed outright takes its server with it
(the server is started under `setpriv --pdeathsig TERM` where util-linux has it, i.e. on Linux).
All servers key their state blobs with one random --state-key, so a blob from one server is
accepted by every other: a vector env's sub-environments can move between workers.

The server binary on each worker: the `server` argument if given, else $WHEELGAIT_SERVER if set
(either must then be an executable there), else `wheelgait-server` on the worker's PATH, else
$WHEELGAIT_BUILD_DIR/bin/wheelgait-server, else the build/bin/ of the checkout this module was
imported from.

Security. A server refuses to bind anything but loopback without CurveZMQ (or --insecure).
serve(curve=None) gives every server whose worker is not on loopback one CURVE key pair (made
here) and an allow-list of one client key; the client's side is `endpoints.curve`
(server public, client public, client secret), for WheelGaitVectorEnv(curve=...) and Client.
curve=True uses CURVE on loopback too, curve=False never (then a non-loopback worker needs
insecure=True). The state key and the CURVE secrets reach the workers inside the plugin, over
Dask's own connections: on a network others can read, run the scheduler and workers with Dask's
TLS (`--tls-ca-file`, `--tls-cert`, `--tls-key`; distributed.security.Security).

Sweeps. sweep() computes the grid of `wheelgait sweep` (Figs. 3 and 4) in pieces, one Dask task
each, on the worker's own server; each piece is one SweepRequest per block of its grid values
that the server reproduces exactly (a whole row always; a sub-range of an axis when its values
come out bit for bit those of the full axis; else one value at a time), so the result is bit for
bit the CLI's. A task of a worker that is lost is run again elsewhere (Dask reschedules it; tasks
also retry twice), and the result does not change. csv(sweep()) is the CLI's --out bytes;
sweep_csv() writes them with every piece formatted on its worker.
"""
import argparse
import dataclasses
import json
import math
import os
import pathlib
import selectors
import shutil
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

try:
    import distributed
    from distributed.comm import get_address_host
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError as error:  # pragma: no cover - exercised only without Dask
    raise ImportError("wheelgait.distributed needs Dask distributed (Debian: apt-get install "
                      "python3-distributed): %s" % error) from error

from . import analysis
from .client import Client
from .errors import InvalidArgument

PLUGIN_NAME = "wheelgait-server"
_READY = "wheelgait-server ready on "
_START_TIMEOUT = 30.0  # seconds for a server to print its ready line


# ---------------------------------------------------------------------------------------------
# Finding the server binary and starting it.

def find_server(server=None):
    """The wheelgait-server to run here: `server` if given, else $WHEELGAIT_SERVER if set (it
    must then exist), else PATH, else the build tree ($WHEELGAIT_BUILD_DIR/bin, then this
    checkout's build/bin). Raises FileNotFoundError naming every place looked at."""
    looked = []
    candidates = []
    if server is not None:
        candidates.append(("the server argument", server))
    elif os.environ.get("WHEELGAIT_SERVER"):
        candidates.append(("$WHEELGAIT_SERVER", os.environ["WHEELGAIT_SERVER"]))
    else:
        found = shutil.which("wheelgait-server")
        if found:
            return found
        looked.append("wheelgait-server on PATH")
        if os.environ.get("WHEELGAIT_BUILD_DIR"):
            candidates.append(("$WHEELGAIT_BUILD_DIR/bin", pathlib.Path(
                os.environ["WHEELGAIT_BUILD_DIR"]) / "bin" / "wheelgait-server"))
        candidates.append(("the checkout's build/bin", pathlib.Path(__file__).resolve().parents[3]
                           / "build" / "bin" / "wheelgait-server"))
    for where, path in candidates:
        path = str(path)
        if os.path.isfile(path) and os.access(path, os.X_OK):
            return path
        looked.append("%s (%s)" % (path, where))
    raise FileNotFoundError("no wheelgait-server executable: looked at %s" % "; ".join(looked))


def is_loopback(host):
    """True for 127.x.y.z, localhost and ::1 (the hosts a server binds without CURVE)."""
    host = host.strip("[]")
    return host in ("localhost", "::1") or (host.startswith("127.") and host.count(".") == 3)


@dataclasses.dataclass(frozen=True)
class CurveKeys:
    """One CURVE key pair for the servers and one for their clients (Z85 text)."""

    server_public: str
    server_secret: str
    client_public: str
    client_secret: str

    @classmethod
    def generate(cls):
        import zmq

        if not zmq.has("curve"):
            raise RuntimeError("this libzmq has no CURVE support (Debian's has)")
        server_public, server_secret = zmq.curve_keypair()
        client_public, client_secret = zmq.curve_keypair()
        return cls(server_public.decode(), server_secret.decode(), client_public.decode(),
                   client_secret.decode())

    @property
    def client(self):
        """(server public, client public, client secret): the `curve` of Client and the envs."""
        return (self.server_public, self.client_public, self.client_secret)


class ServerPlugin(WorkerPlugin):
    """The Dask worker plugin that runs one wheelgait-server per worker (see the module's text).

    After setup: .endpoint (the bound endpoint), .curve (the client keys or None), .process."""

    name = PLUGIN_NAME

    def __init__(self, state_key, *, threads=None, server=None, curve=None, keys=None,
                 insecure=False, args=(), log_level="warn"):
        self.state_key = bytes(state_key)
        self.threads = threads
        self.server = server
        self.curve_mode = curve
        self.keys = keys
        self.insecure = bool(insecure)
        self.args = list(args)
        self.log_level = log_level
        self.endpoint = None
        self.curve = None
        self.process = None
        self.directory = None
        self._log = None

    def setup(self, worker):
        host = get_address_host(worker.address)
        loopback = is_loopback(host)
        use_curve = self.curve_mode is True or (self.curve_mode is None and not loopback)
        if not loopback and not use_curve and not self.insecure:
            raise RuntimeError("worker %s is not on loopback: its wheelgait-server needs CURVE "
                               "(serve(curve=None or True)) or serve(insecure=True)" %
                               worker.address)
        path = find_server(self.server)
        threads = self.threads or worker.state.nthreads
        self.directory = tempfile.mkdtemp(prefix="wheelgait-server-",
                                          dir=getattr(worker, "local_directory", None))
        os.chmod(self.directory, 0o700)
        key_file = os.path.join(self.directory, "state.key")
        _write_private(key_file, self.state_key)
        bind_host = "[%s]" % host if ":" in host else host
        command = [path, "--bind", "tcp://%s:*" % bind_host, "--threads", str(threads),
                   "--state-key", key_file, "--log-level", self.log_level]
        if use_curve:
            secret = os.path.join(self.directory, "server.key")
            allow = os.path.join(self.directory, "allow.txt")
            _write_private(secret, ("%s\n" % self.keys.server_secret).encode())
            _write_private(allow, ("%s\n" % self.keys.client_public).encode())
            command += ["--curve-secret-key", secret, "--curve-allow", allow]
            self.curve = self.keys.client
        elif not loopback:
            command.append("--insecure")
        command += self.args
        setpriv = shutil.which("setpriv")
        if setpriv and sys.platform.startswith("linux"):
            # The server gets SIGTERM when the thread that started it (the worker's event loop)
            # dies, so a worker killed with SIGKILL leaves no server behind.
            command = [setpriv, "--pdeathsig", "TERM", "--"] + command
        self._log = open(os.path.join(self.directory, "server.log"), "wb")
        self.process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                        stderr=self._log, close_fds=True)
        line = _read_line(self.process, _START_TIMEOUT)
        if not line.startswith(_READY):
            self._stop_process()
            raise RuntimeError("wheelgait-server on %s did not start (%s): %s" % (
                worker.address, " ".join(command), line or self._log_text()))
        self.endpoint = line[len(_READY):].split()[0]

    def teardown(self, worker):
        self._stop_process()
        if self.directory:
            shutil.rmtree(self.directory, ignore_errors=True)
            self.directory = None

    def _stop_process(self):
        process, self.process = self.process, None
        self.endpoint = None
        if process is not None and process.poll() is None:
            process.terminate()  # the server stops within a second of SIGTERM
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        if process is not None and process.stdout:
            process.stdout.close()
        if self._log:
            self._log.close()
            self._log = None

    def _log_text(self):
        try:
            with open(os.path.join(self.directory, "server.log"), "rb") as f:
                return f.read().decode(errors="replace").strip()[-2000:]
        except OSError:
            return ""


def _write_private(path, data):
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _read_line(process, timeout):
    """The first line of the process's stdout, or "" if it exited or said nothing in time."""
    data = b""
    deadline = time.monotonic() + timeout
    with selectors.DefaultSelector() as selector:
        selector.register(process.stdout, selectors.EVENT_READ)
        while b"\n" not in data:
            left = deadline - time.monotonic()
            if left <= 0 or not selector.select(left):
                break
            chunk = os.read(process.stdout.fileno(), 4096)
            if not chunk:
                break
            data += chunk
    return data.split(b"\n")[0].decode(errors="replace")


# ---------------------------------------------------------------------------------------------
# serve / stop / endpoints.

class Endpoints(list):
    """The servers' endpoints, one per worker in the order of the workers' addresses;
    .curve: the client's CURVE keys for them (None without CURVE); .workers: the addresses."""

    def __init__(self, endpoints, curve=None, workers=()):
        super().__init__(endpoints)
        self.curve = curve
        self.workers = list(workers)


def serve(client, threads=None, *, server=None, curve=None, insecure=False, args=(),
          log_level="warn"):
    """Starts one wheelgait-server on every worker of the distributed.Client `client` (and on
    every worker that joins later); returns their Endpoints (a list of str).

    threads: the servers' --threads (default: each worker's thread count). server: the binary
    (else $WHEELGAIT_SERVER, PATH, the build tree; looked up on each worker). curve: None (CURVE
    on workers that are not on loopback), True (everywhere), False (never). insecure: allow a
    non-loopback bind without CURVE. args: more wheelgait-server options (e.g. limits). Calling
    serve() again restarts the servers (with a new state key)."""
    if threads is not None and (not isinstance(threads, int) or not 1 <= threads <= 256):
        raise ValueError("threads must be an int in [1, 256] or None, got %r" % (threads,))
    if curve not in (None, True, False):
        raise ValueError("curve must be None, True or False, got %r" % (curve,))
    keys = CurveKeys.generate() if curve is not False else None
    plugin = ServerPlugin(os.urandom(64), threads=threads, server=server, curve=curve, keys=keys,
                          insecure=insecure, args=args, log_level=log_level)
    try:
        # A worker's failed setup is raised here (e.g. FileNotFoundError naming the places
        # looked at); then no worker keeps a server of this call.
        replies = client.register_worker_plugin(plugin, name=PLUGIN_NAME)
        failed = {w: r for w, r in (replies or {}).items()
                  if isinstance(r, dict) and r.get("status") != "OK"}
        if failed:
            worker, reply = sorted(failed.items())[0]
            raise RuntimeError("wheelgait-server did not start on %d of %d workers; %s: %s" % (
                len(failed), len(replies), worker, reply.get("exception", reply)))
        return endpoints(client)
    except BaseException:
        stop(client)
        raise


def endpoints(client, wait=_START_TIMEOUT):
    """The Endpoints of the servers now running (after serve()), one per worker; waits up to
    `wait` seconds for workers that are still starting theirs."""
    deadline = time.monotonic() + wait
    while True:
        found = client.run(_worker_server)
        if found and all(v is not None for v in found.values()):
            break
        if time.monotonic() > deadline:
            missing = sorted(w for w, v in found.items() if v is None)
            raise RuntimeError("no wheelgait-server on worker(s) %s (call serve(client) first)"
                               % ", ".join(missing or ["(no workers)"]))
        time.sleep(0.1)
    workers = sorted(found)
    curves = {found[w][1] for w in workers}
    return Endpoints([found[w][0] for w in workers], curve=_one_curve(curves), workers=workers)


def _one_curve(curves):
    curves = {tuple(c) for c in curves if c is not None}
    return next(iter(curves)) if curves else None


def stop(client):
    """Stops the servers of serve() on every worker (and no more start on new ones)."""
    if client.run_on_scheduler(_registered):
        client.unregister_worker_plugin(PLUGIN_NAME)


def _registered(dask_scheduler):
    return PLUGIN_NAME in dask_scheduler.worker_plugins


def served(client):
    """True if every worker runs a server of serve()."""
    found = client.run(_worker_server)
    return bool(found) and all(v is not None for v in found.values())


def _worker_server(dask_worker):
    plugin = dask_worker.plugins.get(PLUGIN_NAME)
    if plugin is None or plugin.endpoint is None:
        return None
    return plugin.endpoint, plugin.curve


def _worker_pids(dask_worker):
    """(worker pid, server pid or None): for tests."""
    plugin = dask_worker.plugins.get(PLUGIN_NAME)
    process = getattr(plugin, "process", None)
    return os.getpid(), (process.pid if process is not None else None)


def local_server(wait=_START_TIMEOUT):
    """Inside a Dask task: (endpoint, curve) of this worker's server, waiting up to `wait`
    seconds for one that is starting (a worker restarted by its nanny)."""
    worker = distributed.get_worker()
    deadline = time.monotonic() + wait
    while True:
        found = _worker_server(worker)
        if found is not None:
            return found
        if time.monotonic() > deadline:
            raise RuntimeError("worker %s has no wheelgait-server (serve(client) first)" %
                               worker.address)
        time.sleep(0.05)


class Cluster:
    """A Dask cluster named as the examples' --dask option names it, with servers on it:
    "local:N" (a LocalCluster of N worker processes, one thread each, on loopback) or a
    scheduler ADDRESS. .client, .endpoints; close() stops what it started. Reuses the servers
    of an earlier serve() on that cluster."""

    def __init__(self, spec, threads=None, server=None, **serve_options):
        self.cluster = None
        self.started = False
        if spec.startswith("local:"):
            try:
                n = int(spec[len("local:"):])
            except ValueError:
                n = 0
            if n < 1:
                raise ValueError("--dask local:N needs a positive N, got %r" % spec)
            self.cluster = distributed.LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address="127.0.0.1:0", silence_logs=40)
            self.client = distributed.Client(self.cluster)
        else:
            self.client = distributed.Client(spec, timeout=30)
        try:
            if not self.cluster:
                self.client.wait_for_workers(1, timeout=60)
            if served(self.client):
                self.endpoints = endpoints(self.client)
            else:
                self.endpoints = serve(self.client, threads, server=server, **serve_options)
                self.started = True
        except BaseException:
            self.close()
            raise

    def close(self):
        try:
            if self.started:
                stop(self.client)
        finally:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ---------------------------------------------------------------------------------------------
# Sweeps.

def axis_values(low, high, n, start=0, stop=None):
    """Values start..stop-1 of an axis, as wheelgait::SweepAxis::value computes them (bit for
    bit: min + (max - min) * i / (n - 1), left to right; n = 1 takes min)."""
    stop = n if stop is None else stop
    if n <= 1:
        return np.full(stop - start, float(low))
    i = np.arange(start, stop, dtype=np.float64)
    return float(low) + (float(high) - float(low)) * i / float(n - 1)


def _blocks(low, high, n, start, stop):
    """Axes (min, max, n) whose values are exactly values start..stop-1 of (low, high, n):
    the axis itself, one sub-axis when it reproduces them bit for bit, else one per value."""
    if (start, stop) == (0, n):
        return [(start, stop, (low, high, n))]
    want = axis_values(low, high, n, start, stop)
    m = stop - start
    if m == 1:
        return [(start, stop, (want[0], want[0], 1))]
    sub = axis_values(want[0], want[-1], m)
    if np.array_equal(sub.view(np.int64), want.view(np.int64)):
        return [(start, stop, (want[0], want[-1], m))]
    return [(start + k, start + k + 1, (v, v, 1)) for k, v in enumerate(want)]


_COLUMNS = tuple(f.name for f in dataclasses.fields(analysis.Sweep))  # the CSV's order


_clients = threading.local()  # per worker thread: one session with its worker's server


def _local_client():
    """This worker thread's Client of this worker's server (a new one after a restart)."""
    endpoint, curve = local_server()
    c = getattr(_clients, "client", None)
    if c is None or c.closed or c.endpoint != endpoint:
        if c is not None:
            c.close()
        c = _clients.client = Client(endpoint, curve=curve, request_timeout=600)
    return c


def _sweep_piece(piece, grid, parameters, simulation, text=False):
    """A Dask task: the points rows i0..i1-1 x columns j0..j1-1 of the grid, from this worker's
    server -> dict of (rows, columns) arrays (and with text=True their CSV lines), and who
    computed them."""
    (i0, i1, j0, j1), (v_axis, t_axis) = piece, grid
    out = {"piece": piece, "pid": os.getpid()}
    c = _local_client()
    try:
        for a0, a1, rows in _blocks(*v_axis, i0, i1):
            for b0, b1, columns in _blocks(*t_axis, j0, j1):
                s = analysis.sweep(c, dtheta1_first=rows, T_set=columns, parameters=parameters,
                                   simulation=simulation)
                place = (slice(a0 - i0, a1 - i0), slice(b0 - j0, b1 - j0))
                for name in _COLUMNS:
                    value = getattr(s, name)
                    if name not in out:
                        out[name] = np.empty((i1 - i0, j1 - j0), dtype=value.dtype)
                    out[name][place] = value
    except BaseException:
        c.close()  # a fresh session next time (Dask retries the piece)
        raise
    if text:
        out["csv"] = _csv_lines(analysis.Sweep(**{k: out[k] for k in _COLUMNS}))
    return out


def pieces(n_rows, n_columns, chunk):
    """The grid cut into tasks of about `chunk` points: blocks of whole rows when a row holds
    at most `chunk` points, else pieces of single rows -> [(i0, i1, j0, j1)]."""
    if chunk >= n_columns:
        rows = max(1, chunk // n_columns)
        return [(i, min(i + rows, n_rows), 0, n_columns) for i in range(0, n_rows, rows)]
    return [(i, i + 1, j, min(j + chunk, n_columns))
            for i in range(n_rows) for j in range(0, n_columns, chunk)]


def default_chunk(points, threads):
    """Points per task: about 4 tasks per worker thread (so a lost or slow worker's share is
    small and spread), at least 256 points (a task costs the scheduler about a millisecond,
    256 strides about 15 ms at tol 1e-10) and at most 16,384 (about 1 s)."""
    return int(min(16384, max(256, math.ceil(points / (4 * max(1, threads))))))


def sweep(client, *, dtheta1_first, T_set, parameters=None, simulation=None, chunk=None,
          on_piece=None):
    """The first-return sweep of analysis.sweep (and of `wheelgait sweep`) over the cluster's
    servers (serve() first) -> analysis.Sweep of (n_dtheta1_first, n_T_set) arrays, bit for bit
    those of one server. chunk: points per task (default_chunk()). on_piece(result, done,
    total): called on the client as each task's result arrives."""
    return _sweep(client, dtheta1_first, T_set, parameters, simulation, chunk, on_piece)[0]


def sweep_csv(client, out, *, dtheta1_first, T_set, parameters=None, simulation=None,
              chunk=None, on_piece=None):
    """sweep(), writing the CSV of `wheelgait sweep --out` to the text file `out`; the workers
    format their pieces (the client only joins them). Returns the analysis.Sweep."""
    s, texts = _sweep(client, dtheta1_first, T_set, parameters, simulation, chunk, on_piece,
                      text=True)
    out.write(CSV_HEADER)
    for text in texts:
        out.write(text)
    return s


def _sweep(client, dtheta1_first, T_set, parameters, simulation, chunk, on_piece, text=False):
    v_axis = _axis("dtheta1_first", dtheta1_first)
    t_axis = _axis("T_set", T_set)
    shape = (v_axis[2], t_axis[2])
    if chunk is None:
        threads = sum(client.nthreads().values())
        chunk = default_chunk(shape[0] * shape[1], threads)
    if int(chunk) != chunk or chunk < 1:
        raise ValueError("chunk must be a positive int, got %r" % (chunk,))
    grid = (v_axis, t_axis)
    parts = pieces(shape[0], shape[1], int(chunk))
    futures = [client.submit(_sweep_piece, p, grid, parameters, simulation, text, pure=False,
                             retries=2, key="wheelgait-sweep-%d-%d-%d-%d-%s" % (
                                 p + (os.urandom(4).hex(),)))
               for p in parts]
    out = {}
    texts = {}
    done = 0
    try:
        for future in distributed.as_completed(futures):
            r = future.result()
            done += 1
            i0, i1, j0, j1 = r["piece"]
            for name in _COLUMNS:
                if name not in out:
                    out[name] = np.empty(shape, dtype=r[name].dtype)
                out[name][i0:i1, j0:j1] = r[name]
            if text:
                texts[r["piece"]] = r.pop("csv")
            if on_piece is not None:
                on_piece(r, done, len(parts))
    finally:
        client.cancel(futures)
    # The server echoes each point's grid values: they must be the full grid's, bit for bit.
    want_v = np.repeat(axis_values(*v_axis)[:, None], shape[1], axis=1)
    want_t = np.repeat(axis_values(*t_axis)[None, :], shape[0], axis=0)
    for name, want in (("dtheta1_first", want_v), ("T_set", want_t)):
        if not np.array_equal(out[name].view(np.int64), want.view(np.int64)):
            raise RuntimeError("the servers' %s values differ from the grid's" % name)
    # Pieces are row-major runs of the grid: their lines in piece order are the CSV's.
    return analysis.Sweep(**{k: out[k] for k in _COLUMNS}), [texts[p] for p in parts if text]


_axis = analysis.axis_values


def _g(x):
    """printf's %.17g, with glibc's spelling of NaN."""
    if x != x:
        return "-nan" if math.copysign(1.0, x) < 0 else "nan"
    return "%.17g" % x


CSV_HEADER = "dtheta1_1,tset,outcome,early_contact,dtheta1_2,difference,period,fz_min\n"


def csv(s):
    """The CSV that `wheelgait sweep --out` writes for the same grid (row-major), as a str."""
    return CSV_HEADER + _csv_lines(s)


def _csv_lines(s):
    lines = []
    columns = [getattr(s, k).ravel().tolist() for k in _COLUMNS]
    g = _g
    for v, t, o, e, v2, d, p, f in zip(*columns):
        lines.append("%s,%s,%s,%d,%s,%s,%s,%s\n" % (g(v), g(t), o, e, g(v2), g(d), g(p), g(f)))
    return "".join(lines)


def _dtheta1_of_dtheta_minus(parameters, dtheta_minus):
    """A Dask task: θ̇1⁺ after the Eq. (20) impact from θ̇⁻ (what `wheelgait sweep
    --dtheta-minus` sweeps), from a stride-mode reset on this worker's server."""
    from .env import WheelGaitEnv

    endpoint, curve = local_server()
    with WheelGaitEnv(endpoint, "stride", curve=curve,
                      config={"parameters": dict(parameters or {})}) as env:
        obs, info = env.reset(options={"dtheta_minus": float(dtheta_minus)})
        if info.get("terminated"):
            raise ValueError("--dtheta-minus %r: the Eq. (20) impact does not give a stride "
                             "(%s)" % (dtheta_minus, info.get("outcome")))
        return float(obs[2])


# ---------------------------------------------------------------------------------------------
# python -m wheelgait.distributed sweep

_OUTCOME_ORDER = ("impact", "early_contact", "lift_off", "fall", "scuff", "timeout", "slip",
                  "numerical_error", "step_limit")


def _sweep_parser():
    p = argparse.ArgumentParser(
        prog="python -m wheelgait.distributed sweep",
        description="`wheelgait sweep` over the workers of a Dask cluster: the same options, "
        "the same CSV bytes (--out), the grid split into tasks on every worker's "
        "wheelgait-server (started for the run unless serve() already did).")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, e.g. "
                       "tcp://host:8786")
    where.add_argument("--local", metavar="N", type=int, help="a local cluster of N workers")
    p.add_argument("--out", required=True, help="write every point to this CSV file")
    p.add_argument("--chunk", type=int, help="grid points per task (default: about 4 tasks "
                   "per worker thread, 256 to 16384)")
    p.add_argument("--server", help="wheelgait-server on the workers (default: "
                   "$WHEELGAIT_SERVER, PATH, the build tree)")
    p.add_argument("--threads", type=int, help="each server's threads (default: its worker's)")
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    model = p.add_argument_group("the options of `wheelgait sweep` (same defaults)")
    for name, key in (("phi", "phi"), ("alpha", "alpha"), ("tset", "T_set"), ("mH", "m_H"),
                      ("mL", "m_L"), ("a", "a"), ("b", "b"), ("g", "g"), ("kp", "k_p"),
                      ("kd", "k_d")):
        model.add_argument("--" + name, type=float, dest="p_" + key, metavar="X")
    model.add_argument("--gait", choices=["wheel", "normal"])
    model.add_argument("--controller", choices=["baseline", "none"])
    model.add_argument("--early-contact", choices=["impact", "fail"], default="fail")
    model.add_argument("--lift-off", choices=["fail", "ignore"])
    model.add_argument("--tol", type=float, default=1e-10, metavar="X")
    model.add_argument("--mu", type=float, metavar="X")
    model.add_argument("--t-max", type=float, metavar="X")
    model.add_argument("--dtheta1-min", type=float, metavar="X")
    model.add_argument("--dtheta1-max", type=float, metavar="X")
    model.add_argument("--dtheta1-n", type=int, metavar="N")
    model.add_argument("--tset-min", type=float, default=1.0, metavar="X")
    model.add_argument("--tset-max", type=float, default=1.4, metavar="X")
    model.add_argument("--tset-n", type=int, default=100, metavar="N")
    model.add_argument("--dtheta-minus", type=float, metavar="X")
    return p


def sweep_main(argv):
    p = _sweep_parser()
    args = p.parse_args(argv)
    axis = (args.dtheta1_min, args.dtheta1_max, args.dtheta1_n)
    if args.dtheta_minus is not None and any(v is not None for v in axis):
        p.error("--dtheta-minus and the --dtheta1-* axis are exclusive")
    if args.local is not None and args.local < 1:
        p.error("--local N needs N >= 1")
    parameters = {k[2:]: v for k, v in vars(args).items() if k.startswith("p_") and v is not None}
    for key in ("gait", "controller"):
        if getattr(args, key) is not None:
            parameters[key] = getattr(args, key)
    simulation = {"rtol": args.tol, "atol": args.tol, "early_contact": args.early_contact}
    for key in ("lift_off", "mu", "t_max"):
        if getattr(args, key) is not None:
            simulation[key] = getattr(args, key)
    try:
        out = open(args.out, "w", newline="")
    except OSError as error:
        p.error("--out: cannot write '%s': %s" % (args.out, error.strerror))
    spec = "local:%d" % args.local if args.local is not None else args.scheduler
    with out, Cluster(spec, args.threads, server=args.server) as cluster:
        client = cluster.client
        if args.dtheta_minus is not None:
            first = client.submit(_dtheta1_of_dtheta_minus, parameters, args.dtheta_minus,
                                  pure=False).result()
            v_axis = (first, first, 1)
        else:
            v_axis = (1.0 if axis[0] is None else axis[0], 1.3 if axis[1] is None else axis[1],
                      100 if axis[2] is None else axis[2])
        t_axis = (args.tset_min, args.tset_max, args.tset_n)
        show = not args.no_progress and sys.stderr.isatty()

        def progress(r, done, total):
            if show:
                sys.stderr.write("\r%d/%d tasks" % (done, total) + ("\n" if done == total
                                                                     else ""))
                sys.stderr.flush()

        workers = len(client.nthreads())
        t0 = time.monotonic()
        s = sweep_csv(client, out, dtheta1_first=v_axis, T_set=t_axis, parameters=parameters,
                      simulation=simulation, chunk=args.chunk, on_piece=progress)
        seconds = time.monotonic() - t0
    _summary(s, workers, seconds, args.json)
    return 0


def _summary(s, workers, seconds, as_json):
    """The summary `wheelgait sweep` prints, with workers for threads."""
    outcome = s.outcome.ravel()
    counts = {o: int((outcome == o).sum()) for o in _OUTCOME_ORDER}
    impact = outcome == "impact"
    flagged = int((impact & s.early_contact.ravel()).sum())
    n = outcome.size
    if as_json:
        print(json.dumps({"points": n, "workers": workers, "seconds": round(seconds, 6),
                          "counts": counts, "impact_with_early_contact": flagged}))
        return
    print("%d points (%d x %d) on %d workers in %.3f s" % (n, s.outcome.shape[0],
                                                           s.outcome.shape[1], workers, seconds))
    for o in _OUTCOME_ORDER:
        if counts[o]:
            print("  %-16s %8d  %5.1f%%" % (o, counts[o], 100.0 * counts[o] / n))
    if flagged:
        print("  (%d of the impacts landed before T_set)" % flagged)
    if impact.any():
        d = np.abs(s.difference.ravel())
        k = int(np.flatnonzero(impact)[np.argmin(d[impact])])
        print("smallest |dtheta1^(2) - dtheta1^(1)| = %.3g at dtheta1^(1) = %.6g, T_set = %.6g"
              % (d[k], s.dtheta1_first.ravel()[k], s.T_set.ravel()[k]))


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: python -m wheelgait.distributed sweep (--scheduler ADDRESS | --local N) "
              "--out FILE [the options of wheelgait sweep]\n\n" + __doc__.split("\n\n")[0])
        return 0 if argv else 2
    if argv[0] != "sweep":
        print("python -m wheelgait.distributed: unknown command %r (commands: sweep)" % argv[0],
              file=sys.stderr)
        return 2
    try:
        return sweep_main(argv[1:])
    except (InvalidArgument, ValueError, FileNotFoundError) as error:
        print("python -m wheelgait.distributed sweep: %s" % error, file=sys.stderr)
        return 2


if __name__ == "__main__":
    # Run through the package's module, so that what travels to the workers (the plugin, the
    # task functions) is wheelgait.distributed's, importable there, not this __main__'s.
    from wheelgait.distributed import main as _main

    sys.exit(_main())
