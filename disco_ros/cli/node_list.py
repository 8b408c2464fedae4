"""`disco node list`: nodes of the running cell (like `ros2 node list`)."""
from __future__ import annotations

HELP = "list the nodes of the running cell"


def add_arguments(p) -> None:
    from disco_ros.cli._introspect import add_spin_time_argument

    p.add_argument("-a", "--all", action="store_true", help="also hidden nodes (names starting _)")
    p.add_argument("-c", "--count-nodes", action="store_true", help="only print how many")
    add_spin_time_argument(p, "the nodes")


def main(args) -> int:
    from disco_ros.cli._introspect import cli_node, is_hidden, node_fqns, settled_graph

    with cli_node("node_list") as node:
        settled_graph(node, args.spin_time)
        names = sorted(n for n in node_fqns(node) if args.all or not is_hidden(n))
    if args.count_nodes:
        print(len(names))
        return 0
    for n in names:
        print(n)
    return 0
