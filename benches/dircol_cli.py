"""The dircol binary for the peer benchmarks (`zoo_ipopt.py`, `crocoddyl_arm7.py`).

`DIRCOL` (environment) names the binary, default target/release/dircol.
"""
import json
import os
import pathlib
import subprocess
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
DIRCOL = os.environ.get("DIRCOL", str(ROOT / "target" / "release" / "dircol"))


def dircol_inverse(model_path, samples):
    """`dircol inverse` on [(q, v, a), ...]: the parsed JSON."""
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump({"samples": [{"q": list(q), "v": list(v), "a": list(a)} for q, v, a in samples]}, f)
        name = f.name
    try:
        out = subprocess.run([DIRCOL, "inverse", "--model", str(model_path), "--input", name],
                             capture_output=True, text=True, check=True).stdout
    finally:
        os.unlink(name)
    return json.loads(out)
