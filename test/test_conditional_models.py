"""LangDiff / GoalDiff: the conditional grasp models, their training on seen-task grasps, sampling."""
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from disco_core.diffusion.model import CONDITIONS, GraspDiffusionModel
from disco_core.grasps import dataset as ds
from disco_core.grasps.sampler import GraspSampler, SamplerInputError
from disco_core.grasps.tasks import load_tasks

TASKS = "config/eval/paper_tasks.yaml"


def test_a_conditional_model_initialised_from_an_unconditional_one_starts_as_that_model():
    torch.manual_seed(0)
    base = GraspDiffusionModel(feat=32, width=64, depth=1)
    for cond in ("language", "goal"):
        m = GraspDiffusionModel(feat=32, width=64, depth=1, condition=cond)
        missing, unexpected = m.load_state_dict(base.state_dict(), strict=False)
        assert not unexpected and all(k.startswith("cond_embed.") for k in missing) and missing
        pts = torch.randn(2, 50, 3)
        c = torch.randn(2, CONDITIONS[cond])
        assert torch.allclose(m.encode(pts, c), base.encode(pts), atol=1e-6)   # zero-initialised last layer
        with pytest.raises(ValueError, match="condition"):
            m.encode(pts)                                                       # the condition is required
        assert m.config["condition"] == cond
    assert "condition" not in base.config     # unconditional checkpoints keep their old config


def _synthetic_hammer_set(root, n_inst=4, n_grasps=24, seed=0):
    """Hammer-family shards whose grasps touch the handle (first half) or the head (second half),
    the head grasps 10 cm along +x of the handle ones, so a goal point tells them apart."""
    rng = np.random.default_rng(seed)
    recs = []
    for i in range(n_inst):
        cloud = np.concatenate([rng.normal([0.5, 0.0, 0.02], [0.06, 0.008, 0.008], (300, 3)),
                                rng.normal([0.6, 0.0, 0.02], [0.01, 0.03, 0.01], (100, 3))])
        T = np.tile(np.eye(4), (n_grasps, 1, 1))
        T[:, :3, :3] = np.diag([1.0, -1.0, -1.0])       # from above
        half = n_grasps // 2
        T[:half, :3, 3] = [0.48, 0.0, 0.03]
        T[half:, :3, 3] = [0.60, 0.0, 0.03]
        T[:, :3, 3] += rng.normal(0, 0.003, (n_grasps, 3))
        left = np.array(["handle"] * half + ["head"] * (n_grasps - half))
        ds.write_shard(str(root), i, cloud=cloud.astype(np.float32), T_base_obj=np.eye(4), grasps=T.astype(np.float32),
                       widths=np.full(n_grasps, 0.04, np.float32), success=np.ones(n_grasps, bool), part=left,
                       touched_left=left, touched_right=left, family=np.array("hammer"), seed=np.array(i),
                       part_names=np.array(["handle", "head"]), part_centroids=np.array([[0.5, 0, 0.02], [0.6, 0, 0.02]]))
        recs.append(dict(idx=i, seed=i, family="hammer", file=f"shards/inst_{i:05d}.npz", n_trials=n_grasps,
                         n_success=n_grasps, n_points=len(cloud), split="heldout" if i == n_inst - 1 else "train"))
    ds.save_manifest(str(root), {"config": {"families": ["hammer"], "seed": 0}, "instances": recs})
    return root


def test_training_set_labels_each_grasp_with_the_seen_tasks_it_satisfies(tmp_path):
    root = _synthetic_hammer_set(tmp_path)
    seen = [t for t in load_tasks(TASKS) if t.split == "seen"]
    tr = ds.load_training_set(str(root), "train", tasks=seen)
    names = [t.name for t in seen]
    lab = tr.labels
    assert lab.shape == (len(tr.grasps), len(seen))
    h, d = names.index("hammer_handle"), names.index("hammer_head")
    first = np.concatenate([np.arange(12) + 24 * k for k in range(3)])
    assert lab[first, h].all() and not lab[first, d].any()
    assert lab[first + 12, d].all() and not lab[first + 12, h].any()
    other = [j for j, t in enumerate(seen) if t.family != "hammer"]
    assert not lab[:, other].any()           # a mug task never labels a hammer grasp


def test_old_shards_without_finger_contacts_give_a_clear_error(tmp_path):
    root = _synthetic_hammer_set(tmp_path, n_inst=2)
    z = ds.read_shard(ds.shard_path(str(root), 0))
    z.pop("touched_left")
    ds.write_shard(str(root), 0, **z)
    with pytest.raises(ValueError, match="touched_left"):
        ds.load_training_set(str(root), "train", tasks=load_tasks(TASKS))


@pytest.mark.parametrize("condition", ["goal", "language"])
def test_disco_train_condition_writes_a_conditional_checkpoint_that_samples(tmp_path, condition):
    root = _synthetic_hammer_set(tmp_path / "data")
    init = tmp_path / "uncond"
    GraspSampler(GraspDiffusionModel(feat=32, width=64, depth=1),
                 __import__("disco_core.diffusion.schedule", fromlist=["Schedule"]).Schedule.make(n_steps=10, kind="cosine"),
                 dict(schedule=dict(n_steps=10, kind="cosine"), n_points=64, rotation="zy")).save(str(init))
    out = tmp_path / condition
    cmd = [sys.executable, "-c", "import sys; from disco_cli import main; sys.exit(main())", "train",
           "--data", str(root), "--out", str(out), "--iters", "30", "--minutes", "2", "--width", "64", "--depth", "1",
           "--feat", "32", "--batch-instances", "3", "--points", "64", "--diffusion-steps", "10", "--log-every", "10",
           "--loss-plot", "", "--condition", condition, "--init", str(init)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "hammer_handle 36" in r.stdout and "hammer_head 36" in r.stdout    # 3 train instances x 12 each
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["condition"] == condition and cfg["task_split"] == "seen" and "hammer_head" in cfg["task_names"]
    s = GraspSampler.load(str(out))
    assert s.condition == condition
    z = ds.read_shard(ds.shard_path(str(root), 0))
    c = np.array([0.6, 0.0, 0.03]) if condition == "goal" else np.ones(384) / np.sqrt(384)
    res = s.sample(z["cloud"], [], mode="none", n=4, seed=0, condition=c)
    assert res.T.shape == (4, 4, 4) and np.all(np.isfinite(res.T))
    with pytest.raises(SamplerInputError, match="condition"):
        s.sample(z["cloud"], [], mode="none", n=4, seed=0)                     # missing condition
    with pytest.raises(SamplerInputError, match="condition"):
        s.sample(z["cloud"], [], mode="none", n=4, seed=0, condition=np.full(7, np.nan))
    with pytest.raises(SamplerInputError, match="unconditional"):
        GraspSampler.load(str(init)).sample(z["cloud"], [], mode="none", n=2, seed=0, condition=c)
