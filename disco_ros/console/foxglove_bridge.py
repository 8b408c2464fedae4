"""The Foxglove live view: a Foxglove WebSocket server (foxglove-sdk) that forwards the cell's
topics as ROS 2 CDR channels (schema encoding ``ros2msg``, as Foxglove and Lichtblick read from a
ROS 2 bag) and offers the language goal and the stop as protocol services.

Bounds: a channel forwards at most its ``max_hz`` and no message over ``max_bytes`` (dropped and
counted); nothing is forwarded while no client subscribes to it; the SDK keeps at most
``backlog`` messages per client and drops the oldest (``message_backlog_size``), so a slow client
loses frames instead of slowing the node that feeds it.

    specs = parse_forward_specs(["/{camera}/color/image_raw sensor_msgs/msg/Image 2"], ["front"])
    bridge = FoxgloveBridge("127.0.0.1", 8765, specs, services=[ServiceSpec(...)])
    bridge.forward("/front/color/image_raw", cdr_bytes, t_ns)   # from a raw subscription
"""
from __future__ import annotations

import dataclasses
import threading

from disco_ros.bags import _share_dir, _split_type, message_definition, type_description

from .bounds import DropCounter, RateGate

SUBPROTOCOL_NOTE = "foxglove.sdk.v1"   # what the SDK's server speaks (foxglove.websocket.v1 clients too)


class ForwardSpecError(ValueError):
    pass


@dataclasses.dataclass(frozen=True)
class ForwardSpec:
    topic: str
    type: str        # "pkg/msg/Name"
    max_hz: float    # 0: unlimited


@dataclasses.dataclass(frozen=True)
class ServiceSpec:
    name: str        # "/disco/stop"
    type: str        # "std_srvs/srv/Trigger"
    handler: object  # (request payload bytes CDR) -> response payload bytes CDR; raises to fail the call


def parse_forward_specs(lines, cameras) -> list:
    """["TOPIC TYPE MAX_HZ", ...] -> [ForwardSpec]; '{camera}' in a topic expands to each camera."""
    out = []
    for i, line in enumerate(lines):
        parts = str(line).split()
        if len(parts) != 3:
            raise ForwardSpecError(f"foxglove_topics[{i}] '{line}': expected 'TOPIC TYPE MAX_HZ'")
        topic, typename, hz = parts
        try:
            max_hz = float(hz)
        except ValueError:
            raise ForwardSpecError(f"foxglove_topics[{i}] '{line}': MAX_HZ '{hz}' is not a number") from None
        if typename.count("/") != 2 or not topic.startswith("/"):
            raise ForwardSpecError(f"foxglove_topics[{i}] '{line}': TOPIC must start with '/' and TYPE be pkg/msg/Name")
        for t in ([topic.format(camera=c) for c in cameras] if "{camera}" in topic else [topic]):
            out.append(ForwardSpec(t, typename, max_hz))
    return out


def service_definitions(srv_type: str) -> tuple:
    """(request, response) ros2msg definitions of a service: each half of its .srv, then every
    message type it references after a ``====`` + ``MSG: pkg/Name`` line (the rosbag2 layout)."""
    pkg, kind, name = _split_type(srv_type)
    text = (_share_dir(pkg) / kind / f"{name}.srv").read_text()
    halves = [h.strip("\n") for h in text.split("\n---\n", 1)] + [""]
    refs = [d["type_name"] for d in type_description(srv_type)["type_description_msg"]["referenced_type_descriptions"]
            if "/msg/" in d["type_name"] and not d["type_name"].startswith("service_msgs/")]
    deps = []
    for r in refs:
        p, k, n = _split_type(r)
        deps.append(f"{'=' * 80}\nMSG: {p}/{n}\n{(_share_dir(p) / k / f'{n}.msg').read_text().rstrip(chr(10))}")
    return tuple("\n".join([h] + deps) + "\n" for h in halves[:2])


class FoxgloveBridge:
    """One foxglove-sdk WebSocket server, its channels and services; on_demand(topic, n) is told
    how many clients subscribe to a topic (the node subscribes to heavy topics only while n > 0)."""

    def __init__(self, host: str, port: int, specs, services=(), backlog: int = 32, max_bytes: int = 4_000_000,
                 on_demand=None, name: str = "disco cell"):
        import foxglove
        from foxglove.websocket import Capability

        self._fg = foxglove
        self.specs = {s.topic: s for s in specs}
        self.max_bytes = int(max_bytes)
        self.drops = DropCounter()
        self._gates = {s.topic: RateGate(s.max_hz) for s in specs}
        self._subscribers: dict = {}
        self._lock = threading.Lock()
        self.on_demand = on_demand or (lambda topic, n: None)
        self.context = foxglove.Context()
        self.channels = {s.topic: foxglove.Channel(s.topic, message_encoding="cdr", context=self.context,
                                                   schema=foxglove.Schema(name=s.type, encoding="ros2msg",
                                                                          data=message_definition(s.type).encode()))
                         for s in specs}
        self.server = foxglove.start_server(
            name=name, host=host, port=int(port), context=self.context, capabilities=[Capability.Services],
            supported_encodings=["cdr"], services=[self._service(s) for s in services], server_listener=self,
            message_backlog_size=int(backlog))

    @property
    def port(self) -> int:
        return self.server.port

    def _service(self, spec: ServiceSpec):
        fg = self._fg
        req_def, res_def = service_definitions(spec.type)
        pkg, _kind, name = _split_type(spec.type)
        schema = fg.ServiceSchema(
            name=spec.type,
            request=fg.MessageSchema(encoding="cdr", schema=fg.Schema(name=f"{spec.type}_Request", encoding="ros2msg",
                                                                       data=req_def.encode())),
            response=fg.MessageSchema(encoding="cdr", schema=fg.Schema(name=f"{spec.type}_Response",
                                                                        encoding="ros2msg", data=res_def.encode())))

        def handle(request):
            if request.encoding != "cdr":
                raise ValueError(f"{spec.name}: request encoding '{request.encoding}' is not cdr")
            return spec.handler(bytes(request.payload))

        return fg.Service(spec.name, schema=schema, handler=handle)

    # ------------------------------------------------------------------ forwarding (ROS threads)
    def forward(self, topic: str, data: bytes, t_ns: int) -> bool:
        """Log one CDR message on its channel, unless nobody listens, it is too big, or too soon."""
        ch = self.channels.get(topic)
        if ch is None or not ch.has_sinks():
            return False
        if len(data) > self.max_bytes:
            self.drops.add(topic, f"over max_bytes {self.max_bytes}")
            return False
        if not self._gates[topic].pass_():
            return False
        ch.log(bytes(data), log_time=int(t_ns))
        return True

    # ------------------------------------------------------------------ ServerListener (SDK threads)
    def _count(self, topic: str, delta: int) -> None:
        with self._lock:
            n = max(0, self._subscribers.get(topic, 0) + delta)
            self._subscribers[topic] = n
        self.on_demand(topic, n)

    def on_subscribe(self, client, channel) -> None:
        self._count(channel.topic, +1)

    def on_unsubscribe(self, client, channel) -> None:
        self._count(channel.topic, -1)

    def subscribers(self, topic: str) -> int:
        with self._lock:
            return self._subscribers.get(topic, 0)

    def close(self) -> None:
        self.server.stop()
