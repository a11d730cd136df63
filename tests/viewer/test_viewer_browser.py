"""The viewer page in a real browser (headless Chromium + SwiftShader WebGL) against a real
uvicorn server: it loads cleanly, draws the face, follows the sliders, switches LOD and
round-trips a saved pose. Screenshots go to ``test-artifacts/viewer/`` at the repo root."""

from __future__ import annotations

import contextlib
import http.client
import io
import json
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import uvicorn
from PIL import Image
from playwright.sync_api import sync_playwright

from dnarig.rigs.demo_head import demo_head
from dnarig.rigs.synth import synthesize
from dnarig.viewer import create_app
from dnarig.viewer.server import UVICORN_OPTIONS

ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts" / "viewer"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
JAW, SMILE = "CTRL_C_jaw.ty", ("CTRL_L_mouth_cornerPull.ty", "CTRL_R_mouth_cornerPull.ty")


@contextlib.contextmanager
def serving(dna, **options):
    """(base URL, app) of a uvicorn server for ``dna`` (``create_app`` ``options``) on a free
    port, in a background thread."""
    app = create_app(dna, **options)
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(64)
    srv = uvicorn.Server(uvicorn.Config(app, log_level="warning", **UVICORN_OPTIONS))
    thread = threading.Thread(target=srv.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not srv.started:
        time.sleep(0.02)
    try:
        yield f"http://127.0.0.1:{sock.getsockname()[1]}", app
    finally:
        srv.should_exit = True
        thread.join(10)


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium for the module's pages."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


@contextlib.contextmanager
def browser_page(browser, url: str):
    """A loaded page (with ``.errors``, the console errors it logged) of the board at ``url``."""
    pg = browser.new_page(viewport={"width": 1280, "height": 760}, accept_downloads=True)
    errors: list = []
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(url + "/")
    pg.wait_for_function("window.dnarigViewer && window.dnarigViewer.ready && window.dnarigViewer.framesApplied > 0 "
                         "&& window.dnarigViewer.idle()", timeout=120_000)
    pg.errors = errors
    try:
        yield pg
    finally:
        pg.close()


@pytest.fixture(scope="module")
def server():
    with serving(demo_head()) as s:
        yield s


@pytest.fixture(scope="module")
def page(browser, server):
    with browser_page(browser, server[0]) as pg:
        yield pg


def settled(page, frames_before: int = -1) -> None:
    """Wait for a frame after ``frames_before`` to be applied and for the page to be idle (every
    change sent, answered, applied and drawn), then for two more animation frames (presented)."""
    page.wait_for_function(f"window.dnarigViewer.framesApplied > {frames_before} && window.dnarigViewer.idle()")
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def canvas_pixels(page, name: str) -> np.ndarray:
    png = page.locator("#canvas").screenshot()
    (ARTIFACTS / f"{name}.png").write_bytes(png)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), np.int16)


def set_slider(page, name: str, value: float) -> None:
    frames = page.evaluate("window.dnarigViewer.framesApplied")
    page.locator(f'.slider[data-name="{name}"] input').fill(str(value))
    page.wait_for_function(f"window.dnarigViewer.values[{json.dumps(name)}] === {value}")
    page.wait_for_function(f"window.dnarigViewer.lastSummary.raw.length > 0 || {value} === 0")
    settled(page, frames)


def test_page_loads_and_draws_the_face(page):
    pixels = canvas_pixels(page, "neutral")
    assert page.errors == []
    colours = len(np.unique(pixels.reshape(-1, 3), axis=0))
    assert colours > 50 and pixels.std() > 10  # shaded geometry, not a blank clear colour
    assert page.locator(".group").count() >= 4
    assert page.locator(".slider").count() == len(page.evaluate("window.dnarigViewer.rig.controls"))


def test_changes_are_drawn_at_half_resolution_then_sharp(page):
    """On a software GL a pose change is drawn at half the drawing-buffer size, and once the
    page is idle the view has been redrawn at the canvas's full size (CSS size x pixel ratio)."""
    reduced = page.evaluate("window.dnarigViewer.reducedFrames")
    set_slider(page, JAW, 0.37)
    full = page.evaluate("(() => { const c = document.querySelector('#canvas'); return [c.width, c.height, "
                         "Math.floor(c.parentElement.clientWidth * devicePixelRatio), "
                         "Math.floor(c.parentElement.clientHeight * devicePixelRatio)]; })()")
    assert page.evaluate("window.dnarigViewer.reducedFrames") > reduced
    assert full[:2] == full[2:] and min(full) > 100
    half = page.evaluate("window.dnarigViewer.reducedSize")
    assert abs(half[0] - full[2] / 2) <= 1 and abs(half[1] - full[3] / 2) <= 1


@pytest.mark.parametrize("controls, name", [({JAW: 1.0}, "jaw-open"), ({SMILE[0]: 1.0, SMILE[1]: 1.0}, "smile")])
def test_slider_moves_the_mouth(page, server, controls, name):
    board = server[1].state.board
    moved = np.linalg.norm(board.evaluate(controls, 0).positions - board.evaluate({}, 0).positions, axis=1)
    mouth = np.flatnonzero(moved > 0.05 * moved.max()).tolist()
    page.click("#reset-all")
    page.wait_for_function("window.dnarigViewer.lastSummary.raw.length === 0")
    settled(page)
    before = canvas_pixels(page, f"{name}-before")
    for control, value in controls.items():
        set_slider(page, control, value)
    after = canvas_pixels(page, name)
    page.screenshot(path=str(ARTIFACTS / f"{name}-board.png"))  # the whole board, for people to look at
    box = page.evaluate("(i) => window.dnarigViewer.projectBox(i)", mouth)
    scale = before.shape[1] / page.evaluate("document.getElementById('canvas').getBoundingClientRect().width")
    y0, y1 = int(box["y0"] * scale), int(np.ceil(box["y1"] * scale)) + 1
    x0, x1 = int(box["x0"] * scale), int(np.ceil(box["x1"] * scale)) + 1
    changed = np.abs(after - before).sum(axis=2) > 24
    assert changed[y0:y1, x0:x1].sum() > 100  # the mouth region was redrawn differently
    summary = page.evaluate("window.dnarigViewer.lastSummary")
    expected = board.evaluate(controls, 0).summary
    for key in ("raw", "psd", "blend_shapes", "animated_maps", "joints"):
        assert summary[key] == expected[key]
    shown = page.locator("#panel-raw td").all_inner_texts()
    assert {n for n, _ in expected["raw"]} <= set(shown)
    assert page.errors == []
    latencies = page.evaluate("window.dnarigViewer.stats.latencies")
    print(f"{name}: slider-to-frame latency samples (ms): {[round(x) for x in latencies[-len(controls):]]}")


def test_lod_switch_changes_the_vertex_count(page, server):
    board = server[1].state.board
    for lod in (1, 2, 0):
        frames = page.evaluate("window.dnarigViewer.framesApplied")
        page.select_option("#lod", str(lod))
        settled(page, frames)
        page.wait_for_function(f"window.dnarigViewer.lastSummary.lod === {lod}")
        assert page.evaluate("window.dnarigViewer.vertexCount") == board.lod_meshes(lod).vertex_count
        assert page.evaluate("window.dnarigViewer.lastSummary.vertex_count") == board.lod_meshes(lod).vertex_count
        canvas_pixels(page, f"lod{lod}")
    assert len({board.lod_meshes(lod).vertex_count for lod in range(3)}) == 3


def test_skeleton_toggle_draws_lines(page):
    before = canvas_pixels(page, "no-skeleton")
    frames = page.evaluate("window.dnarigViewer.framesApplied")
    page.check("#skeleton")
    settled(page, frames)
    after = canvas_pixels(page, "skeleton")
    assert (np.abs(after - before).sum(axis=2) > 24).sum() > 50
    frames = page.evaluate("window.dnarigViewer.framesApplied")
    page.uncheck("#skeleton")
    settled(page, frames)


def test_saved_pose_reloads_to_identical_values(page, tmp_path):
    set_slider(page, JAW, 0.37)
    set_slider(page, SMILE[0], 0.81)
    saved = page.evaluate("({...window.dnarigViewer.values})")
    with page.expect_download() as dl:
        page.click("#pose-save")
    path = ARTIFACTS / "pose.json"
    dl.value.save_as(path)
    doc = json.loads(path.read_text())
    assert doc["controls"] == {k: v for k, v in saved.items() if v != 0}
    page.click("#reset-all")
    page.wait_for_function("window.dnarigViewer.lastSummary.raw.length === 0")
    settled(page)
    assert all(v == 0 for v in page.evaluate("Object.values(window.dnarigViewer.values)"))
    frames = page.evaluate("window.dnarigViewer.framesApplied")
    page.set_input_files("#pose-load", str(path))
    page.wait_for_function(f"window.dnarigViewer.values[{json.dumps(JAW)}] === 0.37")
    settled(page, frames)
    assert page.evaluate("({...window.dnarigViewer.values})") == saved
    assert page.locator(f'.slider[data-name="{JAW}"] input').input_value() == "0.37"
    assert page.errors == []


def test_raw_traversal_request_is_refused(server):
    host, port = server[0].removeprefix("http://").split(":")
    for path in ("/static/../server.py", "/static/../../rig.py", "/static/%2e%2e/server.py"):
        conn = http.client.HTTPConnection(host, int(port), timeout=10)
        conn.request("GET", path)  # sent as written, without client-side normalisation
        r = conn.getresponse()
        assert r.status == 404 and b"def " not in r.read()
        conn.close()


def test_clip_scrub_and_glb_export(page, tmp_path):
    clip = tmp_path / "talk.csv"
    clip.write_text(f"# fps=10\nframe,{JAW},{SMILE[0]}\n0,0,0\n1,0.5,0.25\n2,1,0.75\n")
    frames = page.evaluate("window.dnarigViewer.framesApplied")
    page.set_input_files("#clip-load", str(clip))
    page.wait_for_function("document.getElementById('clip-frame').textContent === '1 / 3'")
    settled(page, frames)
    frames = page.evaluate("window.dnarigViewer.framesApplied")
    page.locator("#clip-scrub").fill("2")
    page.wait_for_function(f"window.dnarigViewer.values[{json.dumps(JAW)}] === 1")
    settled(page, frames)
    assert page.evaluate(f"window.dnarigViewer.values[{json.dumps(SMILE[0])}]") == 0.75
    canvas_pixels(page, "clip-frame-3")
    finished = page.evaluate("window.dnarigViewer.playbacksFinished")
    page.click("#clip-play")
    # only the end of a playback counts it: the 'Play' label is there before playback starts too
    page.wait_for_function(f"window.dnarigViewer.playbacksFinished === {finished + 1}", timeout=20000)
    assert page.locator("#clip-play").inner_text() == "Play"
    assert page.locator("#clip-frame").inner_text() == "3 / 3"  # played through to the end
    with page.expect_download() as dl:
        page.click("#export-glb")
    path = ARTIFACTS / "clip.glb"
    dl.value.save_as(path)
    assert path.read_bytes()[:4] == b"glTF"
    assert page.errors == []


def test_metahuman_scale_head(browser):
    """The board on the synthetic MetaHuman-scale head (24,049-vertex head mesh, 174 controls)."""
    dna = synthesize("metahuman-head", seed=0, geometry=True)
    with serving(dna) as (url, app), browser_page(browser, url) as pg:
        assert pg.locator(".slider").count() == len(dna.definition.gui_control_names)
        before = canvas_pixels(pg, "metahuman-neutral")
        assert before.std() > 10
        set_slider(pg, JAW, 1.0)
        after = canvas_pixels(pg, "metahuman-jaw-open")
        pg.screenshot(path=str(ARTIFACTS / "metahuman-board.png"))
        assert (np.abs(after - before).sum(axis=2) > 24).sum() > 100
        expected = app.state.board.evaluate({JAW: 1.0}, 0).summary
        summary = pg.evaluate("window.dnarigViewer.lastSummary")
        assert summary["raw"] == expected["raw"] and summary["blend_shapes"] == expected["blend_shapes"]
        assert pg.errors == []
