"""The cell's Fast DDS profile (config/fastdds_profile.xml) and the environment that loads it.

Fast DDS reads its XML profile once, when the process creates its first DomainParticipant
(``rclpy.init()`` / the first node), from the file named by ``FASTRTPS_DEFAULT_PROFILES_FILE``
(Fast DDS 2.x, what Jazzy ships) or ``FASTDDS_DEFAULT_PROFILES_FILE`` (Fast DDS 3.x, set too so
the same environment keeps working on newer ROS distributions). :func:`apply_profile` must
therefore run before ``rclpy.init()``; children started with a copy of ``os.environ`` inherit it.

Choosing the profile (``DISCO_FASTDDS_PROFILE``):

- unset or empty: our profile, unless the user already set ``FASTRTPS_DEFAULT_PROFILES_FILE`` /
  ``FASTDDS_DEFAULT_PROFILES_FILE`` themselves (their own profile wins and nothing is touched);
- ``default``: plain Fast DDS / rmw_fastrtps defaults (a profile set earlier by
  :func:`apply_profile`, e.g. inherited from the launcher, is removed again);
- a path: that XML file instead of ours.

Only the standard library is imported here: this module is loaded by every node process and by
the CLI before anything heavy.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

PROFILE_FILE = "fastdds_profile.xml"
PROFILE_ENV = "DISCO_FASTDDS_PROFILE"
# Remembers which file apply_profile() put in the variables below, so that a later call (in a
# child process that inherited them) can tell our setting from the user's own.
APPLIED_ENV = "DISCO_FASTDDS_PROFILE_APPLIED"
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
# Fast DDS 2.x also loads ./DEFAULT_FASTRTPS_PROFILES.xml from the working directory unless this
# is set; we set it with our profile so a stray file in a node's cwd cannot change its transport.
SKIP_CWD_VAR = "SKIP_DEFAULT_XML_FILE"


def _candidates() -> list[Path]:
    here = Path(__file__).resolve()
    out = [here.parents[2] / "config" / PROFILE_FILE]  # source tree: <repo>/disco_ros/runtime/
    # installed (setup.py data_files): <prefix>/share/disco_ros/config/
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix, *os.environ.get(
            "AMENT_PREFIX_PATH", "").split(os.pathsep))):
        if prefix:
            out.append(Path(prefix) / "share" / "disco_ros" / "config" / PROFILE_FILE)
    try:  # an ament index lookup without importing ament_index_python at module import time
        from ament_index_python.packages import get_package_share_directory

        out.append(Path(get_package_share_directory("disco_ros")) / "config" / PROFILE_FILE)
    except Exception:  # noqa: BLE001 - not installed / no ament index: fine
        pass
    return out


def find_profile() -> Path:
    """config/fastdds_profile.xml in the source tree, else under share/disco_ros/config."""
    source = Path(__file__).resolve().parents[2] / "config" / PROFILE_FILE
    if source.is_file():
        return source
    cands = _candidates()
    for c in cands:
        if c.is_file():
            return c
    return cands[0]


PROFILE_PATH: Path = find_profile()


def apply_profile(env: "os._Environ | dict" = os.environ) -> None:
    """Set the Fast DDS variables in ``env`` (default: this process) for the chosen profile.

    Sets ``FASTRTPS_DEFAULT_PROFILES_FILE`` and ``FASTDDS_DEFAULT_PROFILES_FILE`` to the profile,
    ``SKIP_DEFAULT_XML_FILE=1`` and the marker ``DISCO_FASTDDS_PROFILE_APPLIED``. It does not set
    ``RMW_FASTRTPS_USE_QOS_FROM_XML``: our profile only configures the participant (transports),
    which rmw_fastrtps always takes from the XML default participant profile, and the writer /
    reader settings that variable would hand over to the XML (publish mode, history memory
    policy) are already rmw_fastrtps' best ones (SYNCHRONOUS, PREALLOCATED_WITH_REALLOC).
    Reliability, durability, history and depth always come from the QoS in code.
    """
    choice = (env.get(PROFILE_ENV) or "").strip()
    applied = env.get(APPLIED_ENV)
    ours = applied is not None and all(env.get(v) in (None, applied) for v in PROFILE_VARS)
    user_set = any(env.get(v) for v in PROFILE_VARS) and not ours
    if user_set:  # the user's own profile wins
        return
    if choice.lower() == "default":
        for v in (*PROFILE_VARS, APPLIED_ENV, SKIP_CWD_VAR):
            if v in env and (v != SKIP_CWD_VAR or applied is not None):
                del env[v]
        return
    path = str(Path(choice).expanduser().resolve()) if choice else str(PROFILE_PATH)
    for v in PROFILE_VARS:
        env[v] = path
    env[APPLIED_ENV] = path
    env[SKIP_CWD_VAR] = "1"


def active_profile(env: "os._Environ | dict" = os.environ) -> str | None:
    """The XML file Fast DDS will load in a process started with ``env`` (None: defaults)."""
    return env.get(PROFILE_VARS[0]) or env.get(PROFILE_VARS[1]) or None
