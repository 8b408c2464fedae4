"""SROS2 / DDS-Security for the cell: enclave names, the ROS_SECURITY_* environment, the keystore.

The ROS 2 way (docs/security.md): a keystore directory of enclaves, one per node process, each
with its own certificate (authentication), signed governance and permissions files (access
control) and, by the governance, encrypted traffic. rcl enables it from the environment:

- ``ROS_SECURITY_KEYSTORE=DIR``        the keystore (``disco security create-keystore DIR``);
- ``ROS_SECURITY_ENABLE=true``         turn DDS-Security on;
- ``ROS_SECURITY_STRATEGY=Enforce``    refuse to start a node whose enclave is missing (anything
                                       else is rcl's ``Permissive``: run such a node unprotected).

Each node picks its enclave with ``--ros-args --enclave /disco/<node>``; the launchers pass it
(:func:`enclave_arguments`) when security is enabled.

This module is light on purpose (``disco_ros.cell`` imports it): the keystore writer is in
:mod:`disco_ros.security.keystore`, the check for the Fast DDS security plugins in
:mod:`disco_ros.security.probe`. No module here verifies the signed files: Fast DDS does, with
OpenSSL, and the tests do the same with the ``openssl`` CLI.
"""
from __future__ import annotations

import os
import re
from typing import Mapping

# Every enclave of the cell lives under this namespace: a node /capture has enclave /disco/capture.
ENCLAVE_ROOT = "/disco"

# rcl's rule for enclave names is its namespace rule: absolute, tokens of [A-Za-z0-9_] that don't
# start with a digit, no trailing or double slash.
_ENCLAVE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")


def enclave_for(node) -> str:
    """The enclave of a cell node (a :class:`disco_ros.cell.NodeSpec`): ``/disco`` + its fully
    qualified name, so ``capture`` -> ``/disco/capture`` and ``/left/capture`` ->
    ``/disco/left/capture``."""
    return ENCLAVE_ROOT + node.fqn


def check_enclave_name(name: str) -> str:
    """``name`` if it is a valid enclave (``/a/b``), else ``ValueError`` saying why."""
    if not isinstance(name, str) or not _ENCLAVE.match(name):
        raise ValueError(f"{name!r} is not a valid enclave name: an absolute path such as "
                         f"/disco/operator, each part letters, digits and '_', not starting "
                         f"with a digit")
    return name


def security_requested(env: Mapping[str, str] | None = None) -> bool:
    """True when ``ROS_SECURITY_ENABLE`` is exactly ``true`` (rcl compares it so)."""
    env = os.environ if env is None else env
    return env.get("ROS_SECURITY_ENABLE") == "true"


def security_enabled(env: Mapping[str, str] | None = None) -> bool:
    """True when security is requested and ``ROS_SECURITY_KEYSTORE`` names a keystore: the
    nodes then need their enclaves."""
    env = os.environ if env is None else env
    return security_requested(env) and bool(env.get("ROS_SECURITY_KEYSTORE"))


def enforcing(env: Mapping[str, str] | None = None) -> bool:
    """True for ``ROS_SECURITY_STRATEGY=Enforce`` (rcl's only other strategy is Permissive)."""
    env = os.environ if env is None else env
    return env.get("ROS_SECURITY_STRATEGY") == "Enforce"


def enclave_arguments(node, env: Mapping[str, str] | None = None) -> list[str]:
    """``["--enclave", "/disco/<node>"]`` when security is enabled in ``env`` (default: this
    process's environment), else ``[]``; ROS arguments, so they go after ``--ros-args``."""
    return ["--enclave", enclave_for(node)] if security_enabled(env) else []
