"""`disco param set NODE NAME VALUE`: set a parameter, VALUE read as YAML (like `ros2 param set`)."""
from __future__ import annotations

HELP = "set a parameter of a node (the value is read as YAML: 0.1, true, [1, 2], text)"


def add_arguments(p) -> None:
    from disco_ros.cli._params import add_node_argument

    add_node_argument(p)
    p.add_argument("parameter_name")
    p.add_argument("value", help="YAML, e.g. 0.05, true, '[0.2, 0.8]', disco")


def main(args) -> int:
    import sys

    import yaml

    from disco_ros import runtime as rt
    from disco_ros.cli._introspect import cli_node
    from disco_ros.cli._params import call_param_service
    from disco_ros.runtime._common import InvalidParameterValueException
    from disco_ros.runtime._param_services import value_to_msg

    try:
        value = yaml.safe_load(args.value)
        msg = value_to_msg(value)
    except (yaml.YAMLError, InvalidParameterValueException) as e:
        print(f"disco param set: value {args.value!r}: {e}", file=sys.stderr)
        return 2
    Param = rt.get_interface("rcl_interfaces/msg/Parameter")

    def fill(req):
        req.parameters = [Param(name=args.parameter_name, value=msg)]

    with cli_node("param_set", 0.0) as node:
        res = call_param_service(node, args.node_name, "set_parameters", fill, args.timeout, "disco param set")
    if res is None:
        return 1
    r = res.results[0]
    if not r.successful:
        print(f"Setting parameter failed: {r.reason}", file=sys.stderr)
        return 1
    print("Set parameter successful")
    return 0
