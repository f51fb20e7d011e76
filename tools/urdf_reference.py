"""Reference inverse dynamics and mass matrices of a URDF with a floating base, from MuJoCo.

    /work/venv/bin/python tools/urdf_reference.py tests/data/urdf/solo12.urdf \
        > tests/data/reference/solo12_free.json

MuJoCo reads the URDF itself (visuals and collisions dropped first: their meshes are not
shipped, and they carry no mass here); a free joint is added to the root link as dircol's
`root = "free"` does. Then for seeded random (q, v, a): qfrc_inverse of mj_inverse with
constraints disabled (joint limits and frictionloss are constraints in MuJoCo, and not part of
dircol's smooth inverse dynamics) and mj_fullM. Joint names come in MuJoCo's qpos order, so the
test can map them onto dircol's.
"""

import json
import re
import sys

import mujoco
import numpy as np


def main(path, samples=8, seed=15):
    text = open(path).read()
    text = re.sub(r"<visual>.*?</visual>|<collision>.*?</collision>", "", text, flags=re.S)
    spec = mujoco.MjSpec.from_string(text)
    root = spec.worldbody.first_body()
    root.add_freejoint().name = "root_joint"
    model = spec.compile()
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    out = {
        "generator": f"tools/urdf_reference.py, MuJoCo {mujoco.__version__}",
        "model": path.split("/")[-1],
        "nq": int(model.nq),
        "nv": int(model.nv),
        "joints": [model.joint(j).name for j in range(model.njnt)],
        "samples": [],
    }
    for _ in range(samples):
        q = rng.uniform(-1.0, 1.0, model.nq)
        q[3:7] /= np.linalg.norm(q[3:7])
        v = rng.uniform(-2.0, 2.0, model.nv)
        a = rng.uniform(-5.0, 5.0, model.nv)
        data.qpos[:], data.qvel[:], data.qacc[:] = q, v, a
        mujoco.mj_inverse(model, data)
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, full)
        out["samples"].append(
            {
                "q": q.tolist(),
                "v": v.tolist(),
                "a": a.tolist(),
                "tau": data.qfrc_inverse.tolist(),
                "mass_matrix": full.tolist(),
            }
        )
    json.dump(out, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main(sys.argv[1])
