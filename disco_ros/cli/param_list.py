"""`disco param list NODE`: a node's declared parameters (like `ros2 param list NODE`)."""
from __future__ import annotations

HELP = "list the parameters of a node"


def add_arguments(p) -> None:
    from disco_ros.cli._params import add_node_argument

    add_node_argument(p)
    p.add_argument("--prefix", action="append", default=[], help="only names under this prefix")


def main(args) -> int:
    from disco_ros.cli._introspect import cli_node
    from disco_ros.cli._params import call_param_service

    def fill(req):
        req.prefixes, req.depth = list(args.prefix), 0  # depth 0: DEPTH_RECURSIVE

    with cli_node("param_list") as node:
        res = call_param_service(node, args.node_name, "list_parameters", fill, args.timeout, "disco param list")
    if res is None:
        return 1
    for n in sorted(res.result.names):
        print(f"  {n}")
    return 0
