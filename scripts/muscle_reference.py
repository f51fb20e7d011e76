#!/usr/bin/env python3
"""Record MuJoCo's muscle forces for dircol's tests (tests/muscles.rs).

For tests/data/muscles.xml: per actuator MuJoCo's compiled constants (lengthrange, acc0), and
for seeded samples of (qpos, qvel, ctrl, act) what mj_forward computes: actuator_length,
actuator_velocity, actuator_force, qfrc_actuator and act_dot. For
tests/data/muscles_simulated.xml only the length ranges MuJoCo finds by simulation.

    pip install mujoco numpy
    python3 scripts/muscle_reference.py     # writes tests/data/reference/muscles.json
"""
import json
import pathlib

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"


def constants(m):
    return [
        {
            "name": m.actuator(i).name,
            "lengthrange": m.actuator_lengthrange[i].tolist(),
            "acc0": float(m.actuator_acc0[i]),
        }
        for i in range(m.nu)
    ]


def main():
    m = mujoco.MjModel.from_xml_path(str(DATA / "muscles.xml"))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(7)
    # act holds one value per stateful actuator, in actuator order.
    stateful = [i for i in range(m.nu) if m.actuator_dyntype[i] != mujoco.mjtDyn.mjDYN_NONE]
    samples = []
    for _ in range(200):
        # Beyond the joint limits too, so every branch of the length curves is reached, and
        # speeds of up to a few vmax optimal lengths per second either way.
        d.qpos[:] = rng.uniform(-3.0, 4.0, m.nq)
        d.qvel[:] = rng.uniform(-1.0, 1.0, m.nv) * rng.choice([0.1, 1.0, 10.0, 60.0])
        d.ctrl[:] = rng.uniform(-0.2, 1.2, m.nu)
        d.act[:] = rng.uniform(0.0, 1.0, m.na)
        mujoco.mj_forward(m, d)
        inputs = d.ctrl.copy()
        for a, i in enumerate(stateful):
            inputs[i] = d.act[a]
        act_dot = np.zeros(m.nu)
        for a, i in enumerate(stateful):
            act_dot[i] = d.act_dot[a]
        samples.append(
            {
                "q": d.qpos.tolist(),
                "v": d.qvel.tolist(),
                "ctrl": d.ctrl.tolist(),
                "inputs": inputs.tolist(),
                "length": d.actuator_length.tolist(),
                "velocity": d.actuator_velocity.tolist(),
                "force": d.actuator_force.tolist(),
                "qfrc_actuator": d.qfrc_actuator.tolist(),
                "act_dot": act_dot.tolist(),
            }
        )
    simulated = mujoco.MjModel.from_xml_path(str(DATA / "muscles_simulated.xml"))
    out = {
        "mujoco": mujoco.__version__,
        "model": "tests/data/muscles.xml",
        "actuators": constants(m),
        "samples": samples,
        "simulated_lengthranges": constants(simulated),
    }
    path = DATA / "reference" / "muscles.json"
    path.write_text(json.dumps(out) + "\n")
    print(f"wrote {path.relative_to(ROOT)}: {len(samples)} samples, MuJoCo {mujoco.__version__}")


if __name__ == "__main__":
    main()
