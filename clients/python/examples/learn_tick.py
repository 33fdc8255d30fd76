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
                          ars_search, checked_arguments, plot_curve)

from tick_common import (ALGO_DEFAULTS, POLICY_FORMAT, TickPolicy, TickWalker,  # noqa: E402,F401
                         evaluate, load_policy, output_stem, print_summary,
                         tick_config)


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


def ppo_available():
    try:
        import torch  # noqa: F401
    except ImportError:
        return False
    return True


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
