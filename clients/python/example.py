#!/usr/bin/env python3
"""Stabilize the unstable Table II gait by tuning T_set per stride, through the gym-style client.

The return map P(θ̇1, T_set) has the multiplier ∂P/∂θ̇1 ≈ 3.84 at the fixed point; the
deadbeat correction is T_set = T* - (∂P/∂θ̇1 / ∂P/∂T_set)(θ̇1 - θ̇1*), the gain measured by the
C++ demo client (wheelgait-demo-client prints it).

Usage: /usr/bin/python3 clients/python/example.py [tcp://127.0.0.1:5555]
"""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import wheelgait  # noqa: E402

endpoint = sys.argv[1] if len(sys.argv) > 1 else "tcp://127.0.0.1:5555"
env = wheelgait.WheelGaitEnv(endpoint, action_mode="stride")
obs, info = env.reset(seed=0)
total = 0.0
for k in range(30):
    T_set = 1.1284205476 - 2.43 * (obs[2] - 1.175851750)
    obs, reward, terminated, truncated, info = env.step([T_set])
    total += reward
    print("stride %2d  T_set %.6f  dtheta1 %.6f  outcome %s" % (k + 1, T_set, obs[2],
                                                                   info["outcome"]))
    if terminated or truncated:
        break
print("return %.4f" % total)
env.close()
