"""What the tick-mode examples share (learn_tick.py's ARS, ppo_tick.py's PPO, baseline.py): the
tick configuration, the linear residual policy and its file format, the walker that holds a
residual over a stride's segments, the evaluation on the paper's and unseen starts, and the
closing summary. learn_tick.py and ppo_tick.py import this; neither imports the other for it.
"""
import json
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from learn_stride import EVAL_SEED_BASE, NOISE, make_vector_env  # noqa: E402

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


# Per-algorithm defaults of the shared options: ARS acts on the post-impact state only, so it needs
# holds fine enough for the residual's change of sign within the stride (see the docstring);
# PPO (ppo_tick.py) acts on the tick observation and was tuned with 30-tick holds, starts at
# 0.05 x the noise and 200-stride episodes.
ALGO_DEFAULTS = {"ars": {"hold": 10, "train_noise": 1.0, "horizon": 30},
                 "ppo": {"hold": 30, "train_noise": 0.05, "horizon": 200}}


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
