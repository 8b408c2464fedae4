"""Perception on synthetic RGB-D views (analytic ray casting): geometry, calibration, fusion, sync."""
import numpy as np
import pytest

from disco_core.perception.camera import backproject, depth_at, pixel_to_base, project
from disco_core.perception.color import color_name
from disco_core.perception.fusion import PerceptionError, SceneParams, segment_scene
from disco_core.perception.pipeline import capture, make_views
from disco_core.perception.sync import ApproximateSync
from disco_core.perception.views import PaperFrame, triangulate
from perception_synth import SCENE, frames, render


@pytest.fixture(scope="module")
def synth():
    fr = frames(SCENE)
    res, views = capture(fr, SceneParams(voxel_size=0.004), stride=1)
    return fr, res, views


def test_backproject_project_round_trip():
    rgb, depth, K, T = render(SCENE, "front")
    pts, cols, pix = backproject(depth, K, T, rgb)
    px, z = project(pts, K, T)
    assert np.max(np.abs(px - pix)) < 1e-6
    # table pixels land on z = 0 within the 1 mm depth quantisation
    table = np.all(np.abs(cols - np.array([160, 128, 96]) / 255) < 1e-6, axis=1)
    assert table.sum() > 1000
    assert np.max(np.abs(pts[table, 2])) < 0.002


def test_pixel_plus_depth_hits_the_cylinder_surface():
    rgb, depth, K, T = render(SCENE, "front")
    cx, cy, r, h, _ = SCENE[0]
    col, row = project(np.array([[cx + r, cy, 0.1]]), K, T)[0][0]  # a point on the side facing the camera
    d = depth_at(depth, col, row, window=0)
    p = pixel_to_base(round(col), round(row), d, K, T)
    assert abs(np.hypot(p[0] - cx, p[1] - cy) - r) < 0.002
    with pytest.raises(ValueError, match="K"):
        pixel_to_base(0, 0, 1.0, np.zeros((3, 3)), T)


def test_normalised_view_round_trip_within_voxel(synth):
    _, res, views = synth
    vox = 0.004
    rng = np.random.default_rng(0)
    # object points (visible from several cameras) -> each view's normalised coordinates -> back
    for o in res.objects:
        for p in o.points[rng.choice(len(o.points), 20, replace=False)]:
            uvs = {n: v.point_to_norm(p[None])[0][0] for n, v in views.items()}
            for n, uv in uvs.items():
                assert views[n].in_view(uv), (n, uv)
                # normalised + the depth along that ray -> the same point
                _, z = views[n].point_to_norm(p[None])
                back = views[n].norm_to_point(uv, float(z[0]))
                assert np.linalg.norm(back - p) < 1e-6
            q, rms = triangulate([views[n] for n in uvs], list(uvs.values()))
            assert np.linalg.norm(q - p) < vox and rms < 1e-6
    # the bottom-left / top-right convention of the ROI
    v = views["front"]
    x0, y0, w, h = v.roi
    assert np.allclose(v.norm_to_pixel([0, 0]), [x0, y0 + h]) and np.allclose(v.norm_to_pixel([1, 1]), [x0 + w, y0])


def test_front_view_mark_plus_depth_image_is_the_visible_surface(synth):
    _, res, views = synth
    cx, cy, r, h, _ = SCENE[0]
    v = views["front"]
    target = np.array([cx + r, cy, 0.1])  # side facing the front camera
    uv = v.point_to_norm(target[None])[0][0]
    p = v.norm_to_point(uv)  # depth read from the aligned depth image
    assert np.linalg.norm(p - target) < 0.004


def test_paper_frame_axes_and_round_trip(synth):
    _, _, views = synth
    box = (np.array([0.3, -0.3, 0.0]), np.array([0.8, 0.3, 0.3]))
    f = PaperFrame.from_front_view(views["front"], *box)
    # front camera looks at the robot from +x: image right is base +y, "out of the image" is base +x
    assert np.allclose(f.axes, [[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    q = np.random.default_rng(1).uniform(0, 1, (50, 3))
    assert np.allclose(f.to_norm(f.from_norm(q)), q)
    assert np.allclose(f.from_norm([0, 0, 0]), [0.3, -0.3, 0.0])  # bottom-left-back corner
    assert np.allclose(f.view_coords(f.from_norm([0.75, 0.5, 0.2]), "left"), [0.2, 0.5])


def test_segmentation_finds_both_cylinders(synth):
    _, res, _ = synth
    assert abs(res.table_height) < 0.002
    assert len(res.objects) == 2
    cols = sorted(o.color for o in res.objects)
    assert cols == ["blue", "red"]
    for o in res.objects:
        truth = min(SCENE, key=lambda c: np.hypot(c[0] - o.centroid[0], c[1] - o.centroid[1]))
        assert np.hypot(truth[0] - o.centroid[0], truth[1] - o.centroid[1]) < truth[2]
        assert abs(o.points[:, 2].max() - truth[3]) < 0.01


def test_bad_clouds_get_error_codes():
    with pytest.raises(PerceptionError) as e:
        segment_scene(np.full((1000, 3), np.nan), np.zeros((1000, 3)))
    assert e.value.code == "NAN_IN_INPUT"
    with pytest.raises(PerceptionError) as e:
        segment_scene(np.zeros((0, 3)), np.zeros((0, 3)))
    assert e.value.code == "EMPTY_CLOUD"
    with pytest.raises(PerceptionError) as e:  # everything outside the workspace box
        segment_scene(np.random.default_rng(0).uniform(5, 6, (500, 3)), np.zeros((500, 3)))
    assert e.value.code == "EMPTY_CLOUD"


def test_colour_names_of_the_palette_under_shading():
    rng = np.random.default_rng(0)
    palette = {"red": (0.8, 0.1, 0.1), "green": (0.1, 0.6, 0.15), "blue": (0.1, 0.25, 0.85),
               "yellow": (0.95, 0.85, 0.1), "white": (0.92, 0.92, 0.9), "black": (0.07, 0.07, 0.07),
               "orange": (0.95, 0.45, 0.05), "purple": (0.5, 0.15, 0.65)}
    for name, rgb in palette.items():
        shade = rng.uniform(0.35, 1.0, (400, 1))
        assert color_name(np.clip(np.asarray(rgb) * shade, 0, 1))[0] == name


def test_approximate_sync():
    s = ApproximateSync(["front/color", "front/depth", "top/color"], slop=0.02)
    assert s.latest() is None and s.missing() == ["front/color", "front/depth", "top/color"]
    for t in (0.0, 0.033, 0.066):
        s.push("front/color", t, f"c{t}")
        s.push("front/depth", t + 0.001, f"d{t}")
    s.push("top/color", 0.04, "t0.04")
    m = s.latest()
    assert m is not None and m.items["front/color"] == "c0.033" and m.spread <= 0.02
    s.push("top/color", 0.2, "t0.2")  # newest top frame has no partner within slop -> older set
    assert s.latest().items["top/color"] == "t0.04"
    s2 = ApproximateSync(["a", "b"], slop=0.01)
    s2.push("a", 1.0, 1)
    s2.push("b", 1.5, 2)
    assert s2.latest() is None
    with pytest.raises(KeyError):
        s2.push("c", 0, 0)


def test_views_roi_is_inside_the_image():
    fr = frames(SCENE)
    for v in make_views(fr).values():
        x0, y0, w, h = v.roi
        assert 0 <= x0 and 0 <= y0 and x0 + w <= v.width and y0 + h <= v.height and w > 10 and h > 10
