"""`disco data generate`: shards, manifest, resume, and rebuilding the labelled object exactly."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from disco_core.grasps import dataset as ds
from disco_lab.data import shard_object
from sim_bridge.objects import ObjectInstance
from sim_bridge.trial import GraspTrialRunner


def _generate(root, instances, *extra, max_trials=30):
    cmd = [sys.executable, "-c", "import sys; from disco_cli import main; sys.exit(main())", "data", "generate", "--out", str(root), "--instances",
           str(instances), "--success-per-instance", "6", "--max-trials", str(max_trials), "--batch", "15", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=240)


@pytest.fixture(scope="module")
def small_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("grasps")
    r = _generate(root, 2)
    assert r.returncode == 0, r.stdout + r.stderr
    return root


def test_manifest_and_shards(small_set):
    man = ds.load_manifest(str(small_set))
    assert [r["idx"] for r in man["instances"]] == [0, 1]
    assert [r["family"] for r in man["instances"]] == ["mug", "bottle"]
    for rec in man["instances"]:
        z = ds.read_shard(os.path.join(small_set, rec["file"]))
        assert z["cloud"].shape[1] == 3 and len(z["cloud"]) >= 100
        assert z["grasps"].shape == (rec["n_trials"], 4, 4)
        assert int(z["success"].sum()) == rec["n_success"] > 0
        assert all(p in set(z["part_names"]) for p in z["part"][z["success"]])


def test_resume_adds_only_missing_instances(small_set):
    before = {f: os.path.getmtime(os.path.join(small_set, "shards", f)) for f in os.listdir(small_set / "shards")}
    r = _generate(small_set, 3)
    assert r.returncode == 0, r.stdout + r.stderr
    man = ds.load_manifest(str(small_set))
    assert [rec["idx"] for rec in man["instances"]] == [0, 1, 2]
    for f, t in before.items():   # finished shards are not regenerated
        assert os.path.getmtime(os.path.join(small_set, "shards", f)) == t


def test_one_family_with_its_own_limits_and_the_commands_that_regenerate_the_set(small_set):
    """--only-families adds that family's instances only, each manifest entry keeps its limits, and
    the training record's commands regenerate the set group by group."""
    from disco_lab.training import data_seed_record

    r = _generate(small_set, 5, "--only-families", "fork", max_trials=40)   # instance 3; 4 is a mug
    assert r.returncode == 0, r.stdout + r.stderr
    man = ds.load_manifest(str(small_set))
    by_idx = {rec["idx"]: rec for rec in man["instances"]}
    assert sorted(by_idx) == [0, 1, 2, 3] and by_idx[3]["family"] == "fork"
    assert by_idx[3]["max_trials"] == 40 and by_idx[0]["max_trials"] == 30
    rec = data_seed_record(str(small_set), man["config"], man["instances"])
    assert len(rec["commands"]) == 2 and "note" not in rec
    assert "--max-trials 30 --seed 0 --only-families mug,bottle,hammer" in rec["commands"][0]
    assert rec["commands"][1].endswith("--max-trials 40 --seed 0 --only-families fork")
    assert rec["generator"]["limits_by_family"]["bottle"]["max_trials"] == 30
    bad = _generate(small_set, 5, "--only-families", "spoon")
    assert bad.returncode == 1 and "--only-families" in bad.stdout


def test_object_json_round_trip(small_set):
    z = ds.read_shard(ds.shard_path(str(small_set), 1))
    obj = ObjectInstance.from_json(str(z["object_json"]))
    assert obj.family == "bottle"
    np.testing.assert_allclose(obj.pose, z["T_base_obj"], atol=1e-6)
    again = ObjectInstance.from_json(obj.to_json())
    assert json.loads(again.to_json()) == json.loads(obj.to_json())


@pytest.mark.parametrize("legacy", [False, True])
def test_recorded_successes_replay_on_the_rebuilt_object(small_set, legacy):
    """The label oracle is deterministic and the object is rebuilt where it was labelled, so the
    recorded successes replay; a shard without object_json (older data) is rebuilt from its seed
    at the stored pose. Fails if the eval re-places the object (the 3-4 cm bug)."""
    z = ds.read_shard(ds.shard_path(str(small_set), 0))
    if legacy:
        z.pop("object_json")
    obj = shard_object(z)
    np.testing.assert_allclose(obj.pose, z["T_base_obj"], atol=1e-6)
    runner = GraspTrialRunner(obj)
    ok = np.flatnonzero(z["success"])
    replay = [runner.run(z["grasps"][k].astype(float), float(z["widths"][k]), seed=int(k)).success for k in ok]
    assert np.mean(replay) >= 0.8, replay
    moved = obj.pose.copy()
    moved[:2, 3] += 0.035
    obj.pose = moved
    shifted = GraspTrialRunner(obj)
    assert np.mean([shifted.run(z["grasps"][k].astype(float), float(z["widths"][k])).success for k in ok]) < 0.5


def test_train_writes_checkpoint_config_metrics_and_plot(small_set, tmp_path):
    """`disco train` on the small set: a loadable checkpoint whose config names its data, metrics
    with a falling loss, and the loss plot."""
    from disco_core.grasps.sampler import GraspSampler

    out = tmp_path / "model"
    cmd = [sys.executable, "-c", "import sys; from disco_cli import main; sys.exit(main())", "train",
           "--data", str(small_set), "--out", str(out), "--iters", "60", "--minutes", "2", "--width", "64",
           "--depth", "1", "--feat", "32", "--batch-instances", "3", "--log-every", "20",
           "--loss-plot", str(tmp_path / "loss.png")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stdout + r.stderr
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["data"]["root"] == str(small_set) and cfg["train"]["iters_done"] == 60
    metrics = json.loads((out / "train_metrics.json").read_text())
    assert metrics["log"][-1]["loss"] < metrics["log"][0]["loss"]
    assert (tmp_path / "loss.png").stat().st_size > 1000
    z = ds.read_shard(ds.shard_path(str(small_set), 0))
    res = GraspSampler.load(str(out)).sample(z["cloud"], [], mode="none", n=4, seed=0)
    assert res.T.shape == (4, 4, 4) and np.all(np.isfinite(res.T))
