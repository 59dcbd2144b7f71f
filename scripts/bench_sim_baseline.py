#!/usr/bin/python3
"""Baseline for the closed-loop simulation benchmark: what a control engineer would otherwise
write. The same scenario as `cstr-sim step-up --controller pid` (nonlinear Van de Vusse CSTR,
paper's 0.20/0.95/0.23 PID with clamping anti-windup, D in [0, 5], sample 0.01 min, setpoint
1.117 -> 1.2 at t = 1 min, 15 min), integrated per sample with SciPy's solve_ivp (BDF, analytic
Jacobian, rtol 1e-8, atol 1e-10: CVODE's settings in cstr-sim). Prints JSON with the speed and the
trajectory's final C_B, so the caller can check that both reach the same accuracy."""
import json
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

K1, K2, K3 = 5 / 6, 5 / 3, 1 / 6
CAF = 10.0
DS = 4 / 7
KP, KI, KD = 0.20, 0.95, 0.23
DT, T_END, T_STEP = 0.01, 15.0, 1.0


def rhs(_t, x, d):
    ca, cb = x
    return [d * (CAF - ca) - K1 * ca - K3 * ca * ca, -d * cb + K1 * ca - K2 * cb]


def jac(_t, x, d):
    return [[-d - K1 - 2 * K3 * x[0], 0.0], [K1, -d - K2]]


def run():
    ca = 2 * DS * CAF / ((K1 + DS) + np.sqrt((K1 + DS) ** 2 + 4 * K3 * DS * CAF))
    x = np.array([ca, K1 * ca / (DS + K2)])
    r0 = x[1]
    integral = DS - KP * 0.0
    prev_e = 0.0
    ys = []
    n = int(round(T_END / DT))
    for k in range(n + 1):
        t = k * DT
        y = x[1]
        r = 1.2 if t >= T_STEP - 1e-12 else r0
        e = r - y
        if k < n:
            d_term = KD * (e - prev_e) / DT
            prev_e = e
            cand = integral + KI * e * DT
            u_un = KP * e + cand + d_term
            u = min(max(u_un, 0.0), 5.0)
            if not ((u_un > u and e > 0) or (u_un < u and e < 0)):
                integral = cand
            else:
                u = min(max(KP * e + integral + d_term, 0.0), 5.0)
        ys.append(y)
        if k < n:
            sol = solve_ivp(rhs, (t, t + DT), x, method="BDF", jac=jac, args=(u,), rtol=1e-8, atol=1e-10)
            x = sol.y[:, -1]
    return ys


def main():
    repeat = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    t0 = time.perf_counter()
    for _ in range(repeat):
        ys = run()
    wall = time.perf_counter() - t0
    print(json.dumps({"baseline": "scipy solve_ivp BDF", "sim_min_per_wall_s": T_END * repeat / wall,
                      "final_output": ys[-1], "samples": len(ys)}))


if __name__ == "__main__":
    main()
