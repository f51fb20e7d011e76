"""Which gymnasium and dm_control MJCF models dircol loads, and whether it agrees with MuJoCo.

For each of the 33 files: load it in MuJoCo, draw random (q, v, a) (unit quaternions), run the
release `dircol inverse` on them and compare tau, the mass matrix and the site Jacobians with
MuJoCo's mj_inverse (constraints disabled), mj_fullM and mj_jacSite. Prints a Markdown table.

    cargo build --release && /work/venv/bin/python tools/coverage.py
"""

import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import mujoco_samples  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
BINARY = ROOT / "target" / "release" / "dircol"
SAMPLES = 5
TOLERANCE = 1e-9


def model_files():
    # The packages' directories, without importing them (their imports need more packages).
    import importlib.util
    site = pathlib.Path(importlib.util.find_spec("mujoco").origin).parent.parent
    gym = site / "gymnasium" / "envs" / "mujoco" / "assets"
    suite = site / "dm_control" / "suite"
    return [("gymnasium", p) for p in sorted(gym.glob("*.xml"))] + \
        [("dm_control", p) for p in sorted(suite.glob("*.xml"))]


def relative_error(got, want):
    got, want = np.asarray(got, float), np.asarray(want, float)
    if got.shape != want.shape:
        return float("inf")
    if got.size == 0:
        return 0.0
    scale = max(1.0, float(np.abs(want).max()))
    return float(np.abs(got - want).max()) / scale


def check(path, rng):
    model = mujoco_samples.load(path)
    wanted = [mujoco_samples.evaluate(model, *mujoco_samples.random_state(model, rng))
              for _ in range(SAMPLES)]
    with tempfile.TemporaryDirectory() as tmp:
        samples = pathlib.Path(tmp) / "samples.json"
        samples.write_text(json.dumps(
            {"samples": [{k: w[k] for k in ("q", "v", "a")} for w in wanted]}))
        run = subprocess.run([str(BINARY), "inverse", "--model", str(path), "--input",
                              str(samples)], capture_output=True, text=True)
    if run.returncode != 0:
        reason = run.stderr.strip().splitlines()[-1] if run.stderr.strip() else "failed"
        return {"loads": False, "reason": reason.replace(str(path.parent) + "/", "")}
    got = json.loads(run.stdout)["samples"]
    errors = {"tau": 0.0, "M": 0.0, "jac": 0.0}
    for g, w in zip(got, wanted):
        errors["tau"] = max(errors["tau"], relative_error(g["tau"], w["tau"]))
        errors["M"] = max(errors["M"], relative_error(g["mass_matrix"] or [],
                                                      w["mass_matrix"] or []))
        for name, site in w["sites"].items():
            mine = g["sites"].get(name)
            err = float("inf") if mine is None else relative_error(mine["jacp"], site["jacp"])
            errors["jac"] = max(errors["jac"], err)
    return {"loads": True, "nq": model.nq, "nv": model.nv, **errors}


def main():
    rng = np.random.default_rng(15)
    rows, agree = [], 0
    files = model_files()
    for origin, path in files:
        result = check(path, rng)
        name = f"{origin}/{path.name}"
        if not result["loads"]:
            rows.append(f"| {name} | no | | | | {result['reason']} |")
            continue
        ok = max(result["tau"], result["M"], result["jac"]) <= TOLERANCE
        agree += ok
        reason = "" if ok else "disagrees with MuJoCo"
        rows.append(f"| {name} | yes (nq {result['nq']}, nv {result['nv']}) | "
                    f"{result['tau']:.1e} | {result['M']:.1e} | {result['jac']:.1e} | {reason} |")
    print(f"{agree} of {len(files)} models load and agree with MuJoCo to {TOLERANCE:g} "
          f"({SAMPLES} random samples each; errors relative to max(1, max |MuJoCo|)).\n")
    print("| model | loads | τ error | M error | site Jacobian error | reason |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
