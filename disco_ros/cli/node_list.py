"""`disco node list`: nodes of the running cell (like `ros2 node list`)."""
from __future__ import annotations

HELP = "list the nodes of the running cell"


def add_arguments(p) -> None:
    p.add_argument("-a", "--all", action="store_true", help="also hidden nodes (names starting _)")
    p.add_argument("-c", "--count-nodes", action="store_true", help="only print how many")
    p.add_argument("--spin-time", type=float, default=0.5,
                   help="seconds to wait for graph discovery (default 0.5)")


def main(args) -> int:
    from disco_ros.cli._introspect import cli_node, is_hidden

    with cli_node("node_list", args.spin_time) as node:
        me = node.get_fully_qualified_name()
        names = sorted({f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()})
    names = [n for n in names if n != me and (args.all or not is_hidden(n))]
    if args.count_nodes:
        print(len(names))
        return 0
    for n in names:
        print(n)
    return 0
