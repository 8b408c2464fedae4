"""Part localisation and category recognition on synthetic clouds with known parts (no simulator)."""
import numpy as np
import pytest

from disco_core.reasoning import categories, parts
from disco_core.reasoning.offline import OfflineReasoner
from disco_core.reasoning.types import SceneInput, SceneObject

RNG = np.random.default_rng(0)


def cylinder_wall(c, r, z0, z1, n):
    a = RNG.uniform(0, 2 * np.pi, n)
    return np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a), RNG.uniform(z0, z1, n)], 1)


def disc(c, r, z, n):
    rr, a = r * np.sqrt(RNG.uniform(0, 1, n)), RNG.uniform(0, 2 * np.pi, n)
    return np.stack([c[0] + rr * np.cos(a), c[1] + rr * np.sin(a), np.full(n, z)], 1)


def mug(c=(0.5, 0.1), yaw=0.7, r=0.04, h=0.10):
    wall = cylinder_wall(c, r, 0.006, h, 1500)
    inside = disc(c, r - 0.006, 0.01, 150)            # the top camera sees the inside bottom
    t = RNG.uniform(-np.pi / 2, np.pi / 2, 200)
    d = np.array([np.cos(yaw), np.sin(yaw)])
    rad = r + 0.027 * np.cos(t)
    handle = np.stack([c[0] + rad * d[0], c[1] + rad * d[1], 0.05 + 0.03 * np.sin(t)], 1)
    handle += RNG.normal(0, 0.002, handle.shape)
    truth = {"handle": np.array([c[0] + (r + 0.017) * d[0], c[1] + (r + 0.017) * d[1], 0.05]),
             "bottom": np.array([c[0], c[1], 0.0])}
    return np.concatenate([wall, inside, handle]), truth, d


def lying_tool(kind, c=(0.55, -0.1), yaw=-0.4):
    a = np.array([np.cos(yaw), np.sin(yaw)])
    p = np.array([-a[1], a[0]])
    if kind == "hammer":
        L, hw, hl, z = 0.29, 0.028, 0.10, 0.013
        s = RNG.uniform(-L / 2, L / 2, 1200)
        t = RNG.normal(0, 0.006, 1200)
        hs = RNG.uniform(L / 2 - hw, L / 2, 600)
        ht = RNG.uniform(-hl / 2, hl / 2, 600) + 0.015
        S, T = np.concatenate([s, hs]), np.concatenate([t, ht])
        Z = np.concatenate([RNG.uniform(0.0, 2 * z, 1200), RNG.uniform(0, 2 * z, 600)])
        spans = {"head": (L / 2 - hw - 0.01, L / 2 + 0.005), "handle": (-L / 2, L / 2 - hw)}
    else:  # fork: handle 12 cm (1.2 cm wide), head 6 cm (2.5 cm wide), arched at the neck
        s = np.concatenate([RNG.uniform(-0.12, 0, 500), RNG.uniform(0, 0.06, 500)])
        w = np.where(s < 0, 0.006, 0.0125)
        T = RNG.uniform(-1, 1, 1000) * w
        S = s
        Z = np.where(s < 0, 0.015 * (1 + s / 0.12), 0.015 * (1 - s / 0.06)) + 0.003
        spans = {"head": (0.0, 0.065), "handle": (-0.125, 0.0)}
    xy = np.asarray(c) + S[:, None] * a + T[:, None] * p
    return np.column_stack([xy, Z]), (np.asarray(c), spans), a


def test_mug_handle_rim_bottom_and_category():
    pts, truth, d = mug()
    assert categories.recognise(pts)[0] == "mug"
    geo = parts.analyse(pts, "mug")
    assert np.linalg.norm(geo.parts["handle"].point - truth["handle"]) < 0.015
    assert geo.handle_dir @ d > 0.95
    assert np.linalg.norm(geo.parts["bottom"].point[:2] - truth["bottom"][:2]) < 0.01
    rim = geo.parts["rim"].point  # on the ring, opposite the handle
    assert abs(np.linalg.norm(rim[:2] - np.array([0.5, 0.1])) - 0.04) < 0.006 and rim[2] > 0.085
    assert (rim[:2] - np.array([0.5, 0.1])) @ d < 0


@pytest.mark.parametrize("kind", ["hammer", "fork"])
@pytest.mark.parametrize("yaw", [-2.5, -0.4, 1.2, 2.9])
def test_lying_tools_head_and_handle(kind, yaw):
    pts, (c, spans), a = lying_tool(kind, yaw=yaw)
    assert categories.recognise(pts)[0] == kind
    geo = parts.analyse(pts, kind)
    assert geo.axis @ a > 0.95  # head end found
    for part in ("head", "handle"):
        s = (geo.parts[part].point[:2] - c) @ a  # key point along the tool, inside that part's span
        assert spans[part][0] <= s <= spans[part][1], (part, s, spans[part])


def test_side_words_pick_the_end_or_the_wall_seen_from_behind_the_robot():
    # REP 103, operator behind the robot: left = base +y (docs/reasoner.md)
    pts, truth, a = lying_tool("hammer", yaw=np.pi / 2)  # head toward +y = the operator's left
    scene = SceneInput([SceneObject(0, pts, np.full((len(pts), 3), 0.8), "hammer", "red")])
    r = OfflineReasoner(use_embedder=False).reason("grab the hammer on its left side", scene)
    assert r.ok and r.part == "head"
    r = OfflineReasoner(use_embedder=False).reason("grab the hammer on its right side", scene)
    assert r.ok and r.part == "handle"
    pts, _, _ = mug(c=(0.5, 0.0), yaw=0.0)  # handle toward +x (the front camera)
    scene = SceneInput([SceneObject(0, pts, np.full((len(pts), 3), 0.8), "mug", "white")])
    r = OfflineReasoner(use_embedder=False).reason("hold the cup on its left side", scene)
    # left = base +y: the hand comes from +y (moving towards -y), the TCP keyframe on the axis
    app = [k for k in r.keyframes if k.direction is not None]
    assert r.ok and len(app) == 1 and app[0].direction[1] < -0.9
    assert np.linalg.norm(r.keyframes[0].position[:2] - (0.5, 0.0)) < 0.01
    # with another approach asked, the side says where on the wall
    r = OfflineReasoner(use_embedder=False).reason("hold the cup on its left side from the top", scene)
    assert r.ok and r.keyframes[0].position[1] > 0.03
