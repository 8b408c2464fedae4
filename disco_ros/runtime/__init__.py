"""What our rclpy nodes need that rclpy itself lacks, and nothing else.

The nodes are ordinary rclpy nodes (``rclpy.node.Node``, rclpy executors, callback groups,
parameters and ``rclpy.action``) on ROS 2 Jazzy's Fast DDS. This package adds:

- ``call_service`` / ``run_action``: a blocking call with one timeout from a node that another
  thread spins, raising a specific error for "no server", "no answer in time" and "rejected";
- ``init`` / ``init_node_process`` / ``spin`` / ``spin_node``: ``rclpy.init`` with the cell's Fast
  DDS profile applied (in a node's process, signals stop it from the main thread alone), a
  MultiThreadedExecutor that returns normally on Ctrl-C / SIGTERM, and a node's whole ``main()``;
- ``declare_parameters`` / ``parameter_values``: a node's parameters declared from one dict of
  defaults (read-only ones, read at start-up, refused by ``ros2 param set``; numeric ones with a
  range rclpy enforces) and read back;
  ``declare_read_only`` for a single one;
- ``non_finite_fields`` / ``guard_success``: no SUCCESS answer carries a NaN or an infinity;
- ``get_interface``: ``"pkg/msg/Name"`` -> the generated class (rosidl_runtime_py is not on PyPI).

See docs/runtime.md.
"""
from .calls import (  # noqa: F401
    GoalRejectedError,
    RuntimeCallError,
    ServiceCallFailedError,
    ServiceTimeoutError,
    ServiceUnavailableError,
    call_service,
    endpoint_process_gone,
    live_endpoints,
    own_host_id,
    reached_server_alive,
    run_action,
    service_servers,
)
from .finite import guard_success, non_finite_fields  # noqa: F401
from .interfaces import get_interface, interface_name  # noqa: F401
from .parameters import declare_parameters, declare_read_only, parameter_descriptor, parameter_values  # noqa: F401
from .process import (  # noqa: F401
    background_spin,
    init,
    init_node_process,
    release_freed_memory,
    shutdown,
    spin,
    spin_node,
)

__all__ = [
    "GoalRejectedError", "RuntimeCallError", "ServiceCallFailedError", "ServiceTimeoutError",
    "ServiceUnavailableError", "background_spin", "call_service", "declare_parameters", "declare_read_only",
    "get_interface", "guard_success", "init", "init_node_process", "interface_name", "live_endpoints", "own_host_id", "endpoint_process_gone", "non_finite_fields", "parameter_descriptor", "parameter_values", "reached_server_alive",
    "release_freed_memory", "run_action", "service_servers", "shutdown", "spin", "spin_node",
]
