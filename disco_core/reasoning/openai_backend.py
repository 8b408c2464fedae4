"""The `openai` reasoner backend: any OpenAI-compatible chat-completions endpoint.

The request follows the paper's keyframe prompt (appendix "Prompts for Keypoints Generation"): its
system prompt (frame convention: in the front view bottom-left 0, top-right 1, x right, y up, z out)
and its three action prompts (1. key steps; 2. build the coordinate; 3. mark the key point in the
views and write its (x, y, z)), with the front, left and top view crops as base64 PNG image parts.

Structured output: ``response_format`` json_schema first; if the server rejects it (HTTP 400/422),
json_object mode; then plain text, parsed for JSON, Molmo ``<point x= y=>`` tags or "(x=.., y=..)".
Coordinates are converted from the model family's convention (0-1 bottom-left as the paper asks,
0-100 Molmo, 0-1000 Qwen3-VL, absolute pixels of the sent image Qwen2.5-VL; the last three with a
top-left origin) to the views' normalised coordinates, then to the base frame through the calibrated
views (mark + aligned depth, or triangulation of two or more marks, or the paper's normalised
(x, y, z)). Every answer is validated before it becomes a keyframe: finite, in range, inside the
workspace, consistent across views, on or near the chosen object. Timeouts, connection errors,
HTTP 429 and 5xx are retried a bounded number of times with exponential backoff; a text-only model's
"image input not supported" is reported at once (retrying cannot help). The raw reply is logged
(escaped and bounded, ``disco_core.text.log_safe``).

Deadlines hold for the whole request, not per socket read (docs/faults.md): ``connect_timeout``
bounds the TCP/TLS connect, ``timeout`` one whole HTTP exchange (connect, send, status line,
headers, body: a server that trickles its reply byte by byte is cut off when it expires), and
``deadline`` one ``reason()`` call over all its tries, backoffs and structured-output fallbacks.
A reply larger than ``max_reply_bytes`` is refused.
"""
from __future__ import annotations

import base64
import http.client
import json
import logging
import os
import re
import socket
import ssl
import threading
import time
import urllib.parse
import urllib.request
from dataclasses import dataclass

import numpy as np

from ..perception.views import PaperFrame, triangulate
from ..text import log_safe
from ..vocabulary import COLOR_WORDS
from . import guards, language
from .approach import approach_keyframe
from .offline import OfflineReasoner, prohibition_message
from .types import (INVALID_KEYFRAME, NO_SUCH_OBJECT, REASONER_BACKEND_FAILURE, SUCCESS, TIMEOUT,
                    UNSUPPORTED_INSTRUCTION, KeyframeOut, ReasonError, ReasonResult, SceneInput)

log = logging.getLogger("disco.reasoner.openai")

PAPER_SYSTEM_PROMPT = (
    "You need to finish a robot manipulation task using a gripper hand. "
    "I will give you a [task description] and [multi-view images] to finish the task. "
    "The [task description] includes the main target and conditions, and you should consider both "
    "requirements. Please build a coordinate in the [multi-view images], in the front view, the bottom "
    "left is 0, and the upper right is 1. The x-axis points to the right, the y-axis points up, and the "
    "z-axis points outside. The coordinate from the other view will change according to the front view."
)
# Beyond the paper: how to read composed references and report what the task excludes. Spatial words
# follow REP 103 as seen by an operator standing behind the robot (docs/reasoner.md); the front
# camera faces the robot, so the operator's left is the front view's right.
REFERENCE_RULES = (
    "The task names exactly one target object. Read spatial words as seen by a person standing behind "
    "the robot and looking where it looks: their left is the right of the front view, \"behind\" or "
    "\"at the back\" is farther from the robot (nearer the front camera), \"in front of\" is nearer the "
    "robot, and \"you\" is the robot. Resolve composed references before choosing the target: negated "
    "attributes (\"the mug that isn't red\"), exclusions (\"anything but the mug\", \"the other one\"), "
    "relations to another object (\"the fork left of the hammer\"), superlatives and ordinals (\"the "
    "leftmost fork\", \"the bigger mug\", \"the second bottle from the right\"). List every object the "
    "task rules out in excluded_objects with the reason, never put a key point on one, and say in "
    "reference how the target was singled out. The gripper takes one object at a time: if the task asks "
    "for several objects (\"both mugs\", \"the mug and the fork\"), answer with no keypoints and say so "
    "in reference."
)
SYSTEM_PROMPT = PAPER_SYSTEM_PROMPT + " " + REFERENCE_RULES
ACTION_PROMPTS = (
    "1. According to [task description], and content in the [multi-view images], write the [key steps] "
    "to finish the task.",
    "2. Read the [task description] and [multi-view images], and build the coordinate.",
    "3. According to the [key steps], find the corresponding [key point] in the images. Mark the point "
    "in the front view and write the position (x,y,z).",
)
ANSWER_FORMAT = (
    "Answer with one JSON object: {\"key_steps\": [str], \"target_object\": str, \"reference\": str, "
    "\"excluded_objects\": [{\"object\": str, \"reason\": str}], \"keypoints\": "
    "[{\"step\": str, \"part\": str, \"front\": {\"x\": num, \"y\": num}, \"left\": {\"x\": num, \"y\": num}, "
    "\"top\": {\"x\": num, \"y\": num}, \"position\": {\"x\": num, \"y\": num, \"z\": num}}]}. "
    "In each view, x and y are that image's horizontal and vertical coordinates in the convention above; "
    "position is (x, y, z) in the front-view frame. Name objects as listed (\"#2 red mug\")."
)

_XY = {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}},
       "required": ["x", "y"], "additionalProperties": False}
RESPONSE_SCHEMA = {
    "type": "object",
    "properties": {
        "key_steps": {"type": "array", "items": {"type": "string"}},
        "target_object": {"type": "string"},
        "reference": {"type": "string"},
        "excluded_objects": {"type": "array", "items": {
            "type": "object", "properties": {"object": {"type": "string"}, "reason": {"type": "string"}},
            "required": ["object", "reason"], "additionalProperties": False}},
        "keypoints": {"type": "array", "items": {
            "type": "object",
            "properties": {"step": {"type": "string"}, "part": {"type": "string"},
                           "front": _XY, "left": _XY, "top": _XY,
                           "position": {"type": "object",
                                        "properties": {"x": {"type": "number"}, "y": {"type": "number"},
                                                       "z": {"type": "number"}},
                                        "required": ["x", "y", "z"], "additionalProperties": False}},
            "required": ["step", "part", "front", "left", "top", "position"], "additionalProperties": False}},
    },
    "required": ["key_steps", "target_object", "reference", "excluded_objects", "keypoints"],
    "additionalProperties": False,
}

# convention name -> (scale, origin). origin "bottom-left" is the paper's; the others are the
# native pointing formats of open models (top-left, y down).
CONVENTIONS = {
    "unit": (1.0, "bottom-left"),
    "percent": (100.0, "top-left"),
    "permille": (1000.0, "top-left"),
    "pixels": (None, "top-left"),
}
FAMILY_CONVENTIONS = (  # model-name pattern -> convention, for coord_convention="auto"
    (r"molmo", "percent"),
    (r"qwen3[-_.]?vl", "permille"),
    (r"qwen2(\.5)?[-_.]?vl", "pixels"),
    (r"robopoint", "unit"),
)


def convention_for(model: str, setting: str = "auto") -> str:
    if setting != "auto":
        if setting not in CONVENTIONS:
            raise ValueError(f"coord_convention: unknown {setting!r}; expected auto or one of {list(CONVENTIONS)}")
        return setting
    for pat, conv in FAMILY_CONVENTIONS:
        if re.search(pat, model.lower()):
            return conv
    return "unit"


@dataclass
class OpenAIConfig:
    base_url: str = "http://127.0.0.1:8000/v1"
    model: str = "gpt-4o"
    api_key: str = ""
    api_key_env: str = "OPENAI_API_KEY"
    timeout: float = 60.0                # s: one whole HTTP exchange (connect + send + the whole reply)
    connect_timeout: float = 10.0        # s: TCP (+TLS) connect, within timeout
    deadline: float = 55.0               # s: one reason() call, all tries and fallbacks (<= 0: no bound)
    max_reply_bytes: int = 4_000_000     # a longer reply body is refused
    max_retries: int = 2
    backoff: float = 0.5
    coord_convention: str = "auto"
    structured: str = "json_schema"      # first mode tried: json_schema | json_object | text
    temperature: float = 0.0
    max_tokens: int = 1200
    near_object_tol: float = 0.06        # m: keyframe to the nearest point of the target object
    view_consistency_tol: float = 0.08   # m: spread allowed between per-view 3D estimates
    workspace_margin: float = 0.05


MAX_PART_CHARS = 64        # keyframe part name from the VLM
MAX_STEP_CHARS = 500       # key step / description from the VLM


class _HTTPError(Exception):
    def __init__(self, status: int, body: str):
        super().__init__(f"HTTP {status}: {log_safe(body, 300)}")
        self.status = status
        self.body = body


class _DeadlineError(TimeoutError):
    """The whole-request deadline (or the reason() call's deadline) expired."""


def encode_png(rgb: np.ndarray) -> str:
    """(H, W, 3) uint8 -> base64 PNG (data URL body)."""
    import cv2

    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError("could not encode image as PNG")
    return base64.b64encode(buf.tobytes()).decode("ascii")


class OpenAIReasoner:
    name = "openai"

    def __init__(self, config: OpenAIConfig | None = None, sleep=time.sleep):
        self.cfg = config or OpenAIConfig()
        for name in ("timeout", "connect_timeout"):
            v = float(getattr(self.cfg, name))
            if not (v > 0 and np.isfinite(v)):
                raise ValueError(f"openai.{name}: must be a finite number of seconds > 0, got {v}")
        if not np.isfinite(float(self.cfg.deadline)):
            raise ValueError(f"openai.deadline: must be finite (<= 0: no bound), got {self.cfg.deadline}")
        self.convention = convention_for(self.cfg.model, self.cfg.coord_convention)
        self._sleep = sleep
        self.last_request: dict | None = None
        self._call_deadline: float | None = None   # monotonic end of the current reason() call

    # ------------------------------------------------------------------ request building
    def build_messages(self, instruction: str, scene: SceneInput) -> tuple[list, dict]:
        content = [{"type": "text", "text": f'[task description] is: "{instruction}"'},
                   {"type": "text", "text": '[multi-view images] are: "front view", "left view" and "top view".'}]
        sizes = {}
        for name in ("front", "left", "top"):
            v = scene.views.get(name)
            if v is None or v.rgb is None:
                continue
            crop = v.crop()
            sizes[name] = (crop.shape[1], crop.shape[0])
            content.append({"type": "text", "text": f"{name} view:"})
            content.append({"type": "image_url",
                            "image_url": {"url": "data:image/png;base64," + encode_png(crop)}})
        if not sizes:
            raise ReasonError(REASONER_BACKEND_FAILURE, "snapshot.views: no view images to send to the VLM")
        names = ", ".join(o.describe() for o in scene.objects)
        if names:
            content.append({"type": "text", "text": f"Objects segmented on the table: {names}."})
        content.append({"type": "text", "text": "\n".join(ACTION_PROMPTS) + "\n" + ANSWER_FORMAT})
        msgs = [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": content}]
        return msgs, sizes

    def _api_key(self) -> str:
        return self.cfg.api_key or os.environ.get(self.cfg.api_key_env, "")

    def _remaining_call(self) -> float:
        return float("inf") if self._call_deadline is None else self._call_deadline - time.monotonic()

    def _post(self, body: dict) -> dict:
        """One POST with a whole-request deadline: min(timeout, what is left of the call's deadline).

        http.client on a socket whose timeout is re-armed to the time left before every read, and a
        watchdog timer that shuts the socket down at the deadline (a header trickled byte by byte
        is read in many small reads inside http.client). Raises _DeadlineError, _HTTPError, OSError.
        """
        url = self.cfg.base_url.rstrip("/") + "/chat/completions"
        u = urllib.parse.urlsplit(url)
        if u.scheme not in ("http", "https") or not u.hostname:
            raise ReasonError(REASONER_BACKEND_FAILURE, f"openai.base_url: {log_safe(self.cfg.base_url, 100)} is not "
                              "an http(s) URL")
        data = json.dumps(body).encode()
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        key = self._api_key()
        if key:
            headers["Authorization"] = f"Bearer {key}"
        budget = min(float(self.cfg.timeout), self._remaining_call())
        if budget <= 0:
            raise _DeadlineError(f"no time left of the {self.cfg.deadline:g} s deadline")
        start = time.monotonic()
        deadline = start + budget
        connect = min(float(self.cfg.connect_timeout), budget)
        path = (u.path or "/") + (f"?{u.query}" if u.query else "")
        # the environment's proxy (http_proxy / https_proxy / no_proxy), as urllib honoured it
        proxy = urllib.request.getproxies().get(u.scheme)
        if proxy and urllib.request.proxy_bypass(u.hostname):
            proxy = None
        host, port = u.hostname, u.port
        if proxy:
            pu = urllib.parse.urlsplit(proxy if "://" in proxy else f"http://{proxy}")
            host, port = pu.hostname, pu.port or 8080
            if pu.username:
                cred = base64.b64encode(f"{urllib.parse.unquote(pu.username)}:"
                                        f"{urllib.parse.unquote(pu.password or '')}".encode()).decode()
                headers["Proxy-Authorization"] = f"Basic {cred}"
        if u.scheme == "https":
            conn = http.client.HTTPSConnection(host, port, timeout=connect, context=ssl.create_default_context())
            if proxy:
                conn.set_tunnel(u.hostname, u.port, headers={k: v for k, v in headers.items()
                                                              if k == "Proxy-Authorization"})
                headers.pop("Proxy-Authorization", None)
        else:
            conn = http.client.HTTPConnection(host, port, timeout=connect)
            if proxy:
                path = url   # absolute form through an HTTP proxy
        expired = threading.Event()
        sock = None    # kept here: http.client drops conn.sock once the response owns the socket

        def expire():
            expired.set()
            s = sock if sock is not None else conn.sock   # conn.sock: the TCP socket during a TLS handshake
            if s is not None:
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

        timer = threading.Timer(budget, expire)
        timer.daemon = True

        def left() -> float:
            r = deadline - time.monotonic()
            if r <= 0 or expired.is_set():
                raise _DeadlineError(f"no complete reply within {budget:.2f} s")
            return r

        try:
            timer.start()
            try:
                conn.connect()
            except (socket.timeout, TimeoutError):
                raise _DeadlineError(f"connect to {host}:{port or ''} took more than {connect:.2f} s") from None
            sock = conn.sock
            sock.settimeout(left())
            conn.request("POST", path, body=data, headers=headers)
            resp = conn.getresponse()
            chunks, size = [], 0
            while True:
                sock.settimeout(left())
                chunk = resp.read1(65536)
                if not chunk:
                    break
                size += len(chunk)
                if size > int(self.cfg.max_reply_bytes):
                    raise ReasonError(REASONER_BACKEND_FAILURE, f"VLM reply is larger than max_reply_bytes "
                                      f"{int(self.cfg.max_reply_bytes)}")
                chunks.append(chunk)
            left()
            text = b"".join(chunks).decode("utf-8", "replace")
        except (OSError, http.client.HTTPException) as e:
            if expired.is_set() or time.monotonic() >= deadline:
                raise _DeadlineError(f"no complete reply within {budget:.2f} s") from None
            if isinstance(e, (socket.timeout, TimeoutError)):
                raise _DeadlineError(f"no complete reply within {budget:.2f} s") from None
            if isinstance(e, OSError):
                raise
            raise ConnectionError(f"{type(e).__name__}: {log_safe(e, 200)}") from None
        finally:
            timer.cancel()
            conn.close()
        if resp.status >= 400:
            raise _HTTPError(resp.status, text)
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            raise ReasonError(REASONER_BACKEND_FAILURE, f"reply is not JSON: {log_safe(text, 200)}") from None

    def _call(self, messages: list, mode: str) -> str:
        """One logical call with bounded retries. Returns the reply text."""
        body = {"model": self.cfg.model, "messages": messages, "temperature": self.cfg.temperature,
                "max_tokens": self.cfg.max_tokens}
        if mode == "json_schema":
            body["response_format"] = {"type": "json_schema", "json_schema": {
                "name": "disco_keyframes", "schema": RESPONSE_SCHEMA, "strict": True}}
        elif mode == "json_object":
            body["response_format"] = {"type": "json_object"}
        self.last_request = body
        last = None
        for attempt in range(self.cfg.max_retries + 1):
            try:
                resp = self._post(body)
                try:
                    return resp["choices"][0]["message"]["content"] or ""
                except (KeyError, IndexError, TypeError):
                    raise ReasonError(REASONER_BACKEND_FAILURE,
                                      f"reply has no choices[0].message.content: {str(resp)[:200]}") from None
            except _HTTPError as e:
                low = e.body.lower()
                if e.status in (400, 422) and mode != "text" and ("response_format" in low or "json" in low
                                                                  or "schema" in low):
                    raise  # the caller falls back to the next structured-output mode
                if "image" in low and ("support" in low or "vision" in low or "multimodal" in low):
                    raise ReasonError(REASONER_BACKEND_FAILURE,
                                      f"model {self.cfg.model!r} does not accept image input (HTTP {e.status}: "
                                      f"{e.body[:160]})") from None
                if e.status == 429 or e.status >= 500:
                    last = e
                else:
                    raise ReasonError(REASONER_BACKEND_FAILURE, f"VLM endpoint answered {e}") from None
            except (socket.timeout, TimeoutError) as e:
                last = e
            except OSError as e:   # refused, reset, unreachable, a reply cut short
                last = e
            tries = attempt + 1
            if attempt < self.cfg.max_retries:
                delay = self.cfg.backoff * (2 ** attempt)
                if delay >= self._remaining_call():
                    break      # the call's deadline would pass while waiting
                log.warning("VLM call failed (%s); retry %d/%d in %.2fs", log_safe(last, 200), attempt + 1,
                            self.cfg.max_retries, delay)
                self._sleep(delay)
                if self._remaining_call() <= 0:
                    break
        url = log_safe(self.cfg.base_url, 100)
        n_tries = f"{tries} try" if tries == 1 else f"{tries} tries"
        if isinstance(last, (socket.timeout, TimeoutError)):
            total = "" if self._call_deadline is None else f", call deadline {self.cfg.deadline:g} s"
            raise ReasonError(TIMEOUT, f"VLM endpoint {url} timed out: {log_safe(last, 120)} (request timeout "
                              f"{self.cfg.timeout:g} s, connect timeout {self.cfg.connect_timeout:g} s{total}; "
                              f"{n_tries})")
        raise ReasonError(REASONER_BACKEND_FAILURE,
                          f"VLM endpoint {url} failed after {n_tries}: {log_safe(last, 200)}")

    # ------------------------------------------------------------------ reply parsing
    @staticmethod
    def parse_reply(text: str) -> dict:
        """Reply text -> dict with 'keypoints' (list of dicts), 'key_steps', 'target_object'.

        Tries strict JSON, then the first {...} block (code fences allowed), then Molmo point tags
        and "(x=.., y=.., z=..)" text. Raises ReasonError(REASONER_BACKEND_FAILURE) if nothing parses.
        """
        t = text.strip()
        cands = [t]
        m = re.search(r"```(?:json)?\s*(\{.*?\})\s*```", t, re.S)
        if m:
            cands.append(m.group(1))
        i, j = t.find("{"), t.rfind("}")
        if 0 <= i < j:
            cands.append(t[i:j + 1])
        for c in cands:
            try:
                d = json.loads(c)
            except (json.JSONDecodeError, ValueError):
                continue
            if isinstance(d, dict) and isinstance(d.get("keypoints"), list):
                return d  # an empty list: the model found no single target (see _reason)
        pts = re.findall(r"<point[^>]*?x\s*=\s*\"?([-\d.]+)\"?[^>]*?y\s*=\s*\"?([-\d.]+)\"?", t)
        if pts:
            x, y = map(float, pts[0])
            return {"key_steps": [t[:400]], "target_object": "",
                    "keypoints": [{"step": "", "part": "", "front": {"x": x, "y": y}}]}
        m3 = re.search(r"\(\s*x\s*=\s*([-\d.]+)\s*,\s*y\s*=\s*([-\d.]+)\s*(?:,\s*z\s*=\s*([-\d.]+))?\s*\)", t)
        if m3:
            kp = {"step": "", "part": "", "front": {"x": float(m3.group(1)), "y": float(m3.group(2))}}
            if m3.group(3):
                kp["position"] = {"x": float(m3.group(1)), "y": float(m3.group(2)), "z": float(m3.group(3))}
            return {"key_steps": [t[:400]], "target_object": "", "keypoints": [kp]}
        raise ReasonError(REASONER_BACKEND_FAILURE, f"could not parse a key point from the reply: {t[:200]!r}")

    def to_unit(self, xy, size) -> np.ndarray:
        """Model-convention (x, y) in one view -> the view's normalised (u, v), bottom-left origin."""
        x, y = float(xy["x"]), float(xy["y"])
        scale, origin = CONVENTIONS[self.convention]
        if scale is None:
            u, v = x / size[0], y / size[1]
        else:
            u, v = x / scale, y / scale
        if origin == "top-left":
            v = 1.0 - v
        return np.array([u, v])

    # ------------------------------------------------------------------ main entry
    def reason(self, instruction: str, scene: SceneInput, object_hint: str = "") -> ReasonResult:
        d = float(self.cfg.deadline)
        self._call_deadline = time.monotonic() + d if d > 0 else None
        try:
            guards.check_scene(scene)   # nonsense in is refused before any call (issue #25)
            return guards.check_answer(self._reason(instruction, scene, object_hint))
        except ReasonError as e:
            return ReasonResult(e.code, e.message, backend=self.name, excluded=getattr(e, "excluded", {}))
        finally:
            self._call_deadline = None

    def _reason(self, instruction, scene, object_hint) -> ReasonResult:
        # the word rules catch what the cell cannot do and what the task excludes, whatever the VLM says
        P = language.parse(instruction, embedder=None)
        if P.prohibition:   # "do not touch the mug" names nothing to grasp, whatever a model would mark
            e = ReasonError(UNSUPPORTED_INSTRUCTION, prohibition_message(P))
            e.excluded = OfflineReasoner.excluded_objects(P, scene.objects)
            raise e
        if P.reference.plural:
            raise ReasonError(UNSUPPORTED_INSTRUCTION, f"the cell grasps one object at a time and "
                              f"{P.reference.plural}; ask for one of them")
        excluded = OfflineReasoner.excluded_objects(P, scene.objects)
        msgs, sizes = self.build_messages(instruction, scene)
        modes = {"json_schema": ["json_schema", "json_object", "text"], "json_object": ["json_object", "text"],
                 "text": ["text"]}[self.cfg.structured]
        text = None
        for mode in modes:
            try:
                text = self._call(msgs, mode)
                break
            except _HTTPError as e:
                log.warning("endpoint rejected response_format %s (%s); falling back", mode, e)
                if self._remaining_call() <= 0:
                    raise ReasonError(TIMEOUT, f"VLM endpoint {log_safe(self.cfg.base_url, 100)}: call deadline "
                                      f"{self.cfg.deadline:g} s passed while falling back from {mode}") from None
        if text is None:
            raise ReasonError(REASONER_BACKEND_FAILURE, "endpoint rejected every structured-output mode")
        log.info("VLM raw reply (%s): %s", log_safe(self.cfg.model, 80), log_safe(text, 4000))
        reply = self.parse_reply(text)
        excluded.update({i: why for i, why in self.reply_exclusions(reply, scene).items() if i not in excluded})
        if not reply["keypoints"]:
            raise ReasonError(NO_SUCH_OBJECT, f"the VLM marked no key point: "
                              f"{log_safe(str(reply.get('reference', '')), 300) or 'no reason given'}")
        kfs, target = self.validate(reply, scene, sizes)
        if target is not None and target.id in excluded:
            raise ReasonError(INVALID_KEYFRAME, f"the key point lies on {target.describe()}, which the instruction "
                              f"excludes ({excluded[target.id]})")
        app = approach_keyframe(instruction, kfs[0].position, kfs[0].part,
                                None if target is None else target.centroid)
        if app is not None:      # asked in words: the same reading as the offline backend's
            kfs.append(app)
        steps = reply.get("key_steps") or []
        reasoning = "\n".join(f"{i + 1}. {s}" for i, s in enumerate(steps)) if isinstance(steps, list) else str(steps)
        if reply.get("reference"):
            reasoning += f"\nReference: {log_safe(str(reply['reference']), MAX_STEP_CHARS)}"
        return ReasonResult(SUCCESS, f"{len(kfs)} keyframe(s) from {self.cfg.model}", target, kfs, reasoning,
                            0.6, self.name, text, kfs[0].part, excluded=excluded)

    @staticmethod
    def reply_exclusions(reply: dict, scene: SceneInput) -> dict:
        """{object id: reason} for the reply's excluded_objects, each named "#id ..." or by colour + family
        words that match exactly one object (anything else is ignored: a name is no proof)."""
        out = {}
        items = reply.get("excluded_objects")
        for it in items if isinstance(items, list) else []:
            if not isinstance(it, dict):
                continue
            name = str(it.get("object", "")).lower()[:200]
            why = "the VLM: " + log_safe(str(it.get("reason", "")) or "excluded by the task", MAX_STEP_CHARS)
            m = re.search(r"#\s*(\d+)", name)
            if m:
                hits = [o for o in scene.objects if o.id == int(m.group(1))]
            else:
                words = set(re.findall(r"[a-z]+", name))
                hits = [o for o in scene.objects if o.label in words and (o.color in words or not
                                                                           words & set(COLOR_WORDS))]
            if len(hits) == 1:
                out[hits[0].id] = why
        return out

    def validate(self, reply: dict, scene: SceneInput, sizes: dict):
        views = scene.views
        front = views.get("front")
        frame = PaperFrame.from_front_view(front, scene.box_min, scene.box_max) if front is not None else None
        lo = np.asarray(scene.box_min) - self.cfg.workspace_margin
        hi = np.asarray(scene.box_max) + self.cfg.workspace_margin
        kfs = []
        target = None
        for k, kp in enumerate(reply["keypoints"]):
            if not isinstance(kp, dict):
                raise ReasonError(INVALID_KEYFRAME, f"keypoints[{k}] is not an object")
            marks = {}
            for name in ("front", "left", "top"):
                xy = kp.get(name)
                if not isinstance(xy, dict) or name not in views or name not in sizes:
                    continue
                try:
                    uv = self.to_unit(xy, sizes[name])
                except (KeyError, TypeError, ValueError):
                    raise ReasonError(INVALID_KEYFRAME, f"keypoints[{k}].{name}: x/y are not numbers: {xy}") from None
                if not np.all(np.isfinite(uv)) or np.any(uv < -0.02) or np.any(uv > 1.02):
                    raise ReasonError(INVALID_KEYFRAME, f"keypoints[{k}].{name}: ({xy.get('x')}, {xy.get('y')}) is "
                                      f"outside the image in the {self.convention} convention")
                marks[name] = np.clip(uv, 0, 1)
            estimates = []
            if "front" in marks:
                try:
                    estimates.append(("front+depth", views["front"].norm_to_point(marks["front"])))
                except ValueError:
                    pass
            if len(marks) >= 2:
                names = list(marks)
                p, rms = triangulate([views[n] for n in names], [marks[n] for n in names])
                if rms < 0.05:
                    estimates.append(("triangulated", p))
            pos = kp.get("position")
            if isinstance(pos, dict) and frame is not None:
                try:
                    q = np.array([float(pos["x"]), float(pos["y"]), float(pos["z"])])
                except (KeyError, TypeError, ValueError):
                    raise ReasonError(INVALID_KEYFRAME, f"keypoints[{k}].position is not (x, y, z) numbers") from None
                if self.convention in ("percent", "permille"):
                    q = q / CONVENTIONS[self.convention][0]
                if not np.all(np.isfinite(q)) or np.any(q < -0.02) or np.any(q > 1.02):
                    raise ReasonError(INVALID_KEYFRAME, f"keypoints[{k}].position {q.tolist()} is outside 0..1")
                estimates.append(("paper-frame", frame.from_norm(np.clip(q, 0, 1))))
            if not estimates:
                raise ReasonError(INVALID_KEYFRAME, f"keypoints[{k}]: no usable mark (need a front mark with depth, "
                                  "two views, or a position)")
            P = np.array([e[1] for e in estimates])
            if not np.all(np.isfinite(P)):
                raise ReasonError(INVALID_KEYFRAME, f"keypoints[{k}]: non-finite 3D estimate")
            point = P[0]
            spread = max(np.linalg.norm(P[:2] - point, axis=1)) if len(P) > 1 else 0.0
            if len(P) > 1 and estimates[1][0] == "triangulated" and spread > self.cfg.view_consistency_tol:
                raise ReasonError(INVALID_KEYFRAME, f"keypoints[{k}]: views disagree by {spread:.3f} m "
                                  f"({', '.join(e[0] for e in estimates)})")
            if np.any(point < lo) or np.any(point > hi):
                raise ReasonError(INVALID_KEYFRAME, f"keypoints[{k}]: {np.round(point, 3).tolist()} is outside the "
                                  "workspace box")
            if scene.objects:
                d = [float(np.min(np.linalg.norm(o.points - point, axis=1))) for o in scene.objects]
                near = int(np.argmin(d))
                if d[near] > self.cfg.near_object_tol:
                    raise ReasonError(INVALID_KEYFRAME, f"keypoints[{k}]: {np.round(point, 3).tolist()} is "
                                      f"{d[near]:.3f} m from the nearest object")
                if target is None:
                    target = scene.objects[near]
            kfs.append(KeyframeOut(point, (True, True, True), str(kp.get("part", ""))[:MAX_PART_CHARS],
                                   str(kp.get("step", ""))[:MAX_STEP_CHARS]))
        name = str(reply.get("target_object", "")).lower()
        if target is not None and name:
            words = set(re.findall(r"[a-z]+", name))
            named = [o for o in scene.objects if o.label and o.label in words]
            if named and target not in named:
                raise ReasonError(NO_SUCH_OBJECT, f"the reply names {name!r} but its key point lies on "
                                  f"{target.describe()}")
        return kfs, target
