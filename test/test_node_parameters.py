"""Every DISCO node's parameters are fixed: each node's declared names, types, default values and
read-only-ness equal the snapshot taken before the nodes moved onto rt.declare_parameters, so a
restructuring cannot change a parameter that config/*.yaml, launch files or `disco param` rely on.

The nodes are built in a child process (this file is its program) with discovery off, with
``use_embedder:=false`` (no text model) and ``model_path:=/nonexistent`` (no grasp model: the
sampler node logs it and starts); those two values are the overrides, not the defaults.
Regenerate the snapshot only for a deliberate change of a parameter:
    .venv/bin/python test/test_node_parameters.py test/fixtures/node_parameters.json
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

SNAPSHOT = Path(__file__).parent / "fixtures" / "node_parameters.json"
NODES = {"orchestrator": "OrchestratorNode", "capture": "CaptureNode", "keyframe_reasoner": "KeyframeReasonerNode",
         "grasp_sampler": "GraspSamplerNode", "executor": "ExecutorNode"}
OVERRIDES = ["--ros-args", "-p", "use_embedder:=false", "-p", "model_path:=/nonexistent"]


def each_node(nodes: dict = NODES):
    """Yield (module, node) for each of `nodes` ({module: class name}), built in this process
    with OVERRIDES on an initialised rclpy, destroyed after its turn (test_parameter_ranges too)."""
    import importlib

    from disco_ros import runtime as rt

    rt.init(args=OVERRIDES)
    try:
        for module, cls in nodes.items():
            node = getattr(importlib.import_module(f"disco_ros.nodes.{module}"), cls)()
            try:
                yield module, node
            finally:
                node.destroy_node()
    finally:
        rt.shutdown()


def node_parameter_names(node) -> list:
    """The node's declared parameters but rclpy's own use_sim_time."""
    return [n for n in node._parameters if n != "use_sim_time"]


def declared_parameters() -> dict:
    """{node: {name: [ParameterType, value, read_only]}} of every node, built in this process."""
    return {module: {d.name: [d.type, node.get_parameter(d.name).value, d.read_only]
                     for d in node.describe_parameters(node_parameter_names(node))}
            for module, node in each_node()}


def test_every_nodes_parameters_equal_the_snapshot(tmp_path, ros_domain):
    out = tmp_path / "parameters.json"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="OFF", OMP_NUM_THREADS="1")
    r = subprocess.run([sys.executable, __file__, str(out)], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    got, want = json.loads(out.read_text()), json.loads(SNAPSHOT.read_text())
    assert sorted(got) == sorted(want)
    for node in want:
        missing, extra = sorted(set(want[node]) - set(got[node])), sorted(set(got[node]) - set(want[node]))
        assert not missing and not extra, (node, missing, extra)
        changed = {n: (want[node][n], got[node][n]) for n in want[node] if got[node][n] != want[node][n]}
        assert not changed, (node, changed)


if __name__ == "__main__":
    params = declared_parameters()
    with open(sys.argv[1], "w") as f:
        json.dump(params, f, indent=1, sort_keys=True)
        f.write("\n")
