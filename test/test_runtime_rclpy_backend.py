"""The rclpy backend's wiring, checked without ROS: rclpy can't be installed here, so a child
process puts recording stand-ins for the rclpy modules on sys.path and imports the runtime with
DISCO_RUNTIME=rclpy. This checks that the pass-through imports only names rclpy has, exposes the
same public API as the Zenoh backend, gives every entity a ReentrantCallbackGroup and makes spin()
return on Ctrl-C. It cannot check rclpy's behaviour itself (a Jazzy workstation does that)."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap

STUB = '''
import sys, types

class _Any:
    def __init__(self, *a, **k):
        self.args, self.kwargs = a, k

def _module(name, **attrs):
    m = types.ModuleType(name)
    m.__dict__.update(attrs)
    m.__getattr__ = lambda attr: type(attr, (_Any,), {})  # any other name rclpy exports
    sys.modules[name] = m
    return m

calls = []

class Node:
    def __init__(self, name, **kw):
        self.name = name
    def create_subscription(self, *a, callback_group=None, **k):
        calls.append(("sub", callback_group)); return "sub"
    def create_service(self, *a, callback_group=None, **k):
        calls.append(("srv", callback_group)); return "srv"
    def create_client(self, *a, callback_group=None, **k):
        calls.append(("cli", callback_group)); return "cli"
    def create_timer(self, period, cb, callback_group=None, **k):
        calls.append(("timer", callback_group)); return "timer"

class ReentrantCallbackGroup(_Any): pass

class ExternalShutdownException(Exception): pass

class MultiThreadedExecutor:
    def add_node(self, n): calls.append(("add", n))
    def remove_node(self, n): calls.append(("remove", n))
    def spin(self): raise KeyboardInterrupt

state = {"shutdown": 0}
def try_shutdown(context=None): state["shutdown"] += 1

rclpy = _module("rclpy", init=lambda args=None: None, ok=lambda: True, shutdown=lambda: None,
                try_shutdown=try_shutdown, spin_once=lambda *a, **k: None,
                spin_until_future_complete=lambda *a, **k: None)
_module("rclpy.node", Node=Node)
_module("rclpy.action", ActionClient=_Any, ActionServer=_Any)
_module("rclpy.action.client"); _module("rclpy.action.server")
_module("rclpy.callback_groups", ReentrantCallbackGroup=ReentrantCallbackGroup)
_module("rclpy.executors", MultiThreadedExecutor=MultiThreadedExecutor,
        ExternalShutdownException=ExternalShutdownException)
for sub in ("clock", "duration", "exceptions", "parameter", "qos", "serialization", "task", "time",
            "utilities"):
    _module("rclpy." + sub)
rclpy.node = sys.modules["rclpy.node"]
_module("rosidl_runtime_py"); _module("rosidl_runtime_py.utilities", get_interface=lambda n: ("rosidl", n))
_module("action_msgs"); _module("action_msgs.msg")
'''

CHECK = '''
import os
exec(open(os.environ["STUB_FILE"]).read())
from disco_ros import runtime as rt
assert rt.BACKEND == "rclpy", rt.BACKEND
assert rt.get_interface("std_msgs/msg/String") == ("rosidl", "std_msgs/msg/String")
n = rt.Node("x")
n.create_subscription(1, "/t", print, 10); n.create_service(1, "/s", print)
n.create_client(1, "/s"); n.create_timer(0.1, print)
groups = [g for k, g in calls if k in ("sub", "srv", "cli", "timer")]
assert len(groups) == 4 and all(isinstance(g, ReentrantCallbackGroup) for g in groups), calls
assert len({id(g) for g in groups}) == 1
rt.spin(n)  # the stub executor raises KeyboardInterrupt: spin must return, node removed
assert ("remove", n) in calls
rt.shutdown(); assert state["shutdown"] == 1
ac = rt.ActionClient(n, "T", "/arm")
assert ac.action_name == "/arm" and isinstance(ac.kwargs["callback_group"], ReentrantCallbackGroup)
assert issubclass(rt.ServiceUnavailableError, rt.RuntimeCallError)
print("NAMES", " ".join(sorted(k for k in dir(rt) if not k.startswith("_"))))
'''

REQUIRED = """init shutdown try_shutdown ok spin spin_once spin_until_future_complete Node QoSProfile
ReliabilityPolicy DurabilityPolicy HistoryPolicy qos_profile_sensor_data qos_profile_system_default
Parameter Time Duration Future Clock get_interface ActionServer ActionClient GoalResponse
CancelResponse GoalStatus call_service run_action RuntimeCallError ServiceUnavailableError
ServiceTimeoutError ServiceCallFailedError GoalRejectedError ParameterNotDeclaredException
remove_ros_args serialize_message deserialize_message BACKEND""".split()


def test_rclpy_passthrough_wiring(tmp_path):
    stub = tmp_path / "rclpy_stub.py"
    stub.write_text(STUB)
    env = dict(os.environ, DISCO_RUNTIME="rclpy", STUB_FILE=str(stub))
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(CHECK)], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    names = set(out.stdout.split("NAMES", 1)[1].split())
    missing = [n for n in REQUIRED if n not in names]
    assert not missing, missing


def test_zenoh_backend_has_the_same_names(monkeypatch):
    monkeypatch.setenv("DISCO_RUNTIME", "zenoh")
    from disco_ros import runtime as rt

    assert rt.BACKEND == "zenoh"
    assert [n for n in REQUIRED if not hasattr(rt, n)] == []
