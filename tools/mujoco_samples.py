"""MuJoCo's numbers for dircol's checks: mj_inverse (constraints disabled), mj_fullM, mj_jacSite.

Shared by tools/coverage.py and tools/references.py (run with a Python that has `mujoco`, e.g.
/work/venv/bin/python; CI has none and reads the JSON these write).
"""

import numpy as np
import mujoco


def load(path):
    """The compiled model, constraints disabled (as dircol's smooth inverse dynamics)."""
    model = mujoco.MjModel.from_xml_path(str(path))
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return model


def random_state(model, rng):
    """Random q (MuJoCo's qpos layout, unit quaternions), v and a."""
    q = model.qpos0.copy()
    for j in range(model.njnt):
        adr, kind = model.jnt_qposadr[j], model.jnt_type[j]
        if kind == mujoco.mjtJoint.mjJNT_FREE:
            q[adr:adr + 3] = rng.uniform(-1, 1, 3)
            quat = rng.normal(size=4)
            q[adr + 3:adr + 7] = quat / np.linalg.norm(quat)
        elif kind == mujoco.mjtJoint.mjJNT_BALL:
            quat = rng.normal(size=4)
            q[adr:adr + 4] = quat / np.linalg.norm(quat)
        else:
            q[adr] = rng.uniform(-1.5, 1.5)
    v = rng.uniform(-2, 2, model.nv)
    a = rng.uniform(-2, 2, model.nv)
    return q, v, a


def evaluate(model, q, v, a):
    """tau, bias, M (nv × nv) and per site (pos, jacp 3 × nv), as dircol inverse writes them."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.qacc[:] = q, v, a
    mujoco.mj_inverse(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    sites = {}
    for s in range(model.nsite):
        jacp = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, None, s)
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, s)
        sites[name] = {"pos": data.site_xpos[s].tolist(), "jacp": jacp.tolist()}
    return {
        "q": q.tolist(),
        "v": v.tolist(),
        "a": a.tolist(),
        "tau": data.qfrc_inverse.tolist(),
        "mass_matrix": mass.tolist(),
        "bias": data.qfrc_bias.tolist(),
        "sites": sites,
    }


def actuators(model):
    """The compiled actuators' force laws (gain, bias, dynamics), to check the loader's."""
    names = {0: "none", 1: "integrator", 2: "filter", 3: "filterexact"}
    out = []
    for k in range(model.nu):
        out.append({
            "name": mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, k),
            "gear": float(model.actuator_gear[k, 0]),
            "gain": float(model.actuator_gainprm[k, 0]),
            "bias": [float(x) for x in model.actuator_biasprm[k, :3]]
            if model.actuator_biastype[k] == 1 else [0.0, 0.0, 0.0],
            "dyntype": names.get(int(model.actuator_dyntype[k]), "other"),
            "timeconst": float(model.actuator_dynprm[k, 0]),
            "ctrlrange": model.actuator_ctrlrange[k].tolist()
            if model.actuator_ctrllimited[k] else None,
        })
    return out
