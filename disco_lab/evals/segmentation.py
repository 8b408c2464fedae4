"""`disco eval segmentation`: over-/under-segmentation and category accuracy on random sim scenes.

Each scene is rendered in the three cameras (RealSense noise on) and run through the capture
pipeline (``disco_core.perception.pipeline.capture``) exactly as the capture node does; every
segmented object is then labelled with the simulator's ground truth: the object id of the pixel
each back-projected point came from (``SimScene.render_segmentation``), looked up by nearest
neighbour because the pipeline voxel-downsamples. Per scene it counts

- **split**: a ground-truth object that is the majority label of two or more segmented objects
  (a mug whose handle became its own object); the split rate is the share of scenes with one;
- **fragments**: the segmented objects beyond the largest one of each ground-truth object;
- **merged**: a segmented object whose second ground-truth label holds >= 25 % of its points;
- **missed**: a ground-truth object with no segmented object;
- **category**: ``recognise`` on the largest segment of each ground-truth object vs its family.

``--cache DIR`` keeps the rendered frames (npz), so a second run (after a change to the
pipeline) segments the same frames without rendering them again.
"""
from __future__ import annotations


CAMERAS = ("front", "left", "top")


def render(seed: int, num_objects: int):
    """Render one scene: (frames list[Frame], seg {camera: (H, W) int32 object id}, truth {id: (family, colour)}).

    Raises RuntimeError when the objects cannot be placed (crowded draw)."""
    import numpy as np

    from disco_core.perception.pipeline import Frame
    from sim_bridge import SceneSpec, make_scene

    sc = make_scene(seed, SceneSpec(num_objects=num_objects))
    try:
        # colour + depth of every camera first, as `disco reason` does, so the noise stream matches
        frames = []
        for c in CAMERAS:
            f = sc.render_rgbd(c, noise=True)
            frames.append(Frame(c, f.rgb, f.depth_mm, f.K, f.T_base_optical))
        seg = {c: sc.render_segmentation(c).astype(np.int32) for c in CAMERAS}
        truth = {o.id: (o.family, o.color) for o in sc.objects}
    finally:
        sc.close()
    return frames, seg, truth


def _cache_path(cache: str, seed: int, n: int) -> str:
    import os

    return os.path.join(cache, f"scene_{seed}_{n}.npz")


def load_or_render(seed: int, num_objects: int, cache: str = ""):
    import json
    import os

    import numpy as np

    from disco_core.perception.pipeline import Frame

    path = _cache_path(cache, seed, num_objects) if cache else ""
    if path and os.path.exists(path):
        z = np.load(path, allow_pickle=False)
        meta = json.loads(str(z["meta"]))
        if meta.get("error"):
            raise RuntimeError(meta["error"])
        frames = [Frame(c, z[f"{c}_rgb"], z[f"{c}_depth"], z[f"{c}_K"], z[f"{c}_T"]) for c in CAMERAS]
        seg = {c: z[f"{c}_seg"] for c in CAMERAS}
        return frames, seg, {int(k): tuple(v) for k, v in meta["truth"].items()}
    try:
        frames, seg, truth = render(seed, num_objects)
    except RuntimeError as e:
        if path:
            os.makedirs(cache, exist_ok=True)
            np.savez(path, meta=json.dumps({"error": str(e)}))
        raise
    if path:
        os.makedirs(cache, exist_ok=True)
        arrays = {}
        for f in frames:
            arrays.update({f"{f.name}_rgb": f.rgb, f"{f.name}_depth": f.depth_mm, f"{f.name}_K": f.K,
                           f"{f.name}_T": f.T_base_optical, f"{f.name}_seg": seg[f.name]})
        np.savez_compressed(path, meta=json.dumps({"truth": {str(k): list(v) for k, v in truth.items()}}), **arrays)
    return frames, seg, truth


def truth_cloud(frames, seg, stride: int):
    """Back-projected points (N, 3) of all cameras and the object id of the pixel each came from (N,)."""
    import numpy as np

    from disco_core.perception.camera import backproject

    pts, lab = [], []
    for f in frames:
        p, _, pix = backproject(f.depth_mm, f.K, f.T_base_optical, stride=stride)
        pts.append(p)
        lab.append(seg[f.name][pix[:, 1], pix[:, 0]])
    return np.concatenate(pts), np.concatenate(lab)


def score_scene(result, truth: dict, gt_points, gt_labels, match_dist: float = 0.008,
                merge_share: float = 0.25) -> dict:
    """One SceneResult against the ground truth; see the module docstring for the counts."""
    import numpy as np
    from scipy.spatial import cKDTree

    from disco_core.reasoning.categories import recognise

    tree = cKDTree(gt_points)
    segs = []
    for o in result.objects:
        d, j = tree.query(o.points, k=1)
        lab = np.where(d < match_dist, gt_labels[j], -1)
        ids, counts = np.unique(lab[lab >= 0], return_counts=True)
        order = np.argsort(-counts)
        ids, counts = ids[order], counts[order]
        n_lab = int(counts.sum())
        segs.append(dict(id=int(o.id), n=int(len(o.points)), color=o.color,
                         gt=int(ids[0]) if len(ids) else -1,
                         purity=float(counts[0] / n_lab) if n_lab else 0.0,
                         merged_with=int(ids[1]) if len(ids) > 1 and counts[1] >= merge_share * n_lab else -1,
                         label=recognise(o.points, result.table_height)[0]))
    objects = []
    for gid, (family, color) in sorted(truth.items()):
        mine = sorted((s for s in segs if s["gt"] == gid), key=lambda s: -s["n"])
        objects.append(dict(gt=gid, family=family, color=color, segments=len(mine),
                            label=mine[0]["label"] if mine else "",
                            fragment_labels=[s["label"] for s in mine[1:]]))
    return dict(objects=objects, segments=segs,
                split=any(o["segments"] >= 2 for o in objects),
                fragments=sum(max(o["segments"] - 1, 0) for o in objects),
                merged=sum(s["merged_with"] >= 0 for s in segs),
                missed=sum(o["segments"] == 0 for o in objects),
                background=sum(s["gt"] < 0 for s in segs))


def summarise(rows: list) -> dict:
    """Scene rows -> split rate, fragment/merge/miss counts, category accuracy per family."""
    from collections import defaultdict

    ok = [r for r in rows if "error" not in r]
    fam = defaultdict(lambda: [0, 0])
    confusion = defaultdict(lambda: defaultdict(int))
    split_by_family = defaultdict(int)
    for r in ok:
        for o in r["objects"]:
            fam[o["family"]][1] += 1
            fam[o["family"]][0] += o["label"] == o["family"]
            confusion[o["family"]][o["label"] or "(missed)"] += 1
            split_by_family[o["family"]] += o["segments"] >= 2
    n = len(ok)
    times = sorted(r["capture_s"] for r in ok)
    return dict(
        scenes=n, placement_failures=len(rows) - n,
        split_scenes=sum(r["split"] for r in ok), split_rate=sum(r["split"] for r in ok) / max(n, 1),
        split_seeds=[r["seed"] for r in ok if r["split"]],
        split_objects_by_family=dict(split_by_family),
        fragments=sum(r["fragments"] for r in ok), merged=sum(r["merged"] for r in ok),
        merged_seeds=[r["seed"] for r in ok if r["merged"]],
        missed=sum(r["missed"] for r in ok), background_segments=sum(r["background"] for r in ok),
        objects=sum(len(r["objects"]) for r in ok),
        category_accuracy={f: dict(n=v[1], correct=v[0], rate=v[0] / v[1]) for f, v in sorted(fam.items())},
        category_accuracy_all=sum(v[0] for v in fam.values()) / max(sum(v[1] for v in fam.values()), 1),
        confusion={f: dict(v) for f, v in sorted(confusion.items())},
        capture_s_median=times[len(times) // 2] if times else float("nan"),
    )


def evaluate(scenes: int, seed: int, max_objects: int = 4, stride: int = 2, cache: str = "",
             progress: bool = True, checkpoint=None) -> dict:
    """Run the scenes; ``checkpoint(report)`` (optional) is called every 50 scenes, so a long run
    that is interrupted leaves its figures so far."""
    import time

    from tqdm import tqdm

    from disco_core.perception.fusion import PerceptionError
    from disco_core.perception.pipeline import capture

    def report(rows):
        return dict(summary=summarise(rows), scenes=rows,
                    config=dict(scenes=scenes, seed=seed, max_objects=max_objects, stride=stride))

    rows = []
    bar = tqdm(range(scenes), desc="scenes", disable=not progress)
    for k in bar:
        s, n = seed + k, 1 + k % max_objects
        try:
            frames, seg, truth = load_or_render(s, n, cache)
        except RuntimeError as e:
            rows.append(dict(seed=s, num_objects=n, error=str(e)))
            continue
        t0 = time.perf_counter()
        try:
            res, _ = capture(frames, stride=stride)
        except PerceptionError as e:
            rows.append(dict(seed=s, num_objects=n, error=f"{e.code}: {e}"))
            continue
        dt = time.perf_counter() - t0
        gp, gl = truth_cloud(frames, seg, stride)
        row = dict(seed=s, num_objects=n, capture_s=dt, **score_scene(res, truth, gp, gl))
        rows.append(row)
        bar.set_postfix(split=sum(r.get("split", False) for r in rows))
        if checkpoint is not None and (k + 1) % 50 == 0 and k + 1 < scenes:
            checkpoint(report(rows))
    bar.close()
    return report(rows)


def format_summary(s: dict) -> str:
    lines = [f"scenes {s['scenes']} (placement failures {s['placement_failures']}), objects {s['objects']}",
             f"split scenes {s['split_scenes']} ({100 * s['split_rate']:.2f} %), fragments {s['fragments']}, "
             f"merged {s['merged']}, missed {s['missed']}, background segments {s['background_segments']}",
             f"split objects by family: {s['split_objects_by_family']}",
             f"{'family':8} {'n':>5} {'correct':>8} {'rate':>7}   confusion"]
    for f, v in s["category_accuracy"].items():
        conf = ", ".join(f"{k} {c}" for k, c in sorted(s["confusion"][f].items(), key=lambda kv: -kv[1]))
        lines.append(f"{f:8} {v['n']:5d} {v['correct']:8d} {100 * v['rate']:6.1f}%   {conf}")
    lines.append(f"{'all':8} {s['objects']:5d} {'':8} {100 * s['category_accuracy_all']:6.1f}%")
    lines.append(f"capture (fuse + segment) median {1e3 * s['capture_s_median']:.0f} ms per scene")
    return "\n".join(lines)


def run(args) -> int:
    import json
    import os
    import sys

    if args.scenes < 1 or args.max_objects < 1 or args.max_objects > 4 or args.stride < 1:
        print("disco eval segmentation: --scenes >= 1, --max-objects in 1..4, --stride >= 1", file=sys.stderr)
        return 2

    def write(rep):
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as f:
            json.dump(rep, f, indent=1)

    rep = evaluate(args.scenes, args.seed, args.max_objects, args.stride, args.cache, not args.no_progress,
                   checkpoint=write if args.json else None)
    print(format_summary(rep["summary"]))
    if args.json:
        write(rep)
        print(f"report: {args.json}")
    return 0
