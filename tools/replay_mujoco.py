#!/usr/bin/env python3
"""Replays a dircol plan in MuJoCo: from the plan's q_0 and v_1 = (q_1 ⊖ q_0)/h, steps MuJoCo's
Euler integrator with the plan's controls u_1..u_{T-1} (ctrl = u_t at step t) and reports how far
the simulated configurations drift from the plan (max over knots of |q ⊖ q_plan| per joint kind).

    /work/venv/bin/python tools/replay_mujoco.py models/cat.xml RESULT.json

Needs `pip install mujoco numpy`. Not run in CI.
"""
import json
import sys

import mujoco
import numpy as np


def main(model_path, result_path, instance=0):
    m = mujoco.MjModel.from_xml_path(model_path)
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    result = json.load(open(result_path))
    plan = result["instances"][instance]
    q = np.array(plan["q"])
    u = np.array(plan["u"])
    h = plan["timestep"]
    m.opt.timestep = h
    d = mujoco.MjData(m)
    d.qpos[:] = q[1]
    mujoco.mj_differentiatePos(m, d.qvel, h, q[0], q[1])
    worst = 0.0
    for t in range(1, len(q) - 1):
        d.ctrl[:] = u[t - 1]
        mujoco.mj_step(m, d)
        gap = np.zeros(m.nv)
        mujoco.mj_differentiatePos(m, gap, 1.0, q[t + 1], d.qpos)
        worst = max(worst, float(np.abs(gap).max()))
    print(json.dumps({"model": model_path, "knots": len(q), "max_tangent_gap": worst,
                      "mujoco": mujoco.__version__}))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
