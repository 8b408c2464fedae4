"""`disco eval ...`: run an evaluation and print its table.

- ``disco eval approach``: approach-direction keyframes on held-out instances (physics trials).
- ``disco eval cell``: the paper's real-robot table, in our simulated cell (every node, execute on).
- ``disco eval paper``: the paper's grasp-pose table (its 16 tasks x its five methods), measured here.
- ``disco eval pusht``: the paper's Push-T column with the diffusion policy (disco_lab.policy.evaluate).
- ``disco eval reasoner``: the offline keyframe reasoner on simulated scenes, per-category accuracy.
- ``disco eval sampler``: physics evaluation of the grasp diffusion model on held-out instances.
- ``disco eval segmentation``: over-/under-segmentation and category accuracy on random sim scenes.
- ``disco eval steps``: what fewer reverse diffusion steps and fewer samples cost, in one run.
"""
from __future__ import annotations

from disco_lab.evals.cell import METHODS as CELL_METHODS, SCENES
from disco_lab.evals.paper import METHODS as PAPER_METHODS
from disco_cli.command import Command

# sim_bridge.trial.PROTOCOLS, written out so that parsing the command line loads no MuJoCo
# (test_sim_trial checks the two agree)
PROTOCOLS = ("strict", "se3dif")


GROUP_HELP = "run an evaluation and print its table"


HELP_APPROACH = "approach keyframes on held-out instances: share within 30 deg of the asked direction, lift success"


def add_tabletop_model_arguments(p):
    """--model, --data, --instances of the evaluations of the committed tabletop model."""
    p.add_argument("--model", default="models/grasp_diffusion")
    p.add_argument("--data", default="data/grasps")
    p.add_argument("--instances", type=int, default=0, help="limit held-out instances (0 = all)")


def add_approach_arguments(p):
    add_tabletop_model_arguments(p)
    p.add_argument("--directions", default="top,side")
    p.add_argument("--samples", type=int, default=16, help="grasps sampled and trialled per instance x direction x row")
    p.add_argument("--gamma-approach", default="0", help="comma list, one position+approach row each (with physics); "
                   "0 = the sampler's default for approach keyframes")
    p.add_argument("--sweep-gammas", default="0.01,0.1,1,10,100", help="geometry-only sweep ('' = none)")
    p.add_argument("--sweep-samples", type=int, default=32)
    p.add_argument("--within-deg", type=float, default=30.0)
    p.add_argument("--skip-trials", action="store_true", help="geometry only (no physics)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out-json", default="models/grasp_diffusion/eval_approach.json")


HELP_CELL = "the paper's real-robot table in the simulated cell: goaldiff / vanilla / disco, single / cluttered scenes"


def add_cell_arguments(p):
    p.add_argument("--tasks", default="config/eval/paper_tasks.yaml")
    p.add_argument("--trials", type=int, default=20, help="goals per scene kind x split x method")
    p.add_argument("--methods", default=",".join(CELL_METHODS))
    p.add_argument("--scenes", default=",".join(SCENES))
    p.add_argument("--splits", default="seen,unseen")
    p.add_argument("--goal-model", default="models/grasp_goaldiff", help="GoalDiff checkpoint for mode goaldiff")
    p.add_argument("--split", default="validation", choices=("validation", "test"),
                   help="the range the scene seeds are drawn from: validation (the default; every choice is made there) or test (new, reported only)")
    p.add_argument("--lift-min", type=float, default=0.05, help="m the target must rise")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="/tmp/disco_eval_cell", help="folder for the cell's logs")
    p.add_argument("--from-json", default="", help="only print/write the tables of an earlier run's JSON (its rows)")
    p.add_argument("--out-json", default="models/grasp_diffusion/eval_cell.json")
    p.add_argument("--out-md", default="docs/figures/eval_cell.md")
    p.add_argument("--png", default="docs/figures/eval_cell.png")


HELP_PAPER = "the paper's grasp-pose table: 16 tasks x 5 methods (+ ground-truth keyframes), JSON + markdown + PNG"


def add_paper_arguments(p):
    p.add_argument("--tasks", default="config/eval/paper_tasks.yaml", help="task file (other wordings: another file)")
    p.add_argument("--data", default="data/grasps_free", help="dataset whose --split instances are evaluated")
    p.add_argument("--split", default="validation", choices=("validation", "test"),
                   help="the object instances of --data evaluated: validation (the default; every choice is made there) or test (new, reported only)")
    p.add_argument("--model", default="models/grasp_diffusion_free", help="the unconditional model (none/vanilla/disco)")
    p.add_argument("--langdiff", default="models/grasp_langdiff")
    p.add_argument("--goaldiff", default="models/grasp_goaldiff")
    p.add_argument("--methods", default=",".join(PAPER_METHODS))
    p.add_argument("--only", default="", help="comma list of task names (default: all)")
    p.add_argument("--trials", type=int, default=50, help="trials per task and method")
    p.add_argument("--instances", type=int, default=0, help="limit the split's instances per family (0 = all)")
    p.add_argument("--env", default="free", choices=("free", "table"), help="trial environment")
    p.add_argument("--protocol", default="strict", choices=PROTOCOLS,
                   help="trial protocol: strict (approach, gravity, lift and shake; ours) or se3dif "
                        "(SE(3)-DiffusionFields' evaluator, the paper's: gravity off, hand placed at the grasp, "
                        "close, pull up, object within 0.3 m; --env free only)")
    p.add_argument("--gamma", type=float, default=0.0, help="DISCO's gamma (0 = the sampler's default per type)")
    p.add_argument("--keyframe-noise-cm", type=float, default=0.0,
                   help="move every trial's position keyframes by this much Gaussian noise (cm per axis; "
                        "the same noisy keyframes for every method): a VLM's imprecision")
    p.add_argument("--screen", default="hand", choices=("hand", "none"),
                   help="hand: keep the samples whose open hand clears the observed cloud on its way in (every "
                        "method alike); none: every raw sample is a trial (the paper's protocol)")
    p.add_argument("--oversample", type=int, default=4, help="with --screen hand: samples drawn per trial kept")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--from-json", default="",
                   help="only re-summarise an earlier run's JSON (its rows; its recorded command kept) and write "
                        "--out-json / --out-md / --png")
    p.add_argument("--out-json", default="models/grasp_diffusion_free/eval_paper.json")
    p.add_argument("--out-md", default="docs/figures/eval_paper.md")
    p.add_argument("--png", default="docs/figures/eval_paper.png")


HELP_PUSHT = "Push-T with the diffusion policy: none / vanilla / DISCO per detour task, env success and instruction followed"


def add_pusht_arguments(p):
    p.add_argument("--policy", default="models/pusht_policy/policy.pt")
    p.add_argument("--tasks", default="left,right,top,down", help="detour sides (left/right seen, top/down unseen)")
    p.add_argument("--methods", default="none,vanilla,disco")
    p.add_argument("--trials", type=int, default=50, help="trials per task and method (the same seeds for every method)")
    p.add_argument("--split", default="validation", choices=("validation", "test"),
                   help="seed range: validation for choices, test for the reported table")
    p.add_argument("--gamma", type=float, default=1.0, help="DISCO's gamma")
    p.add_argument("--radius", type=float, default=10.0, help="px: a keyframe is released within this of the pusher")
    p.add_argument("--key-noise", type=float, default=0.0, help="px of Gaussian noise on the keyframe")
    p.add_argument("--out", default="models/pusht_policy/eval", help="folder for pusht_eval.json and the rollouts PNG")
    p.add_argument("--no-progress", action="store_true")


HELP_REASONER = "offline keyframe reasoner on sim scenes: keyframe within 3 cm of the intended part, per category"


def add_reasoner_arguments(p):
    p.add_argument("--instructions", default="config/eval/reasoner_instructions.yaml",
                   help="evaluation set (YAML)")
    p.add_argument("--scenes", type=int, default=8, help="scenes per object family")
    p.add_argument("--seed", type=int, default=7000, help="base seed of the scenes")
    p.add_argument("--max-objects", type=int, default=3, help="clutter: 1..N objects per scene")
    p.add_argument("--tolerance", type=float, default=0.03, help="metres")
    p.add_argument("--no-noise", action="store_true", help="noise-free depth")
    p.add_argument("--families", nargs="*", default=None, help="only these families")
    p.add_argument("--failures", action="store_true", help="list every failed trial")
    p.add_argument("--json", default="", help="also write the report to this JSON file")


HELP_SAMPLER = "evaluate the grasp sampler on held-out instances (physics trials): table, JSON, plots"


def add_sampler_arguments(p):
    p.add_argument("--model", default="models/grasp_diffusion")
    p.add_argument("--data", default="data/grasps")
    p.add_argument("--instances", type=int, default=0, help="limit held-out instances (0 = all)")
    p.add_argument("--split", default="validation", choices=("validation", "test"),
                   help="the object instances of --data evaluated: validation (the default; every choice is made there) or test (new, reported only)")
    p.add_argument("--uncond-samples", type=int, default=32)
    p.add_argument("--samples", type=int, default=8, help="grasps sampled (and trialled) per keyframe case")
    p.add_argument("--noise-cm", default="0,2,5")
    p.add_argument("--modes", default="none,vanilla,disco")
    p.add_argument("--gammas", default="1e-5,1e-4,1e-3,1e-2,1e-1,1,10")
    p.add_argument("--sweep-noise-cm", type=float, default=2.0)
    p.add_argument("--skip-sweep", action="store_true")
    p.add_argument("--skip-cond", action="store_true", help="skip parts 1-2 (run the sweep alone)")
    p.add_argument("--top-k", type=int, default=0, help="trial only the k best-ranked of each batch (0 = all)")
    p.add_argument("--env", default="table", choices=("table", "free"),
                   help="trial environment: on the table (the cell) or free space (the paper's grasp-pose protocol)")
    p.add_argument("--protocol", default="strict", choices=PROTOCOLS,
                   help="trial protocol: strict (approach, gravity, lift and shake; ours) or se3dif "
                        "(SE(3)-DiffusionFields' evaluator, the paper's: gravity off, hand placed at the grasp, "
                        "close, pull up, object within 0.3 m; --env free only)")
    p.add_argument("--table-z", type=float, default=None,
                   help="give the sampler the table half-space (its OSQP rows), as the cell does: the table top z (m)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out-json", default="models/grasp_diffusion/eval_metrics.json")
    p.add_argument("--fig-dir", default="docs/figures")


HELP_SEGMENTATION = "split rate (one object, two segments) and per-family category accuracy on random sim scenes"


def add_segmentation_arguments(p):
    p.add_argument("--scenes", type=int, default=1000, help="number of scenes (seeds seed..seed+scenes-1)")
    p.add_argument("--seed", type=int, default=50000, help="first seed")
    p.add_argument("--max-objects", type=int, default=4, help="scene k holds 1 + k %% max-objects objects")
    p.add_argument("--stride", type=int, default=2, help="back-projection stride (the capture node's default)")
    p.add_argument("--cache", default="", help="directory for rendered frames (reused when present)")
    p.add_argument("--json", default="", help="write the report (summary + per-scene rows) here")
    p.add_argument("--no-progress", action="store_true")


HELP_STEPS = "success and latency against reverse steps x samples per request (held-out physics trials)"


def add_steps_arguments(p):
    add_tabletop_model_arguments(p)
    p.add_argument("--steps", default="10,20,30,50")
    p.add_argument("--samples", default="16,32,64,128")
    p.add_argument("--trials", type=int, default=8, help="grasps trialled per request (the first ones drawn)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out-json", default="")
    p.add_argument("--png", default="")


COMMANDS = (
    Command("approach", HELP_APPROACH, add_approach_arguments, "disco_lab.evals.approach:run"),
    Command("cell", HELP_CELL, add_cell_arguments, "disco_lab.evals.cell:run"),
    Command("paper", HELP_PAPER, add_paper_arguments, "disco_lab.evals.paper:run"),
    Command("pusht", HELP_PUSHT, add_pusht_arguments, "disco_lab.policy.evaluate:run"),
    Command("reasoner", HELP_REASONER, add_reasoner_arguments, "disco_lab.evals.reasoner:run"),
    Command("sampler", HELP_SAMPLER, add_sampler_arguments, "disco_lab.evals.sampler:run"),
    Command("segmentation", HELP_SEGMENTATION, add_segmentation_arguments, "disco_lab.evals.segmentation:run"),
    Command("steps", HELP_STEPS, add_steps_arguments, "disco_lab.evals.steps:run"),
)
