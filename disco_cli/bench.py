"""`disco bench ...`: print latency/throughput figures.

- ``disco bench capture``: time per capture sub-step (fuse the cameras, table removal, segmentation).
- ``disco bench cell``: time per stage of a language goal on the simulated cell, the cost curve.
- ``disco bench controller``: what the sim bridge controller's checks cost per trajectory goal.
- ``disco bench policy``: the time of one diffusion-policy action chunk, DISCO / vanilla / none.
- ``disco bench sampler``: grasp sampling latency per mode and inpainting solve time vs CVXPY.
- ``disco bench select``: the executor's selection (IK + collision checks of ranked candidates)
- ``disco bench transport``: rclpy + Fast DDS latency between two processes, per Fast DDS profile.
- ``disco bench trial``: wall time per free-floating Franka Hand grasp trial (sim_bridge.trial).
"""
from __future__ import annotations

from disco_core.vocabulary import BENCHMARK_FAMILIES
from disco_lab.bench.transport import EXECUTORS, ROWS
from disco_cli.command import Command


GROUP_HELP = "print latency/throughput figures"


HELP_CAPTURE = "capture latency per sub-step (fuse, table removal, segmentation), before/after the #14 changes"


def add_capture_arguments(p):
    p.add_argument("--scenes", type=int, default=6, help="simulated scenes (1..4 objects each)")
    p.add_argument("--repeats", type=int, default=8, help="captures per scene and variant")
    p.add_argument("--seed", type=int, default=50000, help="first scene seed (as disco eval segmentation)")
    p.add_argument("--stride", type=int, default=2)
    p.add_argument("--cache", default="", help="frames directory of disco eval segmentation --cache")
    p.add_argument("--variants", default="before,after", help="comma-separated: before, after")
    p.add_argument("--json", default="", help="write the figures here")


HELP_CELL = "time per stage of a language goal (capture, reason, sample, select/IK, to first motion)"


def add_cell_arguments(p) -> None:
    p.add_argument("--runs", type=int, default=8, help="goals in all, spread over the families")
    p.add_argument("--families", nargs="*", default=list(BENCHMARK_FAMILIES))
    p.add_argument("--instruction", default="pick up the {family}",
                   help="instruction template; {family} is replaced by the goal's target family")
    p.add_argument("--max-objects", type=int, default=1, help="clutter: 1..N objects per scene (distinct families)")
    p.add_argument("--seed", type=int, default=0, help="base seed of the scenes")
    p.add_argument("--execute", action="store_true", help="also execute (moves the sim robot)")
    p.add_argument("--use-running", action="store_true", help="use the cell already running on this ROS_DOMAIN_ID")
    p.add_argument("--out", default="out/bench_cell")
    p.add_argument("--json", action="store_true")
    p.add_argument("--png", default="", help="write a per-stage, per-family plot to this PNG")
    p.add_argument("--cpu", type=float, default=0.0, metavar="S",
                   help="report each node's CPU (cores) over S s of the idle cell and over the goals")
    p.add_argument("--compare-console", action="store_true",
                   help="run the goals twice in one run: on the cell without its console node, then with the "
                        "console and one connected browser (the console's cost on the cell)")


HELP_CONTROLLER = "CPU per goal of the sim bridge controller's checks (joint limits, TCP, whole-arm sweep) on executor plans"


def add_controller_arguments(p):
    p.add_argument("--repeats", type=int, default=20, help="checks timed per trajectory")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")


HELP_POLICY = "one Push-T action chunk on one core: none / vanilla / DISCO in one process, with the ratio to none"


def add_policy_arguments(p):
    p.add_argument("--policy", default="models/pusht_policy/policy.pt")
    p.add_argument("--repeats", type=int, default=20, help="validation starts timed per method (interleaved)")
    p.add_argument("--gamma", type=float, default=1.0, help="DISCO's gamma")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")


HELP_SAMPLER = ("median latency for 64 grasps per mode; inpainting solve time vs a CVXPY-per-sample reference; "
        "the hand screen's cost on those grasps")


def add_sampler_arguments(p):
    p.add_argument("--model", default="models/grasp_diffusion")
    p.add_argument("--data", default="data/grasps", help="a held-out cloud is used if present")
    p.add_argument("-n", "--num-samples", type=int, default=64)
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--steps", type=int, default=0, help="reverse steps (0 = the model's default)")
    p.add_argument("--cvxpy-steps", type=int, default=3, help="reverse steps solved by the CVXPY reference")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", action="store_true")
    p.add_argument("--grid", action="store_true", help="latency over --grid-samples x --grid-steps x --grid-threads")
    p.add_argument("--grid-samples", default="16,32,64,128")
    p.add_argument("--grid-steps", default="10,20,30,50")
    p.add_argument("--grid-threads", default="1,2")
    p.add_argument("--png", default="", help="with --grid: write the latency curves to this PNG")


HELP_SELECT = "executor selection (IK + collisions) per goal, screening on/off; motion time TOPP-RA vs trapezoid"


def add_select_arguments(p):
    p.add_argument("--goals", type=int, default=12)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--use-running", action="store_true")
    p.add_argument("--out", default="out/bench_select")
    p.add_argument("--json", action="store_true")


HELP_TRANSPORT = ("median/p90 latency of PointCloud2, depth/colour Image and a service call, "
        "Fast DDS default vs our profile")


def add_transport_arguments(p) -> None:
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    p.add_argument("--count", type=int, default=150,
                   help="timed round trips per message row (default 150); service calls: 3x")
    p.add_argument("--calls", type=int, default=None, help="timed service calls (default 3 x --count)")
    p.add_argument("--warmup", type=int, default=15, help="untimed rounds per row first (default 15)")
    p.add_argument("--points", type=int, default=65536,
                   help="points per cloud, 16 bytes each (default 65536 = 1 MiB)")
    p.add_argument("--profiles", default="default,ours",
                   help="comma-separated profiles to compare: 'default' (Fast DDS defaults), "
                        "'ours' (config/fastdds_profile.xml) or an XML path (default: default,ours)")
    p.add_argument("--peer-executor", choices=EXECUTORS, default="single",
                   help="executor the echo peer spins: single (SingleThreadedExecutor, default) or "
                        "multi (MultiThreadedExecutor, 2 threads, what the cell's nodes spin); the "
                        "pinger always drives a SingleThreadedExecutor with spin_once()")
    p.add_argument("--rows", default=",".join(ROWS), help=f"rows to run (default {','.join(ROWS)})")
    p.add_argument("--timeout", type=float, default=120.0, help="seconds per profile before giving up")


HELP_TRIAL = "grasp-trial wall time per trial, per family (MuJoCo, free-floating Franka Hand)"


def add_trial_arguments(p):
    p.add_argument("--families", default="bottle,mug,hammer,fork,can,box", help="comma-separated families")
    p.add_argument("--objects", type=int, default=3, help="object instances (seeds) per family")
    p.add_argument("--trials", type=int, default=20, help="trials per object (perturbed scripted grasps)")
    p.add_argument("--seed", type=int, default=0)


COMMANDS = (
    Command("capture", HELP_CAPTURE, add_capture_arguments, "disco_lab.bench.capture:run"),
    Command("cell", HELP_CELL, add_cell_arguments, "disco_lab.bench.cell:run"),
    Command("controller", HELP_CONTROLLER, add_controller_arguments, "disco_lab.bench.controller:run"),
    Command("policy", HELP_POLICY, add_policy_arguments, "disco_lab.policy.bench:run"),
    Command("sampler", HELP_SAMPLER, add_sampler_arguments, "disco_lab.bench.sampler:run"),
    Command("select", HELP_SELECT, add_select_arguments, "disco_lab.bench.select:run"),
    Command("transport", HELP_TRANSPORT, add_transport_arguments, "disco_lab.bench.transport:run"),
    Command("trial", HELP_TRIAL, add_trial_arguments, "disco_lab.bench.trial:run"),
)
