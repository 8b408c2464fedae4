"""`disco train`: train the grasp diffusion model on CPU and write models/grasp_diffusion/, or with
``--env pusht`` the Push-T diffusion policy into models/pusht_policy/.

The arguments and their help; the work is ``disco_lab.training.run`` / ``disco_lab.policy.train.run``.
"""
from __future__ import annotations

from disco_cli.command import Command, add_env_argument, by_env

# --env -> the lab function that trains that model
TRAINERS = {"grasps": "disco_lab.training:run", "pusht": "disco_lab.policy.train:run"}


HELP = ("train the grasp diffusion model (CPU; --condition none|language|goal) and write checkpoint + config + "
        "metrics; --env pusht: the Push-T diffusion policy")


def add_arguments(p):
    add_env_argument(p, TRAINERS, "grasps: the grasp diffusion model; pusht: the Push-T diffusion policy")
    p.add_argument("--data", default=None, help="default: data/grasps, with --env pusht data/pusht/demos.npz")
    p.add_argument("--out", default=None, help="default: models/grasp_diffusion, with --env pusht models/pusht_policy")
    p.add_argument("--iters", type=int, default=20000)
    p.add_argument("--minutes", type=float, default=25.0, help="wall-clock budget; stops early")
    p.add_argument("--batch-instances", type=int, default=32)
    p.add_argument("--grasps-per-instance", type=int, default=8)
    p.add_argument("--points", type=int, default=256, help="cloud points fed to the encoder")
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--batch", type=int, default=64, help="--env pusht: action windows per batch")
    p.add_argument("--width", type=int, default=256)
    p.add_argument("--depth", type=int, default=4)
    p.add_argument("--feat", type=int, default=128)
    p.add_argument("--diffusion-steps", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--log-every", type=int, default=200)
    p.add_argument("--loss-plot", default="docs/figures/train_loss.png", help="PNG of the loss curves ('' = none)")
    p.add_argument("--canonical", action="store_true",
                   help="train on one of the two half-turn-symmetric versions of each grasp")
    p.add_argument("--init", default="", help="start from this checkpoint's weights (same network sizes); e.g. "
                   "a model of the other rotation representation: its cloud encoder carries over")
    p.add_argument("--rotation", default="zy", choices=("zy", "xy"),
                   help="rotation columns of the grasp vector: zy = [approach z, closing y] (the approach axis is "
                        "linear in the sample, needed for approach keyframes); xy = [x, y] (models before)")
    p.add_argument("--condition", default="none", choices=("none", "language", "goal"),
                   help="none = DISCO's unconditional model; language = LangDiff; goal = GoalDiff")
    p.add_argument("--tasks", default="config/eval/paper_tasks.yaml", help="task file (conditional models)")
    p.add_argument("--task-split", default="seen", help="conditional models learn these tasks' grasps only")
    p.add_argument("--goal-noise", type=float, default=0.1,
                   help="GoalDiff: std of the noise on the goal point (normalised units, ~0.5-1 cm): the goals it "
                        "will get are keyframes, not the grasp's own position")


COMMANDS = (
    Command("train", HELP, add_arguments, by_env(TRAINERS, {
        "grasps": {"data": "data/grasps", "out": "models/grasp_diffusion"},
        "pusht": {"data": "data/pusht/demos.npz", "out": "models/pusht_policy"}})),
)
