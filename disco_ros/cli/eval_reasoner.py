"""`disco eval reasoner`: the offline keyframe reasoner on simulated scenes, per-category accuracy."""
from __future__ import annotations

HELP = "offline keyframe reasoner on sim scenes: keyframe within 3 cm of the intended part, per category"


def add_arguments(p):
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


def main(args) -> int:
    import json
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from . import _reasoner_common as C

    es = C.load_eval_set(args.instructions)
    if "composed" in es:  # scene-per-task sets (composed references): --scenes seeds per scene spec
        rep = C.evaluate_composed(es, args.scenes, args.seed, not args.no_noise, args.tolerance)
        text, figures = C.summarise_composed(rep)
        rep["negatives"] = []
    else:
        rep = C.evaluate(es, args.scenes, args.seed, args.max_objects, not args.no_noise, args.tolerance,
                         families=args.families)
        text, figures = C.summarise(rep)
    print(text)
    fails = [t for t in rep["trials"] if not t["ok"]]
    if args.failures and fails:
        print("\nfailures:")
        for t in fails:
            if not t.get("unclear"):
                print(f"  seed {t['seed']} {t.get('family') or t.get('category'):6} {t['instruction']!r}: "
                      f"{t['reason']}")
    for n in rep["negatives"]:
        if not n["ok"] or args.failures:
            print(f"  negative {n['instruction']!r} (seed {n['seed']}): expected {n['expected']}, got {n['got']}: "
                  f"{n['message']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(figures=figures, report=rep), f, indent=1, default=str)
    return 0
