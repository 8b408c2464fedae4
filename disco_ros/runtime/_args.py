"""ROS 2 command-line arguments, parameter files and name resolution (backend independent).

Parses what rcl parses from ``--ros-args ... [--]``:
``-r/--remap [node:]from:=to`` (incl. ``__node:=``, ``__ns:=``), ``-p/--param [node:]name:=value``
(value parsed as YAML), ``--params-file FILE``, ``--log-level [name:=]level``, ``--enclave``.
"""
from __future__ import annotations

import fnmatch
from dataclasses import dataclass, field
from typing import Any

import yaml


class RosArgsError(ValueError):
    """Malformed --ros-args."""


@dataclass
class RosArgs:
    remaps: list[tuple[str | None, str, str]] = field(default_factory=list)  # (node, from, to)
    params: list[tuple[str | None, str, Any]] = field(default_factory=list)  # (node, name, value)
    params_files: list[str] = field(default_factory=list)
    log_level: str | None = None
    enclave: str | None = None
    unparsed: list[str] = field(default_factory=list)  # non-ROS arguments

    def extend(self, other: "RosArgs") -> "RosArgs":
        return RosArgs(self.remaps + other.remaps, self.params + other.params,
                       self.params_files + other.params_files, other.log_level or self.log_level,
                       other.enclave or self.enclave, self.unparsed + other.unparsed)


def _split_rule(rule: str, flag: str) -> tuple[str | None, str, str]:
    if ":=" not in rule:
        raise RosArgsError(f"{flag} expects [node:]name:=value, got {rule!r}")
    lhs, rhs = rule.split(":=", 1)
    node = None
    if ":" in lhs:
        node, lhs = lhs.split(":", 1)
    if not lhs:
        raise RosArgsError(f"{flag} rule {rule!r} has an empty name")
    return node, lhs, rhs


def parse_yaml_value(text: str) -> Any:
    try:
        return yaml.safe_load(text) if text != "" else ""
    except yaml.YAMLError:
        return text


def parse_ros_args(argv: list[str] | None) -> RosArgs:
    """Split argv (without program name or with it: argv[0] is kept as unparsed) into ROS args."""
    out = RosArgs()
    if not argv:
        return out
    i, n, in_ros = 0, len(argv), False
    while i < n:
        a = argv[i]
        if a == "--ros-args":
            in_ros = True
        elif in_ros and a == "--":
            in_ros = False
        elif not in_ros:
            out.unparsed.append(a)
        else:
            def nxt() -> str:
                if i + 1 >= n:
                    raise RosArgsError(f"{a} needs a value")
                return argv[i + 1]
            if a in ("-r", "--remap"):
                out.remaps.append(_split_rule(nxt(), a)); i += 1
            elif a in ("-p", "--param"):
                node, name, val = _split_rule(nxt(), a)
                out.params.append((node, name, parse_yaml_value(val))); i += 1
            elif a == "--params-file":
                out.params_files.append(nxt()); i += 1
            elif a == "--log-level":
                v = nxt(); i += 1
                out.log_level = v.split(":=", 1)[-1]
            elif a in ("-e", "--enclave"):
                out.enclave = nxt(); i += 1
            elif a in ("--disable-rosout-logs", "--enable-rosout-logs", "--disable-stdout-logs",
                       "--enable-stdout-logs", "--disable-external-lib-logs",
                       "--enable-external-lib-logs"):
                pass
            elif a == "--log-config-file":
                i += 1
            else:
                raise RosArgsError(f"unknown ROS argument {a!r}")
        i += 1
    return out


def remove_ros_args(argv: list[str]) -> list[str]:
    return parse_ros_args(argv).unparsed


def _flatten(prefix: str, d: Any, out: dict[str, Any]) -> None:
    if isinstance(d, dict):
        for k, v in d.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = d


def load_params_file(path: str, node_fqn: str) -> dict[str, Any]:
    """Parameters for node `node_fqn` (``/ns/name``) from a ROS 2 params-file YAML.

    Keys may be the node name, the fully qualified name, or wildcards (``/**``, ``/ns/*``);
    later, more specific entries win as in rcl.
    """
    try:
        with open(path) as f:
            doc = yaml.safe_load(f) or {}
    except OSError as exc:
        raise RosArgsError(f"cannot read params file {path!r}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise RosArgsError(f"params file {path!r} is not valid YAML: {exc}") from exc
    if not isinstance(doc, dict):
        raise RosArgsError(f"params file {path!r}: top level must be a mapping of node names")
    out: dict[str, Any] = {}
    name = node_fqn.rsplit("/", 1)[-1]

    def matches(key: str) -> bool:
        key = str(key)
        if key in (name, node_fqn, node_fqn.lstrip("/")):
            return True
        if not key.startswith("/"):
            key = "/" + key
        pattern = key.replace("/**", "\x00").replace("*", "[!/]*").replace("\x00", "*")
        return fnmatch.fnmatchcase(node_fqn, pattern)

    def collect(d: dict, prefix: str) -> None:
        for key, val in d.items():
            if not isinstance(val, dict):
                continue
            if "ros__parameters" in val:
                full = f"{prefix}/{key}".replace("//", "/") if prefix else str(key)
                if matches(full):
                    params = val["ros__parameters"] or {}
                    if not isinstance(params, dict):
                        raise RosArgsError(f"{path}: ros__parameters of {full!r} must be a mapping")
                    flat: dict[str, Any] = {}
                    _flatten("", params, flat)
                    out.update(flat)
            else:  # namespace level
                collect(val, f"{prefix}/{key}" if prefix or not str(key).startswith("/") else str(key))

    collect(doc, "")
    return out


# -------------------------------------------------------------------------------------------------
# names


def _valid_token(t: str) -> bool:
    return bool(t) and (t[0].isalpha() or t[0] == "_") and all(c.isalnum() or c == "_" for c in t)


def normalize_namespace(ns: str | None) -> str:
    if not ns:
        return "/"
    if not ns.startswith("/"):
        ns = "/" + ns
    if len(ns) > 1:
        ns = ns.rstrip("/")
    for tok in ns.split("/")[1:]:
        if tok and not _valid_token(tok):
            raise ValueError(f"invalid namespace {ns!r}")
    return ns


def expand_name(name: str, node_name: str, namespace: str) -> str:
    """rcl_expand_topic_name: ``~`` -> /ns/node, relative -> /ns/name, absolute unchanged."""
    if not name:
        raise ValueError("topic/service name must not be empty")
    ns = normalize_namespace(namespace)
    if name.startswith("~"):
        base = f"{ns.rstrip('/')}/{node_name}"
        rest = name[1:].lstrip("/")
        name = f"{base}/{rest}" if rest else base
    elif not name.startswith("/"):
        name = f"{ns.rstrip('/')}/{name}"
    name = name.rstrip("/") or "/"
    for tok in name.split("/")[1:]:
        if not _valid_token(tok.replace("{", "").replace("}", "")):
            raise ValueError(f"invalid topic/service name {name!r} (token {tok!r})")
    return name


class NameResolver:
    """Applies remap rules to a node's expanded names (node name and namespace remaps too)."""

    def __init__(self, args: RosArgs, node_name: str, namespace: str):
        self.node_name, self.namespace = node_name, normalize_namespace(namespace)
        rules = [r for r in args.remaps if r[0] in (None, node_name)]
        for node, frm, to in rules:
            if frm == "__node" or frm == "__name":
                self.node_name = to
            elif frm == "__ns":
                self.namespace = normalize_namespace(to)
        self.rules = [(node, frm, to) for node, frm, to in rules if not frm.startswith("__")]

    def resolve(self, name: str) -> str:
        expanded = expand_name(name, self.node_name, self.namespace)
        for node, frm, to in self.rules:
            if node is not None and node != self.node_name:
                continue
            try:
                if expand_name(frm, self.node_name, self.namespace) == expanded:
                    return expand_name(to, self.node_name, self.namespace)
            except ValueError:
                continue
        return expanded
