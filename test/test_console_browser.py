"""The operator console in a real Chromium (Debian's `chromium`, driven by Playwright) against the
whole simulated cell under `disco up`, with the console node started beside it:

- "hand me the mug", typed and executed: every stage's progress shows, the chosen grasp is drawn on
  a camera view, and the simulator's ground truth has the mug lifted;
- a goal naming a missing object shows NO_SUCH_OBJECT in words;
- a second goal stopped with the keyboard's STOP: the arm is still within 1 s (from /joint_states);
- a plan-only goal leaves the arm where it is and skips the execute stage, while a second console
  (expecting a node the cell lacks) shows the missing-node and the cell-busy banners.

Screenshots go to docs/console/ (committed; docs/console.md shows them).
"""
import os
import shutil
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from _console_net import free_port  # noqa: E402
from _cell_procs import start_sim_cell, stop_sim_cell, wait_for  # noqa: E402

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SHOTS = ROOT / "docs" / "console"
CHROMIUM = os.environ.get("DISCO_CHROMIUM", shutil.which("chromium") or "/usr/bin/chromium")
HAS_MODEL = (ROOT / "models" / "grasp_diffusion").is_dir()

sync_api = pytest.importorskip("playwright.sync_api", reason="Python playwright is not installed")
if not os.path.exists(CHROMIUM):
    pytest.skip(f"no Chromium at {CHROMIUM} (Debian: apt-get install chromium)", allow_module_level=True)


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    # stage timeouts with room for a machine loaded by other work (the reasoner's first call loads its embedder)
    c = start_sim_cell(tmp_path_factory.mktemp("cell"), "test_console_browser",
                       {"reason_timeout": 180.0, "sample_timeout": 60.0})
    c.console_port = free_port()
    c.node("console", "disco_ros.nodes.console", param_file="config/console.yaml",
           params=[f"http_port:={c.console_port}", f"foxglove_port:={free_port()}", "goal_seed:=0",
                   "use_sim_time:=true"])
    assert wait_for(lambda: "console on http://" in c.log("console"), 60), c.log("console")
    yield c
    stop_sim_cell(c)


@pytest.fixture(scope="module")
def page(cell):
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        pg = browser.new_page(viewport={"width": 1400, "height": 900})
        pg.set_default_timeout(30_000)
        pg.goto(f"http://127.0.0.1:{cell.console_port}/")
        # the three cameras stream once the page is connected
        until(pg, "document.querySelectorAll('.cam img[src]').length === 3 && "
                  "[...document.querySelectorAll('.cam img')].every(i => i.naturalWidth > 0)", 60)
        yield pg
        browser.close()


def until(page, js, timeout_s=30.0):
    """Poll a JS expression in the page until it is truthy (the page's CSP forbids the string
    eval that Playwright's wait_for_function uses; evaluate() goes through the debugger)."""
    ok = wait_for(lambda: page.evaluate(f"() => !!({js})"), timeout_s, step=0.05)
    assert ok, f"not true within {timeout_s} s: {js}"


def send(page, instruction, button="#execute"):
    page.fill("#instruction", instruction)
    n = len(page.query_selector_all("#history li"))
    page.click(button)
    return n


def wait_result(page, history_before, timeout_s=300):
    until(page, f"document.querySelectorAll('#history li').length > {history_before}", timeout_s)
    return page.get_attribute("#result", "data-code"), page.inner_text("#result")


def shot(page, name):
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / name), full_page=True)


@pytest.mark.skipif(not HAS_MODEL, reason="models/grasp_diffusion checkpoint not committed yet")
def test_hand_me_the_mug_shows_every_stage_and_the_grasp_and_lifts_it(cell, page):
    cell.client.reset_scene(seed=5, families=["mug"])
    z0 = cell.client.ground_truth().objects[0].pose.position.z
    n = send(page, "hand me the mug")
    # progress while it runs: a stage marked running, the STOP button there all along
    page.wait_for_selector("#stages li[data-state=running]", timeout=30_000)
    code, text = wait_result(page, n)
    assert code == "SUCCESS", text
    # every stage's feedback reached the page (its start time is shown in the bar)
    reached = page.eval_on_selector_all("#stages li", "els => els.map(e => [e.dataset.stage, e.dataset.reached])")
    assert wait_for(lambda: all(r is not None for _s, r in page.eval_on_selector_all(
        "#stages li", "els => els.map(e => [e.dataset.stage, e.dataset.reached])")), 10), reached
    states = page.eval_on_selector_all("#stages li", "els => els.map(e => e.dataset.state)")
    assert states == ["done"] * 5, states
    # the chosen grasp is drawn inside at least one camera image
    until(page, "[...document.querySelectorAll('.cam')].some(c => +(c.dataset.chosen || 0) > 0)", 15)
    drawn = page.eval_on_selector_all(".cam", "els => els.map(e => [e.dataset.camera, +(e.dataset.chosen||0)])")
    assert sum(k for _c, k in drawn) >= 4, drawn
    after = cell.client.ground_truth().objects[0].pose.position.z
    assert after - z0 >= 0.05, (z0, after)
    shot(page, "hand_me_the_mug.png")


def test_a_missing_object_shows_no_such_object_in_words(cell, page):
    cell.client.reset_scene(seed=2, families=["mug"])
    n = send(page, "grasp the banana")
    code, text = wait_result(page, n, 120)
    assert code == "NO_SUCH_OBJECT" and "NO_SUCH_OBJECT" in text and "banana" in text, text
    assert "NO_SUCH_OBJECT" in page.inner_text("#history li:first-child")
    # the last goal's grasp is not drawn on this one's scene
    until(page, "[...document.querySelectorAll('.cam')].every(c => +(c.dataset.chosen || 0) === 0)", 5)
    shot(page, "no_such_object.png")


def _joint_trace(cell, until):
    """(t, q (7,)) samples of /joint_states every 20 ms until time `until`."""
    trace = []
    while time.time() < until:
        j = cell.client.joints
        if j is not None:
            trace.append((j[0], np.array([j[2][j[1].index(f"panda_joint{i}")] for i in range(1, 8)])))
        time.sleep(0.02)
    return trace


@pytest.mark.skipif(not HAS_MODEL, reason="models/grasp_diffusion checkpoint not committed yet")
def test_stop_from_the_keyboard_holds_the_arm_within_a_second(cell, page):
    cell.client.reset_scene(seed=11, families=["bottle"])
    q0 = wait_for(lambda: cell.client.arm_q(), 20)
    n = send(page, "pick up the bottle")
    page.wait_for_selector("#stages li[data-stage=execute][data-state=running]", timeout=120_000)
    moved = lambda: (q := cell.client.arm_q()) is not None and float(np.max(np.abs(q - q0))) > 0.02  # noqa: E731
    assert wait_for(moved, 30), "the arm never moved"
    page.focus("#stop")
    t_stop = time.time()
    page.keyboard.press("Escape")
    trace_box = []
    t = threading.Thread(target=lambda: trace_box.extend(_joint_trace(cell, t_stop + 3.0)))
    t.start()
    code, text = wait_result(page, n, 60)
    t.join()
    assert code == "CANCELLED", text
    q_end = trace_box[-1][1]
    moving = [ts for ts, q in trace_box if float(np.max(np.abs(q - q_end))) > 2e-3]
    still_from = max(moving, default=t_stop)
    print(f"STOP pressed -> arm still after {max(0.0, still_from - t_stop):.2f} s (/joint_states)")
    assert still_from - t_stop < 1.0, f"arm still moving {still_from - t_stop:.2f} s after STOP"
    shot(page, "stopped.png")


@pytest.mark.skipif(not HAS_MODEL, reason="models/grasp_diffusion checkpoint not committed yet")
def test_plan_only_and_the_banners_of_a_second_console(cell, page):
    port = free_port()
    cell.start("console_2", [sys.executable, "-m", "disco_ros.nodes.console", "--ros-args", "-r", "__node:=console_2",
                             "-p", f"http_port:={port}", "-p", "foxglove_enabled:=false",
                             "-p", "expected_nodes:=[orchestrator, ghost_node]"])
    assert wait_for(lambda: "console on http://" in cell.log("console_2"), 60), cell.log("console_2")
    other = page.context.browser.new_page(viewport={"width": 1400, "height": 900})
    other.goto(f"http://127.0.0.1:{port}/")
    until(other, "document.getElementById('banners').textContent.includes('node missing: ghost_node')", 30)
    cell.client.reset_scene(seed=9, families=["mug"])
    q0 = wait_for(lambda: cell.client.arm_q(), 20)
    n = send(page, "grasp the mug", button="#plan")
    busy = "document.getElementById('banners').textContent.includes('cell busy: a goal is running')"
    until(other, busy, 60)
    shot(other, "banners.png")      # the busy banner may be gone by the time it is taken: the goal is short
    code, text = wait_result(page, n)
    assert code == "SUCCESS" and "planned" in text, text
    states = page.eval_on_selector_all("#stages li", "els => els.map(e => e.dataset.state)")
    assert states == ["done"] * 4 + ["skipped"], states
    q1 = wait_for(lambda: cell.client.arm_q(), 10)
    assert float(np.max(np.abs(q1 - q0))) < 1e-3, "a plan-only goal moved the arm"
    other.close()
