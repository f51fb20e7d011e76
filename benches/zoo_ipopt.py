#!/usr/bin/env python3
"""CasADi + IPOPT on the problem zoo of issue 16 (`benches/zoo/*.toml`), dircol's transcription.

Each zoo file is posed as dircol poses it (docs/guide/problems.md, src/residual/): the variables
are the free configurations q_t (pinned knots are constants, not variables); for t = 1..T−1

    v_t = (q_t − q_{t−1}) / h,   a_t = (q_{t+1} − 2 q_t + q_{t−1}) / h²,
    τ_t = ID(q_t, v_t, a_t) = M a + bias − passive,   u_tk = τ_t,j(k) / g_k;

cost  h Σ_t Σ_k R_k u_tk²  +  w Σ_t Σ_j τ_t,j² (dynamics = { soft = w })
      + Σ_{t in knots} Σ_i w_i (q_t,i − q*_i)²  (targets; "all" is 0..=T, pinned knots too)
      + Σ_{t in knots} Σ_i w_i (v_t,i − v*_i)²  (velocity_targets; "all" is 1..=T)
      + Σ_{t in knots} w |p_site(q_t) − p*|²    (site_targets)
      + w Σ_t Σ_k (max(u − hi, 0)² + max(lo − u, 0)²)  (bounds mode = { soft = w });
constraints  τ_t,j = 0 for the unactuated dofs j (dynamics = "hard", the default) and
lo_k ≤ u_tk ≤ hi_k (bounds, hard by default; the model's ctrlrange, and for a URDF ±effort of
every joint's <limit effort>, when the file gives no [bounds]), t = 1..T−1. No factor ½.

ID is a recursive Newton-Euler pass in CasADi SX on MuJoCo's compiled model (body and joint
frames, inertias, armature, damping, stiffness, gravity; a URDF is read by MuJoCo with its
<visual>/<collision> elements removed, and gets dircol's mapping: a motor with gear 1 on every
moving joint, ±effort as its control range, a site at every leaf link's origin). `check`
compares it with `dircol inverse` at random states. Models with ball or free joints
(cat_turn) are skipped: their configuration manifold is not transcribed here.

IPOPT: tol 1e-8, otherwise its defaults (MUMPS, exact Hessian, 3000 iterations), one thread.
Starts as `cargo bench --bench zoo`: the straight line between the earliest and latest pinned
configurations with the pins in place (`Problem::initial_trajectory`; no pins: the reference
configuration), and, where a goal is pinned, rest at the first pin. The time is the solve call
alone (NLP built before), median of 3 unless the first takes over a second.

    python3 benches/zoo_ipopt.py check [NAMES]       # ID and sites against `dircol inverse`
    python3 benches/zoo_ipopt.py solve [NAMES]       # IPOPT on every zoo file (or those matching)
    python3 benches/zoo_ipopt.py objective [NAMES]   # each solver started at the other's optimum
    python3 benches/zoo_ipopt.py table ZOO_OUTPUT [NAMES]  # IPOPT beside `cargo bench --bench zoo`

NAMES: comma-separated parts of file names (`cartpole,arm7_reach`); default every file.

`solve` writes each optimum to /tmp/zoo_ipopt/NAME_START.json. `objective` takes IPOPT's
optimum from the line (from there, or solves again), writes the file with it as `initial_guess`
(/tmp/zoo_ipopt_NAME.toml), runs `DIRCOL_TRACE=1 dircol solve` on it and compares the cost of
dircol's first iteration with IPOPT's objective, and prints dircol's status and iterations from
there. It also compares this script's cost at dircol's straight-line guess with dircol's first
iteration on the file as it is, and at dircol's own optimum with dircol's cost, and (where dircol
converged) starts IPOPT there. `DIRCOL` (environment) names the binary, default
target/release/dircol. Needs `pip install casadi mujoco`.
"""
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import json
import math
import pathlib
import random
import re
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
import xml.etree.ElementTree as ET

import casadi as ca
import mujoco
import numpy as np

from dircol_cli import DIRCOL, ROOT, dircol_inverse

ZOO = ROOT / "benches" / "zoo"
OPTIMA = pathlib.Path(tempfile.gettempdir()) / "zoo_ipopt"  # `solve` writes IPOPT's optima here


class Skip(Exception):
    """A problem this script does not transcribe."""


# ---------------------------------------------------------------------------------------------
# The model: MuJoCo's compiled data, in dircol's dof order, and an RNEA in CasADi SX.


def quat_matrix(w, x, y, z):
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def rodrigues(axis, angle):
    """Rotation by `angle` (SX) about the unit `axis` (numbers)."""
    k = ca.DM([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return ca.DM.eye(3) + ca.sin(angle) * k + (1 - ca.cos(angle)) * (k @ k)


class Model:
    def __init__(self, path):
        self.path = pathlib.Path(path).resolve()
        urdf = self.path.suffix.lower() == ".urdf"
        if urdf:
            tree = ET.parse(self.path)
            robot = tree.getroot()
            for link in robot.findall("link"):
                for tag in ("visual", "collision"):
                    for e in link.findall(tag):
                        link.remove(e)
            # Keep every link a body (sites on leaf links; welded bodies are dynamically the same).
            mj = ET.SubElement(robot, "mujoco")
            ET.SubElement(mj, "compiler", fusestatic="false", discardvisual="true")
            m = mujoco.MjModel.from_xml_string(ET.tostring(robot, encoding="unicode"))
        else:
            m = mujoco.MjModel.from_xml_path(str(self.path))
        if any(int(t) in (int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL))
               for t in m.jnt_type):
            raise Skip("ball or free joint (configuration manifold not transcribed)")
        self.m = m
        name = lambda kind, i: mujoco.mj_id2name(m, kind, i)
        info = dircol_inverse(self.path, [([0.0] * m.nq, [0.0] * m.nv, [0.0] * m.nv)])
        self.dofs = info["dofs"]
        jnames = [name(mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
        if sorted(self.dofs) != sorted(jnames):
            raise Skip(f"dofs differ: dircol {self.dofs}, MuJoCo {jnames}")
        self.nq = self.nv = m.nv
        # col[j] = dircol index of MuJoCo joint j (hinges and slides: one coordinate each).
        self.col = [self.dofs.index(n) for n in jnames]
        # Motors (dircol index of the driven dof, gear, lo, hi), in dircol's actuator order.
        self.motors = []
        if urdf:
            for j in robot.findall("joint"):
                if j.get("type") in ("revolute", "continuous", "prismatic"):
                    lim = j.find("limit")
                    effort = float(lim.get("effort", "0")) if lim is not None else 0.0
                    lo, hi = (-effort, effort) if 0 < effort < math.inf else (-math.inf, math.inf)
                    self.motors.append((self.dofs.index(j.get("name")), 1.0, lo, hi))
            self.motors.sort()  # dircol: one motor per moving joint, in dof order
        else:
            for k in range(m.nu):
                if m.actuator_trntype[k] != mujoco.mjtTrn.mjTRN_JOINT:
                    raise Skip("an actuator that drives no joint")
                lo, hi = (m.actuator_ctrlrange[k] if m.actuator_ctrllimited[k]
                          else (-math.inf, math.inf))
                self.motors.append((self.col[m.actuator_trnid[k, 0]], float(m.actuator_gear[k, 0]),
                                    float(lo), float(hi)))
        if len(self.motors) != info["nu"]:
            raise Skip(f"{len(self.motors)} motors here, dircol has {info['nu']}")
        driven = {d for d, *_ in self.motors}
        self.unactuated = [i for i in range(self.nv) if i not in driven]
        # Sites: the model's, and for a URDF one at every leaf link's origin (dircol's mapping).
        self.sites = {}
        for s in range(m.nsite):
            self.sites[name(mujoco.mjtObj.mjOBJ_SITE, s)] = (int(m.site_bodyid[s]), m.site_pos[s].copy(),
                                                           quat_matrix(*m.site_quat[s]))
        if urdf:
            parents = {j.find("parent").get("link") for j in robot.findall("joint")}
            for link in robot.findall("link"):
                n = link.get("name")
                if n not in parents:
                    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)
                    if b >= 0:
                        self.sites[n] = (b, np.zeros(3), np.eye(3))
        self.reference = [0.0] * self.nq
        for j in range(m.njnt):
            self.reference[self.col[j]] = float(m.qpos0[m.jnt_qposadr[j]])
        q, v, a = (ca.SX.sym(s, self.nv) for s in "qva")
        tau, frames = self._rnea(q, v, a)
        self.id = ca.Function("id", [q, v, a], [tau])
        self.frames = frames
        self._q = q
        self._site_fns = {}

    def _rnea(self, q, v, a):
        m = self.m
        nb = m.nbody
        R = [ca.DM.eye(3)] + [None] * (nb - 1)
        p = [ca.DM.zeros(3)] + [None] * (nb - 1)
        V = [ca.DM.zeros(6)] + [None] * (nb - 1)
        g = m.opt.gravity
        A = [ca.DM([0, 0, 0, -g[0], -g[1], -g[2]])] + [None] * (nb - 1)

        def cross_motion(x, y):
            w1, v1, w2, v2 = x[:3], x[3:], y[:3], y[3:]
            return ca.vertcat(ca.cross(w1, w2), ca.cross(w1, v2) + ca.cross(v1, w2))

        joints = {}  # MuJoCo joint -> (world axis, anchor, type, body)
        F = [ca.SX.zeros(3) for _ in range(nb)]
        N = [ca.SX.zeros(3) for _ in range(nb)]
        for b in range(1, nb):
            par = m.body_parentid[b]
            Rb = R[par] @ ca.DM(quat_matrix(*m.body_quat[b]))
            pb = p[par] + R[par] @ ca.DM(m.body_pos[b])
            Vb, Ab = V[par], A[par]
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                i = self.col[j]
                axis = ca.DM(m.jnt_axis[j])
                axis_w = Rb @ axis
                anchor = Rb @ ca.DM(m.jnt_pos[j]) + pb
                dq = q[i] - float(m.qpos0[m.jnt_qposadr[j]])
                if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                    Rb = Rb @ rodrigues(m.jnt_axis[j], dq)
                    pb = anchor - Rb @ ca.DM(m.jnt_pos[j])
                    S = ca.vertcat(axis_w, ca.cross(anchor, axis_w))
                else:
                    pb = pb + axis_w * dq
                    S = ca.vertcat(ca.DM.zeros(3), axis_w)
                Vb = Vb + S * v[i]
                Ab = Ab + S * a[i] + cross_motion(Vb, S) * v[i]
                joints[j] = (axis_w, anchor, m.jnt_type[j], b)
            R[b], p[b], V[b], A[b] = Rb, pb, Vb, Ab
            c = pb + Rb @ ca.DM(m.body_ipos[b])
            Ri = Rb @ ca.DM(quat_matrix(*m.body_iquat[b]))
            I = Ri @ ca.diag(ca.DM(m.body_inertia[b])) @ Ri.T
            w, vo, al, ao = Vb[:3], Vb[3:], Ab[:3], Ab[3:]
            vc = vo + ca.cross(w, c)
            ac = ao + ca.cross(al, c) + ca.cross(w, vc)
            f = m.body_mass[b] * ac
            n = I @ al + ca.cross(w, I @ w)
            F[b] = f
            N[b] = n + ca.cross(c, f)
        for b in range(nb - 1, 0, -1):
            par = m.body_parentid[b]
            if par > 0:
                F[par] = F[par] + F[b]
                N[par] = N[par] + N[b]
        tau = [None] * self.nv
        for j, (axis_w, anchor, kind, b) in joints.items():
            i = self.col[j]
            if kind == mujoco.mjtJoint.mjJNT_HINGE:
                t = ca.dot(axis_w, N[b] - ca.cross(anchor, F[b]))
            else:
                t = ca.dot(axis_w, F[b])
            d = m.jnt_dofadr[j]
            t = t + m.dof_armature[d] * a[i] + m.dof_damping[d] * v[i]
            t = t + m.jnt_stiffness[j] * (q[i] - m.qpos_spring[m.jnt_qposadr[j]])
            tau[i] = t
        return ca.vertcat(*tau), (R, p)

    def site(self, name):
        """CasADi function q -> world position of site `name`."""
        if name not in self._site_fns:
            b, pos, _ = self.sites[name]
            R, p = self.frames
            self._site_fns[name] = ca.Function("site", [self._q], [p[b] + R[b] @ ca.DM(pos)])
        return self._site_fns[name]


MODELS = {}


def model(path):
    path = pathlib.Path(path).resolve()
    if path not in MODELS:
        try:
            MODELS[path] = Model(path)
        except Skip as e:
            MODELS[path] = e
    if isinstance(MODELS[path], Skip):
        raise MODELS[path]
    return MODELS[path]


# ---------------------------------------------------------------------------------------------
# The problem file, as dircol reads it (src/problem/file/spec.rs).


def knots(value, horizon, first):
    if value == "all":
        return list(range(first, horizon + 1))
    ks = value if isinstance(value, list) else [value]
    out = []
    for k in ks:
        r = horizon + 1 + k if k < 0 else k
        assert first <= r <= horizon, (value, horizon)
        out.append(r)
    return out


def per(value, n, default):
    if value is None:
        return [float(default)] * n
    if isinstance(value, list):
        assert len(value) == n
        return [float(x) for x in value]
    return [float(value)] * n


class Problem:
    def __init__(self, path):
        self.path = pathlib.Path(path).resolve()
        self.name = self.path.stem
        spec = tomllib.loads(self.path.read_text())
        self.spec = spec
        for key in ("bodies", "batch", "instances", "solver", "root"):
            if key in spec:
                raise Skip(f"`{key}` is not transcribed here")
        self.model = model(self.path.parent / spec["model"])
        md = self.model
        self.T = spec["horizon"]
        self.h = float(spec.get("timestep", md.m.opt.timestep))
        nu = len(md.motors)
        self.effort = per(spec.get("effort"), nu, 1.0)
        dyn = spec.get("dynamics", "hard")
        self.dynamics_weight = None if dyn == "hard" else float(dyn["soft"])
        self.pins = {}
        for p in spec.get("pins", {}).values():
            for k in knots(p["knots"], self.T, 0):
                assert k not in self.pins
                self.pins[k] = [float(x) for x in p["q"]]
        self.q_targets, self.v_targets, self.site_targets = [], [], []
        for t in spec.get("targets", {}).values():
            w = per(t.get("weight"), md.nv, 1.0)
            self.q_targets += [(k, t["q"], w) for k in knots(t["knots"], self.T, 0)]
        for t in spec.get("velocity_targets", {}).values():
            w = per(t.get("weight"), md.nv, 1.0)
            self.v_targets += [(k, t["v"], w) for k in knots(t["knots"], self.T, 1)]
        for s in spec.get("site_targets", {}).values():
            w = float(s.get("weight", 1.0))
            self.site_targets += [(k, s["site"], s["pos"], w) for k in knots(s["knots"], self.T, 0)]
        # Bounds: the model's (ctrlrange, URDF effort), hard; a [bounds] table overrides.
        lo = [mo[2] for mo in md.motors]
        hi = [mo[3] for mo in md.motors]
        self.bounds = (lo, hi, None) if any(math.isfinite(x) for x in lo + hi) else None
        b = spec.get("bounds")
        if b is False:
            self.bounds = None
        elif isinstance(b, dict):
            lo, hi, mode = (self.bounds or ([-math.inf] * nu, [math.inf] * nu, None))
            if "lower" in b:
                lo = per(b["lower"], nu, 0)
            if "upper" in b:
                hi = per(b["upper"], nu, 0)
            if "mode" in b:
                mode = None if b["mode"] == "hard" else float(b["mode"]["soft"])
            self.bounds = (lo, hi, mode)
        if "initial_guess" in spec and spec["initial_guess"] != "linear":
            raise Skip("a given initial_guess")

    def line(self):
        """Problem::initial_trajectory: the straight line between the earliest and latest pins."""
        nq, T = self.model.nq, self.T
        if self.pins:
            k0, k1 = min(self.pins), max(self.pins)
            q0, q1 = self.pins[k0], self.pins[k1]
        else:
            k0, k1, q0 = 0, T, self.model.reference
            q1 = q0
        out = []
        for k in range(T + 1):
            s = min(max((k - k0) / (k1 - k0), 0.0), 1.0) if k1 > k0 else 0.0
            out.append(self.pins.get(k, [q0[i] + s * (q1[i] - q0[i]) for i in range(nq)]))
        return out

    def starts(self):
        out = [("line", self.line())]
        if self.pins and max(self.pins) > min(self.pins) + 1:
            q0 = self.line()[min(self.pins)]
            out.append(("rest", [self.pins.get(k, q0) for k in range(self.T + 1)]))
        return out

    def build(self):
        """The NLP in SX: (x, f, g, lbg, ubg) and the map from x to all knots."""
        md, T, h = self.model, self.T, self.h
        free = [k for k in range(T + 1) if k not in self.pins]
        x = ca.SX.sym("q", len(free) * md.nq)
        Q = []
        for k in range(T + 1):
            if k in self.pins:
                Q.append(ca.DM(self.pins[k]))
            else:
                i = free.index(k)
                Q.append(x[i * md.nq:(i + 1) * md.nq])
        f = 0
        g, lbg, ubg = [], [], []
        for t in range(1, T):
            vt = (Q[t] - Q[t - 1]) / h
            at = (Q[t + 1] - 2 * Q[t] + Q[t - 1]) / h**2
            tau = md.id(Q[t], vt, at)
            for k, (j, gear, _, _) in enumerate(md.motors):
                f += h * self.effort[k] * (tau[j] / gear) ** 2
            for j in md.unactuated:
                if self.dynamics_weight is None:
                    g.append(tau[j])
                    lbg.append(0.0)
                    ubg.append(0.0)
                else:
                    f += self.dynamics_weight * tau[j] ** 2
            if self.bounds:
                lo, hi, mode = self.bounds
                for k, (j, gear, _, _) in enumerate(md.motors):
                    if not (math.isfinite(lo[k]) or math.isfinite(hi[k])):
                        continue
                    u = tau[j] / gear
                    if mode is None:
                        g.append(u)
                        lbg.append(lo[k])
                        ubg.append(hi[k])
                    else:
                        if math.isfinite(hi[k]):
                            f += mode * ca.fmax(u - hi[k], 0) ** 2
                        if math.isfinite(lo[k]):
                            f += mode * ca.fmax(lo[k] - u, 0) ** 2
        for k, target, w in self.q_targets:
            for i in range(md.nq):
                f += w[i] * (Q[k][i] - target[i]) ** 2
        for k, target, w in self.v_targets:
            for i in range(md.nv):
                f += w[i] * ((Q[k][i] - Q[k - 1][i]) / h - target[i]) ** 2
        for k, site, pos, w in self.site_targets:
            p = md.site(site)(Q[k])
            f += w * ca.sumsqr(p - ca.DM(pos))
        g = ca.vertcat(*g) if g else ca.SX(0, 1)
        return x, f, g, lbg, ubg, free

    def solver(self):
        if not hasattr(self, "_solver"):
            x, f, g, lbg, ubg, free = self.build()
            opts = {"ipopt.tol": 1e-8, "ipopt.print_level": 0, "print_time": 0,
                    "ipopt.linear_solver": "mumps"}
            self._solver = ca.nlpsol(self.name, "ipopt", {"x": x, "f": f, "g": g}, opts)
            self._cost = ca.Function("cost", [x], [f, g])
            self._lbg, self._ubg, self._free = lbg, ubg, free
        return self._solver

    def pack(self, traj):
        return [c for k in self._free for c in traj[k]]

    def unpack(self, x):
        x = np.asarray(x).ravel()
        nq = self.model.nq
        return [self.pins[k] if k in self.pins else
                list(x[self._free.index(k) * nq:(self._free.index(k) + 1) * nq])
                for k in range(self.T + 1)]

    def evaluate(self, traj):
        """(cost, max violation) of a trajectory of T+1 knots."""
        self.solver()
        f, g = self._cost(self.pack(traj))
        g = np.asarray(g).ravel()
        lo, hi = np.array(self._lbg), np.array(self._ubg)
        viol = float(np.max(np.maximum(lo - g, 0) + np.maximum(g - hi, 0))) if g.size else 0.0
        return float(f), viol

    def solve(self, start, repeats=3):
        solver = self.solver()
        x0 = self.pack(start)
        times, sol = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            sol = solver(x0=x0, lbg=self._lbg, ubg=self._ubg)
            times.append(time.perf_counter() - t0)
            if times[0] > 1.0:
                break
        st = solver.stats()
        traj = self.unpack(sol["x"])
        cost, viol = self.evaluate(traj)
        return {"status": st["return_status"], "iterations": st["iter_count"], "cost": cost,
                "objective": float(sol["f"]), "violation": viol,
                "seconds": statistics.median(times), "q": traj}


def zoo_files(pattern=None):
    """The zoo files, or those whose name contains one of the comma-separated `pattern`."""
    pats = pattern.split(",") if pattern else None
    return [p for p in sorted(ZOO.glob("*.toml")) if pats is None or any(s in p.stem for s in pats)]


def duration(s):
    return f"{s * 1e3:.1f} ms" if s < 1 else f"{s:.2f} s"


# ---------------------------------------------------------------------------------------------
# Commands.


def check(pattern=None, samples=20, seed=0):
    """RNEA and site positions against `dircol inverse` at random states, per model."""
    rng = random.Random(seed)
    paths = sorted({(p.parent / tomllib.loads(p.read_text())["model"]).resolve()
                    for p in zoo_files(pattern)})
    print("| model | dofs | samples | max abs error τ | max relative error τ | max error site (m) |")
    print("|---|---|---|---|---|---|")
    worst = 0.0
    for path in paths:
        try:
            md = model(path)
        except Skip as e:
            print(f"| {path.name} | | | skipped: {e} | | |")
            continue
        n = md.nv
        states = [([rng.uniform(-math.pi, math.pi) for _ in range(n)],
                   [rng.uniform(-3, 3) for _ in range(n)],
                   [rng.uniform(-10, 10) for _ in range(n)]) for _ in range(samples)]
        ref = dircol_inverse(path, states)["samples"]
        err_abs = err_rel = err_site = 0.0
        for (q, v, a), r in zip(states, ref):
            tau = np.asarray(md.id(q, v, a)).ravel()
            want = np.asarray(r["tau"])
            e = float(np.max(np.abs(tau - want)))
            err_abs = max(err_abs, e)
            err_rel = max(err_rel, e / max(float(np.max(np.abs(want))), 1e-300))
            for name, s in r.get("sites", {}).items():
                if name in md.sites:
                    pos = np.asarray(md.site(name)(q)).ravel()
                    err_site = max(err_site, float(np.max(np.abs(pos - np.asarray(s["pos"])))))
                else:
                    err_site = math.inf
        worst = max(worst, err_rel)
        print(f"| {path.name} | {n} | {samples} | {err_abs:.1e} | {err_rel:.1e} | {err_site:.1e} |")
    print(f"\nworst relative error {worst:.1e}")
    return worst


def solve_all(pattern=None):
    rows = []
    for path in zoo_files(pattern):
        try:
            prob = Problem(path)
        except Skip as e:
            rows.append((path.stem, "", None, str(e)))
            print(f"| {path.stem} | | skipped: {e} | | | | |", flush=True)
            continue
        for start, traj in prob.starts():
            r = prob.solve(traj)
            rows.append((path.stem, start, r, None))
            OPTIMA.mkdir(exist_ok=True)
            (OPTIMA / f"{path.stem}_{start}.json").write_text(json.dumps(r))
            print(f"| {path.stem} | {start} | {r['status']} | {r['iterations']} | {r['cost']:.6f} | "
                  f"{r['violation']:.1e} | {duration(r['seconds'])} |", flush=True)
    return rows


def dircol_trace(toml_path):
    """`DIRCOL_TRACE=1 dircol solve`: the first iteration's (merit, cost), and the final result."""
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / "x.json"
        run = subprocess.run([DIRCOL, "solve", str(toml_path), "--out", str(out)],
                             capture_output=True, text=True, env={**os.environ, "DIRCOL_TRACE": "1"})
        if run.returncode != 0 and not out.exists():
            raise RuntimeError(run.stderr[-2000:])
        first = None
        for line in run.stderr.splitlines():
            m = re.match(r"\s*(?:it|sqp)\s+\d+ (?:merit|phi) (\S+) cost (\S+)", line)
            if m:
                first = (float(m.group(1)), float(m.group(2)))
                break
        result = json.loads(out.read_text())["instances"][0]
    return first, result


def with_guess(prob, traj):
    """The problem file again, model path absolute, with `initial_guess` = traj (under /tmp)."""
    text = prob.path.read_text()
    text = re.sub(r'^model\s*=.*$', f'model = "{(prob.path.parent / prob.spec["model"]).resolve()}"',
                  text, count=1, flags=re.M)
    rows = ", ".join("[" + ", ".join(repr(float(c)) for c in q) + "]" for q in traj)
    # Top-level keys must come before the first table.
    first_table = re.search(r"^\[", text, flags=re.M)
    at = first_table.start() if first_table else len(text)
    text = text[:at] + f"initial_guess = [{rows}]\n\n" + text[at:]
    path = pathlib.Path(tempfile.gettempdir()) / f"zoo_ipopt_{prob.name}.toml"
    path.write_text(text)
    return path


def objective(pattern=None):
    """Both optima in the other solver, and the cost of dircol's straight-line guess."""
    rel = lambda a, b: abs(a - b) / max(abs(b), 1e-300)
    print("| problem | cost at dircol's guess: here / dircol (rel.) | IPOPT's optimum: objective "
          "/ dircol's first cost (rel.), merit | dircol from it: status, it., cost "
          "| dircol's optimum: cost / here (rel.) | IPOPT from it: status, it., objective |")
    print("|---|---|---|---|---|---|")
    for path in zoo_files(pattern):
        try:
            prob = Problem(path)
        except Skip as e:
            print(f"| {path.stem} | skipped: {e} | | | | |")
            continue
        ours, _ = prob.evaluate(prob.line())
        (_, theirs), mine = dircol_trace(path)
        saved = OPTIMA / f"{path.stem}_line.json"
        r = json.loads(saved.read_text()) if saved.exists() else prob.solve(prob.line(), repeats=1)
        (merit, first), result = dircol_trace(with_guess(prob, r["q"]))
        here, _ = prob.evaluate(mine["q"])
        # IPOPT from dircol's point only where dircol converged (else it is no optimum).
        back = (prob.solve(mine["q"], repeats=1) if mine["converged"] else
                {"status": "(dircol not converged)", "iterations": "", "objective": math.nan})
        status = lambda x: "converged" if x["converged"] else "not converged"
        print(f"| {path.stem} | {ours:.10g} / {theirs:.10g} ({rel(ours, theirs):.0e}) | "
              f"{r['objective']:.10g} / {first:.10g} ({rel(r['objective'], first):.0e}), "
              f"{merit:.10g} | {status(result)}, {result['iterations']}, {result['cost']:.8g} | "
              f"{mine['cost']:.10g} / {here:.10g} ({rel(here, mine['cost']):.0e}) | "
              f"{back['status']}, {back['iterations']}, {back['objective']:.8g} |", flush=True)


def table(zoo_output, pattern=None):
    """IPOPT's rows (those `solve` saved under /tmp/zoo_ipopt, else solved now) beside dircol's."""
    dircol = {}
    for line in pathlib.Path(zoo_output).read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        # The bench's rows: problem, start, status, iterations, cost, violation, time (and,
        # since the restart column, "from its answer", not shown here).
        if len(cells) in (7, 8) and cells[0] not in ("problem", "---"):
            dircol[(cells[0], cells[1])] = cells[2:7]
    print("| problem | start | dircol status | it. | cost | violation | time "
          "| IPOPT status | it. | cost | violation | time |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for path in zoo_files(pattern):
        name = path.stem
        try:
            prob = Problem(path)
        except Skip as e:
            for (n, s), d in dircol.items():
                if n == name:
                    print(f"| {name} | {s} | {' | '.join(d)} | skipped: {e} | | | | |")
            continue
        for start, traj in prob.starts():
            saved = OPTIMA / f"{name}_{start}.json"
            r = json.loads(saved.read_text()) if saved.exists() else prob.solve(traj)
            d = dircol.get((name, start), ["?"] * 5)
            print(f"| {name} | {start} | {' | '.join(d)} | {r['status']} | {r['iterations']} | "
                  f"{r['cost']:.6f} | {r['violation']:.1e} | {duration(r['seconds'])} |", flush=True)


def main():
    mode = sys.argv[1] if len(sys.argv) > 1 else "solve"
    if mode == "check":
        worst = check(sys.argv[2] if len(sys.argv) > 2 else None)
        sys.exit(0 if worst < 1e-10 else 1)
    elif mode == "solve":
        print("| problem | start | IPOPT status | iterations | cost | violation | time |")
        print("|---|---|---|---|---|---|---|")
        solve_all(sys.argv[2] if len(sys.argv) > 2 else None)
    elif mode == "objective":
        objective(sys.argv[2] if len(sys.argv) > 2 else None)
    elif mode == "table":
        table(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else None)
    else:
        sys.exit(f"unknown mode {mode!r}: check [NAME], solve [NAME], objective [NAME], "
                 "table ZOO_OUTPUT [NAME]")


if __name__ == "__main__":
    main()
