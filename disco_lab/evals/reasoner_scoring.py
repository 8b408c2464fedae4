"""Scoring of the offline reasoner on simulated scenes (`disco eval reasoner`): the evaluation set, one
trial's score against ground truth, and the per-category summaries."""
from __future__ import annotations

import numpy as np

from disco_core.vocabulary import ALL_FAMILIES
from disco_lab.scenes import match_gt, sim_scene_input

DEFAULT_SET = "config/eval/reasoner_instructions.yaml"
OTHER_FAMILIES = ALL_FAMILIES   # the vocabulary's benchmark and distractor families


def load_eval_set(path: str = DEFAULT_SET) -> dict:
    import os

    import yaml

    if not os.path.isabs(path) and not os.path.exists(path):
        here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        path = os.path.join(here, path)
    with open(path) as f:
        d = yaml.safe_load(f)
    for k, t in enumerate(d.get("tasks", [])):
        for key in ("family", "task", "expect", "instructions"):
            if key not in t:
                raise ValueError(f"{path}: tasks[{k}] lacks '{key}'")
    return d


def eval_scene_specs(family: str, n: int, base_seed: int, max_objects: int = 3):
    """Yield (seed, SceneSpec) with exactly one object of `family` plus 0..max_objects-1 distractors."""
    from sim_bridge import SceneSpec

    rng = np.random.default_rng(base_seed)
    others = [f for f in OTHER_FAMILIES if f != family]
    for k in range(n):
        m = 1 + k % max_objects
        fams = [family] + [str(f) for f in rng.choice(others, m - 1, replace=False)]
        yield base_seed + k, SceneSpec(families=fams, num_objects=m)


DEEP_INSIDE = 0.01   # m from every surface sample: a key point this far inside a part is on it


def score_trial(res, scene_input, gt_by_id: dict, target_gt, expect: list, side: str | None, reasoner,
                tol: float = 0.03) -> dict:
    """Judge one reasoner result against ground truth (evaluation only)."""
    out = dict(ok=False, reason="", dist=float("nan"), nearest_part="")
    if not res.ok:
        out["reason"] = f"{res.error_code}: {res.message}"
        return out
    g = gt_by_id.get(res.target.id)
    if g is None or g.id != target_gt.id:
        out["reason"] = f"wrong object: chose {res.target.describe()} (gt {g.family if g else 'none'})"
        return out
    p = np.asarray(res.keyframes[0].position)
    # a key point deep inside a part's hull is on it: the TCP of a grasp across a part ends there
    # (a bottle taken from its side, a narrow mug held across its body: on the axis). A point near
    # the surface is judged by its distance to it, so surface key points keep their measure.
    surface = {q: float(np.min(np.linalg.norm(v - p, axis=1))) for q, v in g.part_points.items()}
    dists = {q: 0.0 if d > DEEP_INSIDE and _inside(p, g.part_points[q]) else d for q, d in surface.items()}
    d = min(dists[q] for q in expect if q in dists)
    out["dist"] = d
    out["nearest_part"] = min(dists, key=dists.get)
    if d > tol:
        out["reason"] = f"keyframe {d * 100:.1f} cm from the {'/'.join(expect)} (nearest part: {out['nearest_part']})"
        return out
    if side:
        # that side either by where the key point is (a lying tool's end) or by where the hand
        # comes from (an approach keyframe moving in from that side, for an upright object)
        dvec = reasoner.side_dir(side, scene_input)
        c = np.concatenate([v for v in g.part_points.values()]).mean(axis=0)
        from_side = any(k.direction is not None and float(np.asarray(k.direction)[:2] @ dvec) < -0.7
                        for k in res.keyframes[1:])
        if float((p[:2] - c[:2]) @ dvec) <= 0.005 and not from_side:
            out["reason"] = f"keyframe not on the {side} side, and no approach from it"
            return out
    out["ok"] = True
    return out


def _inside(p: np.ndarray, points: np.ndarray) -> bool:
    """Whether p (3,) lies in the convex hull of points (N, 3)."""
    from scipy.spatial import Delaunay, QhullError

    try:
        return bool(Delaunay(points).find_simplex(p) >= 0)
    except (QhullError, ValueError):   # too few or flat points: no volume to be inside
        return False


def evaluate(eval_set: dict, scenes_per_family: int = 8, base_seed: int = 7000, max_objects: int = 3,
             noise: bool = True, tol: float = 0.03, progress: bool = True, families=None,
             negative_seeds: int = 2) -> dict:
    """Run the offline reasoner over sim scenes for every task of the set. Returns a report dict."""
    from tqdm import tqdm

    from disco_core.reasoning.offline import OfflineReasoner

    reasoner = OfflineReasoner()
    tasks = [t for t in eval_set["tasks"] if families is None or t["family"] in families]
    fams = sorted({t["family"] for t in tasks}, key=OTHER_FAMILIES.index)
    trials = []
    bar = tqdm(total=len(fams) * scenes_per_family, desc="scenes", disable=not progress)
    for fi, fam in enumerate(fams):
        for seed, spec in eval_scene_specs(fam, scenes_per_family, base_seed + 1000 * fi, max_objects):
            try:
                si, gt, _ = sim_scene_input(seed, spec, noise=noise)
            except RuntimeError as e:  # placement failure in a crowded draw
                bar.update(1)
                trials.append(dict(family=fam, seed=seed, task="(scene)", split="", instruction="", ok=False,
                                   reason=f"scene: {e}", dist=float("nan"), nearest_part=""))
                continue
            target_gt = next(g for g in gt if g.family == fam)
            gt_by_id = match_gt(si, gt)
            for t in tasks:
                if t["family"] != fam:
                    continue
                for text in t["instructions"]:
                    instr = text.replace("{color}", target_gt.color)
                    res = reasoner.reason(instr, si)
                    sc = score_trial(res, si, gt_by_id, target_gt, t["expect"], t.get("side"), reasoner, tol)
                    trials.append(dict(family=fam, seed=seed, task=t["task"], split=t.get("split", ""),
                                       instruction=instr, expect=list(t["expect"]), **sc))
            bar.update(1)
    bar.close()
    negs = []
    from sim_bridge import SceneSpec

    for k, ng in enumerate(eval_set.get("negatives", [])):
        spec = SceneSpec(num_objects=len(ng["scene"]["families"]), **ng["scene"])
        done, j = 0, 0
        while done < negative_seeds and j < 10 * negative_seeds:
            seed = base_seed + 90000 + 100 * k + j
            j += 1
            try:
                si, gt, _ = sim_scene_input(seed, spec, noise=noise)
            except RuntimeError:  # placement failure: next seed
                continue
            done += 1
            res = reasoner.reason(ng["instruction"], si)
            negs.append(dict(instruction=ng["instruction"], seed=seed, expected=ng["error"], got=res.error_code,
                             ok=(res.error_code == ng["error"] and not res.keyframes), message=res.message))
    return dict(trials=trials, negatives=negs, tol=tol)


def summarise(report: dict) -> tuple[str, dict]:
    """Text table per task (category), per family, per split, overall."""
    from collections import defaultdict

    rows = defaultdict(list)
    for t in report["trials"]:
        if t["task"] == "(scene)":
            continue
        rows[("task", t["family"], t["task"], t["split"])].append(t)
        rows[("family", t["family"], "", "")].append(t)
        rows[("split", "", "", t["split"])].append(t)
        rows[("all", "", "", "")].append(t)
    lines = [f"{'category':52} {'n':>5} {'within ' + format(report['tol'] * 100, '.0f') + ' cm':>12} "
             f"{'median cm':>10} {'nearest=part':>13}"]
    figures = {}

    def fmt(key, label):
        ts = rows[key]
        n = len(ts)
        ok = sum(t["ok"] for t in ts)
        med = np.nanmedian([t["dist"] for t in ts]) * 100 if any(np.isfinite(t["dist"]) for t in ts) else float("nan")
        # secondary, stricter figure: the part nearest the keyframe is an intended one (a hammer's
        # handle runs under its head, so head keyframes can be nearest the handle and still be right)
        near = sum(t["nearest_part"] in t.get("expect", ()) for t in ts)
        figures[label] = dict(n=n, ok=ok, rate=ok / n if n else 0.0, median_cm=float(med),
                              nearest_rate=near / n if n else 0.0)
        lines.append(f"{label:52} {n:5d} {100.0 * ok / max(n, 1):11.1f}% {med:10.2f} {100.0 * near / max(n, 1):12.1f}%")

    for key in sorted(k for k in rows if k[0] == "task"):
        fmt(key, f"{key[1]}: {key[2]} [{key[3]}]")
    lines.append("-" * 82)
    for key in sorted(k for k in rows if k[0] == "family"):
        fmt(key, f"family {key[1]}")
    for key in sorted(k for k in rows if k[0] == "split"):
        fmt(key, f"split {key[3]}")
    fmt(("all", "", "", ""), "ALL")
    negs = report["negatives"]
    if negs:
        ok = sum(n["ok"] for n in negs)
        figures["negatives"] = dict(n=len(negs), ok=ok, rate=ok / len(negs))
        lines.append(f"{'negatives (clear error, no keyframe)':52} {len(negs):5d} {100.0 * ok / len(negs):11.1f}%")
    return "\n".join(lines), figures


# ------------------------------------------------------------------ composed-reference sets
# Ground-truth selectors of `composed:` tasks (config/eval/reasoner_composed.yaml). They read the
# simulator's ground truth only; the reasoner never sees them. Spatial words: REP 103 base frame
# seen from behind the robot (left = +y, back = +x), "you" = the robot base at the origin.
CLEAR_M = 0.03      # a position ranking must separate the meant object by this much
CLEAR_SIZE = 0.10   # a size ranking by this fraction


def _gt_centre(g) -> np.ndarray:
    return np.concatenate(list(g.part_points.values())).mean(axis=0)


def _gt_size(g, by: str) -> float:
    from scipy.spatial import ConvexHull

    p = np.concatenate(list(g.part_points.values()))
    h = float(p[:, 2].max() - p[:, 2].min())
    if by == "tall":
        return h
    return h * float(ConvexHull(p[:, :2]).volume)


_RANK_KEY = {"left": lambda c: c[1], "right": lambda c: -c[1], "back": lambda c: c[0], "front": lambda c: -c[0],
             "near": lambda c: -float(np.hypot(c[0], c[1])), "far": lambda c: float(np.hypot(c[0], c[1]))}
_REL_DIR = {"left_of": (1, 1.0), "right_of": (1, -1.0), "behind": (0, 1.0), "in_front_of": (0, -1.0)}


def _gt_filter(gt, sel: dict) -> list:
    out = [g for g in gt if "family" not in sel or g.family == sel["family"]]
    out = [g for g in out if "color" not in sel or g.color == sel["color"]]
    out = [g for g in out if g.color not in sel.get("not_color", ()) and g.family not in sel.get("not_family", ())]
    return out


def gt_target(gt, sel: dict):
    """(GroundTruth or None, why): the one object the selector means, None when the scene does not
    separate it clearly (then the trial is 'unclear', not scored)."""
    cands = _gt_filter(gt, sel)
    if "relation" in sel:
        rel = sel["relation"]
        anchors = [g for g in _gt_filter(gt, rel["anchor"]) if g not in cands]
        if len(anchors) != 1:
            return None, f"{len(anchors)} anchors"
        a = _gt_centre(anchors[0])
        if rel["kind"] == "next_to":
            d = sorted((float(np.linalg.norm((_gt_centre(g) - a)[:2])), k) for k, g in enumerate(cands))
            if len(d) > 1 and d[1][0] - d[0][0] < CLEAR_M:
                return None, "two candidates about as near the anchor"
            return cands[d[0][1]], ""
        ax, sign = _REL_DIR[rel["kind"]]
        off = [sign * float(_gt_centre(g)[ax] - a[ax]) for g in cands]
        if sum(o > CLEAR_M for o in off) != 1 or sum(o > -CLEAR_M for o in off) != 1:
            return None, f"offsets {np.round(off, 3).tolist()} do not single one out"
        return cands[int(np.argmax(off))], ""
    if "rank" in sel:
        by, k = sel["rank"]["by"], int(sel["rank"].get("k", 1))
        if len(cands) < k:
            return None, "fewer candidates than the rank"
        if by in ("big", "small", "tall"):
            v = [_gt_size(g, by) * (-1 if by == "small" else 1) for g in cands]
            order = np.argsort(v)[::-1]
            gaps = [abs(v[order[i]] - v[order[j]]) / max(abs(v[order[i]]), 1e-9)
                    for i, j in ((k - 1, k - 2), (k - 1, k)) if 0 <= j < len(v)]
            if any(gp < CLEAR_SIZE for gp in gaps):
                return None, "sizes too close"
        else:
            v = [_RANK_KEY[by](_gt_centre(g)) for g in cands]
            order = np.argsort(v)[::-1]
            gaps = [abs(v[order[k - 1]] - v[order[j]]) for j in (k - 2, k) if 0 <= j < len(v)]
            if any(gp < CLEAR_M for gp in gaps):
                return None, "positions too close"
        return cands[int(order[k - 1])], ""
    if len(cands) != 1:
        return None, f"{len(cands)} objects match the selector"
    return cands[0], ""


def evaluate_composed(eval_set: dict, scenes_per_task: int = 4, base_seed: int = 120000, noise: bool = True,
                      tol: float = 0.03, progress: bool = True) -> dict:
    """Every `composed:` task on `scenes_per_task` seeds of its scene spec (scenes shared between
    tasks with the same spec). Trial: the expected error with no keyframe, or the meant object with a
    keyframe within `tol` of an expected part."""
    from tqdm import tqdm

    from disco_core.reasoning.offline import OfflineReasoner
    from sim_bridge import SceneSpec

    reasoner = OfflineReasoner()
    tasks = eval_set["composed"]
    specs = {}
    for t in tasks:
        specs.setdefault(repr(sorted(t["scene"].items())), t["scene"])
    trials = []
    bar = tqdm(total=len(specs) * scenes_per_task, desc="scenes", disable=not progress)
    for si_k, (key, sc) in enumerate(specs.items()):
        done, j = 0, 0
        while done < scenes_per_task and j < 5 * scenes_per_task:
            seed = base_seed + 100 * si_k + j
            j += 1
            try:
                si, gt, _ = sim_scene_input(seed, SceneSpec(num_objects=len(sc["families"]), **sc), noise=noise)
            except RuntimeError:  # placement failure in a crowded draw: next seed
                continue
            done += 1
            bar.update(1)
            gt_by_id = match_gt(si, gt)
            for t in (t for t in tasks if repr(sorted(t["scene"].items())) == key):
                want, unclear = (None, "") if "error" in t else gt_target(gt, t["target"])
                for instr in t["instructions"]:
                    row = dict(category=t["category"], seed=seed, instruction=instr, ok=False, reason="",
                               dist=float("nan"), nearest_part="", expect=list(t.get("expect", ())))
                    if "error" not in t and want is None:
                        trials.append(row | dict(unclear=True, reason=f"unclear scene: {unclear}"))
                        continue
                    res = reasoner.reason(instr, si)
                    if "error" in t:
                        row["ok"] = res.error_code == t["error"] and not res.keyframes
                        row["reason"] = "" if row["ok"] else \
                            f"expected {t['error']}, got {res.error_code}: {res.message}"
                    else:
                        row.update(score_trial(res, si, gt_by_id, want, t["expect"], None, reasoner, tol))
                    trials.append(row)
    bar.close()
    return dict(trials=trials, tol=tol, composed=True)


def summarise_composed(report: dict) -> tuple[str, dict]:
    """Per category: scored trials, correct share, unclear scenes left out."""
    from collections import defaultdict

    rows = defaultdict(list)
    for t in report["trials"]:
        rows[t["category"]].append(t)
    lines = [f"{'category':28} {'n':>5} {'correct':>9} {'unclear':>8}"]
    figures = {}
    for cat, ts in list(rows.items()) + [("ALL", report["trials"])]:
        scored = [t for t in ts if not t.get("unclear")]
        ok = sum(t["ok"] for t in scored)
        n = len(scored)
        figures[cat] = dict(n=n, ok=ok, rate=ok / n if n else 0.0, unclear=len(ts) - n)
        lines.append(f"{cat:28} {n:5d} {100.0 * ok / max(n, 1):8.1f}% {len(ts) - n:8d}")
    return "\n".join(lines), figures
