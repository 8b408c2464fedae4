"""`disco demo` (what `make demo` runs): the simulated cell end to end.

Starts the sim cell as separate rclpy processes on Fast DDS (`disco up` of config/cells/sim.yaml,
on a private ROS_DOMAIN_ID with localhost discovery unless ROS_DOMAIN_ID is set: sim_bridge, capture, keyframe_reasoner (offline), grasp_sampler (committed
checkpoint), executor, orchestrator), then asks the language-goal service for

  1. "grasp the mug by the handle"      (a task of the paper)
  2. "hand over the hammer"             (unseen wording: hold the head so the handle is offered)

on a table with a mug and a hammer, prints what happened (target, keyframes, reasoning, chosen
grasp, stage times, whether the object was lifted, from the simulator's ground truth), and writes
a PNG of each executed grasp (front and left views, keyframes, candidates, chosen grasp) to --out.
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
