"""Zenoh backend: rclpy-like nodes speaking rmw_zenoh_cpp's wire format (see docs/runtime.md).

Wire mapping (rmw_zenoh_cpp, Jazzy):
- data key ``<domain>/<fully qualified name without leading slash>/<dds type>/<RIHS01 hash>``;
- attachment on every sample / query / reply: int64 sequence number, int64 source timestamp (ns),
  then the 16-byte source GID as zenoh's serializer writes a 16-element byte array (LEB128 length
  byte 0x10 + bytes): 33 bytes, little endian;
- services: queryable (complete) on the service key; clients ``get`` with target ALL_COMPLETE and
  no consolidation; the reply echoes the request's sequence number and GID;
- graph: liveliness tokens ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<NN|MP|MS|SS|SC>/
  <enclave>/<namespace>/<node>[/<name>/<dds type>/<hash>/<qos>]`` with ``/`` mangled to ``%``;
- TRANSIENT_LOCAL: zenoh AdvancedPublisher with a cache of `depth` samples + publisher detection,
  AdvancedSubscriber with history (late joiners query the cache), as rmw_zenoh does.
"""
from __future__ import annotations

import atexit
import heapq
import itertools
import os
import signal
import struct
import sys
import threading
import time
import traceback
from collections import deque
from typing import Any, Callable

import zenoh

from . import _types
from ._args import NameResolver, RosArgs, load_params_file, parse_ros_args
from ._param_services import ParameterServices
from ._common import (
    Clock,
    ClockType,
    Future,
    GraphEntity,
    HistoryPolicy,
    DurabilityPolicy,
    Parameter,
    ParameterAlreadyDeclaredException,
    ParameterNotDeclaredException,
    QoSProfile,
    RcutilsLogger,
    ReliabilityPolicy,
    ServiceCallFailedError,
    ServiceTimeoutError,
    ServiceUnavailableError,
    coerce_param,
    qos_from,
    qos_profile_services_default,
    setup_logging,
)

BACKEND = "zenoh"
_ATT = struct.Struct("<qqB16s")
_INFINITE_QUERY_S = 7 * 24 * 3600.0  # rmw_zenoh sends service queries with an "infinite" timeout

try:
    import xxhash

    def _gid(key: str) -> bytes:
        """rmw_zenoh's GID: XXH3-128 of the liveliness key, low 64 bits then high (native order)."""
        h = xxhash.xxh3_128(key.encode()).intdigest()
        return (h & (2**64 - 1)).to_bytes(8, sys.byteorder) + (h >> 64).to_bytes(8, sys.byteorder)
except ImportError:  # pragma: no cover
    import hashlib

    def _gid(key: str) -> bytes:
        return hashlib.blake2b(key.encode(), digest_size=16).digest()


def pack_attachment(seq: int, gid: bytes, ts: int | None = None) -> bytes:
    return _ATT.pack(seq, time.time_ns() if ts is None else ts, 16, gid)


def unpack_attachment(raw: bytes) -> tuple[int, int, bytes]:
    """Jazzy/Kilted layout (33 bytes, GID with its length byte) or the newer one without it (32)."""
    if len(raw) == 32:
        seq, ts, gid = struct.unpack("<qq16s", raw)
        return seq, ts, gid
    if len(raw) < _ATT.size:
        raise ValueError(f"attachment has {len(raw)} bytes, expected {_ATT.size}")
    seq, ts, n, gid = _ATT.unpack_from(raw)
    if n != 16:
        raise ValueError(f"attachment gid length {n}, expected 16")
    return seq, ts, gid


def _matching(entity: Any) -> bool | None:
    """Zenoh's own view: does a publisher/querier have a matching subscriber/queryable yet?
    None when the entity cannot tell (AdvancedPublisher)."""
    try:
        ms = entity.matching_status
    except Exception:  # noqa: BLE001
        return None
    return bool(getattr(ms, "matching", ms))


def _env_number(name: str, default: str, kind: type = float) -> Any:
    """Numeric environment variable (>= 0); a bad value is an error naming the variable."""
    text = os.environ.get(name, "").strip() or default
    try:
        value = kind(text)
    except ValueError:
        value = None
    if value is None or not value >= 0:
        raise ValueError(f"{name}={text!r}: expected {'an integer' if kind is int else 'a number'} >= 0")
    return value


def _mangle(name: str) -> str:
    return name.replace("/", "%")


def _unmangle(name: str) -> str:
    return name.replace("%", "/")


# ------------------------------------------------------------------------------------------------
# configuration


def _apply_overrides(cfg: "zenoh.Config", text: str | None) -> None:
    """ZENOH_CONFIG_OVERRIDE: ``key/path=json5value;key2=value2`` (rmw_zenoh's syntax)."""
    if not text:
        return
    for item in text.split(";"):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise ValueError(f"ZENOH_CONFIG_OVERRIDE item {item!r} is not key=value")
        key, value = item.split("=", 1)
        cfg.insert_json5(key.strip(), value.strip())


_SESSION_DEFAULTS = {
    "mode": '"peer"',
    "connect/endpoints": '["tcp/localhost:7447"]',
    "listen/endpoints": '["tcp/localhost:0"]',
    "scouting/multicast/enabled": "false",
    "scouting/gossip/target": '{"router": ["router", "peer"], "peer": ["router"]}',
    "timestamping/enabled": '{"router": true, "peer": true, "client": true}',
    "queries_default_timeout": "60000",
}

ROUTER_DEFAULTS = {
    "mode": '"router"',
    "listen/endpoints": '["tcp/[::]:7447"]',
    "scouting/multicast/enabled": "false",
    "timestamping/enabled": '{"router": true, "peer": true, "client": true}',
}


def make_config(kind: str = "session") -> "zenoh.Config":
    """Session/router config as rmw_zenoh builds it: file from *_CONFIG_URI or the defaults,
    then ZENOH_CONFIG_OVERRIDE."""
    env = "ZENOH_SESSION_CONFIG_URI" if kind == "session" else "ZENOH_ROUTER_CONFIG_URI"
    uri = os.environ.get(env)
    if uri:
        cfg = zenoh.Config.from_file(uri)
    else:
        cfg = zenoh.Config()
        for k, v in (_SESSION_DEFAULTS if kind == "session" else ROUTER_DEFAULTS).items():
            cfg.insert_json5(k, v)
    _apply_overrides(cfg, os.environ.get("ZENOH_CONFIG_OVERRIDE"))
    return cfg


# ------------------------------------------------------------------------------------------------
# executor: worker threads; subscriptions/timers run one callback at a time each (in order),
# service requests run concurrently, so a callback may block on another service.


class _Executor:
    def __init__(self, workers: int = 2, max_workers: int = 32):
        self._initial = max(1, workers)
        self._q: deque = deque()
        self._cv = threading.Condition()
        self._workers = 0
        self._idle = 0
        self._max = max_workers
        self._started = False
        self._stop = False

    def start(self) -> None:
        with self._cv:
            if self._started:
                return
            self._started = True
            for _ in range(self._initial):
                self._spawn()
            if self._q:
                self._cv.notify_all()

    def _spawn(self) -> None:
        self._workers += 1
        threading.Thread(target=self._run, name=f"rt-worker-{self._workers}", daemon=True).start()

    def submit(self, fn: Callable[[], None]) -> None:
        with self._cv:
            self._q.append(fn)
            if self._started and self._idle == 0 and self._workers < self._max:
                self._spawn()
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                self._idle += 1
                while not self._q and not self._stop:
                    self._cv.wait()
                self._idle -= 1
                if self._stop:
                    return
                fn = self._q.popleft()
            try:
                fn()
            except Exception:  # noqa: BLE001
                traceback.print_exc()

    def stop(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify_all()


class _Serial:
    """Per-entity queue: keeps order, runs one item at a time, bounded like KEEP_LAST(depth)."""

    def __init__(self, executor: _Executor, handler: Callable[[Any], None], depth: int):
        self._ex = executor
        self._handler = handler
        self._items: deque = deque(maxlen=depth if depth > 0 else None)
        self._lock = threading.Lock()
        self._scheduled = False

    def push(self, item: Any) -> None:
        with self._lock:
            self._items.append(item)
            if self._scheduled:
                return
            self._scheduled = True
        self._ex.submit(self._drain)

    def _drain(self) -> None:
        while True:
            with self._lock:
                if not self._items:
                    self._scheduled = False
                    return
                item = self._items.popleft()
            self._handler(item)


# ------------------------------------------------------------------------------------------------
# graph cache from liveliness tokens


class _Graph:
    def __init__(self, ctx: "Context"):
        self.ctx = ctx
        self._tokens: dict[str, GraphEntity] = {}
        self._warned: set[tuple] = set()
        self._cv = threading.Condition()
        key = f"@ros2_lv/{ctx.domain_id}/**"
        self._sub = ctx.session.liveliness().declare_subscriber(key, self._on_sample, history=True)
        try:
            for reply in ctx.session.liveliness().get(key, timeout=2.0):
                if reply.ok is not None:
                    self._add(str(reply.ok.key_expr))
        except Exception:  # noqa: BLE001
            pass

    @staticmethod
    def parse(key: str) -> GraphEntity | None:
        p = key.split("/")
        if len(p) < 9 or p[0] != "@ros2_lv":
            return None
        ent = GraphEntity(kind=p[5], zid=p[2], node_id=p[3], entity_id=p[4], enclave=_unmangle(p[6]),
                          namespace=_unmangle(p[7]) or "/", node=p[8])
        if len(p) >= 13:
            ent.name = _unmangle(p[9])
            ent.type = _types.ros_type_name(p[10])
            ent.type_hash = p[11]
            ent.qos = p[12]
        return ent

    def _add(self, key: str) -> None:
        ent = self.parse(key)
        if ent is None:
            return
        with self._cv:
            self._tokens[key] = ent
            self._cv.notify_all()
        if ent.kind in ("MP", "MS", "SS", "SC"):
            self._check_types(ent)

    def _check_types(self, ent: GraphEntity) -> None:
        """Warn (once per pair) when another process uses one of our names with another type:
        rmw_zenoh puts type and hash in the key, so such peers silently never match."""
        for node in list(self.ctx.nodes):
            for mine in list(node._entities):
                self.check_pair(mine, ent)

    _PEERS = {"MP": ("MS",), "MS": ("MP",), "SS": ("SC",), "SC": ("SS",)}

    def check_pair(self, mine: "_Entity", ent: GraphEntity) -> None:
        if ent.kind not in self._PEERS or mine.kind not in self._PEERS[ent.kind]:
            return
        if mine.resolved_name != ent.name or mine.type_hash == ent.type_hash:
            return
        pair = tuple(sorted((mine.type_hash, ent.type_hash))) + (ent.name,)
        if pair in self._warned:
            return
        self._warned.add(pair)
        mine.node.get_logger().warn(
            f"{ent.name}: node {ent.node!r} uses type {ent.type} ({ent.type_hash[:15]}...) "
            f"but this node uses {mine.typename} ({mine.type_hash[:15]}...); they will not "
            "communicate (different definitions of the type?)")

    def _on_sample(self, sample: "zenoh.Sample") -> None:
        key = str(sample.key_expr)
        if sample.kind == zenoh.SampleKind.PUT:
            self._add(key)
        else:
            with self._cv:
                self._tokens.pop(key, None)
                self._cv.notify_all()

    def entities(self, kind: str | None = None) -> list[GraphEntity]:
        with self._cv:
            return [e for e in self._tokens.values() if kind is None or e.kind == kind]

    def wait_for(self, pred: Callable[[list[GraphEntity]], bool], timeout: float | None) -> bool:
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cv:
            while True:
                if pred(list(self._tokens.values())):
                    return True
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return False
                self._cv.wait(timeout=0.5 if left is None else min(left, 0.5))

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except Exception:  # noqa: BLE001
            pass


# ------------------------------------------------------------------------------------------------
# context


class Context:
    def __init__(self, args: RosArgs, domain_id: int | None = None):
        self.args = args
        # every setting is read before the session opens, so a bad one leaves nothing running
        self.domain_id = int(domain_id) if domain_id is not None else _env_number("ROS_DOMAIN_ID", "0", int)
        wait_s = _env_number("DISCO_ROUTER_WAIT_S", "3")
        workers = _env_number("DISCO_EXECUTOR_THREADS", "2", int)
        setup_logging(args.log_level)
        self.session = zenoh.open(make_config("session"))
        self.zid = str(self.session.zid())
        # like rmw_zenoh's router check: give the connection to the router a moment before the
        # graph is read, so tokens that already exist are seen (a late router still works)
        deadline = time.monotonic() + wait_s
        while not self.session.info.routers_zid() and time.monotonic() < deadline:
            time.sleep(0.02)
        self._ids = itertools.count()
        self.nodes: list["Node"] = []  # before the graph: its liveliness callbacks read it at once
        self.executor = _Executor(workers)
        self.graph = _Graph(self)
        self.timers = _TimerThread(self)
        self._shutdown = threading.Event()  # requested (rt.shutdown, SIGINT/SIGTERM while spinning)
        self._closed = False  # resources released
        self._lock = threading.Lock()
        self.enclave = args.enclave or "/"
        if not self.session.info.routers_zid() and os.environ.get("DISCO_WARN_NO_ROUTER", "1") == "1":
            RcutilsLogger("rt").warn(
                f"no Zenoh router reachable after {wait_s:g} s (start one with `disco router`); "
                "continuing, nodes connect when it appears")

    def next_id(self) -> int:
        return next(self._ids)

    def ok(self) -> bool:
        return not self._shutdown.is_set()

    def shutdown(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._shutdown.set()
        for n in list(self.nodes):
            try:
                n.destroy_node()
            except Exception:  # noqa: BLE001
                pass
        self.timers.stop()
        self.executor.stop()
        self.graph.close()
        try:
            self.session.close()
        except Exception:  # noqa: BLE001
            pass


_CTX: Context | None = None
_CTX_LOCK = threading.Lock()
_SPINNING = threading.Event()


def _atexit() -> None:
    # close the zenoh session before interpreter teardown (an open session can hang the exit)
    if _CTX is not None:
        _CTX.shutdown()


# zenoh-python runs Python callbacks on non-daemon threads that live as long as the entities, and
# the interpreter joins non-daemon threads *before* atexit handlers run: a script that ends (or
# dies of an exception) without rt.shutdown() would hang. threading's own pre-join hook runs first.
try:
    threading._register_atexit(_atexit)  # type: ignore[attr-defined]
except (AttributeError, RuntimeError):  # pragma: no cover
    atexit.register(_atexit)


def init(*, args: list[str] | None = None, context: Any = None, domain_id: int | None = None,
         signal_handler_options: Any = None) -> Context:
    """Parse --ros-args from `args` (default sys.argv), open the Zenoh session, install
    SIGINT/SIGTERM handlers that stop spin()."""
    global _CTX
    with _CTX_LOCK:
        if _CTX is not None and _CTX.ok():
            raise RuntimeError("rt.init() called twice without rt.shutdown()")
        if _CTX is not None:
            _CTX.shutdown()  # a context stopped by a signal: release it before opening a new one
        parsed = parse_ros_args(list(sys.argv if args is None else args))
        _CTX = Context(parsed, domain_id)
    if threading.current_thread() is threading.main_thread():
        _install_signal_handlers()
    return _CTX


def _install_signal_handlers() -> None:
    def handler(signum, frame):  # noqa: ARG001
        if _SPINNING.is_set():
            if _CTX is not None:
                _CTX._shutdown.set()
        elif signum == signal.SIGINT:
            raise KeyboardInterrupt
        else:
            raise SystemExit(128 + signum)

    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(sig, handler)
        except (ValueError, OSError):
            pass


def get_context(auto: bool = True) -> Context:
    global _CTX
    if _CTX is None or _CTX._closed:
        if not auto:
            raise RuntimeError("rt.init() has not been called")
        with _CTX_LOCK:
            if _CTX is None or _CTX._closed:
                _CTX = Context(parse_ros_args([]))
    return _CTX


def ok(context: Any = None) -> bool:
    return _CTX is not None and _CTX.ok()


def shutdown(*, context: Any = None) -> None:
    global _CTX
    if _CTX is not None:
        _CTX.shutdown()


def try_shutdown(*, context: Any = None) -> None:
    shutdown()


def spin(node: "Node | None" = None, executor: Any = None) -> None:
    """Run callbacks on worker threads until shutdown or SIGINT/SIGTERM; returns normally."""
    ctx = get_context()
    ctx.executor.start()
    _SPINNING.set()
    try:
        while not ctx._shutdown.wait(0.2):
            pass
    finally:
        _SPINNING.clear()


def spin_once(node: "Node | None" = None, *, executor: Any = None, timeout_sec: float | None = None) -> None:
    ctx = get_context()
    ctx.executor.start()
    time.sleep(0.01 if timeout_sec is None else min(max(timeout_sec, 0.0), 0.1))


def spin_until_future_complete(node: "Node | None", future: Future, executor: Any = None,
                               timeout_sec: float | None = None) -> None:
    ctx = get_context()
    ctx.executor.start()
    _SPINNING.set()
    try:
        deadline = None if timeout_sec is None else time.monotonic() + timeout_sec
        while not future.done() and ctx.ok():
            left = 0.2 if deadline is None else min(0.2, deadline - time.monotonic())
            if left <= 0:
                return
            future.wait(left)
    finally:
        _SPINNING.clear()


# ------------------------------------------------------------------------------------------------
# timers


class _TimerThread:
    def __init__(self, ctx: Context):
        self.ctx = ctx
        self._heap: list = []
        self._cv = threading.Condition()
        self._stop = False
        self._seq = itertools.count()
        self._thread: threading.Thread | None = None

    def add(self, timer: "Timer") -> None:
        with self._cv:
            heapq.heappush(self._heap, (timer._next, next(self._seq), timer))
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="rt-timers", daemon=True)
                self._thread.start()
            self._cv.notify()

    def _run(self) -> None:
        with self._cv:
            while not self._stop:
                if not self._heap:
                    self._cv.wait()
                    continue
                t_next, _, timer = self._heap[0]
                now = time.monotonic()
                if t_next > now:
                    self._cv.wait(t_next - now)
                    continue
                heapq.heappop(self._heap)
                if timer._canceled:
                    continue
                timer._fire()
                timer._next = max(timer._next + timer._period, time.monotonic())
                heapq.heappush(self._heap, (timer._next, next(self._seq), timer))

    def stop(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify_all()


class Timer:
    def __init__(self, node: "Node", period: float, callback: Callable[[], Any]):
        if not period > 0:  # also NaN
            raise ValueError(f"timer period must be > 0 s, got {period!r}")
        self._node = node
        self._period = float(period)
        self.timer_period_ns = int(period * 1e9)
        self.callback = callback
        self._canceled = False
        self._busy = threading.Lock()
        self._next = time.monotonic() + self._period
        # with use_sim_time the period is measured on /clock, as rclpy timers use the ROS clock
        self._sim = node.get_clock().ros_time_is_active
        self._sim_next: int | None = None
        if self._sim:
            node.get_clock()._sim_listeners.append(self)
        else:
            node._ctx.timers.add(self)

    def _on_sim_time(self, ns: int) -> None:
        if self._canceled:
            return
        if self._sim_next is None or ns < self._sim_next - self.timer_period_ns:  # start / clock reset
            self._sim_next = ns + self.timer_period_ns
        elif ns >= self._sim_next:
            self._sim_next = max(self._sim_next + self.timer_period_ns, ns)
            self._fire()

    def _fire(self) -> None:
        if not self._busy.acquire(blocking=False):
            return  # previous call still running: skip this period

        def run() -> None:
            try:
                if not self._canceled:
                    self.callback()
            except Exception:  # noqa: BLE001
                self._node.get_logger().error(f"timer callback raised:\n{traceback.format_exc()}")
            finally:
                self._busy.release()

        self._node._ctx.executor.submit(run)

    def cancel(self) -> None:
        self._canceled = True

    def is_canceled(self) -> bool:
        return self._canceled

    def reset(self) -> None:
        was_canceled = self._canceled
        self._canceled = False
        if self._sim:
            self._sim_next = None
            return
        self._next = time.monotonic() + self._period
        if was_canceled:
            self._node._ctx.timers.add(self)

    def destroy(self) -> None:
        self.cancel()


# ------------------------------------------------------------------------------------------------
# entities


class _Entity:
    kind = ""

    def __init__(self, node: "Node", name: str, typename: str, qos: QoSProfile):
        self.node = node
        self._ctx = node._ctx
        self.resolved_name = name
        self.typename = typename
        self.qos = qos.normalized()
        self.dds_type = _types.dds_type_name(typename)
        self.type_hash = _types.type_hash(typename)
        self.entity_id = self._ctx.next_id()
        self.key = f"{self._ctx.domain_id}/{name.lstrip('/')}/{self.dds_type}/{self.type_hash}"
        self.token_key = "/".join([
            "@ros2_lv", str(self._ctx.domain_id), self._ctx.zid, str(node._node_id), str(self.entity_id),
            self.kind, _mangle(self._ctx.enclave), _mangle(node.get_namespace()), node.get_name(),
            _mangle(name), self.dds_type, self.type_hash, self.qos.encode()])
        self.gid = _gid(self.token_key)
        self._token = None

    def _declare_token(self) -> None:
        self._token = self._ctx.session.liveliness().declare_token(self.token_key)
        for ent in self._ctx.graph.entities():  # peers that were there before us
            self._ctx.graph.check_pair(self, ent)

    @property
    def topic_name(self) -> str:
        return self.resolved_name

    @property
    def srv_name(self) -> str:
        return self.resolved_name

    def destroy(self) -> None:
        for attr in ("_token", "_zpub", "_zsub", "_zq"):
            obj = getattr(self, attr, None)
            if obj is not None:
                try:
                    obj.undeclare()
                except Exception:  # noqa: BLE001
                    pass
                setattr(self, attr, None)
        try:
            self.node._entities.remove(self)
        except ValueError:
            pass


class Publisher(_Entity):
    kind = "MP"

    def __init__(self, node: "Node", msg_type: type, name: str, qos: QoSProfile):
        super().__init__(node, name, _types.type_name_of(msg_type), qos)
        self.msg_type = msg_type
        self._seq = 0
        self._lock = threading.Lock()
        rel = zenoh.Reliability.RELIABLE if self.qos.reliability == ReliabilityPolicy.RELIABLE else zenoh.Reliability.BEST_EFFORT
        cc = zenoh.CongestionControl.BLOCK if (
            self.qos.reliability == ReliabilityPolicy.RELIABLE and self.qos.history == HistoryPolicy.KEEP_ALL
        ) else zenoh.CongestionControl.DROP
        if self.qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            from zenoh import ext

            self._zpub = ext.declare_advanced_publisher(
                self._ctx.session, self.key, encoding=zenoh.Encoding.APPLICATION_CDR,
                congestion_control=cc, reliability=rel,
                cache=ext.CacheConfig(max_samples=max(1, self.qos.depth)), publisher_detection=True)
        else:
            self._zpub = self._ctx.session.declare_publisher(
                self.key, encoding=zenoh.Encoding.APPLICATION_CDR, congestion_control=cc, reliability=rel)
        self._declare_token()

    def publish(self, msg: Any) -> None:
        """Serialize and send `msg` (or raw CDR bytes)."""
        if isinstance(msg, (bytes, bytearray, memoryview)):
            payload = bytes(msg)
        else:
            try:
                payload = bytes(_types.serialize(msg, self.typename))
            except Exception as exc:
                raise TypeError(f"cannot publish on {self.resolved_name} ({self.typename}): {exc}") from exc
        with self._lock:
            seq = self._seq
            self._seq += 1
        self._zpub.put(payload, attachment=pack_attachment(seq, self.gid))

    def get_subscription_count(self) -> int:
        """Matching subscriptions in the graph; 0 until zenoh also routes data to them, so
        "wait until > 0, then publish" does not lose the first message."""
        n = sum(1 for e in self._ctx.graph.entities("MS")
                if e.name == self.resolved_name and e.type_hash == self.type_hash)
        if n and _matching(self._zpub) is False:
            return 0
        return n


class Subscription(_Entity):
    kind = "MS"

    def __init__(self, node: "Node", msg_type: type, name: str, callback: Callable, qos: QoSProfile,
                 raw: bool = False, direct: bool = False):
        super().__init__(node, name, _types.type_name_of(msg_type), qos)
        self.msg_type = msg_type
        self.callback = callback
        self.raw = raw
        depth = self.qos.depth if self.qos.history == HistoryPolicy.KEEP_LAST else 0
        self._queue = None if direct else _Serial(self._ctx.executor, self._handle, depth)
        self._direct = direct
        if self.qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            from zenoh import ext

            self._zsub = ext.declare_advanced_subscriber(
                self._ctx.session, self.key, self._on_sample,
                history=ext.HistoryConfig(detect_late_publishers=True, max_samples=max(1, self.qos.depth)),
                subscriber_detection=True)
        else:
            self._zsub = self._ctx.session.declare_subscriber(self.key, self._on_sample)
        self._declare_token()

    def _on_sample(self, sample: "zenoh.Sample") -> None:
        item = bytearray(sample.payload.to_bytes())
        if self._direct:
            self._handle(item)
        else:
            self._queue.push(item)

    def _handle(self, data: bytearray) -> None:
        if self.raw:
            msg: Any = bytes(data)
        else:
            try:
                msg = _types.deserialize(data, self.typename)
            except Exception as exc:  # noqa: BLE001
                self.node.get_logger().warn(
                    f"dropped a malformed message on {self.resolved_name} (expected {self.typename}, "
                    f"{len(data)} bytes): {exc}")
                return
        try:
            self.callback(msg)
        except Exception:  # noqa: BLE001
            self.node.get_logger().error(
                f"subscription callback for {self.resolved_name} raised:\n{traceback.format_exc()}")


class _Responder:
    """A pending service request; reply() may be called later from any thread."""

    def __init__(self, query: "zenoh.Query", key: str, seq: int, gid: bytes):
        self._query, self._key, self._seq, self._gid = query, key, seq, gid
        self._done = False

    def reply(self, payload: bytes | memoryview) -> None:
        if self._done:
            return
        self._done = True
        try:
            self._query.reply(self._key, bytes(payload), encoding=zenoh.Encoding.APPLICATION_CDR,
                              attachment=pack_attachment(self._seq, self._gid))
        finally:
            self._query.drop()

    def reply_err(self, text: str) -> None:
        if self._done:
            return
        self._done = True
        try:
            self._query.reply_err(text.encode(), encoding=zenoh.Encoding.TEXT_PLAIN)
        finally:
            self._query.drop()


class Service(_Entity):
    kind = "SS"

    def __init__(self, node: "Node", srv_type: type, name: str, callback: Callable, qos: QoSProfile,
                 raw_handler: Callable[[Any, _Responder], None] | None = None):
        super().__init__(node, name, _types.type_name_of(srv_type), qos)
        self.srv_type = srv_type
        self.callback = callback
        self._raw_handler = raw_handler
        self._req_type = f"{self.typename}_Request"
        self._res_type = f"{self.typename}_Response"
        self._zq = self._ctx.session.declare_queryable(self.key, self._on_query, complete=True)
        self._declare_token()

    def _on_query(self, query: "zenoh.Query") -> None:
        payload = query.payload.to_bytes() if query.payload is not None else b""
        att = query.attachment.to_bytes() if query.attachment is not None else b""
        self._ctx.executor.submit(lambda: self._handle(query, bytearray(payload), att))

    def _handle(self, query: "zenoh.Query", payload: bytearray, att: bytes) -> None:
        try:
            seq, _ts, gid = unpack_attachment(att)
        except ValueError:
            seq, gid = 0, bytes(16)
        responder = _Responder(query, self.key, seq, gid)
        try:
            request = _types.deserialize(payload, self._req_type)
        except Exception as exc:  # noqa: BLE001
            self.node.get_logger().warn(f"dropped a malformed request to {self.resolved_name} "
                                        f"(expected {self._req_type}): {exc}")
            responder.reply_err(f"malformed request for {self.resolved_name}: {exc}")
            return
        if self._raw_handler is not None:
            try:
                self._raw_handler(request, responder)
            except Exception:  # noqa: BLE001
                self.node.get_logger().error(f"service {self.resolved_name} raised:\n{traceback.format_exc()}")
                responder.reply_err(f"service {self.resolved_name} failed")
            return
        try:
            response = self.callback(request, self.srv_type.Response())
            if response is None:
                raise TypeError("service callback returned None instead of a response")
            data = _types.serialize(response, self._res_type)
        except Exception as exc:  # noqa: BLE001
            self.node.get_logger().error(
                f"service callback for {self.resolved_name} raised:\n{traceback.format_exc()}")
            responder.reply_err(f"service {self.resolved_name} failed: {type(exc).__name__}: {exc}")
            return
        responder.reply(data)


class Client(_Entity):
    kind = "SC"

    def __init__(self, node: "Node", srv_type: type, name: str, qos: QoSProfile):
        super().__init__(node, name, _types.type_name_of(srv_type), qos)
        self.srv_type = srv_type
        self._seq = 0
        self._lock = threading.Lock()
        self._req_type = f"{self.typename}_Request"
        self._res_type = f"{self.typename}_Response"
        self._zq = self._ctx.session.declare_querier(
            self.key, target=zenoh.QueryTarget.ALL_COMPLETE, consolidation=zenoh.ConsolidationMode.NONE,
            timeout=_INFINITE_QUERY_S)
        self._declare_token()

    def _announced(self, ents: list[GraphEntity]) -> bool:
        return any(e.kind == "SS" and e.name == self.resolved_name and e.type_hash == self.type_hash
                   for e in ents)

    def service_is_ready(self) -> bool:
        # the graph token says a server exists; the querier's matching status says zenoh can
        # already route the query to it (both are needed right after discovery)
        return self._announced(self._ctx.graph.entities("SS")) and _matching(self._zq) is not False

    def wait_for_service(self, timeout_sec: float | None = None) -> bool:
        deadline = None if timeout_sec is None else time.monotonic() + timeout_sec
        if not self._ctx.graph.wait_for(self._announced, timeout_sec):
            return False
        while not self.service_is_ready():  # matching can lag the token by a few ms
            if deadline is not None and time.monotonic() > deadline:
                return False
            time.sleep(0.005)
        return True

    def call_async(self, request: Any) -> Future:
        data = bytes(_types.serialize(request, self._req_type))
        with self._lock:
            seq = self._seq
            self._seq += 1
        fut = Future()
        name = self.resolved_name

        def on_reply(reply: "zenoh.Reply") -> None:
            if fut.done():
                return
            try:
                if reply.ok is not None:
                    fut.set_result(_types.deserialize(bytearray(reply.ok.payload.to_bytes()), self._res_type))
                else:
                    err = reply.err.payload.to_bytes().decode(errors="replace")
                    fut.set_exception(ServiceCallFailedError(f"service {name} answered with an error: {err}"))
            except Exception as exc:  # noqa: BLE001
                fut.set_exception(ServiceCallFailedError(f"malformed response from {name}: {exc}"))

        def on_done() -> None:
            if not fut.done():
                fut.set_exception(ServiceUnavailableError(f"no server for service {name} ({self.typename}) answered"))

        self._zq.get(zenoh.handlers.Callback(on_reply, on_done), payload=data,
                     encoding=zenoh.Encoding.APPLICATION_CDR, attachment=pack_attachment(seq, self.gid))
        return fut

    def call(self, request: Any, timeout_sec: float | None = None) -> Any:
        fut = self.call_async(request)
        if not fut.wait(timeout_sec):
            raise ServiceTimeoutError(f"service {self.resolved_name} did not answer within {timeout_sec} s")
        return fut.result()

    def remove_pending_request(self, future: Future) -> None:
        future.cancel()


# ------------------------------------------------------------------------------------------------
# node


class Node:
    """rclpy.node.Node subset on Zenoh."""

    def __init__(self, node_name: str, *, context: Any = None, cli_args: list[str] | None = None,
                 namespace: str | None = None, use_global_arguments: bool = True,
                 enable_rosout: bool = True, start_parameter_services: bool = True,
                 parameter_overrides: list[Parameter] | None = None,
                 allow_undeclared_parameters: bool = False,
                 automatically_declare_parameters_from_overrides: bool = False):
        self._ctx = get_context()
        args = self._ctx.args if use_global_arguments else RosArgs()
        if cli_args:
            args = args.extend(parse_ros_args(["--ros-args", *cli_args] if "--ros-args" not in cli_args else cli_args))
        self._resolver = NameResolver(args, node_name, namespace or "/")
        self._name = self._resolver.node_name
        self._namespace = self._resolver.namespace
        self._logger = RcutilsLogger(self._name if self._namespace == "/" else
                                     f"{self._namespace.strip('/').replace('/', '.')}.{self._name}")
        self._entities: list[_Entity] = []
        self._timers: list[Timer] = []
        self._node_id = self._ctx.next_id()
        self._allow_undeclared = allow_undeclared_parameters
        self._parameters: dict[str, Parameter] = {}
        self._descriptors: dict[str, Any] = {}
        self._param_cbs: list[Callable] = []
        self._overrides: dict[str, Any] = {}
        fqn = self.get_fully_qualified_name()
        for f in args.params_files:
            self._overrides.update(load_params_file(f, fqn))
        for node, name, value in args.params:
            if node is None or node == self._name or node == fqn:
                self._overrides[name] = value
        for p in parameter_overrides or []:
            self._overrides[p.name] = p.value
        self._clock = Clock(ClockType.ROS_TIME)
        self._clock_sub = None
        token = "/".join(["@ros2_lv", str(self._ctx.domain_id), self._ctx.zid, str(self._node_id),
                          str(self._node_id), "NN", _mangle(self._ctx.enclave), _mangle(self._namespace),
                          self._name])
        self._token = self._ctx.session.liveliness().declare_token(token)
        self._ctx.nodes.append(self)
        self.declare_parameter("use_sim_time", False)
        self._apply_use_sim_time(self.get_parameter("use_sim_time").value)
        # ~/get_parameters, ~/set_parameters, ...: what `ros2 param` talks to (rclpy serves them too)
        self._param_services = ParameterServices(self) if start_parameter_services else None
        if automatically_declare_parameters_from_overrides:
            for k, v in self._overrides.items():
                if k not in self._parameters:
                    self._parameters[k] = Parameter(k, value=v)

    # names -------------------------------------------------------------------------------------
    def get_name(self) -> str:
        return self._name

    def get_namespace(self) -> str:
        return self._namespace

    def get_fully_qualified_name(self) -> str:
        return f"{self._namespace.rstrip('/')}/{self._name}"

    def resolve_topic_name(self, topic: str, *, only_expand: bool = False) -> str:
        return self._resolver.resolve(topic)

    resolve_service_name = resolve_topic_name

    def get_logger(self) -> RcutilsLogger:
        return self._logger

    def get_clock(self) -> Clock:
        return self._clock

    @property
    def context(self) -> Context:
        return self._ctx

    @property
    def executor(self):  # pragma: no cover - rclpy compat
        return None

    # parameters ----------------------------------------------------------------------------------
    def declare_parameter(self, name: str, value: Any = None, descriptor: Any = None,
                          ignore_override: bool = False) -> Parameter:
        if name in self._parameters:
            raise ParameterAlreadyDeclaredException(f"parameter {name!r} already declared")
        if isinstance(value, Parameter.Type):  # declare_parameter(name, Parameter.Type.DOUBLE)
            value = None
        if isinstance(value, tuple):
            value = list(value)
        if not ignore_override and name in self._overrides:
            value = coerce_param(name, value, self._overrides[name])
        p = Parameter(name, value=value)
        self._parameters[name] = p
        if descriptor is not None:
            self._descriptors[name] = descriptor
        return p

    def declare_parameters(self, namespace: str, parameters: list, ignore_override: bool = False) -> list[Parameter]:
        out = []
        for item in parameters:
            name, value = (item[0], item[1] if len(item) > 1 else None) if isinstance(item, (tuple, list)) else (item, None)
            full = f"{namespace}.{name}" if namespace else name
            out.append(self.declare_parameter(full, value, ignore_override=ignore_override))
        return out

    def has_parameter(self, name: str) -> bool:
        return name in self._parameters

    def undeclare_parameter(self, name: str) -> None:
        self._parameters.pop(name, None)
        self._descriptors.pop(name, None)

    def describe_parameter(self, name: str) -> Any:
        """rcl_interfaces/msg/ParameterDescriptor of a declared parameter (name and type filled)."""
        p = self.get_parameter(name)
        d = self._descriptors.get(name) or ParameterDescriptor()
        d.name, d.type = name, int(p.type_)
        return d

    def get_parameter(self, name: str) -> Parameter:
        if name in self._parameters:
            return self._parameters[name]
        if self._allow_undeclared:
            return Parameter(name, value=self._overrides.get(name))
        raise ParameterNotDeclaredException(f"parameter {name!r} is not declared on node {self._name}")

    def get_parameter_or(self, name: str, alternative_value: Parameter | None = None) -> Parameter:
        return self._parameters.get(name, alternative_value)

    def get_parameters(self, names: list[str]) -> list[Parameter]:
        return [self.get_parameter(n) for n in names]

    def get_parameters_by_prefix(self, prefix: str) -> dict[str, Parameter]:
        pre = prefix + "." if prefix else ""
        return {k[len(pre):]: v for k, v in self._parameters.items() if k.startswith(pre)}

    def set_parameters(self, parameters: list[Parameter]) -> list[Any]:
        """rclpy semantics: each parameter is checked by the on-set callbacks, then stored;
        returns one SetParametersResult (successful, reason) per parameter."""
        results = []
        for p in parameters:
            if p.name not in self._parameters and not self._allow_undeclared:
                raise ParameterNotDeclaredException(f"parameter {p.name!r} is not declared")
            if getattr(self._descriptors.get(p.name), "read_only", False):
                results.append(SetParametersResult(False, f"parameter {p.name!r} is read-only (read when the "
                                                          "node starts; restart it with the new value)"))
                continue
            old = self._parameters.get(p.name)
            value = coerce_param(p.name, old.value if old else None, p.value)
            new = Parameter(p.name, value=value)
            result = SetParametersResult(True, "")
            for cb in self._param_cbs:
                r = cb([new])
                if r is not None and not getattr(r, "successful", True):
                    result = SetParametersResult(False, getattr(r, "reason", ""))
                    break
            if result.successful:
                self._parameters[p.name] = new
                if p.name == "use_sim_time":
                    self._apply_use_sim_time(value)
            results.append(result)
        return results

    def add_on_set_parameters_callback(self, callback: Callable) -> Any:
        self._param_cbs.append(callback)
        return callback

    def remove_on_set_parameters_callback(self, handle: Any) -> None:
        if handle in self._param_cbs:
            self._param_cbs.remove(handle)

    def _apply_use_sim_time(self, use: Any) -> None:
        use = bool(use)
        self._clock._set_sim(use)
        if use and self._clock_sub is None:
            Clock_ = _types.get_interface("rosgraph_msgs/msg/Clock")
            self._clock_sub = Subscription(
                self, Clock_, "/clock",
                lambda m: self._clock._on_clock(m.clock.sec * 1_000_000_000 + m.clock.nanosec),
                QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT), direct=True)
            self._entities.append(self._clock_sub)
        elif not use and self._clock_sub is not None:
            self._clock_sub.destroy()
            self._clock_sub = None

    # entities ------------------------------------------------------------------------------------
    def create_publisher(self, msg_type: type, topic: str, qos_profile: Any, **_kw: Any) -> Publisher:
        p = Publisher(self, msg_type, self.resolve_topic_name(topic), qos_from(qos_profile))
        self._entities.append(p)
        return p

    def create_subscription(self, msg_type: type, topic: str, callback: Callable, qos_profile: Any,
                            *, raw: bool = False, **_kw: Any) -> Subscription:
        s = Subscription(self, msg_type, self.resolve_topic_name(topic), callback, qos_from(qos_profile), raw=raw)
        self._entities.append(s)
        return s

    def create_service(self, srv_type: type, srv_name: str, callback: Callable, *,
                       qos_profile: Any = None, **_kw: Any) -> Service:
        s = Service(self, srv_type, self.resolve_service_name(srv_name), callback,
                    qos_from(qos_profile) if qos_profile is not None else qos_profile_services_default)
        self._entities.append(s)
        return s

    def create_client(self, srv_type: type, srv_name: str, *, qos_profile: Any = None, **_kw: Any) -> Client:
        c = Client(self, srv_type, self.resolve_service_name(srv_name),
                   qos_from(qos_profile) if qos_profile is not None else qos_profile_services_default)
        self._entities.append(c)
        return c

    def create_timer(self, timer_period_sec: float, callback: Callable, callback_group: Any = None,
                     clock: Any = None, autostart: bool = True) -> Timer:
        t = Timer(self, timer_period_sec, callback)
        if not autostart:
            t.cancel()
        self._timers.append(t)
        return t

    def create_rate(self, frequency: float, clock: Any = None):
        return _Rate(frequency)

    def destroy_publisher(self, p: Publisher) -> bool:
        p.destroy(); return True

    def destroy_subscription(self, s: Subscription) -> bool:
        s.destroy(); return True

    def destroy_service(self, s: Service) -> bool:
        s.destroy(); return True

    def destroy_client(self, c: Client) -> bool:
        c.destroy(); return True

    def destroy_timer(self, t: Timer) -> bool:
        t.cancel(); return True

    def destroy_node(self) -> None:
        for t in self._timers:
            t.cancel()
        for e in list(self._entities):
            e.destroy()
        for a in list(getattr(self, "_actions", [])):
            a.destroy()
        if self._token is not None:
            try:
                self._token.undeclare()
            except Exception:  # noqa: BLE001
                pass
            self._token = None
        try:
            self._ctx.nodes.remove(self)
        except ValueError:
            pass

    # graph -----------------------------------------------------------------------------------------
    def get_graph_entities(self, kind: str | None = None) -> list[GraphEntity]:
        """Every liveliness token of this domain (kind NN, MP, MS, SS, SC or None for all)."""
        return self._ctx.graph.entities(kind)

    def wait_for_graph(self, predicate: Callable[[list[GraphEntity]], bool], timeout_sec: float | None = None) -> bool:
        return self._ctx.graph.wait_for(predicate, timeout_sec)

    def get_node_names_and_namespaces(self) -> list[tuple[str, str]]:
        return sorted({(e.node, e.namespace) for e in self._ctx.graph.entities("NN")})

    def get_node_names(self) -> list[str]:
        return [n for n, _ in self.get_node_names_and_namespaces()]

    def get_fully_qualified_node_names(self) -> list[str]:
        return [f"{ns.rstrip('/')}/{n}" for n, ns in self.get_node_names_and_namespaces()]

    def _names_and_types(self, kinds: tuple[str, ...]) -> list[tuple[str, list[str]]]:
        out: dict[str, set[str]] = {}
        for e in self._ctx.graph.entities():
            if e.kind in kinds:
                out.setdefault(e.name, set()).add(e.type)
        return sorted((k, sorted(v)) for k, v in out.items())

    def get_topic_names_and_types(self, no_demangle: bool = False) -> list[tuple[str, list[str]]]:
        return self._names_and_types(("MP", "MS"))

    def get_service_names_and_types(self) -> list[tuple[str, list[str]]]:
        return self._names_and_types(("SS",))

    def count_publishers(self, topic_name: str) -> int:
        t = self.resolve_topic_name(topic_name)
        return sum(1 for e in self._ctx.graph.entities("MP") if e.name == t)

    def count_subscribers(self, topic_name: str) -> int:
        t = self.resolve_topic_name(topic_name)
        return sum(1 for e in self._ctx.graph.entities("MS") if e.name == t)

    def count_services(self, service_name: str) -> int:
        t = self.resolve_service_name(service_name)
        return sum(1 for e in self._ctx.graph.entities("SS") if e.name == t)

    def get_publishers_info_by_topic(self, topic_name: str) -> list[GraphEntity]:
        t = self.resolve_topic_name(topic_name)
        return [e for e in self._ctx.graph.entities("MP") if e.name == t]

    def get_subscriptions_info_by_topic(self, topic_name: str) -> list[GraphEntity]:
        t = self.resolve_topic_name(topic_name)
        return [e for e in self._ctx.graph.entities("MS") if e.name == t]


def ParameterDescriptor(**fields: Any) -> Any:
    """rcl_interfaces/msg/ParameterDescriptor (rclpy: the message class), e.g. read_only=True."""
    return _types.get_interface("rcl_interfaces/msg/ParameterDescriptor")(**fields)


class SetParametersResult:
    """rcl_interfaces/msg/SetParametersResult look-alike."""

    def __init__(self, successful: bool = True, reason: str = ""):
        self.successful, self.reason = successful, reason

    def __repr__(self) -> str:
        return f"SetParametersResult(successful={self.successful}, reason={self.reason!r})"


class _Rate:
    def __init__(self, hz: float):
        if not hz > 0:
            raise ValueError(f"rate frequency must be > 0 Hz, got {hz!r}")
        self._period = 1.0 / hz
        self._next = time.monotonic() + self._period

    def sleep(self) -> None:
        now = time.monotonic()
        if self._next > now:
            time.sleep(self._next - now)
        self._next = max(self._next + self._period, time.monotonic())

    def destroy(self) -> None:
        pass



