"""A batch's instances spread over Ray tasks: ``dircol.ray.solve``.

Each task solves a contiguous slice of the batch with ``dircol`` on one thread; a sampled
instance is drawn exactly as in a local run (the draws before its slice are made and dropped),
so the gathered results equal ``dircol.solve``'s bitwise. Ray is imported when called: it is
not a dependency of the package. On a cluster, every node needs the ``dircol`` package and the
problem's model files at the same paths (the problem file too, when it is given as a path).
"""

import math
import os

from . import _dircol


def _solve_slice(problem, base_dir, start, stop, backend):
    return _dircol.solve_slice(problem, base_dir, start, stop, backend, 1)


def solve(problem, num_workers=None, backend="cpu", chunk=None):
    """Solves ``problem`` (a path, or a dict with a problem file's structure) as
    ``dircol.solve`` does, in Ray tasks of ``chunk`` instances on one CPU each.

    ``num_workers``: how many tasks to split the batch into when ``chunk`` is not given (default:
    the cluster's CPUs). Starts a local Ray (``ray.init()``) unless one is running. Returns the
    instances in order, as ``dircol.solve`` returns them.
    """
    import ray

    if not ray.is_initialized():
        ray.init()
    if not isinstance(problem, dict):
        problem = os.path.abspath(os.fspath(problem))
    base_dir = os.getcwd()
    count = _dircol.count(problem, base_dir)
    if chunk is None:
        workers = num_workers or int(ray.cluster_resources().get("CPU", 1))
        if workers < 1:
            raise ValueError(f"num_workers must be at least 1, got {num_workers}")
        chunk = max(1, math.ceil(count / workers))
    elif chunk < 1:
        raise ValueError(f"chunk must be at least 1, got {chunk}")
    task = ray.remote(num_cpus=1)(_solve_slice)
    shared = ray.put(problem)
    slices = [
        task.remote(shared, base_dir, start, min(start + chunk, count), backend)
        for start in range(0, count, chunk)
    ]
    return [instance for part in ray.get(slices) for instance in part]
