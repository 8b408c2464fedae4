"""Backend-independent pieces of the Zenoh backend with rclpy names: QoS, time, futures, params."""
from __future__ import annotations

import enum
import functools
import logging
import os
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable


# ------------------------------------------------------------------------------------------------
# errors


class RuntimeCallError(RuntimeError):
    """A service or action call failed (base class)."""


class ServiceUnavailableError(RuntimeCallError, TimeoutError):
    """No server for the service/action appeared within the timeout."""


class ServiceTimeoutError(RuntimeCallError, TimeoutError):
    """The server did not answer within the timeout."""


class ServiceCallFailedError(RuntimeCallError):
    """The server answered with an error (its callback raised, or the request did not decode)."""


class GoalRejectedError(RuntimeCallError):
    """The action server rejected the goal."""


class ParameterNotDeclaredException(KeyError):
    pass


class ParameterAlreadyDeclaredException(KeyError):
    pass


class InvalidParameterValueException(ValueError):
    pass


# ------------------------------------------------------------------------------------------------
# QoS (rclpy.qos names and values)


class ReliabilityPolicy(enum.IntEnum):
    SYSTEM_DEFAULT = 0
    RELIABLE = 1
    BEST_EFFORT = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class DurabilityPolicy(enum.IntEnum):
    SYSTEM_DEFAULT = 0
    TRANSIENT_LOCAL = 1
    VOLATILE = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class HistoryPolicy(enum.IntEnum):
    SYSTEM_DEFAULT = 0
    KEEP_LAST = 1
    KEEP_ALL = 2
    UNKNOWN = 3


class LivelinessPolicy(enum.IntEnum):
    SYSTEM_DEFAULT = 0
    AUTOMATIC = 1
    MANUAL_BY_TOPIC = 3
    UNKNOWN = 4
    BEST_AVAILABLE = 5


class QoSProfile:
    """rclpy.qos.QoSProfile subset: history, depth, reliability, durability, liveliness."""

    def __init__(self, *, history=HistoryPolicy.KEEP_LAST, depth: int | None = None,
                 reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                 liveliness=LivelinessPolicy.AUTOMATIC, **_ignored: Any):
        self.history = HistoryPolicy(history)
        if depth is None:
            if self.history == HistoryPolicy.KEEP_LAST:
                raise TypeError("QoSProfile with KEEP_LAST history needs a depth")
            depth = 0
        self.depth = int(depth)
        self.reliability = ReliabilityPolicy(reliability)
        self.durability = DurabilityPolicy(durability)
        self.liveliness = LivelinessPolicy(liveliness)

    def __repr__(self) -> str:
        return (f"QoSProfile(history={self.history.name}, depth={self.depth}, "
                f"reliability={self.reliability.name}, durability={self.durability.name})")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, QoSProfile) and (self.history, self.depth, self.reliability,
                                                  self.durability) == (
            other.history, other.depth, other.reliability, other.durability)

    def normalized(self) -> "QoSProfile":
        """SYSTEM_DEFAULT / BEST_AVAILABLE resolved the way rmw_zenoh resolves them."""
        h = self.history if self.history in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL) else HistoryPolicy.KEEP_LAST
        r = self.reliability if self.reliability in (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT) else ReliabilityPolicy.RELIABLE
        d = self.durability if self.durability in (DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL) else DurabilityPolicy.VOLATILE
        depth = self.depth if self.depth > 0 else 42
        return QoSProfile(history=h, depth=depth, reliability=r, durability=d)

    def encode(self) -> str:
        """rmw_zenoh's QoS string in liveliness tokens (fields equal to its defaults left empty)."""
        q = self.normalized()
        rel = "" if q.reliability == ReliabilityPolicy.RELIABLE else str(int(q.reliability))
        dur = "" if q.durability == DurabilityPolicy.VOLATILE else str(int(q.durability))
        hist = "" if q.history == HistoryPolicy.KEEP_LAST else str(int(q.history))
        depth = str(q.depth) if q.history == HistoryPolicy.KEEP_LAST and q.depth != 42 else ""
        return f"{rel}:{dur}:{hist},{depth}:,:,:,,"

    @staticmethod
    def decode(text: str) -> "QoSProfile":
        try:
            rel, dur, hist = text.split(":")[:3]
            hk, _, hd = hist.partition(",")
            return QoSProfile(
                reliability=int(rel) if rel else ReliabilityPolicy.RELIABLE,
                durability=int(dur) if dur else DurabilityPolicy.VOLATILE,
                history=int(hk) if hk else HistoryPolicy.KEEP_LAST,
                depth=int(hd) if hd else 42)
        except (ValueError, TypeError):
            return QoSProfile(depth=42)


qos_profile_sensor_data = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                                     reliability=ReliabilityPolicy.BEST_EFFORT)
qos_profile_system_default = QoSProfile(history=HistoryPolicy.SYSTEM_DEFAULT, depth=0,
                                        reliability=ReliabilityPolicy.SYSTEM_DEFAULT,
                                        durability=DurabilityPolicy.SYSTEM_DEFAULT)
qos_profile_services_default = QoSProfile(depth=10)
qos_profile_parameters = QoSProfile(depth=1000)
qos_profile_action_status_default = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def qos_from(arg: Any) -> QoSProfile:
    if isinstance(arg, QoSProfile):
        return arg
    if isinstance(arg, int) and not isinstance(arg, bool):
        return QoSProfile(depth=arg)
    if hasattr(arg, "depth") and hasattr(arg, "reliability"):  # an rclpy QoSProfile
        return QoSProfile(history=int(arg.history), depth=arg.depth, reliability=int(arg.reliability),
                          durability=int(arg.durability))
    raise TypeError(f"qos_profile must be a QoSProfile or a depth, got {arg!r}")


# ------------------------------------------------------------------------------------------------
# time


@functools.total_ordering  # ordered by nanoseconds, like rclpy's
class Duration:
    def __init__(self, *, seconds: float = 0, nanoseconds: int = 0):
        self.nanoseconds = int(round(seconds * 1e9)) + int(nanoseconds)

    def __repr__(self) -> str:
        return f"Duration(nanoseconds={self.nanoseconds})"

    def __eq__(self, o: object) -> bool:
        return isinstance(o, Duration) and o.nanoseconds == self.nanoseconds

    def __lt__(self, o: "Duration") -> bool:
        return self.nanoseconds < o.nanoseconds

    def __hash__(self) -> int:
        return hash(self.nanoseconds)

    def to_msg(self):
        from ._types import get_interface
        s, ns = divmod(self.nanoseconds, 10**9)
        return get_interface("builtin_interfaces/msg/Duration")(sec=s, nanosec=ns)

    @classmethod
    def from_msg(cls, msg) -> "Duration":
        return cls(seconds=msg.sec, nanoseconds=msg.nanosec)


class ClockType(enum.IntEnum):
    UNINITIALIZED = 0
    ROS_TIME = 1
    SYSTEM_TIME = 2
    STEADY_TIME = 3


@functools.total_ordering
class Time:
    def __init__(self, *, seconds: float = 0, nanoseconds: int = 0, clock_type=ClockType.SYSTEM_TIME):
        self.nanoseconds = int(round(seconds * 1e9)) + int(nanoseconds)
        self.clock_type = clock_type

    def __repr__(self) -> str:
        return f"Time(nanoseconds={self.nanoseconds}, clock_type={ClockType(self.clock_type).name})"

    def seconds_nanoseconds(self) -> tuple[int, int]:
        return divmod(self.nanoseconds, 10**9)

    def to_msg(self):
        from ._types import get_interface
        s, ns = divmod(self.nanoseconds, 10**9)
        return get_interface("builtin_interfaces/msg/Time")(sec=s, nanosec=ns)

    @classmethod
    def from_msg(cls, msg, clock_type=ClockType.ROS_TIME) -> "Time":
        return cls(seconds=msg.sec, nanoseconds=msg.nanosec, clock_type=clock_type)

    def __sub__(self, other):
        if isinstance(other, Time):
            return Duration(nanoseconds=self.nanoseconds - other.nanoseconds)
        if isinstance(other, Duration):
            return Time(nanoseconds=self.nanoseconds - other.nanoseconds, clock_type=self.clock_type)
        return NotImplemented

    def __add__(self, other):
        if isinstance(other, Duration):
            return Time(nanoseconds=self.nanoseconds + other.nanoseconds, clock_type=self.clock_type)
        return NotImplemented

    __radd__ = __add__

    def __eq__(self, o: object) -> bool:
        return isinstance(o, Time) and o.nanoseconds == self.nanoseconds

    def __lt__(self, o: "Time") -> bool:
        return self.nanoseconds < o.nanoseconds

    def __hash__(self) -> int:
        return hash(self.nanoseconds)


class Clock:
    """ROS_TIME clock: system time, or the last /clock message while use_sim_time is true."""

    def __init__(self, clock_type=ClockType.ROS_TIME):
        self.clock_type = clock_type
        self._sim_ns: int | None = None
        self._use_sim = False
        self._cond = threading.Condition()
        self._sim_listeners: list = []  # timers created while use_sim_time is true

    @property
    def ros_time_is_active(self) -> bool:
        return self._use_sim

    def _set_sim(self, use: bool) -> None:
        self._use_sim = bool(use)

    def _on_clock(self, ns: int) -> None:
        with self._cond:
            self._sim_ns = ns
            self._cond.notify_all()
        for listener in list(self._sim_listeners):
            listener._on_sim_time(ns)

    def now(self) -> Time:
        if self._use_sim:
            return Time(nanoseconds=self._sim_ns or 0, clock_type=self.clock_type)
        return Time(nanoseconds=time.time_ns(), clock_type=self.clock_type)

    def sleep_for(self, duration: Duration | float) -> bool:
        ns = duration.nanoseconds if isinstance(duration, Duration) else int(duration * 1e9)
        return self.sleep_until(self.now() + Duration(nanoseconds=ns))

    def sleep_until(self, until: Time) -> bool:
        if not self._use_sim:
            dt = (until.nanoseconds - time.time_ns()) / 1e9
            if dt > 0:
                time.sleep(dt)
            return True
        with self._cond:
            while (self._sim_ns or 0) < until.nanoseconds:
                if not self._cond.wait(timeout=1.0) and not self._use_sim:
                    return False
        return True


# ------------------------------------------------------------------------------------------------
# futures


class Future:
    """rclpy.task.Future subset: result() returns None until done (non-blocking), plus wait()."""

    def __init__(self):
        self._done = threading.Event()
        self._result: Any = None
        self._exception: BaseException | None = None
        self._cancelled = False
        self._callbacks: list[Callable[["Future"], None]] = []
        self._lock = threading.Lock()

    def done(self) -> bool:
        return self._done.is_set()

    def cancelled(self) -> bool:
        return self._cancelled

    def cancel(self) -> None:
        with self._lock:
            if self._done.is_set():
                return
            self._cancelled = True
        self._finish()

    def result(self) -> Any:
        if self._exception is not None:
            raise self._exception
        return self._result

    def exception(self) -> BaseException | None:
        return self._exception

    def set_result(self, result: Any) -> None:
        with self._lock:
            if self._done.is_set():
                return
            self._result = result
        self._finish()

    def set_exception(self, exc: BaseException) -> None:
        with self._lock:
            if self._done.is_set():
                return
            self._exception = exc
        self._finish()

    def _finish(self) -> None:
        self._done.set()
        for cb in list(self._callbacks):
            try:
                cb(self)
            except Exception:  # noqa: BLE001
                logging.getLogger("disco_ros.runtime").exception("future done-callback raised")

    def add_done_callback(self, cb: Callable[["Future"], None]) -> None:
        with self._lock:
            if not self._done.is_set():
                self._callbacks.append(cb)
                return
        cb(self)

    def wait(self, timeout_sec: float | None = None) -> bool:
        return self._done.wait(timeout_sec)

    def __await__(self):  # pragma: no cover - convenience
        while not self.done():
            yield
        return self.result()


# ------------------------------------------------------------------------------------------------
# parameters


class ParameterType(enum.IntEnum):
    PARAMETER_NOT_SET = 0
    PARAMETER_BOOL = 1
    PARAMETER_INTEGER = 2
    PARAMETER_DOUBLE = 3
    PARAMETER_STRING = 4
    PARAMETER_BYTE_ARRAY = 5
    PARAMETER_BOOL_ARRAY = 6
    PARAMETER_INTEGER_ARRAY = 7
    PARAMETER_DOUBLE_ARRAY = 8
    PARAMETER_STRING_ARRAY = 9


def _ptype(value: Any) -> ParameterType:
    if value is None:
        return ParameterType.PARAMETER_NOT_SET
    if isinstance(value, bool):
        return ParameterType.PARAMETER_BOOL
    if isinstance(value, int):
        return ParameterType.PARAMETER_INTEGER
    if isinstance(value, float):
        return ParameterType.PARAMETER_DOUBLE
    if isinstance(value, str):
        return ParameterType.PARAMETER_STRING
    if isinstance(value, (bytes, bytearray)):
        return ParameterType.PARAMETER_BYTE_ARRAY
    if isinstance(value, (list, tuple)):
        if all(isinstance(v, bool) for v in value) and value:
            return ParameterType.PARAMETER_BOOL_ARRAY
        if all(isinstance(v, int) and not isinstance(v, bool) for v in value) and value:
            return ParameterType.PARAMETER_INTEGER_ARRAY
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value) and value:
            return ParameterType.PARAMETER_DOUBLE_ARRAY
        if all(isinstance(v, str) for v in value):
            return ParameterType.PARAMETER_STRING_ARRAY
    raise InvalidParameterValueException(f"unsupported parameter value {value!r}")


class Parameter:
    Type = ParameterType

    def __init__(self, name: str, type_: Any = None, value: Any = None):
        if type_ is not None and not isinstance(type_, ParameterType) and value is None:
            value, type_ = type_, None  # Parameter(name, value) convenience
        self.name = name
        self.value = value
        self.type_ = ParameterType(type_) if type_ is not None else _ptype(value)

    def __repr__(self) -> str:
        return f"Parameter({self.name!r}, {self.type_.name}, {self.value!r})"

    def get_parameter_value(self):  # pragma: no cover - rclpy compat
        return self.value


def coerce_param(name: str, default: Any, value: Any) -> Any:
    """Override `value` against the declared default's type (int -> float widening allowed)."""
    if default is None or value is None:
        return value
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, (list, tuple)) and default and isinstance(default[0], float) \
            and isinstance(value, (list, tuple)):
        return [float(v) for v in value]
    if type(default) is not type(value) and not (isinstance(default, (list, tuple))
                                                  and isinstance(value, (list, tuple))):
        raise InvalidParameterValueException(
            f"parameter {name!r}: override {value!r} ({type(value).__name__}) does not match the "
            f"declared type {type(default).__name__}")
    return value


# ------------------------------------------------------------------------------------------------
# logging


_LEVELS = {"debug": logging.DEBUG, "info": logging.INFO, "warn": logging.WARNING,
           "warning": logging.WARNING, "error": logging.ERROR, "fatal": logging.CRITICAL}


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        lvl = {"WARNING": "WARN", "CRITICAL": "FATAL"}.get(record.levelname, record.levelname)
        name = record.name[4:] if record.name.startswith("ros.") else record.name
        return f"[{lvl}] [{record.created:.6f}] [{name}]: {record.getMessage()}" + (
            "\n" + self.formatException(record.exc_info) if record.exc_info else "")


def setup_logging(level: str | None = None) -> None:
    root = logging.getLogger("ros")
    if not root.handlers:
        h = logging.StreamHandler(sys.stderr)
        h.setFormatter(_Formatter())
        root.addHandler(h)
        root.propagate = False
    root.setLevel(_LEVELS.get((level or os.environ.get("DISCO_LOG_LEVEL", "info")).lower(), logging.INFO))


class RcutilsLogger:
    """rclpy-style logger: debug/info/warn/warning/error/fatal, plus *_once via once=True."""

    def __init__(self, name: str):
        self.name = name
        self._log = logging.getLogger("ros." + name if name else "ros")
        self._once: set[str] = set()
        self._throttle: dict[tuple, float] = {}

    def get_child(self, suffix: str) -> "RcutilsLogger":
        return RcutilsLogger(f"{self.name}.{suffix}")

    def _emit(self, level: int, msg: str, once: bool = False, throttle_duration_sec: float | None = None,
              skip_first: bool = False, **_kw: Any) -> bool:
        if once:
            if msg in self._once:
                return False
            self._once.add(msg)
        if throttle_duration_sec or skip_first:
            import inspect

            frame = inspect.currentframe()
            caller = frame.f_back.f_back if frame and frame.f_back else None
            site = (caller.f_code.co_filename, caller.f_lineno) if caller else (msg, 0)
            now = time.monotonic()
            last = self._throttle.get(site)
            self._throttle[site] = last if last is not None and throttle_duration_sec and \
                now - last < throttle_duration_sec else now
            if last is None and skip_first:
                return False
            if last is not None and throttle_duration_sec and now - last < throttle_duration_sec:
                return False
        self._log.log(level, "%s", msg)
        return True

    def set_level(self, level) -> None:
        self._log.setLevel(level if isinstance(level, int) else _LEVELS.get(str(level).lower(), logging.INFO))

    def debug(self, msg, **kw): return self._emit(logging.DEBUG, str(msg), **kw)
    def info(self, msg, **kw): return self._emit(logging.INFO, str(msg), **kw)
    def warn(self, msg, **kw): return self._emit(logging.WARNING, str(msg), **kw)
    warning = warn
    def error(self, msg, **kw): return self._emit(logging.ERROR, str(msg), **kw)
    def fatal(self, msg, **kw): return self._emit(logging.CRITICAL, str(msg), **kw)

    def exception(self, msg) -> None:
        self._log.error("%s", msg, exc_info=True)


@dataclass
class GraphEntity:
    """One liveliness token of the ROS graph."""

    kind: str          # NN, MP, MS, SS, SC
    zid: str
    node_id: str
    entity_id: str
    enclave: str
    namespace: str
    node: str
    name: str = ""     # topic/service (fully qualified)
    type: str = ""     # ROS type name
    type_hash: str = ""
    qos: str = ""
