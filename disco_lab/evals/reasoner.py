"""`disco eval reasoner`: the offline keyframe reasoner on simulated scenes, per-category accuracy."""
from __future__ import annotations


def run(args) -> int:
    import json
    from disco_lab.evals import reasoner_scoring as C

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
