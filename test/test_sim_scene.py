"""The simulated cell: reproducible scenes, named parts, stable poses, D435-like RGB-D cameras."""
import re

import numpy as np
import pytest

from sim_bridge import PARTS, SceneSpec, make_scene
from sim_bridge.cameras import backproject


@pytest.fixture(scope="module")
def clutter():
    s = make_scene(11, SceneSpec(families=["mug", "bottle", "fork", "hammer"], num_objects=4))
    yield s
    s.close()


def test_same_seed_same_scene_and_different_seed_differs():
    a, b = make_scene(5, SceneSpec(num_objects=3)), make_scene(5, SceneSpec(num_objects=3))
    assert a.describe() == b.describe()
    for x, y in zip(a.objects, b.objects):
        np.testing.assert_allclose(x.pose, y.pose, atol=1e-9)
    c = make_scene(6, SceneSpec(num_objects=3))
    assert c.describe() != a.describe()


def test_every_object_geom_is_named_with_id_family_and_part(clutter):
    m = clutter.model
    seen = {o.id: set() for o in clutter.objects}
    for g in range(m.ngeom):
        name = m.geom(g).name
        if name.startswith("obj"):
            mt = re.fullmatch(r"obj(\d+):(\w+):(\w+):(\d+)", name)
            assert mt, name
            oid, fam, part = int(mt[1]), mt[2], mt[3]
            assert fam == clutter.objects[oid - 1].family and part in PARTS[fam]
            seen[oid].add(part)
    for o in clutter.objects:
        assert seen[o.id] == set(PARTS[o.family]), o.name
    assert len({o.color for o in clutter.objects}) == 4   # distinct colours within a scene


def test_the_simulator_builds_and_paints_from_the_one_vocabulary():
    import sim_bridge
    from disco_core import vocabulary as V
    from sim_bridge import objects

    assert sim_bridge.PARTS is V.FAMILY_PARTS and sim_bridge.PALETTE is V.PALETTE   # the same objects, no copies
    assert sim_bridge.FAMILIES is V.BENCHMARK_FAMILIES and sim_bridge.ALL_FAMILIES is V.ALL_FAMILIES
    assert objects.DISTRACTORS is V.DISTRACTOR_FAMILIES
    rng = np.random.default_rng(0)
    for fam in V.ALL_FAMILIES:
        obj = objects.make_object(fam, rng)
        assert {p.part for p in obj.prims} == set(V.FAMILY_PARTS[fam]), fam
        assert obj.rgb == V.PALETTE[obj.color], fam


def test_objects_rest_stably_on_the_table_without_overlap(clutter):
    before = {o.id: clutter.object_pose(o.id) for o in clutter.objects}
    clutter.step(250)   # 0.5 s more
    assert clutter.warnings() == []
    for o in clutter.objects:
        T = clutter.object_pose(o.id)
        assert np.linalg.norm(T[:3, 3] - before[o.id][:3, 3]) < 1e-3, o.name
        assert T[2, 2] > 0.999, o.name          # still upright
        assert abs(T[2, 3]) < 2e-3, o.name      # frame on the table top (z = 0)
    m, d = clutter.model, clutter.data
    for i in range(d.ncon):                    # no object-object contacts
        g1, g2 = d.contact.geom[i]
        assert not (clutter.geom_obj[g1] >= 0 and clutter.geom_obj[g2] >= 0)


def test_handle_yaw_varies_over_seeds():
    yaws = [np.arctan2(s.objects[0].pose[1, 0], s.objects[0].pose[0, 0])
            for s in (make_scene(k, SceneSpec(families=["mug"])) for k in range(8))]
    assert np.ptp(yaws) > 2.0


def test_scene_spec_validation_names_the_field():
    with pytest.raises(ValueError, match="num_objects"):
        make_scene(0, SceneSpec(num_objects=7))
    with pytest.raises(ValueError, match="families"):
        make_scene(0, SceneSpec(families=["teapot"]))
    with pytest.raises(ValueError, match="scene_spec"):
        SceneSpec.from_json('{"bogus": 1}')
    assert SceneSpec.from_json('{"families": ["mug"], "num_objects": 2}').num_objects == 2
    with pytest.raises(ValueError, match="scene_spec: neither JSON nor YAML"):
        SceneSpec.from_json("families: [mug")   # a ResetScene answer, not a failed service
    with pytest.raises(ValueError, match="families: must be a list"):
        SceneSpec.from_json('{"families": 3}')
    for region in ([0.4, 0.6], [0.6, 0.4, -0.1, 0.1], [0.4, "x", -0.1, 0.1], [0.4, float("nan"), 0, 0]):
        with pytest.raises(ValueError, match="region"):
            SceneSpec(region=region).validate()
    for t in (-1.0, 1e9, float("nan"), "0.3"):
        with pytest.raises(ValueError, match="settle_time"):
            SceneSpec(settle_time=t).validate()
    SceneSpec(region=[0.4, 0.6, -0.1, 0.1], settle_time=0).validate()


def test_camera_intrinsics_and_ground_truth(clutter):
    for cam in ("front", "left", "top"):
        f = clutter.render_rgbd(cam, noise=False)
        assert f.rgb.shape == (480, 640, 3) and f.rgb.dtype == np.uint8
        assert f.depth_mm.shape == (480, 640) and f.depth_mm.dtype == np.uint16
        fovy = 2 * np.degrees(np.arctan(240 / f.K[1, 1]))
        assert 41 < fovy < 44
        R = f.T_base_optical[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
        seg = clutter.render_segmentation(cam)
        for o in clutter.objects:   # every object is seen in every view
            assert (seg == o.id).sum() > 30, (cam, o.name)
    gt = clutter.ground_truth()
    for g, o in zip(gt, clutter.objects):
        assert set(g.part_points) == set(PARTS[o.family])
        for p, pts in g.part_points.items():
            assert pts.shape == (256, 3) and pts[:, 2].min() > -2e-3
            np.testing.assert_allclose(g.part_centroids[p], pts.mean(0))


def _top_face(clutter, pts, margin=0.01):
    """Points over the table top's interior (not its side faces)."""
    g = clutter.model.geom("table").id
    c, h = clutter.data.geom_xpos[g], clutter.model.geom_size[g]
    return (np.abs(pts[:, 0] - c[0]) < h[0] - margin) & (np.abs(pts[:, 1] - c[1]) < h[1] - margin)


def test_depth_back_projects_onto_the_table_plane_within_2mm(clutter):
    for cam in ("front", "left", "top"):
        gid = clutter.render_segmentation(cam, geoms=True)
        table = gid == clutter.model.geom("table").id
        exact = clutter.render_rgbd(cam, noise=False)
        p = backproject(np.where(table, exact.depth_mm, 0), exact.K, exact.T_base_optical)
        z = p[_top_face(clutter, p), 2]
        assert len(z) > 20000 and np.abs(z - clutter.table_height).max() < 2e-3, cam
        noisy = clutter.render_rgbd(cam, noise=True)
        pn = backproject(np.where(table, noisy.depth_mm, 0), noisy.K, noisy.T_base_optical)
        zn = pn[_top_face(clutter, pn), 2]
        assert abs(np.median(zn) - clutter.table_height) < 2e-3, cam
        assert np.percentile(np.abs(zn - clutter.table_height), 90) < 0.02, cam


def test_depth_noise_drops_edges_and_thin_parts_more_than_bodies():
    s = make_scene(2, SceneSpec(families=["mug"]))
    gid = s.render_segmentation("top", geoms=True)
    m = s.model
    part = np.array([""] + [m.geom(g).name.split(":")[2] if m.geom(g).name.startswith("obj") else ""
                            for g in range(m.ngeom)], dtype=object)[gid + 1]
    clean = s.render_rgbd("top", noise=False).depth_mm
    noisy = s.render_rgbd("top", noise=True).depth_mm
    on = clean > 0
    diff = np.abs(noisy.astype(float) - clean)[on & (noisy > 0)]
    assert 0.2 < np.median(diff) < 5.0                      # mm-level stereo noise
    hole = lambda mask: float(((noisy == 0) & mask).sum() / max(mask.sum(), 1))
    handle, table = hole(part == "handle"), hole(gid == m.geom("table").id)
    assert (part == "handle").sum() > 50
    assert handle > 0.3 and table < 0.05 and handle > 5 * table, (handle, table)


def test_clutter_of_four_always_places_without_overlap():
    from sim_bridge.scene import draw_objects

    for seed in range(40):
        objs = draw_objects(seed, SceneSpec(num_objects=4))
        pts = [np.concatenate(list(o.surface_points(64).values()))[:, :2] @ o.pose[:2, :2].T + o.pose[:2, 3]
               for o in objs]
        for i in range(4):
            for j in range(i + 1, 4):
                d = np.linalg.norm(pts[i][:, None] - pts[j][None], axis=2).min()
                assert d > 0.01, (seed, objs[i].name, objs[j].name, d)


def test_grasp_outlines_are_drawn_where_the_grasp_projects():
    from sim_bridge.render import render_grasps
    from sim_bridge.trial import GraspTrialRunner, top_grasp

    s = make_scene(8, SceneSpec(families=["bottle", "box"], num_objects=2))
    T, w = top_grasp(s.objects[0])
    plain = render_grasps(s, "top", [])
    drawn = render_grasps(s, "top", [(T, w)], colors=[(1.0, 0.0, 1.0, 1.0)])
    changed = np.any(plain != drawn, axis=2)
    assert changed.sum() > 50
    cam = s.cameras["top"]
    q = np.linalg.inv(s.camera_pose("top")) @ T[:, 3]
    u, v = cam.K[0, 0] * q[0] / q[2] + cam.K[0, 2], cam.K[1, 1] * q[1] / q[2] + cam.K[1, 2]
    vv, uu = np.nonzero(changed)
    assert np.hypot(uu.mean() - u, vv.mean() - v) < 40   # the outline sits on the grasp
    r = GraspTrialRunner.from_scene(s, target_id=1).run(T, w)
    assert r.success and not r.warnings


@pytest.mark.parametrize("seed", range(8))
def test_the_mug_base_reaches_the_outer_corners_of_its_wall(seed):
    """A finger closing across a mug at its base must meet the base disc: the wall is a ring of
    flat boxes, and a base of the wall's mean radius left the boxes' corners standing proud of it."""
    from sim_bridge.objects import make_object

    prims = make_object("mug", np.random.default_rng(seed)).prims
    base = next(p for p in prims if p.part == "bottom")
    corner = max(np.hypot(np.hypot(*p.pos[:2]) + p.size[0], p.size[1]) for p in prims if p.part == "body")
    assert base.size[0] >= corner - 1e-9, (base.size[0], corner)
