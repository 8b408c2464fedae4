"""What the console page shows, as one versioned JSON-able state.

Each change bumps ``version`` and wakes the browsers' event streams; a stream sends the latest
state only (a slow browser skips versions, it never gets a backlog). Pure Python: the node feeds
it from the action's feedback and result, /disco/status, the ROS graph and the cameras.

    s = ConsoleState(error_name=lambda code: "NO_SUCH_OBJECT")
    gid = s.goal_started("hand me the mug", execute=True)
    s.goal_feedback(gid, "sample", "32 samples", 0.4)
    s.goal_finished(gid, success=False, code=20, message="no mug")
    s.snapshot()["goal"]["stages"]   # {'capture': 'done', 'reason': 'done', 'sample': 'failed', ...}
"""
from __future__ import annotations

import collections
import threading
import time

STAGES = ("capture", "reason", "sample", "select", "execute")
RUNNING_STATES = frozenset(STAGES)


def stage_marks(current: str, execute: bool, outcome: str | None = None) -> dict:
    """Per-stage progress: stages before `current` 'done', `current` 'running' (or 'failed' /
    'done' once the goal ended with `outcome` 'failed' / 'done'), later ones 'pending' ('skipped'
    for execute in a plan-only goal)."""
    marks = {}
    k = STAGES.index(current) if current in STAGES else -1
    for i, name in enumerate(STAGES):
        if name == "execute" and not execute:
            marks[name] = "skipped"
        elif outcome == "done":
            marks[name] = "done"
        elif i < k:
            marks[name] = "done"
        elif i == k:
            marks[name] = outcome or "running"
        else:
            marks[name] = "pending"
    return marks


class ConsoleState:
    def __init__(self, error_name=str, history_size: int = 10, clock=time.time):
        self.error_name = error_name
        self.clock = clock
        self._cv = threading.Condition()
        self.version = 0
        self._goal: dict | None = None
        self._goal_id = 0
        self._history = collections.deque(maxlen=max(1, int(history_size)))
        self._status = {"state": "unknown", "instruction": "", "error_code": 0, "error": "SUCCESS", "message": ""}
        self._missing: list = []
        self._cameras: dict = {}
        self._notice = ""

    # ------------------------------------------------------------------ changes (any thread)
    def _changed(self) -> None:
        self.version += 1
        self._cv.notify_all()

    def goal_started(self, instruction: str, execute: bool) -> int:
        with self._cv:
            self._goal_id += 1
            self._goal = {"id": self._goal_id, "instruction": instruction, "execute": bool(execute),
                          "stage": "", "detail": "sending the goal", "elapsed": 0.0, "running": True,
                          "stages": stage_marks("", execute), "reached": {}, "result": None,
                          "started": self.clock()}
            self._changed()
            return self._goal_id

    def goal_feedback(self, goal_id: int, stage: str, detail: str, elapsed: float) -> None:
        with self._cv:
            g = self._goal
            if g is None or g["id"] != goal_id or stage not in STAGES:
                return
            # each stage's first feedback, kept even when it lands after the result (a topic vs a service)
            g["reached"].setdefault(stage, round(float(elapsed), 2))
            if not g["running"]:
                return self._changed()
            # feedback travels on a topic: an older stage arriving late never moves the bar back
            if g["stage"] in STAGES and STAGES.index(stage) < STAGES.index(g["stage"]):
                return
            g.update(stage=stage, detail=detail, elapsed=float(elapsed), stages=stage_marks(stage, g["execute"]))
            self._changed()

    def goal_finished(self, goal_id: int, success: bool, code: int, message: str) -> None:
        with self._cv:
            g = self._goal
            if g is None or g["id"] != goal_id:
                return
            result = {"success": bool(success), "code": int(code), "error": self.error_name(int(code)),
                      "message": message}
            g.update(running=False, result=result, elapsed=self.clock() - g["started"],
                     stages=stage_marks(g["stage"] or "capture", g["execute"], "done" if success else "failed"))
            self._history.appendleft({"id": g["id"], "instruction": g["instruction"], "execute": g["execute"],
                                      "t": self.clock(), **result})
            self._changed()

    def goal_running(self) -> bool:
        with self._cv:
            return bool(self._goal and self._goal["running"])

    def set_status(self, state: str, instruction: str, code: int, message: str) -> None:
        with self._cv:
            self._status = {"state": state, "instruction": instruction, "error_code": int(code),
                            "error": self.error_name(int(code)), "message": message}
            self._changed()

    def set_missing(self, nodes: list) -> None:
        with self._cv:
            if list(nodes) != self._missing:
                self._missing = list(nodes)
                self._changed()

    def set_notice(self, text: str) -> None:
        with self._cv:
            if text != self._notice:
                self._notice = text
                self._changed()

    def set_camera(self, name: str, seq: int, width: int, height: int) -> None:
        with self._cv:
            cam = self._cameras.setdefault(name, {"overlay": {}})
            cam.update(seq=int(seq), width=int(width), height=int(height))
            self._changed()

    def set_overlays(self, overlays: dict) -> None:
        """overlays: camera name -> views.project_overlay output."""
        with self._cv:
            for name, ov in overlays.items():
                self._cameras.setdefault(name, {"seq": 0, "width": 0, "height": 0})["overlay"] = ov
            self._changed()

    # ------------------------------------------------------------------ reading
    def banners(self) -> list:
        out = []
        if self._missing:
            out.append({"level": "error", "text": "node missing: " + ", ".join(self._missing) +
                        " (the cell cannot run a goal until it is back)"})
        ours = bool(self._goal and self._goal["running"])
        if self._status["state"] in RUNNING_STATES and not ours:
            out.append({"level": "warn", "text": f"cell busy: a goal is running ({self._status['state']}): "
                        f"{self._status['instruction']}"})
        elif ours:
            out.append({"level": "info", "text": "cell busy: your goal is running"})
        if self._notice:
            out.append({"level": "warn", "text": self._notice})
        return out

    def snapshot(self) -> dict:
        with self._cv:
            return {"version": self.version, "status": dict(self._status), "goal": _copy(self._goal),
                    "history": [dict(h) for h in self._history], "banners": self.banners(),
                    "cameras": {k: dict(v) for k, v in self._cameras.items()}, "stages": list(STAGES)}

    def wait_change(self, version: int, timeout: float) -> bool:
        """Block until the state's version passes `version` (True) or `timeout` s pass (False)."""
        with self._cv:
            return self._cv.wait_for(lambda: self.version > version, timeout)


def _copy(goal):
    if goal is None:
        return None
    g = dict(goal)
    g["stages"], g["reached"] = dict(goal["stages"]), dict(goal["reached"])
    g.pop("started", None)
    return g
