"""dircol.robust against `dircol robust --out`: the same RESULT.json, the same errors."""

import json
import math
import pathlib
import tomllib

import numpy as np
import pytest

import dircol
from test_dircol import ROOT, cli, needs_cli

ROBUST = ROOT / "examples" / "cartpole_robust.toml"
SMALL = {"train_samples": 4, "eval_samples": 20, "seed": 3}


def plain(value):
    """`value` with numpy arrays as lists and NaN as None (JSON's null), for comparison."""
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [plain(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def without_timing(result):
    result = plain(result)
    del result["robust"]["wall_seconds"]
    return result


@needs_cli
def test_robust_matches_cli(tmp_path):
    out = tmp_path / "r.json"
    status, stderr = cli(
        "robust", str(ROBUST), "--train-samples", "4", "--eval-samples", "20", "--seed", "3", "--out", str(out)
    )
    assert status == 0, stderr
    result = dircol.robust(ROBUST, **SMALL)
    assert isinstance(result["nominal"]["q"], np.ndarray)
    assert result["robust"]["q_samples"].shape == (4, 101, 2)
    assert without_timing(result) == without_timing(json.loads(out.read_text()))


def test_robust_dict_equals_file():
    problem = tomllib.loads(ROBUST.read_text())
    problem["model"] = str(ROOT / "models" / "cartpole.xml")
    assert without_timing(dircol.robust(problem, **SMALL)) == without_timing(dircol.robust(str(ROBUST), **SMALL))


@needs_cli
def test_robust_errors_are_the_cli_messages(tmp_path):
    with pytest.raises(ValueError, match="train_samples: must be between 1 and 4096, got 0"):
        dircol.robust(ROBUST, train_samples=0)
    bad = tmp_path / "bad.toml"
    bad.write_text(ROBUST.read_text().replace("[robust]", "[robust]\nbootstrap = 3", 1).replace(
        '"../models/cartpole.xml"', json.dumps(str(ROOT / "models" / "cartpole.xml"))))
    status, stderr = cli("robust", str(bad))
    assert status != 0
    with pytest.raises(ValueError) as raised:
        dircol.robust(bad)
    assert str(raised.value) in stderr
    assert "robust.bootstrap" in str(raised.value)
    with pytest.raises(ValueError, match="no \\[robust\\] table"):
        dircol.robust(ROOT / "examples" / "cartpole_swingup.toml")
