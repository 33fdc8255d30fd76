#!/usr/bin/python3
"""SciPy's DOP853 on the wheel-gait stride, for the work-precision benchmark.

Usage: work_precision_scipy.py REFERENCE_JSON

REFERENCE_JSON names a file written by build/bin/work_precision_bench: for each case (its
parameters, the Eq. 20 start, the number of strides) the reference post-impact states after
stride 1 and stride n. For every tolerance 1e-4 ... 1e-12 this integrates the same equations
(the full closed loop of Eqs. 4-5 and 12-17, the impact of Eqs. 6-11) with
scipy.integrate.solve_ivp(method="DOP853"), locating the impact as a directional event, and
prints one line per case and tolerance: the post-impact errors and the CPU time per stride.
"""
import json
import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

TWO_PI = 2 * math.pi


class Model:
    def __init__(self, c):
        self.mH, self.mL, self.a, self.b = c["m_H"], c["m_L"], c["a"], c["b"]
        self.g, self.phi, self.kp, self.kd = c["g"], c["phi"], c["k_p"], c["k_d"]
        self.alpha, self.T_set = c["alpha"], c["T_set"]
        self.r = self.a + self.b
        self.m = self.mH + 2 * self.mL
        self.m1 = self.mH + self.mL
        self.m2 = self.m1 * self.r + self.mL * self.a
        self.y_set = self.alpha - TWO_PI

    def plan(self, s):
        """Eq. (17) from the actual y+, dy+."""
        T, y0, dy0 = self.T_set, s[0] - s[1], s[2] - s[3]
        dyT, dY = dy0 * T, y0 - self.y_set
        return (y0, dy0, 0.0, -2 * (3 * dyT + 5 * dY) / T**3, (8 * dyT + 15 * dY) / T**4,
                -3 * (dyT + 2 * dY) / T**5)

    def desired(self, c, t):
        if t >= self.T_set:
            return self.y_set, 0.0, 0.0
        y = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))))
        dy = c[1] + t * (2 * c[2] + t * (3 * c[3] + t * (4 * c[4] + t * 5 * c[5])))
        ddy = 2 * c[2] + t * (6 * c[3] + t * (12 * c[4] + t * 20 * c[5]))
        return y, dy, ddy

    def rhs(self, t, x, c):
        """Eqs. (5), (14), (15) on the theta block, plus the hip work."""
        th1, th2, w1, w2 = x[0], x[1], x[2], x[3]
        mL, b, r = self.mL, self.b, self.r
        M33 = self.m1 * r * r + mL * self.a**2
        M34 = -mL * r * b * math.cos(th1 - th2)
        M44 = mL * b * b
        s12 = math.sin(th1 - th2)
        h3 = -self.m2 * self.g * math.sin(th1 + self.phi) - mL * r * b * w2 * w2 * s12
        h4 = mL * b * self.g * math.sin(th2 + self.phi) + mL * r * b * w1 * w1 * s12
        det = M33 * M44 - M34 * M34
        i00, i01, i11 = M44 / det, -M34 / det, M33 / det
        wa, wb = i00 - i01, i01 - i11
        yd, dyd, ddyd = self.desired(c, t)
        v = ddyd + self.kd * (dyd - (w1 - w2)) + self.kp * (yd - (th1 - th2))
        u = (v + wa * h3 + wb * h4) / (wa - wb)
        dd1 = wa * u - (i00 * h3 + i01 * h4)
        dd2 = wb * u - (i01 * h3 + i11 * h4)
        return [w1, w2, dd1, dd2, u * (w1 - w2)]

    def full_M(self, th1, th2):
        m, mL, b, r = self.m, self.mL, self.b, self.r
        M13, M14 = self.m2 * math.cos(th1), -mL * b * math.cos(th2)
        M23, M24 = -self.m2 * math.sin(th1), mL * b * math.sin(th2)
        M33 = self.m1 * r * r + mL * self.a**2
        M34, M44 = -mL * r * b * math.cos(th1 - th2), mL * b * b
        return np.array([[m, 0, M13, M14], [0, m, M23, M24], [M13, M23, M33, M34],
                         [M14, M24, M34, M44]])

    def impact(self, pre):
        """Eqs. (6)-(11): the post-impact stance state."""
        th1, th2 = pre[0], pre[1]
        M = self.full_M(th1, th2)
        J = np.array([[1, 0, self.r * math.cos(th1), -self.r * math.cos(th2)],
                      [0, 1, -self.r * math.sin(th1), self.r * math.sin(th2)]])
        dq = np.array([0, 0, pre[2], pre[3]])
        Mi_JT = np.linalg.solve(M, J.T)
        lam = -np.linalg.solve(J @ Mi_JT, J @ dq)
        dqp = dq + Mi_JT @ lam
        return np.array([th2 - TWO_PI, th1, dqp[3], dqp[2]])

    def stride(self, post, tol):
        """One stride from a post-impact state: returns the next post-impact state."""
        c = self.plan(post)
        r = self.r

        def height(t, x, c):
            return r * (math.cos(x[0]) - math.cos(x[1]))
        height.terminal, height.direction = True, -1
        x = np.concatenate([post, [0.0]])
        t0 = 0.0
        for t1 in (self.T_set, 10.0):  # y_d is only C2 at T_set: stop there
            sol = solve_ivp(self.rhs, (t0, t1), x, method="DOP853", rtol=tol, atol=tol,
                            events=height, args=(c,), max_step=0.05)
            if sol.t_events[0].size and sol.t_events[0][-1] > 1e-6:
                return self.impact(sol.y_events[0][-1][:4])
            x, t0 = sol.y[:, -1], t1
        raise RuntimeError("no impact")


def main(argv):
    if len(argv) != 2:
        sys.exit(__doc__)
    with open(argv[1]) as f:
        cases = json.load(f)
    print("%-8s %-12s %7s %12s %12s %14s" % ("path", "case", "tol", "err_1", "err_n",
                                            "us_per_stride"))
    for case in cases:
        model = Model(case["parameters"])
        n = case["strides"]
        ref1, refn = np.array(case["post_1"]), np.array(case["post_n"])
        start = model.impact(np.array(case["pre_impact"]))
        for k in range(4, 13):
            tol = 10.0**-k
            s = start
            t = time.process_time()
            for i in range(n):
                s = model.stride(s, tol)
                if i == 0:
                    e1 = np.max(np.abs(s - ref1))
            us = (time.process_time() - t) / n * 1e6
            en = np.max(np.abs(s - refn))
            print("%-8s %-12s %7.0e %12.3e %12.3e %14.1f" % ("scipy853", case["name"], tol, e1, en,
                                                           us), flush=True)


if __name__ == "__main__":
    main(sys.argv)
