"""`disco service list`: services of the running cell (like `ros2 service list`)."""
from __future__ import annotations

HELP = "list the services of the running cell"


def add_arguments(p) -> None:
    from disco_ros.cli._introspect import add_spin_time_argument

    p.add_argument("-t", "--show-types", action="store_true", help="also print each service's type")
    p.add_argument("-c", "--count-services", action="store_true", help="only print how many")
    p.add_argument("--include-hidden-services", action="store_true",
                   help="also hidden (_...) ones, e.g. action internals")
    add_spin_time_argument(p, "the services")


def main(args) -> int:
    from disco_ros.cli._introspect import print_names_and_types

    return print_names_and_types("service", args, args.include_hidden_services, args.count_services)
