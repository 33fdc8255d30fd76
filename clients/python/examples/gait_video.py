#!/usr/bin/env python3
"""An animated GIF (or MP4) of the wheel gait: the paper's baseline controller from the Eq. (20)
start, drawn by render_mode="rgb_array" and written by wheelgait.render.save_video.

The README's picture (docs/wheel_gait.gif) is
  venv/bin/python clients/python/examples/gait_video.py --out docs/wheel_gait.gif
Usage: gait_video.py [--endpoint ENDPOINT] [--strides 3] [--fps 25] [--out gait.gif]
"""
import argparse
import pathlib

import numpy as np

import wheelgait
from wheelgait.render import save_video


def frames(endpoint, strides, fps):
    """Frames of a tick-mode walk (no residual torque) at `fps` of simulated time."""
    with wheelgait.WheelGaitEnv(endpoint, "tick", render_mode="rgb_array", max_seconds=0) as env:
        _, info = env.reset(seed=0)
        every = max(1, int(round(1.0 / (fps * env.config.dt))))
        out = [env.render()]
        k = 0
        while info.get("strides", 0) < strides:
            _, _, terminated, truncated, info = env.step(np.zeros(1))
            k += 1
            if k % every == 0:
                out.append(env.render())
            if terminated or truncated:
                break
        return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--endpoint", default=None, help="default: the embedded server")
    p.add_argument("--strides", type=int, default=3)
    p.add_argument("--fps", type=float, default=25.0)
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("gait.gif"))
    args = p.parse_args(argv)
    shots = frames(args.endpoint, args.strides, args.fps)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_video(shots, args.out, fps=args.fps)
    print("%d frames, %.1f s of walking -> %s (%d kB)" % (
        len(shots), len(shots) / args.fps, args.out, args.out.stat().st_size // 1024))


if __name__ == "__main__":
    main()
