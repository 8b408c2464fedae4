"""Trajectory inpainting (disco_core.inpainting.trajectory): temporal masks, the DISCO bound of
Eqs. 11-12 on hand-built sequences, the hook inside the shared sampling loop, keyframe switching."""
import math

import pytest
import torch

from disco_core import inpainting as ip
from disco_core.diffusion.sampling import sample
from disco_core.diffusion.schedule import Schedule
from disco_core.inpainting import trajectory as tr

torch.set_num_threads(1)
T, D = 16, 2


def _key():
    return tr.TrajectoryKeyframe(point=(0.5, -0.25), dims=(0, 1), steps=tr.keyframe_steps(2, 8, T))


def test_keyframe_steps_follow_the_paper_mask():
    assert tr.keyframe_steps(2, 8, 16) == tuple(range(9, 16))        # first T_o + T_a - 1 = 9 free
    with pytest.raises(ValueError, match="horizon"):
        tr.keyframe_steps(2, 8, 9)


def test_dense_mask_covers_chosen_steps_and_dims_only():
    target, mask = tr.TrajectoryKeyframe(point=(3.0,), dims=(1,), steps=(4, 6)).dense(8, 2)
    assert mask.sum() == 2 and mask[4, 1] and mask[6, 1] and not mask[:, 0].any()
    assert target[4, 1] == 3.0 and target[6, 1] == 3.0
    with pytest.raises(ValueError, match="dims"):
        tr.TrajectoryKeyframe(point=(1.0,), dims=(2,), steps=(0,)).dense(8, 2)
    with pytest.raises(ValueError, match="steps"):
        tr.TrajectoryKeyframe(point=(1.0, 2.0), steps=(8,)).dense(8, 2)
    with pytest.raises(ValueError, match="point"):
        tr.TrajectoryKeyframe(point=(1.0, float("nan"))).dense(8, 2)


def _step_inputs(B=3, sigma=0.1, seed=0):
    g = torch.Generator().manual_seed(seed)
    a_tilde = torch.randn(B, T, D, generator=g, dtype=torch.float64)
    target, mask = _key().dense(T, D)
    known = torch.as_tensor(target).expand(B, T, D).clone()
    var = torch.full((B, 1, 1), sigma**2, dtype=torch.float64)
    return a_tilde, var, known, torch.as_tensor(mask)


@pytest.mark.parametrize("gamma", [1e-3, 0.1, 2.0])
def test_disco_moves_masked_entries_within_the_bound_and_others_not_at_all(gamma):
    a_tilde, var, known, mask = _step_inputs()
    res = tr.trajectory_inpaint_step(ip.InpaintConfig(mode="disco", gamma=gamma), a_tilde, a_tilde, var, known,
                                     mask, gamma)
    a = res.a
    assert a.shape == a_tilde.shape
    assert torch.equal(a[:, ~mask], a_tilde[:, ~mask])                        # unmasked: untouched
    moved = torch.sqrt(((a - a_tilde) ** 2 * mask).sum((1, 2)))
    bound = math.sqrt(var[0, 0, 0]) * math.sqrt(2 * gamma)                    # sigma_i sqrt(2 gamma')
    assert torch.all(moved <= bound * (1 + 1e-9))
    far = torch.sqrt(((known - a_tilde) ** 2 * mask).sum((1, 2))) > bound
    assert torch.allclose(moved[far], torch.full_like(moved[far], bound))    # active bound: on the sphere
    # the solution is the point of the ball nearest the keyframe: along the straight line to it
    d_new = torch.sqrt(((a - known) ** 2 * mask).sum((1, 2)))
    d_old = torch.sqrt(((a_tilde - known) ** 2 * mask).sum((1, 2)))
    assert torch.allclose(d_new, d_old - moved)


def test_disco_inside_the_bound_is_vanilla_and_vanilla_replaces():
    a_tilde, var, known, mask = _step_inputs()
    van = tr.trajectory_inpaint_step(ip.InpaintConfig(mode="vanilla"), a_tilde, a_tilde, var, known, mask, 0.0)
    assert torch.equal(van.a[:, mask], known[:, mask]) and torch.equal(van.a[:, ~mask], a_tilde[:, ~mask])
    big = tr.trajectory_inpaint_step(ip.InpaintConfig(mode="disco", gamma=1e9), a_tilde, a_tilde, var, known, mask, 1e9)
    assert torch.allclose(big.a, van.a) and not bool(big.active.any())
    none = tr.trajectory_inpaint_step(ip.InpaintConfig(mode="none"), a_tilde, a_tilde, var, known, mask, 1.0)
    assert torch.equal(none.a, a_tilde)


def test_per_sample_masks_bound_each_sample_separately():
    a_tilde, var, known, mask = _step_inputs(B=2)
    per = torch.stack([mask, torch.zeros_like(mask)])                          # sample 1: no keyframe
    res = tr.trajectory_inpaint_step(ip.InpaintConfig(mode="disco", gamma=0.5), a_tilde, a_tilde, var, known, per, 0.5)
    assert torch.equal(res.a[1], a_tilde[1]) and not torch.equal(res.a[0], a_tilde[0])


def test_hook_in_the_shared_sampling_loop_pulls_masked_steps_toward_the_keyframe():
    """A zero-noise-prediction 'denoiser' over (T, D) sequences: vanilla lands on the keyframe at the
    masked steps, DISCO with a small gamma stays closer to the unconditioned sample."""
    sched = Schedule.make(20)
    target, mask = _key().dense(T, D)
    key, m = torch.as_tensor(target, dtype=torch.float32), torch.as_tensor(mask)
    eps_fn = lambda x, t: torch.zeros_like(x)
    outs = {}
    for mode, gamma in (("none", 0.0), ("vanilla", 0.0), ("disco", 1e-3)):
        hook = tr.TrajectoryInpaintHook(ip.InpaintConfig(mode=mode, gamma=gamma, noise_known=False), key, m)
        g = torch.Generator().manual_seed(4)
        outs[mode] = sample(eps_fn, sched, 5, (T, D), generator=g, hook=hook).x0
        assert outs[mode].shape == (5, T, D)
    assert torch.allclose(outs["vanilla"][:, m], key[m].expand(5, -1))
    dev = {k: ip.key_deviation(v.reshape(5, -1), key.reshape(-1), m.reshape(-1)) for k, v in outs.items()}
    assert torch.all(dev["vanilla"] < 1e-5) and torch.all(dev["disco"] < dev["none"])
    assert torch.allclose(outs["disco"][:, ~m], outs["none"][:, ~m], atol=1e-5)   # same noise, free steps kept


def test_switching_on_a_scripted_path_releases_keyframes_in_order():
    points = [(100.0, 100.0), (200.0, 100.0)]
    path = [(0, 0), (60, 60), (95, 97), (96, 98), (150, 100), (199, 104), (300, 300)]
    active, seen = 0, []
    for p in path:
        active = tr.advance_keyframe(points, active, p, radius=10.0)
        seen.append(active)
    assert seen == [0, 0, 1, 1, 1, 2, 2]
    assert tr.active_keyframe(points, 1).tolist() == [200.0, 100.0]
    assert tr.active_keyframe(points, 2) is None                               # none left: unconditioned
    # one release per step: standing on both keyframes releases the first, then the second
    assert tr.advance_keyframe([(0, 0), (0, 0)], 0, (0, 0), 1.0) == 1
    with pytest.raises(ValueError, match="active"):
        tr.advance_keyframe(points, 3, (0, 0), 1.0)
