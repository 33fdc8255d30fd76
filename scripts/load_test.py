#!/usr/bin/env python3
"""Load test of wheelgait-server: N client processes x K requests, every reply checked.

Starts its own server (build/bin/wheelgait-server on an ipc endpoint under build/), runs N client
processes that each open a session, create a tick-mode environment and send K requests (steps,
and a get_state every 100), one at a time, over a DEALER socket. Every reply is checked against
its request (request_id, session, sequence echoed, the payload asked for) and against a
single-client twin: before the load, one client runs each of the S seeds alone and records a
digest of every reply payload; under load, client i (seed i % S) must reproduce its twin reply for
reply. Lost = no reply within --timeout; duplicated = a second reply to a request, or any stray
message after the last one; misrouted = a reply naming another request, session or sequence, or a
payload that differs from the twin. Prints throughput, latency p50/p99 and the server's RSS
before, during (peak of 0.2 s samples) and after. Bounded: --requests per client and --max-seconds
in all. Exit status 0 only with 0 lost, duplicated and misrouted replies.

  /usr/bin/python3 scripts/load_test.py --clients 64 --requests 10000
"""
import argparse
import hashlib
import math
import multiprocessing as mp
import os
import pathlib
import signal
import struct
import subprocess
import sys
import threading
import time

REPO = pathlib.Path(__file__).resolve().parent.parent


def load_pb2(build):
    sys.path.insert(0, str(build / "python"))
    import wheelgait_pb2  # noqa: E402

    return wheelgait_pb2


def rss_kb(pid):
    try:
        with open("/proc/%d/status" % pid) as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return 0
    return 0


class Conn:
    """One DEALER connection with one session (frames: [empty, body])."""

    def __init__(self, pb, endpoint, timeout_ms):
        import zmq

        self.zmq = zmq
        self.pb = pb
        self.ctx = zmq.Context()
        self.s = self.ctx.socket(zmq.DEALER)
        self.s.setsockopt(zmq.LINGER, 0)
        self.s.connect(endpoint)
        self.timeout_ms = timeout_ms
        self.session = 0
        self.sequence = 0
        self.next_id = 0

    def recv(self, timeout_ms):
        if not self.s.poll(timeout_ms):
            return None
        frames = self.s.recv_multipart()
        r = self.pb.Response()
        r.ParseFromString(frames[-1])
        return r

    def call(self, q):
        self.next_id += 1
        self.sequence += 1
        q.request_id = self.next_id
        q.session = self.session
        q.sequence = self.sequence
        self.s.send_multipart([b"", q.SerializeToString()])
        return self.recv(self.timeout_ms)

    def close(self):
        self.s.close(0)
        self.ctx.term()


def action(k):
    return 0.1 * math.sin(0.37 * k)


def payload_digest(r):
    """Digest of what the reply says about the environment (not the envelope)."""
    if r.HasField("step"):
        s = r.step
        data = (b"s" + struct.pack("<%dd" % len(s.observation), *s.observation) +
                struct.pack("<%dd" % len(s.reward), *s.reward) +
                repr((list(s.terminated), list(s.truncated), list(s.autoreset))).encode())
    elif r.HasField("get_state"):
        data = b"g" + repr(list(r.get_state.checksums)).encode()
    else:
        data = b"e" + r.SerializeToString()
    return hashlib.blake2b(data, digest_size=8).digest()


def run_client(args, seed, twin, out_queue, index):
    """Client `index`: returns counts and latencies via out_queue."""
    pb = load_pb2(pathlib.Path(args.build))
    conn = Conn(pb, args.endpoint, args.timeout * 1000)
    res = {"index": index, "lost": 0, "dup": 0, "misrouted": 0, "errors": 0, "lat": [],
           "digests": [], "first_error": ""}
    try:
        q = pb.Request()
        q.handshake.protocol_version = 1
        q.handshake.protocol_minor = 1
        q.handshake.client_name = "load-%d" % index
        conn.next_id += 1
        q.request_id = conn.next_id
        conn.s.send_multipart([b"", q.SerializeToString()])
        r = conn.recv(args.timeout * 1000)
        if r is None or not r.HasField("handshake"):
            res["lost"] += 1
            res["first_error"] = "handshake: %s" % r
            return
        conn.session = r.handshake.session
        q = pb.Request()
        q.create.num_envs = 1
        q.create.action_mode = pb.ACTION_MODE_TICK
        r = conn.call(q)
        handle = r.create.handle
        q = pb.Request()
        q.reset.handle = handle
        q.reset.seeds.append(seed)
        conn.call(q)
        deadline = time.monotonic() + args.max_seconds
        for k in range(args.requests):
            if time.monotonic() > deadline:
                break
            q = pb.Request()
            if k % 100 == 99:
                q.get_state.handle = handle
                want = "get_state"
            else:
                q.step.handle = handle
                q.step.actions.append(action(k))
                want = "step"
            t0 = time.perf_counter()
            r = conn.call(q)
            res["lat"].append(time.perf_counter() - t0)
            if r is None:
                res["lost"] += 1
                res["first_error"] = res["first_error"] or "request %d: no reply" % k
                # Drain a late reply so the next one is not counted as misrouted.
                late = conn.recv(args.timeout * 1000)
                if late is not None and late.request_id != conn.next_id:
                    res["dup"] += 1
                continue
            ok = (r.request_id == conn.next_id and r.session == conn.session and
                  r.sequence == conn.sequence and r.HasField(want))
            if r.HasField("error"):
                res["errors"] += 1
            d = payload_digest(r)
            if twin is not None and (k >= len(twin) or twin[k] != d):
                ok = False
            if not ok:
                res["misrouted"] += 1
                res["first_error"] = res["first_error"] or "request %d: %s" % (k, str(r)[:200])
            res["digests"].append(d)
        stray = conn.recv(300)
        while stray is not None:
            res["dup"] += 1
            stray = conn.recv(100)
    finally:
        conn.close()
        if twin is not None:
            res["digests"] = []
        out_queue.put(res)


def hwm_kb(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    return 0


def fresh_client_ms(pb, endpoint):
    """A new client's (handshake + create, then reset + one step) [ms]; None: no reply in 5 s."""
    t0 = time.perf_counter()
    c = Conn(pb, endpoint, 5000)
    try:
        q = pb.Request()
        q.handshake.protocol_version = 1
        q.handshake.protocol_minor = 1
        c.s.send_multipart([b"", q.SerializeToString()])
        r = c.recv(5000)
        if r is None:
            return None
        c.session = r.handshake.session
        q = pb.Request()
        q.create.num_envs = 1
        r = c.call(q)
        if r is None or not r.HasField("create"):
            return None
        created = (time.perf_counter() - t0) * 1e3
        h = r.create.handle
        q = pb.Request()
        q.reset.handle = h
        c.call(q)
        q = pb.Request()
        q.step.handle = h
        q.step.actions.append(1.12842)
        r = c.call(q)
        if r is None or not r.HasField("step"):
            return None
        return created, (time.perf_counter() - t0) * 1e3
    finally:
        c.close()


def abuse(args):
    """The attacks of issue 12, each against a fresh server: refused or bounded, a fresh client
    served meanwhile, the server's peak RSS growth per request byte."""
    pb = load_pb2(pathlib.Path(args.build))
    rows = []

    def degenerate_create(c):
        q = pb.Request()
        p = q.create.config.parameters
        p.m_H, p.b, p.g = 3.05e-5, 4.1e-25, 2.0
        q.create.num_envs = 1
        return q

    def heavy_step(c):
        # Valid but as slow as the ranges allow: 4096 strides at h_max = 1e-4, tolerance 1e-12.
        q = pb.Request()
        q.create.num_envs = 4096
        q.create.config.simulation.h_max = 1e-4
        q.create.config.simulation.rtol = 1e-12
        q.create.config.simulation.atol = 1e-12
        q.create.config.parameters.k_d = 1000
        r = c.call(q)
        q = pb.Request()
        q.reset.handle = r.create.handle
        c.call(q)
        q = pb.Request()
        q.step.handle = r.create.handle
        q.step.actions.extend([1.12842] * 4096)
        return q

    def empty_blobs(c):
        q = pb.Request()
        q.set_state.handle = 1
        q.set_state.states.extend([b""] * 2000000)
        return q

    def big_actions(c):
        q = pb.Request()
        q.step.handle = 1
        q.step.actions.extend([1.0] * (2 * 1024 * 1024 - 64))  # ~16 MiB
        return q

    def big_seeds(c):
        q = pb.Request()
        q.reset.handle = 1
        q.reset.seeds.extend([1] * (4 * 1024 * 1024))  # 4 MiB of 1-byte varints
        return q

    def max_set_state(c):
        # The largest valid set_state: 4096 real blobs (refused by the MAC: forged).
        q = pb.Request()
        q.create.num_envs = 4096
        r = c.call(q)
        q = pb.Request()
        q.reset.handle = r.create.handle
        c.call(q)
        q = pb.Request()
        q.get_state.handle = r.create.handle
        st = c.call(q).get_state
        q = pb.Request()
        q.set_state.handle = r.create.handle
        q.set_state.states.extend(st.states)
        return q

    cases = [("degenerate parameters (m_H 3.05e-5, b 4.1e-25, g 2)", degenerate_create, None),
             ("4096 slowest valid strides (h_max 1e-4, tol 1e-12, k_d 1e3)", heavy_step, None),
             ("set_state of 2e6 empty blobs (4 MiB)", empty_blobs, None),
             ("step of 2e6 actions (16 MiB)", big_actions, None),
             ("reset of 4e6 one-byte seeds (4 MiB)", big_seeds, None),
             ("valid set_state of 4096 blobs", max_set_state, None),
             ("256 frames of 1 MiB", None, "frames")]
    for name, make, special in cases:
        endpoint = "ipc://%s/abuse-%d.sock" % (args.build, os.getpid())
        a = argparse.Namespace(**vars(args))
        a.endpoint = endpoint
        server = start_server(a)
        try:
            c = Conn(pb, endpoint, 120000)
            q = pb.Request()
            q.handshake.protocol_version = 1
            q.handshake.protocol_minor = 1
            c.s.send_multipart([b"", q.SerializeToString()])
            c.session = c.recv(5000).handshake.session
            # Sessions go round-robin over the workers: the fresh client gets the other one.
            if special == "frames":
                body_size = 256 * (1 << 20)
                frames = [b"x" * (1 << 20)] * 256
                before = hwm_kb(server.pid), rss_kb(server.pid)
                t0 = time.perf_counter()
                c.s.send_multipart(frames)
            else:
                q = make(c)
                c.next_id += 1
                c.sequence += 1
                q.request_id, q.session, q.sequence = c.next_id, c.session, c.sequence
                body = q.SerializeToString()
                body_size = len(body)
                time.sleep(0.3)
                before = hwm_kb(server.pid), rss_kb(server.pid)
                t0 = time.perf_counter()
                c.s.send_multipart([b"", body])
            time.sleep(0.05)
            fresh = fresh_client_ms(pb, endpoint)
            r = c.recv(120000)
            took = (time.perf_counter() - t0) * 1e3
            after_hwm = hwm_kb(server.pid)
            time.sleep(0.5)
            after_rss = rss_kb(server.pid)
            growth = max(0, after_hwm - max(before[0], before[1])) * 1024
            if r is None:
                outcome = "no reply"
            elif r.HasField("error"):
                outcome = "%s: %s" % (pb.StatusCode.Name(r.error.code), r.error.message[:90])
            else:
                outcome = "served"
            rows.append((name, body_size, outcome, took, fresh, growth, before[1], after_rss))
            c.close()
        finally:
            server.send_signal(signal.SIGTERM)
            server.wait(10)
    ok = True
    for name, size, outcome, took, fresh, growth, rss0, rss1 in rows:
        big = size >= 1 << 20  # the ratio means something for large requests only
        ratio = growth / size
        print("%s, %.2f MB:\n  %s after %.0f ms; fresh client %s; peak RSS growth %.1f MB%s; "
              "RSS %.1f -> %.1f MB" % (
                  name, size / 1e6, outcome, took,
                  "handshake + create in %.0f ms (+ reset + step: %.0f ms)" % fresh
                  if fresh is not None else "NOT served",
                  growth / 1e6, " = %.2fx the request" % ratio if big else "", rss0 / 1024,
                  rss1 / 1024))
        ok = ok and fresh is not None and fresh[0] < 100 and (not big or ratio <= 4)
    return 0 if ok else 1


def start_server(args):
    exe = pathlib.Path(args.build) / "bin" / "wheelgait-server"
    cmd = ["nice", "-n", str(args.nice), str(exe), "--bind", args.endpoint, "--threads",
           str(args.threads), "--max-sessions", str(args.clients + 8), "--log-level", "warn"]
    if args.request_deadline:
        cmd += ["--request-deadline", str(args.request_deadline)]
    proc = subprocess.Popen(cmd)
    time.sleep(0.5)
    return proc


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--clients", type=int, default=8)
    p.add_argument("--requests", type=int, default=1000, help="per client")
    p.add_argument("--seeds", type=int, default=4, help="distinct twins")
    p.add_argument("--threads", type=int, default=2, help="server worker threads")
    p.add_argument("--timeout", type=int, default=30, help="seconds per reply")
    p.add_argument("--max-seconds", type=float, default=900, help="bound on the client loops")
    p.add_argument("--nice", type=int, default=10)
    p.add_argument("--build", default=str(REPO / "build"))
    p.add_argument("--endpoint", default="")
    p.add_argument("--abuse", action="store_true",
                   help="instead of the load: the attacks of issue 12, one fresh server each")
    p.add_argument("--request-deadline", type=int, default=0, help="server option, ms")
    args = p.parse_args()
    if args.abuse:
        return abuse(args)
    if not args.endpoint:
        args.endpoint = "ipc://%s/load-test-%d.sock" % (args.build, os.getpid())
    server = start_server(args)
    try:
        rss_before = rss_kb(server.pid)
        # Twins: one client alone per seed.
        ctx = mp.get_context("fork")
        q = ctx.Queue()
        twins = {}
        for s in range(args.seeds):
            run_client(args, s, None, q, -1 - s)
            r = q.get()
            if r["lost"] or r["misrouted"]:
                print("twin %d failed: %s" % (s, r["first_error"]))
                return 1
            twins[s] = r["digests"]
        rss_twins = rss_kb(server.pid)
        peak = [rss_twins]
        stop = threading.Event()

        def sample():
            while not stop.is_set():
                peak[0] = max(peak[0], rss_kb(server.pid))
                time.sleep(0.2)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        t0 = time.monotonic()
        procs = [ctx.Process(target=run_client, args=(args, i % args.seeds, twins[i % args.seeds],
                                                      q, i)) for i in range(args.clients)]
        for pr in procs:
            pr.start()
        results = [q.get() for _ in procs]
        wall = time.monotonic() - t0
        for pr in procs:
            pr.join()
        stop.set()
        sampler.join()
        time.sleep(1.0)
        rss_after = rss_kb(server.pid)
        lat = sorted(x for r in results for x in r["lat"])
        total = len(lat)
        lost = sum(r["lost"] for r in results)
        dup = sum(r["dup"] for r in results)
        mis = sum(r["misrouted"] for r in results)
        errs = sum(r["errors"] for r in results)
        pct = lambda f: lat[min(total - 1, int(f * total))] * 1e3 if total else float("nan")
        print("load test: %d clients x %d requests (%d replies checked) in %.1f s, %d server threads"
              % (args.clients, args.requests, total, wall, args.threads))
        print("  lost %d, duplicated %d, misrouted %d, error replies %d" % (lost, dup, mis, errs))
        print("  throughput %.0f requests/s, latency p50 %.2f ms, p99 %.2f ms"
              % (total / wall, pct(0.5), pct(0.99)))
        print("  server RSS: before %.1f MB, after twins %.1f MB, peak during %.1f MB, after %.1f MB"
              % (rss_before / 1024, rss_twins / 1024, peak[0] / 1024, rss_after / 1024))
        for r in results:
            if r["first_error"]:
                print("  client %d: %s" % (r["index"], r["first_error"]))
                break
        return 0 if (lost == 0 and dup == 0 and mis == 0 and total == args.clients * args.requests) else 1
    finally:
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(10)
        except subprocess.TimeoutExpired:
            server.kill()


if __name__ == "__main__":
    sys.exit(main())
