"""`disco service ...`: inspect and call services of a running cell.

- ``disco service call``: `disco service call NAME TYPE [VALUES]`: call a service with a YAML request (like ros2).
- ``disco service list``: services of the running cell (like `ros2 service list`).
"""
from __future__ import annotations

from disco_ros.introspect import add_spin_time_argument
from disco_cli.command import Command


GROUP_HELP = "inspect and call services of a running cell"


HELP_CALL = "call a service with a request given as YAML"


def add_call_arguments(p) -> None:
    p.add_argument("service_name", help="e.g. /disco/language_grasp")
    p.add_argument("service_type", help="e.g. disco_msgs/srv/LanguageGrasp")
    p.add_argument("values", nargs="?", default="{}",
                   help="request fields as YAML, e.g. \"{instruction: 'pick up the mug'}\"")
    p.add_argument("--timeout", type=float, default=30.0,
                   help="seconds to wait for the service and for its answer (default 30)")
    p.add_argument("--no-arr", action="store_true", help="don't print array contents")
    p.add_argument("--truncate-length", type=int, default=128)


HELP_LIST = "list the services of the running cell"


def add_list_arguments(p) -> None:
    p.add_argument("-t", "--show-types", action="store_true", help="also print each service's type")
    p.add_argument("-c", "--count-services", action="store_true", help="only print how many")
    p.add_argument("--include-hidden-services", action="store_true",
                   help="also hidden (_...) ones, e.g. action internals")
    add_spin_time_argument(p, "the services")


def service_call(args) -> int:
    import sys
    import time

    from disco_ros import runtime as rt
    from disco_ros.introspect import cli_node, message_from_yaml, resolve, to_yaml

    name = resolve(args.service_name)
    built = message_from_yaml("disco service call", "request", args.service_type, args.values,
                              make=lambda interface: interface.Request())
    if built is None:
        return 2
    srv, request = built
    with cli_node("service_call") as node:
        client = node.create_client(srv, name)
        print(f"requester: making request: {to_yaml(request, truncate=64).strip()}")
        start = time.monotonic()
        if not client.wait_for_service(timeout_sec=args.timeout):
            print(f"disco service call: service {name} not available within {args.timeout:g} s",
                  file=sys.stderr)
            return 1
        left = max(args.timeout - (time.monotonic() - start), 0.1)
        try:
            response = rt.call_service(client, request, timeout_sec=left)
        except rt.RuntimeCallError as e:
            print(f"disco service call: {e}", file=sys.stderr)
            return 1
        took = time.monotonic() - start
    trunc = args.truncate_length if args.truncate_length > 0 else None
    print(f"\nresponse ({took * 1000:.1f} ms):")
    print(to_yaml(response, truncate=trunc, no_arr=args.no_arr), end="")
    return 0


def service_list(args) -> int:
    from disco_ros.introspect import print_names_and_types

    return print_names_and_types("service", args, args.include_hidden_services, args.count_services)


COMMANDS = (
    Command("call", HELP_CALL, add_call_arguments, service_call),
    Command("list", HELP_LIST, add_list_arguments, service_list),
)
