"""Approach-direction keyframes: the "zy" grasp representation, the sampler's approach inpainting,
and the phrases -> direction function (disco_core.reasoning.approach)."""
import numpy as np
import pytest
import torch

from disco_core import inpainting as ip
from disco_core.diffusion.model import GraspDiffusionModel
from disco_core.diffusion.schedule import Schedule
from disco_core.grasps import representation as rep
from disco_core.grasps.sampler import GraspSampler, KeyframeSpec, SamplerInputError, approach_angle_deg
from disco_core.reasoning.approach import approach_from_instruction

torch.set_num_threads(1)


def _cloud(seed=0, n=300):
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([0.5 + 0.05 * np.cos(phi), 0.1 + 0.03 * np.sin(phi), rng.uniform(0.0, 0.1, n)], 1)


def _rotations(n, seed):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    return q * np.sign(np.linalg.det(q))[:, None, None]


def _sampler(rotation):
    torch.manual_seed(0)
    m = GraspDiffusionModel(feat=32, width=64, depth=2)
    return GraspSampler(m, Schedule.make(20), dict(schedule=dict(n_steps=20, kind="cosine"), n_points=64,
                                                   rotation=rotation))


@pytest.fixture(scope="module")
def zy():
    return _sampler("zy")


# ---------------------------------------------------------------------------- representation
@pytest.mark.parametrize("rotation", ["zy", "xy"])
@pytest.mark.parametrize("canonical", [False, True])
def test_round_trip_pose_vec_pose(rotation, canonical):
    cloud = _cloud()
    fr = rep.norm_frame(cloud)
    T = np.tile(np.eye(4), (12, 1, 1))
    T[:, :3, :3] = _rotations(12, 1)
    T[:, :3, 3] = cloud.mean(0) + np.random.default_rng(2).normal(scale=0.05, size=(12, 3))
    back = rep.vec_to_grasps(rep.grasps_to_vec(T, fr, canonical=canonical, rotation=rotation), fr, rotation)
    assert np.allclose(back[:, :3, 3], T[:, :3, 3], atol=1e-12)
    assert np.allclose(back[:, :3, 2], T[:, :3, 2], atol=1e-12)          # the approach axis always survives
    if not canonical:
        assert np.allclose(back, T, atol=1e-12)
    assert np.allclose(np.linalg.det(back[:, :3, :3]), 1.0)


def test_approach_axis_is_linear_in_the_sample():
    """zy: dims 3:6 of g are the approach axis in the normalised frame (a linear map of the base
    direction), and decoding any g gives TCP z = normalise(g[3:6]); xy: it is not."""
    cloud = _cloud()
    fr = rep.norm_frame(cloud)
    T = np.tile(np.eye(4), (10, 1, 1))
    T[:, :3, :3] = _rotations(10, 3)
    g = rep.grasps_to_vec(T, fr, rotation="zy")
    assert np.allclose(g[:, rep.APPROACH], T[:, :3, 2] @ fr.R, atol=1e-12)
    assert np.allclose(g[:, rep.APPROACH], rep.approach_to_norm(T[:, :3, 2], fr), atol=1e-12)
    # arbitrary (un-normalised, non-orthogonal) samples: the approach is their dims 3:6, scaled
    rnd = np.random.default_rng(4).normal(size=(50, 9))
    Tz = rep.vec_to_grasps(rnd, fr, "zy")
    a = rnd[:, rep.APPROACH] @ fr.R.T
    assert np.allclose(Tz[:, :3, 2], a / np.linalg.norm(a, axis=1, keepdims=True), atol=1e-12)
    # a linear combination of two samples has the combination of their approach dims
    Tm = rep.vec_to_grasps(0.3 * rnd[:1] + 0.7 * rnd[1:2], fr, "zy")
    m = (0.3 * rnd[0, 3:6] + 0.7 * rnd[1, 3:6]) @ fr.R.T
    assert np.allclose(Tm[0, :3, 2], m / np.linalg.norm(m))
    Tx = rep.vec_to_grasps(rnd, fr, "xy")
    assert not np.allclose(Tx[:, :3, 2], Tz[:, :3, 2], atol=1e-3)
    with pytest.raises(ValueError):
        rep.grasps_to_vec(T, fr, rotation="zx")


def test_legacy_checkpoint_decodes_xy(tmp_path):
    s = _sampler("xy")
    s.config.pop("rotation")
    s.save(str(tmp_path))
    assert GraspSampler.load(str(tmp_path)).rotation == "xy"
    assert GraspSampler.load(str(tmp_path)).sample(_cloud(), [], mode="none", n=2, seed=0).approach_deg is not None


# ---------------------------------------------------------------------------- sampler
def _share_within(deg, limit=30.0):
    return float(np.mean(deg <= limit))


@pytest.mark.parametrize("direction", [(0.0, 0.0, -1.0), (0.0, -1.0, 0.0), (0.6, 0.0, -0.8)])
def test_approach_keyframe_changes_the_sampled_approach(zy, direction):
    cloud = _cloud()
    d = np.asarray(direction)
    ak = KeyframeSpec(np.zeros(3), type=ip.TYPE_APPROACH, direction=d)
    base = zy.sample(cloud, [], mode="none", n=64, seed=5)
    free = approach_angle_deg(base.T, d)
    for mode, kw in (("disco", {}), ("disco", dict(gamma=10.0)), ("vanilla", {})):
        out = zy.sample(cloud, [ak], mode=mode, n=64, seed=5, **kw)
        assert np.allclose(out.approach_deg, approach_angle_deg(out.T, d))
        assert out.approach_deg.mean() < 0.6 * free.mean(), (mode, kw)
        assert _share_within(out.approach_deg) > _share_within(free) + 0.3, (mode, kw)
    # vanilla replaces the approach dims by the keyframe on the last step: exactly the direction
    van = zy.sample(cloud, [ak], mode="vanilla", n=16, seed=1)
    assert van.approach_deg.max() < 1e-3
    # mode none reports the angle but does not steer
    none = zy.sample(cloud, [ak], mode="none", n=64, seed=5)
    assert np.allclose(np.sort(none.approach_deg), np.sort(free), atol=1e-6)


def test_position_and_approach_together(zy):
    cloud = _cloud()
    pk = KeyframeSpec(np.array([0.52, 0.1, 0.09]), (True, True, True), 0, "rim")
    ak = KeyframeSpec(np.zeros(3), type=ip.TYPE_APPROACH, direction=np.array([0.0, 0.0, -1.0]))
    out = zy.sample(cloud, [pk, ak], mode="vanilla", n=16, seed=2)
    assert out.dkey.max() < 1e-5 and out.approach_deg.max() < 1e-3
    assert (out.keyframe_index == 0).all() and (out.approach_index == 1).all()
    # each block its own gamma: a huge approach gamma pins the approach, the position still loose
    loose = zy.sample(cloud, [pk, ak], mode="disco", n=16, seed=2,
                      gamma_by_type={"position": 1e-6, "approach": 1e9}, noise_known=False)
    assert loose.approach_deg.max() < 0.1 and loose.dkey.mean() > 1e-3
    pos_only = zy.sample(cloud, [pk], mode="disco", n=16, seed=2, gamma_by_type={"position": 1e-6},
                         noise_known=False)
    assert np.isnan(pos_only.approach_deg).all()


def test_approach_needs_the_zy_representation():
    xy = _sampler("xy")
    ak = KeyframeSpec(np.zeros(3), type=ip.TYPE_APPROACH, direction=np.array([0.0, 0.0, -1.0]))
    with pytest.raises(SamplerInputError) as e:
        xy.sample(_cloud(), [ak], n=4)
    assert e.value.code == "INVALID_KEYFRAME" and "zy" in str(e.value)


@pytest.mark.parametrize("direction,words", [((0, 0, 0), "zero"), ((np.nan, 0, 1), "finite"), (None, "finite"),
                                             ((0, 0, -2.0), "unit"), ((1, 0), "finite")])
def test_bad_approach_directions(zy, direction, words):
    ak = KeyframeSpec(np.zeros(3), type=ip.TYPE_APPROACH, direction=None if direction is None else np.array(direction))
    with pytest.raises(SamplerInputError) as e:
        zy.sample(_cloud(), [ak], n=4)
    assert e.value.code == "INVALID_ARGUMENT" and "keyframes[0].direction" in str(e.value) and words in str(e.value)


# ---------------------------------------------------------------------------- phrases -> direction
OBJ = (0.5, 0.2, 0.05)
DOWN, LEFT, RIGHT, FWD, BACK = (0, 0, -1), (0, -1, 0), (0, 1, 0), (1, 0, 0), (-1, 0, 0)
SIDE = tuple(np.array([0.5, 0.2, 0.0]) / np.hypot(0.5, 0.2))


@pytest.mark.parametrize("text,label,direction", [
    ("grasp the mug from the top", "top", DOWN),
    ("pick up the bottle from above", "top", DOWN),
    ("Top-down grasp on the hammer please", "top", DOWN),
    ("come in from directly above the fork", "top", DOWN),
    ("take it with the gripper pointing straight down", "top", DOWN),
    ("approach the can vertically downwards... I mean straight down", "top", DOWN),
    ("grab the mug from the side", "side", SIDE),
    ("pick the bottle up sideways", "side", SIDE),
    ("a side grasp on the mug body", "side", SIDE),
    ("hold the bottle horizontally by its body", "side", SIDE),
    ("come in from the left and take the mug", "left", LEFT),
    ("grasp the hammer from its left-hand side", "left", LEFT),
    ("approach from the right side", "right", RIGHT),
    ("take the fork from the front", "front", FWD),
    ("grab it from the near side", "front", FWD),
    ("reach the bottle from behind", "behind", BACK),
    ("grasp the mug from the far side", "behind", BACK),
    ("not from the top, from the side", "side", SIDE),
    ("from above, not from the side", "top", DOWN),
])
def test_approach_phrases(text, label, direction):
    ask = approach_from_instruction(text, object_position=OBJ)
    assert ask is not None and ask.label == label, (text, ask)
    assert np.allclose(ask.direction, direction, atol=1e-9) and np.isclose(np.linalg.norm(ask.direction), 1.0)


@pytest.mark.parametrize("text", [
    "grasp the mug", "pick up the mug on the left", "take the leftmost fork",
    "the second bottle from the right", "grab the third mug from the left", "hold the bottle by the top",
    "grasp the fork left of the hammer", "lift the mug by its side", "don't grasp it from above",
    "the bottle behind the mug", "pick the top mug",
])
def test_no_approach_asked(text):
    assert approach_from_instruction(text, object_position=OBJ) is None, text


def test_side_without_object_and_other_viewpoints():
    assert np.allclose(approach_from_instruction("from the side").direction, FWD)
    # an operator looking along -x (across the table): their left is base -y, so "from the left" moves +y
    ask = approach_from_instruction("from the left", view_forward=(-1.0, 0.0, 0.0))
    assert np.allclose(ask.direction, (0, 1, 0))
    # the robot elsewhere: "from the side" is still from the robot towards the object
    ask = approach_from_instruction("from the side", object_position=(0.5, 0.0, 0.0), robot_position=(0.5, -0.5, 0.0))
    assert np.allclose(ask.direction, (0, 1, 0))


def test_committed_model_follows_an_approach_keyframe():
    """The committed model (zy) on a held-out instance: asked to come in from the side, the share
    of grasps within 30 degrees of the asked direction rises well above position-only sampling."""
    import os

    from disco_core.grasps import dataset as ds
    from disco_lab.evals.approach import face_point

    root = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    s = GraspSampler.load(os.path.join(root, "models", "grasp_diffusion"))
    assert s.rotation == "zy"
    man = ds.load_manifest(os.path.join(root, "data", "grasps"))
    rec = next(r for r in man["instances"] if ds.split_name(r) == "validation" and r["family"] == "mug")
    cloud = ds.read_shard(os.path.join(root, "data", "grasps", rec["file"]))["cloud"]
    d = np.asarray(approach_from_instruction("grab it from the side", object_position=cloud.mean(0)).direction)
    pk = KeyframeSpec(face_point(cloud, d), (True, True, True))
    ak = KeyframeSpec(np.zeros(3), type=ip.TYPE_APPROACH, direction=d)
    pos = s.sample(cloud, [pk], mode="disco", n=32, seed=0)
    both = s.sample(cloud, [pk, ak], mode="disco", n=32, seed=0)
    assert _share_within(both.approach_deg) > _share_within(approach_angle_deg(pos.T, d)) + 0.2
