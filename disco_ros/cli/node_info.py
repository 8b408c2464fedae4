"""`disco node info NODE`: what a node publishes, subscribes, serves and calls (like `ros2 node
info`): Subscribers, Publishers, Service Servers, Service Clients, Action Servers, Action Clients.
As in ROS 2, an action's internal topics and services (``<action>/_action/...``) are hidden and the
action is listed once under Action Servers / Action Clients."""
from __future__ import annotations

HELP = "show the publishers, subscribers, services and actions of a node"


def add_arguments(p) -> None:
    from disco_ros.cli._introspect import add_spin_time_argument

    p.add_argument("node_name", help="fully qualified node name, e.g. /capture")
    p.add_argument("--include-hidden", action="store_true",
                   help="also hidden topics and services (action internals included)")
    add_spin_time_argument(p, "the node")


def main(args) -> int:
    import sys
    import time

    from disco_ros.cli._introspect import (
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
