"""The console's access rule: off localhost, every request needs the token; with no token
configured, every request is refused (403), page, API, event stream, goal and stop alike."""
import http.client
import json
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from conftest import NodeProcess  # noqa: E402
from _polling import wait_until  # noqa: E402
from _console_net import free_port  # noqa: E402

from disco_ros.console.access import AccessError, AccessPolicy, is_loopback, load_token  # noqa: E402
from disco_ros.console.http import ConsoleHTTPServer  # noqa: E402
from disco_ros.console.state import ConsoleState  # noqa: E402

PY = sys.executable
ROUTES = [("GET", "/"), ("GET", "/static/app.js"), ("GET", "/api/state"), ("GET", "/api/events"),
          ("GET", "/api/camera/front.jpg"), ("POST", "/api/goal"), ("POST", "/api/stop"), ("PUT", "/api/goal"),
          ("OPTIONS", "/api/goal"), ("GET", "/nothing")]


class Backend:
    def __init__(self):
        self.state = ConsoleState()
        self.goals, self.stops = [], 0

    def camera_jpeg(self, name):
        return b"\xff\xd8jpeg" if name == "front" else None

    def submit_goal(self, instruction, execute):
        self.goals.append((instruction, execute))
        return 202, {"accepted": True}

    def stop(self):
        self.stops += 1
        return {"success": True, "message": "stopped"}

    def viewers(self, delta):
        pass


def request(port, method, path, headers=None, body=None):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    h = dict(headers or {})
    if method == "POST":
        h.setdefault("Content-Type", "application/json")
        body = json.dumps(body or {"instruction": "hand me the mug", "execute": True})
    c.request(method, path, body=body, headers=h)
    r = c.getresponse()
    status = r.status
    data = r.read(200) if path != "/api/events" or status != 200 else r.fp.readline()
    c.close()
    return status, data


@pytest.fixture
def server():
    made = []

    def start(host, token=""):
        b = Backend()
        s = ConsoleHTTPServer(host, 0, b, AccessPolicy(host, token))
        s.start()
        made.append(s)
        return s.server_address[1], b

    yield start
    for s in made:
        s.close()


def test_loopback_names():
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1") and is_loopback("127.0.0.5")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.20") and not is_loopback("")


def test_non_localhost_bind_without_token_refuses_every_request(server):
    port, backend = server("0.0.0.0", token="")
    for method, path in ROUTES:
        status, body = request(port, method, path)
        assert status == 403, (method, path, status, body)
    assert backend.goals == [] and backend.stops == 0     # nothing reached the cell


def test_non_localhost_bind_with_token_needs_it_on_every_request(server):
    token = "s3cret-token-of-the-cell-0123"
    port, backend = server("0.0.0.0", token=token)
    for method, path in ROUTES:
        assert request(port, method, path)[0] == 403, (method, path)
        assert request(port, method, path, headers={"X-Disco-Token": token[:-1] + "x"})[0] == 403, (method, path)
    assert request(port, "GET", "/", headers={"X-Disco-Token": token})[0] == 200
    assert request(port, "GET", f"/api/camera/front.jpg?token={token}")[0] == 200
    status, body = request(port, "GET", f"/api/events?token={token}")
    assert status == 200 and body.startswith(b"data: ")
    assert request(port, "POST", "/api/goal", headers={"X-Disco-Token": token})[0] == 202
    assert backend.goals == [("hand me the mug", True)]


def test_localhost_bind_needs_no_token_and_checks_its_input(server):
    port, backend = server("127.0.0.1")
    assert request(port, "GET", "/")[0] == 200
    assert request(port, "GET", "/api/camera/left.jpg")[0] == 404
    assert request(port, "POST", "/api/goal", body={"instruction": "", "execute": True})[0] == 400
    assert request(port, "POST", "/api/goal", body={"instruction": "x" * 1001})[0] == 400
    assert request(port, "POST", "/api/goal", body={"instruction": "mug", "execute": "yes"})[0] == 400
    # a cross-site form post (no JSON content type) is refused before anything runs
    assert request(port, "POST", "/api/stop", headers={"Content-Type": "text/plain"})[0] == 415
    assert backend.goals == [] and backend.stops == 0
    assert request(port, "POST", "/api/stop")[0] == 200 and backend.stops == 1


def test_token_from_environment_or_file(tmp_path):
    assert load_token("T", "", environ={"T": " abcdefghijklmnopq \n"}) == "abcdefghijklmnopq"
    f = tmp_path / "token"
    f.write_text("0123456789abcdef0123\n")
    assert load_token("T", str(f), environ={}) == "0123456789abcdef0123"
    with pytest.raises(AccessError, match="at least 16"):
        load_token("T", "", environ={"T": "short"})
    with pytest.raises(AccessError, match="token_file"):
        load_token("T", str(tmp_path / "missing"), environ={})


def test_console_node_bound_off_localhost_without_token_refuses_all(tmp_path):
    """The node itself, bound to 0.0.0.0 with no token in its environment: 403 everywhere."""
    port = free_port()
    node = NodeProcess([PY, "-m", "disco_ros.nodes.console"],
                       ["-p", "http_host:=0.0.0.0", "-p", f"http_port:={port}", "-p", "foxglove_enabled:=false"],
                       env={"DISCO_CONSOLE_TOKEN": ""}, name="console")
    try:
        assert wait_until(lambda: "every request is refused" in node.output(), 30), node.output()
        for method, path in ROUTES:
            assert request(port, method, path)[0] == 403, (method, path)
        assert "refused GET / from 127.0.0.1" in node.output()
    finally:
        node.proc.terminate()
        node.proc.wait(10)


def test_viewer_stand_in_reads_events_and_fetches_each_new_frame(server):
    """The benchmark's stand-in for one browser: every announced frame fetched once, with the token."""
    from disco_ros.console.viewer import ViewerStandIn

    token = "bench-token-0123456789"
    port, backend = server("0.0.0.0", token=token)
    v = ViewerStandIn(f"http://127.0.0.1:{port}", token=token).start()
    try:
        for seq in (1, 2, 3):
            backend.state.set_camera("front", seq, 640, 480)
            assert wait_until(lambda: v.frames == seq, 10), (v.frames, v.events)
    finally:
        v.stop()
    assert v.events >= 3


def test_a_busy_port_is_a_clear_error_naming_the_parameter():
    import socket

    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen(1)
    port = taken.getsockname()[1]
    try:
        node = NodeProcess([PY, "-m", "disco_ros.nodes.console"],
                           ["-p", f"http_port:={port}", "-p", "foxglove_enabled:=false"], name="console")
        node.proc.wait(30)
        assert node.proc.returncode != 0
        assert f"http_host:http_port 127.0.0.1:{port} cannot be served" in node.output(), node.output()[-2000:]
    finally:
        taken.close()
