"""`disco param ...`: list, get, set and dump the parameters of a running node.

- ``disco param dump``: `disco param dump NODE`: a node's parameters as ROS 2 params-file YAML (like `ros2 param dump`):
- ``disco param get``: `disco param get NODE NAME`: one parameter's type and value (like `ros2 param get`).
- ``disco param list``: `disco param list NODE`: a node's declared parameters (like `ros2 param list NODE`).
- ``disco param set``: `disco param set NODE NAME VALUE`: set a parameter, VALUE read as YAML (like `ros2 param set`).
"""
from __future__ import annotations

from disco_ros.param_client import add_node_argument
from disco_cli.command import Command


GROUP_HELP = "list, get, set and dump the parameters of a running node"


HELP_DUMP = "print a node's parameters as params-file YAML (loadable with --params-file)"


def add_dump_arguments(p) -> None:
    add_node_argument(p)


HELP_GET = "print a parameter of a node"


def add_get_arguments(p) -> None:
    add_node_argument(p)
    p.add_argument("parameter_name")


HELP_LIST = "list the parameters of a node"


def add_list_arguments(p) -> None:
    add_node_argument(p)
    p.add_argument("--prefix", action="append", default=[], help="only names under this prefix")


HELP_SET = "set a parameter of a node (the value is read as YAML: 0.1, true, [1, 2], text)"


def add_set_arguments(p) -> None:
    add_node_argument(p)
    p.add_argument("parameter_name")
    p.add_argument("value", help="YAML, e.g. 0.05, true, '[0.2, 0.8]', disco")


def _insert(tree: dict, name: str, value) -> None:
    """ros2 param dump's nesting of dotted names; a name that clashes stays flat."""
    *parents, leaf = name.split(".")
    node = tree
    for part in parents:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            tree[name] = value
            return
        node = child
    if isinstance(node.get(leaf), dict):
        tree[name] = value
    else:
        node[leaf] = value


def param_dump(args) -> int:
    import yaml

    from disco_ros.introspect import cli_node, resolve
    from disco_ros.param_client import call_param_service, python_value

    with cli_node("param_dump") as node:
        names = call_param_service(node, args.node_name, "list_parameters",
                                   lambda r: setattr(r, "depth", 0), args.timeout, "disco param dump")
        if names is None:
            return 1
        wanted = sorted(names.result.names)
        got = call_param_service(node, args.node_name, "get_parameters",
                                 lambda r: setattr(r, "names", wanted), args.timeout, "disco param dump")
        if got is None:
            return 1
    params: dict = {}
    for n, v in zip(wanted, got.values):
        _insert(params, n, python_value(v))
    print(yaml.safe_dump({resolve(args.node_name): {"ros__parameters": params}}, sort_keys=True), end="")
    return 0


def param_get(args) -> int:
    import sys

    from disco_ros.introspect import cli_node
    from disco_ros.param_client import call_param_service, get_line

    def fill(req):
        req.names = [args.parameter_name]

    with cli_node("param_get") as node:
        res = call_param_service(node, args.node_name, "get_parameters", fill, args.timeout, "disco param get")
    if res is None:
        return 1
    # an undeclared name: rclpy answers no values at all, rclcpp a NOT_SET value
    line = get_line(res.values[0]) if res.values else None
    if line is None:
        print(f"disco param get: parameter {args.parameter_name!r} is not set on {args.node_name}",
              file=sys.stderr)
        return 1
    print(line)
    return 0


def param_list(args) -> int:
    from disco_ros.introspect import cli_node
    from disco_ros.param_client import call_param_service

    def fill(req):
        req.prefixes, req.depth = list(args.prefix), 0  # depth 0: DEPTH_RECURSIVE

    with cli_node("param_list") as node:
        res = call_param_service(node, args.node_name, "list_parameters", fill, args.timeout, "disco param list")
    if res is None:
        return 1
    for n in sorted(res.result.names):
        print(f"  {n}")
    return 0


def _widen(value, declared: int):
    """The ParameterValue for a YAML value, ints widened to the declared double (array)."""
    from rcl_interfaces.msg import ParameterType, ParameterValue

    if declared == ParameterType.PARAMETER_DOUBLE and type(value) is int:
        return ParameterValue(type=declared, double_value=float(value))
    if (declared == ParameterType.PARAMETER_DOUBLE_ARRAY and isinstance(value, list) and value
            and all(type(v) in (int, float) for v in value)):
        return ParameterValue(type=declared, double_array_value=[float(v) for v in value])
    return None


def param_set(args) -> int:
    import sys

    import yaml
    from rcl_interfaces.msg import Parameter
    from rclpy.parameter import get_parameter_value

    from disco_ros.introspect import cli_node
    from disco_ros.param_client import call_param_service

    try:
        value_msg = get_parameter_value(args.value)  # what ros2 param set does: YAML -> type
        value = yaml.safe_load(args.value)
    except yaml.YAMLError as e:
        print(f"disco param set: value {args.value!r} is not valid YAML: {e}", file=sys.stderr)
        return 2

    def fill_types(req):
        req.names = [args.parameter_name]

    with cli_node("param_set") as node:
        types = call_param_service(node, args.node_name, "get_parameter_types", fill_types,
                                   args.timeout, "disco param set")
        if types is None:
            return 1
        declared = int(types.types[0]) if types.types else 0  # 0: PARAMETER_NOT_SET
        value_msg = _widen(value, declared) or value_msg

        def fill(req):
            req.parameters = [Parameter(name=args.parameter_name, value=value_msg)]

        res = call_param_service(node, args.node_name, "set_parameters", fill, args.timeout,
                                 "disco param set")
    if res is None:
        return 1
    r = res.results[0]
    if not r.successful:
        reason = r.reason
        if declared == 0:  # rclpy's reason names no parameter ("undeclared parameter(s): []")
            reason += f"{'; ' if reason else ''}{args.parameter_name!r} is not declared on {args.node_name}"
        print("Setting parameter failed" + (f": {reason}" if reason else ""), file=sys.stderr)
        return 1
    print("Set parameter successful" + (f": {r.reason}" if r.reason else ""))
    return 0


COMMANDS = (
    Command("dump", HELP_DUMP, add_dump_arguments, param_dump),
    Command("get", HELP_GET, add_get_arguments, param_get),
    Command("list", HELP_LIST, add_list_arguments, param_list),
    Command("set", HELP_SET, add_set_arguments, param_set),
)
