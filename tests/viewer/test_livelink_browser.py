"""The face board page follows Live Link Face packets: the real capture replayed to a real uvicorn
server at its own timing moves the page's sliders (headless Chromium)."""

from __future__ import annotations

import socket
import time

from dnarig.exchange.takes.livelinkface import decode_packet
from dnarig.rigs.demo_head import demo_head
from test_livelink import _packets
from test_viewer_browser import browser, browser_page, serving  # noqa: F401  (the module's Chromium fixture)


def test_the_page_sliders_follow_the_packets(browser):  # noqa: F811
    with serving(demo_head(), livelink_port=0) as (url, app):
        live = app.state.livelink
        packets = _packets()
        frames = [decode_packet(p) for p in packets]
        with browser_page(browser, url) as page, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            start, t0 = time.monotonic(), frames[0].time
            for k, (packet, frame) in enumerate(zip(packets, frames)):
                delay = (frame.time - t0) - (time.monotonic() - start)
                if delay > 0:
                    time.sleep(delay)
                tx.sendto(packet, ("127.0.0.1", live.port))
                if k % 45 == 44:
                    page.wait_for_function(f"window.dnarigViewer.liveSeq >= {k + 1}", timeout=30_000)
                    shown = page.evaluate("window.dnarigViewer.values['CTRL_C_jaw.ty']")
                    assert abs(shown - live.controls["CTRL_C_jaw.ty"]) < 1e-6, (k, shown)
            page.wait_for_function(f"window.dnarigViewer.liveSeq === {len(packets)}", timeout=30_000)
            values = page.evaluate("window.dnarigViewer.values")
            for name, value in live.controls.items():
                assert abs(values[name] - value) < 1e-6, name
            assert page.errors == []
