"""Loading and validating cell descriptions (disco_ros/cell.py): the shipped cells, and bad input
rejected with a message that names the file, the node and the field."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from disco_ros.cell import CellError, format_param_value, load_cell, ros_arguments

ROOT = Path(__file__).resolve().parents[1]
NODE_FILES = ["sim_bridge", "capture", "keyframe_reasoner", "grasp_sampler", "executor", "orchestrator", "console"]


def _cell(tmp_path: Path, doc, params: dict[str, str] | None = None) -> Path:
    for name, text in (params or {}).items():
        (tmp_path / name).write_text(text)
    p = tmp_path / "cell.yaml"
    p.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc, sort_keys=False))
    return p


def _node(**kw):
    return {"name": "alpha", "executable": "capture", **kw}


def test_shipped_cells_name_the_nodes_and_their_params_files():
    sim = load_cell("sim", check_files=False)
    real = load_cell("real", check_files=False)
    assert [n.name for n in sim.nodes] == NODE_FILES
    assert [n.name for n in real.nodes] == NODE_FILES[1:]  # the drivers replace sim_bridge
    for cell in (sim, real):
        for n in cell.nodes:
            assert n.params == (ROOT / "config" / f"{n.name}.yaml",)
            assert n.executable == n.name
    assert all(n.respawn for n in sim.nodes)


def test_shipped_params_files_that_exist_have_a_section_for_their_node():
    present = [n for n in NODE_FILES if (ROOT / "config" / f"{n}.yaml").is_file()]
    if not present:
        pytest.skip("no config/<node>.yaml written yet")
    for cell in ("sim", "real"):
        c = load_cell(cell, check_files=False)
        for n in c.nodes:
            if n.name in present:
                doc = yaml.safe_load(n.params[0].read_text())
                assert isinstance(doc, dict) and (n.name in doc or "/**" in doc), \
                    f"config/{n.name}.yaml has no '{n.name}:' section: {list(doc or {})}"
                assert "ros__parameters" in (doc.get(n.name) or doc.get("/**"))


def test_shipped_cells_load_without_warnings_once_every_params_file_exists():
    """Each params file has its node's section and every inline override names a parameter the
    node's params file sets (a misspelt parameter would otherwise be ignored silently)."""
    missing = [n for n in NODE_FILES if not (ROOT / "config" / f"{n}.yaml").is_file()]
    if missing:
        pytest.skip(f"params files not written yet: {missing}")
    for cell in ("sim", "real"):
        assert load_cell(cell).warnings == (), cell


def test_ros_arguments_order_and_values(tmp_path):
    path = _cell(tmp_path, {"base_dir": ".", "nodes": [_node(
        params=["a.yaml"], namespace="/ns",
        parameters={"voxel": 0.004, "name": "1.0", "on": True, "ids": [1, 2], "nested": {"k": "v"}},
        remaps={"/front/color/image_raw": "/camera/front/color/image_raw"})]},
        {"a.yaml": "alpha:\n  ros__parameters:\n    voxel: 0.005\n"})
    args = ros_arguments(load_cell(path).nodes[0])
    assert args == ["--ros-args", "-r", "__node:=alpha", "-r", "__ns:=/ns",
                    "--params-file", str(tmp_path / "a.yaml"),
                    "-p", "voxel:=0.004", "-p", "name:='1.0'", "-p", "on:=true", "-p", "ids:=[1, 2]",
                    "-p", "nested.k:=v",
                    "-r", "/front/color/image_raw:=/camera/front/color/image_raw"]
    # the -p values read back as YAML give the original values (what rcl does with them)
    for v in (0.004, "1.0", True, [1, 2], "a b", -3, "yes"):
        assert yaml.safe_load(format_param_value(v)) == v


@pytest.mark.parametrize("doc, message", [
    ({"nodes": [_node(respwan=True)]}, r"nodes\[0\] \(alpha\): unknown key\(s\) respwan"),
    ({"nodes": [{"name": "alpha"}]}, r"nodes\[0\] \(alpha\): executable: missing"),
    ({"nodes": [_node(name="9lives")]}, r"nodes\[0\] \(9lives\): name: '9lives' is not a valid"),
    ({"nodes": [_node(), _node()]}, r"nodes\[1\] \(alpha\): name: node '/alpha' appears twice"),
    ({"nodes": [_node(remaps={"/in": "bad name"})]}, r"remaps: to name 'bad name' is not a valid"),
    ({"nodes": [_node(remaps=[["/in"]])]}, r"remaps\[0\]: expected a \[from, to\] pair"),
    ({"nodes": [_node(respawn="yes")]}, r"respawn: expected bool, got str"),
    ({"nodes": [_node(respawn_delay=-1)]}, r"respawn_delay: must be >= 0"),
    ({"defaults": {"respawn": True}, "nodes": [_node(required=True)]},
     r"nodes\[0\] \(alpha\): required: a required node stops the cell .* can't also respawn"),
    ({"nodes": [_node(parameters={"p": [1, "a"]})]}, r"parameters: p: a parameter array holds one"),
    ({"nodes": [_node(parameters={"p": None})]}, r"p: None is not a ROS 2 parameter value"),
    ({"nodes": [_node(entry="not an entry")]}, r"entry: 'not an entry' is not of the form"),
    ({"nodes": [_node(namespace="ns")]}, r"namespace: 'ns' is not an absolute"),
    ({"nodes": []}, r"nodes: expected a non-empty list"),
    ({"router": "auto", "nodes": [_node()]}, r"unknown key\(s\) router"),
    ({"nodes": [_node(params="a.yaml")]}, r"params: expected a list"),
    ({"nodse": []}, r"unknown key\(s\) nodse"),
    ("nodes: [unclosed", r"cell.yaml: not valid YAML"),
])
def test_bad_descriptions_are_rejected_naming_the_field(tmp_path, doc, message):
    with pytest.raises(CellError, match=message):
        load_cell(_cell(tmp_path, doc), check_files=False)


def test_params_file_problems(tmp_path):
    base = {"base_dir": "."}
    with pytest.raises(CellError, match=r"params\[0\]: parameter file 'nope.yaml' does not exist"):
        load_cell(_cell(tmp_path, {**base, "nodes": [_node(params=["nope.yaml"])]}))
    with pytest.raises(CellError, match=r"params\[0\] \(bad.yaml\): not valid YAML"):
        load_cell(_cell(tmp_path, {**base, "nodes": [_node(params=["bad.yaml"])]},
                        {"bad.yaml": "alpha: [\n"}))
    with pytest.raises(CellError, match=r"section 'alpha' has no 'ros__parameters'"):
        load_cell(_cell(tmp_path, {**base, "nodes": [_node(params=["flat.yaml"])]},
                        {"flat.yaml": "alpha:\n  rate: 1\n"}))
    # a params file with no section for this node: the node would silently get nothing
    cell = load_cell(_cell(tmp_path, {**base, "nodes": [_node(params=["other.yaml"])]},
                           {"other.yaml": "beta:\n  ros__parameters:\n    rate: 1\n"}))
    assert any("no section for node 'alpha'" in w for w in cell.warnings), cell.warnings
    # '/**' sections apply to every node
    cell = load_cell(_cell(tmp_path, {**base, "nodes": [_node(params=["all.yaml"],
                                                             parameters={"rate": 2})]},
                           {"all.yaml": "/**:\n  ros__parameters:\n    rate: 1\n"}))
    assert cell.warnings == ()


def test_unknown_cell_name_lists_the_known_ones():
    with pytest.raises(CellError, match=r"no cell named 'simm'; known cells: .*real.*sim"):
        load_cell("simm")


def test_env_merges_cell_defaults_and_node_and_expands_references(tmp_path, monkeypatch):
    monkeypatch.setenv("DISCO_T_SET", "from-shell")
    monkeypatch.delenv("DISCO_T_UNSET", raising=False)
    cell = load_cell(_cell(tmp_path, {
        "env": {"A": "cell", "B": "cell", "GL": "${DISCO_T_UNSET:-egl}", "S": "${DISCO_T_SET:-x}"},
        "defaults": {"env": {"B": "defaults", "C": True}},
        "nodes": [_node(env={"C": "node"}), _node(name="beta")]}), check_files=False)
    alpha, beta = cell.nodes
    assert alpha.env == {"A": "cell", "B": "defaults", "C": "node", "GL": "egl", "S": "from-shell"}
    assert beta.env["C"] == "true"
    from disco_ros.cell import launch_node_kwargs

    assert launch_node_kwargs(alpha)["additional_env"]["GL"] == "egl"


@pytest.mark.parametrize("cell_name", ["sim", "real"])
def test_both_launchers_get_the_same_arguments_from_one_description(cell_name):
    """disco up's command line and launch_ros' Node(...) carry the same files, overrides, remaps."""
    from disco_ros.cell import launch_node_kwargs

    cell = load_cell(cell_name, check_files=False)
    for node in cell.nodes:
        args = ros_arguments(node)
        kw = launch_node_kwargs(node, cwd=cell.base_dir)
        pairs = list(zip(args[1::2], args[2::2]))  # after --ros-args: (flag, value) pairs
        files = [v for f, v in pairs if f == "--params-file"]
        overrides = dict(v.split(":=", 1) for f, v in pairs if f == "-p")
        remaps = [tuple(v.split(":=", 1)) for f, v in pairs if f == "-r" and not v.startswith("__")]
        assert ("-r", f"__node:={node.name}") in pairs and kw["name"] == node.name
        file_params = [p for p in kw["parameters"] if isinstance(p, str)]
        dict_params = [p for p in kw["parameters"] if isinstance(p, dict)]
        assert files == file_params
        assert {k: yaml.safe_load(v) for k, v in overrides.items()} == (dict_params[0] if dict_params else {})
        assert remaps == kw["remappings"]
        assert kw["respawn"] == node.respawn and kw["cwd"] == str(cell.base_dir)
