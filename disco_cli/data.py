"""`disco data ...`: build training data.

- ``disco data generate``: physics-labelled grasp dataset from the simulated cell (resumable), or
  with ``--env pusht`` the scripted expert's Push-T demonstrations (disco_lab.policy.data).
"""
from __future__ import annotations

from disco_cli.command import Command, add_env_argument, by_env

# --env -> the lab function that generates that data
GENERATORS = {"grasps": "disco_lab.data:run", "pusht": "disco_lab.policy.data:run"}

GROUP_HELP = "build training data"


HELP_GENERATE = ("generate the grasp diffusion training set (antipodal candidates + physics trials), "
                 "or Push-T expert demonstrations (--env pusht)")


def add_generate_arguments(p):
    add_env_argument(p, GENERATORS, "grasps: the grasp diffusion training set; pusht: expert Push-T demonstrations")
    p.add_argument("--out", default=None, help="dataset root (default: data/grasps, with --env pusht data/pusht)")
    p.add_argument("--instances", type=int, default=200, help="object instances")
    p.add_argument("--families", default="mug,bottle,hammer,fork")
    p.add_argument("--success-per-instance", type=int, default=100, help="stop an instance at this many successes")
    p.add_argument("--max-trials", type=int, default=400, help="max physics trials per instance")
    p.add_argument("--batch", type=int, default=50, help="candidates drawn per round")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--points", type=int, default=1024, help="points kept of the partial cloud")
    p.add_argument("--heldout-every", type=int, default=10)
    p.add_argument("--shard", default="0/1", help="k/n: this process does instances with idx %% n == k")
    p.add_argument("--only-families", default="",
                   help="generate only the instances of these families (comma list; the set's family cycle and "
                        "seeds stay those of --families), e.g. to give one family other --max-trials")
    p.add_argument("--test-instances", type=int, default=0,
                   help="instead of the train/validation set, add this many TEST instances (new objects, scene "
                        "seeds from disco_core.grasps.dataset.TEST_SEED_BASE on, families in turn) to --out; "
                        "give the set's own --families/--seed/--free-space; --max-trials 0 labels none (the "
                        "evaluations need only the object and its cloud)")
    p.add_argument("--free-space", action="store_true",
                   help="label grasps in free space (no table; the object is held until the fingers close, then "
                        "released): the paper's grasp-pose protocol; approaches over the whole sphere")
    pusht = p.add_argument_group("--env pusht")
    pusht.add_argument("--episodes", type=int, default=200, help="expert episodes (LEFT / RIGHT detours in turn)")
    pusht.add_argument("--max-minutes", type=float, default=0.0, help="stop after this long (0 = no limit)")
    pusht.add_argument("--no-progress", action="store_true")


COMMANDS = (
    Command("generate", HELP_GENERATE, add_generate_arguments, by_env(GENERATORS, {"grasps": {"out": "data/grasps"},
                                                                                  "pusht": {"out": "data/pusht"}})),
)
