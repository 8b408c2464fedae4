"""`disco soak`: many language goals on random scenes, watching success, latency and memory.

Starts the sim cell (`disco up` on a private ROS domain) unless --use-running, then for each goal
resets the scene to a random one (1-3 objects of the four families, a random seed), asks for a
random task wording of the target's family (execute on) and records success (the simulator's
ground truth says the target rose by at least --lift-min), the goal's wall time and, every
--rss-every goals, the resident memory of every node process (/proc/<pid>/status VmRSS, the node
found by the ``__node:=NAME`` argument `disco up` gives it).

Prints success rate, latency of the first and last decile of goals and each node's RSS growth
after the warm-up goals; writes soak.json and soak.png (RSS per node over goals, latency per goal)
to --out. Exits 1 when a node's RSS grew by more than --max-rss-growth-mb after warm-up, 0
otherwise (a failed goal is a figure, not a failure of the soak).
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
