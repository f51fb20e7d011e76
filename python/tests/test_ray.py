"""dircol.ray.solve on a local Ray equals the local solve, bitwise (skipped without Ray)."""

import pathlib
import time

import pytest

import dircol
from test_dircol import assert_same_results

ray = pytest.importorskip("ray")
import dircol.ray  # noqa: E402  (after the skip: it needs nothing of Ray to import, but is pointless without it)

BATCH = pathlib.Path(__file__).resolve().parents[2] / "examples" / "cartpole_swingup_batch.toml"


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_equals_local_on_the_1024_batch(local_ray):
    start = time.perf_counter()
    local = dircol.solve(BATCH, threads=2)
    local_seconds = time.perf_counter() - start
    start = time.perf_counter()
    spread = dircol.ray.solve(BATCH, num_workers=2)
    ray_seconds = time.perf_counter() - start
    print(f"1024 swing-ups: local (2 threads) {local_seconds:.2f} s, Ray (2 workers) {ray_seconds:.2f} s")
    assert len(local) == 1024
    assert_same_results(spread, local)


def test_ray_chunks_keep_instance_order(local_ray):
    problem = str(BATCH)
    local = dircol.solve(problem)
    spread = dircol.ray.solve(problem, chunk=300)
    assert [r["cost"] for r in spread] == [r["cost"] for r in local]
