"""The face board's layers panel in a real browser: the demo timeline's layers listed with
enable, weight and solo, scrubbing and playing the clock, and reaction buttons; plus the
panel's HTTP checks."""

from __future__ import annotations

import json

import pytest
from starlette.testclient import TestClient

from dnarig.rigs.demo_head import demo_head
from dnarig.viewer import create_app
from viewer.test_viewer_browser import browser, browser_page, serving  # noqa: F401 (the browser fixture)

BROW, LIDS, RAISE, JAW = "CTRL_L_brow_down.ty", "CTRL_L_eye_blink.ty", "CTRL_L_brow_raiseIn.ty", "CTRL_C_jaw.ty"
NAMES = ["take", "happy", "calm", "blinks", "gaze", "flashlight"]  # src/dnarig/anim/data/demo_timeline.json


@pytest.fixture(scope="module")
def page(browser):  # noqa: F811
    with serving(demo_head()) as (url, _app), browser_page(browser, url) as pg:
        pg.wait_for_function("window.dnarigLayers && window.dnarigLayers.ready")
        yield pg


def value_is(page, name: str, expected: float) -> None:
    page.wait_for_function(f"Math.abs(window.dnarigViewer.values[{json.dumps(name)}] - {expected}) < 1e-6")


def test_panel_lists_the_layers_and_reactions(page):
    assert page.locator("#layers-table .layer-name").all_inner_texts() == NAMES
    assert page.locator("#layers-table .layer-enabled").count() == 6
    assert page.locator("#layers-table .layer-solo").count() == 6
    reactions = page.locator("#layers-reactions button").evaluate_all("bs => bs.map(b => b.dataset.reaction)")
    assert reactions[:2] == ["light", "startle"] and "happy" in reactions and "neutral" in reactions


def test_solo_weight_reaction_enable_and_play(page):
    # flashlight alone, 4.8 s: the light event of 4.2 s holds (attack 0.12 s, hold 1 s) at intensity 0.9
    page.locator('tr[data-layer="5"] .layer-solo').check()
    page.locator("#layers-time").fill("4.8")
    value_is(page, BROW, 0.6 * 0.9)
    value_is(page, LIDS, 0.45 * 0.9)
    value_is(page, JAW, 0.0)  # the take is not soloed
    page.locator('tr[data-layer="5"] .layer-weight').fill("0.5")
    value_is(page, BROW, 0.6 * 0.9 * 0.5)
    page.click('#layers-reactions button[data-reaction="startle"]')  # a startle at 4.8 s
    page.wait_for_function("window.dnarigLayers.events.length === 1 && window.dnarigLayers.events[0].at === 4.8")
    page.locator("#layers-time").fill("5.0")  # 0.2 s later: past its 0.06 s attack, in its 0.3 s hold
    value_is(page, RAISE, 0.8)
    value_is(page, BROW, 0.6 * 0.9 * 0.5)
    page.locator('tr[data-layer="5"] .layer-enabled').uncheck()
    value_is(page, BROW, 0.0)
    value_is(page, RAISE, 0.8)  # reactions from the buttons are not solo'd away
    page.locator('tr[data-layer="5"] .layer-solo').uncheck()
    shown = page.evaluate("window.dnarigLayers.framesShown")
    page.click("#layers-play")
    page.wait_for_function(f"window.dnarigLayers.framesShown >= {shown + 3} && window.dnarigLayers.time > 5.1")
    page.click("#layers-play")
    assert page.locator("#layers-play").inner_text() == "Play"
    assert page.errors == [] and page.evaluate("window.dnarigLayers.errors") == []


def test_frame_requests_are_checked():
    client = TestClient(create_app(demo_head()))
    info = client.get("/api/layers").json()
    assert [l["name"] for l in info["layers"]] == NAMES and info["duration"] == 6.0
    states = [{"enabled": True, "weight": 1.0, "solo": False}] * 6
    ok = client.post("/api/layers/frame", json={"time": 4.8, "layers": states, "events": []})
    assert ok.status_code == 200 and ok.json()["controls"][BROW] > 0.54
    for body, words in [({"time": -1, "layers": states}, "time"), ({"time": 1, "layers": states[:2]}, "6 layers"),
                        ({"time": 1, "layers": states, "events": [{"event": "sneeze", "at": 1}]}, "event 0"),
                        ({"time": 1, "layers": [dict(states[0], weight=2)] + states[1:]}, "weight")]:
        r = client.post("/api/layers/frame", json=body)
        assert r.status_code == 400 and words in r.json()["error"]
