#!/usr/bin/env python3
"""CasADi + IPOPT baseline for the cart-pole swing-up of issue 3, on this machine.

The same discretization as dircol's: v_t = (q_t − q_{t−1})/h, a_t = (q_{t+1} − 2 q_t + q_{t−1})/h²;
cost Σ_{t=1}^{T−1} h u_t²; the hinge row of the inverse dynamics a hard equality; knots 0, 1
pinned at (0, 0) and T−1, T at (x_goal, π) (variable bounds); initial guess the straight line
(controls 0); IPOPT tol 1e-8; CasADi SX expressions. Two transcriptions:

- `controls` (default): variables q and u, the cart row `tau_cart(q) = u` a constraint too;
- `states`: variables q only, u the cart row of the inverse dynamics (dircol's own form).

    python3 benches/ipopt_cartpole.py single [FORM]         # one solve, median of 21
    python3 benches/ipopt_cartpole.py batch N SEED [FORM]   # N solves, goals uniform in [-1, 1]
    python3 benches/ipopt_cartpole.py compare DIRCOL [FORM] # 2 IPOPT processes, then dircol

`compare` solves 1024 swing-ups as two parallel IPOPT processes (512 each; throughput from the
solve loops alone, after building the NLP), then runs
`DIRCOL solve examples/cartpole_swingup_batch.toml`, three times alternately, and prints each
pair's ratio: a throughput ratio measured in one run on the same (shared, noisy) machine.
Needs `pip install casadi`.
"""
import json
import math
import random
import statistics
import subprocess
import sys
import time

import casadi as ca

T, H = 100, 0.02
CART, POLE, L, I_COM, G = 1.0, 0.3, 0.5, 0.001, 9.81


def build(form="controls"):
    q = ca.SX.sym("q", 2 * (T + 1))
    u = ca.SX.sym("u", T - 1)
    cost, rows = 0, []
    for t in range(1, T):
        x0, th0 = q[2 * (t - 1)], q[2 * (t - 1) + 1]
        x1, th1 = q[2 * t], q[2 * t + 1]
        x2, th2 = q[2 * (t + 1)], q[2 * (t + 1) + 1]
        thd = (th1 - th0) / H
        xdd, thdd = (x2 - 2 * x1 + x0) / H**2, (th2 - 2 * th1 + th0) / H**2
        s, c = ca.sin(th1), ca.cos(th1)
        # Inverse dynamics of the cart-pole (hinge about y, pole hanging at θ = 0).
        tau_cart = (CART + POLE) * xdd - POLE * L * c * thdd + POLE * L * s * thd**2
        tau_hinge = -POLE * L * c * xdd + (I_COM + POLE * L**2) * thdd + POLE * G * L * s
        if form == "controls":
            rows.append(tau_cart - u[t - 1])
            cost += H * u[t - 1] ** 2
        else:
            cost += H * tau_cart**2
        rows.append(tau_hinge)
    x = ca.vertcat(q, u) if form == "controls" else q
    nlp = {"x": x, "f": cost, "g": ca.vertcat(*rows)}
    opts = {"ipopt.tol": 1e-8, "ipopt.print_level": 0, "print_time": 0}
    return ca.nlpsol("swingup", "ipopt", nlp, opts), x.shape[0]


def solve(built, goal):
    solver, n = built
    lbx, ubx = [-ca.inf] * n, [ca.inf] * n
    pins = [(0, (0.0, 0.0)), (1, (0.0, 0.0)), (T - 1, (goal, math.pi)), (T, (goal, math.pi))]
    for k, value in pins:
        for i in range(2):
            lbx[2 * k + i] = ubx[2 * k + i] = value[i]
    guess = []
    for k in range(T + 1):
        guess += [k / T * goal, k / T * math.pi]
    guess += [0.0] * (n - len(guess))
    sol = solver(x0=guess, lbx=lbx, ubx=ubx, lbg=0, ubg=0)
    stats = solver.stats()
    return float(sol["f"]), stats["iter_count"], stats["success"]


def batch(n, seed, form):
    built = build(form)
    rng = random.Random(seed)
    goals = [rng.uniform(-1.0, 1.0) for _ in range(n)]
    start = time.perf_counter()
    ok = sum(solve(built, g)[2] for g in goals)
    return n, ok, time.perf_counter() - start


def main():
    mode = sys.argv[1] if len(sys.argv) > 1 else "single"
    if mode == "single":
        form = sys.argv[2] if len(sys.argv) > 2 else "controls"
        built = build(form)
        times = []
        for _ in range(21):
            start = time.perf_counter()
            cost, iters, ok = solve(built, 0.0)
            times.append(time.perf_counter() - start)
        print(f"IPOPT ({form}) one swing-up: median {statistics.median(times) * 1e3:.1f} ms, "
              f"{iters} iterations, cost {cost:.4f}, success {ok}")
    elif mode == "batch":
        form = sys.argv[4] if len(sys.argv) > 4 else "controls"
        n, ok, wall = batch(int(sys.argv[2]), int(sys.argv[3]), form)
        print(json.dumps({"solves": n, "succeeded": ok, "seconds": wall}))
    elif mode == "compare":
        dircol = sys.argv[2]
        form = sys.argv[3] if len(sys.argv) > 3 else "controls"
        for _ in range(3):
            procs = [
                subprocess.Popen(
                    [sys.executable, __file__, "batch", "512", str(seed), form],
                    stdout=subprocess.PIPE,
                    text=True,
                )
                for seed in (1, 2)
            ]
            results = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
            ipopt = sum(r["solves"] for r in results) / max(r["seconds"] for r in results)
            ok = sum(r["succeeded"] for r in results)
            out = subprocess.run(
                [dircol, "solve", "examples/cartpole_swingup_batch.toml"],
                capture_output=True,
                text=True,
            ).stdout
            rate = float(out.split("(")[-1].split(" instances/s")[0])
            print(f"IPOPT ({form}), 2 processes: {ipopt:.0f} solves/s ({ok} of 1024 succeeded); "
                  f"dircol: {rate:.0f} solves/s; ratio {rate / ipopt:.1f}x")
    else:
        sys.exit(f"unknown mode {mode!r}: single [FORM], batch N SEED [FORM], compare DIRCOL [FORM]")


if __name__ == "__main__":
    main()
