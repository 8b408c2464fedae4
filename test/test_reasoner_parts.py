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


# ------------------------------------------------------- thin ends the cloud lost, from the views
def painted_top_view(obj_points, obj_rgb, table_rgb, f=600.0, W=640, H=480, eye=(0.55, -0.1, 0.9)):
    """A camera looking straight down at the table (z = 0): every pixel the table's colour and
    depth, the object's points painted over it (nearest first). Returns a CalibratedView."""
    from disco_core.perception.camera import project
    from disco_core.perception.views import CalibratedView

    K = np.array([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]    # optical z down, x along base x
    T[:3, 3] = eye
    rgb = np.tile(np.asarray(table_rgb, float) * 255, (H, W, 1)).astype(np.uint8)
    depth = np.full((H, W), eye[2] * 1000, np.uint16)   # the table plane is z = 0
    px, z = project(obj_points, K, T)
    col, row = np.round(px[:, 0]).astype(int), np.round(px[:, 1]).astype(int)
    for k in np.argsort(-z):                             # far first, near last: a z-buffer
        if 0 <= row[k] < H and 0 <= col[k] < W:
            rgb[row[k], col[k]] = np.asarray(obj_rgb) * 255
            depth[row[k], col[k]] = int(z[k] * 1000)
    return CalibratedView("top", K, T, W, H, rgb=rgb, depth=depth)


def dense_fork(c, a, n=40000):
    """Surface points of the synthetic fork of ``lying_tool`` dense enough to fill every pixel."""
    p = np.array([-a[1], a[0]])
    s = np.concatenate([RNG.uniform(-0.12, 0, n // 2), RNG.uniform(0, 0.06, n // 2)])
    t = RNG.uniform(-1, 1, n) * np.where(s < 0, 0.006, 0.0125)
    z = np.where(s < 0, 0.015 * (1 + s / 0.12), 0.015 * (1 - s / 0.06)) + 0.003
    return np.column_stack([np.asarray(c) + s[:, None] * a + t[:, None] * p, z])


PURPLE, ORANGE = (0.5, 0.1, 0.7), (0.8, 0.5, 0.2)


def test_a_fork_whose_tines_the_cloud_lost_gets_its_head_from_the_views():
    pts, (c, spans), a = lying_tool("fork", yaw=0.6)
    s = (pts[:, :2] - c) @ a
    cut = pts[s < 0.035]                                 # the tines' last 2.5 cm dropped (sparse)
    head_true = 0.5 * (spans["head"][0] + 0.06)          # middle of the head's span along the tool
    view = painted_top_view(dense_fork(c, a), PURPLE, ORANGE)
    geo = parts.analyse(cut, "fork")
    assert geo.axis @ a > 0.95
    before = (geo.parts["head"].point[:2] - c) @ a
    assert head_true - before > 0.01                     # from the cloud alone: slid to the neck
    ext = parts.end_extension_from_views(geo, cut, {"top": view}, "purple")
    lost = 0.06 - np.percentile(s[s < 0.035], 99)
    assert abs(ext["head"] - lost) < 0.006, (ext, lost)
    assert ext["handle"] == 0.0                          # that end is whole
    geo2 = parts.analyse(cut, "fork", end_extension=ext)
    after = (geo2.parts["head"].point[:2] - c) @ a
    assert abs(after - head_true) < 0.006 and spans["head"][0] <= after <= spans["head"][1]
    # the reasoner does the same when given the view
    scene = SceneInput([SceneObject(0, cut, np.tile(PURPLE, (len(cut), 1)), "fork", "purple")], {"top": view})
    r = OfflineReasoner(use_embedder=False).reason("grasp the fork by its head", scene)
    assert r.ok and r.part == "head"
    assert abs((r.keyframes[0].position[:2] - c) @ a - head_true) < 0.006


def test_end_extension_needs_a_view_that_tells_the_object_from_the_table():
    pts, (c, spans), a = lying_tool("fork", yaw=0.6)
    cut = pts[(pts[:, :2] - c) @ a < 0.035]
    geo = parts.analyse(cut, "fork")
    same_as_table = painted_top_view(dense_fork(c, a), PURPLE, PURPLE)   # purple fork on a purple table
    assert parts.end_extension_from_views(geo, cut, {"top": same_as_table}, "purple") == {"head": 0.0, "handle": 0.0}
    whole = painted_top_view(dense_fork(c, a), PURPLE, ORANGE)           # nothing lost: nothing added
    geo_whole = parts.analyse(pts, "fork")
    assert parts.end_extension_from_views(geo_whole, pts, {"top": whole}, "purple") == {"head": 0.0, "handle": 0.0}


# these draw from RNG last: the tests above keep the draws they were written with
@pytest.mark.parametrize("yaw", [-2.5, -0.4, 1.2, 2.9])
def test_a_hammer_head_key_point_sits_on_its_lobe_clear_of_the_handle(yaw):
    # the synthetic head spans -3.5 .. +6.5 cm across the handle's axis, the handle +-1 cm: the
    # head's centroid (+1.5 cm) is where a finger lands on the handle, the +lobe is clear of it
    pts, (c, _), a = lying_tool("hammer", yaw=yaw)
    across = np.array([-a[1], a[0]])
    head = parts.analyse(pts, "hammer").parts["head"]
    t = (head.point[:2] - c) @ across
    assert 0.025 < t < 0.065, t
    assert "lobe" in head.evidence


def test_a_fork_head_has_no_lobe_and_keeps_its_centroid():
    pts, (c, _), a = lying_tool("fork")
    head = parts.analyse(pts, "fork").parts["head"]
    assert abs((head.point[:2] - c) @ np.array([-a[1], a[0]])) < 0.004
    assert "lobe" not in head.evidence


def test_head_lobe_offset_needs_a_lobe_a_finger_pad_fits_on():
    s_grip, t_grip = RNG.uniform(-0.15, 0.1, 400), RNG.uniform(-0.012, 0.012, 400)
    s_head = RNG.uniform(0.12, 0.15, 400)
    narrow = parts.head_lobe_offset(s_head, RNG.uniform(-0.03, 0.03, 400), s_grip, t_grip)
    assert narrow is None                      # 1.8 cm past the handle, less the clearance
    wide = parts.head_lobe_offset(s_head, RNG.uniform(-0.03, 0.07, 400), s_grip, t_grip)
    assert wide is not None and 0.035 < wide < 0.06
    tilted = parts.head_lobe_offset(s_head, RNG.uniform(-0.07, 0.03, 400) + 0.1 * s_head,
                                    s_grip, t_grip + 0.1 * s_grip)   # axis 6 degrees off the handle
    assert tilted is not None and -0.06 + 0.0135 < tilted < -0.035 + 0.0135


@pytest.mark.parametrize("r,across", [(0.035, True), (0.042, False)])
def test_a_mug_body_is_held_across_when_it_fits_the_gripper_else_pinched_below_the_rim(r, across):
    pts, _, d = mug(r=r)
    geo = parts.analyse(pts, "mug")
    body, c = geo.parts["body"].point, np.array([0.5, 0.1])
    if across:   # 7 cm + margin fits the 8 cm opening: TCP on the axis, low on the body
        assert np.linalg.norm(body[:2] - c) < 0.005
        assert abs(body[2] - parts.MUG_ACROSS_HEIGHT * geo.height) < 0.005
    else:        # 8.4 cm does not: on the wall opposite the handle, deep enough to reach the body
        assert abs(np.linalg.norm(body[:2] - c) - r) < 0.006 and (body[:2] - c) @ d < -0.9 * r
        assert abs(body[2] - parts.MUG_PINCH_HEIGHT * geo.height) < 0.005
    assert geo.parts["body"].evidence.startswith("across") == across


def test_a_bottle_body_and_bottom_are_held_across_on_the_axis():
    c = np.array([0.45, -0.05])
    pts = np.concatenate([cylinder_wall(c, 0.032, 0.0, 0.14, 1500), cylinder_wall(c, 0.022, 0.14, 0.16, 200),
                          cylinder_wall(c, 0.013, 0.16, 0.22, 400), disc(c, 0.013, 0.22, 60)])
    geo = parts.analyse(pts, "bottle")
    body, bottom = geo.parts["body"].point, geo.parts["bottom"].point
    assert np.linalg.norm(body[:2] - c) < 0.005 and 0.04 < body[2] < 0.12
    assert np.linalg.norm(bottom[:2] - c) < 0.005 and abs(bottom[2] - parts.BOTTOM_HEIGHT) < 1e-9
    assert parts.fits_across(geo)


def test_a_bottle_body_held_across_is_approached_from_the_robots_side_unless_asked_otherwise():
    from disco_core.reasoning.types import TYPE_APPROACH

    c = np.array([0.45, 0.15])
    pts = np.concatenate([cylinder_wall(c, 0.032, 0.0, 0.14, 1500), cylinder_wall(c, 0.022, 0.14, 0.16, 200),
                          cylinder_wall(c, 0.013, 0.16, 0.22, 400), disc(c, 0.013, 0.22, 60)])
    scene = SceneInput([SceneObject(0, pts, np.full((len(pts), 3), 0.8), "bottle", "red")])
    r = OfflineReasoner(use_embedder=False).reason("lift the bottle", scene)
    assert r.ok and r.part == "body"
    app = [k for k in r.keyframes if k.type == TYPE_APPROACH]
    assert len(app) == 1 and abs(app[0].direction[2]) < 1e-9            # horizontal
    assert np.asarray(app[0].direction[:2]) @ (c / np.linalg.norm(c)) > 0.99   # from the robot outwards
    top = OfflineReasoner(use_embedder=False).reason("grasp the bottle cap", scene)
    assert top.ok and not [k for k in top.keyframes if k.type == TYPE_APPROACH]   # the cap is on top
    asked = OfflineReasoner(use_embedder=False).reason("lift the bottle from the left", scene)
    dirs = [k.direction for k in asked.keyframes if k.type == TYPE_APPROACH]
    assert len(dirs) == 1 and dirs[0][1] < -0.9                           # the asked approach wins: from +y
