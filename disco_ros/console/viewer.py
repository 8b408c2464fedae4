"""A stand-in for one connected browser, for benchmarks (`disco bench cell` with the console):
it reads the console's event stream and fetches every camera frame the state announces, as the
page does, without a browser.

    v = ViewerStandIn("http://127.0.0.1:8080", token="")
    v.start(); ...; v.stop(); v.frames, v.events     # JPEGs fetched, states received
"""
from __future__ import annotations

import json
import threading
import urllib.request


class ViewerStandIn:
    def __init__(self, base_url: str, token: str = "", timeout: float = 10.0):
        self.base = base_url.rstrip("/")
        self.headers = {"X-Disco-Token": token} if token else {}
        self.timeout = timeout
        self.frames = self.events = 0
        self._seq: dict = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="console-viewer")
        self._resp = None

    def start(self) -> "ViewerStandIn":
        self._thread.start()
        return self

    def _get(self, path: str):
        return urllib.request.urlopen(urllib.request.Request(self.base + path, headers=self.headers),
                                      timeout=self.timeout)

    def _run(self) -> None:
        try:
            self._resp = self._get("/api/events")
            for line in self._resp:
                if self._stop.is_set():
                    return
                if line.startswith(b"data: "):
                    self.events += 1
                    self._fetch_new_frames(json.loads(line[6:]))
        except OSError:
            pass        # the console went away, or stop() closed the stream

    def _fetch_new_frames(self, state: dict) -> None:
        for name, cam in state.get("cameras", {}).items():
            if cam.get("seq", 0) > self._seq.get(name, 0):
                self._seq[name] = cam["seq"]
                try:
                    with self._get(f"/api/camera/{name}.jpg?seq={cam['seq']}") as r:
                        r.read()
                    self.frames += 1
                except OSError:
                    pass

    def stop(self) -> None:
        self._stop.set()
        if self._resp is not None:
            self._resp.close()
        self._thread.join(timeout=2.0)
