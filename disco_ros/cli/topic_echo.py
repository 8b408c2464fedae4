"""`disco topic echo TOPIC [TYPE]`: print messages of a topic as YAML (like `ros2 topic echo`)."""
from __future__ import annotations

HELP = "print the messages published on a topic"

DEFAULT_TYPE_WAIT_S = 10.0


def add_arguments(p) -> None:
    p.add_argument("topic", help="topic name, e.g. /capture/objects")
    p.add_argument("type", nargs="?", default=None,
                   help="message type, e.g. sensor_msgs/msg/PointCloud2 (default: from the graph)")
    p.add_argument("--once", action="store_true", help="print one message and exit")
    p.add_argument("-n", "--count", type=int, default=0, help="exit after N messages")
    p.add_argument("--timeout", type=float, default=0.0,
                   help="exit with code 1 if nothing arrives within this many seconds (0: wait; "
                        f"without TYPE the graph is asked for the type for {DEFAULT_TYPE_WAIT_S:g} s)")
    p.add_argument("--no-arr", action="store_true", help="don't print array contents")
    p.add_argument("--truncate-length", type=int, default=128,
                   help="cut sequences and strings longer than this (default 128; 0: never)")
    p.add_argument("--qos-reliability", choices=("reliable", "best_effort"), default="reliable")
    p.add_argument("--qos-durability", choices=("volatile", "transient_local"), default="volatile")
    p.add_argument("--qos-depth", type=int, default=10)


def main(args) -> int:
    import sys
    import threading
    import time

    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from disco_ros import runtime as rt
    from disco_ros.cli._introspect import cli_node, interrupted, resolve, to_yaml, wait_for_type

    topic = resolve(args.topic)
    limit = 1 if args.once else max(args.count, 0)
    wait = args.timeout if args.timeout > 0 else None
    if args.type is not None:  # a bad type fails before joining the graph
        try:
            msg_type = rt.get_interface(args.type)
        except LookupError as e:
            print(f"disco topic echo: {e}", file=sys.stderr)
            return 2
    with cli_node("topic_echo") as node:
        start = time.monotonic()
        typename = args.type
        if typename is None:
            typename = wait_for_type(node, topic, "topic", wait if wait is not None else DEFAULT_TYPE_WAIT_S)
            if typename is None:
                print(f"disco topic echo: could not determine the type of {topic} (no publisher "
                      f"in the graph); pass the type, e.g. disco topic echo {topic} std_msgs/msg/String",
                      file=sys.stderr)
                return 1
            try:
                msg_type = rt.get_interface(typename)
            except LookupError as e:
                print(f"disco topic echo: {e}", file=sys.stderr)
                return 2
        qos = QoSProfile(
            depth=args.qos_depth,
            reliability=(ReliabilityPolicy.RELIABLE if args.qos_reliability == "reliable"
                         else ReliabilityPolicy.BEST_EFFORT),
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if args.qos_durability == "transient_local"
                        else DurabilityPolicy.VOLATILE))
        lock = threading.Lock()
        done = threading.Event()
        seen = [0]
        trunc = args.truncate_length if args.truncate_length > 0 else None

        def on_msg(msg):
            with lock:
                if done.is_set():
                    return
                sys.stdout.write(to_yaml(msg, truncate=trunc, no_arr=args.no_arr) + "---\n")
                sys.stdout.flush()
                seen[0] += 1
                if limit and seen[0] >= limit:
                    done.set()

        node.create_subscription(msg_type, topic, on_msg, qos)
        try:
            while not done.wait(0.05) and not interrupted():
                if wait is not None and seen[0] == 0 and time.monotonic() - start > wait:
                    print(f"disco topic echo: no message on {topic} within {wait:g} s",
                          file=sys.stderr)
                    return 1
        except KeyboardInterrupt:
            pass
    return 0
