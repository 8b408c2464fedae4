"""`disco demo` (what `make demo` runs): the simulated cell end to end.

The arguments and their help; the work is ``disco_lab.demo.run``.
"""
from __future__ import annotations

from disco_cli.command import Command


HELP = "run the simulated cell end to end on two language goals and write a PNG of each grasp"


def add_arguments(p) -> None:
    p.add_argument("--out", default="out/demo", help="directory for PNGs and the cell log")
    p.add_argument("--seed", type=int, default=1, help="scene seed")
    p.add_argument("--instruction", action="append", default=[], help="replace the two default goals")
    p.add_argument("--plan-only", action="store_true", help="do not move the robot")
    p.add_argument("--startup-timeout", type=float, default=300.0)


COMMANDS = (
    Command("demo", HELP, add_arguments, "disco_lab.demo:run"),
)
