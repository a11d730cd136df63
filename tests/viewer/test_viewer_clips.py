"""The face board takes packed (.dnaclip) and .npz clips like CSV and JSON ones."""

from __future__ import annotations

import io

import numpy as np
import pytest
from starlette.testclient import TestClient

from dnarig.exchange.dnaclip import pack_values
from dnarig.rigs.demo_head import demo_head
from dnarig.viewer import create_app

NAMES = ["CTRL_C_jaw.ty", "CTRL_L_mouth_cornerPull.ty"]
VALUES = np.array([[0, 0], [0.5, 0.25], [1.5, 1]], np.float32)


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(demo_head(), max_upload_bytes=64 * 1024)) as c:
        yield c


def test_dnaclip_and_npz_uploads_give_slider_frames(client) -> None:
    buf = io.BytesIO()
    np.savez(buf, names=np.array(NAMES), values=VALUES, fps=np.float64(24), kind=np.array("gui"))
    for name, body in (("talk.dnaclip", pack_values(NAMES, VALUES, 24.0)), ("talk.npz", buf.getvalue())):
        r = client.post(f"/api/clip?filename={name}", content=body)
        data = r.json()
        assert r.status_code == 200, data
        assert data["fps"] == 24 and data["names"] == NAMES
        assert data["frames"] == [[0, 0], [0.5, 0.25], [1.0, 1.0]] and data["clamped"] == 1
    r = client.post("/api/clip?filename=cut.dnaclip", content=pack_values(NAMES, VALUES, 24.0)[:50])
    assert r.status_code == 400 and "offset" in r.json()["error"]
