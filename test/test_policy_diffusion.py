"""The diffusion policy (disco_core.policy) on the shared diffusion module: the temporal U-Net's
shapes, normalisation, training that fits a toy task, receding-horizon slices, save/load, errors."""
import numpy as np
import pytest
import torch

from disco_core.diffusion.temporal_unet import TemporalUnet
from disco_core.policy import DiffusionPolicy, Normalizer, ObsHistory, PolicyConfig

torch.set_num_threads(1)


def test_unet_maps_sequences_to_sequences_and_uses_the_condition():
    torch.manual_seed(0)
    net = TemporalUnet(action_dim=2, cond_dim=10, down_dims=(16, 32, 64))
    x, t = torch.randn(3, 16, 2), torch.rand(3)
    c1, c2 = torch.randn(3, 10), torch.randn(3, 10)
    assert net(x, t, c1).shape == (3, 16, 2)
    assert not torch.allclose(net(x, t, c1), net(x, t, c2))                    # FiLM: the observation matters
    with pytest.raises(ValueError, match="horizon"):
        net.check_horizon(10)


def test_normalizer_round_trip_and_range():
    x = np.array([[0.0, 5.0, 1.0], [10.0, 7.0, 1.0], [5.0, 6.0, 1.0]])
    n = Normalizer.fit(x)
    xn = n.normalize(x)
    assert np.allclose(xn[:, 0], [-1, 1, 0]) and np.allclose(xn[:, 2], 0.0)   # constant dim: no blow-up
    assert np.allclose(n.unnormalize(xn), x)
    assert torch.allclose(n.unnormalize(n.normalize(torch.tensor(x))), torch.tensor(x))
    with pytest.raises(ValueError, match="x:"):
        Normalizer.fit(np.array([[np.nan, 1.0]]))


def test_config_rejects_an_execution_window_past_the_horizon():
    with pytest.raises(ValueError, match="n_action"):
        PolicyConfig(obs_dim=2, action_dim=2, n_obs=2, horizon=8, n_action=8)
    with pytest.raises(ValueError, match="horizon"):
        PolicyConfig(obs_dim=2, action_dim=2, horizon=0)


def _toy_policy():
    """Task: the action sequence is the observation's last value plus the step index (a ramp)."""
    cfg = PolicyConfig(obs_dim=1, action_dim=1, n_obs=2, horizon=8, n_action=4, n_diffusion=20, sample_steps=20,
                       down_dims=(16, 32), ema_decay=0.9)
    rng = np.random.default_rng(0)
    start = rng.uniform(-1, 1, (512, 1, 1))
    obs = np.concatenate([start - 0.1, start], 1)                                # (N, 2, 1)
    act = start + 0.1 * np.arange(8)[None, :, None]                               # (N, 8, 1)
    pol = DiffusionPolicy(cfg, Normalizer.fit(obs), Normalizer.fit(act))
    opt = torch.optim.AdamW(pol.net.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(0)
    on, an = (torch.as_tensor(n.normalize(v), dtype=torch.float32) for n, v in ((pol.obs_norm, obs), (pol.act_norm, act)))
    losses = []
    for _ in range(300):
        idx = torch.randint(0, 512, (64,), generator=g)
        loss = pol.loss(on[idx], an[idx], generator=g)
        opt.zero_grad()
        loss.backward()
        opt.step()
        pol.ema.update(pol.net)
        losses.append(loss.item())
    return pol, losses


def test_training_fits_a_toy_ramp_and_the_receding_horizon_slice(tmp_path):
    pol, losses = _toy_policy()
    assert np.mean(losses[-50:]) < 0.5 * np.mean(losses[:20])
    obs = np.array([[[0.2], [0.3]], [[-0.6], [-0.5]]])
    plan = pol.predict(obs, generator=torch.Generator().manual_seed(1))
    assert plan.shape == (2, 8, 1)
    want = obs[:, -1:, :] + 0.1 * np.arange(8)[None, :, None]
    assert np.abs(plan - want).mean() < 0.15
    ex = pol.executed(plan)
    assert ex.shape == (2, 4, 1) and np.array_equal(ex, plan[:, 1:5])           # from n_obs - 1, n_action steps
    path = tmp_path / "p.pt"
    pol.save(str(path))
    back = DiffusionPolicy.load(str(path))
    again = back.predict(obs, generator=torch.Generator().manual_seed(1))
    assert np.abs(again - plan).max() < 0.05                                      # float16 weights, same policy
    with pytest.raises(ValueError, match="obs"):
        pol.predict(np.zeros((2, 3, 1)))


def test_obs_history_pads_with_the_first_observation():
    h = ObsHistory(3)
    with pytest.raises(ValueError, match="obs"):
        h.get()
    h.push([1.0, 2.0])
    assert h.get().tolist() == [[1, 2]] * 3
    h.push([3.0, 4.0])
    assert h.get().tolist() == [[1, 2], [1, 2], [3, 4]]
