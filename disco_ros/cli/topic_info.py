"""`disco topic info TOPIC`: type and publisher/subscription counts (like `ros2 topic info`);
``-v`` adds each endpoint's node, type hash, GID and QoS, in ros2's format."""
from __future__ import annotations

HELP = "show a topic's type and who publishes and subscribes to it"


def add_arguments(p) -> None:
    from disco_ros.cli._introspect import add_spin_time_argument

    p.add_argument("topic", help="topic name")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="each endpoint's node, type hash, GID and QoS")
    add_spin_time_argument(p, "the topic")


def main(args) -> int:
    import sys
    import time

    from disco_ros.cli._introspect import QUIET_S, cli_node, resolve, settle, topic_endpoints, wait_for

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
