"""Shared client side of `disco param ...`: one call to a node's rcl_interfaces parameter service."""
from __future__ import annotations

import sys
from typing import Any


def call_param_service(node: Any, target: str, service: str, fill, timeout: float, command: str) -> Any:
    """Call `<target>/<service>` (rcl_interfaces/srv/<Service>) with a request `fill` completes;
    the response, or None after printing why not."""
    from disco_ros import runtime as rt
    from disco_ros.cli._introspect import resolve
    from disco_ros.runtime._param_services import service_type

    srv = rt.get_interface(service_type(service))
    name = f"{resolve(target).rstrip('/')}/{service}"
    client = node.create_client(srv, name)
    if not client.wait_for_service(timeout_sec=timeout):
        print(f"{command}: node {resolve(target)} not found (no {name} within {timeout:g} s)", file=sys.stderr)
        return None
    req = srv.Request()
    fill(req)
    try:
        return rt.call_service(client, req, timeout_sec=timeout)
    except rt.RuntimeCallError as e:
        print(f"{command}: {e}", file=sys.stderr)
        return None


def add_node_argument(p) -> None:
    p.add_argument("node_name", help="e.g. /grasp_sampler")
    p.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the node (default 5)")
