"""`disco service list`: services of the running cell (like `ros2 service list`)."""
from __future__ import annotations

HELP = "list the services of the running cell"


def add_arguments(p) -> None:
    p.add_argument("-t", "--show-types", action="store_true", help="also print each service's type")
    p.add_argument("-c", "--count-services", action="store_true", help="only print how many")
    p.add_argument("--include-hidden-services", action="store_true", help="also hidden (_...) ones")
    p.add_argument("--spin-time", type=float, default=0.5,
                   help="seconds to wait for graph discovery (default 0.5)")


def main(args) -> int:
    from disco_ros.cli._introspect import cli_node, names_and_types

    with cli_node("service_list", args.spin_time) as node:
        items = names_and_types(node, "service", args.include_hidden_services)
    if args.count_services:
        print(len(items))
        return 0
    for name, types in items:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0
