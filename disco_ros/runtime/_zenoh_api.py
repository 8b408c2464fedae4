"""Public names of the Zenoh backend (what ``rt.*`` resolves to without rclpy)."""
from ._common import (  # noqa: F401
    Clock,
    ClockType,
    DurabilityPolicy,
    Duration,
    Future,
    GraphEntity,
    HistoryPolicy,
    InvalidParameterValueException,
    LivelinessPolicy,
    Parameter,
    ParameterAlreadyDeclaredException,
    ParameterNotDeclaredException,
    ParameterType,
    QoSProfile,
    ReliabilityPolicy,
    Time,
    qos_profile_action_status_default,
    qos_profile_parameters,
    qos_profile_sensor_data,
    qos_profile_services_default,
    qos_profile_system_default,
)
from ._args import RosArgsError, remove_ros_args  # noqa: F401
from ._types import (  # noqa: F401
    InterfaceError,
    deserialize_message,
    get_interface,
    list_interfaces,
    serialize_message,
)
from ._zenoh import (  # noqa: F401
    BACKEND,
    Client,
    Node,
    ParameterDescriptor,
    Publisher,
    Service,
    SetParametersResult,
    Subscription,
    Timer,
    get_context,
    init,
    ok,
    shutdown,
    spin,
    spin_once,
    spin_until_future_complete,
    try_shutdown,
)
from ._action import (  # noqa: F401
    ActionClient,
    ActionServer,
    CancelResponse,
    ClientGoalHandle,
    GoalResponse,
    GoalStatus,
    ServerGoalHandle,
)

__all__ = [n for n in dir() if not n.startswith("_")]
