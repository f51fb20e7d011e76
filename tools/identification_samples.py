"""MuJoCo's inverse dynamics as identification data for tests/identify.rs and `dircol identify`:
tests/data/identify/<name>.json, each {"model", "generator", "samples": [...], "fresh": [...]}
with per sample q, v, a (random, unit quaternions) and tau = mj_inverse's qfrc_inverse
(constraints disabled). `samples` are fitted, `fresh` are held out. Run once after changing a
model:

    /work/venv/bin/python tools/identification_samples.py
"""

import json
import pathlib
import sys

import mujoco
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import mujoco_samples  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
MODELS = {
    "arm7": "tests/data/arm7.xml",
    "freeball": "tests/data/freeball.xml",
    "quadruped": "tests/data/mjcf/real/dm_control/quadruped.xml",
}
FITTED, FRESH = 60, 20


def sample(model, rng):
    q, v, a = mujoco_samples.random_state(model, rng)
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.qacc[:] = q, v, a
    mujoco.mj_inverse(model, data)
    return {"q": q.tolist(), "v": v.tolist(), "a": a.tolist(),
            "tau": data.qfrc_inverse.tolist()}


def main():
    for seed, (name, path) in enumerate(MODELS.items()):
        model = mujoco_samples.load(ROOT / path)
        rng = np.random.default_rng(2600 + seed)
        out = {
            "model": path,
            "generator": f"MuJoCo {mujoco.__version__} mj_inverse, constraints disabled "
                         "(tools/identification_samples.py)",
            "samples": [sample(model, rng) for _ in range(FITTED)],
            "fresh": [sample(model, rng) for _ in range(FRESH)],
        }
        target = ROOT / "tests" / "data" / "identify" / f"{name}.json"
        target.write_text(json.dumps(out) + "\n")
        print(f"{target.relative_to(ROOT)}: {FITTED} + {FRESH} samples, nv {model.nv}")


if __name__ == "__main__":
    main()
