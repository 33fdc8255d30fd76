#!/usr/bin/env python3
"""Plots a `wheelgait sweep` CSV as the paper's Fig. 3 (a map) or Fig. 4 (a curve).

  build/bin/wheelgait sweep --out fig3a.csv
  /usr/bin/python3 scripts/plot_maps.py fig3a.csv fig3a.png
  build/bin/wheelgait sweep --dtheta-minus 1.5 --tset-min 0.9 --tset-max 1.25 --tset-n 351 \\
      --lift-off ignore --early-contact impact --out fig4.csv
  /usr/bin/python3 scripts/plot_maps.py fig4.csv fig4.png

A grid with one theta-dot-1^(1) is drawn as theta-dot-1^(2) against T_set (Fig. 4); otherwise
theta-dot-1^(2) - theta-dot-1^(1) over the grid, failed points grey, the zero level in red
(Fig. 3). Needs Debian's python3-matplotlib and python3-numpy.
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def load(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit("plot_maps: %s has no rows" % path)
    x = np.array([float(r["dtheta1_1"]) for r in rows])
    T = np.array([float(r["tset"]) for r in rows])
    second = np.array([float(r["dtheta1_2"]) for r in rows])
    ok = np.array([r["outcome"] == "impact" for r in rows])
    return x, T, second, ok, [r["outcome"] for r in rows]


def main(argv):
    if len(argv) != 3:
        sys.exit(__doc__)
    x, T, second, ok, outcomes = load(argv[1])
    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=120)
    xs, Ts = np.unique(x), np.unique(T)
    if len(xs) == 1:  # Fig. 4
        ax.plot(T[ok], second[ok], ".", ms=3, color="tab:blue", label="stride completes")
        for name, color in (("lift_off", "tab:orange"), ("fall", "tab:red"),
                            ("early_contact", "tab:purple")):
            sel = np.array([o == name for o in outcomes])
            if sel.any():
                ax.plot(T[sel], np.full(sel.sum(), np.nanmin(second[ok]) if ok.any() else 0),
                        "|", color=color, label=name)
        ax.set_xlabel("T_set [s]")
        ax.set_ylabel("theta-dot-1 after the second impact [rad/s]")
        ax.set_title("theta-dot-1^(1) = %.6f rad/s" % xs[0])
        ax.legend(loc="best", fontsize=8)
    else:  # Fig. 3
        grid = np.full((len(Ts), len(xs)), np.nan)
        ix = np.searchsorted(xs, x)
        it = np.searchsorted(Ts, T)
        diff = second - x
        grid[it[ok], ix[ok]] = diff[ok]
        ax.set_facecolor("0.8")  # failed points
        lim = np.nanmax(np.abs(grid)) if np.isfinite(grid).any() else 1.0
        mesh = ax.pcolormesh(xs, Ts, grid, cmap="coolwarm", vmin=-lim, vmax=lim, shading="nearest")
        fig.colorbar(mesh, ax=ax, label="theta-dot-1^(2) - theta-dot-1^(1) [rad/s]")
        if np.isfinite(grid).sum() > 4:
            ax.contour(xs, Ts, np.nan_to_num(grid, nan=np.nan), levels=[0.0], colors="red",
                       linewidths=1.2)
        ax.set_xlabel("theta-dot-1^(1) [rad/s]")
        ax.set_ylabel("T_set [s]")
        ax.set_title("%d of %d strides valid (grey: failed)" % (ok.sum(), len(ok)))
    fig.tight_layout()
    fig.savefig(argv[2])
    print("wrote %s" % argv[2])


if __name__ == "__main__":
    main(sys.argv)
