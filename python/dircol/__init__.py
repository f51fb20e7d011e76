"""dircol: batched direct-collocation trajectory optimization of articulated rigid bodies.

``solve`` solves a problem file (or a dict with its structure) as ``dircol solve`` does and
returns RESULT.json's instances as dicts with numpy arrays; ``inverse`` evaluates what
``dircol inverse`` writes; ``identify`` fits a model's inertial parameters to samples as
``dircol identify`` does; ``robust`` runs ``dircol robust``'s experiment and ``policy.eval``
that of ``dircol policy eval``; ``load_model`` names a model's parts; ``dircol.ray.solve``
spreads a batch over Ray tasks. See docs/guide/python.md.
"""

import json as _json

import numpy as _np

from . import _dircol, policy
from ._dircol import inverse, load_model, solve

__all__ = ["identify", "inverse", "load_model", "policy", "robust", "solve"]

# RESULT.json's arrays of `dircol robust`, by their path in it (JSON's null is NaN).
_ROBUST_ARRAYS = (
    ("shared_controls",),
    ("nominal", "q"),
    ("nominal", "u"),
    ("robust", "u"),
    ("robust", "q_mean"),
    ("robust", "q_samples"),
    ("nominal_errors",),
    ("robust_errors",),
)


def identify(model, q, v, a, tau, prior_weight=0.0):
    """Fits ``model``'s inertial parameters (a path to an MJCF or URDF file: the tree, the
    passive terms and the prior) to N samples ``q`` (N, nq), ``v``, ``a`` and ``tau`` (N, nv),
    as ``dircol identify`` does. Returns its PARAMS.json as a dict; each body's ``parameters``
    (and ``com``, ``inertia`` where physical) as numpy arrays. Invalid input raises
    ``ValueError`` with the command's message. The GIL is released during the fit.
    """
    import os

    arrays = [_np.ascontiguousarray(x, dtype=float) for x in (q, v, a, tau)]
    arrays = [x.reshape(1, -1) if x.ndim == 1 else x for x in arrays]
    result = _json.loads(
        _dircol.identify_json(os.fspath(model), *arrays, float(prior_weight)))
    for body in result["bodies"].values():
        for key in ("parameters", "com", "inertia"):
            if body.get(key) is not None:
                body[key] = _np.array(body[key], dtype=float)
    return result


def robust(problem, train_samples=None, eval_samples=None, seed=None):
    """Runs ``dircol robust``'s experiment on ``problem`` (a path to a problem file with a
    ``[robust]`` table, or a dict with its structure): the nominal plan against the robust
    plan, both executed open loop on held-out perturbed models.

    ``train_samples``, ``eval_samples``, ``seed`` override the table's (the command's
    ``--train-samples``, ``--eval-samples``, ``--seed``). Returns RESULT.json of
    ``dircol robust --out`` as a dict, its trajectories, controls and errors as numpy arrays
    (``robust["q_samples"]`` is None beyond 64 training models). Invalid input raises
    ``ValueError`` with the command's message. The GIL is released while it runs.
    """
    if not isinstance(problem, dict):
        import os

        problem = os.fspath(problem)
    result = _json.loads(_dircol.robust_json(problem, train_samples, eval_samples, seed))
    for path in _ROBUST_ARRAYS:
        parent = result
        for key in path[:-1]:
            parent = parent[key]
        if parent.get(path[-1]) is not None:
            parent[path[-1]] = _np.array(parent[path[-1]], dtype=float)
    return result
