#!/usr/bin/env python3
"""The baseline controller benchmark: strides until failure under the paper's controller.

For two gaits, the Table II gait (φ 0.05, α 0.5, θ̇⁻ 1.5) and the Fig. 7 gait (α 0.55, θ̇⁻
1.76674), this walks the paper's start (Eq. 20) and 256 seeded noisy starts (θ̇⁻ ± 0.1 rad/s, each
leg's rate ± 0.05 rad/s more, uniform) in stride mode until each fails or reaches the cap of
1,000 strides, with one T_set per stride chosen by:

  fixed           the paper's constant T_set (Table II as printed, 1.12842, and the fixed point
                  T* = 1.1284205476 solved by the server; Fig. 7: 1.08752)
  deadbeat        the analytic deadbeat correction from the return map P(x, T_set) on the
                  post-impact section x = (θ1, θ̇1, θ̇2): T_set = T0 - wᵀJ(x - x*) / wᵀb, which
                  cancels the unstable mode (left eigenvector w of J = ∂P/∂x, the multiplier of
                  the period-1 orbit x*) to first order, with b = ∂P/∂T_set = (I - J) dx*/dT_set.
                  x*, J and dx*/dT_set come from the server's fixed-point and multiplier answers.
  deadbeat θ̇1     Table II only: the same law reduced to θ̇1 (example.py's form,
                  T_set = T* - K (θ̇1 - θ̇1*), K from the same answers)
  policy          a saved policy (--policy FILE): learn_stride.py's linear T_set policy, or a
                  tick-mode residual policy of learn_tick.py (ARS or PPO) or
                  residual_deadbeat.py, walked in tick mode (its hold, its u_max) on the same
                  starts, with the same parameters and tolerance, on top of the printed
                  T_set = 1.12842 (the learners train and evaluate at the environment's
                  default 1e-8, so their counts here can differ from their own evaluation's)

It prints and writes the median, quartiles and the outcomes that ended the walks as a Markdown
table (--out DIR: baseline.md, baseline.json) and a survival plot (--plot, default
DIR/baseline.png). Simulation tolerance 1e-10 (the analysis default; at the environment's
former default 1e-6 the printed T_set failed in stride 11 rather than the reference's 10).

Usage (a server from the README running):
  /usr/bin/python3 clients/python/examples/baseline.py [--endpoint tcp://127.0.0.1:5555]
      [--seed 4294967296] [--policy results/learn_stride_tset.json] [--out DIR]
      [--plot FILE] [--quick]
"""
import argparse
import json
import pathlib
import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

try:
    import wheelgait
except ImportError:  # run from a checkout without the package installed
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
    import wheelgait

HERE = pathlib.Path(__file__).resolve().parent
GAITS = {
    "table2": {"title": "Table II gait (φ 0.05, α 0.5, θ̇⁻ 1.5)", "phi": 0.05, "alpha": 0.5,
               "dtheta_minus": 1.5, "T_set": 1.12842, "solve_T_set": True},
    "fig7": {"title": "Fig. 7 gait (φ 0.05, α 0.55, θ̇⁻ 1.76674)", "phi": 0.05, "alpha": 0.55,
             "dtheta_minus": 1.76674, "T_set": 1.08752, "solve_T_set": False},
}
NOISE = {"dtheta_minus": 0.1, "dtheta": 0.05}
FORMAT = "wheelgait-linear-policy-1"  # learn_stride.py's saved policy
TOL = 1e-10
FD_T_SET = 1e-5  # step of dx*/dT_set


class Progress:
    """Progress lines with the elapsed time and what is left."""

    def __init__(self, tasks):
        self.left = list(tasks)
        self.start = time.monotonic()

    def note(self, text):
        print("[%7.1f s] %s" % (time.monotonic() - self.start, text), flush=True)

    def done(self, task, text):
        self.left.remove(task)
        self.note("%s: %s; left: %s" % (task, text, ", ".join(self.left) or "nothing"))


# ---------------------------------------------------------------------------------------------
# The return map's derivatives from the server.

def _orbit(client, gait, T_set, guess=None):
    """(keywords of the request, T_set, x* on the section) of a period-1 orbit: the T_set solve
    from the gait's Eq. (20) start, or the orbit at fixed T_set from guess."""
    request = {"parameters": {"phi": gait["phi"], "alpha": gait["alpha"]}, "T_set": T_set}
    if guess is None:
        request.update(solve_T_set=True, dtheta_minus=gait["dtheta_minus"])
    else:
        request["guess"] = [float(v) for v in guess]
    orbit = wheelgait.analysis.fixed_point(client, **request)
    if not orbit.converged:
        raise RuntimeError("no period-1 orbit near T_set = %g: %s" % (T_set, orbit.message))
    state = orbit.states[0]
    return request, orbit.T_set, np.array([state[0], state[2], state[3]])


def _settled_guess(client, gait, strides=60):
    """Mean of the last two post-impact states of a fixed-T_set rollout: near the period-1 orbit
    of a period-doubled gait (the Fig. 7 gait settles on its period-2 orbit around it)."""
    env = wheelgait.WheelGaitEnv(client.endpoint, action_mode="stride", config=_config(gait))
    obs, _ = env.reset(seed=0)
    last = [obs]
    for _ in range(strides):
        obs, _, terminated, truncated, _ = env.step([gait["T_set"]])
        if terminated or truncated:
            break
        last = [last[-1], obs]
    env.close()
    x = np.mean(last, axis=0)
    return np.array([x[0], x[2], x[3]])


def deadbeat_law(client, gait):
    """x*, T0, the gain vector g (T_set = T0 + g·(x - x*)) and the multipliers, from the server."""
    if gait["solve_T_set"]:
        _, T0, x_star = _orbit(client, gait, 1.1)
    else:
        T0 = gait["T_set"]
        _, _, x_star = _orbit(client, gait, T0, _settled_guess(client, gait))
    request, _, x_star = _orbit(client, gait, T0, x_star)
    J = wheelgait.analysis.multipliers(client, fd_step=1e-6, **request).jacobian
    _, _, x_plus = _orbit(client, gait, T0 + FD_T_SET, x_star)
    _, _, x_minus = _orbit(client, gait, T0 - FD_T_SET, x_star)
    b = (np.eye(3) - J) @ (x_plus - x_minus) / (2 * FD_T_SET)  # ∂P/∂T_set
    values, vectors = np.linalg.eig(J.T)
    k = int(np.argmax(np.abs(values)))
    w = np.real(vectors[:, k])  # left eigenvector of the unstable multiplier
    g = -(w @ J) / (w @ b)
    return {"T0": T0, "x_star": x_star, "gain": g, "jacobian": J, "b": b,
            "multiplier": complex(values[k])}


# ---------------------------------------------------------------------------------------------
# Controllers: observation rows [θ1, θ2, θ̇1, θ̇2] -> T_set per row.

def fixed(T_set):
    return lambda obs: np.full((len(obs), 1), T_set)


def section_law(law, coefficients=None):
    g = law["gain"] if coefficients is None else coefficients

    def act(obs):
        x = obs[:, [0, 2, 3]] - law["x_star"]
        return (law["T0"] + x @ g)[:, None]
    return act


def rate_law(law):
    """The section law on θ̇1 alone: on the Eq. (20) family θ̇2 = c θ̇1 and θ1 = -α/2."""
    c = law["x_star"][2] / law["x_star"][1]
    K = law["gain"][1] + c * law["gain"][2]
    return section_law(law, np.array([0.0, K, 0.0])), K


class TickPolicy:
    """A saved tick-mode residual policy, walked by learn_tick's TickWalker on top of the
    paper's controller at the printed T_set: learn_tick.py's and residual_deadbeat.py's linear
    format "wheelgait-tick-policy-1" (u = clip(u_max W[j] [(x⁺ - mean) / std, 1]) per hold j of
    the stride) or ppo_tick.py's MLP format "wheelgait-tick-mlp-policy-1" (on the tick
    observation and x⁺)."""

    mode = "tick"

    def __init__(self, path, raw):
        sys.path.insert(0, str(HERE))
        import learn_tick  # the examples' own modules (numpy only, torch is not needed)
        import ppo_tick
        if raw.get("mode") != "tick":
            raise ValueError("%s: not a tick policy (mode %r)" % (path, raw.get("mode")))
        if raw.get("format") == learn_tick.POLICY_FORMAT:
            act, raw = learn_tick.load_policy(path)
            self.walker, self.walk_act = learn_tick.TickWalker, lambda p, j: act(p[0], j[0])[None]
        elif raw.get("format") == ppo_tick.POLICY_FORMAT:
            act, raw = ppo_tick.load_policy(path)
            self.walker = ppo_tick.ObservingWalker
            self.walk_act = lambda o, p, j: act(o[0], p[0])[None]
        else:
            raise ValueError("%s: tick policy format %r is neither %r nor %r" % (
                path, raw.get("format"), learn_tick.POLICY_FORMAT, ppo_tick.POLICY_FORMAT))
        self.hold, self.u_max = int(raw["hold"]), float(raw["u_max"])
        self.gait = raw.get("gait", "table2")  # the tick learners train on the Table II gait
        self.path = pathlib.Path(path)
        self.action_names = ["u_residual"]


def load_policy_file(path):
    """A --policy FILE: a TickPolicy for mode "tick", else a LinearPolicy."""
    path = pathlib.Path(path)
    if path.suffix == ".json":
        raw = json.loads(path.read_text())
        if raw.get("mode") == "tick":
            return TickPolicy(path, raw)
    return LinearPolicy(path)


class LinearPolicy:
    """A saved linear policy on normalized observations (Mania et al., 2018), the format of
    learn_stride.py's docstring: action = clip(M (obs - mean) / std + offset, low, high), from JSON
    (or .npz) with keys M, mean, std and optionally offset, low, high, action_names (["T_set"] or
    ["T_set", "alpha"]), format "wheelgait-linear-policy-1", mode "stride", gait (default
    "table2", the gait learn_stride.py trains on)."""

    def __init__(self, path):
        path = pathlib.Path(path)
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                raw = {k: data[k].tolist() for k in data.files}
        else:
            raw = json.loads(path.read_text())
        missing = [k for k in ("M", "mean", "std") if k not in raw]
        if missing:
            raise ValueError("%s: policy lacks %s (has %s)" % (path, ", ".join(missing),
                                                               ", ".join(sorted(raw))))
        self.M = np.atleast_2d(np.asarray(raw["M"], dtype=float))
        self.mean = np.asarray(raw["mean"], dtype=float)
        self.std = np.asarray(raw["std"], dtype=float)
        self.offset = np.asarray(raw.get("offset", np.zeros(len(self.M))), dtype=float)
        self.low = np.asarray(raw.get("low", [-np.inf] * len(self.M)), dtype=float)
        self.high = np.asarray(raw.get("high", [np.inf] * len(self.M)), dtype=float)
        self.action_names = list(raw.get("action_names", ["T_set", "alpha"][:len(self.M)]))
        self.gait = raw.get("gait", "table2")  # learn_stride.py trains on the Table II gait
        self.path = path
        if raw.get("format", FORMAT) != FORMAT or raw.get("mode", "stride") != "stride":
            raise ValueError("%s: not a %s stride policy (format %r, mode %r)" % (
                path, FORMAT, raw.get("format"), raw.get("mode")))
        if self.M.shape[1] != len(self.mean) or len(self.std) != len(self.mean):
            raise ValueError("%s: M is %s but mean has %d entries" % (path, self.M.shape,
                                                                    len(self.mean)))

    def __call__(self, obs):
        z = (obs[:, :len(self.mean)] - self.mean) / self.std
        return np.clip(z @ self.M.T + self.offset, self.low, self.high)


# ---------------------------------------------------------------------------------------------
# Rollouts.

def _config(gait, noise=None, alpha_action=False, cap=1000):
    config = {"parameters": {"phi": gait["phi"], "alpha": gait["alpha"]},
              "dtheta_minus": gait["dtheta_minus"], "max_strides": cap,
              "simulation": {"rtol": TOL, "atol": TOL}}
    if noise:
        config["start_noise"] = dict(noise)
    if alpha_action:
        config["stride_action_alpha"] = True
    return config


def walk(endpoint, gait, controller, seeds, noise, cap, alpha_action, progress, label):
    """Walks one batch until every sub-environment's first episode is over; per start: the
    completed strides and how the walk ended ("cap" when it reached the cap)."""
    n = len(seeds)
    spread = {}
    if isinstance(endpoint, list):  # --dask: the cluster's servers, at most one per start
        spread = {"endpoints": endpoint[:n], "curve": getattr(endpoint, "curve", None)}
        endpoint = endpoint[0]
    env = wheelgait.WheelGaitVectorEnv(n, endpoint, action_mode="stride", request_timeout=600,
                                       autoreset_mode="next_step",
                                       config=_config(gait, noise, alpha_action, cap), **spread)
    try:
        low, high = env.single_action_space.low, env.single_action_space.high
        obs, _ = env.reset(seed=[int(s) for s in seeds])
        strides = np.zeros(n, dtype=int)
        ended = np.array([None] * n, dtype=object)
        step, start = 0, time.monotonic()
        last_note = start
        while any(e is None for e in ended):
            actions = np.clip(controller(obs), low, high)
            # Finished walks are autoreset by the server; the shortest T_set (and smallest α)
            # lifts off in the first stride, so they cost little until the batch is done.
            actions[[e is not None for e in ended]] = low
            obs, _, terminated, truncated, info = env.step(actions)
            step += 1
            for i in np.nonzero([e is None for e in ended])[0]:
                if terminated[i] or truncated[i]:
                    strides[i] = info["strides"][i]
                    ended[i] = "cap" if truncated[i] else str(info["outcome"][i])
            if time.monotonic() - last_note > 10:
                last_note = time.monotonic()
                progress.note("%s: stride %d of at most %d, %d of %d still walking, at most "
                              "%.0f s left in this run" % (
                                  label, step, cap, sum(e is None for e in ended), n,
                                  (last_note - start) / step * (cap - step)))
    finally:
        env.close()
    return strides, list(ended)


def walk_tick(endpoint, gait, policy, seeds, noise, cap, progress, label):
    """walk() for a TickPolicy: tick mode with the gait's parameters and T_set, the policy's
    u_max and hold, the same tolerance; per start the completed strides and how it ended."""
    config = dict(_config(gait, noise, False, cap), u_max=policy.u_max)
    config["parameters"] = dict(config["parameters"], T_set=gait["T_set"])
    walker = policy.walker(endpoint, 1, len(seeds), config, policy.hold)
    start, last_note = time.monotonic(), [time.monotonic()]

    def note(k, alive):
        if time.monotonic() - last_note[0] > 10:
            last_note[0] = time.monotonic()
            progress.note("%s: %d of %d still walking, median %d strides, %.0f s" % (
                label, alive.sum(), len(alive), np.median(k), last_note[0] - start))

    try:
        _, strides, ended, _ = walker.walk(policy.walk_act, seeds, progress=note)
    finally:
        walker.close()
    return strides[0].astype(int), [str(e) for e in ended[0]]


def summarize(strides, ended, cap):
    q1, med, q3 = np.percentile(strides, [25, 50, 75])
    outcomes = {}
    for e in ended:
        outcomes[e] = outcomes.get(e, 0) + 1
    return {"n": len(strides), "median": float(med), "q1": float(q1), "q3": float(q3),
            "reached_cap": int(sum(e == "cap" for e in ended)), "cap": cap,
            "outcomes": dict(sorted(outcomes.items(), key=lambda kv: -kv[1])),
            "strides": [int(s) for s in strides]}


def markdown(results, cap, n_noisy, seed):
    lines = ["| gait | controller | paper's start | noisy starts: median [Q1, Q3] | reached "
             "%d | ended by |" % cap, "| --- | --- | --- | --- | --- | --- |"]
    for r in results:
        p, s = r["paper_start"], r["noisy"]
        lines.append("| %s | %s | %s | %g [%g, %g] | %d of %d | %s |" % (
            r["gait"], r["controller"],
            "%d (%s)" % (p["strides"][0], list(p["outcomes"])[0].replace("_", "-"))
            if p["reached_cap"] == 0 else "%d (cap)" % cap,
            s["median"], s["q1"], s["q3"], s["reached_cap"], s["n"],
            ", ".join("%s %d" % (k.replace("_", "-"), v) for k, v in s["outcomes"].items())))
    lines += ["", "Strides completed before the failure, cap %d; %d noisy starts (seeds %d-%d: "
              "θ̇⁻ ± %.2f rad/s, each leg ± %.2f rad/s); tolerance %g." % (
                  cap, n_noisy, seed, seed + n_noisy - 1, NOISE["dtheta_minus"],
                  NOISE["dtheta"], TOL)]
    return "\n".join(lines) + "\n"


def plot(results, cap, path):
    gaits = [g for g in GAITS if any(r["gait_key"] == g for r in results)]
    fig, axes = plt.subplots(1, len(gaits), figsize=(5.2 * len(gaits), 3.8), dpi=90,
                             constrained_layout=True, squeeze=False)
    styles = [("-", 2.6), ("--", 1.6), ("-", 2.6), (":", 2.0), ("-.", 1.6), ("-", 1.0)]
    for ax, g in zip(axes[0], gaits):
        for j, r in enumerate(r for r in results if r["gait_key"] == g):
            s = np.sort(np.asarray(r["noisy"]["strides"]))
            k = np.arange(0, cap + 1)
            alive = 1.0 - np.searchsorted(s, k, side="right") / len(s)
            alive[-1] = r["noisy"]["reached_cap"] / len(s)
            ls, lw = styles[j % len(styles)]
            line, = ax.step(np.maximum(k, 0.8), alive, where="post", ls=ls, lw=lw,
                            label=r["controller"])
            ax.plot(max(r["paper_start"]["strides"][0], 0.8), 1.02, "v", color=line.get_color(),
                    ms=6)
        ax.set_xscale("log")
        ax.set_xlim(0.8, cap * 1.2)
        ax.set_ylim(-0.02, 1.06)
        ax.set_xlabel("strides completed (log scale, cap %d)" % cap)
        ax.set_ylabel("fraction of noisy starts still walking")
        ax.set_title(GAITS[g]["title"] + "; ▼: the paper's start", fontsize=9)
        ax.legend(fontsize=7, loc="lower left")
    fig.savefig(path, dpi=fig.dpi)
    plt.close(fig)


def baseline_runs(g, gait, law):
    """The fixed T_set and the deadbeat runs of a gait."""
    runs = []
    if gait["solve_T_set"]:
        runs.append((g, "fixed T_set = %.5f (printed)" % gait["T_set"], fixed(gait["T_set"]),
                     False))
        runs.append((g, "fixed T_set* = %.10f" % law["T0"], fixed(law["T0"]), False))
        act, law["rate_gain"] = rate_law(law)
        runs.append((g, "deadbeat on θ̇1 (K = %.3f)" % law["rate_gain"], act, False))
    else:
        runs.append((g, "fixed T_set = %.5f" % gait["T_set"], fixed(gait["T_set"]), False))
    runs.append((g, "deadbeat on the section", section_law(law), False))
    return runs


def plan_runs(client, gaits, policies, baselines=True):
    """The deadbeat laws from the server and the (gait, name, controller, alpha_action) runs
    (without the fixed and deadbeat ones when baselines is False)."""
    laws, plan = {}, []
    for g in gaits:
        gait = GAITS[g]
        laws[g] = law = deadbeat_law(client, gait)
        print("%s: T0 = %.10f, x* = %s, multiplier %.4f, deadbeat gain on (θ1, θ̇1, θ̇2) = %s"
              % (g, law["T0"], np.round(law["x_star"], 7), law["multiplier"].real,
                 np.round(law["gain"], 4)), flush=True)
        if baselines:
            plan += baseline_runs(g, gait, law)
        for policy in policies:
            if policy.gait == g:
                plan.append((g, "policy %s" % policy.path.name, policy,
                             policy.action_names[1:] == ["alpha"]))
    return laws, plan


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--endpoint", default=None,
                        help="server endpoint (default: a private embedded wheelgait-server)")
    parser.add_argument("--seed", type=int, default=2 ** 32,
                        help="first seed of the noisy starts (seed, seed + 1, ...); the default "
                        "2^32 is learn_stride.py's first unseen evaluation start")
    parser.add_argument("--starts", type=int, default=256, help="noisy starts (default 256)")
    parser.add_argument("--cap", type=int, default=1000, help="strides cap (default 1000)")
    parser.add_argument("--policy", type=pathlib.Path, action="append", default=[],
                        help="a saved policy to evaluate (repeatable): learn_stride.py's, or a "
                        "tick-mode residual of learn_tick.py / residual_deadbeat.py")
    parser.add_argument("--gaits", default="table2,fig7", help="comma list of table2, fig7")
    parser.add_argument("--policies-only", action="store_true",
                        help="walk only the --policy files, not the fixed and deadbeat T_set")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("baseline_out"))
    parser.add_argument("--plot", type=pathlib.Path, help="default: OUT/baseline.png")
    parser.add_argument("--quick", action="store_true", help="16 starts, cap 30 (tests)")
    parser.add_argument("--dask", metavar="ADDRESS|local:N",
                        help="walk the starts on wheelgait servers on the workers of a Dask "
                        "cluster (wheelgait.distributed); the same numbers as without")
    args = parser.parse_args(argv)
    if args.quick:
        args.starts, args.cap = min(args.starts, 16), min(args.cap, 30)
    if args.policies_only and not args.policy:
        parser.error("--policies-only needs at least one --policy FILE")
    gaits = [g.strip() for g in args.gaits.split(",") if g.strip()]
    for g in gaits:
        if g not in GAITS:
            parser.error("unknown gait %r (choose from %s)" % (g, ", ".join(GAITS)))
    policies = [load_policy_file(p) for p in args.policy]
    args.out.mkdir(parents=True, exist_ok=True)
    plot_path = args.plot or args.out / "baseline.png"
    seeds = list(range(args.seed, args.seed + args.starts))

    client = wheelgait.Client(args.endpoint)
    cluster = walk_on = None
    try:
        if args.dask:
            from wheelgait.distributed import Cluster
            cluster = Cluster(args.dask)
            walk_on = cluster.endpoints
            print("--dask %s: walking on %d servers, %s" % (args.dask, len(walk_on),
                                                        ", ".join(walk_on)), flush=True)
        laws, plan = plan_runs(client, gaits, policies, not args.policies_only)
        progress = Progress(["%s / %s" % (g, name) for g, name, _, _ in plan])
        results = []
        for g, name, controller, alpha_action in plan:
            label = "%s / %s" % (g, name)
            gait = GAITS[g]
            on = walk_on or args.endpoint
            if getattr(controller, "mode", "stride") == "tick":
                p_strides, p_ended = walk_tick(on, gait, controller, [args.seed], None,
                                               args.cap, progress, label + " (paper's start)")
                n_strides, n_ended = walk_tick(on, gait, controller, seeds, NOISE,
                                               args.cap, progress, label)
            else:
                p_strides, p_ended = walk(on, gait, controller, [args.seed], None,
                                          args.cap, alpha_action, progress,
                                          label + " (paper's start)")
                n_strides, n_ended = walk(on, gait, controller, seeds, NOISE,
                                          args.cap, alpha_action, progress, label)
            r = {"gait_key": g, "gait": gait["title"], "controller": name,
                 "paper_start": summarize(p_strides, p_ended, args.cap),
                 "noisy": summarize(n_strides, n_ended, args.cap)}
            results.append(r)
            progress.done(label, "paper's start %d (%s), noisy median %g [%g, %g], %d of %d "
                          "reached %d" % (p_strides[0], p_ended[0], r["noisy"]["median"],
                                          r["noisy"]["q1"], r["noisy"]["q3"],
                                          r["noisy"]["reached_cap"], args.starts, args.cap))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    table = markdown(results, args.cap, args.starts, args.seed)
    print(table)
    (args.out / "baseline.md").write_text(table)
    (args.out / "baseline.json").write_text(json.dumps({
        "cap": args.cap, "seeds": [seeds[0], seeds[-1]], "noise": NOISE, "tolerance": TOL,
        "quick": args.quick,
        "laws": {g: {"T0": law["T0"], "x_star": law["x_star"].tolist(),
                     "gain": law["gain"].tolist(), "multiplier": law["multiplier"].real,
                     "jacobian": law["jacobian"].tolist(), "dP_dT_set": law["b"].tolist(),
                     "rate_gain": law.get("rate_gain")}
                 for g, law in laws.items()},
        "results": results}, indent=1))
    plot(results, args.cap, plot_path)
    print("wrote %s, %s and %s" % (args.out / "baseline.md", args.out / "baseline.json",
                                   plot_path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
