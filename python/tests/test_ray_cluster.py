"""dircol.ray.solve on a simulated two-node Ray cluster equals the local solve (skipped
without Ray)."""

import pytest

import dircol
from test_dircol import assert_same_results, small_batch

ray = pytest.importorskip("ray")
cluster_utils = pytest.importorskip("ray.cluster_utils")
import dircol.ray  # noqa: E402


def test_ray_on_two_nodes_equals_local(tmp_path):
    # Two raylets of one CPU each on this machine: the tasks are scheduled across nodes as on
    # a real cluster (the model file is at the same path on both, as a cluster needs).
    cluster = cluster_utils.Cluster(
        initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False}
    )
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        ray.init(address=cluster.address, log_to_driver=False)
        assert sum(node["Alive"] for node in ray.nodes()) == 2
        assert ray.cluster_resources()["CPU"] == 2
        problem = small_batch(tmp_path, count=96)
        spread = dircol.ray.solve(problem, chunk=24)
        local = dircol.solve(problem)
        assert len(local) == 96
        assert_same_results(spread, local)
    finally:
        ray.shutdown()
        cluster.shutdown()
