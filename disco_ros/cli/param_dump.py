"""`disco param dump NODE`: a node's parameters as ROS 2 params-file YAML (like `ros2 param dump`)."""
from __future__ import annotations

HELP = "print a node's parameters as params-file YAML (loadable with --params-file)"


def add_arguments(p) -> None:
    from disco_ros.cli._params import add_node_argument

    add_node_argument(p)


def main(args) -> int:
    import yaml

    from disco_ros.cli._introspect import cli_node, resolve
    from disco_ros.cli._params import call_param_service
    from disco_ros.runtime._param_services import msg_to_value

    out = {}
    with cli_node("param_dump", 0.0) as node:
        names = call_param_service(node, args.node_name, "list_parameters",
                                   lambda r: setattr(r, "depth", 0), args.timeout, "disco param dump")
        if names is None:
            return 1
        got = call_param_service(node, args.node_name, "get_parameters",
                                 lambda r: setattr(r, "names", list(names.result.names)), args.timeout,
                                 "disco param dump")
        if got is None:
            return 1
    for n, v in zip(names.result.names, got.values):
        out[n] = msg_to_value(v)
    print(yaml.safe_dump({resolve(args.node_name): {"ros__parameters": out}}, sort_keys=True), end="")
    return 0
