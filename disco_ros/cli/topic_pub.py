"""`disco topic pub TOPIC TYPE [VALUES]`: publish a message given as YAML (like `ros2 topic pub`)."""
from __future__ import annotations

HELP = "publish a message (YAML) on a topic, once or at a rate"


def add_arguments(p) -> None:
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


def main(args) -> int:
    import sys
    import time

    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from disco_ros.cli._introspect import cli_node, interrupted, message_from_yaml, resolve, to_yaml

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
