"""Every numeric parameter of the orchestrator, executor, grasp_sampler and keyframe_reasoner carries
an rclpy range, so a set outside it is refused by rclpy itself, from any process; the operational
bounds are read-only (issue #25: `max_num_samples` 100000 and `execute_timeout` 0.001 were taken).

The nodes are built in a child process (this file is its program), as in test_node_parameters.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

NODES = {"orchestrator": "OrchestratorNode", "keyframe_reasoner": "KeyframeReasonerNode",
         "grasp_sampler": "GraspSamplerNode", "executor": "ExecutorNode"}
# (node, name, value) a stranger tries: each must be refused
ATTEMPTS = [("orchestrator", "execute_timeout", 0.001), ("orchestrator", "max_num_samples", 100000),
            ("orchestrator", "sample_timeout", float("nan")), ("orchestrator", "default_num_samples", 0),
            ("grasp_sampler", "default_num_samples", 100000), ("grasp_sampler", "gamma_position", -1.0),
            ("grasp_sampler", "max_num_samples", 100000)]


def probe(path: str) -> None:
    """{node: {"unranged": [numeric names without a range], "refused": {name: reason}}} -> path."""
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter

    from test_node_parameters import each_node, node_parameter_names

    out = {}
    for module, node in each_node(NODES):
        unranged = [d.name for d in node.describe_parameters(node_parameter_names(node))
                    if (d.type == ParameterType.PARAMETER_INTEGER and not d.integer_range)
                    or (d.type == ParameterType.PARAMETER_DOUBLE and not d.floating_point_range)]
        refused = {}
        for n, name, value in ATTEMPTS:
            if n == module:
                r = node.set_parameters([Parameter(name, value=value)])[0]
                refused[name] = "" if r.successful else r.reason
        out[module] = {"unranged": unranged, "refused": refused}
    Path(path).write_text(json.dumps(out, indent=1))


def test_every_numeric_parameter_has_a_range_and_strangers_are_refused(tmp_path, ros_domain):
    out = tmp_path / "ranges.json"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="OFF", OMP_NUM_THREADS="1")
    r = subprocess.run([sys.executable, __file__, str(out)], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    got = json.loads(out.read_text())
    assert sorted(got) == sorted(NODES)
    for node, info in got.items():
        assert info["unranged"] == [], (node, info["unranged"])
    for node, name, value in ATTEMPTS:
        reason = got[node]["refused"][name]
        assert reason, f"{node}.{name} = {value} was accepted"
        assert "out of range" in reason or "read-only" in reason, reason


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    probe(sys.argv[1])
