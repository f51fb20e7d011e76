"""Feedback policies: ``dircol.policy.eval`` mirrors ``dircol policy eval``.

Train a policy with the command line (``dircol policy train PROBLEM --out POLICY``); training
from Python is not there yet.
"""

import json
import os

import numpy as np

from . import _dircol


def eval(policy, problem, initial_states=None, seed=None):  # noqa: A001 (the command's name)
    """Rolls ``policy`` (a safetensors file of ``dircol policy train``) out closed loop from
    fresh initial states of ``problem`` (the problem file it was trained on, or a dict with its
    structure), as ``dircol policy eval`` does.

    ``initial_states`` and ``seed`` are the command's ``--initial-states`` and ``--seed``
    (default: ``policy.eval_states`` states, seed ``policy.seed + 1``). Returns RESULT.json of
    ``dircol policy eval --out`` as a dict: ``success_rate``, ``successes`` and ``costs`` (NaN
    where a run diverged) as numpy arrays, ``seed``, and ``initial_states`` as arrays ``q``
    (E, nq) and ``v`` (E, nv). Invalid input raises ``ValueError`` with the command's message.
    """
    if not isinstance(problem, dict):
        problem = os.fspath(problem)
    result = json.loads(_dircol.policy_eval_json(os.fspath(policy), problem, initial_states, seed))
    result["successes"] = np.array(result["successes"], dtype=bool)
    result["costs"] = np.array(result["costs"], dtype=float)
    states = result["initial_states"]
    result["initial_states"] = {
        key: np.array([s[key] for s in states], dtype=float).reshape(len(states), -1) for key in ("q", "v")
    }
    return result
