#!/usr/bin/env python3
"""The deadbeat residual: tick mode's analytic baseline, and a bound on what any residual can do.

The stride map of the Table II orbit is linearized on the post-impact section
x = (θ1, θ̇1, θ̇2) (θ2 = -θ1 after every impact), with a residual u_j held over window j of
`hold` ticks (window j covers ticks [j·hold, (j+1)·hold) of the stride), by central differences
through the server in tick mode, after Newton on the fixed point x*:

    δx' = A δx + B u,    |u_j| <= u_max.

A has one unstable eigenvalue λ (the paper's multiplier, 3.84) with left eigenvector w, scaled so
that w·v = 1 for its right eigenvector v, and the unstable coordinate z = w·δx obeys

    z' = λ z + g·u,    g = wᵀB.

Authority bound: |z'| >= λ|z| - u_max ‖g‖₁, so from |z| > u_max ‖g‖₁ / (λ - 1) the deviation
grows under every admissible residual (to first order): such starts cannot be held near the orbit
by any residual policy, learned or not.

Deadbeat residual: the smallest peak torque that cancels λz in one stride,
u_j = -sign(g_j) λ z / ‖g‖₁, clipped to ±u_max (bang-bang once saturated). It is linear in x⁺
per window, so it is saved as a learn_tick policy (W[j] = -sign(g_j) λ [w_θ1, 0, w_θ̇1, w_θ̇2, 0]
/ (‖g‖₁ u_max), the last entry the bias; mean = x*, std = 1, a last row of zeros for holds past
the windows) that
learn_tick.load_policy and learn_tick.evaluate run.

Search (--search-u-max): the bound is first order. Per unseen start, a cross-entropy search over
open-loop profiles (u_0 .. u_{m-1}) ∈ [-u_max, u_max]^m of the first stride (--search-windows
windows; --population profiles a round, the best quarter kept, --rounds rounds, seeded by
--seed; the bounds in increasing order, each starting from the last one's profiles, which are
admissible at the larger bound) looks for a profile under which the first stride ends in an
impact, and ends it inside the bound (|z1| < u_max ‖g‖₁ / (λ - 1), from where the residual can
hold z to first order); the starts it found no impact for are searched again, longer. The stride
is deterministic given the start, so whatever a feedback policy does from a start is one such
profile (at the windows' resolution): a start for which no profile ends stride 1 in an impact is
lost to every residual policy. It reports the counts and the lost starts: a search, not a proof.

Outputs in --out DIR: residual_deadbeat.json (x*, A, B, λ, w, g, the bound per u_max, the
evaluation of each deadbeat policy, the search's counts), residual_deadbeat.png (g_j over the
stride; the counts against u_max) and learn_tick_deadbeat_<u_max>.json (the policies).

Usage (a server from the README running):
  /usr/bin/python3 clients/python/examples/residual_deadbeat.py [--endpoint tcp://127.0.0.1:5555]
      [--hold 10] [--u-max 5 10 20 40] [--eval-starts 64] [--eval-strides 1000] [--out DIR]
      [--search-u-max 5 20 40] [--search-windows 25] [--population 32] [--rounds 10]
      [--seed 0] [--quick]
"""
import argparse
import json
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from learn_stride import EVAL_SEED_BASE, NOISE, make_vector_env  # noqa: E402
from learn_tick import POLICY_FORMAT, evaluate, load_policy  # noqa: E402

SECTION = [0, 2, 3]  # (θ1, θ̇1, θ̇2) in [θ1, θ2, θ̇1, θ̇2]
PAPER_POST = [-0.25, 0.25, 1.1758517, 0.5638140]  # Table II's post-impact state, Newton's start
DT = 0.01  # the environment's default control period [s]
SMALL_NOISE = 0.05  # the evaluation also walks the unseen starts at this fraction of the noise


def one_stride(endpoint, posts, U, hold, u_max):
    """From post-impact states posts (n, 4), one stride with u = U[:, j] over window j (0 after
    the last window) -> (post-impact states (n, 4), outcomes (n,), ticks (n,))."""
    posts, U = np.atleast_2d(posts), np.atleast_2d(U)
    env = make_vector_env(endpoint, len(U), "tick", {"max_strides": 2, "u_max": float(u_max)},
                          ticks=int(hold))
    try:
        env.reset(options={"post_impact": posts})
        return walk_first_stride(env, U)
    finally:
        env.close()


def walk_first_stride(env, U):
    """Steps a just-reset tick env (one hold a step) with u = U[:, j] over window j (0 after the
    last window) until each row's first stride has ended -> (post-impact states (n, 4), NaN
    where the stride ended otherwise; outcomes (n,); ticks walked (n,))."""
    n, m = U.shape
    done, out = np.zeros(n, bool), np.full((n, 4), np.nan)
    outcomes, ticks = np.array(["none"] * n, dtype=object), np.zeros(n, dtype=int)
    j = 0
    while not done.all():
        u = U[:, j] if j < m else np.zeros(n)
        _, _, terminated, _, info = env.step(np.where(done, 0.0, u)[:, None])
        ticks[~done] += np.asarray(info["ticks"])[~done]
        ended = ~done & (np.asarray(info["stride_ended"]) | terminated)
        impact = ended & (np.asarray(info["outcome"]) == "impact")
        out[impact] = np.asarray(info["post_impact"]).reshape(n, 4)[impact]
        outcomes[ended] = np.asarray(info["outcome"])[ended]
        done |= ended
        j += 1
    return out, outcomes, ticks


def _section_jacobian(endpoint, x, hold, m, h):
    """(x' - x, A, stride ticks) at x by central differences of size h on the section."""
    rows = [x.copy()]
    for k in SECTION:
        for sign in (1, -1):
            p = x.copy()
            p[k] += sign * h
            if k == 0:
                p[1] = -p[0]
            rows.append(p)
    out, outcomes, ticks = one_stride(endpoint, np.array(rows), np.zeros((len(rows), m)), hold,
                                      1.0)
    if not (outcomes == "impact").all():
        raise RuntimeError("the linearization strides did not all end in an impact: %s" %
                           outcomes.tolist())
    A = np.column_stack([(out[1 + 2 * i] - out[2 + 2 * i])[SECTION] / (2 * h)
                         for i in range(3)])
    return (out[0] - x)[SECTION], A, int(ticks[0])


def linearize(endpoint, hold, h=1e-6, eps=0.5, newton=4):
    """x*, A, B (per N·m) and the unstable mode (λ, w, g = wᵀB) of the Table II orbit."""
    x, m = np.array(PAPER_POST, dtype=float), 1
    for _ in range(newton):
        f, A, ticks = _section_jacobian(endpoint, x, hold, m, h)
        x[SECTION] += np.linalg.solve(A - np.eye(3), -f)
        x[1] = -x[0]
    f, A, ticks = _section_jacobian(endpoint, x, hold, m, h)
    m = -(-ticks // hold)  # windows that cover the stride
    U = np.zeros((2 * m, m))
    for j in range(m):
        U[2 * j, j], U[2 * j + 1, j] = eps, -eps
    out, outcomes, _ = one_stride(endpoint, np.tile(x, (2 * m, 1)), U, hold, 2 * eps)
    if not (outcomes == "impact").all():
        raise RuntimeError("the input-sensitivity strides did not all end in an impact")
    B = np.column_stack([(out[2 * j] - out[2 * j + 1])[SECTION] / (2 * eps) for j in range(m)])
    lam, w = unstable_mode(A)
    return {"x": x.tolist(), "residual": float(np.abs(f).max()), "A": A.tolist(),
            "B": B.tolist(), "lambda": lam, "w": w.tolist(), "g": (w @ B).tolist(),
            "hold": int(hold), "windows": m, "stride_ticks": ticks}


def unstable_mode(A):
    """(λ, w): A's eigenvalue of largest modulus (real here) and its left eigenvector, scaled so
    that w·v = 1 for the right one (z = w·δx is then the coordinate along v)."""
    values, right = np.linalg.eig(A)
    i = int(np.argmax(np.abs(values)))
    left_values, left = np.linalg.eig(A.T)
    w = np.real(left[:, int(np.argmax(np.abs(left_values)))])
    return float(np.real(values[i])), w / (w @ np.real(right[:, i]))


def bound(lin, u_max):
    """The largest |z| from which some admissible residual does not let z grow (first order)."""
    return u_max * np.abs(lin["g"]).sum() / (lin["lambda"] - 1)


def start_z(endpoint, lin, seeds, noise=NOISE):
    """The unstable coordinate z = w·(x⁺ - x*) of each seeded noisy start."""
    env = make_vector_env(endpoint, len(seeds), "tick", {"max_strides": 1,
                                                         "start_noise": dict(noise)})
    try:
        obs, _ = env.reset(seed=[int(s) for s in seeds])
    finally:
        env.close()
    return (obs[:, SECTION] - np.asarray(lin["x"])[SECTION]) @ np.asarray(lin["w"])


def search_first_stride(endpoint, lin, seeds, u_max, population, rounds, rng, log=None,
                        windows=None, start=None):
    """The per-start search of the module docstring. start: (mean profiles (S, m), best |z1|
    (S,)) of a search at a smaller bound, whose profiles are admissible here too, to start from.

    A profile's score is |z1| when stride 1 ends in an impact, else 1000 minus the ticks it
    lasted (a failure that comes later is better), and each round keeps the best quarter.
    Returns {"impact": starts with a profile found that ends stride 1 in an impact, "inside":
    starts with one that ends it inside the first-order bound (|z1| < bound), "best_abs_z1"
    per start (inf: none ends in an impact), "z0", "mean" (the last mean profiles)}."""
    S, P, m = len(seeds), int(population), int(windows or lin["windows"])
    x, w = np.asarray(lin["x"]), np.asarray(lin["w"])
    env = make_vector_env(endpoint, S * P, "tick", {"max_strides": 2, "u_max": float(u_max),
                                                    "start_noise": dict(NOISE)},
                          ticks=lin["hold"])
    mu, sd = np.zeros((S, m)), np.full((S, m), u_max / 2)
    best = np.full(S, np.inf)
    if start is not None:
        mu, best = np.clip(np.array(start[0], dtype=float), -u_max, u_max), np.array(start[1])
    radius = bound(lin, u_max)
    try:
        for k in range(int(rounds)):
            U = np.clip(mu[:, None] + sd[:, None] * rng.standard_normal((S, P, m)), -u_max, u_max)
            U[:, 0] = np.clip(mu, -u_max, u_max)  # the mean itself is always tried
            obs, _ = env.reset(seed=[int(s) for s in seeds for _ in range(P)])
            z0 = ((obs[::P, SECTION] - x[SECTION]) @ w)
            post, outcomes, lasted = walk_first_stride(env, U.reshape(S * P, m))
            impact = outcomes == "impact"
            z1 = np.full(S * P, np.inf)
            z1[impact] = np.abs((post[impact][:, SECTION] - x[SECTION]) @ w)
            score = np.where(np.isfinite(z1), z1, 1000.0 - lasted).reshape(S, P)
            elite = np.argsort(score, axis=1)[:, :max(1, P // 4)]
            chosen = np.take_along_axis(U, elite[:, :, None], axis=1)
            mu, sd = chosen.mean(axis=1), chosen.std(axis=1) + 0.02 * u_max
            best = np.minimum(best, z1.reshape(S, P).min(axis=1))
            if log:
                log("search u_max %g, round %d of %d: %d of %d starts end stride 1 in an impact, "
                    "%d inside the bound" % (u_max, k + 1, rounds, np.isfinite(best).sum(), S,
                                             (best < radius).sum()))
    finally:
        env.close()
    return {"u_max": float(u_max), "impact": int(np.isfinite(best).sum()),
            "inside": int((best < radius).sum()), "bound_z": radius, "starts": S,
            "rounds": int(rounds), "population": P, "best_abs_z1": [float(b) for b in best],
            "z0": z0.tolist(), "mean": mu.tolist()}


def search(args, lin, seeds, u_max, rng, log, start=None):
    """search_first_stride over --search-windows windows (from `start`, the result of a search
    at a smaller bound, if given), then again, with twice the population and 2.5 times the
    rounds, on the starts for which it found no profile ending in an impact (the second pass's
    finds replace the first's)."""
    begin = None if start is None else (start["mean"], start["best_abs_z1"])
    found = search_first_stride(args.endpoint, lin, seeds, u_max, args.population, args.rounds,
                                rng, log, args.search_windows, begin)
    lost = [i for i, b in enumerate(found["best_abs_z1"]) if not np.isfinite(b)]
    found.update(windows=args.search_windows, lost_first_pass=[int(seeds[i]) for i in lost])
    if lost:
        again = search_first_stride(args.endpoint, lin, [seeds[i] for i in lost], u_max,
                                    2 * args.population, -(-5 * args.rounds // 2), rng, log,
                                    args.search_windows)  # afresh: the first pass found nothing
        merge_second_pass(found, lost, again)
    found["lost"] = [int(seeds[i]) for i, b in enumerate(found["best_abs_z1"])
                     if not np.isfinite(b)]
    return found


def merge_second_pass(found, lost, again):
    """Puts a second pass's results (on the starts `lost`, indices into found's) into found."""
    for k, i in enumerate(lost):
        found["best_abs_z1"][i] = min(found["best_abs_z1"][i], again["best_abs_z1"][k])
        found["mean"][i] = again["mean"][k]
    best = np.asarray(found["best_abs_z1"])
    found.update(impact=int(np.isfinite(best).sum()), inside=int((best < found["bound_z"]).sum()),
                 second_pass={"population": again["population"], "rounds": again["rounds"],
                              "starts": len(lost), "impact": again["impact"]})


def deadbeat_policy(lin, u_max):
    """The deadbeat residual as a learn_tick policy dict (see the module docstring)."""
    g, w, lam = np.asarray(lin["g"]), np.asarray(lin["w"]), lin["lambda"]
    W = np.zeros((len(g) + 1, 1, 5))
    for j, gj in enumerate(g):
        W[j, 0, [0, 2, 3]] = -np.sign(gj) * lam * w / (np.abs(g).sum() * u_max)
    return {"format": POLICY_FORMAT, "mode": "tick", "W": W.tolist(), "mean": lin["x"],
            "std": [1.0] * 4, "u_max": float(u_max), "hold": lin["hold"],
            "segments": len(g) + 1, "dt": DT, "algorithm": "deadbeat residual (linearized)",
            "observation_names": ["theta1", "theta2", "dtheta1", "dtheta2"],
            "action_names": ["u_residual"]}


def plot(result, path):
    """Left: g_j, the residual's effect on the unstable mode per window; right: against u_max,
    the starts within the first-order bound, the deadbeat residual's walkers, and the starts the
    search found a |z|-reducing stride-1 profile for."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lin, rows, searches = result["linearization"], result["rows"], result["search"]
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.6), dpi=90)
    hold_s = lin["hold"] * DT
    t = (np.arange(lin["windows"]) + 0.5) * hold_s
    left.bar(t, np.asarray(lin["g"]) * 1e3, width=0.8 * hold_s)
    left.axhline(0, color="0.4", lw=0.8)
    left.set_xlabel("window of the stride [s] (impact at %.2f s)" % (lin["stride_ticks"] * DT))
    left.set_ylabel("g_j = ∂z'/∂u_j [10⁻³ per N·m]")
    left.set_title("effect of a residual held over one window on z (λ = %.3f)" % lin["lambda"],
                   fontsize=9)
    n = len(result["start_z"])
    right.plot([r["u_max"] for r in rows], [r["starts_within_bound"] for r in rows], "o-",
               label="within the first-order bound")
    right.plot([r["u_max"] for r in rows], [r["evaluation"]["walked_cap"] for r in rows], "s-",
               label="deadbeat residual: walk %d strides" % rows[0]["evaluation"]["cap"])
    if searches:
        right.plot([f["u_max"] for f in searches], [f["inside"] for f in searches], "^--",
                   label="search: a stride-1 profile ends inside the bound")
        right.plot([f["u_max"] for f in searches], [f["impact"] for f in searches], "v:",
                   label="search: a stride-1 profile ends in an impact")
    right.axhline(0.9 * n, color="0.5", lw=0.8, ls="--", label="90% of the starts")
    right.set_xscale("log")
    ticks = sorted({r["u_max"] for r in rows} | {f["u_max"] for f in searches})
    right.set_xticks(ticks, ["%g" % t for t in ticks])
    right.minorticks_off()
    right.set_xlabel("u_max [N·m]")
    right.set_ylabel("unseen starts (of %d)" % n)
    right.set_ylim(0, n + 2)
    right.legend(fontsize=7, loc="lower right")
    right.set_title("what a residual of bound u_max can do", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--endpoint", default=None,
                   help="server endpoint (default: a private embedded wheelgait-server)")
    p.add_argument("--seed", type=int, default=0, help="seed of the search's generator")
    p.add_argument("--hold", type=int, default=10, help="ticks per window")
    p.add_argument("--u-max", type=float, nargs="+", default=[5.0, 10.0, 20.0, 40.0])
    p.add_argument("--eval-starts", type=int, default=64)
    p.add_argument("--eval-strides", type=int, default=1000)
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("residual_deadbeat_out"))
    p.add_argument("--search-u-max", type=float, nargs="*", default=[5.0, 20.0, 40.0],
                   help="bounds for the per-start search of stride 1 (none: no search)")
    p.add_argument("--population", type=int, default=32, help="search profiles per start a round")
    p.add_argument("--rounds", type=int, default=10, help="search rounds")
    p.add_argument("--search-windows", type=int, default=25,
                   help="windows of --hold ticks a searched profile covers (default 25: 2.5 s at "
                   "the default hold, twice the orbit's stride, since slow starts' first strides "
                   "last up to ~1.9 s); later ticks get u = 0")
    p.add_argument("--quick", action="store_true", help="a tiny run (seconds), for tests")
    args = p.parse_args(argv)
    if args.quick:
        args.u_max, args.eval_starts, args.eval_strides = args.u_max[:1], 4, 12
        args.search_u_max, args.population, args.rounds = args.search_u_max[:1], 4, 2
        args.search_windows = 13
    if args.hold < 1 or args.eval_starts < 1 or args.eval_strides < 1:
        p.error("--hold, --eval-starts and --eval-strides must be >= 1")
    if min(args.u_max + args.search_u_max) <= 0:
        p.error("--u-max and --search-u-max values must be > 0")
    if args.population < 4 or args.rounds < 1 or args.search_windows < 1:
        p.error("--population must be >= 4, --rounds and --search-windows >= 1")
    return args


def main(argv=None):
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()

    def log(text):
        print("[%6.0f s] %s" % (time.monotonic() - t0, text), flush=True)

    log("linearizing the Table II stride map, windows of %d ticks" % args.hold)
    lin = linearize(args.endpoint, args.hold)
    log("x* = %s (Newton residual %.1e), λ = %.6f, %d windows, ‖g‖₁ = %.6f per N·m" %
        (np.round(lin["x"], 8).tolist(), lin["residual"], lin["lambda"], lin["windows"],
         np.abs(lin["g"]).sum()))
    z = start_z(args.endpoint, lin, [EVAL_SEED_BASE + i for i in range(args.eval_starts)])
    log("unstable coordinate z of the %d unseen starts: |z| median %.4f, max %.4f" %
        (len(z), np.median(np.abs(z)), np.abs(z).max()))
    rows = []
    for k, u_max in enumerate(args.u_max):
        policy = deadbeat_policy(lin, u_max)
        path = args.out / ("learn_tick_deadbeat_%g.json" % u_max)
        path.write_text(json.dumps(policy, indent=1) + "\n")
        act, _ = load_policy(path)
        log("u_max %g (%d of %d): evaluating on the paper's start and %d unseen starts" %
            (u_max, k + 1, len(args.u_max), args.eval_starts))
        ev = evaluate(args.endpoint, act, args.eval_starts, args.eval_strides, args.hold,
                      label="deadbeat %g" % u_max, u_max=u_max, small_noise=SMALL_NOISE)
        radius = bound(lin, u_max)
        rows.append({"u_max": u_max, "bound_z": radius,
                     "starts_within_bound": int((np.abs(z) < radius).sum()),
                     "policy": path.name, "evaluation": ev})
    seeds = [EVAL_SEED_BASE + i for i in range(args.eval_starts)]
    rng = np.random.default_rng(args.seed)
    searches = []
    for u_max in sorted(args.search_u_max):  # each starts from the last: its profiles fit
        searches.append(search(args, lin, seeds, u_max, rng, log,
                               searches[-1] if searches else None))
    result = {"linearization": lin, "start_z": z.tolist(), "rows": rows, "search": searches,
              "eval_seed_base": EVAL_SEED_BASE, "noise": NOISE}
    (args.out / "residual_deadbeat.json").write_text(json.dumps(result, indent=1) + "\n")
    plot(result, args.out / "residual_deadbeat.png")
    print("\n| u_max [N·m] | bound on |z| | unseen starts within it | deadbeat residual: paper's "
          "start | unseen starts walking %d | median | ended by | at %g × the noise |" %
          (args.eval_strides, SMALL_NOISE))
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for row in rows:
        ev = row["evaluation"]
        ends = dict(zip(*np.unique(ev["unseen"]["outcomes"], return_counts=True)))
        print("| %g | %.4f | %d of %d | %d | %d of %d | %g | %s | %d of %d |" % (
            row["u_max"], row["bound_z"], row["starts_within_bound"], args.eval_starts,
            ev["paper_strides"], ev["walked_cap"], ev["starts"], ev["median"],
            ", ".join("%s %d" % kv for kv in sorted(ends.items())),
            ev["walked_cap_small_noise"], ev["starts"]))
    for found in searches:
        print("search, u_max %g: of %d unseen starts, a stride-1 profile ending in an impact was "
              "found for %d, one ending it inside the bound for %d (%d rounds of %d profiles, %d "
              "windows); none ends stride 1 in an impact for seeds %s" % (
                  found["u_max"], found["starts"], found["impact"], found["inside"],
                  found["rounds"], found["population"], found["windows"],
                  [s - EVAL_SEED_BASE for s in found["lost"]] or "none"))
    log("done; outputs in %s" % args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
