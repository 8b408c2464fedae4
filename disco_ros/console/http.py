"""The console's HTTP server: the page, its event stream, the camera JPEGs, goal and stop.

Routes (every one behind the AccessPolicy: 403 without the token off localhost)::

    GET  /                      the page (static/index.html), /static/app.js, /static/app.css
    GET  /api/state             the ConsoleState snapshot (JSON)
    GET  /api/events            Server-Sent Events: the latest state at each change, at most max_event_hz
    GET  /api/camera/<name>.jpg the latest frame of a camera (404 before the first)
    POST /api/goal              {"instruction": str, "execute": bool} -> 202, 400 or 409
    POST /api/stop              calls /disco/stop; {"success", "message"}

POSTs must be ``Content-Type: application/json`` (a cross-site form cannot send that without a
CORS preflight, which this server never grants) and at most MAX_BODY bytes. The page puts every
text through ``textContent``, never HTML; headers forbid framing and inline scripts.
The backend (the node) provides ``state`` (ConsoleState), ``camera_jpeg(name)``,
``submit_goal(instruction, execute)`` -> (status, dict), ``stop()`` -> dict and
``viewers(delta)`` (browsers connected: the node subscribes to the cameras only while one is).
"""
from __future__ import annotations

import json
import re
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from .access import TOKEN_HEADER, AccessPolicy

STATIC = Path(__file__).resolve().parent / "static"
FILES = {"/": ("index.html", "text/html; charset=utf-8"),
         "/static/app.js": ("app.js", "text/javascript; charset=utf-8"),
         "/static/app.css": ("app.css", "text/css; charset=utf-8")}
CAMERA = re.compile(r"^/api/camera/([a-z0-9_]{1,32})\.jpg$")
MAX_BODY = 16 * 1024
SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; img-src 'self' blob:; style-src 'self'; script-src 'self'; "
                               "connect-src 'self'; frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}


class ConsoleHTTPServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, host: str, port: int, backend, policy: AccessPolicy, max_event_hz: float = 5.0,
                 max_instruction_chars: int = 1000, log=None):
        self.backend, self.policy = backend, policy
        self.event_period = 1.0 / max(0.1, float(max_event_hz))
        self.max_instruction_chars = int(max_instruction_chars)
        self.log_fn = log or (lambda text: None)
        self.closing = threading.Event()
        super().__init__((host, int(port)), Handler)

    def start(self) -> threading.Thread:
        t = threading.Thread(target=self.serve_forever, kwargs={"poll_interval": 0.2}, daemon=True,
                             name="console-http")
        t.start()
        return t

    def close(self) -> None:
        self.closing.set()
        self.shutdown()
        self.server_close()


class Handler(BaseHTTPRequestHandler):
    server: ConsoleHTTPServer
    protocol_version = "HTTP/1.1"
    server_version = "disco-console"
    sys_version = ""

    def log_message(self, fmt, *args):  # the node logs refusals itself; no per-request lines
        return

    # ------------------------------------------------------------------ plumbing
    def _send(self, status: int, body: bytes, ctype: str, extra: dict | None = None) -> None:
        self.send_response(status)
        for k, v in {**SECURITY_HEADERS, **(extra or {})}.items():
            self.send_header(k, v)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, obj) -> None:
        self._send(status, json.dumps(obj).encode(), "application/json")

    def _allowed(self) -> bool:
        q = parse_qs(urlsplit(self.path).query)
        if self.server.policy.allowed(self.headers.get(TOKEN_HEADER), (q.get("token") or [None])[0]):
            return True
        self.server.log_fn(f"refused {self.command} {urlsplit(self.path).path[:80]} from {self.client_address[0]}: "
                           f"no or wrong token")
        self._send(HTTPStatus.FORBIDDEN, b"forbidden: this console needs its token\n", "text/plain; charset=utf-8")
        return False

    # ------------------------------------------------------------------ methods
    def do_GET(self):
        if not self._allowed():
            return
        path = urlsplit(self.path).path
        if path in FILES:
            name, ctype = FILES[path]
            return self._send(HTTPStatus.OK, (STATIC / name).read_bytes(), ctype)
        if path == "/api/state":
            return self._json(HTTPStatus.OK, self.server.backend.state.snapshot())
        if path == "/api/events":
            return self._events()
        m = CAMERA.match(path)
        if m:
            jpeg = self.server.backend.camera_jpeg(m.group(1))
            if jpeg is None:
                return self._json(HTTPStatus.NOT_FOUND, {"error": f"no frame from camera '{m.group(1)}' yet"})
            return self._send(HTTPStatus.OK, jpeg, "image/jpeg")
        self._json(HTTPStatus.NOT_FOUND, {"error": "no such page"})

    do_HEAD = do_GET

    def do_POST(self):
        if not self._allowed():
            return
        path = urlsplit(self.path).path
        body = self._body()
        if body is None:
            return
        if path == "/api/goal":
            instruction, execute = body.get("instruction"), body.get("execute", False)
            if not isinstance(instruction, str) or not instruction.strip():
                return self._json(HTTPStatus.BAD_REQUEST, {"error": "instruction: a non-empty string is required"})
            if len(instruction) > self.server.max_instruction_chars:
                return self._json(HTTPStatus.BAD_REQUEST, {"error": f"instruction: longer than "
                                                           f"{self.server.max_instruction_chars} characters"})
            if not isinstance(execute, bool):
                return self._json(HTTPStatus.BAD_REQUEST, {"error": "execute: true or false is required"})
            status, answer = self.server.backend.submit_goal(instruction.strip(), execute)
            return self._json(status, answer)
        if path == "/api/stop":
            return self._json(HTTPStatus.OK, self.server.backend.stop())
        self._json(HTTPStatus.NOT_FOUND, {"error": "no such action"})

    def do_PUT(self):       # everything else is refused the same way, token first
        if self._allowed():
            self._json(HTTPStatus.METHOD_NOT_ALLOWED, {"error": "method not allowed"})

    do_DELETE = do_PATCH = do_OPTIONS = do_PUT

    def _body(self):
        """The POST's JSON object, or None after answering 400/413/415."""
        if self.headers.get("Content-Type", "").split(";")[0].strip() != "application/json":
            self._json(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, {"error": "Content-Type must be application/json"})
            return None
        try:
            n = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            n = -1
        if n < 0 or n > MAX_BODY:
            self._json(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, {"error": f"body: at most {MAX_BODY} bytes"})
            self.close_connection = True
            return None
        try:
            body = json.loads(self.rfile.read(n) or b"{}")
        except (ValueError, UnicodeDecodeError):
            body = None
        if not isinstance(body, dict):
            self._json(HTTPStatus.BAD_REQUEST, {"error": "body: a JSON object is required"})
            return None
        return body

    def _events(self) -> None:
        """Server-Sent Events: the latest state at every change (coalesced to max_event_hz), a
        comment every 10 s to keep proxies open. A client too slow to read blocks only its own
        thread, which then skips to the newest state."""
        self.send_response(HTTPStatus.OK)
        for k, v in SECURITY_HEADERS.items():
            self.send_header(k, v)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Connection", "close")
        self.end_headers()
        self.close_connection = True
        backend, state = self.server.backend, self.server.backend.state
        backend.viewers(+1)
        try:
            version = -1
            while not self.server.closing.is_set():
                if state.version > version:
                    snap = state.snapshot()
                    version = snap["version"]
                    self.wfile.write(b"data: " + json.dumps(snap).encode() + b"\n\n")
                    self.wfile.flush()
                    self.server.closing.wait(self.server.event_period)
                elif not state.wait_change(version, 10.0):
                    self.wfile.write(b": keepalive\n\n")
                    self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError, TimeoutError, OSError):
            pass
        finally:
            backend.viewers(-1)
