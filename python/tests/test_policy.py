"""dircol.policy.eval against `dircol policy eval --out`: the same RESULT.json, the same errors."""

import json
import math
import tomllib

import numpy as np
import pytest

import dircol
from test_dircol import ROOT, cli, needs_cli

PROBLEM = ROOT / "examples" / "cartpole_policy.toml"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A small policy trained by the command line (a few trajectories, one alternation)."""
    path = tmp_path_factory.mktemp("policy") / "cartpole.policy"
    status, stderr = cli(
        "policy", "train", str(PROBLEM), "--out", str(path), "--trajectories", "8", "--iterations", "1", "--epochs", "2"
    )
    assert status == 0, stderr
    return path


def plain(result):
    """`dircol.policy.eval`'s dict as RESULT.json reads (lists; NaN as JSON's null)."""
    out = dict(result)
    out["successes"] = result["successes"].tolist()
    out["costs"] = [None if math.isnan(c) else c for c in result["costs"].tolist()]
    q, v = result["initial_states"]["q"], result["initial_states"]["v"]
    out["initial_states"] = [{"q": a.tolist(), "v": b.tolist()} for a, b in zip(q, v)]
    return out


@needs_cli
def test_policy_eval_matches_cli(trained, tmp_path):
    out = tmp_path / "eval.json"
    status, stderr = cli("policy", "eval", str(trained), str(PROBLEM), "--initial-states", "24", "--seed", "5", "--out", str(out))
    assert status == 0, stderr
    result = dircol.policy.eval(trained, PROBLEM, initial_states=24, seed=5)
    assert result["initial_states"]["q"].shape == (24, 2) and result["costs"].shape == (24,)
    assert plain(result) == json.loads(out.read_text())


@needs_cli
def test_policy_eval_dict_equals_file(trained):
    problem = tomllib.loads(PROBLEM.read_text())
    problem["model"] = str(ROOT / "models" / "cartpole.xml")
    a = dircol.policy.eval(trained, problem, initial_states=8)
    b = dircol.policy.eval(trained, str(PROBLEM), initial_states=8)
    assert plain(a) == plain(b)


@needs_cli
def test_policy_eval_errors_are_the_cli_messages(trained, tmp_path):
    with pytest.raises(ValueError, match="initial_states: must be between 1 and 10000, got 0"):
        dircol.policy.eval(trained, PROBLEM, initial_states=0)
    status, stderr = cli("policy", "eval", str(tmp_path / "none.policy"), str(PROBLEM))
    assert status != 0
    with pytest.raises(ValueError) as raised:
        dircol.policy.eval(tmp_path / "none.policy", PROBLEM)
    assert str(raised.value) in stderr
    with pytest.raises(ValueError, match="policy"):
        dircol.policy.eval(trained, ROOT / "examples" / "cartpole_swingup.toml")
