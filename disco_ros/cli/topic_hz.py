"""`disco topic hz TOPIC`: publishing rate of a topic (like `ros2 topic hz`)."""
from __future__ import annotations

HELP = "print the average publishing rate of a topic"


def add_arguments(p) -> None:
    p.add_argument("topic", help="topic name")
    p.add_argument("type", nargs="?", default=None, help="message type (default: from the graph)")
    p.add_argument("-w", "--window", type=int, default=10000,
                   help="rate over the last N messages (default 10000)")
    p.add_argument("--duration", type=float, default=0.0,
                   help="stop after this many seconds and exit (0: until Ctrl-C)")
    p.add_argument("--json", action="store_true", help="print one JSON summary at the end")


def stats(stamps: list[float]) -> dict | None:
    """Rate statistics of receive times (s), as ros2 topic hz prints them."""
    import numpy as np

    if len(stamps) < 2:
        return None
    d = np.diff(np.asarray(stamps))
    mean = float(d.mean())
    return {"rate_hz": 1.0 / mean if mean > 0 else float("inf"), "min_s": float(d.min()),
            "max_s": float(d.max()), "std_dev_s": float(d.std()), "window": len(stamps)}


def main(args) -> int:
    import json
    import sys
    import threading
    import time

    from rclpy.qos import qos_profile_sensor_data

    from disco_ros import runtime as rt
    from disco_ros.cli._introspect import cli_node, interrupted, resolve, wait_for_type

    topic = resolve(args.topic)
    with cli_node("topic_hz") as node:
        typename = args.type or wait_for_type(node, topic, "topic", 5.0)
        if typename is None:
            print(f"disco topic hz: topic {topic} has no publisher to tell its type; pass the type",
                  file=sys.stderr)
            return 1
        try:
            msg_type = rt.get_interface(typename)
        except LookupError as e:
            print(f"disco topic hz: {e}", file=sys.stderr)
            return 2
        stamps: list[float] = []
        lock = threading.Lock()

        def on_msg(_msg):
            with lock:
                stamps.append(time.monotonic())
                if len(stamps) > args.window + 1:
                    del stamps[0]

        # raw=True: only arrival times matter, the CDR bytes are never deserialised;
        # best effort matches reliable publishers too
        node.create_subscription(msg_type, topic, on_msg, qos_profile_sensor_data, raw=True)
        start = last = time.monotonic()
        try:
            while (args.duration <= 0 or time.monotonic() - start < args.duration) and not interrupted():
                time.sleep(0.05)
                if not args.json and time.monotonic() - last >= 1.0:
                    last = time.monotonic()
                    with lock:
                        s = stats(stamps)
                    if s is None:
                        print(f"no new messages on {topic}" if not stamps else "waiting for more")
                    else:
                        print(f"average rate: {s['rate_hz']:.3f}\n\tmin: {s['min_s']:.3f}s "
                              f"max: {s['max_s']:.3f}s std dev: {s['std_dev_s']:.5f}s "
                              f"window: {s['window']}", flush=True)
        except KeyboardInterrupt:
            pass
        with lock:
            s = stats(stamps)
            n = len(stamps)
    if args.json:
        print(json.dumps({"topic": topic, "type": typename, "messages": n, **(s or {})}))
    return 0 if s is not None else 1
