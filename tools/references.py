"""MuJoCo's reference numbers for tests/real_models.rs: tests/data/reference/<name>.json.

For each model copied into tests/data/mjcf/ (with its licence) and dircol's own test models:
random (q, v, a) samples (unit quaternions) with MuJoCo's mj_inverse (constraints disabled),
mj_fullM, qfrc_bias and mj_jacSite, in the format of the other reference files, plus the
compiled actuators' force laws. Run once after changing a model:

    /work/venv/bin/python tools/references.py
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
    "ant": "tests/data/mjcf/real/gymnasium/ant.xml",
    "quadruped": "tests/data/mjcf/real/dm_control/quadruped.xml",
    "floating_tendons": "tests/data/mjcf/floating_tendons.xml",
    # Read by tests/reference.rs: a free, a ball, a hinge and a slide joint; fluid forces.
    "freeball": "tests/data/freeball.xml",
    "fluid": "tests/data/fluid.xml",
}
SAMPLES = 5


def main():
    for seed, (name, path) in enumerate(MODELS.items()):
        model = mujoco_samples.load(ROOT / path)
        rng = np.random.default_rng(1500 + seed)
        samples = [mujoco_samples.evaluate(model, *mujoco_samples.random_state(model, rng))
                   for _ in range(SAMPLES)]
        reference = {
            "model": path,
            "generator": f"MuJoCo {mujoco.__version__} mj_inverse (constraints disabled), "
                         "mj_fullM, mj_jacSite (tools/references.py)",
            "nq": model.nq,
            "nv": model.nv,
            "nu": model.nu,
            "actuators": mujoco_samples.actuators(model),
            "samples": samples,
        }
        out = ROOT / "tests" / "data" / "reference" / f"{name}.json"
        out.write_text(json.dumps(reference, indent=1) + "\n")
        print(f"{out.relative_to(ROOT)}: {SAMPLES} samples, nq {model.nq}, nv {model.nv}")


if __name__ == "__main__":
    main()
