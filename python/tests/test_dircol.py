"""The Python package against the `dircol` command line: the same numbers, the same errors.

The command line is the binary `cargo build --release` leaves in target/release (or the one
$DIRCOL_CLI names); the tests that need it are skipped without it.
"""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import dircol

ROOT = pathlib.Path(__file__).resolve().parents[2]
CLI = pathlib.Path(os.environ.get("DIRCOL_CLI", ROOT / "target" / "release" / "dircol"))
CARTPOLE = ROOT / "examples" / "cartpole_swingup.toml"
BATCH = ROOT / "examples" / "cartpole_swingup_batch.toml"
ARM7 = ROOT / "models" / "arm7.xml"
ARM7_SAMPLES = ROOT / "tests" / "data" / "reference" / "arm7.json"

needs_cli = pytest.mark.skipif(not CLI.exists(), reason=f"no dircol binary at {CLI}")


def cli(*args):
    """Runs the command line; returns (exit status, stderr)."""
    run = subprocess.run([str(CLI), *args], capture_output=True, text=True, timeout=300)
    return run.returncode, run.stderr


def cli_solve(problem, tmp_path):
    status, stderr = cli("solve", str(problem), "--backend", "cpu", "--out", str(tmp_path / "r.json"))
    assert status == 0, stderr
    return json.loads((tmp_path / "r.json").read_text())["instances"]


def small_batch(tmp_path, count=96):
    """The cart-pole batch example with fewer instances (same seed), as a file."""
    text = BATCH.read_text().replace("count = 1024", f"count = {count}")
    text = text.replace('"../models/cartpole.xml"', json.dumps(str(ROOT / "models" / "cartpole.xml")))
    path = tmp_path / "batch.toml"
    path.write_text(text)
    return path


def assert_same_results(results, expected):
    """Two lists of result dicts are equal bitwise (trajectories and figures)."""
    assert len(results) == len(expected)
    for a, b in zip(results, expected):
        for key in ("q", "u", "tau"):
            assert np.array_equal(a[key], b[key]), key
        for key in ("cost", "constraint_violation", "iterations", "status", "converged"):
            assert a[key] == b[key], key


def assert_same(result, reference):
    """A result dict equals RESULT.json's instance bitwise (JSON's null is NaN here)."""
    for key in ("q", "u", "tau"):
        expected = np.array(reference[key], dtype=float).reshape(result[key].shape)
        assert np.array_equal(result[key], expected), key
    for key in ("cost", "constraint_violation"):
        expected = np.nan if reference[key] is None else reference[key]
        assert result[key] == expected or (np.isnan(result[key]) and np.isnan(expected)), key
    for key in ("iterations", "converged", "status", "timestep", "dofs", "message"):
        assert result.get(key) == reference.get(key), key


@needs_cli
def test_cartpole_solve_matches_cli(tmp_path):
    [result] = dircol.solve(CARTPOLE)
    [reference] = cli_solve(CARTPOLE, tmp_path)
    assert result["q"].shape == (101, 2) and result["u"].shape == (99, 1)
    assert result["converged"] and result["status"] == "converged"
    assert_same(result, reference)


@needs_cli
def test_batch_matches_cli_and_threads_do_not_change_it(tmp_path):
    problem = small_batch(tmp_path)
    results = dircol.solve(str(problem))
    references = cli_solve(problem, tmp_path)
    assert len(results) == len(references) == 96
    for result, reference in zip(results, references):
        assert_same(result, reference)
    for result, again in zip(results, dircol.solve(problem, threads=1)):
        assert np.array_equal(result["q"], again["q"]) and result["cost"] == again["cost"]


def test_dict_equals_file(tmp_path):
    problem = {
        "model": str(ROOT / "models" / "cartpole.xml"),
        "horizon": 100,
        "timestep": 0.02,
        "dynamics": "hard",
        "effort": 1.0,
        "initial_guess": "linear",
        "bounds": False,
        "pins": {
            "start": {"knots": [0, 1], "q": [0.0, 0.0]},
            "goal": {"knots": [-2, -1], "q": np.array([0.0, np.pi])},
        },
        "batch": {"count": 96, "seed": 1, "uniform": {"pins.goal.q[0]": [-1.0, 1.0]}},
    }
    from_dict = dircol.solve(problem)
    from_file = dircol.solve(small_batch(tmp_path))
    assert len(from_dict) == len(from_file) == 96
    for a, b in zip(from_dict, from_file):
        assert np.array_equal(a["q"], b["q"]) and a["cost"] == b["cost"]


def test_dict_model_resolves_against_cwd(monkeypatch):
    monkeypatch.chdir(ROOT / "models")
    problem = {"model": "cartpole.xml", "horizon": 20, "pins": {"a": {"knots": [0], "q": [0.0, 0.0]}}}
    [result] = dircol.solve(problem)
    assert result["q"].shape == (21, 2)


@needs_cli
def test_bad_problem_file_raises_the_cli_message(tmp_path):
    text = CARTPOLE.read_text().replace("horizon = 100", 'horizon = "long"')
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as raised:
        dircol.solve(path)
    message = str(raised.value)
    # file:line:column: field: message, the field's value on line 7 from column 11.
    assert message.startswith(f"{path}:7:11: horizon: "), message
    status, stderr = cli("solve", str(path))
    assert status != 0 and message in stderr


def test_bad_dict_names_the_field():
    problem = {"model": str(ROOT / "models" / "cartpole.xml"), "horizon": 20, "timestep": -0.1}
    with pytest.raises(ValueError, match="timestep"):
        dircol.solve(problem)
    with pytest.raises(ValueError, match="horizonn"):
        dircol.solve({"model": str(ROOT / "models" / "cartpole.xml"), "horizonn": 20})
    with pytest.raises(ValueError, match="backend"):
        dircol.solve(CARTPOLE, backend="tpu")
    with pytest.raises(ValueError, match="threads"):
        dircol.solve(CARTPOLE, threads=0)


@needs_cli
def test_arm7_inverse_matches_cli(tmp_path):
    status, stderr = cli("inverse", "--model", str(ARM7), "--input", str(ARM7_SAMPLES), "--out", str(tmp_path / "inv.json"))
    assert status == 0, stderr
    reference = json.loads((tmp_path / "inv.json").read_text())["samples"]
    q = np.array([s["q"] for s in reference])
    v = np.array([s["v"] for s in reference])
    a = np.array([s["a"] for s in reference])
    out = dircol.inverse(ARM7, q, v, a)
    n, nv = q.shape
    assert out["mass_matrix"].shape == (n, nv, nv)
    for key in ("tau", "mass_matrix", "bias"):
        assert np.array_equal(out[key], np.array([s[key] for s in reference])), key
    for name, site in out["sites"].items():
        assert site["jacp"].shape == (n, 3, nv)
        for key in ("pos", "jacp"):
            assert np.array_equal(site[key], np.array([s["sites"][name][key] for s in reference])), key


def test_inverse_checks_its_inputs():
    q = np.zeros((3, 7))
    with pytest.raises(ValueError, match="v has shape"):
        dircol.inverse(ARM7, q, np.zeros((3, 6)), np.zeros((3, 7)))
    with pytest.raises(ValueError, match="a has 2 samples"):
        dircol.inverse(ARM7, q, np.zeros((3, 7)), np.zeros((2, 7)))
    bad = q.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"q\[1\]\[2\] must be a finite number"):
        dircol.inverse(ARM7, bad, q, q)
    with pytest.raises(ValueError, match="nothing.xml"):
        dircol.inverse(ROOT / "nothing.xml", q, q, q)


def test_load_model_names_its_parts():
    model = dircol.load_model(ARM7)
    assert (model["nq"], model["nv"], model["nu"]) == (7, 7, 7)
    assert model["dofs"] == [f"a{i}" for i in range(1, 8)]
    assert model["sites"] == ["hand"] and len(model["actuators"]) == 7
