"""`disco param get NODE NAME`: one parameter's type and value (like `ros2 param get`)."""
from __future__ import annotations

HELP = "print a parameter of a node"


def add_arguments(p) -> None:
    from disco_ros.cli._params import add_node_argument

    add_node_argument(p)
    p.add_argument("parameter_name")


def main(args) -> int:
    import sys

    from disco_ros.cli._introspect import cli_node
    from disco_ros.cli._params import call_param_service, get_line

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
