#!/usr/bin/env python3
"""Learn to walk the unstable Table II wheel gait in stride mode with Augmented Random Search.

ARS (Mania, Guy and Recht, 2018, "Simple random search provides a competitive approach to
reinforcement learning", V2-t): a linear policy on observations normalized by their running mean
and standard deviation; each generation perturbs the policy's parameters in N random directions
±ν δ, walks every perturbed policy from the same few seeded noisy starts, keeps the b directions
whose better return is highest and steps along them, scaled by the standard deviation of their
returns. The learner is told nothing about the return map (no deadbeat gain, no fixed point): it
starts from the paper's fixed controller (constant T_set = 1.12842, α = 0.5: zero feedback) and
sees only observations and the environment's reward (1 - |Δθ̇1⁺| per stride).

Action modes: "tset" (action [T_set]) and "tset_alpha" (action [T_set, alpha]), both by default.

Saved policy (DIR/learn_stride_<mode>.json, read by baseline.py --policy):
    {"format": "wheelgait-linear-policy-1", "mode": "stride", "gait": "table2",
     "action_names": [...],
     "observation_names": [...], "M": [[...]], "mean": [...], "std": [...], "offset": [...],
     "low": [...], "high": [...]}
    action = clip(M @ ((obs - mean) / std) + offset, low, high)
with obs the stride-mode observation [theta1, theta2, dtheta1, dtheta2] (the post-impact state),
M of shape (len(action_names), 4), and action_names ["T_set"] or ["T_set", "alpha"] (the latter
needs the environment's stride_action_alpha). Observation components that never varied in
training (θ1 and θ2 under a constant α) have std 1 and a zero column in M.

Training walks short episodes (--horizon strides) from noisy starts (θ̇⁻ ± 0.1 rad/s, each leg
± 0.05 rad/s, the environment's start_noise) seeded from the training stream (seeds below 2^32);
the evaluation walks --eval-strides strides from the paper's start and from --eval-starts unseen
noisy starts (seeds 2^32 + i, disjoint from every training seed), and, for comparison, walks the
same starts with the fixed T_set and with the deadbeat law of example.py (its gain is used only
there, never by the learner).

Outputs in --out DIR: learn_stride_<mode>.json (the policy), learn_stride_<mode>_curve.png (the
learning curve), learn_stride_results.json (curves, evaluation, env steps and wall time); with
--early-contact fail the names end in _fail (learn_stride_tset_fail.json, ...).

Usage (a server from the README running):
  /usr/bin/python3 clients/python/examples/learn_stride.py [--endpoint tcp://127.0.0.1:5555]
      [--seed 0] [--modes tset tset_alpha] [--generations 40] [--out DIR] [--quick]
"""
import argparse
import json
import pathlib
import sys
import time

import numpy as np

try:
    import wheelgait
except ImportError:  # running from a checkout without the package installed
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
    import wheelgait
from wheelgait.progress import progress

T_SET_PAPER = 1.12842  # Table II, as printed
ALPHA_PAPER = 0.5  # Table II
NOISE = {"dtheta_minus": 0.1, "dtheta": 0.05}  # start noise of the issue [rad/s]
EVAL_SEED_BASE = 2 ** 32  # unseen starts: seeds 2^32 + i; training seeds are below 2^32
VALID_SEED_BASE = 2 ** 33  # validation starts (policy selection): seeds 2^33 + i
POLICY_FORMAT = "wheelgait-linear-policy-1"
# example.py's deadbeat law on θ̇1 (used only for the comparison, never by the learner).
DEADBEAT_T_STAR, DEADBEAT_GAIN, DEADBEAT_DTHETA1 = 1.1284205476, 2.43, 1.175851750


# ---------------------------------------------------------------------------------------------
# Environments (the only place that knows the client API).

def make_vector_env(endpoint, num_envs, mode="stride", config=None, **options):
    """A batch of num_envs sub-environments with next-step autoreset (its own server session,
    ended by close()); options: more WheelGaitVectorEnv keywords (e.g. ticks). endpoint: one
    server, or a list of them (--dask: wheelgait.distributed's, at most one per sub-env)."""
    if isinstance(endpoint, list):
        options = dict(options, endpoints=endpoint[:num_envs],
                       curve=getattr(endpoint, "curve", None))
        endpoint = endpoint[0]
    return wheelgait.WheelGaitVectorEnv(num_envs, endpoint, action_mode=mode,
                                        autoreset_mode="next_step", config=config or {},
                                        **options)


def stride_config(alpha_action, horizon, noise=True, early_contact="impact"):
    """Stride mode, capped at `horizon` strides; early_contact "impact" (the default: a swing
    leg that lands before T_set ends the stride) or "fail" (that ends the episode)."""
    config = {"max_strides": int(horizon)}
    if early_contact != "impact":
        config["simulation"] = {"early_contact": early_contact}
    if noise:
        config["start_noise"] = dict(NOISE)
    if alpha_action:
        config["stride_action_alpha"] = True
    return config


# ---------------------------------------------------------------------------------------------
# Policy and normalization.

class RunningStat:
    """Running mean and variance of observations (Welford, merged in batches)."""

    def __init__(self, dim):
        self.n = 0
        self.mean = np.zeros(dim)
        self.m2 = np.zeros(dim)

    def push(self, x):
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if not len(x):
            return
        n_b, mean_b = len(x), x.mean(axis=0)
        m2_b = ((x - mean_b) ** 2).sum(axis=0)
        delta, total = mean_b - self.mean, self.n + n_b
        self.mean = self.mean + delta * n_b / total
        self.m2 = self.m2 + m2_b + delta ** 2 * self.n * n_b / total
        self.n = total

    @property
    def std(self):
        """Standard deviation; components that have not varied (std < 1e-6) get 1."""
        if self.n < 2:
            return np.ones_like(self.mean)
        std = np.sqrt(self.m2 / (self.n - 1))
        return np.where(std < 1e-6, 1.0, std)


class LinearPolicy:
    """action = clip(M @ ((obs - mean) / std) + offset, low, high), vectorized over policies.

    The learner's parameters W (act_dim × (obs_dim + 1)) are in units of the action's half range
    s: M = s W[:, :obs_dim], offset = a0 + s W[:, obs_dim], where a0 is the paper's action; W = 0
    is the paper's fixed controller.
    """

    def __init__(self, a0, low, high, obs_dim):
        self.a0 = np.asarray(a0, dtype=float)
        self.low = np.asarray(low, dtype=float)
        self.high = np.asarray(high, dtype=float)
        self.scale = (self.high - self.low) / 2
        self.obs_dim = obs_dim
        self.shape = (len(self.a0), obs_dim + 1)

    def actions(self, W, obs, mean, std):
        """W: (P, act, obs+1) policies; obs: (P, S, obs) observations -> (P, S, act)."""
        z = (obs - mean) / std
        z1 = np.concatenate([z, np.ones(z.shape[:-1] + (1,))], axis=-1)
        raw = self.a0 + self.scale * np.einsum("pao,pso->psa", W, z1)
        return np.clip(raw, self.low, self.high)

    def export(self, W, mean, std, action_names, observation_names, extra=None):
        """The saved form (see the module docstring)."""
        M = self.scale[:, None] * W[:, :self.obs_dim]
        offset = self.a0 + self.scale * W[:, self.obs_dim]
        out = {"format": POLICY_FORMAT, "mode": "stride", "gait": "table2",
               "action_names": list(action_names),
               "observation_names": list(observation_names), "M": M.tolist(),
               "mean": np.asarray(mean).tolist(), "std": np.asarray(std).tolist(),
               "offset": offset.tolist(), "low": self.low.tolist(), "high": self.high.tolist()}
        out.update(extra or {})
        return out


def load_policy(path):
    """A saved stride policy as a function obs (n, 4) -> actions (n, act_dim), and its dict."""
    raw = json.loads(pathlib.Path(path).read_text())
    M, mean, std = (np.asarray(raw[k], dtype=float) for k in ("M", "mean", "std"))
    offset, low, high = (np.asarray(raw[k], dtype=float) for k in ("offset", "low", "high"))

    def act(obs):
        return np.clip(((np.asarray(obs) - mean) / std) @ M.T + offset, low, high)

    return act, raw


# ---------------------------------------------------------------------------------------------
# Rollouts.

class Walker:
    """One batch of sub-environments walked in lockstep: P policies × S starts each.

    A sub-environment whose episode is over is autoreset by the server (next-step mode); it is
    then given the shortest T_set (and smallest α), which lifts off in the first stride, so that
    finished episodes cost almost nothing until the batch is done.
    """

    def __init__(self, endpoint, policies, starts, config):
        self.P, self.S = policies, starts
        self.env = make_vector_env(endpoint, policies * starts, "stride", config)
        space = self.env.single_action_space
        self.low, self.high = np.asarray(space.low), np.asarray(space.high)
        self.obs_dim = self.env.single_observation_space.shape[0]

    def walk(self, act, seeds, on_obs=None, progress=None):
        """act(obs (P, S, O)) -> (P, S, A). seeds: S seeds (shared by the P policies).

        Returns (returns (P, S), strides (P, S), outcomes (P, S), env steps taken)."""
        P, S = self.P, self.S
        obs, _ = self.env.reset(seed=[int(s) for s in seeds] * P)
        alive = np.ones(P * S, dtype=bool)
        returns = np.zeros(P * S)
        strides = np.zeros(P * S, dtype=int)
        outcomes = np.array(["cap"] * (P * S), dtype=object)
        dead_action = self.low.copy()
        steps, early, last_obs, last_act = 0, 0, obs, None
        while alive.any():
            if on_obs is not None:
                on_obs(obs[alive])
            a = act(obs.reshape(P, S, -1)).reshape(P * S, -1)
            a[~alive] = dead_action
            if alive.any():
                last_obs, last_act = obs[alive], a[alive]
            obs, reward, terminated, truncated, info = self.env.step(a)
            steps += int(alive.sum())
            early += int((info["early_contact"] & alive).sum())
            returns[alive] += reward[alive]
            strides[alive] = info["strides"][alive]
            failed = alive & terminated
            outcomes[failed] = info["outcome"][failed]
            alive &= ~(terminated | truncated)
            if progress is not None:
                progress(strides, alive)
        # how the walks went: early contacts, and the last state and action of the last walkers
        self.stats = {"early_contact_strides": early, "strides": steps,
                      "last_observation": np.mean(last_obs, axis=0).tolist(),
                      "last_action": np.mean(last_act, axis=0).tolist()}
        return (returns.reshape(P, S), strides.reshape(P, S), outcomes.reshape(P, S), steps)

    def close(self):
        self.env.close()


def evaluate(endpoint, act, alpha_action, n_starts, strides, seed_base, label=None,
             early_contact="impact"):
    """Walks act from the paper's start and n_starts unseen noisy starts, up to `strides`.

    act: obs (n, 4) -> actions (n, act_dim). Returns a dict with per-start strides and outcomes."""
    t0 = time.monotonic()
    result = {}
    seeds = [seed_base + i for i in range(n_starts)]
    last = [t0]

    def progress(k, alive):
        if label and time.monotonic() - last[0] > 30:
            last[0] = time.monotonic()
            print("  eval %s: %d/%d still walking, median %d strides, %.0f s" %
                  (label, alive.sum(), len(alive), np.median(k), last[0] - t0), flush=True)

    steps = 0
    for name, noise, start_seeds in (("paper", False, [0]), ("unseen", True, seeds)):
        walker = Walker(endpoint, 1, len(start_seeds),
                        stride_config(alpha_action, strides, noise, early_contact))
        try:
            _, k, outcome, n = walker.walk(lambda o: act(o[0])[None], start_seeds,
                                           progress=progress)
        finally:
            walker.close()
        steps += n
        result[name] = {"strides": k[0].tolist(), "outcomes": outcome[0].tolist(),
                        "early_contact_fraction": walker.stats["early_contact_strides"] / max(n, 1),
                        "last_observation": walker.stats["last_observation"],
                        "last_action": walker.stats["last_action"]}
    unseen = np.array(result["unseen"]["strides"])
    result.update(cap=strides, seeds=[seeds[0], seeds[-1]], env_steps=steps,
                  paper_strides=int(result["paper"]["strides"][0]),
                  walked_cap=int((unseen >= strides).sum()), starts=n_starts,
                  median=float(np.median(unseen)), wall_s=time.monotonic() - t0)
    return result


# ---------------------------------------------------------------------------------------------
# ARS.

def ars_search(train, valid, policy_actions, shape, obs_dim, args, log, extra=None):
    """Augmented Random Search, V2-t (Mania et al., 2018), over walkers of this module's kind.

    train: a walker of 2N policies × S starts (N = args.directions); valid: [(walker, seeds)],
    walkers of one policy, the validation starts; policy_actions(Ws, mean, std): the `act` that
    the walkers call for the policies Ws (P, *shape) under that normalization. Each generation
    walks W ± ν δ_k from S fresh training starts (the same for all), keeps the b = args.top
    directions whose better return is highest, and steps W += lr / (b σ_R) Σ (r⁺ - r⁻) δ_k (σ_R:
    the standard deviation of those 2b returns); the observations of the generation then update
    the running mean and std. After every update the central policy walks the validation starts:
    that is the learning curve, and the policy kept is the one with the best validation return
    (the latest of equals), with the normalization it was walked with. extra(): optional text for
    the progress line. Returns (best {"W", "mean", "std", "generation", "return"}, curve, env
    steps).
    """
    N, b, S = args.directions, args.top, args.starts
    rng = np.random.default_rng(args.seed)
    W = np.zeros(shape)
    stat = RunningStat(obs_dim)
    curve, steps, t0, best = [], 0, time.monotonic(), None

    def validate(W, mean, std):
        total, strides, n_all = [], [], 0
        for walker, seeds in valid:
            ret, k, _, n = walker.walk(policy_actions(W[None], mean, std), seeds)
            total.extend(ret[0])
            strides.extend(k[0])
            n_all += n
        return float(np.mean(total)), float(np.mean(strides)), int(strides[0]), n_all

    # warm-up: the statistics of the initial policy (W = 0) on a first set of starts
    _, _, _, n = train.walk(policy_actions(np.zeros((2 * N,) + shape), 0.0, 1.0),
                            rng.integers(0, 2 ** 32 - 1, size=S), on_obs=stat.push)
    steps += n
    for gen in progress(range(args.generations), desc="ARS generations"):
        mean, std = stat.mean.copy(), stat.std.copy()  # frozen within a generation
        seeds = rng.integers(0, 2 ** 32 - 1, size=S)
        delta = rng.standard_normal((N,) + shape)
        Ws = np.concatenate([W + args.nu * delta, W - args.nu * delta])
        new_obs = []
        ret, _, _, n = train.walk(policy_actions(Ws, mean, std), seeds, on_obs=new_obs.append)
        steps += n
        r = ret.mean(axis=1)  # (2N,) mean return over the starts
        r_plus, r_minus = r[:N], r[N:]
        top = np.argsort(-np.maximum(r_plus, r_minus))[:b]
        sigma = np.concatenate([r_plus[top], r_minus[top]]).std()
        if sigma > 1e-12:
            W = W + args.lr / (b * sigma) * np.tensordot(r_plus[top] - r_minus[top], delta[top],
                                                        axes=1)
        stat.push(np.concatenate(new_obs))
        mean, std = stat.mean.copy(), stat.std.copy()
        vret, vk, paper_k, n = validate(W, mean, std)
        steps += n
        if best is None or vret >= best["return"]:
            best = {"return": vret, "generation": gen + 1, "W": W.copy(), "mean": mean,
                    "std": std}
        elapsed = time.monotonic() - t0
        left = elapsed / (gen + 1) * (args.generations - gen - 1)
        curve.append({"generation": gen + 1, "env_steps": steps, "elapsed_s": elapsed,
                      "return": vret, "strides": vk, "paper_strides": paper_k,
                      "perturbed_return": float(r.mean()),
                      "best_perturbed_return": float(r.max())})
        log("gen %3d/%d  validation return %7.2f  strides %6.1f/%d (paper start %3d)  "
            "perturbed mean %6.2f, best %6.2f  env steps %8d%s  %5.0f s elapsed, ~%.0f s left" %
            (gen + 1, args.generations, vret, vk, args.horizon, paper_k, r.mean(), r.max(),
             steps, extra() if extra else "", elapsed, left))
    log("kept the policy of generation %d (validation return %.2f)" %
        (best["generation"], best["return"]))
    return best, curve, steps


def ars(endpoint, alpha_action, args, log):
    """Trains one linear stride policy; returns (policy dict, curve, training stats).

    The validation starts: the paper's start and --valid-starts noisy starts with seeds
    VALID_SEED_BASE + i, disjoint from the training and the evaluation seeds.
    """
    obs_dim = 4
    a0 = [T_SET_PAPER, ALPHA_PAPER] if alpha_action else [T_SET_PAPER]
    t0 = time.monotonic()
    config = stride_config(alpha_action, args.horizon, True, args.early_contact)
    walkers = []
    try:
        train = Walker(endpoint, 2 * args.directions, args.starts, config)
        walkers.append(train)
        valid = []
        for noise, seeds in ((False, [0]), (True, [VALID_SEED_BASE + i
                                                   for i in range(args.valid_starts)])):
            walkers.append(Walker(endpoint, 1, len(seeds), stride_config(
                alpha_action, args.horizon, noise, args.early_contact)))
            valid.append((walkers[-1], seeds))
        policy = LinearPolicy(a0, train.low, train.high, obs_dim)
        best, curve, steps = ars_search(
            train, valid, lambda Ws, mean, std: lambda o: policy.actions(Ws, o, mean, std),
            policy.shape, obs_dim, args, log)
    finally:
        for walker in walkers:
            walker.close()
    action_names = ["T_set", "alpha"] if alpha_action else ["T_set"]
    saved = policy.export(best["W"], best["mean"], best["std"], action_names,
                          ["theta1", "theta2", "dtheta1", "dtheta2"],
                          {"stride_action_alpha": bool(alpha_action), "algorithm": "ARS V2-t",
                           "generation": best["generation"], "generations": args.generations,
                           "directions": args.directions, "top": args.top, "nu": args.nu,
                           "lr": args.lr, "seed": args.seed,
                           "early_contact": args.early_contact})
    return saved, curve, {"env_steps": steps, "wall_s": time.monotonic() - t0,
                          "kept_generation": best["generation"]}


# ---------------------------------------------------------------------------------------------
# Plot and main.

def plot_curve(curve, horizon, title, path, kept=None, steps_label="env steps (strides)"):
    """The learning curve against env steps; `kept`: the generation whose policy was saved."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [c["env_steps"] for c in curve]
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
    ax.plot(steps, [c["strides"] for c in curve], label="validation: strides (mean)")
    ax.plot(steps, [c["return"] for c in curve], "--", label="validation: return (mean)")
    ax.plot(steps, [c["best_perturbed_return"] for c in curve], ":",
            label="best perturbed policy: return")
    ax.axhline(horizon, color="0.6", lw=0.8)
    if kept is not None:
        ax.axvline(curve[kept - 1]["env_steps"], color="0.3", lw=0.8, ls="-.",
                   label="policy kept (generation %d)" % kept)
    ax.set_xlabel(steps_label)
    ax.set_ylabel("per training episode (cap %d)" % horizon)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def baselines(endpoint, args):
    """The fixed T_set and the deadbeat law on the same evaluation starts."""
    def fixed(obs):
        return np.full((len(obs), 1), T_SET_PAPER)

    def deadbeat(obs):
        T = DEADBEAT_T_STAR - DEADBEAT_GAIN * (obs[:, 2] - DEADBEAT_DTHETA1)
        return np.clip(T, 0.5, 2.0)[:, None]

    return {name: evaluate(endpoint, act, False, args.eval_starts, args.eval_strides,
                           EVAL_SEED_BASE, label=name, early_contact=args.early_contact)
            for name, act in (("fixed T_set", fixed), ("deadbeat", deadbeat))}


def summary_line(name, ev):
    return ("%-22s paper start %5d strides; unseen starts walking %d: %2d of %d "
            "(median %g strides)  [%d env steps, %.0f s]" %
            (name, ev["paper_strides"], ev["cap"], ev["walked_cap"], ev["starts"], ev["median"],
             ev["env_steps"], ev["wall_s"]))


def ars_arguments(doc, out, generations, directions, nu, lr):
    """The options every learner here shares (see parse_args), with these defaults."""
    p = argparse.ArgumentParser(description=doc.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--endpoint", default=None,
                   help="server endpoint (default: a private embedded wheelgait-server)")
    p.add_argument("--seed", type=int, default=0, help="seed of the training stream and ARS")
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path(out))
    p.add_argument("--quick", action="store_true", help="a tiny run (seconds), for tests")
    p.add_argument("--generations", type=int, default=generations)
    p.add_argument("--directions", type=int, default=directions,
                   help="N perturbation directions")
    p.add_argument("--top", type=int, default=4, help="b best directions used")
    p.add_argument("--starts", type=int, default=4, help="noisy starts per rollout")
    p.add_argument("--horizon", type=int, default=200, help="strides per training episode")
    p.add_argument("--valid-starts", type=int, default=8,
                   help="noisy validation starts (with the paper's start) for the curve")
    p.add_argument("--nu", type=float, default=nu, help="perturbation size")
    p.add_argument("--lr", type=float, default=lr, help="step size")
    p.add_argument("--eval-starts", type=int, default=64)
    p.add_argument("--eval-strides", type=int, default=1000)
    return p


def checked_arguments(p, argv, quick_horizon, quick_eval, positive=()):
    """Parses argv; --quick shrinks the run; errors name the offending option."""
    args = p.parse_args(argv)
    if args.quick:
        args.generations, args.directions, args.top, args.starts = 2, 2, 1, 2
        args.horizon, args.valid_starts = quick_horizon, 2
        args.eval_starts, args.eval_strides = quick_eval
    if not 1 <= args.top <= args.directions:
        p.error("--top %d must be in [1, --directions %d]" % (args.top, args.directions))
    for name in ("generations", "starts", "horizon", "valid_starts", "eval_starts",
                 "eval_strides") + tuple(positive):
        if getattr(args, name) < 1:
            p.error("--%s %d must be >= 1" % (name.replace("_", "-"), getattr(args, name)))
    return args


def parse_args(argv=None):
    p = ars_arguments(__doc__, "learn_stride_out", generations=60, directions=8, nu=0.01,
                      lr=0.01)
    p.add_argument("--modes", nargs="+", choices=["tset", "tset_alpha"],
                   default=["tset", "tset_alpha"])
    p.add_argument("--early-contact", choices=["impact", "fail"], default="impact",
                   help="a swing leg landing before T_set: ends the stride (the environment's "
                   "default) or fails the episode (keeps the learner on the paper's gait)")
    p.add_argument("--no-baselines", action="store_true",
                   help="skip the fixed T_set and deadbeat walks on the evaluation starts")
    p.add_argument("--dask", metavar="ADDRESS|local:N",
                   help="walk the evaluations on wheelgait servers on the workers of a Dask "
                   "cluster (wheelgait.distributed); the same numbers as without")
    return checked_arguments(p, argv, quick_horizon=10, quick_eval=(4, 20))


def main(argv=None):
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()

    def log(text):
        print("[%6.0f s] %s" % (time.monotonic() - t_start, text), flush=True)

    results = {"args": {k: (str(v) if isinstance(v, pathlib.Path) else v)
                        for k, v in vars(args).items()},
               "noise": NOISE, "eval_seed_base": EVAL_SEED_BASE, "modes": {}}
    run(args, results, log)
    print("\nsummary (unseen starts: seeds %d.., %d strides)" % (EVAL_SEED_BASE, args.eval_strides))
    for mode, r in results["modes"].items():
        print(summary_line("ARS " + mode, r["evaluation"]),
              " training: %d env steps, %.0f s" % (r["training"]["env_steps"],
                                                   r["training"]["wall_s"]))
    for name, ev in results.get("baselines", {}).items():
        print(summary_line(name, ev))
    log("done; outputs in %s" % args.out)
    return 0


def run(args, results, log):
    cluster = None
    if args.dask:  # the evaluations on the cluster's servers; training stays on --endpoint
        from wheelgait.distributed import Cluster
        cluster = Cluster(args.dask)
        log("--dask %s: evaluating on %d servers, %s" % (args.dask, len(cluster.endpoints),
                                                    ", ".join(cluster.endpoints)))
    try:
        evaluations(args, results, log, cluster.endpoints if cluster else args.endpoint)
    finally:
        if cluster is not None:
            cluster.close()


def evaluations(args, results, log, eval_endpoint):
    for mode in args.modes:
        alpha_action = mode == "tset_alpha"
        log("ARS, action %s: %d generations x %d directions (top %d) x %d starts, horizon %d" %
            (mode, args.generations, args.directions, args.top, args.starts, args.horizon))
        saved, curve, stats = ars(args.endpoint, alpha_action, args, log)
        policy_path = args.out / ("learn_stride_%s%s.json" % (mode, tag(args)))
        policy_path.write_text(json.dumps(saved, indent=1) + "\n")
        curve_path = args.out / ("learn_stride_%s%s_curve.png" % (mode, tag(args)))
        plot_curve(curve, args.horizon, "ARS, stride mode, action %s" %
                   ("[T_set, alpha]" if alpha_action else "[T_set]"), curve_path,
                   kept=stats["kept_generation"])
        act, _ = load_policy(policy_path)
        log("evaluating %s on the paper's start and %d unseen starts, %d strides" %
            (mode, args.eval_starts, args.eval_strides))
        ev = evaluate(eval_endpoint, act, alpha_action, args.eval_starts, args.eval_strides,
                      EVAL_SEED_BASE, label=mode, early_contact=args.early_contact)
        log(summary_line("ARS " + mode, ev))
        results["modes"][mode] = {"policy": policy_path.name, "curve": curve_path.name,
                                  "training": stats, "learning_curve": curve, "evaluation": ev}
        results_path(args).write_text(json.dumps(results, indent=1) + "\n")
    if not args.no_baselines:
        log("baselines on the same starts")
        results["baselines"] = baselines(eval_endpoint, args)
        for name, ev in results["baselines"].items():
            log(summary_line(name, ev))
    results_path(args).write_text(json.dumps(results, indent=1) + "\n")


def tag(args):
    """File name suffix: "" for the default early-contact policy, "_fail" for --early-contact
    fail."""
    return "" if args.early_contact == "impact" else "_" + args.early_contact


def results_path(args):
    return args.out / ("learn_stride%s_results.json" % tag(args))


if __name__ == "__main__":
    sys.exit(main())
