"""rclpy backend: a thin pass-through so nodes are ordinary rclpy nodes on a Jazzy machine.

Differences hidden here: Node uses a ReentrantCallbackGroup by default (so a service callback can
call another service while a MultiThreadedExecutor spins), spin() uses a MultiThreadedExecutor
and returns normally on Ctrl-C/SIGTERM, get_interface() uses rosidl_runtime_py.
"""
from __future__ import annotations

import rclpy
import rclpy.node
from rclpy.action import ActionClient as _ActionClient
from rclpy.action import ActionServer as _ActionServer
from rclpy.action import CancelResponse, GoalResponse  # noqa: F401
from rclpy.action.client import ClientGoalHandle  # noqa: F401
from rclpy.action.server import ServerGoalHandle  # noqa: F401
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType  # noqa: F401
from rclpy.duration import Duration  # noqa: F401
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.exceptions import (  # noqa: F401
    InvalidParameterValueException,
    ParameterAlreadyDeclaredException,
    ParameterNotDeclaredException,
)
from rclpy.parameter import Parameter  # noqa: F401
from rclpy.qos import (  # noqa: F401
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_action_status_default,
    qos_profile_parameters,
    qos_profile_sensor_data,
    qos_profile_services_default,
    qos_profile_system_default,
)
from rclpy.serialization import deserialize_message, serialize_message  # noqa: F401
from rclpy.task import Future  # noqa: F401
from rclpy.time import Time  # noqa: F401
from rclpy.utilities import remove_ros_args  # noqa: F401
from rosidl_runtime_py.utilities import get_interface  # noqa: F401

try:
    from action_msgs.msg import GoalStatus  # noqa: F401
except ImportError:  # pragma: no cover
    GoalStatus = None
try:
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult  # noqa: F401
except ImportError:  # pragma: no cover
    ParameterDescriptor = SetParametersResult = None

BACKEND = "rclpy"
init = rclpy.init
ok = rclpy.ok
try_shutdown = rclpy.try_shutdown


def shutdown(*, context=None) -> None:
    """rclpy.try_shutdown: after Ctrl-C rclpy's signal handler may already have shut down."""
    rclpy.try_shutdown(context=context)

spin_once = rclpy.spin_once
spin_until_future_complete = rclpy.spin_until_future_complete


class Node(rclpy.node.Node):
    """rclpy Node whose entities default to one ReentrantCallbackGroup."""

    def __init__(self, node_name: str, **kwargs):
        super().__init__(node_name, **kwargs)
        self._rt_group = ReentrantCallbackGroup()

    def create_subscription(self, *args, callback_group=None, **kwargs):
        return super().create_subscription(*args, callback_group=callback_group or self._rt_group, **kwargs)

    def create_service(self, *args, callback_group=None, **kwargs):
        return super().create_service(*args, callback_group=callback_group or self._rt_group, **kwargs)

    def create_client(self, *args, callback_group=None, **kwargs):
        return super().create_client(*args, callback_group=callback_group or self._rt_group, **kwargs)

    def create_timer(self, timer_period_sec, callback, callback_group=None, **kwargs):
        return super().create_timer(timer_period_sec, callback,
                                    callback_group=callback_group or self._rt_group, **kwargs)


def ActionServer(node, action_type, action_name, execute_callback, **kwargs):  # noqa: N802
    kwargs.setdefault("callback_group", getattr(node, "_rt_group", None) or ReentrantCallbackGroup())
    return _ActionServer(node, action_type, action_name, execute_callback, **kwargs)


def ActionClient(node, action_type, action_name, **kwargs):  # noqa: N802
    kwargs.setdefault("callback_group", getattr(node, "_rt_group", None) or ReentrantCallbackGroup())
    client = _ActionClient(node, action_type, action_name, **kwargs)
    client.action_name = action_name
    return client


def spin(node=None, executor=None) -> None:
    """Spin `node` on a MultiThreadedExecutor; Ctrl-C / SIGTERM return normally."""
    executor = executor or MultiThreadedExecutor()
    if node is not None:
        executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            executor.remove_node(node)
