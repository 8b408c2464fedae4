"""Contract of the `openai` reasoner backend against a local OpenAI-compatible HTTP stub (127.0.0.1)."""
import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np
import pytest

from disco_core.perception.fusion import SceneParams
from disco_core.perception.pipeline import capture
from disco_core.reasoning.openai_backend import ACTION_PROMPTS, SYSTEM_PROMPT, OpenAIConfig, OpenAIReasoner
from disco_core.reasoning.types import SceneInput, SceneObject
from perception_synth import SCENE, frames


class Stub:
    """Scripted replies: a list of (status, body-or-callable) consumed per request; the last repeats."""

    def __init__(self):
        self.script = []
        self.requests = []
        self.delay = 0.0

    def reply(self, body):
        i = min(len(self.requests) - 1, len(self.script) - 1)
        status, payload = self.script[i]
        if callable(payload):
            payload = payload(body)
        return status, payload


@pytest.fixture(scope="module")
def server():
    stub = Stub()

    class H(BaseHTTPRequestHandler):
        def log_message(self, *a):
            pass

        def do_POST(self):
            n = int(self.headers.get("Content-Length", 0))
            body = json.loads(self.rfile.read(n))
            stub.requests.append(dict(path=self.path, body=body, auth=self.headers.get("Authorization")))
            if stub.delay:
                time.sleep(stub.delay)
            status, payload = stub.reply(body)
            data = json.dumps(payload).encode()
            try:
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)
            except (BrokenPipeError, ConnectionResetError):
                pass

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), H)
    t = threading.Thread(target=httpd.serve_forever, daemon=True)
    t.start()
    yield stub, f"http://127.0.0.1:{httpd.server_address[1]}/v1"
    httpd.shutdown()


@pytest.fixture(scope="module")
def scene():
    res, views = capture(frames(SCENE), SceneParams(), stride=1)
    objs = [SceneObject(o.id, o.points, o.colors, "bottle" if o.points[:, 2].max() > 0.15 else "can", o.color)
            for o in res.objects]
    return SceneInput(objs, views, res.table_height)


def chat(content):
    return {"choices": [{"message": {"role": "assistant", "content": content}}]}


def marks_for(scene, p, convention="unit", sizes=None):
    """The reply a perfect VLM would give for base point p, in a model family's convention."""
    kp = {"step": "grasp the bottle side", "part": "body"}
    for name in ("front", "left", "top"):
        v = scene.views[name]
        u, vv = v.point_to_norm(p[None])[0][0]
        if convention == "unit":
            kp[name] = {"x": u, "y": vv}
        elif convention == "permille":
            kp[name] = {"x": 1000 * u, "y": 1000 * (1 - vv)}
        elif convention == "pixels":
            w, h = v.roi[2], v.roi[3]
            kp[name] = {"x": u * w, "y": (1 - vv) * h}
    return {"key_steps": ["move to the red bottle", "grasp its side"], "target_object": "red bottle",
            "keypoints": [kp]}


def target_point(scene):
    cx, cy, r, h, _ = SCENE[0]
    return np.array([cx + r, cy, 0.10])  # bottle wall facing the front camera


def make(url, **kw):
    cfg = OpenAIConfig(base_url=url, timeout=kw.pop("timeout", 5.0), max_retries=kw.pop("max_retries", 1),
                       backoff=0.01, api_key="sk-test", **kw)
    return OpenAIReasoner(cfg)


def test_valid_structured_reply_gives_the_keyframe_and_request_carries_images_and_prompts(server, scene):
    stub, url = server
    stub.requests.clear()
    p = target_point(scene)
    stub.script = [(200, chat(json.dumps(marks_for(scene, p))))]
    r = make(url).reason("grasp the red bottle on its front side", scene)
    assert r.ok, r.message
    assert np.linalg.norm(r.keyframes[0].position - p) < 0.01
    assert r.target.color == "red" and r.backend == "openai" and "red bottle" in r.raw_reply
    req = stub.requests[-1]
    assert req["path"] == "/v1/chat/completions" and req["auth"] == "Bearer sk-test"
    body = req["body"]
    assert body["response_format"]["type"] == "json_schema"
    sys_msg, user = body["messages"]
    assert sys_msg["content"] == SYSTEM_PROMPT
    texts = " ".join(c["text"] for c in user["content"] if c["type"] == "text")
    imgs = [c for c in user["content"] if c["type"] == "image_url"]
    assert len(imgs) == 3 and all(c["image_url"]["url"].startswith("data:image/png;base64,") for c in imgs)
    for prompt in ACTION_PROMPTS:
        assert prompt in texts
    assert "grasp the red bottle on its front side" in texts


@pytest.mark.parametrize("model,conv", [("Qwen3-VL-8B-Instruct", "permille"), ("qwen2.5-vl-7b", "pixels")])
def test_model_family_coordinate_conventions(server, scene, model, conv):
    stub, url = server
    stub.requests.clear()
    p = target_point(scene)
    reply = marks_for(scene, p, conv)
    for kp in reply["keypoints"]:
        kp.pop("position", None)
    stub.script = [(200, chat(json.dumps(reply)))]
    r = make(url, model=model).reason("grasp the red bottle", scene)
    assert r.ok, r.message
    assert np.linalg.norm(r.keyframes[0].position - p) < 0.01


def test_schema_rejected_falls_back_to_json_mode_then_text(server, scene):
    stub, url = server
    stub.requests.clear()
    p = target_point(scene)
    text = "Sure. ```json\n" + json.dumps(marks_for(scene, p)) + "\n```"
    stub.script = [(400, {"error": {"message": "response_format json_schema is not supported"}}),
                   (400, {"error": {"message": "response_format json_object is not supported"}}),
                   (200, chat(text))]
    r = make(url).reason("grasp the red bottle", scene)
    assert r.ok, r.message
    modes = [q["body"].get("response_format", {}).get("type") for q in stub.requests]
    assert modes == ["json_schema", "json_object", None]
    assert np.linalg.norm(r.keyframes[0].position - p) < 0.01


def test_malformed_json_is_a_backend_failure(server, scene):
    stub, url = server
    stub.requests.clear()
    stub.script = [(200, chat('{"keypoints": [{"front": {"x": 0.4, "y": '))]
    r = make(url).reason("grasp the red bottle", scene)
    assert r.error_code == "REASONER_BACKEND_FAILURE" and not r.keyframes
    assert "parse" in r.message


def test_out_of_range_coordinates_are_an_invalid_keyframe(server, scene):
    stub, url = server
    p = target_point(scene)
    reply = marks_for(scene, p)
    reply["keypoints"][0]["front"] = {"x": 1.7, "y": 0.4}
    stub.script = [(200, chat(json.dumps(reply)))]
    r = make(url).reason("grasp the red bottle", scene)
    assert r.error_code == "INVALID_KEYFRAME" and not r.keyframes and "front" in r.message
    # in range, but in mid-air far from every object
    reply = {"key_steps": ["x"], "target_object": "bottle",
             "keypoints": [{"step": "", "part": "", "position": {"x": 0.5, "y": 0.95, "z": 0.5}}]}
    stub.script = [(200, chat(json.dumps(reply)))]
    r = make(url).reason("grasp the red bottle", scene)
    assert r.error_code == "INVALID_KEYFRAME" and "from the nearest object" in r.message


def test_timeout_is_retried_a_bounded_number_of_times(server, scene):
    stub, url = server
    stub.requests.clear()
    stub.script = [(200, chat("{}"))]
    stub.delay = 0.6
    try:
        r = make(url, timeout=0.2, max_retries=2).reason("grasp the red bottle", scene)
    finally:
        stub.delay = 0.0
    assert r.error_code == "TIMEOUT" and not r.keyframes
    time.sleep(0.7)  # let the stub finish the abandoned requests
    assert len(stub.requests) == 3  # 1 try + 2 retries


def test_http_500_image_not_supported_is_reported_without_retrying(server, scene):
    stub, url = server
    stub.requests.clear()
    stub.script = [(500, {"error": {"message": "image input is not supported by this model"}})]
    r = make(url, max_retries=3).reason("grasp the red bottle", scene)
    assert r.error_code == "REASONER_BACKEND_FAILURE" and "image input" in r.message
    assert len(stub.requests) == 1


def test_server_errors_are_retried_then_succeed(server, scene):
    stub, url = server
    stub.requests.clear()
    p = target_point(scene)
    stub.script = [(503, {"error": {"message": "overloaded"}}), (200, chat(json.dumps(marks_for(scene, p))))]
    r = make(url, max_retries=2).reason("grasp the red bottle", scene)
    assert r.ok and len(stub.requests) == 2


def test_molmo_point_tags_are_parsed_in_percent():
    d = OpenAIReasoner.parse_reply('The handle: <point x="61.5" y="40.2" alt="handle">handle</point>')
    assert d["keypoints"][0]["front"] == {"x": 61.5, "y": 40.2}
    r = OpenAIReasoner(OpenAIConfig(model="allenai/Molmo-7B-D"))
    assert r.convention == "percent"
    assert np.allclose(r.to_unit({"x": 61.5, "y": 40.2}, (640, 480)), [0.615, 0.598])


def test_prompt_tells_the_vlm_how_to_read_composed_references(server, scene):
    from disco_core.reasoning.openai_backend import PAPER_SYSTEM_PROMPT, REFERENCE_RULES, RESPONSE_SCHEMA

    assert SYSTEM_PROMPT.startswith(PAPER_SYSTEM_PROMPT) and REFERENCE_RULES in SYSTEM_PROMPT
    for words in ("behind the robot", "excluded_objects", "one object at a time", "second bottle from the right"):
        assert words in SYSTEM_PROMPT
    assert {"excluded_objects", "reference"} <= set(RESPONSE_SCHEMA["required"])


def test_vlm_exclusions_are_reported_and_a_key_point_on_an_excluded_object_is_refused(server, scene):
    stub, url = server
    bottle = next(o for o in scene.objects if o.label == "bottle")
    reply = marks_for(scene, target_point(scene)) | {
        "reference": "the bottle", "excluded_objects": [{"object": f"#{bottle.id} bottle", "reason": "asked"}]}
    stub.script = [(200, chat(json.dumps(reply)))]
    r = make(url).reason("grasp the bottle", scene)
    assert r.error_code == "INVALID_KEYFRAME" and "excludes" in r.message
    # the word rules exclude it too, whatever the reply says
    stub.script = [(200, chat(json.dumps(marks_for(scene, target_point(scene)))))]
    r = make(url).reason("grasp anything except the bottle", scene)
    assert r.error_code == "INVALID_KEYFRAME" and "bottle" in r.message


def test_a_plural_request_is_refused_before_any_call(server, scene):
    stub, url = server
    n = len(stub.requests)
    r = make(url).reason("grasp both bottles", scene)
    assert r.error_code == "UNSUPPORTED_INSTRUCTION" and not r.keyframes and len(stub.requests) == n


def test_an_approach_asked_in_words_adds_the_approach_keyframe(server, scene):
    """The VLM marks the point; 'from above' in the instruction adds the same TYPE_APPROACH
    keyframe the offline backend would (one reading of approach phrases for both)."""
    from disco_core.reasoning.types import TYPE_APPROACH

    stub, url = server
    p = target_point(scene)
    stub.script = [(200, chat(json.dumps(marks_for(scene, p))))]
    r = make(url).reason("grasp the red bottle from above", scene)
    assert r.ok, r.message
    assert [k.type for k in r.keyframes] == [0, TYPE_APPROACH]
    assert np.allclose(r.keyframes[1].direction, (0, 0, -1)) and np.allclose(r.keyframes[1].position, r.keyframes[0].position)
    stub.script = [(200, chat(json.dumps(marks_for(scene, p))))]
    assert [k.type for k in make(url).reason("grasp the red bottle", scene).keyframes] == [0]
