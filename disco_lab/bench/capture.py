"""`disco bench capture`: time per capture sub-step (fuse the cameras, table removal, segmentation).

Renders ``--scenes`` simulated scenes (three cameras, RealSense noise; ``--cache`` reuses the
frames ``disco eval segmentation --cache`` wrote) and runs ``disco_core.perception.pipeline.capture``
on each scene's frames ``--repeats`` times per variant, the variants interleaved so both see
the same load on a shared machine:

- ``before``: the pipeline as it was before issue #14 (outlier removal on the whole voxelised
  cloud, RANSAC on all low points every capture, no part fusion);
- ``after``: the defaults (RANSAC on a sample of the low points, or the plane reused while the
  cameras stand still (``PlaneCache``, kept across the repeats as the capture node keeps it),
  outlier removal above the table only, part fusion).

Prints median and p90 per step and of the total; ``label`` is the category scorer the capture
node runs on each object for ``Object.label``.
"""
from __future__ import annotations


STEPS = ("backproject", "crop", "voxel", "outliers", "plane", "cluster", "fuse_parts", "describe", "label")


def variants():
    from disco_core.perception.fusion import SceneParams

    return {"before": SceneParams(table_first=False, plane_sample=0, fuse_parts=False),
            "after": SceneParams()}


def time_capture(frames, params, stride: int, plane_cache=None) -> dict:
    """One capture + the node's labelling: seconds per step, and 'total'."""
    import time

    from disco_core.perception.pipeline import capture
    from disco_core.reasoning.categories import recognise

    T: dict = {}
    t0 = time.perf_counter()
    res, _ = capture(frames, params, stride, timings=T, plane_cache=plane_cache)
    t1 = time.perf_counter()
    for o in res.objects:
        recognise(o.points, res.table_height)
    T["label"] = time.perf_counter() - t1
    T["total"] = time.perf_counter() - t0
    T["objects"] = len(res.objects)
    return T


def stats(samples: list) -> dict:
    """{step: {median_ms, p90_ms}} over a list of timing dicts."""
    import numpy as np

    out = {}
    for k in STEPS + ("total",):
        v = [s.get(k, 0.0) for s in samples]
        out[k] = dict(median_ms=1e3 * float(np.median(v)), p90_ms=1e3 * float(np.percentile(v, 90)))
    return out


def run(args) -> int:
    import json
    import os
    import sys

    from disco_core.perception.fusion import PlaneCache
    from disco_lab.evals.segmentation import load_or_render

    names = [v for v in args.variants.split(",") if v]
    table = variants()
    bad = [v for v in names if v not in table]
    if bad or args.scenes < 1 or args.repeats < 1:
        print(f"disco bench capture: --variants from {sorted(table)} (got {bad}), --scenes/--repeats >= 1",
              file=sys.stderr)
        return 2
    scenes, k = [], 0
    while len(scenes) < args.scenes and k < 10 * args.scenes:
        try:
            scenes.append(load_or_render(args.seed + k, 1 + k % 4, args.cache)[0])
        except RuntimeError:   # placement failure in a crowded draw
            pass
        k += 1
    samples = {v: [] for v in names}
    caches = {v: [PlaneCache() for _ in scenes] for v in names}
    for _ in range(args.repeats):
        for i, fr in enumerate(scenes):
            for v in names:
                samples[v].append(time_capture(fr, table[v], args.stride, caches[v][i] if v == "after" else None))
    figures = {v: stats(s) for v, s in samples.items()}
    print(f"{len(scenes)} scenes x {args.repeats} captures per variant, stride {args.stride}; ms")
    print(f"{'step':12}" + "".join(f" {v + ' med':>11} {v + ' p90':>11}" for v in names))
    for step in STEPS + ("total",):
        print(f"{step:12}" + "".join(f" {figures[v][step]['median_ms']:11.1f} {figures[v][step]['p90_ms']:11.1f}"
                                     for v in names))
    if "after" in caches:
        hits = sum(c.hits for c in caches["after"])
        misses = sum(c.misses for c in caches["after"])
        print(f"after: table plane reused {hits} times, fitted {misses} times")
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as f:
            json.dump(dict(figures=figures, scenes=len(scenes), repeats=args.repeats, stride=args.stride), f, indent=1)
        print(f"report: {args.json}")
    return 0
