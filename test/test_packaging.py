"""Packaging checks: the two ROS 2 package manifests, setup.py's entry points and data files, and
the import rule of disco_core (no rclpy, ROS message packages or disco_ros anywhere in it), and
that the home-made middleware is gone for good."""
from __future__ import annotations

import ast
import os
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

from disco_ros.cell import load_cell

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN_IN_CORE = ("rclpy", "disco_ros", "sim_bridge", "disco_msgs", "sensor_msgs", "geometry_msgs")


def _setup_kwargs() -> dict:
    """The keyword arguments setup.py passes to setuptools.setup(), by running setup.py with
    setup() replaced (so any expression the file uses for data_files/entry_points counts)."""
    import runpy

    import setuptools

    captured: dict = {}
    real_setup = setuptools.setup
    cwd = os.getcwd()
    setuptools.setup = lambda **kw: captured.update(kw)
    os.chdir(ROOT)
    try:
        runpy.run_path(str(ROOT / "setup.py"), run_name="__main__")
    finally:
        setuptools.setup = real_setup
        os.chdir(cwd)
    assert captured, "setup.py did not call setuptools.setup()"
    return captured


@pytest.mark.parametrize("path, build_type", [("package.xml", "ament_python"),
                                               ("disco_msgs/package.xml", "ament_cmake")])
def test_package_xml_parses_as_format_3(path, build_type):
    pkg = parse_package(str(ROOT / path))  # raises InvalidPackage on schema errors
    pkg.validate()
    assert pkg.package_format == 3
    assert pkg.get_build_type() == build_type
    assert pkg.maintainers and pkg.licenses and pkg.version


def test_manifests_declare_what_the_code_needs():
    ros = parse_package(str(ROOT / "package.xml"))
    exec_deps = {d.name for d in ros.exec_depends}
    # the interfaces package, the client library, launch, and the Zenoh RMW for interop
    for dep in ("disco_msgs", "rclpy", "launch", "launch_ros", "rmw_fastrtps_cpp", "control_msgs",
                "tf2_msgs", "python3-yaml"):
        assert dep in exec_deps, f"package.xml: missing <exec_depend>{dep}</exec_depend>"
    assert ros.name == "disco_ros"
    msgs = parse_package(str(ROOT / "disco_msgs" / "package.xml"))
    assert msgs.name == "disco_msgs"
    assert "rosidl_default_generators" in {d.name for d in msgs.buildtool_depends}
    assert "rosidl_interface_packages" in {g.name for g in msgs.member_of_groups}
    cmake = (ROOT / "disco_msgs" / "CMakeLists.txt").read_text()
    assert "rosidl_generate_interfaces" in cmake and "project(disco_msgs)" in cmake


def test_resource_marker_matches_the_package_name():
    assert (ROOT / "resource" / "disco_ros").is_file()
    kw = _setup_kwargs()
    assert kw["name"] == "disco_ros"
    assert ("share/ament_index/resource_index/packages", ["resource/disco_ros"]) in kw["data_files"]


def test_setup_declares_an_entry_point_per_node_of_every_cell():
    scripts = _setup_kwargs()["entry_points"]["console_scripts"]
    declared = {}
    for line in scripts:
        name, _, target = (s.strip() for s in line.partition("="))
        declared[name] = target
    assert declared.get("disco") == "disco_cli:main"
    for cell in ("sim", "real"):
        for node in load_cell(cell, check_files=False).nodes:
            assert node.executable in declared, (
                f"config/cells/{cell}.yaml node {node.name!r}: setup.py declares no console "
                f"entry point {node.executable!r} (ros2 run disco_ros {node.executable} would fail)")
            module, _, func = declared[node.executable].partition(":")
            rel = Path(*module.split("."))
            assert (ROOT / f"{rel}.py").is_file() or (ROOT / rel / "__init__.py").is_file(), (
                f"entry point {node.executable} -> {declared[node.executable]}: no module {module}")


def test_data_files_install_launch_and_config_into_share():
    data = dict(_setup_kwargs()["data_files"])
    launch = data.get("share/disco_ros/launch", [])
    for f in ("disco_ros/launch/sim.launch.py", "disco_ros/launch/cell.launch.py"):
        assert f in launch, f"setup.py data_files: {f} is not installed into share/disco_ros/launch"
    cells = data.get("share/disco_ros/config/cells", [])
    for f in ("config/cells/sim.yaml", "config/cells/real.yaml"):
        assert f in cells, f"setup.py data_files: {f} is not installed into share/disco_ros/config/cells"
    # every params file a cell names is installed where the installed cell will look for it
    # (base_dir ../.. of share/disco_ros/config/cells -> share/disco_ros)
    installed = {f"{dst}/{Path(f).name}" for dst, files in data.items() for f in files}
    for cell in ("sim", "real"):
        for node in load_cell(cell, check_files=False).nodes:
            for p in node.params:
                rel = p.relative_to(ROOT)
                if p.is_file():
                    assert f"share/disco_ros/{rel}" in installed, f"{rel} is not installed"
    assert ("share/disco_ros", ["package.xml"]) in _setup_kwargs()["data_files"]


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.Call):  # importlib.import_module("x") / __import__("x")
            fn = node.func
            name = getattr(fn, "attr", None) or getattr(fn, "id", None)
            if name in ("import_module", "__import__") and node.args and \
                    isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
                found.append((node.lineno, node.args[0].value))
    return found


def test_disco_core_imports_nothing_of_rclpy_ros_messages_or_disco_ros():
    files = sorted((ROOT / "disco_core").rglob("*.py"))
    assert files, "disco_core has no Python files"
    bad = []
    for f in files:
        for lineno, mod in _imports(f):
            if mod.split(".")[0] in FORBIDDEN_IN_CORE:
                bad.append(f"{f.relative_to(ROOT)}:{lineno}: import {mod}")
    assert not bad, "disco_core must not import rclpy/ROS messages/disco_ros:\n" + "\n".join(bad)


def test_the_import_check_catches_each_form(tmp_path):
    """The checker itself: plain, from, dotted and importlib imports are all seen."""
    f = tmp_path / "x.py"
    f.write_text("import os, sensor_msgs.msg\nfrom disco_ros.runtime import spin\nimport rclpy.node\n"
                 "def f():\n    import importlib\n    importlib.import_module('disco_msgs.srv')\n"
                 "from . import sibling\n")
    mods = [m.split(".")[0] for _, m in _imports(f)]
    assert [m for m in mods if m in FORBIDDEN_IN_CORE] == ["sensor_msgs", "disco_ros", "rclpy", "disco_msgs"]


def test_no_trace_of_the_old_zenoh_middleware_in_the_product():
    """The issue's own check: `grep -rn zenoh disco_ros disco_core sim_bridge requirements*.txt`
    finds nothing (the nodes run on rclpy + Fast DDS only)."""
    hits = []
    for top in ("disco_ros", "disco_core", "sim_bridge"):
        for f in (ROOT / top).rglob("*"):
            if f.is_file() and "__pycache__" not in f.parts and f.suffix not in (".pt", ".npz", ".png"):
                for i, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
                    if "zenoh" in line.lower():
                        hits.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()}")
    for f in ROOT.glob("requirements*.txt"):
        hits += [f"{f.name}: {ln}" for ln in f.read_text().splitlines() if "zenoh" in ln.lower()]
    assert not hits, "\n".join(hits)


def test_model_files_install_under_their_own_relative_path():
    """share/disco_ros/<path> for every file under models/ (parameters name them relative to
    share/disco_ros, e.g. models/grasp_diffusion, and nodes run with cwd there under ros2 launch):
    a data_files entry ('share/disco_ros/models', glob('models/*/*')) would flatten them."""
    files = sorted(p.relative_to(ROOT) for p in (ROOT / "models").rglob("*") if p.is_file()) \
        if (ROOT / "models").is_dir() else []
    if not files:
        pytest.skip("no committed model files yet")
    installed = {f"{dst}/{Path(f).name}" for dst, fs in _setup_kwargs()["data_files"] for f in fs}
    missing = [str(f) for f in files if f"share/disco_ros/{f}" not in installed]
    assert not missing, ("setup.py data_files install these somewhere else than "
                         "share/disco_ros/<same path>: " + ", ".join(missing))
