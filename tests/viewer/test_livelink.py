"""``dnarig view --livelink-port``: the real packet capture replayed to 127.0.0.1 at its own timing
drives the board; malformed packets are counted and dropped."""

from __future__ import annotations

import gzip
import socket
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from starlette.testclient import TestClient

from dnarig.anim.calibration import calibrate
from dnarig.anim.take import Take
from dnarig.exchange.takes.livelinkface import PACKET_CHANNELS, decode_packet
from dnarig.rigs.demo_head import demo_head
from dnarig.viewer import create_app

CAPTURE = Path(__file__).resolve().parents[1] / "data" / "anim" / "llv_dao.gesichter"
WARMUP = 60  # packets the live calibration collects before it applies (LiveLink's default)


def _packets() -> list:
    data = gzip.decompress(CAPTURE.read_bytes())
    (count,) = struct.unpack(">I", data[1:5])
    out, pos = [], 5
    for _ in range(count):
        (size,) = struct.unpack(">I", data[pos:pos + 4])
        out.append(data[pos + 4:pos + 4 + size])
        pos += 4 + size
    return out


def _wait(client: TestClient, seq: int, timeout: float = 10.0) -> dict:
    """The server's live state once it has applied packet number ``seq`` (waits on state)."""
    end = time.monotonic() + timeout
    while True:
        state = client.get("/api/livelink").json()
        if state["seq"] >= seq or time.monotonic() > end:
            return state


def test_replayed_capture_drives_the_board_and_bad_packets_are_dropped():
    packets = _packets()
    frames = [decode_packet(p) for p in packets]
    jaw, blink, wide = (PACKET_CHANNELS.index(n) for n in ("JawOpen", "EyeBlinkLeft", "EyeWideLeft"))
    app = create_app(demo_head(), livelink_port=0)
    with TestClient(app) as client, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        live = app.state.livelink
        address = ("127.0.0.1", live.port)
        start, t0 = time.monotonic(), frames[0].time
        seen = []
        for k, (packet, frame) in enumerate(zip(packets, frames)):
            delay = (frame.time - t0) - (time.monotonic() - start)  # the capture's own timing
            if delay > 0:
                time.sleep(delay)
            tx.sendto(packet, address)
            if k % 10 == 0:
                tx.sendto(b"\x06garbage", address)  # malformed: counted, dropped, server unharmed
                tx.sendto(packet[:-7], address)
            state = _wait(client, k + 1)
            assert state["seq"] == k + 1
            seen.append(state["controls"])
        assert state["packets"] == len(packets) and state["dropped"] == 2 * 18
        # before the calibration is ready the board shows the packet's curves as they are
        for k in range(0, WARMUP, 7):
            assert seen[k]["CTRL_C_jaw.ty"] == pytest.approx(min(max(frames[k].values[jaw], 0), 1), abs=1e-6)
            lid = frames[k].values[blink] - frames[k].values[wide]  # blink closes, wide opens: one control
            assert seen[k]["CTRL_L_eye_blink.ty"] == pytest.approx(min(max(lid, 0), 1), abs=1e-6)
        # then through the calibration ``dnarig take`` uses, from the first 60 packets
        first = np.array([f.values for f in frames[:WARMUP]])
        names = tuple(n[0].lower() + n[1:] for n in PACKET_CHANNELS)
        cal = calibrate(Take(names, first, np.arange(WARMUP) / 60, np.ones(WARMUP, bool), 60.0), "auto")
        for k in range(WARMUP, len(frames), 11):
            expected = (frames[k].values[jaw] - cal.neutral[jaw]) * cal.gain[jaw]
            assert seen[k]["CTRL_C_jaw.ty"] == pytest.approx(min(max(expected, 0), 1), abs=1e-5)
        jaws = np.array([s["CTRL_C_jaw.ty"] for s in seen])
        assert np.ptp(jaws) > 0.3  # the performance moves the jaw
        # a page following the board gets the latest controls over the WebSocket
        with client.websocket_connect("/ws/live") as ws:
            tx.sendto(packets[-1], address)
            msg = ws.receive_json()
            assert msg["type"] == "live" and msg["seq"] == len(packets) + 1
            assert msg["controls"] == pytest.approx(seen[-1])


def test_without_the_flag_livelink_is_off():
    with TestClient(create_app(demo_head())) as client:
        assert client.get("/api/livelink").json() == {"enabled": False}
