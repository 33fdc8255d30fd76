#!/usr/bin/env python3
"""Learn a residual hip torque that keeps the Table II wheel gait walking, in tick mode.

Tick mode adds a residual hip torque u ∈ [-u_max, u_max] (--u-max, the environment's bound,
default 5 N·m) to the paper's controller (fixed T_set = 1.12842, α = 0.5), held over each control
period dt = 0.01 s. With u = 0 the walker completes 9 strides and lifts off in the 10th. The
learner acts once per hold of --hold ticks through protocol 1.1's multi-tick steps (a step holds
the action for k ticks or until the stride ends, whichever is first), so a stride takes about
--segments actions, and it sees the exact post-impact state of the stride it is in (the step
info's post_impact, located by the event finder):

    u = clip(u_max · W[j] @ [(x⁺ - mean) / std, 1], -u_max, u_max)

with x⁺ = [θ1, θ2, θ̇1, θ̇2] the current stride's post-impact state (the reset observation for the
first stride) and j the hold's index in the stride (row segments - 1 for every later hold). W is
found by Augmented Random Search (Mania et al., 2018, V2-t; learn_stride.ars_search) from W = 0
(the zero residual), told nothing of the return map, trained from starts with --train-noise times
the evaluation's start noise.

The defaults (13 holds of 10 ticks, which cover the 1.23 s stride, trained at the full noise on
30-stride episodes) matter: the residual must be able to change sign within the stride. Its
effect on the unstable mode has one sign in the first 1.1 s and the other in the last 0.13 s
before the impact (residual_deadbeat.py measures it), so two coarse segments (the earlier
default, 0.3 s and the rest) cancel themselves. The residual has little authority (the hip torque
is internal: only gravity changes the angular momentum about the stance foot, and the stiff PD,
k_p = 2500, absorbs most of it): residual_deadbeat.py bounds what any residual of a given u_max
can do and gives the analytic deadbeat residual to compare with.

mean / std (--normalize): "start" (the default) takes them from the post-impact states of the
training starts only, "running" from every post-impact state walked (ARS V2's running
statistics, dominated by the states of falling walkers).

PPO (--algo ppo, ppo_tick.py) needs Debian's python3-torch; where torch is not installed the
example says so and exits with status 0. It learns the residual u = u_max · clip(μ(z), -1, 1)
of a Gaussian MLP policy (state-independent log-std) on z, the running-normalized tick
observation and current post-impact state, with the clipped surrogate, GAE(λ) and a value
baseline, over --envs sub-environments of the same multi-tick holds, rewarded by the
environment's tick reward with reward.failure = --failure-penalty; it is evaluated on the same
starts as ARS and saves DIR/learn_tick_ppo.json (ppo_tick.load_policy), learn_tick_ppo_curve.png
and learn_tick_ppo_results.json (names end in _umax<u_max> for a --u-max other than 5).

Saved policy (DIR/learn_tick.json):
    {"format": "wheelgait-tick-policy-1", "mode": "tick", "W": [[[...]]] (segments × 1 × 5),
     "mean": [4], "std": [4], "u_max": 5.0, "hold": ticks, "segments": n, "dt": 0.01}
    u = clip(u_max * W[min(j, segments - 1)] @ [(post_impact - mean) / std, 1], -u_max, u_max)
with j the index of the hold of `hold` ticks since the stride's impact.

Outputs in --out DIR: learn_tick.json, learn_tick_curve.png and learn_tick_results.json (names
end in _umax<u_max> for a --u-max other than 5, then _train<f> for a --train-noise other than
the algorithm's default; PPO's start with learn_tick_ppo). The results hold the learning curve
and the evaluation from the paper's start and --eval-starts unseen noisy starts (seeds 2^32 + i,
never used in training) at the full noise and at --small-noise times it, against the zero
residual, with env steps, ticks and wall time.

Usage (a server from the README running):
  /usr/bin/python3 clients/python/examples/learn_tick.py [--endpoint tcp://127.0.0.1:5555]
      [--seed 0] [--generations 150] [--segments 13] [--hold 10] [--u-max 5] [--out DIR]
      [--quick]
"""
import json
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from learn_stride import (EVAL_SEED_BASE, NOISE, VALID_SEED_BASE, ars_arguments,  # noqa: E402
                          ars_search, checked_arguments, make_vector_env, plot_curve)

POLICY_FORMAT = "wheelgait-tick-policy-1"


def tick_config(horizon, noise=NOISE, u_max=None):
    """Tick mode, capped at `horizon` strides, with start noise `noise` (None: the paper's
    start) and the residual bound u_max [N·m] (None: the environment's default, 5)."""
    config = {"max_strides": int(horizon)}
    if u_max is not None:
        config["u_max"] = float(u_max)
    if noise:
        config["start_noise"] = dict(noise)
    return config


class TickPolicy:
    """The segment-wise linear residual on the post-impact state (see the module docstring)."""

    def __init__(self, segments, u_max, obs_dim=4):
        self.segments, self.u_max, self.obs_dim = segments, u_max, obs_dim
        self.shape = (segments, 1, obs_dim + 1)

    def actions(self, W, post, hold_index, mean, std):
        """W: (P, seg, 1, 5); post: (P, S, 4); hold_index: (P, S) -> u (P, S, 1)."""
        z = (post - mean) / std
        z1 = np.concatenate([z, np.ones(z.shape[:-1] + (1,))], axis=-1)
        j = np.minimum(hold_index, self.segments - 1)
        Wj = W[np.arange(W.shape[0])[:, None], j]  # (P, S, 1, 5)
        u = self.u_max * np.einsum("psao,pso->psa", Wj, z1)
        return np.clip(u, -self.u_max, self.u_max)

    def export(self, W, mean, std, hold, dt, extra=None):
        out = {"format": POLICY_FORMAT, "mode": "tick", "W": np.asarray(W).tolist(),
               "mean": np.asarray(mean).tolist(), "std": np.asarray(std).tolist(),
               "u_max": self.u_max, "hold": hold, "segments": self.segments, "dt": dt,
               "observation_names": ["theta1", "theta2", "dtheta1", "dtheta2"],
               "action_names": ["u_residual"]}
        out.update(extra or {})
        return out


def load_policy(path):
    """A saved tick policy as act(post (n, 4), hold_index (n,)) -> u (n, 1), and its dict."""
    raw = json.loads(pathlib.Path(path).read_text())
    policy = TickPolicy(int(raw["segments"]), float(raw["u_max"]))
    W = np.asarray(raw["W"], dtype=float)
    mean, std = np.asarray(raw["mean"], dtype=float), np.asarray(raw["std"], dtype=float)

    def act(post, hold_index):
        return policy.actions(W[None], np.asarray(post)[None], np.asarray(hold_index)[None],
                              mean, std)[0]

    return act, raw


class TickWalker:
    """P policies × S starts in one tick-mode batch, one action per hold of `hold` ticks: the
    multi-tick steps of protocol 1.1 (WheelGaitVectorEnv(..., ticks=hold)) hold each action on
    the server until `hold` ticks have passed or the stride has ended; the step info carries the
    exact post-impact state of a stride that ended and the ticks each row took."""

    def __init__(self, endpoint, policies, starts, config, hold, start_stats=False):
        self.P, self.S, self.hold = policies, starts, int(hold)
        self.start_stats = start_stats  # on_obs sees only the starts' post-impact states
        self.env = make_vector_env(endpoint, policies * starts, "tick", config, ticks=self.hold)
        self.ticks = 0

    def _hold(self, actions):
        """One hold: (obs, summed reward, terminated, truncated, info, ticks per row)."""
        obs, reward, terminated, truncated, info = self.env.step(actions)
        return obs, reward, terminated, truncated, info, np.asarray(info["ticks"])

    def walk(self, act, seeds, on_obs=None, progress=None):
        """act(post (P, S, 4), hold_index (P, S)) -> u (P, S, 1); on_obs receives every
        post-impact state the policies act on.

        Returns (returns (P, S), strides (P, S), outcomes (P, S), env steps); self.ticks counts
        the ticks walked, over all walks."""
        P, S, n = self.P, self.S, self.P * self.S
        obs, _ = self.env.reset(seed=[int(s) for s in seeds] * P)
        post = obs[:, :4].copy()
        hold_index = np.zeros(n, dtype=int)
        alive = np.ones(n, dtype=bool)
        returns, strides = np.zeros(n), np.zeros(n, dtype=int)
        outcomes = np.array(["cap"] * n, dtype=object)
        steps = 0
        if on_obs is not None:
            on_obs(post.copy())  # post changes in place below
        while alive.any():
            u = act(post.reshape(P, S, 4), hold_index.reshape(P, S)).reshape(n, 1)
            u[~alive] = 0.0
            obs, reward, terminated, truncated, info, k = self._hold(u)
            steps += int(alive.sum())
            self.ticks += int(np.asarray(k)[alive].sum())
            returns[alive] += reward[alive]
            strides[alive] = info["strides"][alive]
            failed = alive & terminated
            outcomes[failed] = info["outcome"][failed]
            alive &= ~(terminated | truncated)
            new_stride = alive & info["stride_ended"]
            hold_index += 1
            hold_index[new_stride] = 0
            if new_stride.any():
                post[new_stride] = np.asarray(info["post_impact"]).reshape(n, 4)[new_stride]
                if on_obs is not None and not self.start_stats:
                    on_obs(post[new_stride])
            if progress is not None:
                progress(strides, alive)
        return returns.reshape(P, S), strides.reshape(P, S), outcomes.reshape(P, S), steps

    def close(self):
        self.env.close()


def evaluate(endpoint, act, n_starts, strides, hold, label=None, small_noise=None, u_max=None,
             walker=None, walk_act=None, config=None):
    """Walks act(post (n, 4), hold_index (n,)) -> u (n, 1) from the paper's start and n_starts
    unseen noisy starts, up to `strides`, in environments with the residual bound u_max (None:
    the default); with small_noise (a fraction < 1) also from the same seeds at that fraction of
    the noise. Other policies: walker (a TickWalker class, default TickWalker), walk_act (the
    callable its walk() takes, made from act; default for TickWalker's) and config (as
    tick_config)."""
    walker_class, config = walker or TickWalker, config or tick_config
    walk_act = walk_act or (lambda p, j: act(p[0], j[0])[None])
    t0 = time.monotonic()
    last = [t0]

    def progress(k, alive):
        if label and time.monotonic() - last[0] > 30:
            last[0] = time.monotonic()
            print("  eval %s: %d/%d still walking, median %d strides, %.0f s" %
                  (label, alive.sum(), len(alive), np.median(k), last[0] - t0), flush=True)

    result, steps, ticks = {}, 0, 0
    seeds = [EVAL_SEED_BASE + i for i in range(n_starts)]
    starts = [("paper", None, [0]), ("unseen", NOISE, seeds)]
    if small_noise is not None and small_noise < 1:
        starts.append(("unseen_small_noise", {k: v * small_noise for k, v in NOISE.items()},
                       seeds))
    for name, noise, start_seeds in starts:
        walking = walker_class(endpoint, 1, len(start_seeds), config(strides, noise, u_max), hold)
        try:
            _, k, outcome, n = walking.walk(walk_act, start_seeds, progress=progress)
        finally:
            walking.close()
        steps, ticks = steps + n, ticks + walking.ticks
        result[name] = {"strides": k[0].tolist(), "outcomes": outcome[0].tolist()}
    unseen = np.array(result["unseen"]["strides"])
    result.update(cap=strides, seeds=[seeds[0], seeds[-1]], env_steps=steps, ticks=ticks,
                  paper_strides=int(result["paper"]["strides"][0]),
                  walked_cap=int((unseen >= strides).sum()), starts=n_starts,
                  median=float(np.median(unseen)), wall_s=time.monotonic() - t0, u_max=u_max)
    if "unseen_small_noise" in result:
        small = np.array(result["unseen_small_noise"]["strides"])
        result.update(small_noise=small_noise, walked_cap_small_noise=int((small >= strides).sum()),
                      median_small_noise=float(np.median(small)))
    return result


def ars(endpoint, args, log):
    """Trains the residual with learn_stride's ARS; returns (policy dict, curve, stats).

    Training and validation starts have --train-noise times the evaluation's start noise; the
    validation starts are the paper's start and --valid-starts seeds VALID_SEED_BASE + i."""
    t0 = time.monotonic()
    noise = {k: v * args.train_noise for k, v in NOISE.items()}
    walkers = []
    try:
        train = TickWalker(endpoint, 2 * args.directions, args.starts,
                           tick_config(args.horizon, noise, args.u_max), args.hold,
                           start_stats=args.normalize == "start")
        walkers.append(train)
        valid = []
        for start_noise, seeds in ((None, [0]), (noise, [VALID_SEED_BASE + i
                                                         for i in range(args.valid_starts)])):
            walkers.append(TickWalker(endpoint, 1, len(seeds),
                                      tick_config(args.horizon, start_noise, args.u_max),
                                      args.hold))
            valid.append((walkers[-1], seeds))
        policy = TickPolicy(args.segments, args.u_max)
        best, curve, steps = ars_search(
            train, valid,
            lambda Ws, mean, std: lambda p, j: policy.actions(Ws, p, j, mean, std),
            policy.shape, 4, args, log,
            extra=lambda: " (%d ticks)" % sum(w.ticks for w in walkers))
    finally:
        for walker in walkers:
            walker.close()
    ticks = sum(w.ticks for w in walkers)
    saved = policy.export(best["W"], best["mean"], best["std"], args.hold, 0.01,
                          {"algorithm": "ARS V2-t", "generation": best["generation"],
                           "generations": args.generations, "directions": args.directions,
                           "top": args.top, "nu": args.nu, "lr": args.lr, "seed": args.seed,
                           "train_noise": args.train_noise})
    return saved, curve, {"env_steps": steps, "ticks": ticks, "wall_s": time.monotonic() - t0,
                          "kept_generation": best["generation"]}


def output_stem(base, args):
    """The outputs' name: base, then _umax<u> for a --u-max other than 5 and _train<f> for a
    --train-noise other than the algorithm's default (learn_tick_ppo_umax40_train1, ...)."""
    stem = base + ("" if args.u_max == 5 else "_umax%g" % args.u_max)
    if args.train_noise != ALGO_DEFAULTS[args.algo]["train_noise"]:
        stem += "_train%g" % args.train_noise
    return stem


def print_summary(evaluations, stats, strides):
    """The closing lines of a run: each evaluation (learn_tick.evaluate's dict) and training."""
    print("\nsummary (unseen starts: seeds %d.., %d strides)" % (EVAL_SEED_BASE, strides))
    for name, ev in evaluations.items():
        print("%-14s paper start %5d strides; unseen starts walking %d: %2d of %d (median %g)"
              "  [%d env steps, %d ticks, %.0f s]" %
              (name, ev["paper_strides"], ev["cap"], ev["walked_cap"], ev["starts"],
               ev["median"], ev["env_steps"], ev["ticks"], ev["wall_s"]))
        if "small_noise" in ev:
            print("%-14s unseen starts at %g x the noise walking %d: %2d of %d (median %g)" %
                  ("", ev["small_noise"], ev["cap"], ev["walked_cap_small_noise"], ev["starts"],
                   ev["median_small_noise"]))
    print("training: %d env steps (%d ticks), %.0f s" % (stats["env_steps"], stats["ticks"],
                                                         stats["wall_s"]))


def ppo_available():
    try:
        import torch  # noqa: F401
    except ImportError:
        return False
    return True


# Per-algorithm defaults of the shared options: ARS acts on the post-impact state only, so it needs
# holds fine enough for the residual's change of sign within the stride (see the docstring);
# PPO (ppo_tick.py) acts on the tick observation and was tuned with 30-tick holds, starts at
# 0.05 x the noise and 200-stride episodes.
ALGO_DEFAULTS = {"ars": {"hold": 10, "train_noise": 1.0, "horizon": 30},
                 "ppo": {"hold": 30, "train_noise": 0.05, "horizon": 200}}


def parse_args(argv=None):
    p = ars_arguments(__doc__, "learn_tick_out", generations=150, directions=16, nu=0.05,
                      lr=0.05)
    p.set_defaults(top=8, starts=8)
    p.add_argument("--algo", choices=["ars", "ppo"], default="ars")
    p.add_argument("--segments", type=int, default=13, help="actions (rows of W) per stride")
    p.add_argument("--hold", type=int,
                   help="ticks per action (a hold also ends at the stride's end); default: ARS "
                   "10, PPO 30")
    p.add_argument("--u-max", type=float, default=5.0, help="the environment's residual bound")
    p.add_argument("--train-noise", type=float,
                   help="training and validation start noise, as a fraction of the evaluation's; "
                   "default: ARS 1, PPO 0.05")
    p.add_argument("--small-noise", type=float, default=0.05,
                   help="the evaluation also walks the unseen starts at this fraction of the noise")
    p.add_argument("--normalize", choices=["start", "running"], default="start",
                   help="observation statistics of the starts' post-impact states only, or of "
                   "every post-impact state walked (ARS V2's running statistics)")
    import ppo_tick  # its options only: torch is imported when PPO trains
    ppo_tick.add_arguments(p)
    algo = p.parse_known_args(argv)[0].algo
    p.set_defaults(**ALGO_DEFAULTS[algo])
    return checked_arguments(p, argv, quick_horizon=5, quick_eval=(3, 12),
                             positive=("segments", "hold"))


def main(argv=None):
    args = parse_args(argv)
    if args.algo == "ppo" and not ppo_available():
        print("learn_tick.py --algo ppo needs PyTorch (Debian: apt-get install python3-torch), "
              "which is not installed here; nothing to do. --algo ars needs only numpy.")
        return 0
    if args.algo == "ppo":
        import ppo_tick
        return ppo_tick.main(args)
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()

    def log(text):
        print("[%6.0f s] %s" % (time.monotonic() - t_start, text), flush=True)

    results = {"args": {k: (str(v) if isinstance(v, pathlib.Path) else v)
                        for k, v in vars(args).items()},
               "noise": NOISE, "eval_seed_base": EVAL_SEED_BASE}
    log("ARS, tick mode: %d generations x %d directions (top %d) x %d starts, horizon %d "
        "strides, %d segment(s) of %d ticks" % (args.generations, args.directions, args.top,
                                               args.starts, args.horizon, args.segments,
                                               args.hold))
    saved, curve, stats = ars(args.endpoint, args, log)
    stem = output_stem("learn_tick", args)
    policy_path = args.out / (stem + ".json")
    policy_path.write_text(json.dumps(saved, indent=1) + "\n")
    curve_path = args.out / (stem + "_curve.png")
    plot_curve(curve, args.horizon, "ARS, tick mode: residual hip torque, %d segment(s)" %
               args.segments, curve_path, kept=stats["kept_generation"],
               steps_label="env steps (actions, each held %d ticks or to the impact)" % args.hold)
    act, _ = load_policy(policy_path)
    evaluations = {}
    for name, a in (("ARS residual", act),
                    ("zero residual", lambda post, j: np.zeros((len(post), 1)))):
        log("evaluating %s on the paper's start and %d unseen starts, %d strides" %
            (name, args.eval_starts, args.eval_strides))
        evaluations[name] = evaluate(args.endpoint, a, args.eval_starts, args.eval_strides,
                                     args.hold, label=name, small_noise=args.small_noise,
                                     u_max=args.u_max)
    results.update(policy=policy_path.name, curve=curve_path.name, training=stats,
                   learning_curve=curve, evaluation=evaluations)
    (args.out / (stem + "_results.json")).write_text(json.dumps(results, indent=1) + "\n")
    print_summary(evaluations, stats, args.eval_strides)
    log("done; outputs in %s" % args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
