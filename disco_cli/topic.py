"""`disco topic ...`: inspect topics of a running cell.

- ``disco topic echo``: `disco topic echo TOPIC [TYPE]`: print messages of a topic as YAML (like `ros2 topic echo`).
- ``disco topic hz``: `disco topic hz TOPIC`: publishing rate of a topic (like `ros2 topic hz`).
- ``disco topic info``: `disco topic info TOPIC`: type and publisher/subscription counts (like `ros2 topic info`);
- ``disco topic list``: topics of the running cell (like `ros2 topic list`).
- ``disco topic pub``: `disco topic pub TOPIC TYPE [VALUES]`: publish a message given as YAML (like `ros2 topic pub`).
"""
from __future__ import annotations

from disco_ros.introspect import add_spin_time_argument
from disco_cli.command import Command


GROUP_HELP = "inspect topics of a running cell"


HELP_ECHO = "print the messages published on a topic"


def add_echo_arguments(p) -> None:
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


HELP_HZ = "print the average publishing rate of a topic"


def add_hz_arguments(p) -> None:
    p.add_argument("topic", help="topic name")
    p.add_argument("type", nargs="?", default=None, help="message type (default: from the graph)")
    p.add_argument("-w", "--window", type=int, default=10000,
                   help="rate over the last N messages (default 10000)")
    p.add_argument("--duration", type=float, default=0.0,
                   help="stop after this many seconds and exit (0: until Ctrl-C)")
    p.add_argument("--json", action="store_true", help="print one JSON summary at the end")


HELP_INFO = "show a topic's type and who publishes and subscribes to it"


def add_info_arguments(p) -> None:
    p.add_argument("topic", help="topic name")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="each endpoint's node, type hash, GID and QoS")
    add_spin_time_argument(p, "the topic")


HELP_LIST = "list the topics of the running cell"


def add_list_arguments(p) -> None:
    p.add_argument("-t", "--show-types", action="store_true", help="also print each topic's type")
    p.add_argument("-c", "--count-topics", action="store_true", help="only print how many")
    p.add_argument("--include-hidden-topics", action="store_true", help="also hidden (_...) topics")
    add_spin_time_argument(p, "the topics")


HELP_PUB = "publish a message (YAML) on a topic, once or at a rate"


def add_pub_arguments(p) -> None:
    p.add_argument("topic", help="topic name")
    p.add_argument("type", help="message type, e.g. std_msgs/msg/String")
    p.add_argument("values", nargs="?", default="{}", help="message fields as YAML")
    p.add_argument("-1", "--once", action="store_true", help="publish one message and exit")
    p.add_argument("-t", "--times", type=int, default=0, help="publish N messages and exit")
    p.add_argument("-r", "--rate", type=float, default=1.0, help="messages per second (default 1)")
    p.add_argument("-w", "--wait-matching-subscriptions", type=int, default=None,
                   help="wait for this many subscriptions before publishing "
                        "(default 1 with --once/--times, else 0)")
    p.add_argument("--timeout", type=float, default=30.0,
                   help="give up waiting for subscriptions after this many seconds (default 30)")
    p.add_argument("--qos-durability", choices=("volatile", "transient_local"), default="volatile")


DEFAULT_TYPE_WAIT_S = 10.0


def topic_echo(args) -> int:
    import sys
    import threading
    import time

    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from disco_ros import runtime as rt
    from disco_ros.introspect import cli_node, interrupted, resolve, to_yaml, wait_for_type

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


def stats(stamps: list[float]) -> dict | None:
    """Rate statistics of receive times (s), as ros2 topic hz prints them."""
    import numpy as np

    if len(stamps) < 2:
        return None
    d = np.diff(np.asarray(stamps))
    mean = float(d.mean())
    return {"rate_hz": 1.0 / mean if mean > 0 else float("inf"), "min_s": float(d.min()),
            "max_s": float(d.max()), "std_dev_s": float(d.std()), "window": len(stamps)}


def topic_hz(args) -> int:
    import json
    import sys
    import threading
    import time

    from rclpy.qos import qos_profile_sensor_data

    from disco_ros import runtime as rt
    from disco_ros.introspect import cli_node, interrupted, resolve, wait_for_type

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


def topic_info(args) -> int:
    import sys
    import time

    from disco_ros.introspect import QUIET_S, cli_node, resolve, settle, topic_endpoints, wait_for

    topic = resolve(args.topic)

    def key(endpoints):
        return tuple(tuple(sorted((e.node_namespace, e.node_name, e.topic_type, bytes(e.endpoint_gid))
                                  for e in side)) for side in endpoints)

    with cli_node("topic_info") as node:
        start = time.monotonic()
        if not wait_for(lambda: any(topic_endpoints(node, topic)), args.spin_time):
            print(f"disco topic info: unknown topic '{topic}'", file=sys.stderr)
            return 1
        left = max(args.spin_time - (time.monotonic() - start), QUIET_S)
        settle(lambda: key(topic_endpoints(node, topic)), left, quiet=0.3)
        pubs, subs = topic_endpoints(node, topic)
    types = sorted({e.topic_type for e in pubs + subs})
    end = "\n\n" if args.verbose else "\n"
    print(f"Type: {types[0] if len(types) == 1 else ', '.join(types)}", end=end)
    print(f"Publisher count: {len(pubs)}", end=end)
    if args.verbose:
        for e in pubs:
            print(e, end=end)
    print(f"Subscription count: {len(subs)}", end=end)
    if args.verbose:
        for e in subs:
            print(e, end=end)
    return 0


def topic_list(args) -> int:
    from disco_ros.introspect import print_names_and_types

    return print_names_and_types("topic", args, args.include_hidden_topics, args.count_topics)


def topic_pub(args) -> int:
    import sys
    import time

    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from disco_ros.introspect import cli_node, interrupted, message_from_yaml, resolve, to_yaml

    topic = resolve(args.topic)
    count = 1 if args.once else max(args.times, 0)
    built = message_from_yaml("disco topic pub", "message", args.type, args.values)
    if built is None:
        return 2
    msg_type, msg = built
    wait_for = args.wait_matching_subscriptions
    if wait_for is None:
        wait_for = 1 if count else 0
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=(
        DurabilityPolicy.TRANSIENT_LOCAL if args.qos_durability == "transient_local"
        else DurabilityPolicy.VOLATILE))
    with cli_node("topic_pub") as node:
        pub = node.create_publisher(msg_type, topic, qos)
        deadline = time.monotonic() + args.timeout

        def matched() -> int | None:  # matched readers (DDS discovery); None after Ctrl-C
            try:
                return None if interrupted() else pub.get_subscription_count()
            except Exception:  # noqa: BLE001 - RCLError: the context was shut down meanwhile
                if interrupted():
                    return None
                raise

        while (n := matched()) is None or n < wait_for:
            if n is None:
                return 130
            if time.monotonic() > deadline:
                print(f"disco topic pub: {n} of {wait_for} subscription(s) on {topic} after "
                      f"{args.timeout:g} s", file=sys.stderr)
                return 1
            time.sleep(0.05)
        sent = 0
        period = 1.0 / args.rate if args.rate > 0 else 0.0
        next_t = time.monotonic()
        try:
            while (not count or sent < count) and not interrupted():
                pub.publish(msg)
                sent += 1
                print(f"publishing #{sent}: {to_yaml(msg, truncate=16).strip()}", flush=True)
                if count and sent >= count:
                    break
                next_t += period
                time.sleep(max(next_t - time.monotonic(), 0.0))
            if not interrupted():  # reliable: wait until the matched subscriptions acknowledged it
                pub.wait_for_all_acked(Duration(seconds=min(args.timeout, 5.0)))
        except KeyboardInterrupt:
            pass
    return 0


COMMANDS = (
    Command("echo", HELP_ECHO, add_echo_arguments, topic_echo),
    Command("hz", HELP_HZ, add_hz_arguments, topic_hz),
    Command("info", HELP_INFO, add_info_arguments, topic_info),
    Command("list", HELP_LIST, add_list_arguments, topic_list),
    Command("pub", HELP_PUB, add_pub_arguments, topic_pub),
)
