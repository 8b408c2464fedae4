"""The ROS 2 launch files, run against a fake `launch` / `launch_ros` (no ROS here).

The fake records the keyword arguments of every action, so the test checks the mapping from the
cell description to `launch_ros.actions.Node(...)` arguments: one Node per described node, the
package/executable/name, params files (absolute, in order) then the inline overrides, remaps,
respawn, and `on_exit=Shutdown` for required nodes.
"""
from __future__ import annotations

import importlib.util
import shutil
import sys
import types
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


class _Action:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def fake_launch(monkeypatch):
    launch = types.ModuleType("launch")
    actions = types.ModuleType("launch.actions")
    launch_ros = types.ModuleType("launch_ros")
    ros_actions = types.ModuleType("launch_ros.actions")

    class LaunchDescription(_Action):
        def __init__(self, entities):
            super().__init__()
            self.entities = list(entities)

    for name in ("DeclareLaunchArgument", "OpaqueFunction", "LogInfo", "Shutdown"):
        setattr(actions, name, type(name, (_Action,), {}))
    ros_actions.Node = type("Node", (_Action,), {})
    launch.LaunchDescription = LaunchDescription
    launch.actions = actions
    launch_ros.actions = ros_actions
    for mod in (launch, actions, launch_ros, ros_actions):
        monkeypatch.setitem(sys.modules, mod.__name__, mod)
    return types.SimpleNamespace(launch=launch, actions=actions, ros=ros_actions)


def _run_launch_file(fake, name: str, cell_arg: str | None = None):
    spec = importlib.util.spec_from_file_location(f"_lf_{name}", ROOT / "disco_ros" / "launch" / name)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ld = mod.generate_launch_description()
    assert isinstance(ld, fake.launch.LaunchDescription)
    arg, opaque = ld.entities
    assert isinstance(arg, fake.actions.DeclareLaunchArgument) and arg.args == ("cell",)
    default = arg.kwargs["default_value"]
    context = types.SimpleNamespace(launch_configurations={"cell": cell_arg or default})
    out = opaque.kwargs["function"](context)
    return default, [a for a in out if isinstance(a, fake.ros.Node)], out


def _copy_tree_with_params(tmp_path: Path, cell: str) -> Path:
    """config/cells/<cell>.yaml copied beside dummy config/<node>.yaml files of its nodes."""
    (tmp_path / "config" / "cells").mkdir(parents=True)
    dst = tmp_path / "config" / "cells" / f"{cell}.yaml"
    shutil.copy(ROOT / "config" / "cells" / f"{cell}.yaml", dst)
    for node in yaml.safe_load(dst.read_text())["nodes"]:
        for rel in node.get("params", []):
            p = tmp_path / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(f"{node['name']}:\n  ros__parameters:\n    dummy: 1\n")
    return dst


def test_sim_launch_builds_one_node_per_described_node(fake_launch, tmp_path):
    cell = _copy_tree_with_params(tmp_path, "sim")
    default, nodes, _ = _run_launch_file(fake_launch, "sim.launch.py", str(cell))
    assert default == "sim"
    described = yaml.safe_load(cell.read_text())["nodes"]
    assert [n.kwargs["name"] for n in nodes] == [d["name"] for d in described]
    for n, d in zip(nodes, described):
        kw = n.kwargs
        assert kw["package"] == "disco_ros" and kw["executable"] == d["executable"]
        # params files first, then the inline overrides: the sim clock everywhere but its source
        sim_time = {"use_sim_time": d["name"] != "sim_bridge"}
        assert kw["parameters"] == [str(tmp_path / p) for p in d["params"]] + [sim_time]
        assert kw["respawn"] is True and kw["respawn_delay"] == 2.0
        assert kw["output"] == "screen" and "on_exit" not in kw
        assert kw["cwd"] == str(tmp_path)  # like disco up: relative paths resolve from base_dir
    assert "sim_bridge" in [n.kwargs["name"] for n in nodes]


def test_cell_launch_defaults_to_the_real_cell_with_realsense_remaps(fake_launch, tmp_path):
    cell = _copy_tree_with_params(tmp_path, "real")
    default, nodes, _ = _run_launch_file(fake_launch, "cell.launch.py", str(cell))
    assert default == "real"
    by_name = {n.kwargs["name"]: n.kwargs for n in nodes}
    assert set(by_name) == {"capture", "keyframe_reasoner", "grasp_sampler", "executor", "orchestrator", "console"}
    remaps = dict(by_name["capture"]["remappings"])
    for cam in ("front", "left", "top"):
        assert remaps[f"/{cam}/color/image_raw"] == f"/camera/{cam}/color/image_raw"
        assert remaps[f"/{cam}/aligned_depth_to_color/image_raw"] == \
            f"/camera/{cam}/aligned_depth_to_color/image_raw"
        assert remaps[f"/{cam}/color/camera_info"] == f"/camera/{cam}/color/camera_info"
    assert by_name["executor"]["respawn"] is False  # never restart motion on the real robot
    # action names can't be remapped on Jazzy: they are executor parameters (franka_ros2 names)
    assert by_name["executor"]["parameters"][-1] == {
        "arm_action": "/panda_arm_controller/follow_joint_trajectory",
        "gripper_action": "/panda_gripper/gripper_action"}


def test_inline_parameters_required_and_namespace_map_to_node_arguments(fake_launch, tmp_path):
    (tmp_path / "a.yaml").write_text("alpha:\n  ros__parameters:\n    rate: 1.0\n")
    cell = tmp_path / "c.yaml"
    cell.write_text(yaml.safe_dump({
        "base_dir": ".", "nodes": [
            {"name": "alpha", "executable": "capture", "namespace": "/cellA",
             "params": ["a.yaml"], "parameters": {"rate": 2.5, "arm": {"action": "/x/y"}},
             "remaps": [["/in", "/out"]], "required": True, "args": ["--verbose"],
             "env": {"FOO": 1}},
        ]}))
    _, nodes, out = _run_launch_file(fake_launch, "sim.launch.py", str(cell))
    (kw,) = [n.kwargs for n in nodes]
    assert kw["parameters"] == [str(tmp_path / "a.yaml"), {"rate": 2.5, "arm.action": "/x/y"}]
    assert kw["remappings"] == [("/in", "/out")]
    assert kw["namespace"] == "/cellA" and kw["arguments"] == ["--verbose"]
    assert kw["additional_env"] == {"FOO": "1"}
    assert isinstance(kw["on_exit"], fake_launch.actions.Shutdown)
    # the inline parameter the params file doesn't know is reported in the launch log
    logs = [a.kwargs["msg"] for a in out if isinstance(a, fake_launch.actions.LogInfo)]
    assert any("'arm.action' is not set in its params file" in m for m in logs), logs


def test_launch_with_a_missing_params_file_fails_naming_it(fake_launch, tmp_path):
    (tmp_path / "config" / "cells").mkdir(parents=True)
    cell = tmp_path / "config" / "cells" / "sim.yaml"
    shutil.copy(ROOT / "config" / "cells" / "sim.yaml", cell)
    from disco_ros.cell import CellError

    with pytest.raises(CellError, match=r"nodes\[0\] \(sim_bridge\): params\[0\]: parameter file "
                                        r"'config/sim_bridge.yaml' does not exist"):
        _run_launch_file(fake_launch, "sim.launch.py", str(cell))
