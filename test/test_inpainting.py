"""DISCO constrained inpainting (Eqs. 11-12): exactness against CVXPY and the limiting cases."""
import math

import numpy as np
import pytest
import torch

from disco_core import inpainting as ip

torch.set_num_threads(1)


def _instance(rng, B=12, d=9, iso=False, nmask=3, per_sample_mask=False):
    t = rng.normal(size=(B, d)) * 2.0
    c = rng.normal(size=(B, d))
    if iso:
        var = np.repeat(rng.uniform(0.01, 1.0, size=(B, 1)), d, axis=1)
    else:
        var = rng.uniform(0.01, 1.0, size=(B, d))
    if per_sample_mask:
        mask = rng.random((B, d)) < 0.4
        mask[:, 0] = True
    else:
        mask = np.zeros(d, bool)
        mask[:nmask] = True
    budget = rng.uniform(0.01, 3.0, size=B)
    return t, c, var, mask, budget


@pytest.mark.parametrize("iso,per_sample", [(True, False), (False, False), (False, True)])
def test_diag_matches_cvxpy(iso, per_sample):
    rng = np.random.default_rng(0 if iso else 1)
    t, c, var, mask, budget = _instance(rng, iso=iso, per_sample_mask=per_sample)
    T = lambda x: torch.as_tensor(x, dtype=torch.float64)
    a, lam = ip.solve_ball_diag(T(t), T(c), T(var), torch.as_tensor(mask), T(budget))
    ref, ok = ip.cvxpy_reference(t, c, var, mask, budget, a_free=c.copy())
    assert ok.all()
    np.testing.assert_allclose(a.numpy(), ref, atol=1e-5)
    # the bound holds (to solver precision) and is active exactly where lam > 0
    m = np.broadcast_to(mask, t.shape)
    q = 0.5 * (((a.numpy() - c) ** 2 / var) * m).sum(-1)
    assert np.all(q <= budget * (1 + 1e-9))
    assert np.allclose(q[lam.numpy() > 0], budget[lam.numpy() > 0], rtol=1e-8)


def test_linear_constraints_match_cvxpy():
    rng = np.random.default_rng(3)
    B, d = 10, 9
    t, c, var, mask, budget = _instance(rng, B=B, d=d, iso=False)
    budget = budget + 2.0
    # box on dims 0..2 and a half-space z >= 0.1 combined with x (a generic row)
    A = np.zeros((4, d))
    A[0, 0] = A[1, 1] = A[2, 2] = 1.0
    A[3, 0], A[3, 2] = 0.5, 1.0
    lin = ip.LinearConstraints(A, np.array([-0.8, -0.8, 0.1, -0.2]), np.array([0.8, 0.8, 1.5, np.inf]))
    c[:, :3] = rng.uniform(-0.5, 0.5, size=(B, 3)) + np.array([0, 0, 0.7])
    a_free = c.copy()
    ours, feas = ip.solve_ball_linear(t, c, var, mask, budget, a_free, lin)
    ref, ok = ip.cvxpy_reference(t, c, var, mask, budget, a_free, lin)
    assert feas.any()
    assert np.array_equal(feas, ok)
    np.testing.assert_allclose(ours[feas], ref[feas], atol=1e-5)
    assert lin.violation(ours[feas]).max() < 1e-7


def test_linear_infeasible_detected():
    d = 3
    t = np.array([[0.0, 0.0, 2.0]])
    c = np.array([[0.0, 0.0, 0.0]])
    var = np.full((1, d), 0.01)
    lin = ip.LinearConstraints.box(d, [2], [1.0], [np.inf])  # z >= 1 but the ball has radius ~0.14
    out, feas = ip.solve_ball_linear(t, c, var, np.ones(d, bool), np.array([1.0]), c.copy(), lin)
    assert not feas[0]


def _step(cfg, B=32, d=9, seed=0, var_scale=0.1):
    g = torch.Generator().manual_seed(seed)
    mu = torch.randn(B, d, generator=g, dtype=torch.float64)
    var = torch.full((B, 1), var_scale, dtype=torch.float64)
    a_t = mu + math.sqrt(var_scale) * torch.randn(B, d, generator=g, dtype=torch.float64)
    known = torch.randn(B, d, generator=g, dtype=torch.float64) * 2
    mask = torch.zeros(d, dtype=torch.bool)
    mask[:3] = True
    return a_t, mu, var, known, mask


def test_modes_limits():
    a_t, mu, var, known, mask = _step(None)
    van = ip.inpaint_step(ip.InpaintConfig(mode="vanilla"), a_t, mu, var, known, mask, 0.0).a
    assert torch.allclose(van[:, :3], known[:, :3]) and torch.allclose(van[:, 3:], a_t[:, 3:])
    none = ip.inpaint_step(ip.InpaintConfig(mode="none"), a_t, mu, var, known, mask, 0.0).a
    assert torch.equal(none, a_t)
    for bound in ("excess", "nll"):
        cfg = ip.InpaintConfig(mode="disco", bound=bound)
        hard = ip.inpaint_step(cfg, a_t, mu, var, known, mask, 1e12)
        assert torch.allclose(hard.a, van, atol=1e-9), bound       # gamma -> inf: hard inpainting
        assert not hard.fallback.any()
    cfg = ip.InpaintConfig(mode="disco", bound="excess", center="sample")
    zero = ip.inpaint_step(cfg, a_t, mu, var, known, mask, 1e-14).a
    assert torch.allclose(zero, a_t, atol=1e-6)                     # gamma -> 0: unconditional
    cfg_mu = ip.InpaintConfig(mode="disco", bound="excess", center="mean")
    zero_mu = ip.inpaint_step(cfg_mu, a_t, mu, var, known, mask, 1e-14).a
    assert torch.allclose(zero_mu[:, :3], mu[:, :3], atol=1e-6)
    assert torch.equal(zero_mu[:, 3:], a_t[:, 3:])


def test_keyframe_inside_bound_is_vanilla():
    a_t, mu, var, known, mask = _step(None)
    known = a_t + 0.01 * torch.randn_like(a_t)      # keyframe right beside the model sample
    cfg = ip.InpaintConfig(mode="disco", bound="excess")
    out = ip.inpaint_step(cfg, a_t, mu, var, known, mask, 1.0)
    van = ip.inpaint_step(ip.InpaintConfig(mode="vanilla"), a_t, mu, var, known, mask, 1.0).a
    assert torch.equal(out.a, van)
    assert not out.active.any()
    # mixed batch: only the samples with an outside keyframe move off the vanilla result
    known2 = known.clone()
    known2[::2, :3] += 5.0
    out2 = ip.inpaint_step(cfg, a_t, mu, var, known2, mask, 1.0)
    assert torch.equal(out2.a[1::2], van[1::2]) and out2.active[::2].all() and not out2.active[1::2].any()


def test_bound_scales_with_step_variance():
    """Excess reading: the masked dims end on the ball of radius sigma * sqrt(2 gamma) around a~."""
    for v in (1e-4, 1e-2, 1.0):
        a_t, mu, var, known, mask = _step(None, var_scale=v)
        gamma = 0.01
        out = ip.inpaint_step(ip.InpaintConfig(mode="disco"), a_t, mu, var, known, mask, gamma).a
        r = torch.linalg.norm(out[:, :3] - a_t[:, :3], dim=-1)
        assert torch.allclose(r, torch.full_like(r, math.sqrt(v) * math.sqrt(2 * gamma)), rtol=1e-9)


def test_nll_fallback_counting():
    a_t, mu, var, known, mask = _step(None, var_scale=1.0)   # early, noisy step
    cfg = ip.InpaintConfig(mode="disco", bound="nll")
    out = ip.inpaint_step(cfg, a_t, mu, var, known, mask, 1e-2)
    # gamma' = 0.01 - 9/2 log(2 pi) < 0: the set is empty for every sample -> follow the model
    assert out.fallback.all()
    assert torch.equal(out.a, a_t)
    # late step (tiny variance): gamma' is large, the bound holds and nothing falls back
    a_t, mu, var, known, mask = _step(None, var_scale=1e-4)
    out = ip.inpaint_step(cfg, a_t, mu, var, known, mask, 1e-2)
    assert not out.fallback.any()
    # the literal NLL of the result is <= gamma
    nll = 0.5 * ((out.a - mu) ** 2 / var).sum(-1) + 0.5 * (9 * math.log(2 * math.pi) + 9 * math.log(1e-4))
    assert torch.all(nll <= 1e-2 + 1e-9)


def test_inpaint_step_with_linear_rows():
    a_t, mu, var, known, mask = _step(None, B=8, var_scale=0.05)
    known[:, 2] = -3.0                                   # keyframe below the table
    lin = ip.LinearConstraints.box(9, [2], [-1.0], [np.inf])
    cfg = ip.InpaintConfig(mode="disco", gamma=1e6)
    a_t[:, 2] = 0.0
    out = ip.inpaint_step(cfg, a_t, mu, var, known, mask, 1e6, linear=lin)
    assert torch.all(out.a[:, 2] >= -1.0 - 1e-7)
    assert torch.allclose(out.a[:, 2], torch.full((8,), -1.0, dtype=torch.float64), atol=1e-6)
    assert torch.allclose(out.a[:, :2], known[:, :2], atol=1e-6)


def test_gamma_types_and_schedules():
    assert ip.gamma_for_type(0) == 1e-1 and ip.gamma_for_type(1) == 1e-3
    assert ip.gamma_for_type("position", {"position": 0.5}) == 0.5
    with pytest.raises(ValueError):
        ip.gamma_for_type(7)
    s = ip.gamma_schedule(1e-3, "geometric", final=1e-1)
    assert math.isclose(s(10, 10), 1e-3) and math.isclose(s(1, 10), 1e-1)
    with pytest.raises(ValueError):
        ip.InpaintConfig(mode="bogus")


def test_isotropic_fast_path_equals_general_solver():
    for bound, center in (("excess", "sample"), ("excess", "mean"), ("nll", "sample")):
        for v in (1e-3, 0.05):
            a_t, mu, var, known, mask = _step(None, B=40, var_scale=v, seed=5)
            cfg = ip.InpaintConfig(mode="disco", bound=bound, center=center)
            fast = ip.inpaint_step(cfg, a_t, mu, var, known, mask, 0.3)
            slow = ip.inpaint_step(cfg, a_t, mu, var.expand(40, 9).clone() * torch.ones(40, 9, dtype=torch.float64),
                                   known, mask, 0.3)
            assert torch.allclose(fast.a, slow.a, atol=1e-10)
            assert torch.equal(fast.fallback, slow.fallback) and torch.equal(fast.active, slow.active)


def test_box_path_matches_cvxpy_and_osqp():
    rng = np.random.default_rng(7)
    B, d = 10, 9
    t, c, var, mask, budget = _instance(rng, B=B, d=d)
    budget = budget + 1.0
    lo = np.array([-0.5, -0.5, 0.2] + [-np.inf] * 6)
    hi = np.array([0.5, 0.5, 1.5] + [np.inf] * 6)
    c[:, :3] = rng.uniform(-0.3, 0.3, size=(B, 3)) + np.array([0, 0, 0.6])
    lin = ip.LinearConstraints.box(d, [0, 1, 2], lo[:3], hi[:3])
    assert ip.box_rows(lin, d) is not None
    ours, feas = ip.solve_ball_box(t, c, var, mask, budget, c.copy(), lo, hi)
    osqp_sol, feas2 = ip.solve_ball_linear(t, c, var, mask, budget, c.copy(), lin)
    ref, ok = ip.cvxpy_reference(t, c, var, mask, budget, c.copy(), lin)
    assert feas.any() and np.array_equal(feas, ok) and np.array_equal(feas, feas2)
    np.testing.assert_allclose(ours[feas], ref[feas], atol=1e-5)
    np.testing.assert_allclose(osqp_sol[feas], ref[feas], atol=1e-5)
