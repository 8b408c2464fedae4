"""GraspSampler (disco_core.grasps.sampler) with a small untrained model: shapes, frames, modes, errors."""
import numpy as np
import pytest
import torch

from disco_core.diffusion.model import GraspDiffusionModel
from disco_core.diffusion.schedule import Schedule
from disco_core.grasps import representation as rep
from disco_core.grasps.sampler import GraspSampler, KeyframeSpec, SamplerInputError

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def sampler():
    torch.manual_seed(0)
    m = GraspDiffusionModel(feat=32, width=64, depth=2)
    return GraspSampler(m, Schedule.make(20), dict(schedule=dict(n_steps=20, kind="cosine"), n_points=64))


def _cloud(seed=0, n=300):
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([0.5 + 0.04 * np.cos(phi), 0.1 + 0.04 * np.sin(phi), rng.uniform(0.0, 0.1, n)], 1)


def test_representation_round_trip():
    rng = np.random.default_rng(1)
    cloud = _cloud()
    fr = rep.norm_frame(cloud)
    assert np.allclose(fr.R.T @ fr.R, np.eye(3)) and np.isclose(np.linalg.det(fr.R), 1)
    T = np.tile(np.eye(4), (5, 1, 1))
    for k in range(5):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        T[k, :3, :3] = q * np.sign(np.linalg.det(q))
        T[k, :3, 3] = cloud.mean(0) + rng.normal(scale=0.05, size=3)
    g = rep.grasps_to_vec(T, fr)
    assert np.allclose(rep.vec_to_grasps(g, fr), T, atol=1e-9)


def test_modes_and_dkey(sampler):
    cloud = _cloud()
    kf = KeyframeSpec(np.array([0.52, 0.12, 0.09]), (True, True, True), 0, "rim")
    van = sampler.sample(cloud, [kf], mode="vanilla", n=16, seed=3)
    assert van.T.shape == (16, 4, 4) and np.allclose(van.T[:, 3, 3], 1)
    assert np.allclose(np.einsum("nij,nik->njk", van.T[:, :3, :3], van.T[:, :3, :3]), np.eye(3), atol=1e-6)
    # vanilla sets the known part exactly on the last step: D_key ~ 0 and positions on the keyframe
    assert van.dkey.max() < 1e-5 and np.allclose(van.T[:, :3, 3], kf.position, atol=1e-5)
    hard = sampler.sample(cloud, [kf], mode="disco", gamma=1e9, n=16, seed=3)
    assert hard.dkey.max() < 1e-4
    # gamma -> 0 with the excess bound around a~ and a noise-free known part is the unconditional chain
    none = sampler.sample(cloud, [kf], mode="none", n=16, seed=3, rank=False)
    tiny = sampler.sample(cloud, [kf], mode="disco", gamma=1e-14, n=16, seed=3, rank=False, noise_known=False)
    assert np.allclose(none.T, tiny.T, atol=1e-4)
    mid = sampler.sample(cloud, [kf], mode="disco", gamma=1e-2, n=16, seed=3, noise_known=False)
    assert none.dkey.mean() > mid.dkey.mean() > hard.dkey.mean()
    # a keyframe constraining only z leaves x, y free
    kz = KeyframeSpec(np.array([0.5, 0.1, 0.05]), (False, False, True))
    zo = sampler.sample(cloud, [kz], mode="vanilla", n=8, seed=1)
    assert np.allclose(zo.T[:, 2, 3], 0.05, atol=1e-5) and np.ptp(zo.T[:, 0, 3]) > 1e-4
    # two keyframes: samples dealt round-robin, each measured against its own
    k2 = KeyframeSpec(np.array([0.46, 0.08, 0.02]), (True, True, True), 0, "body")
    two = sampler.sample(cloud, [kf, k2], mode="vanilla", n=8, seed=1)
    assert sorted(set(two.keyframe_index.tolist())) == [0, 1] and two.dkey.max() < 1e-5


def test_table_constraint_holds_with_disco(sampler):
    cloud = _cloud()
    kf = KeyframeSpec(np.array([0.5, 0.1, -0.05]), (True, True, True))   # below the table top
    out = sampler.sample(cloud, [kf], mode="disco", gamma=1e9, n=16, seed=2, table_z=0.0, clearance=0.01)
    assert out.T[:, 2, 3].min() >= 0.01 - 1e-6
    assert np.allclose(out.T[:, 2, 3], 0.01, atol=1e-5)


@pytest.mark.parametrize("cloud,code", [
    (np.zeros((0, 3)), "EMPTY_CLOUD"),
    (np.full((100, 3), np.nan), "NAN_IN_INPUT"),
    (np.zeros((5, 3)), "BAD_OBJECT_CLOUD"),
])
def test_bad_clouds(sampler, cloud, code):
    with pytest.raises(SamplerInputError) as e:
        sampler.sample(cloud, [], n=4)
    assert e.value.code == code and "object_cloud" in str(e.value)


def test_min_points_is_each_samplers_own(sampler, tmp_path):
    """min_points is a sampler's argument (the node's parameter), not a module global: two
    samplers with different bounds refuse differently, and the default stays 32."""
    from disco_core.grasps import sampler as gs

    cloud = _cloud(n=60)
    assert sampler.min_points == gs.MIN_POINTS == 32 and len(sampler.sample(cloud, [], n=2, seed=0).T) == 2
    sampler.save(str(tmp_path))
    strict = GraspSampler.load(str(tmp_path), min_points=100)
    with pytest.raises(SamplerInputError) as e:
        strict.sample(cloud, [], n=2, seed=0)
    assert e.value.code == "BAD_OBJECT_CLOUD" and "60 points, need at least 100" in str(e.value)
    assert gs.MIN_POINTS == 32 and len(sampler.sample(cloud, [], n=2, seed=0).T) == 2


def test_bad_keyframes(sampler):
    cloud = _cloud()
    for kf, field in ((KeyframeSpec(np.array([3.0, 0, 0])), "position"),
                      (KeyframeSpec(np.array([np.nan, 0, 0])), "position"),
                      (KeyframeSpec(np.array([0.5, 0.1, 0.05]), (False, False, False)), "axis_mask"),
                      (KeyframeSpec(np.array([0.5, 0.1, 0.05]), type=9), "type")):
        with pytest.raises(SamplerInputError) as e:
            sampler.sample(cloud, [kf], n=4)
        assert e.value.code == "INVALID_KEYFRAME" and field in str(e.value)
    with pytest.raises(SamplerInputError):
        sampler.sample(cloud, [], mode="bogus", n=4)


def test_checkpoint_round_trip(sampler, tmp_path):
    sampler.save(str(tmp_path))
    s2 = GraspSampler.load(str(tmp_path))
    a = s2.sample(_cloud(), [], mode="none", n=4, seed=0)
    b = s2.sample(_cloud(), [], mode="none", n=4, seed=0)
    assert np.allclose(a.T, b.T)   # seeded: reproducible


def test_canonical_symmetry():
    """canonical=True returns, per grasp, itself or its half turn about the approach axis."""
    rng = np.random.default_rng(3)
    cloud = _cloud()
    fr = rep.norm_frame(cloud)
    T = np.tile(np.eye(4), (20, 1, 1))
    for k in range(20):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        T[k, :3, :3] = q * np.sign(np.linalg.det(q))
        T[k, :3, 3] = cloud.mean(0)
    back = rep.vec_to_grasps(rep.grasps_to_vec(T, fr, canonical=True), fr)
    half = np.diag([-1.0, -1.0, 1.0])
    flipped = 0
    for k in range(20):
        same = np.allclose(back[k], T[k], atol=1e-9)
        turned = np.allclose(back[k, :3, :3], T[k, :3, :3] @ half, atol=1e-9)
        assert same or turned
        flipped += turned
        y = (fr.R.T @ back[k, :3, :3])[:, 1]
        assert y @ rep.SYMMETRY_REF >= 0
    assert 0 < flipped < 20
