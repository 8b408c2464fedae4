"""The cell description: which nodes make up a cell and how each one is started.

One YAML file per cell (``config/cells/sim.yaml``, ``config/cells/real.yaml``) is read by both
launchers, so the two can't drift apart:

- ``disco up <cell>`` (:mod:`disco_ros.launcher`) starts every node as its own process, with ROS 2
  command-line arguments (``--ros-args -r __node:=NAME --params-file F -p k:=v -r from:=to``);
- ``ros2 launch disco_ros sim.launch.py`` builds one ``launch_ros.actions.Node`` per node from
  :func:`launch_node_kwargs`.

Format (every key except ``nodes[].name`` and ``nodes[].executable`` is optional; unknown keys are
an error so that a typo such as ``respwan`` can't pass silently)::

    cell: sim                       # name (defaults to the file stem)
    description: one line of text
    base_dir: ../..                 # relative paths below resolve against this, itself relative to
                                    # this file: config/cells/x.yaml -> the package (or share) root
    pythonpath: []                  # extra import paths for the node processes (relative: base_dir)
    env: {NAME: value}              # extra environment of every node; values may use ${VAR} and
                                    # ${VAR:-default} (expanded from the launcher's environment)
    defaults:                       # per-node defaults for respawn/respawn_delay/required/parameters
      respawn: true
      respawn_delay: 2.0
    nodes:
      - name: capture               # node name; also the key of its params file
        executable: capture         # console entry point of `package` (ros2 run disco_ros capture)
        package: disco_ros
        entry: mod.path:main        # optional: call this instead of looking up `executable`
        namespace: /                # optional
        params: [config/capture.yaml]
        parameters: {voxel_size: 0.004}   # inline overrides, applied after the params files
        remaps: {/front/color/image_raw: /camera/front/color/image_raw}
        respawn: true
        respawn_delay: 2.0
        required: false             # true: the whole cell stops when this node exits
        args: []                    # extra command-line arguments before --ros-args
        env: {}

Note: remaps apply to topics and services. ROS 2 Jazzy's rcl does not remap action names (ros2/rcl
#1170 landed after Jazzy), so action names are node parameters (set them under ``parameters``).
"""
from __future__ import annotations

import functools
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from disco_ros.security import enclave_arguments

PACKAGE = "disco_ros"
# Directory holding config/ when running from the source tree (editable install or a checkout).
SOURCE_ROOT = Path(__file__).resolve().parents[1]

_NODE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# ROS 2 topic/service name (absolute, relative or private); {node}/{ns} substitutions allowed.
_ROS_NAME = re.compile(r"^(~|~/|/)?([A-Za-z_{][A-Za-z0-9_{}]*)(/[A-Za-z0-9_{}]+)*$")
_NAMESPACE = re.compile(r"^/([A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*)?$")
_ENTRY = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")

_CELL_KEYS = {"cell", "description", "base_dir", "pythonpath", "env", "defaults", "nodes"}
_DEFAULT_KEYS = {"respawn", "respawn_delay", "required", "parameters", "env"}
_NODE_KEYS = {
    "name", "executable", "package", "entry", "namespace", "params", "parameters", "remaps",
    "respawn", "respawn_delay", "required", "args", "env",
}


class CellError(ValueError):
    """A cell description that can't be used; the message names the file and the field."""


@dataclass(frozen=True)
class NodeSpec:
    """One node of a cell, fully resolved (absolute parameter-file paths)."""

    name: str
    executable: str
    package: str = PACKAGE
    entry: str | None = None
    namespace: str = ""
    params: tuple[Path, ...] = ()
    parameters: dict[str, Any] = field(default_factory=dict)
    remaps: tuple[tuple[str, str], ...] = ()
    respawn: bool = False
    respawn_delay: float = 1.0
    required: bool = False
    args: tuple[str, ...] = ()
    env: dict[str, str] = field(default_factory=dict)

    @property
    def fqn(self) -> str:
        """Fully qualified node name, e.g. ``/capture``."""
        ns = self.namespace.rstrip("/")
        return f"{ns}/{self.name}"


@dataclass(frozen=True)
class Cell:
    name: str
    path: Path
    base_dir: Path
    description: str = ""
    pythonpath: tuple[Path, ...] = ()
    env: dict[str, str] = field(default_factory=dict)
    nodes: tuple[NodeSpec, ...] = ()
    warnings: tuple[str, ...] = ()

    def node(self, name: str) -> NodeSpec:
        for n in self.nodes:
            if n.name == name:
                return n
        raise KeyError(f"cell {self.name!r} has no node {name!r}; nodes: {[n.name for n in self.nodes]}")


# ------------------------------------------------------------------------------------------------
# finding a cell file


def cell_dirs() -> list[Path]:
    """Where named cells are looked up: the source tree, then the installed share directory."""
    dirs = [SOURCE_ROOT / "config" / "cells"]
    try:  # a colcon install on a ROS 2 machine
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory(PACKAGE)) / "config" / "cells")
    except Exception:  # noqa: BLE001 - ament_index missing or package not installed
        pass
    return dirs


def find_cell(name_or_path: str | os.PathLike) -> Path:
    """``sim`` -> ``<root>/config/cells/sim.yaml``; an existing file path is returned as is."""
    p = Path(name_or_path)
    if p.is_file():
        return p.resolve()
    if p.suffix in (".yaml", ".yml") or os.sep in str(name_or_path):
        raise CellError(f"cell description {str(name_or_path)!r} does not exist")
    known: list[str] = []
    for d in cell_dirs():
        for suffix in (".yaml", ".yml"):
            cand = d / f"{name_or_path}{suffix}"
            if cand.is_file():
                return cand.resolve()
        if d.is_dir():
            known += [c.stem for c in sorted(d.glob("*.yaml"))]
    raise CellError(
        f"no cell named {str(name_or_path)!r}; known cells: {', '.join(sorted(set(known))) or 'none'}"
        f" (looked in {', '.join(str(d) for d in cell_dirs())})"
    )


# ------------------------------------------------------------------------------------------------
# loading and validating


def load_cell(name_or_path: str | os.PathLike, *, check_files: bool = True) -> Cell:
    """Read and validate a cell description.

    ``check_files``: every params file must exist and parse as a ROS 2 params file (``CellError``
    naming the node and the file otherwise). Softer problems (a params file with no section for
    the node, an inline parameter its params file doesn't know) go to ``Cell.warnings``.
    """
    path = find_cell(name_or_path)
    where = _short(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise CellError(f"{where}: not valid YAML: {e}") from None
    if not isinstance(doc, dict):
        raise CellError(f"{where}: expected a mapping with a 'nodes' list at the top level")
    _no_unknown(doc, _CELL_KEYS, where)

    name = _get(doc, "cell", str, where, path.stem)
    description = _get(doc, "description", str, where, "")
    base_dir = (path.parent / _get(doc, "base_dir", str, where, "../..")).resolve()
    pythonpath = tuple(
        _resolve(base_dir, p) for p in _get_list(doc, "pythonpath", str, where)
    )
    env = _get_env(doc, "env", where)
    defaults = _get(doc, "defaults", dict, where, {})
    _no_unknown(defaults, _DEFAULT_KEYS, f"{where}: defaults")

    raw_nodes = doc.get("nodes")
    if not isinstance(raw_nodes, list) or not raw_nodes:
        raise CellError(f"{where}: nodes: expected a non-empty list of nodes")
    nodes: list[NodeSpec] = []
    warnings: list[str] = []
    seen: set[str] = set()
    for i, raw in enumerate(raw_nodes):
        ctx = f"{where}: nodes[{i}]"
        if not isinstance(raw, dict):
            raise CellError(f"{ctx}: expected a mapping with at least 'name' and 'executable'")
        if isinstance(raw.get("name"), str):
            ctx = f"{where}: nodes[{i}] ({raw['name']})"
        node = _load_node(raw, defaults, base_dir, ctx, check_files, warnings, env)
        if node.fqn in seen:
            raise CellError(f"{ctx}: name: node {node.fqn!r} appears twice")
        seen.add(node.fqn)
        nodes.append(node)
    return Cell(name=name, path=path, base_dir=base_dir, description=description,
                pythonpath=pythonpath, env=env, nodes=tuple(nodes), warnings=tuple(warnings))


@functools.cache
def sim_node_names() -> tuple[str, ...]:
    """The node names of the simulated cell (config/cells/sim.yaml), in its order: what the lab's
    soak and benchmarks watch (pids, RSS, CPU)."""
    return tuple(n.name for n in load_cell("sim", check_files=False).nodes)


def _load_node(raw: dict, defaults: dict, base_dir: Path, ctx: str, check_files: bool,
               warnings: list[str], cell_env: dict[str, str]) -> NodeSpec:
    _no_unknown(raw, _NODE_KEYS, ctx)
    for key in ("name", "executable"):
        if key not in raw:
            raise CellError(f"{ctx}: {key}: missing (every node needs 'name' and 'executable')")
    name = _get(raw, "name", str, ctx)
    if not _NODE_NAME.match(name):
        raise CellError(f"{ctx}: name: {name!r} is not a valid ROS 2 node name")
    executable = _get(raw, "executable", str, ctx)
    if not executable:
        raise CellError(f"{ctx}: executable: empty")
    package = _get(raw, "package", str, ctx, PACKAGE)
    entry = _get(raw, "entry", str, ctx, None)
    if entry is not None and not _ENTRY.match(entry):
        raise CellError(f"{ctx}: entry: {entry!r} is not of the form 'package.module:function'")
    namespace = _get(raw, "namespace", str, ctx, "")
    if namespace and not _NAMESPACE.match(namespace):
        raise CellError(f"{ctx}: namespace: {namespace!r} is not an absolute ROS 2 namespace")
    if namespace == "/":
        namespace = ""

    params: list[Path] = []
    for j, rel in enumerate(_get_list(raw, "params", str, ctx)):
        p = _resolve(base_dir, rel)
        if check_files:
            if not p.is_file():
                raise CellError(f"{ctx}: params[{j}]: parameter file {rel!r} does not exist "
                                f"(looked for {p})")
            _check_params_file(p, name, f"{ctx}: params[{j}] ({rel})", warnings)
        params.append(p)

    parameters = dict(_flatten(_get(defaults, "parameters", dict, f"{ctx} defaults", {}),
                               f"{ctx}: defaults.parameters"))
    parameters.update(_flatten(_get(raw, "parameters", dict, ctx, {}), f"{ctx}: parameters"))
    if check_files and parameters and params:
        known = set()
        for p in params:
            known |= _params_in_file(p, name)
        for k in parameters:
            if k not in known and k != "use_sim_time":
                warnings.append(f"{ctx}: parameters: {k!r} is not set in its params file(s) "
                                f"{[_short(p) for p in params]}; check the name")

    remaps_raw = raw.get("remaps", {})
    if remaps_raw is None:
        remaps_raw = {}
    if isinstance(remaps_raw, dict):
        pairs = list(remaps_raw.items())
    elif isinstance(remaps_raw, list):
        pairs = []
        for j, item in enumerate(remaps_raw):
            if not (isinstance(item, (list, tuple)) and len(item) == 2):
                raise CellError(f"{ctx}: remaps[{j}]: expected a [from, to] pair, got {item!r}")
            pairs.append((item[0], item[1]))
    else:
        raise CellError(f"{ctx}: remaps: expected a mapping from -> to, got {type(remaps_raw).__name__}")
    remaps = []
    for src, dst in pairs:
        for label, val in (("from", src), ("to", dst)):
            if not isinstance(val, str) or not _ROS_NAME.match(val) or "//" in val:
                raise CellError(f"{ctx}: remaps: {label} name {val!r} is not a valid ROS 2 "
                                f"topic or service name")
        remaps.append((src, dst))

    respawn = _get(raw, "respawn", bool, ctx, _get(defaults, "respawn", bool, ctx, False))
    delay = _get(raw, "respawn_delay", (int, float), ctx,
                 _get(defaults, "respawn_delay", (int, float), ctx, 1.0))
    if delay < 0:
        raise CellError(f"{ctx}: respawn_delay: must be >= 0, got {delay}")
    required = _get(raw, "required", bool, ctx, _get(defaults, "required", bool, ctx, False))
    if required and respawn:
        raise CellError(f"{ctx}: required: a required node stops the cell when it exits, so it "
                        f"can't also respawn (set respawn: false)")
    args = tuple(str(a) for a in _get_list(raw, "args", (str, int, float), ctx))
    env = dict(cell_env)  # cell-wide, then defaults, then the node's own
    env.update(_get_env(defaults, "env", ctx))
    env.update(_get_env(raw, "env", ctx))
    return NodeSpec(name=name, executable=executable, package=package, entry=entry,
                    namespace=namespace, params=tuple(params), parameters=parameters,
                    remaps=tuple(remaps), respawn=respawn, respawn_delay=float(delay),
                    required=required, args=args, env=env)


def _check_params_file(path: Path, node_name: str, ctx: str, warnings: list[str]) -> None:
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise CellError(f"{ctx}: not valid YAML: {e}") from None
    if doc is None:
        warnings.append(f"{ctx}: parameter file is empty")
        return
    if not isinstance(doc, dict):
        raise CellError(f"{ctx}: a ROS 2 params file is a mapping '<node>: {{ros__parameters: ...}}'")
    for key, section in doc.items():
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise CellError(f"{ctx}: section {key!r} has no 'ros__parameters' mapping")
    if not _sections_for(doc, node_name):
        warnings.append(f"{ctx}: no section for node {node_name!r} (sections: {list(doc)}); "
                        f"the node would get none of these parameters")


def _sections_for(doc: dict, node_name: str) -> list[dict]:
    keys = (node_name, f"/{node_name}", "/**", "**", f"/**/{node_name}")
    return [doc[k]["ros__parameters"] or {} for k in keys if k in doc and isinstance(doc[k], dict)]


def _params_in_file(path: Path, node_name: str) -> set[str]:
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError):
        return set()
    if not isinstance(doc, dict):
        return set()
    names: set[str] = set()
    for section in _sections_for(doc, node_name):
        if isinstance(section, dict):
            names |= set(_flatten(section, str(path)))
    return names


# ------------------------------------------------------------------------------------------------
# what each launcher needs


def format_param_value(value: Any) -> str:
    """A value as `-p name:=VALUE` expects it (YAML, one line)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1 << 20).strip()
    if text.endswith("\n..."):
        text = text[: -len("\n...")]
    if text.endswith("..."):
        text = text[:-3].strip()
    return text


def ros_arguments(node: NodeSpec) -> list[str]:
    """ROS 2 command-line arguments for one node, as ``launch_ros`` would pass them.

    Params files first, then ``-p`` overrides (later wins, as with launch_ros' parameter list),
    then remaps. ``__node`` and ``__ns`` are set explicitly, like ``Node(name=..., namespace=...)``.
    """
    out = ["--ros-args", "-r", f"__node:={node.name}"]
    if node.namespace:
        out += ["-r", f"__ns:={node.namespace}"]
    for p in node.params:
        out += ["--params-file", str(p)]
    for k, v in node.parameters.items():
        out += ["-p", f"{k}:={format_param_value(v)}"]
    for src, dst in node.remaps:
        out += ["-r", f"{src}:={dst}"]
    return out + enclave_arguments(node)  # --enclave /disco/<node> under ROS_SECURITY_ENABLE=true


def launch_node_kwargs(node: NodeSpec, cwd: str | os.PathLike | None = None) -> dict[str, Any]:
    """Keyword arguments of ``launch_ros.actions.Node`` for one node of the description.

    ``cwd``: working directory of the process (the cell's ``base_dir``, as with ``disco up``, so
    relative paths in parameters such as ``models/...`` resolve the same way under both).
    ``required`` isn't a Node argument: the launch file adds ``on_exit=Shutdown()`` for it.
    """
    params: list[Any] = [str(p) for p in node.params]
    if node.parameters:
        params.append(dict(node.parameters))
    kwargs: dict[str, Any] = {
        "package": node.package,
        "executable": node.executable,
        "name": node.name,
        "parameters": params,
        "remappings": list(node.remaps),
        "respawn": node.respawn,
        "respawn_delay": node.respawn_delay,
        "output": "screen",
        "emulate_tty": True,
    }
    if cwd is not None:
        kwargs["cwd"] = str(cwd)
    if node.namespace:
        kwargs["namespace"] = node.namespace
    if node.args:
        kwargs["arguments"] = list(node.args)
    if node.env:
        kwargs["additional_env"] = dict(node.env)
    enclave = enclave_arguments(node)
    if enclave:
        kwargs["ros_arguments"] = enclave
    return kwargs


def resolve_entry(node: NodeSpec) -> str:
    """``module:function`` to run for a node: its ``entry``, else its package's console script."""
    if node.entry:
        return node.entry
    from importlib.metadata import entry_points

    want = _norm(node.package)
    found = [ep for ep in entry_points(group="console_scripts")
             if ep.name == node.executable and ep.dist is not None and _norm(ep.dist.name) == want]
    if found:
        return found[0].value.split("[")[0].strip()
    names = sorted(ep.name for ep in entry_points(group="console_scripts")
                   if ep.dist is not None and _norm(ep.dist.name) == want)
    raise CellError(
        f"node {node.name!r}: executable {node.executable!r} is not a console entry point of "
        f"package {node.package!r} (installed: {', '.join(names) or 'none - is it pip-installed?'})"
    )


# ------------------------------------------------------------------------------------------------
# helpers


def _norm(dist: str) -> str:
    return re.sub(r"[-_.]+", "_", dist).lower()


def _short(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(p)


def _resolve(base: Path, rel: str) -> Path:
    p = Path(os.path.expandvars(os.path.expanduser(rel)))
    return p if p.is_absolute() else (base / p).resolve()


def _no_unknown(d: dict, allowed: set[str], ctx: str) -> None:
    extra = sorted(set(map(str, d)) - allowed)
    if extra:
        raise CellError(f"{ctx}: unknown key(s) {', '.join(extra)}; allowed: {', '.join(sorted(allowed))}")


_MISSING = object()


def _get(d: dict, key: str, typ, ctx: str, default: Any = _MISSING) -> Any:
    if key not in d or d[key] is None:
        if default is _MISSING:
            raise CellError(f"{ctx}: {key}: missing")
        return default
    val = d[key]
    types = typ if isinstance(typ, tuple) else (typ,)
    # bool is an int: don't accept true for a number, nor 1 for a bool
    if (bool not in types and isinstance(val, bool)) or not isinstance(val, types):
        names = "/".join(t.__name__ for t in types)
        raise CellError(f"{ctx}: {key}: expected {names}, got {type(val).__name__} {val!r}")
    return val


def _get_list(d: dict, key: str, typ, ctx: str) -> list:
    val = d.get(key)
    if val is None:
        return []
    if not isinstance(val, list):
        raise CellError(f"{ctx}: {key}: expected a list, got {type(val).__name__} {val!r}")
    types = typ if isinstance(typ, tuple) else (typ,)
    for j, item in enumerate(val):
        if isinstance(item, bool) or not isinstance(item, types):
            raise CellError(f"{ctx}: {key}[{j}]: expected {'/'.join(t.__name__ for t in types)}, "
                            f"got {item!r}")
    return val


def _get_env(d: dict, key: str, ctx: str) -> dict[str, str]:
    val = _get(d, key, dict, ctx, {})
    out = {}
    for k, v in val.items():
        if not isinstance(k, str) or isinstance(v, (dict, list)) or v is None:
            raise CellError(f"{ctx}: {key}.{k}: environment values must be scalars")
        out[k] = expand_env(str(v).lower() if isinstance(v, bool) else str(v))
    return out


_ENV_REF = re.compile(r"\$\{(\w+)(?::-([^}]*))?\}")


def expand_env(text: str, environ: dict[str, str] | None = None) -> str:
    """``${NAME}`` and ``${NAME:-default}`` from the environment the cell is started from."""
    env = os.environ if environ is None else environ
    return _ENV_REF.sub(lambda m: env.get(m.group(1)) or (m.group(2) or ""), text)


_SCALARS = (bool, int, float, str)


def _flatten(d: dict, ctx: str, prefix: str = "") -> dict[str, Any]:
    """Nested parameter mapping -> dotted names (ROS 2 parameter namespaces)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if not isinstance(k, str) or not k:
            raise CellError(f"{ctx}: parameter name {k!r} must be a non-empty string")
        if isinstance(v, dict):
            out.update(_flatten(v, ctx, f"{name}."))
        elif isinstance(v, _SCALARS):
            out[name] = v
        elif isinstance(v, list) and all(isinstance(x, _SCALARS) for x in v):
            types = {type(x) for x in v}
            if len(types) > 1 and not types <= {int, float}:
                raise CellError(f"{ctx}: {name}: a parameter array holds one type, got {v!r}")
            out[name] = v
        else:
            raise CellError(f"{ctx}: {name}: {v!r} is not a ROS 2 parameter value "
                            f"(bool, int, float, string or an array of one of them)")
    return out


# ------------------------------------------------------------------------------------------------
# ROS 2 launch (used by disco_ros/launch/*.launch.py; imports launch/launch_ros only when called)


def launch_description(default_cell: str):
    """``LaunchDescription`` with a ``cell`` argument and one ``Node`` per node of that cell.

    ``ros2 launch disco_ros sim.launch.py [cell:=NAME_OR_PATH]``; the nodes are built when the
    launch runs (``OpaqueFunction``) so the argument can pick the description.
    """
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    return LaunchDescription([
        DeclareLaunchArgument("cell", default_value=default_cell,
                              description="cell description: a name under config/cells or a path"),
        OpaqueFunction(function=_launch_nodes),
    ])


def _launch_nodes(context, *args, **kwargs):
    from launch.actions import LogInfo, Shutdown
    from launch_ros.actions import Node

    cell = load_cell(context.launch_configurations["cell"])
    actions = [LogInfo(msg=f"[disco] cell {cell.name!r} from {cell.path}: "
                           f"{', '.join(n.name for n in cell.nodes)}")]
    actions += [LogInfo(msg=f"[disco] warning: {w}") for w in cell.warnings]
    for node in cell.nodes:
        kw = launch_node_kwargs(node, cwd=cell.base_dir)
        if node.required:
            kw["on_exit"] = Shutdown(reason=f"required node {node.name} exited")
        actions.append(Node(**kw))
    return actions
