"""`disco soak`: many language goals on random scenes, watching success, latency and memory.

The arguments and their help; the work is ``disco_lab.soak.run``.
"""
from __future__ import annotations

from disco_cli.command import Command


HELP = "run N language goals on random scenes; report success, latency drift and RSS growth per node"


def add_arguments(p) -> None:
    p.add_argument("--goals", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rss-every", type=int, default=10, help="sample every node's RSS every K goals")
    p.add_argument("--warmup", type=int, default=20, help="goals before the RSS baseline is taken")
    p.add_argument("--max-rss-growth-mb", type=float, default=20.0)
    p.add_argument("--lift-min", type=float, default=0.05, help="m the target must rise to count")
    p.add_argument("--use-running", action="store_true", help="use the cell already running on this ROS_DOMAIN_ID")
    p.add_argument("--out", default="out/soak")
    p.add_argument("--json", action="store_true")


COMMANDS = (
    Command("soak", HELP, add_arguments, "disco_lab.soak:run"),
)
