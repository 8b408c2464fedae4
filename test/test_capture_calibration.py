"""capture trusts the cell's calibration, not /tf_static (issue #25): the calibration file agrees
with sim_bridge's cameras, a disagreeing /tf_static is refused by the transform buffer, a broken
file is refused naming the field, a reset stamped far ahead of the frames cannot hold them back,
and the numeric parameters carry ranges."""
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage

from disco_core.geometry import matrix_to_quat
from disco_core.perception.calibration import (CalibrationError, describe_changes, load_calibration,
                                               parse_calibration, pose_difference)
from disco_core.perception.sync import ACCEPTED, DROPPED_BEFORE_RESET, ApproximateSync

ROOT = Path(__file__).resolve().parents[1]
SIM_CALIBRATION = ROOT / "config" / "calibration" / "sim.yaml"


def _tf(parent, child, T):
    t = TransformStamped(child_frame_id=child)
    t.header.frame_id = parent
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = (float(v) for v in T[:3, 3])
    q = matrix_to_quat(T[:3, :3])
    (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w) = (float(v) for v in q)
    return TFMessage(transforms=[t])


def test_the_sim_calibration_file_is_sim_bridges_cameras():
    pytest.importorskip("mujoco")
    from sim_bridge import SceneSpec, make_scene

    cal = load_calibration(SIM_CALIBRATION)
    sc = make_scene(0, SceneSpec(families=["mug"]))
    try:
        assert {e.camera for e in cal.values()} == set(sc.cameras)
        for name, cfg in sc.cameras.items():
            e = cal[cfg.frame_id]
            assert e.camera == name and e.parent == "panda_link0"
            dt, dr = pose_difference(e.T, sc.camera_pose(name))
            assert dt < 1e-5 and dr < 1e-6, (name, dt, dr, "regenerate config/calibration/sim.yaml from sim_bridge")
    finally:
        sc.close()


def test_a_tf_static_that_disagrees_with_the_calibration_is_refused():
    from disco_ros.nodes.capture import TransformBuffer

    cal = load_calibration(SIM_CALIBRATION)
    front = cal["front_color_optical_frame"]
    buf = TransformBuffer(tol_m=0.005, tol_rad=0.01)
    buf.set_calibration(cal)
    assert np.allclose(buf.lookup("panda_link0", front.child), front.T)
    shifted = front.T.copy()
    shifted[:3, 3] += [0.0, 0.06, 0.0]                       # the probe's 6 cm spoof
    refused, malformed, disagree = buf.add(_tf("panda_link0", front.child, shifted), static=True)
    assert (refused, malformed) == ([], []) and len(disagree) == 1
    assert disagree[0][:2] == ("panda_link0", front.child) and "6.0 cm" in disagree[0][2]
    assert np.allclose(buf.lookup("panda_link0", front.child), front.T)
    # another parent for a calibrated frame is refused too; the calibrated value agrees silently
    assert buf.add(_tf("world", front.child, front.T), static=True)[2][0][2].startswith("parent 'world'")
    assert buf.add(_tf("panda_link0", front.child, front.T), static=True) == ([], [], [])
    # a /tf for a calibrated frame is refused as for any static frame
    assert buf.add(_tf("panda_link0", front.child, shifted))[0] == [front.child]
    # frames the calibration does not name still come from /tf_static
    other = np.eye(4)
    buf.add(_tf("panda_link0", "wrist_camera", other), static=True)
    assert np.allclose(buf.lookup("panda_link0", "wrist_camera"), other)


def test_a_broken_calibration_names_the_field(tmp_path):
    good = SIM_CALIBRATION.read_text()
    with pytest.raises(CalibrationError, match=r"cameras\.front\.translation"):
        import yaml

        d = yaml.safe_load(good)
        d["cameras"]["front"]["translation"] = [1.0, "x"]
        parse_calibration(d)
    with pytest.raises(CalibrationError, match=r"cameras\.left\.rotation: not a unit quaternion"):
        d = yaml.safe_load(good)
        d["cameras"]["left"]["rotation"] = [0.0, 0.0, 0.0, 0.5]
        parse_calibration(d)
    with pytest.raises(CalibrationError, match="missing.yaml"):
        load_calibration(tmp_path / "missing.yaml")


def test_describe_changes_says_which_camera_moved():
    import yaml

    old = load_calibration(SIM_CALIBRATION)
    d = yaml.safe_load(SIM_CALIBRATION.read_text())
    d["cameras"]["top"]["translation"][2] += 0.01
    lines = describe_changes(old, parse_calibration(d))
    assert lines == ["top_color_optical_frame: moved 10.0 mm, turned 0.000 deg"]


def test_a_reset_far_ahead_of_the_frames_cannot_hold_them_back():
    sync = ApproximateSync(["a"], max_reset_lead=5.0)
    assert sync.push("a", 10.0, "x") == ACCEPTED
    sync.reset(10.5)                                          # a real reset: the next frames are newer
    assert sync.push("a", 10.2, "old") == DROPPED_BEFORE_RESET
    assert sync.push("a", 10.6, "new") == ACCEPTED
    sync.reset(1e6)                                           # a spoof stamped far ahead
    assert sync.push("a", 11.0, "next") == ACCEPTED and sync.floors_dropped == 1
    assert "dropped" in sync.last_reset
    # without the check (today's behaviour) one such message left every frame refused
    stuck = ApproximateSync(["a"])
    stuck.reset(1e6)
    assert all(stuck.push("a", 11.0 + k, k) == DROPPED_BEFORE_RESET for k in range(3))


def test_every_numeric_capture_parameter_has_a_range_that_holds_its_default():
    from disco_ros.nodes.capture import PARAMETERS, RANGES

    numeric = {k for k, v in PARAMETERS.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    assert numeric == set(RANGES), (numeric ^ set(RANGES))
    for name, (lo, hi) in RANGES.items():
        assert lo <= PARAMETERS[name] <= hi, name
