"""`disco node info NODE`: a node's publishers, subscribers and services (like `ros2 node info`)."""
from __future__ import annotations

HELP = "show the publishers, subscribers and services of a node"


def add_arguments(p) -> None:
    p.add_argument("node_name", help="fully qualified node name, e.g. /capture")
    p.add_argument("--include-hidden", action="store_true", help="also hidden topics/services")
    p.add_argument("--spin-time", type=float, default=0.5)


def main(args) -> int:
    import sys

    from disco_ros.cli._introspect import cli_node, is_hidden, node_endpoints, resolve

    fqn = resolve(args.node_name)
    with cli_node("node_info", args.spin_time) as node:
        known = {f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()}
        if fqn not in known:
            print(f"disco node info: no node {fqn} in the graph (nodes: "
                  f"{', '.join(sorted(k for k in known if not is_hidden(k))) or 'none'})",
                  file=sys.stderr)
            return 1
        groups = node_endpoints(node, fqn)
    print(fqn)
    for title, items in groups.items():
        print(f"  {title}:")
        for name, types in items:
            if args.include_hidden or not is_hidden(name):
                print(f"    {name}: {', '.join(types)}")
    return 0
