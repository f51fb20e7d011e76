"""dircol: batched direct-collocation trajectory optimization of articulated rigid bodies.

``solve`` solves a problem file (or a dict with its structure) as ``dircol solve`` does and
returns RESULT.json's instances as dicts with numpy arrays; ``inverse`` evaluates what
``dircol inverse`` writes; ``load_model`` names a model's parts; ``dircol.ray.solve`` spreads a
batch over Ray tasks. See docs/guide/python.md.
"""

from ._dircol import inverse, load_model, solve

__all__ = ["inverse", "load_model", "solve"]
