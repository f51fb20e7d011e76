#!/usr/bin/env python3
"""dircol against Crocoddyl 3.2.1 FDDP on the arm7 reach (issue 16's speed target).

The problem is examples/arm7_reach.toml (models/arm7.xml, T = 100 knots at h = 0.01), posed in
Crocoddyl as dircol poses it (docs/guide/problems.md). dircol's knot t has q_t,
v_t = (q_t − q_{t−1})/h, a_t = (v_{t+1} − v_t)/h and u_t = ID(q_t, v_t, a_t) for t = 1..T−1.
Crocoddyl's semi-implicit Euler (IntegratedActionModelEuler: v⁺ = v + a h, q⁺ = q + v⁺ h) is the
same map, so Crocoddyl's node k is dircol's knot k+1: x_0 = (q_1, v_1) (knots 0 and 1 pinned at
q = 0: x_0 = 0), running nodes k = 0..T−2 carry u_{k+1}, the terminal node is (q_T, v_T).
The costs (Crocoddyl: weight · ½|r|², running costs times h; dircol: no ½):

    effort   h Σ_{t=1}^{T−1} R |u_t|²        running ResidualModelControl, weight 2R
    smooth   Σ_{t=1}^{T} w_s |v_t − v*|²     running ResidualModelState (v part), weight 2 w_s / h;
                                             terminal, weight 2 w_s (v_1 = 0 is a constant 0)
    rest     w_r |v_T − v*|²                 terminal ResidualModelState (v part), weight 2 w_r
    site     w |p_hand(q_T) − p*|²           terminal ResidualModelFrameTranslation, weight 2 w

Pinocchio reads the MJCF (pinocchio.buildModelFromMJCF; the site "hand" is a frame). `check`
compares its RNEA, mass matrix and site position with `dircol inverse` at random states.

    python3 benches/crocoddyl_arm7.py check        # Pinocchio against `dircol inverse`
    python3 benches/crocoddyl_arm7.py objective    # both costs on dircol's optimum
    python3 benches/crocoddyl_arm7.py single [N]   # one reach, N alternating runs (default 7)
    python3 benches/crocoddyl_arm7.py batchfile    # (re)writes benches/arm7_reach_batch.toml
    python3 benches/crocoddyl_arm7.py batch [N [P]] # 256 reaches, N alternating runs (default 3)
                                                   # on P processes / threads (default 2)

`single`: FDDP with default settings from solve([], [], 1000) (xs all x_0 = 0, us all zero:
the straight-standing, zero-control guess; `objective` prints it), one thread (the problem's
nthreads set to 1: Crocoddyl's default is the core count, whatever OMP_NUM_THREADS says);
dircol `solve examples/arm7_reach.toml --backend cpu --threads 1` (RAYON_NUM_THREADS=1), its
wall_seconds from --out (the figure it prints); medians of N.
`batch`: the 256 reaches of benches/arm7_reach_batch.toml (hand targets uniform in the box
[0.55, 0.4, 0.6] ± 0.15 m, numpy default_rng(16)); Crocoddyl on 2 processes (128 each,
problems built first, then a barrier, then the timed solves; the batch time is the slower
process's), dircol `solve --backend cpu --threads 2` (2 = this machine's cores); throughput = reaches per second.
It prints per run the ratio, and the iterations, convergence and per-instance cost agreement.
Both also print CPU time (FDDP: process_time of the solves; dircol: the child process's user +
system time, start-up, parsing and writing included): a second view on a loaded machine
(contention inflates CPU time too, less than wall time).

`DIRCOL` (environment) names the binary, default target/release/dircol. Needs
`pip install crocoddyl==3.2.1 pin==4.0.0 libpinocchio==4.0.0 numpy` (crocoddyl 3.2.1 needs
exactly pin 4.0.0). Python ≥ 3.11 (tomllib).
"""
import os
import resource

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import json
import multiprocessing as mp
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib

import numpy as np
import pinocchio as pin
import crocoddyl

from dircol_cli import DIRCOL, ROOT, dircol_inverse

PROBLEM = ROOT / "examples" / "arm7_reach.toml"
BATCH = ROOT / "benches" / "arm7_reach_batch.toml"
MAXITER = 1000
SEED, COUNT, CENTRE, HALF = 16, 256, (0.55, 0.4, 0.6), 0.15


def load(path=PROBLEM):
    """The file's numbers this transcription uses (it checks the file has that shape)."""
    f = tomllib.loads(pathlib.Path(path).read_text())
    model = (pathlib.Path(path).parent / f["model"]).resolve()
    T, h = f["horizon"], f["timestep"]
    (pin_,) = f["pins"].values()
    assert pin_["knots"] == [0, 1] and not any(pin_["q"]), "expects knots 0 and 1 pinned at 0"
    (site,) = f["site_targets"].values()
    assert site["knots"] == [-1]
    vt = f["velocity_targets"]
    rest = [t for t in vt.values() if t["knots"] == [-1]]
    smooth = [t for t in vt.values() if t["knots"] == "all"]
    assert len(rest) == 1 and len(smooth) == 1 and len(vt) == 2
    return dict(model=model, T=T, h=h, R=f["effort"], site=site["site"], site_w=site["weight"],
                pos=site["pos"], rest_w=rest[0]["weight"], rest_v=rest[0]["v"],
                smooth_w=smooth[0]["weight"], smooth_v=smooth[0]["v"])


def targets(path):
    """Per-instance hand targets of a file ([[instances]] entries; else the file's own)."""
    f = tomllib.loads(pathlib.Path(path).read_text())
    base = load(path)["pos"]
    if "instances" not in f:
        return [base]
    return [i.get("site_targets", {}).get("hand", {}).get("pos", base) for i in f["instances"]]


def pin_model(p):
    m = pin.buildModelFromMJCF(str(p["model"]))
    return m


def build(p, m, pos=None):
    """The Crocoddyl shooting problem of the file (hand target `pos`, default the file's)."""
    pos = p["pos"] if pos is None else pos
    state = crocoddyl.StateMultibody(m)
    act = crocoddyl.ActuationModelFull(state)
    nu, nq, nv, h = act.nu, m.nq, m.nv, p["h"]
    vsel = crocoddyl.ActivationModelWeightedQuad(np.r_[np.zeros(nv), np.ones(nv)])

    def vcost(v, nu_):
        ref = np.r_[pin.neutral(m), np.asarray(v, float)]
        return crocoddyl.CostModelResidual(state, vsel, crocoddyl.ResidualModelState(state, ref, nu_))

    run = crocoddyl.CostModelSum(state, nu)
    run.addCost("effort", crocoddyl.CostModelResidual(state, crocoddyl.ResidualModelControl(state, nu)),
                2 * p["R"])
    run.addCost("smooth", vcost(p["smooth_v"], nu), 2 * p["smooth_w"] / h)
    term = crocoddyl.CostModelSum(state, nu)
    fid = m.getFrameId(p["site"])
    term.addCost("site", crocoddyl.CostModelResidual(
        state, crocoddyl.ResidualModelFrameTranslation(state, fid, np.asarray(pos, float), nu)),
        2 * p["site_w"])
    term.addCost("rest", vcost(p["rest_v"], nu), 2 * p["rest_w"])
    term.addCost("smooth", vcost(p["smooth_v"], nu), 2 * p["smooth_w"])
    running = crocoddyl.IntegratedActionModelEuler(
        crocoddyl.DifferentialActionModelFreeFwdDynamics(state, act, run), h)
    terminal = crocoddyl.IntegratedActionModelEuler(
        crocoddyl.DifferentialActionModelFreeFwdDynamics(state, act, term), 0.0)
    x0 = np.zeros(nq + nv)
    problem = crocoddyl.ShootingProblem(x0, [running] * (p["T"] - 1), terminal)
    problem.nthreads = 1  # its default is the core count (OpenMP; OMP_NUM_THREADS does not set it)
    return problem


def fddp(problem):
    s = crocoddyl.SolverFDDP(problem)
    t, c = time.perf_counter(), time.process_time()
    ok = s.solve([], [], MAXITER)
    return dict(seconds=time.perf_counter() - t, cpu=time.process_time() - c, converged=bool(ok),
                iterations=s.iter, cost=s.cost)


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def dircol(path, threads, out=None):
    """`dircol solve`: (parsed --out JSON with cpu_seconds added: the whole process's)."""
    with tempfile.TemporaryDirectory() as d:
        o = out or os.path.join(d, "r.json")
        env = dict(os.environ)
        if threads == 1:
            env["RAYON_NUM_THREADS"] = "1"
        cmd = [DIRCOL, "solve", str(path), "--backend", "cpu", "--out", o]
        if threads:
            cmd += ["--threads", str(threads)]
        c = children_cpu()
        r = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
        res = json.loads(pathlib.Path(o).read_text())
        res["cpu_seconds"] = children_cpu() - c
        return res, r.stdout


def check():
    p = load()
    m = pin_model(p)
    d = m.createData()
    rng = np.random.default_rng(0)
    samples = [tuple(rng.uniform(-2, 2, m.nv) for _ in range(3)) for _ in range(20)]
    ref = dircol_inverse(p["model"], samples)
    assert ref["dofs"] == [m.names[j] for j in range(1, m.njoints)], ref["dofs"]
    fid = m.getFrameId(p["site"])
    et = em = ep = 0.0
    for (q, v, a), s in zip(samples, ref["samples"]):
        tau = pin.rnea(m, d, q, v, a)
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        pin.framesForwardKinematics(m, d, q)
        et = max(et, np.abs(tau - s["tau"]).max() / max(1, np.abs(s["tau"]).max()))
        em = max(em, np.abs(M - np.array(s["mass_matrix"])).max())
        ep = max(ep, np.abs(d.oMf[fid].translation - s["sites"][p["site"]]["pos"]).max())
    print(f"20 random states (q, v, a uniform in [-2, 2]): Pinocchio against dircol inverse")
    print(f"  tau  max |diff| / max(1, |tau|max)  {et:.1e}")
    print(f"  M    max |diff|                     {em:.1e}")
    print(f"  hand max |diff| (m)                 {ep:.1e}")
    print(f"  gravity {m.gravity.linear}, armature {m.armature}, damping {m.damping}")
    return max(et, em, ep) < 1e-10


def knot_states(q, h):
    """dircol's q_0..q_T -> Crocoddyl's x_0..x_{T-1} = (q_t, v_t), t = 1..T."""
    q = np.asarray(q)
    v = np.diff(q, axis=0) / h
    return [np.r_[q[t], v[t - 1]] for t in range(1, len(q))]


def objective():
    p = load()
    m = pin_model(p)
    problem = build(p, m)
    res, _ = dircol(PROBLEM, 1)
    inst = res["instances"][0]
    xs = knot_states(inst["q"], p["h"])
    us = [np.asarray(u) for u in inst["u"]]
    c_same = problem.calc(xs, us)
    roll = problem.rollout(us)
    c_roll = problem.calc(list(roll), us)
    gap = max(np.abs(a - b).max() for a, b in zip(roll, xs))
    jc = inst["cost"]
    print(f"dircol's optimum of {PROBLEM.name}: cost {jc!r} ({inst['iterations']} iterations)")
    print(f"  Crocoddyl cost at dircol's (x, u)        {c_same!r}  rel. diff {abs(c_same - jc) / jc:.1e}")
    print(f"  Crocoddyl cost rolled out from dircol's u {c_roll!r}  rel. diff {abs(c_roll - jc) / jc:.1e}")
    print(f"  rollout against dircol's states: max |x diff| {gap:.1e}")
    s = crocoddyl.SolverFDDP(problem)
    s.setCandidate([], [], False)
    print(f"  FDDP's default guess: max |us| {max(np.abs(u).max() for u in s.us):.1e}, "
          f"max |xs| {max(np.abs(x).max() for x in s.xs):.1e}")


def single(n=7):
    p = load()
    m = pin_model(p)
    rows = {"fddp": [], "dircol": []}
    for r in range(n):
        problem = build(p, m)
        f = fddp(problem)
        rows["fddp"].append(f)
        res, _ = dircol(PROBLEM, 1)
        i = res["instances"][0]
        rows["dircol"].append(dict(seconds=res["wall_seconds"], cpu=res["cpu_seconds"],
                                   iterations=i["iterations"],
                                   converged=i["converged"], cost=i["cost"]))
        print(f"run {r + 1}: FDDP {f['seconds'] * 1e3:.2f} ms ({f['iterations']} it, cost "
              f"{f['cost']:.10f}, converged {f['converged']}); dircol "
              f"{res['wall_seconds'] * 1e3:.2f} ms ({i['iterations']} it, cost {i['cost']:.10f})",
              flush=True)
    mf = statistics.median(x["seconds"] for x in rows["fddp"])
    md = statistics.median(x["seconds"] for x in rows["dircol"])
    f0, d0 = rows["fddp"][0], rows["dircol"][0]
    span = lambda k: (f"{min(x['seconds'] for x in rows[k]) * 1e3:.1f}–"
                      f"{max(x['seconds'] for x in rows[k]) * 1e3:.1f} ms")
    print(f"| solver | iterations | cost | wall time (median of {n}) | range | per iteration |")
    print(f"| FDDP | {f0['iterations']} | {f0['cost']:.10f} | {mf * 1e3:.2f} ms | {span('fddp')} | "
          f"{mf / f0['iterations'] * 1e3:.2f} ms |")
    print(f"| dircol | {d0['iterations']} | {d0['cost']:.10f} | {md * 1e3:.2f} ms | {span('dircol')} | "
          f"{md / d0['iterations'] * 1e3:.2f} ms |")
    cf = statistics.median(x["cpu"] for x in rows["fddp"])
    cd = statistics.median(x["cpu"] for x in rows["dircol"])
    print(f"CPU time, median: FDDP {cf * 1e3:.2f} ms (the solve), dircol {cd * 1e3:.2f} ms (the whole "
          f"process: start, parse, solve, write): {cf / cd:.2f}×")
    print(f"FDDP time / dircol time: {mf / md:.2f}×; cost rel. diff {abs(f0['cost'] - d0['cost']) / d0['cost']:.1e}")


def batchfile():
    rng = np.random.default_rng(SEED)
    pts = rng.uniform(-HALF, HALF, (COUNT, 3)) + np.array(CENTRE)
    lines = [
        f"# {COUNT} arm7 reaches: examples/arm7_reach.toml with the hand target drawn uniformly from",
        f"# the box {list(CENTRE)} ± {HALF} m (numpy default_rng({SEED}).uniform, written by",
        "# `python3 benches/crocoddyl_arm7.py batchfile`; the targets are written out so that",
        "# Crocoddyl reads the same ones).",
        "#",
        "#     dircol solve benches/arm7_reach_batch.toml",
        "",
    ]
    src = PROBLEM.read_text()
    body = [l for l in src.splitlines() if not l.startswith("#")]
    while body and body[0] == "":
        body.pop(0)
    lines += body
    while lines[-1] == "":
        lines.pop()
    lines.append("")
    for x in pts:
        lines.append("[[instances]]")
        lines.append(f"site_targets.hand.pos = [{x[0]:.4f}, {x[1]:.4f}, {x[2]:.4f}]")
    BATCH.write_text("\n".join(lines) + "\n")
    print(f"wrote {BATCH} ({COUNT} instances)")


def _worker(args):
    lo, hi, barrier, q = args
    p = load(BATCH)
    m = pin_model(p)
    pts = targets(BATCH)[lo:hi]
    problems = [build(p, m, x) for x in pts]
    barrier.wait()
    t, c = time.perf_counter(), time.process_time()
    out = [fddp(pr) for pr in problems]
    q.put((lo, time.perf_counter() - t, time.process_time() - c, out))


def crocoddyl_batch(n_inst, procs=2):
    barrier = mp.Barrier(procs)
    q = mp.Queue()
    cut = [n_inst * k // procs for k in range(procs + 1)]
    ps = [mp.Process(target=_worker, args=((cut[k], cut[k + 1], barrier, q),)) for k in range(procs)]
    for pr in ps:
        pr.start()
    got = sorted(q.get() for _ in ps)
    for pr in ps:
        pr.join()
    seconds = max(g[1] for g in got)
    return seconds, sum(g[2] for g in got), [r for g in got for r in g[3]]


def batch(n=3, procs=2):
    n_inst = len(targets(BATCH))
    ratios, cratios = [], []
    for r in range(n):
        cs, ccpu, cres = crocoddyl_batch(n_inst, procs)
        t = time.perf_counter()
        res, _ = dircol(BATCH, procs)
        outer = time.perf_counter() - t
        ds = res["wall_seconds"]
        di = res["instances"]
        ct, dt = n_inst / cs, n_inst / ds
        ratios.append(dt / ct)
        cratios.append(ccpu / res["cpu_seconds"])
        rel = [abs(c["cost"] - d["cost"]) / abs(d["cost"]) for c, d in zip(cres, di)
               if d.get("cost") is not None]
        print(f"run {r + 1}: Crocoddyl {procs} processes {cs:.3f} s = {ct:.1f} reaches/s; dircol {procs} threads "
              f"{ds:.3f} s = {dt:.1f} reaches/s (process {outer:.3f} s); ratio {dt / ct:.2f}×; CPU time: "
              f"Crocoddyl {ccpu:.2f} s (the solves), dircol {res['cpu_seconds']:.2f} s (the whole process), "
              f"{ccpu / res['cpu_seconds']:.2f}×", flush=True)
        if r == 0:
            fit = [c["iterations"] for c in cres]
            dit = [d["iterations"] for d in di]
            print(f"  FDDP: median {statistics.median(fit)} iterations (min {min(fit)}, max {max(fit)}), "
                  f"{sum(c['converged'] for c in cres)} of {n_inst} converged")
            print(f"  dircol: median {statistics.median(dit)} iterations (min {min(dit)}, max {max(dit)}), "
                  f"{sum(d['converged'] for d in di)} of {n_inst} converged")
            rel_sorted = sorted(rel)
            print(f"  cost rel. diff per instance: median {statistics.median(rel):.1e}, max {max(rel):.1e}; "
                  f"≤ 1e-6: {sum(x <= 1e-6 for x in rel)}, ≤ 1e-3: {sum(x <= 1e-3 for x in rel)} of {len(rel)}")
            worse = [(i, c, d) for i, (c, d) in enumerate(zip(cres, di)) if
                     abs(c["cost"] - d["cost"]) / abs(d["cost"]) > 1e-6]
            for i, c, d in worse[:10]:
                print(f"    instance {i} (target {targets(BATCH)[i]}): FDDP {c['cost']:.8f} "
                      f"({c['iterations']} it), dircol {d['cost']:.8f} ({d['iterations']} it)")
            tf, td = sum(fit), sum(dit)
            print(f"  iterations in all: FDDP {tf}, dircol {td}; per iteration FDDP "
                  f"{procs * cs / tf * 1e3:.2f} ms, dircol {procs * ds / td * 1e3:.2f} ms (core-time)")
    print(f"ratios {' / '.join(f'{x:.2f}' for x in ratios)}; median {statistics.median(ratios):.2f}×")
    print(f"CPU-time ratios {' / '.join(f'{x:.2f}' for x in cratios)}; "
          f"median {statistics.median(cratios):.2f}×")


if __name__ == "__main__":
    cmd = sys.argv[1] if len(sys.argv) > 1 else "check"
    arg = [int(a) for a in sys.argv[2:4]]
    if cmd == "check":
        sys.exit(0 if check() else 1)
    elif cmd == "objective":
        objective()
    elif cmd == "single":
        single(*arg)
    elif cmd == "batchfile":
        batchfile()
    elif cmd == "batch":
        batch(*arg)
    else:
        sys.exit(__doc__)
