"""Three splits of object instances: train, validation (every choice), test (reported only).

The committed data sets' splits are disjoint by instance index and scene seed; every evaluation
reads only the split it is told; `disco train` computes its validation loss on validation."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from disco_core.grasps import dataset as ds

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = [os.path.join(ROOT, "data", d) for d in ("grasps_free", "grasps")]
FAMILIES = ("mug", "bottle", "hammer", "fork")


@pytest.mark.parametrize("root", DATA, ids=os.path.basename)
def test_committed_splits_are_disjoint_by_index_and_seed_with_five_new_test_objects_per_family(root):
    man = ds.load_manifest(root)
    by = {s: ds.split_records(man, s) for s in ds.SPLITS}
    assert all(by.values()), {s: len(v) for s, v in by.items()}
    assert {ds.split_name(r) for r in man["instances"]} == set(ds.SPLITS)
    for key in ("idx", "seed"):
        sets = {s: {r[key] for r in v} for s, v in by.items()}
        assert not sets["train"] & sets["validation"] and not sets["train"] & sets["test"]
        assert not sets["validation"] & sets["test"], key
    assert {f: sum(r["family"] == f for r in by["test"]) for f in FAMILIES} == dict.fromkeys(FAMILIES, 5)
    assert {f: sum(r["family"] == f for r in by["validation"]) for f in FAMILIES} == dict.fromkeys(FAMILIES, 5)
    # the test objects' scene seeds come from the new range, above every train/validation seed
    assert min(r["seed"] for r in by["test"]) >= ds.TEST_SEED_BASE > max(r["seed"] for r in by["train"] + by["validation"])
    test_cfg = man["config"]["test"]
    assert test_cfg["seed_base"] == ds.TEST_SEED_BASE and test_cfg["instances"] == 20 and "note" in test_cfg
    for r in by["test"]:           # each shard carries what the evaluations read: object and cloud
        z = ds.read_shard(os.path.join(root, r["file"]))
        assert int(z["seed"]) == r["seed"] and "object_json" in z and len(z["cloud"]) > 100


def test_split_names_read_old_heldout_as_validation_and_refuse_unknown_ones():
    assert ds.split_name({"split": "heldout"}) == "validation"
    assert ds.check_split("heldout") == "validation"
    with pytest.raises(ValueError, match="split: unknown 'dev'"):
        ds.check_split("dev")
    man = {"instances": [dict(idx=0, split="train"), dict(idx=1, split="heldout"), dict(idx=2, split="test")]}
    assert [r["idx"] for r in ds.split_records(man, "validation")] == [1]
    assert ds.split_of(39) == "validation" and ds.split_of(0) == "train" and ds.split_of(ds.TEST_IDX_BASE) == "test"
    assert ds.instance_seed(ds.TEST_IDX_BASE + 3, 0) == ds.TEST_SEED_BASE + 3 and ds.instance_seed(7, 1) == 1_000_010


@pytest.mark.parametrize("split", ["validation", "test"])
def test_paper_and_sampler_evals_read_only_the_split_they_are_told(split):
    from disco_lab.evals.paper import paper_cases
    from disco_lab.evals.sampler import split_cases

    want = {r["idx"] for r in ds.split_records(ds.load_manifest(DATA[0]), split)}
    by_family = paper_cases(DATA[0], split)
    got = {c["rec"]["idx"] for v in by_family.values() for c in v}
    assert got == want and sorted(by_family) == sorted(FAMILIES)
    assert all(c["runner"].free_space and c["runner"].protocol == "strict" for v in by_family.values() for c in v)
    se3dif = paper_cases(DATA[0], split, per_family=1, protocol="se3dif")
    assert {c["runner"].protocol for v in se3dif.values() for c in v} == {"se3dif"} and len(se3dif) == 4
    want_table = {r["idx"] for r in ds.split_records(ds.load_manifest(DATA[1]), split)}
    assert {r["idx"] for r, _, _ in split_cases(DATA[1], split)} == want_table


def test_cell_eval_draws_validation_and_test_scenes_from_disjoint_seed_ranges():
    from disco_core.grasps.tasks import load_tasks
    from disco_lab.evals.cell import cell_plan, scene_seed_base

    tasks = load_tasks(os.path.join(ROOT, "config", "eval", "paper_tasks.yaml"))
    plans = {s: cell_plan(tasks, ("single", "cluttered"), ("seen", "unseen"), 30, 0, s) for s in ("validation", "test")}
    seeds = {s: {p[4] for p in plan} for s, plan in plans.items()}
    assert max(seeds["validation"]) < 1_000_000 <= ds.TEST_SEED_BASE
    assert min(seeds["test"]) >= scene_seed_base("test") > ds.TEST_SEED_BASE + 10_000   # not a data set's test object
    assert [p[3].name for p in plans["validation"]] == [p[3].name for p in plans["test"]]   # same tasks, new scenes
    with pytest.raises(ValueError, match="split"):
        cell_plan(tasks, ("single",), ("seen",), 1, 0, "train")


def _tiny_set(root):
    """Six hammer instances: train 0-3, validation 4, test 5 (its grasps would give another loss)."""
    rng = np.random.default_rng(0)
    recs = []
    for i, split in enumerate(["train"] * 4 + ["validation", "test"]):
        idx = i if split != "test" else ds.TEST_IDX_BASE
        T = np.tile(np.eye(4), (16, 1, 1))
        T[:, :3, :3] = np.diag([1.0, -1.0, -1.0])
        T[:, :3, 3] = [0.5, 0.0, 0.03] + rng.normal(0, 0.003, (16, 3))
        parts = np.array(["handle"] * 16)
        ds.write_shard(str(root), idx, cloud=rng.normal([0.5, 0, 0.02], 0.02, (200, 3)).astype(np.float32),
                       T_base_obj=np.eye(4), grasps=T.astype(np.float32), widths=np.full(16, 0.04, np.float32),
                       success=np.ones(16, bool), part=parts, touched_left=parts, touched_right=parts,
                       family=np.array("hammer"), seed=np.array(idx), part_names=np.array(["handle"]),
                       part_centroids=np.array([[0.5, 0, 0.02]]))
        recs.append(dict(idx=idx, seed=idx, family="hammer", file=f"shards/inst_{idx:05d}.npz", n_trials=16,
                         n_success=16, n_points=200, split=split))
    ds.save_manifest(str(root), {"config": {"families": ["hammer"], "seed": 0}, "instances": recs})


def test_disco_train_reports_validation_loss_on_the_validation_split_only(tmp_path):
    _tiny_set(tmp_path / "data")
    out = tmp_path / "model"
    cmd = [sys.executable, "-c", "import sys; from disco_cli import main; sys.exit(main())", "train",
           "--data", str(tmp_path / "data"), "--out", str(out), "--iters", "4", "--minutes", "1", "--width", "32",
           "--depth", "1", "--feat", "16", "--batch-instances", "2", "--points", "32", "--diffusion-steps", "5",
           "--log-every", "2", "--loss-plot", ""]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "validation: 1 instances, 16 grasps" in r.stdout
    data = json.loads((out / "config.json").read_text())["data"]
    assert data["val_split"] == "validation" and data["heldout_idx"] == [4] and data["train_instances"] == 4
    assert json.loads((out / "train_metrics.json").read_text())["final_val_loss"] is not None
