"""The elbow moved by its muscles (examples/elbow_muscles.toml, issue 21) against MuJoCo: at
every knot MuJoCo's muscle forces for dircol's activations are dircol's forces, and they
explain MuJoCo's inverse dynamics of the planned motion; replayed open loop in MuJoCo with
those activations, the elbow follows the plan."""

import json

import mujoco
import numpy as np

from test_dircol import ROOT, cli, needs_cli


@needs_cli
def test_mujoco_reproduces_the_muscle_plan(tmp_path):
    out = tmp_path / "elbow.json"
    status, stderr = cli("solve", str(ROOT / "examples" / "elbow_muscles.toml"), "--out", str(out))
    assert status == 0, stderr
    run = json.loads(out.read_text())["instances"][0]
    assert run["converged"], run.get("message")
    model = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "elbow_muscles.xml"))
    # The plan's contacts and joint limits are not in the smooth dynamics.
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    data = mujoco.MjData(model)
    h = run["timestep"]
    q = np.array(run["q"])
    muscles = run["muscles"]["actuators"]
    names = [model.actuator(i).name for i in range(model.nu)]
    act = np.array([muscles[n]["activation"] for n in names]).T  # knots 1..T-1
    force = np.array([muscles[n]["force"] for n in names]).T
    worst_force, worst_torque = 0.0, 0.0
    for t in range(1, len(q) - 1):
        data.qpos[:] = q[t]
        data.qvel[:] = (q[t] - q[t - 1]) / h
        data.qacc[:] = (q[t + 1] - 2 * q[t] + q[t - 1]) / h**2
        data.act[:] = act[t - 1]
        mujoco.mj_inverse(model, data)
        needed = data.qfrc_inverse.copy()
        mujoco.mj_fwdActuation(model, data)
        worst_force = max(worst_force, np.abs(data.actuator_force - force[t - 1]).max())
        worst_torque = max(worst_torque, np.abs(data.qfrc_actuator - needed).max())
    assert worst_force <= 1e-9, f"MuJoCo's muscle forces differ by {worst_force:.1e} N"
    # dircol reports what the muscles leave unexplained; MuJoCo must agree with it.
    reported = run["muscles"]["max_unexplained"]
    assert worst_torque <= reported + 1e-9, (worst_torque, reported)
    assert worst_torque <= 1e-3, f"the muscles leave {worst_torque:.1e} N·m unexplained"

    # Open loop: MuJoCo's Euler step with dircol's activations set at every step. Euler in
    # MuJoCo integrates joint damping implicitly unless eulerdamp is off; dircol's collocation
    # is the explicit step v_{t+1} = v_t + h a_t, q_{t+1} = q_t + h v_{t+1}.
    model.opt.timestep = h
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    mujoco.mj_resetData(model, data)
    data.qpos[:] = q[1]
    data.qvel[:] = (q[1] - q[0]) / h
    drift = 0.0
    for t in range(1, len(q) - 1):
        data.act[:] = act[t - 1]
        data.ctrl[:] = act[t - 1]
        mujoco.mj_step(model, data)
        drift = max(drift, abs(data.qpos[0] - q[t + 1][0]))
    assert drift <= 1e-3, f"the open-loop replay leaves the plan by {drift:.1e} rad"
