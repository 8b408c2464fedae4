"""`disco bench transport` and the cell's Fast DDS profile (no timing assertions)."""
from __future__ import annotations

import json
import math
import os
import random
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from disco_ros.runtime import fastdds

REPO = Path(__file__).resolve().parents[1]
NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


# ------------------------------------------------------------------------------------------------
# apply_profile


def test_profile_path_is_the_config_file():
    assert fastdds.PROFILE_PATH == REPO / "config" / "fastdds_profile.xml"
    assert fastdds.PROFILE_PATH.is_file()


def test_apply_profile_sets_ours_by_default():
    env = {"PATH": "/bin"}
    fastdds.apply_profile(env)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(fastdds.PROFILE_PATH)
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(fastdds.PROFILE_PATH)
    assert env["SKIP_DEFAULT_XML_FILE"] == "1"
    assert env[fastdds.APPLIED_ENV] == str(fastdds.PROFILE_PATH)
    # ROS QoS from code must keep winning: the XML never takes over writer / reader QoS
    assert "RMW_FASTRTPS_USE_QOS_FROM_XML" not in env
    assert env["PATH"] == "/bin"
    again = dict(env)
    fastdds.apply_profile(again)  # idempotent, e.g. a child of the launcher
    assert again == env


@pytest.mark.parametrize("var", ["FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"])
def test_apply_profile_leaves_a_users_profile_alone(var):
    env = {var: "/home/me/my_profile.xml"}
    fastdds.apply_profile(env)
    assert env == {var: "/home/me/my_profile.xml"}
    env = {var: "/home/me/my_profile.xml", "DISCO_FASTDDS_PROFILE": "default"}
    fastdds.apply_profile(env)
    assert env == {var: "/home/me/my_profile.xml", "DISCO_FASTDDS_PROFILE": "default"}


def test_apply_profile_opt_out_and_other_file(tmp_path):
    env = {"DISCO_FASTDDS_PROFILE": "default"}
    fastdds.apply_profile(env)
    assert env == {"DISCO_FASTDDS_PROFILE": "default"}

    # a child that inherited our profile from the launcher but asks for the defaults
    env = {}
    fastdds.apply_profile(env)
    env["DISCO_FASTDDS_PROFILE"] = "default"
    fastdds.apply_profile(env)
    assert env == {"DISCO_FASTDDS_PROFILE": "default"}

    other = tmp_path / "mine.xml"
    other.write_text("<dds/>")
    env = {"DISCO_FASTDDS_PROFILE": str(other)}
    fastdds.apply_profile(env)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(other)
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(other)
    # ... and an inherited one of ours is replaced by the explicit choice
    env = {}
    fastdds.apply_profile(env)
    env["DISCO_FASTDDS_PROFILE"] = str(other)
    fastdds.apply_profile(env)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(other)


def test_apply_profile_defaults_to_os_environ(monkeypatch):
    for v in (*fastdds.PROFILE_VARS, fastdds.APPLIED_ENV, fastdds.PROFILE_ENV):
        monkeypatch.delenv(v, raising=False)
    fastdds.apply_profile()
    assert os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(fastdds.PROFILE_PATH)


# ------------------------------------------------------------------------------------------------
# the XML


def test_profile_xml_parses_and_keeps_udp():
    root = ET.parse(fastdds.PROFILE_PATH).getroot()
    types = [t.text for t in root.iter(f"{NS}type")]
    assert "SHM" in types and "UDPv4" in types  # UDP must stay: other hosts
    part = root.find(f"{NS}profiles/{NS}participant")
    assert part.get("is_default_profile") == "true"
    used = [t.text for t in part.iter(f"{NS}transport_id")]
    declared = [t.text for t in root.iter(f"{NS}transport_descriptor")
                for t in t.iter(f"{NS}transport_id")]
    assert sorted(used) == sorted(declared)
    # reliability / durability / depth come from code: the XML must not set them
    for tag in ("reliability", "durability", "history"):
        assert root.find(f".//{NS}{tag}") is None, tag


_CHILD = r"""
import re, sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

rclpy.init()
node = rclpy.create_node("_disco_profile_check")
got = []
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
node.create_subscription(String, "/_disco_profile_check", lambda m: got.append(m.data), qos)
pub = node.create_publisher(String, "/_disco_profile_check", qos)
deadline = time.monotonic() + 20
while not got and time.monotonic() < deadline:
    pub.publish(String(data="hello"))
    rclpy.spin_once(node, timeout_sec=0.1)
# the participant's shared-memory segment, mapped by this process: its size shows the profile
sizes = []
for line in open("/proc/self/maps"):
    m = re.match(r"([0-9a-f]+)-([0-9a-f]+) .* /dev/shm/fastrtps_[0-9a-f]+$", line.strip())
    if m:
        sizes.append(int(m.group(2), 16) - int(m.group(1), 16))
print("RESULT", bool(got), max(sizes, default=0), flush=True)
node.destroy_node()
rclpy.try_shutdown()
"""


def _child_env(profile: str | None) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in (*fastdds.PROFILE_VARS, fastdds.APPLIED_ENV, fastdds.PROFILE_ENV)}
    env["ROS_DOMAIN_ID"] = str(random.randint(100, 200))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if profile:
        env["DISCO_FASTDDS_PROFILE"] = profile
    fastdds.apply_profile(env)
    return env


def _run_child(env: dict) -> tuple[bool, int, str]:
    p = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True,
                       timeout=90, cwd=REPO)
    out = p.stdout + p.stderr
    line = next((ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")), None)
    assert p.returncode == 0 and line, out
    _, ok, size = line.split()
    return ok == "True", int(size), out


def test_fastdds_accepts_the_profile():
    ok, shm_size, out = _run_child(_child_env(None))
    # Fast DDS reports XML problems as "[XMLPARSER Error]" on the console and carries on with its
    # defaults, so a broken profile would otherwise go unnoticed
    assert "XMLPARSER" not in out and "Error]" not in out, out
    assert ok, out
    segment = int(ET.parse(fastdds.PROFILE_PATH).getroot().find(f".//{NS}segment_size").text)
    assert shm_size >= segment, (shm_size, segment)  # our SHM segment, not the 512 KiB default


def test_a_broken_profile_is_reported_on_the_console(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text(fastdds.PROFILE_PATH.read_text().replace("segment_size>", "segment_sise>"))
    _ok, _size, out = _run_child(_child_env(str(bad)))
    assert "XMLPARSER" in out  # what the check above relies on


# ------------------------------------------------------------------------------------------------
# the bench


def test_bench_transport_json_has_every_row_for_both_profiles():
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}  # the bench picks one
    p = subprocess.run([sys.executable, "-m", "disco_ros", "bench", "transport", "--json",
                        "--count", "3", "--warmup", "1", "--calls", "5"],
                       env=env, capture_output=True, text=True, timeout=240, cwd=REPO)
    assert p.returncode == 0, p.stdout + p.stderr
    r = json.loads(p.stdout)
    assert 100 <= r["ros_domain_id"] <= 200 and r["discovery_range"] == "LOCALHOST"
    assert set(r["profiles"]) == {"default", "ours"}
    assert r["profiles"]["default"]["profile_file"] == "Fast DDS defaults"
    assert r["profiles"]["ours"]["profile_file"] == str(fastdds.PROFILE_PATH)
    rows = ("pointcloud2", "depth_image", "color_image", "service_call")
    for name in ("default", "ours"):
        prof = r["profiles"][name]
        assert not [ln for ln in prof["stderr"] if "Error]" in ln], prof["stderr"]
        for row in rows:
            for key in ("median_ms", "p90_ms"):
                v = prof[row][key]
                assert math.isfinite(v) and v > 0, (name, row, key, v)
    for row in rows:
        x = r["rows"][row]
        assert math.isfinite(x["ratio_median"]) and x["ratio_median"] > 0
        for name in ("default", "ours"):
            assert x[name]["median_ms"] > 0 and x[name]["p90_ms"] > 0
    assert r["profiles"]["ours"]["pointcloud2"]["bytes"] > 1_000_000
