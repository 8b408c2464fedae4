"""Perception on the simulated cell: depth back-projection accuracy, calibration round trip, capture."""
import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from disco_core.perception.camera import pixel_to_base  # noqa: E402
from disco_core.perception.fusion import SceneParams  # noqa: E402
from disco_core.perception.pipeline import Frame, capture  # noqa: E402
from disco_core.perception.views import triangulate  # noqa: E402
from disco_core.reasoning.categories import recognise  # noqa: E402
from sim_bridge import SceneSpec, make_scene  # noqa: E402

SEED = 424242


@pytest.fixture(scope="module")
def sim():
    sc = make_scene(SEED, SceneSpec(families=["mug", "bottle", "hammer"], num_objects=3))
    clean = {c: sc.render_rgbd(c, noise=False) for c in ("front", "left", "top")}
    noisy = {c: sc.render_rgbd(c, noise=True) for c in ("front", "left", "top")}
    seg = {c: sc.render_segmentation(c) for c in ("front",)}
    gt = sc.ground_truth()
    yield sc, clean, noisy, seg, gt
    sc.close()


def test_pixel_plus_depth_within_2mm_of_the_rendered_surface(sim):
    """Back-projected object and table pixels vs. MuJoCo's exact ray cast through the same pixel."""
    sc, clean, _, seg, _ = sim
    f = clean["front"]
    rng = np.random.default_rng(0)
    obj = np.argwhere((seg["front"] >= 0) & (f.depth_mm > 0))
    table = np.argwhere((seg["front"] < 0) & (f.depth_mm > 0))
    pix = np.concatenate([obj[rng.choice(len(obj), 150, replace=False)],
                          table[rng.choice(len(table), 50, replace=False)]])
    errs = []
    geomid = np.zeros(1, np.int32)
    for r, c in pix:
        p = pixel_to_base(c, r, f.depth_mm[r, c] / 1000.0, f.K, f.T_base_optical)
        o = f.T_base_optical[:3, 3]
        d = (p - o) / np.linalg.norm(p - o)
        dist = mujoco.mj_ray(sc.model, sc.data, o, d, None, 1, -1, geomid)
        if dist < 0:
            continue
        errs.append(np.linalg.norm(o + dist * d - p))
    errs = np.array(errs)
    assert len(errs) > 150
    assert np.percentile(errs, 95) < 0.002, np.percentile(errs, [50, 95, 100])


def test_calibration_round_trip_on_sim(sim):
    """Object surface points -> each view's normalised coords -> back (depth image / triangulation)."""
    _, clean, _, _, gt = sim
    frames = [Frame(c, f.rgb, f.depth_mm, f.K, f.T_base_optical) for c, f in clean.items()]
    params = SceneParams()
    res, views = capture(frames, params, stride=2)
    vox = params.voxel_size
    rng = np.random.default_rng(1)
    for g in gt:
        for part, pts in g.part_points.items():
            p = pts[rng.integers(len(pts))]
            uvs = {n: v.point_to_norm(p[None])[0][0] for n, v in views.items()}
            q, rms = triangulate([views[n] for n in uvs], list(uvs.values()))
            assert np.linalg.norm(q - p) < vox, (g.family, part)
    # a visible point (a front-camera pixel on an object): its normalised mark + the aligned depth
    # image give it back within the voxel size
    from disco_core.perception.camera import backproject

    f = clean["front"]
    pts, _, pix = backproject(f.depth_mm, f.K, f.T_base_optical)
    on_obj = np.flatnonzero(pts[:, 2] > 0.02)
    errs = []
    for i in rng.choice(on_obj, 100, replace=False):
        uv, _ = views["front"].point_to_norm(pts[i][None])
        errs.append(np.linalg.norm(views["front"].norm_to_point(uv[0]) - pts[i]))
    assert np.percentile(errs, 90) < vox, np.percentile(errs, [50, 90, 100])


def test_capture_on_noisy_sim_finds_each_object_with_colour_and_category(sim):
    _, _, noisy, _, gt = sim
    frames = [Frame(c, f.rgb, f.depth_mm, f.K, f.T_base_optical) for c, f in noisy.items()]
    res, views = capture(frames)
    assert abs(res.table_height) < 0.004
    assert len(res.objects) == len(gt)
    for g in gt:
        c = g.T_base_obj[:3, 3]
        o = min(res.objects, key=lambda o: np.linalg.norm(o.centroid[:2] - c[:2]))
        assert np.linalg.norm(o.centroid[:2] - c[:2]) < 0.08
        assert o.color == g.color
        assert recognise(o.points, res.table_height)[0] == g.family


def test_scene_cloud_holds_the_objects_and_no_table_noise(sim):
    """The executor avoids every scene-cloud point, so depth noise a few mm above the table must
    not be in it (it blocked every low grasp: fingertips go within ~1 cm of the table), while
    every object point stays."""
    sc, _, noisy, _, gt = sim
    frames = [Frame(c, f.rgb, f.depth_mm, f.K, f.T_base_optical) for c, f in noisy.items()]
    res, _ = capture(frames)
    obj_pts = np.concatenate([o.points for o in res.objects])
    assert len(res.points) >= len(obj_pts)
    assert np.all(np.isin(obj_pts.view([("", obj_pts.dtype)] * 3), res.points.view([("", res.points.dtype)] * 3)))
    # every point is on (or within 2 cm of) a real object's footprint
    footprint = {o.id: o.radius for o in sc.objects}
    true_xy = np.array([g.T_base_obj[:2, 3] for g in gt])
    radius = np.array([footprint[g.id] for g in gt]) + 0.02
    d = np.linalg.norm(res.points[:, None, :2] - true_xy[None], axis=2) - radius[None]
    assert np.all(d.min(axis=1) <= 0), f"{int((d.min(axis=1) > 0).sum())} scene points far from every object"
