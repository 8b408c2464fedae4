"""The packages are floors (docs/ARCHITECTURE.md): each may import only the floors below it.

    disco_cli   the `disco` command line: parses and prints          may import everything below
    disco_lab   evaluations, benchmarks, data, training, soak         core, cell, sim
    sim_bridge  the MuJoCo stand-in for the Panda and the cameras     core, cell
    disco_ros   the cell: nodes, runtime, client, bags, launch        core
    disco_core  algorithms, no middleware                             (numpy, torch, ... only)

Every import counts, at module level or inside a function, since a function-local import is
still a dependency. The one exception is an entry-point shim: ``python -m disco_ros`` runs the
command line, as ROS users expect (disco_ros/__main__.py).
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLOORS = ("disco_core", "disco_ros", "sim_bridge", "disco_lab", "disco_cli")
# What each floor may import of our own packages (besides itself).
ALLOWED = {
    "disco_core": set(),
    "disco_ros": {"disco_core"},
    "sim_bridge": {"disco_core", "disco_ros"},
    "disco_lab": {"disco_core", "disco_ros", "sim_bridge"},
    "disco_cli": {"disco_core", "disco_ros", "sim_bridge", "disco_lab"},
}
# Middleware that the algorithm floor must never see: ROS client libraries and message packages.
MIDDLEWARE = ("rclpy", "rosidl_runtime_py", "rosbags", "disco_msgs", "std_msgs", "std_srvs", "geometry_msgs",
              "sensor_msgs", "visualization_msgs", "trajectory_msgs", "control_msgs", "tf2_msgs", "rcl_interfaces",
              "builtin_interfaces", "rosgraph_msgs", "action_msgs", "launch", "launch_ros", "zenoh")
ENTRY_SHIMS = {"disco_ros/__main__.py"}


def imported_top_names(path: Path) -> set[str]:
    """Top-level package names of every import in a file (absolute imports only: a relative one
    stays inside its own package)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def violations(root: Path) -> list[str]:
    """'file: imports X' for every import that breaks the floors under ``root``."""
    found = []
    for floor in FLOORS:
        for path in sorted((root / floor).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            if rel in ENTRY_SHIMS:
                continue
            names = imported_top_names(path)
            for name in sorted(names & (set(FLOORS) - {floor} - ALLOWED[floor])):
                found.append(f"{rel}: imports {name}")
            if floor == "disco_core":
                found += [f"{rel}: imports {name} (middleware)" for name in sorted(names & set(MIDDLEWARE))]
    return found


def test_every_package_imports_only_the_floors_below_it():
    assert violations(ROOT) == []


def test_nothing_but_an_entry_shim_imports_the_command_line():
    importers = [p.relative_to(ROOT).as_posix() for floor in FLOORS[:-1] for p in (ROOT / floor).rglob("*.py")
                 if "disco_cli" in imported_top_names(p)]
    assert sorted(importers) == sorted(ENTRY_SHIMS)


def test_a_bad_import_in_a_scratch_tree_is_caught(tmp_path):
    for floor in FLOORS:
        (tmp_path / floor).mkdir()
    (tmp_path / "disco_core" / "bad.py").write_text("def f():\n    import rclpy\n    from disco_ros import runtime\n")
    (tmp_path / "disco_ros" / "worse.py").write_text("from disco_lab.evals import paper\n")
    (tmp_path / "sim_bridge" / "fine.py").write_text("from disco_ros import runtime\nfrom . import scene\n")
    assert violations(tmp_path) == [
        "disco_core/bad.py: imports disco_ros",
        "disco_core/bad.py: imports rclpy (middleware)",
        "disco_ros/worse.py: imports disco_lab",
    ]
