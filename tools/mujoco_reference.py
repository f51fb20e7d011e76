#!/usr/bin/env python3
"""MuJoCo reference numbers for tests/reference.rs: mj_inverse (constraints disabled), mj_fullM,
qfrc_bias and mj_jacSite at random (q, v, a) samples; quaternions drawn uniformly and normalized.

    /work/venv/bin/python tools/mujoco_reference.py tests/data/freeball.xml tests/data/reference/freeball.json

Needs `pip install mujoco numpy`. Not run in CI: the JSON it writes is committed.
"""
import json
import sys

import mujoco
import numpy as np


def main(path, out, count=6, seed=3):
    m = mujoco.MjModel.from_xml_path(path)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)
    samples = []
    for _ in range(count):
        q = m.qpos0.copy()
        for j in range(m.njnt):
            a, kind = m.jnt_qposadr[j], m.jnt_type[j]
            if kind == mujoco.mjtJoint.mjJNT_FREE:
                q[a:a + 3] = rng.normal(size=3)
                r = rng.normal(size=4)
                q[a + 3:a + 7] = r / np.linalg.norm(r)
            elif kind == mujoco.mjtJoint.mjJNT_BALL:
                r = rng.normal(size=4)
                q[a:a + 4] = r / np.linalg.norm(r)
            else:
                q[a] = rng.uniform(-1.5, 1.5)
        v, acc = rng.normal(size=m.nv), rng.normal(size=m.nv)
        d.qpos[:], d.qvel[:], d.qacc[:] = q, v, acc
        mujoco.mj_inverse(m, d)
        mass = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, mass)
        sites = {}
        for s in range(m.nsite):
            jacp = np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, jacp, None, s)
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, s)
            sites[name] = {"pos": d.site_xpos[s].tolist(), "jacp": jacp.tolist()}
        samples.append({
            "q": q.tolist(), "v": v.tolist(), "a": acc.tolist(),
            "tau": d.qfrc_inverse.tolist(), "bias": d.qfrc_bias.tolist(),
            "mass_matrix": mass.tolist(), "sites": sites,
        })
    reference = {
        "model": path.split("/")[-1],
        "generator": f"MuJoCo {mujoco.__version__} mj_inverse, mj_fullM, mj_jacSite",
        "nq": m.nq, "nv": m.nv, "nu": m.nu, "samples": samples,
    }
    with open(out, "w") as f:
        json.dump(reference, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
