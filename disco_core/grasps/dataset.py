"""Grasp dataset on disk: one npz shard per object instance plus a JSON manifest.

    <root>/manifest.json                 {"config": {...}, "instances": [{idx, seed, family, file,
                                           n_trials, n_success, split}, ...]}
                                         split: "train" | "validation" | "test" (:data:`SPLITS`;
                                         manifests written before the test split say "heldout"
                                         for validation: :func:`split_name`)
    <root>/shards/inst_<idx:05d>.npz     cloud (P, 3) f32 base frame (partial, noisy, segmented),
                                         T_base_obj (4, 4), grasps (M, 4, 4) f32 T_base_tcp,
                                         widths (M,), success (M,) bool, part (M,) str (part held,
                                         "" on failure), family, seed, part_names (K,),
                                         part_centroids (K, 3), object_json (the ObjectInstance:
                                         geometry, physics, pose; see sim_bridge.objects)
Shards are written atomically (tmp + rename) so an interrupted run resumes where it stopped.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np

from .representation import grasps_to_vec, norm_frame


def shard_path(root: str, idx: int) -> str:
    return os.path.join(root, "shards", f"inst_{idx:05d}.npz")


def write_shard(root: str, idx: int, **arrays) -> str:
    path = shard_path(root, idx)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp.npz"
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)
    return path


def read_shard(path: str) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def load_manifest(root: str) -> dict:
    p = os.path.join(root, "manifest.json")
    if not os.path.exists(p):
        return {"config": {}, "instances": []}
    with open(p) as f:
        return json.load(f)


def save_manifest(root: str, manifest: dict) -> None:
    os.makedirs(root, exist_ok=True)
    p = os.path.join(root, "manifest.json")
    with open(p + ".tmp", "w") as f:
        json.dump(manifest, f, indent=1)
    os.replace(p + ".tmp", p)


# Three splits of object instances. validation: every choice (gamma, tolerances, model selection,
# early stopping, reasoner tuning) is made on it; test: reported only. The test instances are new
# objects: seeds from TEST_SEED_BASE on, a range no command had drawn from before they were made
# (train/validation seeds are seed * 1_000_003 + idx with idx < 10_000; scene seeds of the other
# evaluations stay below 1_000_000), at indices from TEST_IDX_BASE on.
SPLITS = ("train", "validation", "test")
TEST_SEED_BASE = 900_000_000
TEST_IDX_BASE = 10_000


def split_of(idx: int, heldout_every: int = 10, n_families: int = 4) -> str:
    """Deterministic instance split: indices from TEST_IDX_BASE on are test instances; below it,
    families go round-robin over idx, so whole rounds of n_families consecutive instances are
    validation (every `heldout_every`-th round): one per family per round (idx 36-39, 76-79, ...
    for 4 families), the rest train."""
    if idx >= TEST_IDX_BASE:
        return "test"
    return "validation" if (idx // max(n_families, 1)) % heldout_every == heldout_every - 1 else "train"


def instance_seed(idx: int, base_seed: int) -> int:
    """The scene seed instance ``idx`` of a data set generated with ``--seed base_seed`` is drawn
    from: test instances (idx >= TEST_IDX_BASE) from TEST_SEED_BASE on, whatever the base seed."""
    if idx >= TEST_IDX_BASE:
        return TEST_SEED_BASE + idx - TEST_IDX_BASE
    return base_seed * 1_000_003 + idx


def split_name(rec: dict) -> str:
    """A manifest record's split; "heldout" (manifests before the test split) reads as validation."""
    s = rec.get("split", "")
    return "validation" if s == "heldout" else s


def check_split(split: str) -> str:
    """``split`` itself if it is one of :data:`SPLITS` ("heldout" reads as validation), else ValueError."""
    split = "validation" if split == "heldout" else split
    if split not in SPLITS:
        raise ValueError(f"split: unknown {split!r}; choose from {SPLITS}")
    return split


def split_records(manifest: dict, split: str) -> list:
    """The manifest's instance records of ``split`` (train / validation / test), in idx order."""
    split = check_split(split)
    return [r for r in manifest["instances"] if split_name(r) == split]


@dataclass
class GraspTrainingSet:
    """Training arrays: normalised clouds (I, P, 3), grasp vectors (G, 9), grasp -> instance (G,);
    with tasks, labels (G, T) bool: grasp g satisfies task t (:mod:`.tasks`)."""

    clouds: np.ndarray
    grasps: np.ndarray
    owner: np.ndarray
    instances: list
    labels: np.ndarray | None = None


def shard_outcomes(z: dict, path: str = "shard"):
    """The successful grasps of a shard as :class:`.tasks.GraspOutcome` (for task labels)."""
    from .tasks import GraspOutcome  # noqa: PLC0415

    if "touched_left" not in z:
        raise ValueError(f"{path}: no touched_left/touched_right (written before shards recorded what each finger "
                         "touched); regenerate it with `disco data generate`")
    ok = np.flatnonzero(z["success"].astype(bool))
    split = lambda s: tuple(p for p in str(s).split(",") if p)  # noqa: E731
    return [GraspOutcome(success=True, touched_left=split(z["touched_left"][k]), touched_right=split(z["touched_right"][k]),
                         T_base_tcp=np.asarray(z["grasps"][k], float), T_base_obj=np.asarray(z["T_base_obj"], float),
                         family=str(z["family"]))
            for k in ok]


def sample_points(cloud: np.ndarray, n: int, rng) -> np.ndarray:
    idx = rng.choice(len(cloud), n, replace=len(cloud) < n)
    return cloud[idx]


def load_training_set(root: str, split: str = "train", n_points: int = 256, seed: int = 0,
                      max_instances: int | None = None, canonical: bool = False,
                      rotation: str = "zy", tasks: list | None = None) -> GraspTrainingSet:
    """Successful grasps of the instances of `split`, in each instance's normalised frame
    (rotation columns ``rotation``, see :mod:`.representation`); with ``tasks`` (GraspTask list)
    also which tasks each grasp satisfies (a task of another family: False)."""
    from .tasks import label_outcomes  # noqa: PLC0415

    man = load_manifest(root)
    rng = np.random.default_rng(seed)
    clouds, grasps, owner, insts, labels = [], [], [], [], []
    for rec in split_records(man, split):
        if rec.get("n_success", 0) == 0:
            continue
        z = read_shard(os.path.join(root, rec["file"]))
        fr = norm_frame(z["cloud"])
        ok = z["success"].astype(bool)
        k = len(clouds)
        clouds.append(fr.to_norm(sample_points(z["cloud"], n_points, rng)).astype(np.float32))
        g = grasps_to_vec(z["grasps"][ok], fr, canonical=canonical, rotation=rotation).astype(np.float32)
        grasps.append(g)
        owner.append(np.full(len(g), k))
        insts.append(rec)
        if tasks is not None:
            labels.append(label_outcomes(tasks, shard_outcomes(z, rec["file"])).reshape(len(g), len(tasks)))
        if max_instances and len(clouds) >= max_instances:
            break
    if not clouds:
        raise ValueError(f"no instances with successful grasps in split {split!r} under {root}")
    return GraspTrainingSet(np.stack(clouds), np.concatenate(grasps), np.concatenate(owner), insts,
                            np.concatenate(labels) if tasks is not None else None)
