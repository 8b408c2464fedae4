"""`disco node ...`: inspect nodes of a running cell.

- ``disco node info``: `disco node info NODE`: what a node publishes, subscribes, serves and calls (like `ros2 node
- ``disco node list``: nodes of the running cell (like `ros2 node list`).
"""
from __future__ import annotations

from disco_ros.introspect import add_spin_time_argument
from disco_cli.command import Command


GROUP_HELP = "inspect nodes of a running cell"


HELP_INFO = "show the publishers, subscribers, services and actions of a node"


def add_info_arguments(p) -> None:
    p.add_argument("node_name", help="fully qualified node name, e.g. /capture")
    p.add_argument("--include-hidden", action="store_true",
                   help="also hidden topics and services (action internals included)")
    add_spin_time_argument(p, "the node")


HELP_LIST = "list the nodes of the running cell"


def add_list_arguments(p) -> None:
    p.add_argument("-a", "--all", action="store_true", help="also hidden nodes (names starting _)")
    p.add_argument("-c", "--count-nodes", action="store_true", help="only print how many")
    add_spin_time_argument(p, "the nodes")


def node_info(args) -> int:
    import sys
    import time

    from disco_ros.introspect import (
        QUIET_S, cli_node, is_hidden, node_endpoints, node_fqns, resolve, settle, wait_for)

    fqn = resolve(args.node_name)
    with cli_node("node_info") as node:
        start = time.monotonic()
        if not wait_for(lambda: fqn in node_fqns(node), args.spin_time):
            known = sorted(k for k in node_fqns(node) if not is_hidden(k))
            print(f"disco node info: no node {fqn} in the graph (nodes: {', '.join(known) or 'none'})",
                  file=sys.stderr)
            return 1
        # its endpoints are discovered after the node itself: wait until they stop changing
        left = max(args.spin_time - (time.monotonic() - start), QUIET_S)
        groups = settle(lambda: node_endpoints(node, fqn), left,
                        ready=lambda g: any(g.values()))
    print(fqn)
    for title, items in groups.items():
        print(f"  {title}:")
        shown = [f"    {name}: {', '.join(types)}" for name, types in items
                 if args.include_hidden or not is_hidden(name)]
        print(*shown, sep="\n")  # an empty section prints an empty line, as ros2 node info does
    return 0


def node_list(args) -> int:
    from disco_ros.introspect import cli_node, is_hidden, node_fqns, settled_graph

    with cli_node("node_list") as node:
        settled_graph(node, args.spin_time)
        names = sorted(n for n in node_fqns(node) if args.all or not is_hidden(n))
    if args.count_nodes:
        print(len(names))
        return 0
    for n in names:
        print(n)
    return 0


COMMANDS = (
    Command("info", HELP_INFO, add_info_arguments, node_info),
    Command("list", HELP_LIST, add_list_arguments, node_list),
)
