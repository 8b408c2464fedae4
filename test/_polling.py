"""Polling helper for tests that wait on another process or the ROS graph."""
from __future__ import annotations

import time


def wait_until(pred, timeout: float = 10.0, step: float = 0.02) -> bool:
    """True as soon as pred() is truthy, else pred()'s truth after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step)
    return bool(pred())
