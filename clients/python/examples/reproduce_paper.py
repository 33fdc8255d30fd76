#!/usr/bin/env python3
"""Reproduces Sedoguchi and Asano's Table II and Figs. 3-7 through a wheelgait server.

Everything is computed by the server (fixed points, multipliers, sweeps, stride- and tick-mode
rollouts at the analysis tolerance 1e-10); this script only asks and draws. It writes to --out:

  table2.md            Table II with the server's fixed point, multipliers and rollout
  fig3a.png, fig3b.png Fig. 3: θ̇1^(2) - θ̇1^(1) over (θ̇1^(1), T_set), φ = 0.05 and 0.07
  fig4.png             Fig. 4: θ̇1^(2) against T_set from the Table II start
  fig5.png             Fig. 5: time responses of the Table II gait until it fails
  fig6.png             Fig. 6: stick diagram of its first stride
  fig7.png             Fig. 7: phase diagram of the period-2 gait
  report.md            every number next to the paper's, with where and why they differ
  reproduce_paper.json the same numbers, for scripts and tests

Usage (a server from the README running):
  /usr/bin/python3 clients/python/examples/reproduce_paper.py --out docs/figures
  ... --endpoint tcp://127.0.0.1:5555 --seed 0 --quick   (coarse grids, seconds)
"""
import argparse
import json
import math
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

# The paper's printed numbers (Table I defaults hold for the rest: m_H 1, m_L 0.5, a = b = 0.5).
PAPER = {
    "phi": 0.05, "alpha": 0.5, "T_set": 1.12842, "dtheta_minus": 1.5,
    "dtheta1_first": 1.175852,  # Fig. 4 caption
    "multiplier": 1.43484,  # Sec. V-A, central differences with step 1e-5
    "failed_step": 11,
    "fall_below": 0.99,  # Fig. 4: T_set below which the walker falls back
    "early_from": 1.18,  # Fig. 4: T_set from which the swing tip lands before T_set
}
FIG7 = {"phi": 0.05, "alpha": 0.55, "T_set": 1.08752, "dtheta_minus": 1.76674}
FIG3_PANELS = {  # Fig. 3 (a) and (b): the slopes and the α ranges of the text
    "fig3a": (0.05, (0.40, 0.45, 0.50, 0.55)),
    "fig3b": (0.07, (0.50, 0.55, 0.60)),
}
ANALYSIS_TOL = 1e-10  # the analysis default (the env's former 1e-6 shifted the failing stride)
LIFT_OFF = {True: "fail", False: "ignore"}  # the stance tip's Fz > 0 checked, or held as a pin
EARLY = {True: "fail", False: "impact"}  # a landing before T_set: failure (condition iii) or not


class Progress:
    """One line per finished task: elapsed time and what is left."""

    def __init__(self, tasks):
        self.left = list(tasks)
        self.start = time.monotonic()

    def elapsed(self):
        return time.monotonic() - self.start

    def note(self, text):
        print("[%7.1f s] %s" % (self.elapsed(), text), flush=True)

    def done(self, task, text=""):
        self.left.remove(task)
        self.note("%s done%s; left: %s" % (task, (" (" + text + ")") if text else "",
                                            ", ".join(self.left) or "nothing"))


# ---------------------------------------------------------------------------------------------
# Server calls (wheelgait.analysis and the environments).

def orbit_request(phi, alpha, T_set, period=1, guess=None, dtheta_minus=None, lift_off=True):
    """Keywords of wheelgait.analysis.fixed_point: the T_set solve when dtheta_minus is given,
    else the orbit at fixed T_set from guess (θ1, θ̇1, θ̇2)."""
    request = {"parameters": {"phi": phi, "alpha": alpha},
               "simulation": {"lift_off": LIFT_OFF[lift_off]}, "period": period, "T_set": T_set}
    if dtheta_minus is not None:
        request.update(solve_T_set=True, dtheta_minus=dtheta_minus)
    else:
        request["guess"] = [float(g) for g in guess]
    return request


def fixed_point(client, request):
    orbit = wheelgait.analysis.fixed_point(client, **request)
    if not orbit.converged:
        raise RuntimeError("fixed point did not converge: %s (%s)" % (orbit.status,
                                                                      orbit.message))
    return {"T_set": orbit.T_set, "dtheta_minus": orbit.dtheta_minus, "states": orbit.states,
            "periods": orbit.periods, "early_contact": [bool(e) for e in orbit.early_contact],
            "iterations": orbit.iterations, "residual": orbit.residual}


def multipliers(client, request, fd_step):
    m = wheelgait.analysis.multipliers(client, fd_step=fd_step, **request)
    return {"jacobian": m.jacobian, "eigenvalues": m.eigenvalues,
            "multiplier_1d": m.multiplier_1d, "spectral_radius": m.spectral_radius,
            "stable": m.stable}


def sweep(client, phi, alpha, dtheta1, T_set, early_fail, lift_off_fail):
    """One stride per (θ̇1^(1), T_set) grid point; arrays shaped (len θ̇1 axis, len T axis),
    outcomes as names ("impact", "lift_off", ...)."""
    s = wheelgait.analysis.sweep(
        client, dtheta1_first=dtheta1, T_set=T_set, parameters={"phi": phi, "alpha": alpha},
        simulation={"early_contact": EARLY[early_fail], "lift_off": LIFT_OFF[lift_off_fail]})
    return {k: getattr(s, k) for k in ("dtheta1_first", "T_set", "dtheta1_second", "difference",
                                       "period", "fz_min", "outcome", "early_contact")}


def pretty(outcome):
    """"lift_off" -> "lift-off"."""
    return str(outcome).replace("_", " " if outcome == "early_contact" else "-")


def env_config(phi, alpha, dtheta_minus, T_set=None, lift_off=True, dt=None):
    config = {"parameters": {"phi": phi, "alpha": alpha}, "dtheta_minus": dtheta_minus,
              "max_strides": 0, "max_rate": 50.0,
              "simulation": {"rtol": ANALYSIS_TOL, "atol": ANALYSIS_TOL,
                             "lift_off": LIFT_OFF[lift_off]}}
    if T_set is not None:
        config["parameters"]["T_set"] = T_set
    if dt is not None:
        config["dt"] = dt
    return config


def stride_rollout(client, seed, phi, alpha, dtheta_minus, T_set, strides, lift_off=True):
    """Stride mode at fixed T_set from the Eq. (20) start: post-impact states, last info."""
    env = wheelgait.WheelGaitEnv(client.endpoint, action_mode="stride", request_timeout=600,
                                 config=env_config(phi, alpha, dtheta_minus, lift_off=lift_off))
    obs, info = env.reset(seed=seed)
    states, times = [obs], []
    try:
        for _ in range(strides):
            obs, _, terminated, truncated, info = env.step([T_set])
            times.append(info["stride_time"])
            if terminated or truncated:
                break
            states.append(obs)
    finally:
        env.close()
    return np.array(states), np.array(times), info


def tick_rollout(client, seed, phi, alpha, dtheta_minus, T_set, dt, max_strides, progress,
                 label):
    """Tick mode, zero residual (the paper's controller), sampled every dt until it fails or
    max_strides strides are done. Returns per-tick arrays and the final info."""
    env = wheelgait.WheelGaitEnv(client.endpoint, action_mode="tick", request_timeout=600,
                                 config=env_config(phi, alpha, dtheta_minus, T_set, dt=dt))
    obs, info = env.reset(seed=seed)
    rows = [dict(t=0.0, obs=obs, stride=0, **_forces(info))]
    posts = [obs[:4]]
    tick_start = time.monotonic()
    try:
        while True:
            obs, _, terminated, truncated, info = env.step([0.0])
            rows.append(dict(t=info["time"], obs=obs, stride=info["strides"], **_forces(info)))
            if info["stride_ended"] and not terminated:
                posts.append(np.asarray(info.get("post_impact", obs[:4]))[:4])
                progress.note("%s: stride %d at t = %.3f s (%.1f s of ticks so far)" % (
                    label, info["strides"], info["time"], time.monotonic() - tick_start))
            if terminated or truncated or info["strides"] >= max_strides:
                break
    finally:
        env.close()
    trace = {"t": np.array([r["t"] for r in rows]), "obs": np.array([r["obs"] for r in rows]),
             "stride": np.array([r["stride"] for r in rows])}
    for key in ("u", "fx", "fz"):
        values = [r[key] for r in rows]
        trace[key] = None if any(v is None for v in values) else np.array(values)
    trace["posts"] = np.array(posts)
    return trace, info


def _forces(info):
    """u, Fx, Fz at the end of the tick where the server reports them (protocol 1.1)."""
    return {key: (float(info[key]) if key in info else None) for key in ("u", "fx", "fz")}


# ---------------------------------------------------------------------------------------------
# Table II.

def table2(client, seed):
    request = orbit_request(PAPER["phi"], PAPER["alpha"], 1.1,
                            dtheta_minus=PAPER["dtheta_minus"])
    orbit = fixed_point(client, request)
    m6 = multipliers(client, request, 1e-6)
    m5 = multipliers(client, request, 1e-5)  # the paper's step width
    result = {"T_set_star": orbit["T_set"], "post_impact": orbit["states"][0].tolist(),
              "period": float(orbit["periods"][0]), "newton_iterations": orbit["iterations"],
              "multiplier_1d": m6["multiplier_1d"], "multiplier_1d_fd1e-5": m5["multiplier_1d"],
              "eigenvalue_moduli": np.abs(m6["eigenvalues"]).tolist(),
              "jacobian": m6["jacobian"].tolist(), "spectral_radius": m6["spectral_radius"],
              "stable": m6["stable"]}
    # Rollouts at the printed T_set: the step-to-step growth of the deviation and the failure.
    star = orbit["states"][0][2]
    for key, T_set, lift_off in (("rollout", PAPER["T_set"], True),
                                 ("rollout_pinned", PAPER["T_set"], False),
                                 ("rollout_star", orbit["T_set"], True)):
        states, times, info = stride_rollout(client, seed, PAPER["phi"], PAPER["alpha"],
                                             PAPER["dtheta_minus"], T_set, 100, lift_off)
        deviation = np.abs(states[:, 2] - star)
        ratios = deviation[2:] / deviation[1:-1]
        result[key] = {"failed_stride": int(info["strides"]) + 1, "outcome": info["outcome"],
                       "failure_time_in_stride": float(times[-1]),
                       "deviation": deviation.tolist(),
                       "growth_median": float(np.median(ratios[1:])) if len(ratios) > 1 else None}
    return result


def table2_markdown(t):
    r, p = t["rollout"], t["rollout_pinned"]
    x = t["post_impact"]
    return "\n".join([
        "| Table II | paper | server |",
        "| --- | --- | --- |",
        "| φ [rad] | 0.05 | 0.05 |",
        "| α [rad] | 0.5 | 0.5 |",
        "| θ̇⁻ [rad/s] | 1.5 | 1.5 |",
        "| T_set [s] | 1.12842 | %.10f (fixed point, %d Newton steps) |" % (
            t["T_set_star"], t["newton_iterations"]),
        "| post-impact (θ1, θ2, θ̇1, θ̇2) | θ̇1 = 1.175852 | (%.6f, %.6f, %.9f, %.9f) |" % tuple(x),
        "| stride period [s] | (not printed) | %.6f |" % t["period"],
        "| multiplier J_θ̇1 (Eq. 19) | 1.43484 | %.7f (fd 1e-6), %.7f (fd 1e-5) |" % (
            t["multiplier_1d"], t["multiplier_1d_fd1e-5"]),
        "| eigenvalue moduli of the 3-D map | (not printed) | %s |" % ", ".join(
            "%.3g" % v for v in t["eigenvalue_moduli"]),
        "| deviation growth a stride, T_set = 1.12842 | (not printed) | ×%.3f (median) |" % (
            r["growth_median"]),
        "| rollout at T_set = 1.12842 fails | at step 11 | in stride %d: %s at %.3f s |" % (
            r["failed_stride"], r["outcome"], r["failure_time_in_stride"]),
        "| same, stance tip pinned (no lift-off check) | | in stride %d: %s at %.3f s |" % (
            p["failed_stride"], p["outcome"], p["failure_time_in_stride"]),
        "| rollout at T_set = T* fails | | in stride %d: %s |" % (
            t["rollout_star"]["failed_stride"], t["rollout_star"]["outcome"]),
    ]) + "\n"


# ---------------------------------------------------------------------------------------------
# Figures.

def _save(fig, path):
    fig.savefig(path, dpi=fig.dpi)
    plt.close(fig)


def fig3(client, out, name, phi, alphas, quick, progress):
    """Fig. 3: one map per α. Failed strides grey; θ̇1^(2) - θ̇1^(1) = 0 in red."""
    n_x, n_T = (12, 10) if quick else (120, 100)
    x_range = (0.80, 1.35) if phi < 0.06 else (0.90, 1.40)
    T_range = (1.00, 1.75)
    maps = []
    for alpha in alphas:
        maps.append(sweep(client, phi, alpha, (*x_range, n_x), (*T_range, n_T),
                          early_fail=True, lift_off_fail=True))
        progress.note("%s: sweep α = %.2f, %d points" % (name, alpha, n_x * n_T))
    lim = max(np.nanmax(np.abs(m["difference"])) for m in maps if np.isfinite(
        m["difference"]).any()) if any(np.isfinite(m["difference"]).any() for m in maps) else 1
    cols = len(alphas)
    fig, axes = plt.subplots(1, cols, figsize=(3.0 * cols + 0.8, 3.4), dpi=90, sharey=True,
                             constrained_layout=True)
    summary = []
    for ax, alpha, m in zip(axes, alphas, maps):
        x, T = m["dtheta1_first"][:, 0], m["T_set"][0]
        ok = m["outcome"] == "impact"
        grid = np.where(ok, m["difference"], np.nan).T  # rows: T_set
        ax.set_facecolor("0.82")
        mesh = ax.pcolormesh(x, T, grid, cmap="coolwarm", vmin=-lim, vmax=lim, shading="nearest")
        zero = _zero_level(x, T, grid)
        if zero:  # the sign changes of the difference between valid neighbours
            ax.plot(*np.array(zero).T, ".", color="red", ms=3)
        if name == "fig3a" and abs(alpha - PAPER["alpha"]) < 1e-9:
            ax.plot([1.175851750], [1.1284205476], "k*", ms=8, label="Table II")
            ax.legend(loc="upper right", fontsize=7)
        ax.set_title("α = %.2f rad" % alpha, fontsize=9)
        ax.set_xlabel("θ̇1⁽¹⁾ [rad/s]")
        counts = {pretty(o): int((m["outcome"] == o).sum())
                  for o in np.unique(m["outcome"])}
        summary.append({"alpha": alpha, "valid": int(ok.sum()), "points": int(ok.size),
                        "outcomes": counts,
                        "dtheta1_valid": [float(x[ok.any(1)].min()), float(x[ok.any(1)].max())]
                        if ok.any() else None,
                        "T_set_valid": [float(T[ok.any(0)].min()), float(T[ok.any(0)].max())]
                        if ok.any() else None,
                        "zero_level_points": zero})
    axes[0].set_ylabel("T_set [s]")
    fig.colorbar(mesh, ax=list(axes), label="θ̇1⁽²⁾ − θ̇1⁽¹⁾ [rad/s]", shrink=0.9)
    fig.suptitle("Fig. 3(%s): φ = %.2f rad; grey: failed (lift-off, early contact, scuff); "
                 "red: fixed points" % (name[-1], phi), fontsize=9)
    _save(fig, out / (name + ".png"))
    return summary


def _zero_level(x, T, grid):
    """Grid cells where the valid difference changes sign along θ̇1 (the red curve's points)."""
    points = []
    for j in range(len(T)):
        row = grid[j]
        for i in range(len(x) - 1):
            a, b = row[i], row[i + 1]
            if np.isfinite(a) and np.isfinite(b) and a * b <= 0 and a != b:
                points.append([float(x[i] + (x[i + 1] - x[i]) * a / (a - b)), float(T[j])])
    return points


def fig4(client, out, quick):
    """Fig. 4: θ̇1^(2) against T_set at θ̇1^(1) = 1.175852, with and without the lift-off check."""
    n = 71 if quick else 1401
    axis_x = (1.175851750, 1.175851750, 1)
    axis_T = (0.90, 1.25, n)
    pinned = sweep(client, PAPER["phi"], PAPER["alpha"], axis_x, axis_T, early_fail=False,
                   lift_off_fail=False)
    checked = sweep(client, PAPER["phi"], PAPER["alpha"], axis_x, axis_T, early_fail=False,
                    lift_off_fail=True)
    T = pinned["T_set"][0]

    def edges(m):
        o, ec = m["outcome"][0], m["early_contact"][0]
        completed = (o == "impact") & ~ec
        idx = np.nonzero(completed)[0]
        if not len(idx):
            return None
        return {"first_completed": float(T[idx[0]]), "last_completed": float(T[idx[-1]]),
                "below": pretty(o[max(idx[0] - 1, 0)]),
                "above_early_contact": bool(ec[min(idx[-1] + 1, len(T) - 1)])}

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=90, constrained_layout=True)
    for m, style, label in ((pinned, "-", "stance tip pinned (as the paper draws it)"),
                            (checked, "--", "with the lift-off check (Fz > 0)")):
        o, ec, second = m["outcome"][0], m["early_contact"][0], m["dtheta1_second"][0]
        done = (o == "impact") & ~ec
        ax.plot(T, np.where(done, second, np.nan), style, lw=1.6, label=label + ": completes")
        ax.plot(T, np.where((o == "impact") & ec, second, np.nan), style, lw=1.0,
                color="tab:purple", label="early contact (lands before T_set)" if m is pinned
                else None)
    e_p, e_c = edges(pinned), edges(checked)
    if e_p:
        ax.axvspan(T[0], e_p["first_completed"], color="tab:red", alpha=0.15,
                   label="falls back (either way)")
    if e_c and e_p:
        ax.axvspan(e_p["first_completed"], e_c["first_completed"], color="tab:orange",
                   alpha=0.15, label="lifts off (Fz ≤ 0) when checked")
    bottom = ax.get_ylim()[0]
    for value, text in ((PAPER["fall_below"], "paper: 0.99"), (PAPER["early_from"],
                                                               "paper: 1.18")):
        ax.axvline(value, color="0.3", ls=":", lw=1)
        ax.text(value + 0.002, bottom, text, fontsize=7, ha="left", va="bottom")
    ax.axhline(1.175851750, color="k", lw=0.6)
    ax.set_xlabel("T_set [s]")
    ax.set_ylabel("θ̇1⁽²⁾ [rad/s]")
    ax.set_title("Fig. 4: φ = 0.05, α = 0.5, θ̇⁻ = 1.5, θ̇1⁽¹⁾ = 1.175852", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    _save(fig, out / "fig4.png")
    return {"pinned": e_p, "lift_off_checked": e_c, "points": n}


def fig5(out, trace, info):
    """Fig. 5: (a) angles, (b) rates, (c) u, (d) Fx, Fz against time, (e), (f) phase diagrams."""
    t, obs, stride = trace["t"], trace["obs"], trace["stride"]
    breaks = np.nonzero(np.diff(stride))[0] + 1  # first sample of each new stride
    fig, axes = plt.subplots(3, 2, figsize=(9.0, 8.4), dpi=80, constrained_layout=True)
    a, b, c, d, e, f = axes.ravel()
    a.plot(t, obs[:, 0], label="θ1")
    a.plot(t, obs[:, 1], label="θ2")
    a.set_ylabel("angle [rad]")
    b.plot(t, obs[:, 2], label="θ̇1")
    b.plot(t, obs[:, 3], label="θ̇2")
    b.set_ylabel("rate [rad/s]")
    if trace["u"] is not None:
        c.plot(t, trace["u"], color="tab:green")
        d.plot(t, trace["fx"], label="Fx")
        d.plot(t, trace["fz"], label="Fz")
        d.axhline(0, color="k", lw=0.6)
        d.legend(fontsize=7)
    else:
        for ax in (c, d):
            ax.text(0.5, 0.5, "u, Fx, Fz need protocol 1.1", ha="center", transform=ax.transAxes)
    c.set_ylabel("u [N·m]")
    d.set_ylabel("force [N]")
    for ax, tag in zip((a, b, c, d), "abcd"):
        ax.set_xlabel("t [s]")
        ax.set_title("(%s)" % tag, fontsize=9)
        for k in breaks:
            ax.axvline(t[k], color="0.85", lw=0.5, zorder=0)
    for ax in (a, b):
        ax.legend(fontsize=7, loc="upper left")
    cmap = plt.get_cmap("viridis")
    n = max(int(stride.max()) + 1, 1)
    for k in range(n):
        sel = stride == k
        e.plot(obs[sel, 0], obs[sel, 2], color=cmap(k / max(n - 1, 1)), lw=0.9)
        f.plot(obs[sel, 1], obs[sel, 3], color=cmap(k / max(n - 1, 1)), lw=0.9)
    e.set_xlabel("θ1 [rad]")
    e.set_ylabel("θ̇1 [rad/s]")
    f.set_xlabel("θ2 [rad]")
    f.set_ylabel("θ̇2 [rad/s]")
    e.set_title("(e) stance leg, colour: stride 1 → %d" % n, fontsize=9)
    f.set_title("(f) swing leg", fontsize=9)
    fig.suptitle("Fig. 5: Table II gait (T_set = 1.12842), %s in stride %d at t = %.2f s" % (
        info["outcome"].replace("_", "-"), int(info["strides"]) + 1, t[-1]), fontsize=10)
    _save(fig, out / "fig5.png")
    first = stride == 0
    summary = {"ticks": int(len(t) - 1), "duration": float(t[-1]),
               "outcome": info["outcome"], "failed_stride": int(info["strides"]) + 1}
    if trace["u"] is not None:
        summary.update(fz_range_first_stride=[float(trace["fz"][first].min()),
                                              float(trace["fz"][first].max())],
                       u_max_first_stride=float(np.abs(trace["u"][first]).max()),
                       fx_over_fz_max_first_stride=float(np.abs(
                           trace["fx"][first] / trace["fz"][first]).max()))
    return summary


def fig6(out, trace, phi, r=1.0):
    """Fig. 6: stick diagram of the first stride on the slope (world frame)."""
    obs, t, stride = trace["obs"], trace["t"], trace["stride"]
    sel = np.nonzero(stride == 0)[0]
    th1, th2, dth1 = obs[sel, 0], obs[sel, 1], obs[sel, 2]
    c, s = math.cos(phi), math.sin(phi)

    def world(X, Z):  # slope frame (X downhill, Z normal) to horizontal / vertical
        return X * c + Z * s, -X * s + Z * c

    hip = np.stack([r * np.sin(th1), r * np.cos(th1)])
    swing = hip + r * np.stack([-np.sin(th2), -np.cos(th2)])
    fig, ax = plt.subplots(figsize=(6.4, 5.2), dpi=90, constrained_layout=True)
    step = max(1, len(sel) // 24)
    cmap = plt.get_cmap("plasma")
    for k in range(0, len(sel), step):
        color = cmap(0.85 * k / len(sel))
        hx, hz = world(hip[0, k], hip[1, k])
        sx, sz = world(swing[0, k], swing[1, k])
        ax.plot([0, hx], [0, hz], color=color, lw=1.4)
        ax.plot([hx, sx], [hz, sz], color=color, lw=0.8, ls="--")
        ax.plot(hx, hz, "o", color=color, ms=3)
    hx, hz = world(hip[0], hip[1])
    sx, sz = world(swing[0], swing[1])
    ax.plot(hx, hz, color="k", lw=0.6, label="hip path")
    ax.plot(sx, sz, color="0.5", lw=0.6, label="swing tip path")
    slope = np.linspace(-1.1, 1.1, 2)
    ax.plot(*world(slope, 0 * slope), color="k", lw=1.0)
    ax.set_aspect("equal")
    ax.set_xlim(-1.1, 1.1)
    ax.set_xlabel("horizontal [m]")
    ax.set_ylabel("vertical [m]")
    reversal = np.nonzero(np.diff(np.sign(dth1)))[0]
    t_rev = float(t[sel][reversal[0]]) if len(reversal) else None
    th1_rev = float(th1[reversal[0]]) if len(reversal) else None
    ax.set_title("Fig. 6: first stride of the Table II gait, every %.2f s\n(solid: stance leg, "
                 "dashed: swing leg; colour: time)%s" % (
                     step * (t[1] - t[0]), "; the stance leg reverses at %.2f s, θ1 = %.3f rad"
                     % (t_rev, th1_rev) if t_rev else ""), fontsize=8)
    ax.legend(fontsize=7, loc="lower left")
    _save(fig, out / "fig6.png")
    return {"stance_reversal_time": t_rev, "stance_reversal_theta1": th1_rev,
            "samples": int(len(sel))}


def fig7(client, out, seed, trace, progress):
    """Fig. 7: phase diagram of the period-2 gait; the last two strides (the orbit) in red."""
    settle = 60  # stride mode at 1e-10: well under a second even with --quick
    states, times, _ = stride_rollout(client, seed, FIG7["phi"], FIG7["alpha"],
                                      FIG7["dtheta_minus"], FIG7["T_set"], settle)
    section = lambda x: [x[0], x[2], x[3]]  # noqa: E731  (θ1, θ̇1, θ̇2)
    p2_request = orbit_request(FIG7["phi"], FIG7["alpha"], FIG7["T_set"], period=2,
                               guess=section(states[-1]))
    p2 = fixed_point(client, p2_request)
    m2 = multipliers(client, p2_request, 1e-6)
    # The flip's period-1 orbit lies between the two points of the period-2 orbit.
    p1_request = orbit_request(FIG7["phi"], FIG7["alpha"], FIG7["T_set"], period=1,
                               guess=section(p2["states"].mean(axis=0)))
    p1 = fixed_point(client, p1_request)
    m1 = multipliers(client, p1_request, 1e-6)
    progress.note("fig7: period-2 orbit |μ| = %s, period-1 μ = %s" % (
        np.round(np.abs(m2["eigenvalues"]), 4), np.round(m1["eigenvalues"], 4)))

    obs, stride = trace["obs"], trace["stride"]
    n = int(stride.max()) + 1
    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.7), dpi=80, constrained_layout=True)
    a, b, c = axes
    last = max(n - 2, 0)  # the last two complete strides: one period of the period-2 gait
    for k in range(n):
        sel = stride == k
        red = k >= last
        kw = dict(color="red", lw=1.6) if red else dict(color="0.6", lw=0.5)
        a.plot(obs[sel, 0], obs[sel, 2], **kw)
        b.plot(obs[sel, 1], obs[sel, 3], **kw)
    for ax, i, j, xl, yl, tag in ((a, 0, 2, "θ1 [rad]", "θ̇1 [rad/s]", "(a) stance leg"),
                                  (b, 1, 3, "θ2 [rad]", "θ̇2 [rad/s]", "(b) swing leg")):
        ax.plot(p2["states"][:, i], p2["states"][:, j], "k^", ms=5, label="period-2 orbit "
                "(server)")
        ax.plot(p1["states"][:, i], p1["states"][:, j], "bs", ms=4, mfc="none",
                label="period-1 orbit (unstable)")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(tag + "; grey: strides 1-%d, red: last 2" % last, fontsize=8)
    a.legend(fontsize=6, loc="lower left")
    k = np.arange(len(states))
    c.plot(k, states[:, 2], "o-", ms=3, lw=0.8, label="θ̇1 after impact k")
    c.axhline(p1["states"][0, 2], color="b", ls="--", lw=0.8, label="period-1 orbit")
    for x in p2["states"]:
        c.axhline(x[2], color="red", ls=":", lw=0.8)
    c.set_xlabel("impact k")
    c.set_ylabel("θ̇1⁺ [rad/s]")
    c.set_title("(c) return map sequence (not in the paper)", fontsize=8)
    c.legend(fontsize=7)
    fig.suptitle("Fig. 7: φ = 0.05, α = 0.55, T_set = 1.08752, θ̇⁻ = 1.76674 (every stride an "
                 "early contact)", fontsize=9)
    _save(fig, out / "fig7.png")
    return {"period2_states": p2["states"].tolist(), "period2_periods": p2["periods"].tolist(),
            "period2_early_contact": p2["early_contact"],
            "period2_eigenvalue_moduli": np.abs(m2["eigenvalues"]).tolist(),
            "period2_stable": m2["stable"], "period1_state": p1["states"][0].tolist(),
            "period1_eigenvalues": [[v.real, v.imag] for v in m1["eigenvalues"]],
            "period1_early_contact": p1["early_contact"], "settle_strides": settle,
            "tick_strides": n}


# ---------------------------------------------------------------------------------------------
# The report.

def report_markdown(numbers, quick):
    t, f3, f4, f5, f6, f7 = (numbers[k] for k in ("table2", "fig3", "fig4", "fig5", "fig6",
                                                  "fig7"))
    lines = ["# The paper's numbers through the server", "",
             "Generated by `clients/python/examples/reproduce_paper.py%s` against %s "
             "(analysis tolerance 1e-10, Table I parameters). The paper's text (its captions and "
             "its description of each panel) is what the figures are compared with: the figure "
             "images are not part of the copy at hand, so axis ranges and colours are ours." % (
                 " --quick" if quick else "", numbers["server_version"]), ""]
    lines += ["## Table II", "", table2_markdown(t)]
    r = t["rollout"]
    lines += [
        "**Multiplier.** The paper prints J_θ̇1 = 1.43484; the server's return map has %.4f, with "
        "the central-difference step of 1e-6 and with the paper's 1e-5 alike, so the step is not "
        "the cause. It is the one non-zero eigenvalue of the 3-D post-impact map (the others are "
        "%s: when the control completes, the hip is locked at impact and every stride lands on "
        "the same one-dimensional family of Eq. (20) states). The rollout at the printed T_set "
        "settles the question without derivatives: its deviation from the fixed point grows "
        "×%.2f a stride, which 3.84 predicts and 1.43 does not: it grows from %.1e after "
        "stride 1 to %.1e after stride %d, which at ×1.43484 a stride would take %.0f strides. "
        "The paper's value is not that of its own model as printed." % (
            t["multiplier_1d"], ", ".join("%.1g" % v for v in t["eigenvalue_moduli"][1:]),
            r["growth_median"], r["deviation"][1], r["deviation"][-1],
            len(r["deviation"]) - 1, math.log(r["deviation"][-1] / r["deviation"][1]) /
            math.log(PAPER["multiplier"])), "",
        "**Failing step.** The paper's walker fails at step 11; here it fails in stride %d (%s at "
        "%.3f s into the stride; with the tip pinned it ends in a %s at %.3f s). The stride of "
        "failure is set by the start's error (T_set printed to 6 digits is %.1e off the fixed "
        "point) growing ×3.84 a stride: a factor 3.84 in that error moves it by one stride "
        "(with T_set = T* exactly, only the integration error is left and it fails in stride "
        "%s). If the paper counts the Eq. (20) impact as the end of step 1, its step 11 is this "
        "stride 10. Both say the same: it cannot pass the potential barrier and falls back." % (
            r["failed_stride"], r["outcome"].replace("_", "-"), r["failure_time_in_stride"],
            t["rollout_pinned"]["outcome"], t["rollout_pinned"]["failure_time_in_stride"],
            abs(PAPER["T_set"] - t["T_set_star"]), t["rollout_star"]["failed_stride"]), ""]
    lines += ["## Fig. 3", "",
              "| slope | α | valid strides | θ̇1⁽¹⁾ range walked | T_set range walked | "
              "fixed-point cells |", "| --- | --- | --- | --- | --- | --- |"]
    for name, panel in f3.items():
        for s in panel:
            lines.append("| φ = %.2f | %.2f | %d of %d | %s | %s | %d |" % (
                FIG3_PANELS[name][0], s["alpha"], s["valid"], s["points"],
                "%.3f-%.3f" % tuple(s["dtheta1_valid"]) if s["dtheta1_valid"] else "none",
                "%.3f-%.3f" % tuple(s["T_set_valid"]) if s["T_set_valid"] else "none",
                len(s["zero_level_points"])))
    lines += ["", "As the paper says: walking fails in most of the plane, the valid band is "
              "narrow, it moves to larger θ̇1⁽¹⁾ as α grows on both slopes, and there are fixed "
              "points (sign changes, red) for every α of its ranges. Most failures are lift-off "
              "(Fz ≤ 0 while the swing leg decelerates), as the paper says; the rest are early "
              "contacts and scuffs at large T_set (conditions ii, iii). Drawn as one map per α "
              "(the paper's layout is not in the text); the grids (θ̇1⁽¹⁾ × T_set, %s points) "
              "are chosen around the band, which the paper's text does not bound." % (
                  "12 × 10" if quick else "120 × 100"), ""]
    lines += ["## Fig. 4", ""]
    if f4["pinned"] and f4["lift_off_checked"]:
        p, c = f4["pinned"], f4["lift_off_checked"]
        lines += [
            "| boundary | paper | server |", "| --- | --- | --- |",
            "| falls back below (tip pinned) | T_set < 0.99 | %.4f |" % p["first_completed"],
            "| lift-off below (Fz checked) | (not drawn) | %.4f |" % c["first_completed"],
            "| early contact above | T_set ≥ 1.18 | %.4f |" % p["last_completed"], "",
            "The paper's lower edge, 0.99, is the fall-back edge with the stance tip held on "
            "the ground (lift-off not checked): the server gets %.4f there. With the paper's own "
            "condition (i) enforced the stance tip lifts off already below %.4f (Fz first reaches "
            "0 early in the stride), so Fig. 4 must have been drawn without it. The upper edge, "
            "%.4f against 1.18, is where the swing tip lands before T_set; the paper's 1.18 is "
            "that edge to its grid (steps of 0.01 would put it at 1.18)." % (
                p["first_completed"], c["first_completed"], p["last_completed"]), ""]
    lines += ["## Fig. 5", "",
              "A tick-mode rollout with zero residual (the paper's controller), %d ticks; it "
              "fails in stride %d (%s) as the stride-mode rollout does." % (
                  f5["ticks"], f5["failed_stride"], f5["outcome"].replace("_", "-"))]
    if "fz_range_first_stride" in f5:
        lines += ["", "| first stride | server (sampled per tick) | reference (SPEC, every "
                  "step) |", "| --- | --- | --- |",
                  "| Fz [N] | %.4f to %.3f | 1.7061 to 27.719 |" % tuple(
                      f5["fz_range_first_stride"]),
                  "| max \\|u\\| [N·m] | %.4f | 5.2454 |" % f5["u_max_first_stride"],
                  "| max \\|Fx/Fz\\| | %.5f | 0.31105 |" % f5["fx_over_fz_max_first_stride"]]
    lines += ["", "Same panels as the paper's (a)-(f). The paper's text says its (e), (f) show "
              "that the gait is not steady and that it fails at step 11, unable to pass the "
              "potential barrier: here the loops drift stride by stride and the last stride falls "
              "back (θ̇1, θ̇2 negative) until Fz reaches 0. u, Fx and Fz are the values at the "
              "end of each tick (protocol 1.1), so their extremes are sampled, within the "
              "reference's extremes.", ""]
    lines += ["## Fig. 6", "",
              "The stance leg rotates forward after the impact (θ1 from -0.25 to %.3f rad) and "
              "reverses at %.3f s under the swing leg's counter-torque, then swings forward "
              "again to land at θ1 = α/2, as the paper describes." % (
                  f6["stance_reversal_theta1"] or float("nan"),
                  f6["stance_reversal_time"] or float("nan")), ""]
    lines += ["## Fig. 7", "", "| | SPEC reference | server |", "| --- | --- | --- |"]
    spec2 = [(-0.2936758, 1.3877550, 0.2264599, 1.019306),
             (-0.2813238, 1.3753721, 0.3850894, 0.987836)]
    points = sorted(zip(f7["period2_states"], f7["period2_periods"]), key=lambda p: p[0][0])
    for i, (x, period) in enumerate(points):
        lines.append("| period-2 point %d (θ1, θ̇1, θ̇2), stride time | (%.7f, %.7f, %.7f), "
                     "%.6f s | (%.7f, %.7f, %.7f), %.6f s |" % (i + 1, *spec2[i], x[0], x[2],
                                                               x[3], period))
    p1 = f7["period1_state"]
    mu1 = max(f7["period1_eigenvalues"], key=lambda v: abs(complex(*v)))
    lines += ["| period-2 multiplier moduli | 0.186 | %s |" % ", ".join(
        "%.3f" % v for v in f7["period2_eigenvalue_moduli"]),
        "| period-1 orbit | (-0.2884487, 1.3861168, 0.2922775), μ ≈ -1.206 | (%.7f, %.7f, "
        "%.7f), μ = %.4f%+.4fi |" % (p1[0], p1[2], p1[3], *mu1), "",
        "The paper calls the period-2 gait stable and shows it reached from near the period-1 "
        "fixed point; the server finds the period-1 orbit a flip (μ < -1) and the period-2 orbit "
        "inside the unit circle, every stride an early contact (the swing tip lands before "
        "T_set), which the paper notes. The paper prints no numbers for this gait.", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------

def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--endpoint", default=None,
                        help="server endpoint (default: a private embedded wheelgait-server)")
    parser.add_argument("--seed", type=int, default=0,
                        help="environment seed (the paper's runs have no noise: no effect)")
    parser.add_argument("--quick", action="store_true", help="coarse grids, seconds (tests)")
    parser.add_argument("--out", required=True, type=pathlib.Path, help="output directory")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    tasks = ["table2", "fig3a", "fig3b", "fig4", "fig5", "fig6", "fig7", "report"]
    progress = Progress(tasks)
    client = wheelgait.Client(args.endpoint, request_timeout=600)  # a 12,000-point sweep: ~30 s
    numbers = {"quick": args.quick, "server_version": client.server_version}
    try:
        numbers["table2"] = table2(client, args.seed)
        (args.out / "table2.md").write_text(table2_markdown(numbers["table2"]))
        progress.done("table2", "T_set* = %.10f, multiplier %.4f" % (
            numbers["table2"]["T_set_star"], numbers["table2"]["multiplier_1d"]))
        numbers["fig3"] = {}
        for name, (phi, alphas) in FIG3_PANELS.items():
            numbers["fig3"][name] = fig3(client, args.out, name, phi, alphas, args.quick,
                                         progress)
            progress.done(name)
        numbers["fig4"] = fig4(client, args.out, args.quick)
        progress.done("fig4")
        dt = 0.01 if args.quick else 0.001
        trace, info = tick_rollout(client, args.seed, PAPER["phi"], PAPER["alpha"],
                                   PAPER["dtheta_minus"], PAPER["T_set"], dt, 50, progress,
                                   "fig5")
        numbers["fig5"] = fig5(args.out, trace, info)
        progress.done("fig5")
        numbers["fig6"] = fig6(args.out, trace, PAPER["phi"])
        progress.done("fig6")
        strides = 8 if args.quick else 60
        trace7, _ = tick_rollout(client, args.seed, FIG7["phi"], FIG7["alpha"],
                                 FIG7["dtheta_minus"], FIG7["T_set"], 0.01 if args.quick else
                                 0.002, strides, progress, "fig7")
        numbers["fig7"] = fig7(client, args.out, args.seed, trace7, progress)
        progress.done("fig7")
        (args.out / "report.md").write_text(report_markdown(numbers, args.quick))
        (args.out / "reproduce_paper.json").write_text(json.dumps(numbers, indent=1,
                                                                  default=_json_default))
        progress.done("report", "wrote %s" % args.out)
    finally:
        client.close()
    return 0


def _json_default(value):
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, np.bool_):
        return bool(value)
    raise TypeError(type(value))


if __name__ == "__main__":
    sys.exit(main())
