#!/usr/bin/env python3
"""Fault test of wheelgait-server: clients killed and stopped, the server stopped under load and
restarted, a client resuming from its state blobs.

Phases (each prints PASS/FAIL with its numbers; exit status 0 only if all pass):
  1. SIGKILL a client in the middle of its requests: a fresh client is served at once.
  2. SIGSTOP a client for longer than the heartbeat timeout (5 s): others are served meanwhile;
     after SIGCONT it retries (same session and sequence) and finishes with the same states as
     a twin that ran undisturbed.
  3. SIGTERM the server under load (8 clients): it exits 0 within 5 s; every client gets a reply
     (a result or UNAVAILABLE) or a timeout, none hangs.
  4. Restart with the same --state-key: a client restores the blobs it saved before the SIGTERM
     and continues; its states equal those of a twin that ran the whole way uninterrupted.

  /usr/bin/python3 scripts/fault_test.py
"""
import multiprocessing as mp
import os
import pathlib
import signal
import subprocess
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import load_test  # noqa: E402  (Conn, load_pb2, REPO)

BUILD = load_test.REPO / "build"
PB = load_test.load_pb2(BUILD)
ENDPOINT = "ipc://%s/fault-test-%d.sock" % (BUILD, os.getpid())
KEY = BUILD / ("fault-test-%d.key" % os.getpid())
STEPS = 400


def start_server():
    exe = BUILD / "bin" / "wheelgait-server"
    proc = subprocess.Popen(["nice", "-n", "10", str(exe), "--bind", ENDPOINT, "--threads", "2",
                             "--state-key", str(KEY), "--log-level", "warn"])
    time.sleep(0.5)
    return proc


class Client(load_test.Conn):
    def __init__(self, timeout_ms=5000):
        super().__init__(PB, ENDPOINT, timeout_ms)

    def matching(self, request_id):
        """The next reply to `request_id` (late replies to earlier tries are skipped)."""
        while True:
            r = self.recv(self.timeout_ms)
            if r is None or r.request_id == request_id:
                return r

    def call_retry(self, q, tries=10):
        """Lazy Pirate: resend the same bytes (session, sequence) until its reply comes."""
        self.next_id += 1
        self.sequence += 1
        q.request_id, q.session, q.sequence = self.next_id, self.session, self.sequence
        self.s.send_multipart([b"", q.SerializeToString()])
        for attempt in range(tries + 1):
            r = self.matching(q.request_id)
            if r is not None:
                return r
            self.s.send_multipart([b"", q.SerializeToString()])
        return None

    def open(self, seed=3):
        q = PB.Request()
        q.handshake.protocol_version = 1
        q.handshake.protocol_minor = 1
        q.request_id = 1
        q.handshake.nonce = int.from_bytes(os.urandom(8), "little") | 1  # idempotent retries
        r = None
        for _ in range(10):
            self.s.send_multipart([b"", q.SerializeToString()])
            r = self.recv(self.timeout_ms)
            if r is not None:
                break
        self.session = r.handshake.session
        q = PB.Request()
        q.create.num_envs = 2
        q.create.action_mode = PB.ACTION_MODE_TICK
        self.handle = self.call_retry(q).create.handle
        q = PB.Request()
        q.reset.handle = self.handle
        q.reset.seeds.extend([seed, seed + 1])
        self.call_retry(q)

    def step(self, k):
        q = PB.Request()
        q.step.handle = self.handle
        q.step.actions.extend([load_test.action(k), -load_test.action(k)])
        return self.call_retry(q)

    def state(self):
        q = PB.Request()
        q.get_state.handle = self.handle
        return self.call_retry(q).get_state


def twin_checksums(steps):
    c = Client()
    c.open()
    for k in range(steps):
        c.step(k)
    sums = list(c.state().checksums)
    c.close()
    return sums


def fresh_client_latency():
    t0 = time.monotonic()
    c = Client(2000)
    c.open()
    c.step(0)
    c.close()
    return time.monotonic() - t0


def stepper(steps, progress, blobs_path=None, result=None):
    try:
        stepper_body(steps, progress, blobs_path, result)
    except Exception as e:  # a server gone mid-call: reported as a timeout
        if result is not None:
            result.put(("stopped", progress.value, -1, repr(e)))


def stepper_body(steps, progress, blobs_path, result):
    c = Client(2000)
    c.open()
    for k in range(steps):
        r = c.step(k)
        if r is None or r.HasField("error"):
            if result is not None:
                result.put(("stopped", k, r.error.code if r is not None else -1))
            return
        progress.value = k + 1
        if blobs_path and (k + 1) % 50 == 0:
            st = c.state()
            tmp = str(blobs_path) + ".tmp"
            with open(tmp, "wb") as f:
                f.write(("%d\n" % (k + 1)).encode() + st.SerializeToString())
            os.replace(tmp, blobs_path)
    if result is not None:
        result.put(("done", steps, list(c.state().checksums)))
    c.close()


def main():
    KEY.write_bytes(os.urandom(32))
    ctx = mp.get_context("fork")
    failures = 0
    server = start_server()
    try:
        want = twin_checksums(STEPS)
        # 1. SIGKILL a client mid-run.
        prog = ctx.Value("i", 0)
        p = ctx.Process(target=stepper, args=(100000, prog))
        p.start()
        while prog.value < 50:
            time.sleep(0.01)
        os.kill(p.pid, signal.SIGKILL)
        p.join()
        lat = fresh_client_latency()
        ok = server.poll() is None and lat < 1.0
        failures += not ok
        print("1. SIGKILL a client after %d steps: server alive, a fresh client served in %.0f ms: %s"
              % (prog.value, lat * 1e3, "PASS" if ok else "FAIL"))
        # 2. SIGSTOP past the heartbeat.
        prog = ctx.Value("i", 0)
        res = ctx.Queue()
        p = ctx.Process(target=stepper, args=(STEPS, prog, None, res))
        p.start()
        while prog.value < 100:
            time.sleep(0.01)
        os.kill(p.pid, signal.SIGSTOP)
        time.sleep(7)
        lat = fresh_client_latency()
        os.kill(p.pid, signal.SIGCONT)
        out = res.get(timeout=120)
        p.join()
        ok = out[0] == "done" and out[2] == want and lat < 1.0
        failures += not ok
        print("2. SIGSTOP a client for 7 s: others served in %.0f ms meanwhile; it resumed and "
              "finished with its twin's states: %s" % (lat * 1e3, "PASS" if ok else "FAIL %s" % (out,)))
        # 3. SIGTERM under load.
        blobs = BUILD / ("fault-test-%d.blobs" % os.getpid())
        res = ctx.Queue()
        progs = [ctx.Value("i", 0) for _ in range(8)]
        procs = [ctx.Process(target=stepper, args=(100000, progs[i], blobs if i == 0 else None, res))
                 for i in range(8)]
        for q in procs:
            q.start()
        while progs[0].value < 120 or min(p.value for p in progs) < 20:
            time.sleep(0.01)
        t0 = time.monotonic()
        server.send_signal(signal.SIGTERM)
        rc = server.wait(10)
        stop_s = time.monotonic() - t0
        outs = [res.get(timeout=30) for _ in procs]
        for q in procs:
            q.join()
        codes = sorted(set(o[2] for o in outs if o[0] == "stopped"))
        ok = rc == 0 and stop_s < 5 and len(outs) == 8
        failures += not ok
        print("3. SIGTERM under load (8 clients): exit %d in %.2f s; client endings (status codes, "
              "-1 = timeout): %s: %s" % (rc, stop_s, codes, "PASS" if ok else "FAIL"))
        # 4. Restart with the same key and resume from the blobs.
        server = start_server()
        head, _, body = blobs.read_bytes().partition(b"\n")
        done = int(head)
        saved = PB.GetStateResponse()
        saved.ParseFromString(body)
        c = Client()
        c.open()
        q = PB.Request()
        q.set_state.handle = c.handle
        q.set_state.states.extend(saved.states)
        r = c.call_retry(q)
        restored = list(r.set_state.checksums) == list(saved.checksums)
        for k in range(done, STEPS):
            c.step(k)
        got = list(c.state().checksums)
        c.close()
        ok = restored and got == want
        failures += not ok
        print("4. restart with the same --state-key: restored %d blobs after step %d, continued to "
              "%d: states equal the uninterrupted twin's: %s" % (len(saved.states), done, STEPS,
                                                                 "PASS" if ok else "FAIL"))
        blobs.unlink()
    finally:
        if server.poll() is None:
            server.send_signal(signal.SIGTERM)
            server.wait(10)
        KEY.unlink()
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
