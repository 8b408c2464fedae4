"""capture's numeric parameters carry rclpy ranges (issue #25): a value outside one is refused by
rclpy itself, at start-up (a params file or ``-p``: the node does not start, and says which
parameter) and by any later set (read-only, and out of range). In-process, the node's explicit
acts: ~/reload_calibration says what changed and keeps the old calibration on a broken file; a
scene reset stamped beyond scene_reset_window is ignored."""
from __future__ import annotations

import subprocess
import sys

import pytest

from _cell_procs import ROOT, Cell


@pytest.mark.slow
def test_an_out_of_range_parameter_stops_capture_at_start_naming_it(tmp_path):
    cmd = [sys.executable, "-c", "import sys; from disco_ros.nodes.capture import main; sys.exit(main())",
           "--ros-args", "--params-file", "config/capture.yaml", "-p", "calibration_tolerance:=0.5",
           "-p", "self_filter:=false"]
    p = subprocess.run(cmd, cwd=ROOT, env=Cell(tmp_path).env, capture_output=True, text=True, timeout=240)
    out = p.stdout + p.stderr
    assert p.returncode != 0 and "calibration_tolerance" in out, out[-3000:]
    assert "capture ready" not in out


@pytest.fixture(scope="module")
def capture_node(tmp_path_factory):
    """An in-process CaptureNode (no self-filter: no URDF build) on a calibration file of its own."""
    import shutil

    import rclpy

    from _cell_procs import allocate_domain_id
    from disco_ros.nodes.capture import CaptureNode

    cal = tmp_path_factory.mktemp("cal") / "cell.yaml"
    shutil.copy(ROOT / "config" / "calibration" / "sim.yaml", cal)
    rclpy.init(args=["--ros-args", "--params-file", str(ROOT / "config" / "capture.yaml"), "-p", "self_filter:=false",
                     "-p", f"calibration_file:={cal}"], domain_id=allocate_domain_id())
    node = CaptureNode()
    try:
        yield node, cal
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_capture_declares_its_ranges_on_the_node(capture_node):
    """The descriptors rclpy enforces, and a set outside them refused."""
    from rclpy.parameter import Parameter

    from disco_ros.nodes.capture import RANGES

    node, _ = capture_node
    d = node.describe_parameter("calibration_tolerance")
    assert d.read_only and (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) \
        == RANGES["calibration_tolerance"]
    assert node.describe_parameter("stride").integer_range[0].to_value == RANGES["stride"][1]
    r = node.set_parameters([Parameter("scene_reset_window", value=1e6)])[0]
    assert not r.successful and r.reason
    assert node.get_parameter("scene_reset_window").value == 5.0


def test_reload_calibration_says_what_changed_and_keeps_the_old_on_a_broken_file(capture_node):
    import yaml
    from std_srvs.srv import Trigger

    node, cal = capture_node
    frame = "top_color_optical_frame"
    before = node.tf.lookup("panda_link0", frame).copy()
    d = yaml.safe_load(cal.read_text())
    d["cameras"]["top"]["translation"][2] += 0.01
    cal.write_text(yaml.safe_dump(d))
    r = node.on_reload_calibration(Trigger.Request(), Trigger.Response())
    assert r.success and f"{frame}: moved 10.0 mm" in r.message, r.message
    assert abs(node.tf.lookup("panda_link0", frame)[2, 3] - before[2, 3] - 0.01) < 1e-9
    cal.write_text("cameras: {top: {parent: panda_link0}}")
    r = node.on_reload_calibration(Trigger.Request(), Trigger.Response())
    assert not r.success and "old one is kept" in r.message and "cameras.top" in r.message, r.message
    assert abs(node.tf.lookup("panda_link0", frame)[2, 3] - before[2, 3] - 0.01) < 1e-9


def test_a_reset_stamped_beyond_the_window_is_ignored(capture_node):
    import math

    from disco_ros import convert

    node, _ = capture_node
    now_ns = node.get_clock().now().nanoseconds
    node._on_scene_reset(convert.make_header("", now_ns + 1000 * 1_000_000_000))
    assert node.sync.floor == -math.inf
    node._on_scene_reset(convert.make_header("", now_ns))       # a real one, stamped now, is taken
    assert abs(node.sync.floor - now_ns * 1e-9) < 1e-6
