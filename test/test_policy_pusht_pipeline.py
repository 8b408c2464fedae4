"""The Push-T policy pipeline end to end on a tiny budget: expert data -> training -> none / DISCO
evaluation (1 task x 2 trials), and the seed splits that keep test starts out of every choice."""
import json
import os

import numpy as np
import pytest
import torch

pytest.importorskip("gym_pusht")

from disco_core.policy import DiffusionPolicy, Normalizer, PolicyConfig  # noqa: E402
from disco_lab.envs import pusht as pt  # noqa: E402
from disco_lab.policy import evaluate as ev  # noqa: E402
from disco_lab.policy import SEED_RANGES, split_seeds  # noqa: E402
from disco_lab.policy.bench import bench_policy  # noqa: E402
from disco_lab.policy.data import generate_pusht, load_pusht  # noqa: E402
from disco_lab.policy.evaluate import evaluate_pusht, run_trial  # noqa: E402
from disco_lab.policy.train import pusht_features, train_pusht, windows  # noqa: E402

torch.set_num_threads(1)


def test_seed_splits_never_overlap():
    ranges = sorted(SEED_RANGES.values())
    assert all(a[1] <= b[0] for a, b in zip(ranges, ranges[1:]))
    assert split_seeds("validation", 3) == [100_000, 100_001, 100_002]
    with pytest.raises(ValueError, match="split"):
        split_seeds("holdout", 1)
    with pytest.raises(ValueError, match="n:"):
        split_seeds("train", 100_001)


def test_windows_pad_like_the_sequence_sampler():
    obs = np.arange(4.0)[:, None]
    act = 10 + np.arange(4.0)[:, None]
    ow, aw = windows(obs, act, n_obs=2, horizon=4)
    assert ow.shape == (4, 2, 1) and aw.shape == (4, 4, 1)
    assert ow[0, :, 0].tolist() == [0, 0] and ow[3, :, 0].tolist() == [2, 3]
    assert aw[0, :, 0].tolist() == [10, 10, 11, 12] and aw[3, :, 0].tolist() == [12, 13, 13, 13]
    f = pusht_features(np.array([1, 2, 3, 4, np.pi / 2]))
    assert np.allclose(f, [1, 2, 3, 4, 0, 1])


def test_tiny_data_train_eval(tmp_path):
    data = tmp_path / "data"
    man = generate_pusht(1, seed=2, out_dir=str(data), progress=False)
    assert man["count"] == 1 and man["successes"] == 1 and man["seed"] == 2
    eps = load_pusht(str(data / "demos.npz"))
    assert len(eps) == 1 and eps[0][2] == "left" and eps[0][0].shape[1] == 5
    cfg = PolicyConfig(obs_dim=6, action_dim=2, n_diffusion=10, sample_steps=4, down_dims=(8, 16, 32))
    model = tmp_path / "model"
    metrics = train_pusht(str(data / "demos.npz"), str(model), max_iters=20, batch=8, progress=False, cfg=cfg)
    assert metrics["iters"] == 20 and metrics["data_seed"] == 2 and metrics["data_count"] == 1
    assert os.path.getsize(model / "policy.pt") < 1_000_000                  # float16 EMA weights only
    with pytest.raises(ValueError, match="condition"):
        train_pusht(str(data / "demos.npz"), str(model), condition="language")
    out = evaluate_pusht(str(model / "policy.pt"), tasks=("top",), methods=("none", "disco"), trials=2,
                         out_dir=str(tmp_path / "eval"), progress=False, max_steps=16)
    assert set(out["rows"]) == {"top/none", "top/disco"} and out["rows"]["top/disco"]["n"] == 2
    assert out["seeds"] == [100_000, 100_001]
    assert json.loads((tmp_path / "eval" / "pusht_eval.json").read_text())["trials"] == 2
    assert (tmp_path / "eval" / "pusht_rollouts.png").stat().st_size > 1000
    bench = bench_policy(str(model / "policy.pt"), repeats=3)
    assert set(bench) >= {"none", "vanilla", "disco"} and bench["none"]["ratio_to_none"] == 1.0
    assert all(bench[m]["median_s"] > 0 for m in ("none", "vanilla", "disco"))


def test_disco_keyframe_pulls_the_plan_toward_the_side_point(tmp_path):
    """Vanilla inpainting puts the masked pusher targets on the keyframe; with the same seed the
    unconditioned plan does not go there (an untrained policy: only the inpainting can)."""
    cfg = PolicyConfig(obs_dim=6, action_dim=2, n_diffusion=10, sample_steps=10, down_dims=(8, 16, 32))
    pol = DiffusionPolicy(cfg, Normalizer(np.zeros(6), np.full(6, 512.0)), Normalizer(np.zeros(2), np.full(2, 512.0)))
    env = pt.PushT()
    obs = env.reset(100_000)
    key = pt.side_point(obs[2:4], "top")
    hist = np.repeat(pusht_features(obs)[None], 2, 0)[None]
    plans = {m: pol.predict(hist, hook=ev._hook(pol, m, key, 1e9 if m == "disco" else 0.0,
                                                torch.Generator().manual_seed(0)),
                            generator=torch.Generator().manual_seed(0))[0] for m in ("none", "vanilla", "disco")}
    masked = slice(cfg.n_obs + cfg.n_action - 1, cfg.horizon)
    assert np.abs(plans["vanilla"][masked] - key).max() < 1e-3
    assert np.abs(plans["disco"][masked] - key).max() < 1e-3                     # huge gamma: hard inpainting
    assert np.abs(plans["none"][masked] - key).max() > 5.0
    trial = run_trial(pol, env, 100_000, "top", "disco", max_steps=8)
    assert trial.steps == 8 and trial.path.shape == (9, 2)
