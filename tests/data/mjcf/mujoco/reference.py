# Compile the random_*.xml models beside this file with MuJoCo and write what it makes of them
# to reference.json, in dircol's terms (tests/mjcf.rs compares the loader against it):
# bodies without the world, inertia as the full 3x3 matrix about the centre of mass in the
# body frame (R(iquat) diag(inertia) R^T, row-major), joint limits only when limited, and the
# option flags applied (gravity, spring, damper, limit and constraint disabled -> zero/none).
# Usage: pip install mujoco; python3 reference.py   (reference.json was made with MuJoCo 4.0.1)
import glob, json, os
import mujoco
import numpy as np

here = os.path.dirname(os.path.abspath(__file__))

def full_inertia(m, k):
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, m.body_iquat[k])
    r = r.reshape(3, 3)
    return (r @ np.diag(m.body_inertia[k]) @ r.T).flatten().tolist()

def reference(path):
    m = mujoco.MjModel.from_xml_path(path)
    off, bit = m.opt.disableflags, mujoco.mjtDisableBit
    limits = not off & (bit.mjDSBL_LIMIT | bit.mjDSBL_CONSTRAINT)
    bodies = [{
        "parent": int(m.body_parentid[k]) - 1 if m.body_parentid[k] > 0 else None,
        "pos": m.body_pos[k].tolist(), "quat": m.body_quat[k].tolist(),
        "mass": float(m.body_mass[k]), "com": m.body_ipos[k].tolist(), "inertia": full_inertia(m, k),
    } for k in range(1, m.nbody)]
    joints = [{
        "slide": bool(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE), "body": int(m.jnt_bodyid[j]) - 1,
        "axis": m.jnt_axis[j].tolist(), "pos": m.jnt_pos[j].tolist(),
        "ref": float(m.qpos0[m.jnt_qposadr[j]]), "springref": float(m.qpos_spring[m.jnt_qposadr[j]]),
        "armature": float(m.dof_armature[m.jnt_dofadr[j]]),
        "damping": 0.0 if off & bit.mjDSBL_DAMPER else float(m.dof_damping[m.jnt_dofadr[j]]),
        "stiffness": 0.0 if off & bit.mjDSBL_SPRING else float(m.jnt_stiffness[j]),
        "range": m.jnt_range[j].tolist() if m.jnt_limited[j] and limits else None,
    } for j in range(m.njnt)]
    sites = [{
        "body": int(m.site_bodyid[s]) - 1 if m.site_bodyid[s] > 0 else None,
        "pos": m.site_pos[s].tolist(), "quat": m.site_quat[s].tolist(),
    } for s in range(m.nsite)]
    actuators = [{
        "joint": int(m.actuator_trnid[a, 0]), "gear": float(m.actuator_gear[a, 0]),
        "ctrlrange": m.actuator_ctrlrange[a].tolist() if m.actuator_ctrllimited[a] else None,
    } for a in range(m.nu)]
    gravity = [0.0] * 3 if off & bit.mjDSBL_GRAVITY else m.opt.gravity.tolist()
    return {"file": os.path.basename(path), "timestep": float(m.opt.timestep), "gravity": gravity,
            "bodies": bodies, "joints": joints, "sites": sites, "actuators": actuators}

models = [reference(p) for p in sorted(glob.glob(os.path.join(here, "random_*.xml")))]
with open(os.path.join(here, "reference.json"), "w") as f:
    lines = ",\n".join(json.dumps(m) for m in models)
    f.write(f'{{"mujoco": "{mujoco.__version__}", "models": [\n{lines}\n]}}\n')
