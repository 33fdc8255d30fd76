"""PPO for `learn_tick.py --algo ppo`: a residual hip torque from a small MLP, in tick mode.

The environment, the action and its holds are those of learn_tick.py: a residual hip torque
u ∈ [-u_max, u_max] N·m added to the paper's controller (fixed T_set = 1.12842, α = 0.5), one
action per hold of --hold ticks (dt = 0.01 s) through protocol 1.1's multi-tick steps (a hold
also ends at the stride's impact). The policy sees x = [θ1, θ2, θ̇1, θ̇2, t since impact, θ1⁺,
θ2⁺, θ̇1⁺, θ̇2⁺]: the tick observation and the current stride's exact post-impact state (the step
info's post_impact; the reset observation for the first stride), normalized by their running
mean and std over the training observations, z = clip((x - mean) / std, -10, 10).

Policy: a Gaussian in units of u_max with a state-independent log-std,
    a ~ N(μ(z), σ²),  u = u_max · clip(a, -1, 1),  μ = L3 ∘ tanh ∘ L2 ∘ tanh ∘ L1 (--hidden units),
and the deterministic policy u = u_max · clip(μ(z), -1, 1) (validation, evaluation, the saved
policy). A value MLP of the same shape is the baseline.

PPO (Schulman et al., 2017), each iteration: --envs sub-environments walk --steps actions each
(next-step autoreset: the step after an episode ends resets that row and is left out of the
update); advantages by GAE(λ) (Schulman et al., 2016),
    δ_t = r_t + γ (1 - terminated_t) V(x_{t+1}) - V(x_t),
    A_t = δ_t + γ λ (1 - terminated_t)(1 - truncated_t) A_{t+1},
with x_{t+1} the last observation of an episode that ended at t (so a truncation at --horizon
strides bootstraps from it, a failure does not); returns A_t + V(x_t) are the value targets.
Then --epochs passes over --minibatches minibatches of the clipped surrogate
    L = -E[min(ρ Â, clip(ρ, 1 - ε, 1 + ε) Â)] + c_v E[(V - R)²] / 2,  ρ = π(a|z) / π_old(a|z),
with Â the advantages normalized over the batch, Adam, and the actor's and critic's gradients
each clipped to norm --max-grad-norm. Rewards: the environment's tick reward (progress per metre
of hip advance + 1 per stride − 0.001 u² dt), with the failure weight set to --failure-penalty
(subtracted when the walker fails), times --reward-scale in the update only.

After every --valid-every iterations the deterministic policy walks the paper's start and
--valid-starts starts (seeds VALID_SEED_BASE + i) at the training noise for up to --horizon
strides; that is the learning curve, and the saved policy is the one with the best validation
return (the latest of equals). Its evaluation is learn_tick's: the paper's start, --eval-starts
unseen starts (seeds EVAL_SEED_BASE + i) at the full noise and at --small-noise times it,
--eval-strides.

Saved policy (DIR/learn_tick_ppo.json; numpy is enough to run it, see load_policy):
    {"format": "wheelgait-tick-mlp-policy-1", "mode": "tick", "observation_names": [9 names],
     "mean": [9], "std": [9], "clip": 10, "activation": "tanh",
     "layers": [{"W": [[...]], "b": [...]}, ...], "u_max": 5.0, "hold": 30, "dt": 0.01, ...}
    u = u_max · clip(f(clip((x - mean) / std, -clip, clip)), -1, 1),
    f(z) = W_k (... tanh(W_1 z + b_1) ...) + b_k.

Only the functions below "torch" import torch (lazily, with torch.set_num_threads(1)); GAE, the
normalization and the saved policy are numpy, testable without it.
"""
import copy
import json
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import tick_common  # noqa: E402
from learn_stride import (EVAL_SEED_BASE, NOISE, VALID_SEED_BASE, RunningStat,  # noqa: E402
                          make_vector_env, progress)

POLICY_FORMAT = "wheelgait-tick-mlp-policy-1"
OBSERVATION_NAMES = ["theta1", "theta2", "dtheta1", "dtheta2", "time_since_impact",
                     "post_theta1", "post_theta2", "post_dtheta1", "post_dtheta2"]
OBS_CLIP = 10.0


# ---------------------------------------------------------------------------------------------
# numpy: GAE, normalization, the saved policy.

def gae(rewards, values, terminated, truncated, gamma, lam, valid=None):
    """Generalized advantage estimates over a rollout of T steps of N sub-environments.

    rewards, terminated, truncated, valid: (T, N) for step t; values: (T + 1, N), values[t] the
    value of the observation step t acted on, values[t + 1] that of the observation it returned
    (the episode's last one if it ended at t). valid[t] False: step t was an autoreset (no
    transition; its advantage is 0). Returns (advantages, returns = advantages + values[:T])."""
    rewards = np.asarray(rewards, dtype=float)
    T = len(rewards)
    term = np.asarray(terminated, dtype=bool)
    ended = term | np.asarray(truncated, dtype=bool)
    valid = np.ones_like(term) if valid is None else np.asarray(valid, dtype=bool)
    values = np.asarray(values, dtype=float)
    adv = np.zeros_like(rewards)
    last = np.zeros(rewards.shape[1:])
    for t in range(T - 1, -1, -1):
        delta = rewards[t] + gamma * np.where(term[t], 0.0, values[t + 1]) - values[t]
        last = np.where(valid[t], delta + gamma * lam * np.where(ended[t], 0.0, last), 0.0)
        adv[t] = last
    return adv, adv + values[:T]


class Normalizer:
    """z = clip((x - mean) / std, -clip, clip) with RunningStat's mean and std, frozen between
    updates (update() pushes a batch and refreezes)."""

    def __init__(self, dim, clip=OBS_CLIP):
        self.stat, self.clip = RunningStat(dim), clip
        self.mean, self.std = np.zeros(dim), np.ones(dim)

    def update(self, x):
        self.stat.push(x)
        self.mean, self.std = self.stat.mean.copy(), self.stat.std.copy()

    def __call__(self, x):
        return np.clip((np.asarray(x) - self.mean) / self.std, -self.clip, self.clip)


def features(obs, post):
    """x (n, 9): the tick observation (n, 5) and the stride's post-impact state (n, 4)."""
    return np.concatenate([np.asarray(obs, dtype=float), np.asarray(post, dtype=float)], axis=-1)


def mlp(layers, z):
    """f(z) of the saved policy: tanh between the affine layers, none after the last."""
    h = np.asarray(z, dtype=float)
    for k, layer in enumerate(layers):
        h = h @ np.asarray(layer["W"], dtype=float).T + np.asarray(layer["b"], dtype=float)
        if k < len(layers) - 1:
            h = np.tanh(h)
    return h


def policy_act(saved):
    """The deterministic policy of a saved dict: act(obs (n, 5), post (n, 4)) -> u (n, 1)."""
    layers = [{"W": np.asarray(l["W"], dtype=float), "b": np.asarray(l["b"], dtype=float)}
              for l in saved["layers"]]
    mean, std = np.asarray(saved["mean"], dtype=float), np.asarray(saved["std"], dtype=float)
    clip, u_max = float(saved["clip"]), float(saved["u_max"])

    def act(obs, post):
        z = np.clip((features(obs, post) - mean) / std, -clip, clip)
        return u_max * np.clip(mlp(layers, z), -1.0, 1.0)

    return act


def load_policy(path):
    """A saved PPO tick policy as act(obs (n, 5), post (n, 4)) -> u (n, 1), and its dict."""
    saved = json.loads(pathlib.Path(path).read_text())
    if saved.get("format") != POLICY_FORMAT:
        raise ValueError("%s: format %r, expected %r" % (path, saved.get("format"),
                                                         POLICY_FORMAT))
    return policy_act(saved), saved


# ---------------------------------------------------------------------------------------------
# Walking a deterministic policy: learn_tick's TickWalker, with the tick observation.

class _Recorder:
    """The vector env, keeping the last observation it returned."""

    def __init__(self, env):
        self.env, self.obs = env, None

    def reset(self, **kwargs):
        self.obs, info = self.env.reset(**kwargs)
        return self.obs, info

    def step(self, actions):
        out = self.env.step(actions)
        self.obs = out[0]
        return out

    def close(self):
        self.env.close()


class ObservingWalker(tick_common.TickWalker):
    """TickWalker whose act also sees the tick observation: walk(act, seeds, ...) with
    act(obs (P, S, 5), post (P, S, 4), hold_index (P, S)) -> u (P, S, 1)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.env = _Recorder(self.env)

    def walk(self, act, seeds, on_obs=None, progress=None):
        P, S = self.P, self.S
        return super().walk(lambda post, j: act(self.env.obs.reshape(P, S, -1), post, j),
                            seeds, on_obs=on_obs, progress=progress)


def env_config(strides, noise, u_max, failure=None):
    """learn_tick's tick config with the residual bound u_max and the failure weight."""
    config = tick_common.tick_config(strides, noise)
    config["u_max"] = float(u_max)
    if failure:
        config["reward"] = {"failure": float(failure)}
    return config


def evaluate(endpoint, act, n_starts, strides, hold, u_max, label=None, small_noise=None):
    """tick_common.evaluate for act(obs (n, 5), post (n, 4)) -> u (n, 1) at the bound u_max:
    the paper's start, n_starts unseen noisy starts and (small_noise < 1) the same seeds at that
    fraction of the noise, each up to `strides`; the same keys as tick_common.evaluate."""
    return tick_common.evaluate(endpoint, act, n_starts, strides, hold, label=label,
                               small_noise=small_noise, u_max=u_max, walker=ObservingWalker,
                               walk_act=lambda o, p, j: act(o[0], p[0])[None],
                               config=env_config)


# ---------------------------------------------------------------------------------------------
# Options.

def add_arguments(p):
    """learn_tick.py's PPO options (its --hold, --u-max, --horizon, --train-noise, --seed,
    --valid-starts, --eval-* are shared with ARS)."""
    g = p.add_argument_group("PPO (--algo ppo)")
    g.add_argument("--iterations", type=int, default=50, help="PPO iterations")
    g.add_argument("--envs", type=int, default=64, help="sub-environments walked in a rollout")
    g.add_argument("--steps", type=int, default=128, help="actions per sub-environment a rollout")
    g.add_argument("--epochs", type=int, default=10)
    g.add_argument("--minibatches", type=int, default=8)
    g.add_argument("--gamma", type=float, default=0.995, help="discount per action")
    g.add_argument("--lam", type=float, default=0.95, help="GAE λ")
    g.add_argument("--clip", type=float, default=0.2, help="surrogate clip ε")
    g.add_argument("--ppo-lr", type=float, default=3e-4, help="Adam step size")
    g.add_argument("--hidden", type=int, default=64, help="units in each of the 2 hidden layers")
    g.add_argument("--log-std", type=float, default=-0.7,
                   help="initial log σ (action in units of u_max)")
    g.add_argument("--value-coef", type=float, default=0.5)
    g.add_argument("--max-grad-norm", type=float, default=0.5)
    g.add_argument("--target-kl", type=float, default=0.03,
                   help="stop an update's epochs when the approximate KL passes this (0: never)")
    g.add_argument("--failure-penalty", type=float, default=10.0,
                   help="the environment's reward.failure (subtracted when the walker fails)")
    g.add_argument("--reward-scale", type=float, default=0.02,
                   help="rewards times this in the update (value targets of order 1)")
    g.add_argument("--valid-every", type=int, default=3, help="iterations between validations")


def quick(args):
    """--quick: a PPO run of seconds."""
    args.iterations, args.envs, args.steps, args.epochs, args.minibatches = 2, 4, 16, 2, 2
    args.hidden, args.valid_every = 8, 1


def tag(args):
    """Output names: learn_tick_ppo (u_max 5), learn_tick_ppo_umax20 (--u-max 20),
    learn_tick_ppo_umax40_train1 (--u-max 40 --train-noise 1), ... (tick_common.output_stem)."""
    return tick_common.output_stem("learn_tick_ppo", args)


# ---------------------------------------------------------------------------------------------
# torch: the model, rollouts, the update.

def _torch():
    import torch

    torch.set_num_threads(1)
    return torch


def make_model(torch, obs_dim, hidden, log_std):
    """(actor, critic, log_std): tanh MLPs in float64 with orthogonal initialization (gain √2 in
    the hidden layers, 0.01 on the actor's output, 1 on the critic's)."""
    nn = torch.nn

    def net(out_gain):
        layers = [nn.Linear(obs_dim, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(),
                  nn.Linear(hidden, 1)]
        for layer in layers:
            if isinstance(layer, nn.Linear):
                nn.init.orthogonal_(layer.weight, out_gain if layer is layers[-1] else 2 ** 0.5)
                nn.init.zeros_(layer.bias)
        return nn.Sequential(*layers).double()

    return net(0.01), net(1.0), nn.Parameter(torch.full((1,), float(log_std),
                                                        dtype=torch.float64))


def export(actor, log_std, normalizer, args, extra=None):
    """The saved form of the deterministic policy (see the module docstring)."""
    layers = [{"W": m.weight.detach().numpy().tolist(), "b": m.bias.detach().numpy().tolist()}
              for m in actor if hasattr(m, "weight")]
    out = {"format": POLICY_FORMAT, "mode": "tick", "algorithm": "PPO",
           "observation_names": OBSERVATION_NAMES, "action_names": ["u_residual"],
           "mean": normalizer.mean.tolist(), "std": normalizer.std.tolist(),
           "clip": normalizer.clip, "activation": "tanh", "layers": layers,
           "log_std": log_std.detach().numpy().tolist(), "u_max": float(args.u_max),
           "hold": args.hold, "dt": 0.01}
    out.update(extra or {})
    return out


class Rollouts:
    """--envs training sub-environments (next-step autoreset), walked --steps actions a call."""

    def __init__(self, endpoint, args, rng):
        noise = {k: v * args.train_noise for k, v in NOISE.items()}
        self.env = make_vector_env(endpoint, args.envs, "tick",
                                   env_config(args.horizon, noise, args.u_max,
                                              args.failure_penalty), ticks=args.hold)
        self.u_max = float(args.u_max)
        obs, _ = self.env.reset(seed=[int(s) for s in rng.integers(0, 2 ** 32 - 1,
                                                                   size=args.envs)])
        self.obs, self.post = obs, obs[:, :4].copy()
        self.pending = np.zeros(args.envs, dtype=bool)  # ended: the next step resets the row
        self.steps = self.ticks = 0

    def collect(self, sample, T):
        """sample(x (n, 9)) -> (a (n,), log π(a) (n,), V (n,)). Returns a dict of the rollout's
        arrays: x (T + 1, n, 9), a, logp, reward, terminated, truncated, valid (T, n), values
        (T + 1, n), and the strides and outcomes of the episodes that ended."""
        n = len(self.obs)
        x = np.zeros((T + 1, n, 9))
        a, logp, reward = np.zeros((T, n)), np.zeros((T, n)), np.zeros((T, n))
        values = np.zeros((T + 1, n))
        term, trunc = np.zeros((T, n), dtype=bool), np.zeros((T, n), dtype=bool)
        valid = np.zeros((T, n), dtype=bool)
        ended_strides, outcomes = [], []
        for t in range(T + 1):
            x[t] = features(self.obs, self.post)
            at, lt, values[t] = sample(x[t])
            if t == T:
                break
            a[t], logp[t], valid[t] = at, lt, ~self.pending
            u = np.where(self.pending, 0.0, self.u_max * np.clip(at, -1.0, 1.0))
            obs, r, te, tr, info = self.env.step(u[:, None])
            reward[t], term[t], trunc[t] = r, te, tr
            self.steps += int(valid[t].sum())
            self.ticks += int(np.asarray(info["ticks"])[valid[t]].sum())
            done = valid[t] & (te | tr)
            ended_strides.extend(np.asarray(info["strides"])[done].tolist())
            outcomes.extend(np.where(te, info["outcome"], "cap")[done].tolist())
            post = np.asarray(info["post_impact"]).reshape(n, 4)
            stride = np.asarray(info["stride_ended"], dtype=bool)
            self.post[stride] = post[stride]
            reset = np.asarray(info["reset"], dtype=bool)
            self.post[reset] = obs[reset, :4]
            self.obs, self.pending = obs, valid[t] & (te | tr)
        return {"x": x, "a": a, "logp": logp, "reward": reward, "terminated": term,
                "truncated": trunc, "valid": valid, "values": values,
                "ended_strides": ended_strides, "outcomes": outcomes}

    def close(self):
        self.env.close()


def update(torch, actor, critic, log_std, optimizer, batch, args, rng):
    """--epochs passes of the clipped surrogate over the valid samples; returns statistics."""
    keep = batch["valid"].reshape(-1)
    z = torch.as_tensor(batch["z"][:-1].reshape(-1, 9)[keep])
    a = torch.as_tensor(batch["a"].reshape(-1)[keep])
    old = torch.as_tensor(batch["logp"].reshape(-1)[keep])
    adv = batch["adv"].reshape(-1)[keep]
    adv = torch.as_tensor((adv - adv.mean()) / (adv.std() + 1e-8))
    ret = torch.as_tensor(batch["ret"].reshape(-1)[keep])
    n = len(a)
    size = max(1, n // args.minibatches)
    stats = {"kl": 0.0, "clip_fraction": 0.0, "value_loss": 0.0, "policy_loss": 0.0, "passes": 0}
    for epoch in range(args.epochs):
        order = rng.permutation(n)
        kls = []
        for start in range(0, n - size + 1, size):
            mb = torch.as_tensor(order[start:start + size])
            mu = actor(z[mb]).squeeze(-1)
            dist = torch.distributions.Normal(mu, log_std.exp().expand_as(mu))
            logratio = dist.log_prob(a[mb]) - old[mb]
            ratio = logratio.exp()
            pg = -torch.min(ratio * adv[mb], ratio.clamp(1 - args.clip, 1 + args.clip) * adv[mb])
            v_loss = 0.5 * ((critic(z[mb]).squeeze(-1) - ret[mb]) ** 2).mean()
            loss = pg.mean() + args.value_coef * v_loss
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(list(actor.parameters()) + [log_std],
                                           args.max_grad_norm)
            torch.nn.utils.clip_grad_norm_(critic.parameters(), args.max_grad_norm)
            optimizer.step()
            with torch.no_grad():
                kls.append(float(((ratio - 1) - logratio).mean()))
                stats["clip_fraction"] += float(((ratio - 1).abs() > args.clip).double().mean())
                stats["value_loss"] += float(v_loss)
                stats["policy_loss"] += float(pg.mean())
                stats["passes"] += 1
        stats["kl"] = float(np.mean(kls))
        stats["epochs"] = epoch + 1
        if args.target_kl and stats["kl"] > args.target_kl:
            break
    for k in ("clip_fraction", "value_loss", "policy_loss"):
        stats[k] /= max(stats["passes"], 1)
    return stats


def validate(endpoint, act, args, walkers):
    """The deterministic policy from the paper's start and the validation starts, at the
    training noise, up to --horizon strides: (mean return, mean strides, paper's strides,
    env steps, ticks)."""
    total, strides, steps, ticks = [], [], 0, 0
    for walker, seeds in walkers:
        before = walker.ticks
        ret, k, _, n = walker.walk(lambda o, p, j: act(o[0], p[0])[None], seeds)
        total.extend(ret[0])
        strides.extend(k[0])
        steps, ticks = steps + n, ticks + walker.ticks - before
    return float(np.mean(total)), float(np.mean(strides)), int(strides[0]), steps, ticks


def train(endpoint, args, log):
    """Trains the PPO residual; returns (saved policy dict, curve, training stats)."""
    torch = _torch()
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    t0 = time.monotonic()
    actor, critic, log_std = make_model(torch, 9, args.hidden, args.log_std)
    optimizer = torch.optim.Adam(list(actor.parameters()) + list(critic.parameters()) +
                                 [log_std], lr=args.ppo_lr, eps=1e-5)
    normalizer = Normalizer(9)
    noise = {k: v * args.train_noise for k, v in NOISE.items()}
    rollouts, walkers = None, []
    curve, best, valid_steps, valid_ticks = [], None, 0, 0
    generator = torch.Generator().manual_seed(args.seed)

    def sample(x):
        with torch.no_grad():
            z = torch.as_tensor(normalizer(x))
            mu = actor(z).squeeze(-1)
            std = log_std.exp().expand_as(mu)
            a = mu + std * torch.randn(mu.shape, generator=generator, dtype=torch.float64)
            logp = torch.distributions.Normal(mu, std).log_prob(a)
            return a.numpy(), logp.numpy(), critic(z).squeeze(-1).numpy()

    try:
        rollouts = Rollouts(endpoint, args, rng)  # the first rollout acts on z = x
        for start_noise, seeds in ((None, [0]), (noise, [VALID_SEED_BASE + i
                                                         for i in range(args.valid_starts)])):
            walkers.append((ObservingWalker(endpoint, 1, len(seeds),
                                            env_config(args.horizon, start_noise, args.u_max,
                                                       args.failure_penalty), args.hold),
                            seeds))
        for it in progress(range(args.iterations), desc="PPO iterations"):
            batch = rollouts.collect(sample, args.steps)
            batch["z"] = normalizer(batch["x"])  # the statistics the rollout acted on
            batch["adv"], batch["ret"] = gae(batch["reward"] * args.reward_scale,
                                             batch["values"], batch["terminated"],
                                             batch["truncated"], args.gamma, args.lam,
                                             batch["valid"])
            stats = update(torch, actor, critic, log_std, optimizer, batch, args, rng)
            normalizer.update(batch["x"][:-1][batch["valid"]])
            entry = {"iteration": it + 1, "episodes": len(batch["ended_strides"]),
                     "episode_strides": float(np.mean(batch["ended_strides"]))
                     if batch["ended_strides"] else None,
                     "sigma": float(log_std.exp()), **{k: stats[k] for k in
                                                       ("kl", "clip_fraction", "value_loss",
                                                        "epochs")}}
            text = ""
            if (it + 1) % args.valid_every == 0 or it + 1 == args.iterations:
                saved = export(actor, log_std, normalizer, args)
                vret, vk, paper_k, n, k = validate(endpoint, policy_act(saved), args, walkers)
                valid_steps, valid_ticks = valid_steps + n, valid_ticks + k
                entry.update(**{"return": vret, "strides": vk, "paper_strides": paper_k})
                if best is None or vret >= best["return"]:
                    best = {"return": vret, "iteration": it + 1, "saved": saved,
                            "actor": copy.deepcopy(actor.state_dict())}
                text = "  validation return %7.2f strides %6.1f/%d (paper start %d)" % (
                    vret, vk, args.horizon, paper_k)
            elapsed = time.monotonic() - t0
            entry.update(env_steps=rollouts.steps + valid_steps,
                         ticks=rollouts.ticks + valid_ticks, elapsed_s=elapsed)
            curve.append(entry)
            log("iter %3d/%d  episodes %3d (mean %s strides)  σ %.3f  kl %.4f clip %.2f%s  env "
                "steps %8d (%d ticks)  %5.0f s elapsed, ~%.0f s left" %
                (it + 1, args.iterations, entry["episodes"],
                 "%.1f" % entry["episode_strides"] if entry["episodes"] else "-",
                 entry["sigma"], stats["kl"], stats["clip_fraction"], text, entry["env_steps"],
                 entry["ticks"], elapsed, elapsed / (it + 1) * (args.iterations - it - 1)))
    finally:
        for walker, _ in walkers:
            walker.close()
        if rollouts is not None:
            rollouts.close()
    log("kept the policy of iteration %d (validation return %.2f)" % (best["iteration"],
                                                                        best["return"]))
    saved = best["saved"]
    saved.update({"iteration": best["iteration"], "seed": args.seed,
                  "train_noise": args.train_noise, "failure_penalty": args.failure_penalty,
                  "hyperparameters": {k: getattr(args, k) for k in (
                      "iterations", "envs", "steps", "epochs", "minibatches", "gamma", "lam",
                      "clip", "ppo_lr", "hidden", "log_std", "value_coef", "max_grad_norm",
                      "target_kl", "reward_scale", "horizon", "valid_every")}})
    # a check of the saved form: the kept torch actor's mean on a few inputs x, whose
    # normalized z = (x - mean) / std are standard normal draws
    actor.load_state_dict(best["actor"])
    mean, std = np.asarray(saved["mean"]), np.asarray(saved["std"])
    probe = np.random.default_rng(1).normal(0.0, 1.0, (8, 9))
    x = probe * std + mean
    with torch.no_grad():
        mu = actor(torch.as_tensor(np.clip((x - mean) / std, -OBS_CLIP, OBS_CLIP)))
    check = {"x": x.tolist(), "u": (args.u_max * np.clip(mu.numpy()[:, 0], -1, 1)).tolist()}
    return saved, curve, {"env_steps": rollouts.steps + valid_steps,
                          "ticks": rollouts.ticks + valid_ticks,
                          "training_env_steps": rollouts.steps, "training_ticks": rollouts.ticks,
                          "wall_s": time.monotonic() - t0, "kept_iteration": best["iteration"],
                          "export_check": check}


# ---------------------------------------------------------------------------------------------
# Plot and main.

def plot(curve, horizon, title, path, kept=None):
    """Validation strides and the training episodes' strides against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
    v = [c for c in curve if "strides" in c]
    ax.plot([c["env_steps"] for c in v], [c["strides"] for c in v], "o-", ms=3,
            label="validation: strides (mean, deterministic)")
    ax.plot([c["env_steps"] for c in v], [c["paper_strides"] for c in v], "s:", ms=3,
            label="validation: paper's start")
    e = [c for c in curve if c["episode_strides"] is not None]
    ax.plot([c["env_steps"] for c in e], [c["episode_strides"] for c in e], "--",
            label="training episodes that ended: strides")
    ax.axhline(horizon, color="0.6", lw=0.8)
    if kept is not None:
        ax.axvline(curve[kept - 1]["env_steps"], color="0.3", lw=0.8, ls="-.",
                   label="policy kept (iteration %d)" % kept)
    ax.set_xlabel("env steps (actions, each held up to the hold or to the impact)")
    ax.set_ylabel("strides (cap %d)" % horizon)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(args):
    """learn_tick.py --algo ppo (torch installed): train, save, evaluate, summarize."""
    if args.quick:
        quick(args)
    for name in ("iterations", "envs", "steps", "epochs", "minibatches", "hidden",
                 "valid_every"):
        if getattr(args, name) < 1:
            print("--%s must be >= 1" % name.replace("_", "-"), file=sys.stderr)
            return 2
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()

    def log(text):
        print("[%6.0f s] %s" % (time.monotonic() - t_start, text), flush=True)

    name = tag(args)
    log("PPO, tick mode: %d iterations x %d envs x %d actions of %d ticks, u_max %g, horizon "
        "%d strides, training noise %g x" % (args.iterations, args.envs, args.steps, args.hold,
                                             args.u_max, args.horizon, args.train_noise))
    saved, curve, stats = train(args.endpoint, args, log)
    check = stats.pop("export_check")
    policy_path = args.out / (name + ".json")
    policy_path.write_text(json.dumps(saved, indent=1) + "\n")
    curve_path = args.out / (name + "_curve.png")
    plot(curve, args.horizon, "PPO, tick mode: residual hip torque (u_max %g N·m)" % args.u_max,
         curve_path, kept=stats["kept_iteration"])
    act, _ = load_policy(policy_path)
    evaluations = {}
    for label, a, evaluator in (
            ("PPO residual", act, lambda a, label: evaluate(
                args.endpoint, a, args.eval_starts, args.eval_strides, args.hold, args.u_max,
                label=label, small_noise=args.small_noise)),
            ("zero residual", lambda post, j: np.zeros((len(post), 1)),
             lambda a, label: tick_common.evaluate(args.endpoint, a, args.eval_starts,
                                                  args.eval_strides, args.hold, label=label,
                                                  small_noise=args.small_noise))):
        log("evaluating %s on the paper's start and %d unseen starts, %d strides" %
            (label, args.eval_starts, args.eval_strides))
        evaluations[label] = evaluator(a, label)
    results = {"args": {k: (str(v) if isinstance(v, pathlib.Path) else v)
                        for k, v in vars(args).items()},
               "noise": NOISE, "eval_seed_base": EVAL_SEED_BASE, "policy": policy_path.name,
               "curve": curve_path.name, "training": stats, "learning_curve": curve,
               "evaluation": evaluations, "export_check": check}
    (args.out / (name + "_results.json")).write_text(json.dumps(results, indent=1) + "\n")
    tick_common.print_summary(evaluations, stats, args.eval_strides)
    log("done; outputs in %s" % args.out)
    return 0
