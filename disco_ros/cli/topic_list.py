"""`disco topic list`: topics of the running cell (like `ros2 topic list`)."""
from __future__ import annotations

HELP = "list the topics of the running cell"


def add_arguments(p) -> None:
    from disco_ros.cli._introspect import add_spin_time_argument

    p.add_argument("-t", "--show-types", action="store_true", help="also print each topic's type")
    p.add_argument("-c", "--count-topics", action="store_true", help="only print how many")
    p.add_argument("--include-hidden-topics", action="store_true", help="also hidden (_...) topics")
    add_spin_time_argument(p, "the topics")


def main(args) -> int:
    from disco_ros.cli._introspect import print_names_and_types

    return print_names_and_types("topic", args, args.include_hidden_topics, args.count_topics)
