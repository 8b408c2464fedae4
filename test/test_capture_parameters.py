"""capture's numeric parameters carry rclpy ranges (issue #25): a value outside one is refused by
rclpy itself, at start-up (a params file or ``-p``: the node does not start, and says which
parameter) and by any later set (read-only, and out of range)."""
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


def test_capture_declares_its_ranges_on_the_node():
    """In-process: the descriptors rclpy enforces, and a set outside them refused."""
    import rclpy
    from rclpy.parameter import Parameter

    from disco_ros.nodes.capture import RANGES, CaptureNode

    ctx_args = ["--ros-args", "--params-file", str(ROOT / "config" / "capture.yaml"), "-p", "self_filter:=false"]
    from _cell_procs import allocate_domain_id

    rclpy.init(args=ctx_args, domain_id=allocate_domain_id())
    try:
        node = CaptureNode()
        try:
            d = node.describe_parameter("calibration_tolerance")
            assert d.read_only and (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) \
                == RANGES["calibration_tolerance"]
            assert node.describe_parameter("stride").integer_range[0].to_value == RANGES["stride"][1]
            r = node.set_parameters([Parameter("scene_reset_window", value=1e6)])[0]
            assert not r.successful and r.reason
            assert node.get_parameter("scene_reset_window").value == 5.0
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()
