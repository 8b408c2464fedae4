"""disco eval approach: approach-direction keyframes on validation instances (physics trials).

For each held-out instance and asked direction (``top`` = from above, ``side`` = horizontal from
the robot towards the object, ``left`` / ``right`` / ``front`` / ``behind`` as the operator behind
the robot sees them; disco_core.reasoning.approach), two requests:

- ``position``: what the cell did before approach keyframes: only the position keyframe moves,
  to the face of the cloud the hand meets first (the mean of the points within 1 cm of the
  cloud's extreme along -direction);
- ``position+approach``: the same position keyframe plus a TYPE_APPROACH keyframe on the
  direction (gamma ``--gamma-approach``, default the sampler's; a comma list gives one row each).

Measured per row: share of grasps whose approach axis is within ``--within-deg`` (30) of the asked
direction, lift success in the physics trial ``disco eval sampler`` uses, and both at once. A
geometry-only sweep over approach gammas (no physics, ``--sweep-samples`` per case) gives the
share within 30 degrees against gamma. Prints tables, writes JSON.
"""
from __future__ import annotations


def face_point(cloud, direction, band: float = 0.01):
    """(3,) the mean of the cloud points within ``band`` m of its extreme along -direction: the
    face a hand approaching along ``direction`` meets first (the position-only keyframe)."""
    import numpy as np

    h = -np.asarray(cloud, float) @ np.asarray(direction, float)
    return np.asarray(cloud, float)[h >= h.max() - band].mean(0)


def run(args) -> int:
    import json
    import os
    import time

    import numpy as np
    import torch
    from tqdm import tqdm

    from disco_core import inpainting as ip
    from disco_core.grasps import sampler as gs
    from disco_core.reasoning.approach import approach_from_instruction
    from disco_lab.evals.sampler import split_cases, trial_outcomes

    torch.set_num_threads(args.threads)
    s = gs.GraspSampler.load(args.model)
    if s.rotation != "zy":
        print(f"error: {args.model} uses the '{s.rotation}' rotation columns; approach keyframes need a 'zy' model "
              "(disco train --rotation zy)")
        return 1
    t0 = time.time()
    cases = [] if args.skip_trials else split_cases(args.data, "validation", args.instances)
    if args.skip_trials:
        from disco_core.grasps import dataset as ds

        held = ds.split_records(ds.load_manifest(args.data), "validation")
        held = held[: args.instances] if args.instances else held
        cases = [(r, ds.read_shard(os.path.join(args.data, r["file"])), None) for r in held]
    if not cases:
        print(f"error: no validation instances in {args.data}")
        return 1
    dirs = [d.strip() for d in args.directions.split(",") if d.strip()]
    rng = np.random.default_rng(args.seed)
    gams = [float(x) if float(x) > 0 else ip.GAMMA_DEFAULTS["approach"] for x in str(args.gamma_approach).split(",")]
    reqs = [("position", None)] + [(f"position+approach g={g:g}", g) for g in gams]

    def asked(name, cloud):
        ask = approach_from_instruction(f"grasp it from the {name}", object_position=cloud.mean(0))
        if ask is None or ask.label != name:
            raise ValueError(f"--directions: '{name}' is not one of top, side, left, right, front, behind")
        return np.asarray(ask.direction)

    def requests(z, name):
        d = asked(name, z["cloud"])
        pk = gs.KeyframeSpec(face_point(z["cloud"], d), (True, True, True), 0, "")
        ak = gs.KeyframeSpec(np.zeros(3), type=ip.TYPE_APPROACH, direction=d)
        return d, pk, ak

    rows = []
    for r, z, runner in tqdm(cases, desc="approach", unit="inst"):
        for name in dirs:
            d, pk, ak = requests(z, name)
            for label, gm in reqs:
                out = s.sample(z["cloud"], [pk] if gm is None else [pk, ak], mode="disco", n=args.samples,
                               seed=args.seed + 13 * r["idx"], gamma_by_type={"approach": gm or 1.0})
                ang = gs.approach_angle_deg(out.T, d)
                within = ang <= args.within_deg
                row = dict(idx=r["idx"], family=r["family"], direction=name, request=label,
                           within=float(within.mean()), mean_deg=float(ang.mean()), dkey_cm=float(100 * out.dkey.mean()))
                if runner is not None:
                    ok = np.array([t[0] for t in trial_outcomes(runner, out, rng)])
                    row.update(success=float(ok.mean()), success_within=float((ok & within).mean()))
                rows.append(row)
    sweep = []
    for gm in [float(x) for x in args.sweep_gammas.split(",") if x.strip()]:
        for name in dirs:
            acc = []
            for r, z, _ in cases:
                d, pk, ak = requests(z, name)
                out = s.sample(z["cloud"], [pk, ak], mode="disco", n=args.sweep_samples, seed=args.seed + 17 * r["idx"],
                               gamma_by_type={"approach": gm}, rank=False)
                acc.append(gs.approach_angle_deg(out.T, d))
            a = np.concatenate(acc)
            sweep.append(dict(gamma_approach=gm, direction=name, within=float((a <= args.within_deg).mean()),
                              mean_deg=float(a.mean())))

    def mean(rs, k):
        v = [x[k] for x in rs if k in x]
        return float(np.mean(v)) if v else float("nan")

    summary = []
    print(f"\nvalidation instances: {len(cases)}, {args.samples} grasps per instance x direction x request; "
          f"model {args.model}")
    print(f"{'direction':9s} {'request':24s} {'within %g deg' % args.within_deg:>14s} {'mean deg':>9s} "
          f"{'lift success':>13s} {'lifted+within':>14s} {'D_key cm':>9s}")
    for name in dirs:
        for label, _ in reqs:
            rs = [x for x in rows if x["direction"] == name and x["request"] == label]
            line = dict(direction=name, request=label, **{k: mean(rs, k) for k in
                                                          ("within", "mean_deg", "success", "success_within", "dkey_cm")})
            line["per_family_within"] = {f: mean([x for x in rs if x["family"] == f], "within")
                                         for f in sorted({x["family"] for x in rs})}
            line["per_family_success"] = {f: mean([x for x in rs if x["family"] == f], "success")
                                          for f in sorted({x["family"] for x in rs})}
            summary.append(line)
            print(f"{name:9s} {label:24s} {line['within']:14.1%} {line['mean_deg']:9.1f} {line['success']:13.1%} "
                  f"{line['success_within']:14.1%} {line['dkey_cm']:9.2f}")
    if sweep:
        print(f"\ngeometry-only sweep (position + approach, {args.sweep_samples} samples per case)")
        print(f"{'gamma_approach':>14s} {'direction':9s} {'within':>8s} {'mean deg':>9s}")
        for w in sweep:
            print(f"{w['gamma_approach']:14g} {w['direction']:9s} {w['within']:8.1%} {w['mean_deg']:9.1f}")
    res = dict(model=args.model, heldout_instances=len(cases), gamma_approach=gams, within_deg=args.within_deg,
               command="disco eval approach " + " ".join(
                   f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()
                   if k not in ("_module", "command", "subcommand") and not isinstance(v, bool)),
               summary=summary, rows=rows, sweep=sweep, seconds=round(time.time() - t0, 1))
    if args.out_json:
        os.makedirs(os.path.dirname(args.out_json) or ".", exist_ok=True)
        with open(args.out_json, "w") as f:
            json.dump(res, f, indent=1)
        print(f"wrote {args.out_json}")
    print(f"{res['seconds']:.0f} s")
    return 0
