"""The viewer's server: HTTP endpoints, the WebSocket protocol, bad messages, region grouping.

Every result is compared with what ``Rig.evaluate`` / ``deform`` give for the same controls.
"""

from __future__ import annotations

import json
import struct
import time

import numpy as np
import pytest
from starlette.testclient import TestClient

from dnarig.mesh.deform import DeformableMesh, deform
from dnarig.rigs.demo_head import DEMO_EXPRESSIONS, demo_head
from dnarig.rig.rig import Rig
from dnarig.rig.skeleton import Skeleton
from dnarig.dna.regions import REGIONS, control_region
from dnarig.viewer import create_app
from dnarig.viewer.protocol import FrameStream, decode_frame

JAW = "CTRL_C_jaw.ty"


@pytest.fixture(scope="module")
def dna():
    return demo_head()


@pytest.fixture(scope="module")
def rig(dna):
    return Rig(dna)


@pytest.fixture(scope="module")
def client(dna):
    with TestClient(create_app(dna, max_message_bytes=4096, max_upload_bytes=64 * 1024)) as c:
        yield c


def pose(ws, controls, lod=0, id=1, skeleton=False, epoch=0) -> dict:
    """Send a pose on ``ws`` and decode its reply on top of the connection's previous frame."""
    ws.send_text(json.dumps({"type": "pose", "id": id, "epoch": epoch, "lod": lod, "controls": controls,
                             "skeleton": skeleton}))
    return receive(ws)


def receive(ws) -> dict:
    """The next frame on ``ws``, decoded on top of the one before it."""
    ws.last_frame = decode_frame(ws.receive_bytes(), getattr(ws, "last_frame", None))
    return ws.last_frame


def on_grid(frame) -> tuple:
    """The documented error bounds of a quantised frame (protocol.py): positions within half a
    grid step plus float32 rounding, normals within half a snorm16 step."""
    grid = frame["grid"]
    assert grid is not None
    scale = np.abs(frame["positions"]).max(initial=1)
    return grid.step / 2 + 4 * np.finfo(np.float32).eps * scale, 0.5 / 32767 + 1e-7


def same_grid(a, b) -> bool:
    return np.array_equal(a.origin, b.origin) and np.array_equal(a.step, b.step)


def quantised(grid, positions, normals):
    """``positions``/``normals`` as the int16 values the grid's formula gives (written out here,
    from the protocol's documentation, not taken from the server's code)."""
    q = np.rint((positions.astype(np.float64) - grid.origin) / grid.step) - 32768
    return q, np.rint(np.clip(normals, -1, 1) * 32767.0)


def expected(dna, rig, controls, lod):
    """Outputs, joined positions/normals and LOD joint world positions computed directly."""
    g = np.zeros(len(rig.gui_names), np.float32)
    for k, v in controls.items():
        g[rig.gui_index(k)] = v
    out = rig.evaluate(gui=g, lod=lod)
    skeleton = Skeleton.from_dna(dna)
    skin = skeleton.skin_matrices(out.joints)
    meshes = [DeformableMesh.from_dna(dna, int(i)) for i in dna.definition.lod_mesh_mapping.for_lod(lod)]
    parts = [deform(m, out.blend_shapes, skin) for m in meshes]
    world = skeleton.world_matrices(skeleton.local_matrices(out.joints))
    return (out, np.concatenate([p for p, _ in parts]), np.concatenate([n for _, n in parts]),
            world[rig.joint_indices(lod), :3, 3].astype(np.float32))


# ------------------------------------------------------------------ regions

@pytest.mark.parametrize("name, region", [
    ("CTRL_L_brow_raiseIn.ty", "brows"), ("CTRL_R_brow_down.ty", "brows"),
    ("CTRL_L_eye_blink.ty", "eyes"), ("CTRL_C_eye.tx", "eyes"), ("CTRL_eyesAimFollowHead.ty", "eyes"),
    ("CTRL_L_nose.ty", "nose"), ("CTRL_R_nose_wrinkleUpper.ty", "nose"),
    ("CTRL_L_eye_cheekRaise.ty", "cheeks"), ("CTRL_R_cheek_raise.ty", "cheeks"),
    ("CTRL_L_mouth_cornerPull.ty", "mouth"), ("CTRL_C_mouth.tx", "mouth"), ("CTRL_C_teethU.ty", "mouth"),
    ("CTRL_L_lip_raise.ty", "mouth"),
    ("CTRL_C_jaw.ty", "jaw"), ("CTRL_L_jaw_ChinRaiseD.ty", "jaw"), ("CTRL_L_chin_raise.ty", "jaw"),
    ("CTRL_C_tongue_tip.tx", "tongue"), ("CTRL_L_neck_stretch.ty", "neck"), ("CTRL_C_neck_swallow.ty", "neck"),
    ("CTRL_L_ear_up.ty", "other"), ("CTRL_lookAtSwitch.ty", "other"), ("head_turn", "other"), ("", "other"),
])
def test_control_region(name, region):
    assert control_region(name) == region


def test_every_region_is_listed(dna):
    assert {control_region(n) for n in dna.definition.gui_control_names} <= set(REGIONS)


# ------------------------------------------------------------------ HTTP

def test_rig_description_has_real_ranges(client, rig):
    info = client.get("/api/rig").json()
    table = rig.gui_to_raw_table
    assert [c["name"] for c in info["controls"]] == rig.gui_names
    for i, c in enumerate(info["controls"]):
        rows = table.inputs == i
        assert (c["min"], c["max"]) == (float(table.lo[rows].min()), float(table.hi[rows].max()))
        assert c["region"] == control_region(c["name"])
    assert info["lod_count"] == rig.layout.lod_count == len(info["lods"])
    assert {c["name"]: c["region"] for c in info["controls"]}[JAW] == "jaw"


def test_mesh_topology_per_lod(client, dna):
    for lod in range(dna.descriptor.lod_count):
        info = client.get(f"/api/mesh/{lod}").json()
        meshes = [DeformableMesh.from_dna(dna, int(i)) for i in dna.definition.lod_mesh_mapping.for_lod(lod)]
        assert info["vertex_count"] == sum(len(m.positions) for m in meshes)
        assert [m["name"] for m in info["meshes"]] == [dna.definition.mesh_names[int(i)]
                                                       for i in dna.definition.lod_mesh_mapping.for_lod(lod)]
        indices = np.frombuffer(client.get(f"/api/mesh/{lod}/indices").content, "<u4").reshape(-1, 3)
        offsets = np.cumsum([0] + [len(m.positions) for m in meshes])
        assert np.array_equal(indices, np.concatenate([m.triangles + o for m, o in zip(meshes, offsets)]))
    sizes = [client.get(f"/api/mesh/{lod}").json()["vertex_count"] for lod in range(dna.descriptor.lod_count)]
    assert len(set(sizes)) == len(sizes)


def test_bad_lod_over_http(client, dna):
    assert client.get(f"/api/mesh/{dna.descriptor.lod_count}").status_code == 400
    assert "lod" in client.get("/api/mesh/99/indices").json()["error"]
    assert client.get("/api/mesh/abc").status_code == 404


def test_page_and_static_files(client):
    page = client.get("/")
    assert page.status_code == 200 and "importmap" in page.text
    assert client.get("/static/app.js").status_code == 200
    assert client.get("/static/vendor/three.module.js").status_code == 200
    assert client.get("/static/vendor/OrbitControls.js").status_code == 200


@pytest.mark.parametrize("path", ["/static/../server.py", "/static/%2e%2e/server.py", "/static/..%2fserver.py",
                                  "/static/%2e%2e/%2e%2e/rig.py", "/static//etc/passwd", "/static/vendor/../../board.py"])
def test_static_traversal_is_refused(client, path):
    r = client.get(path)
    assert r.status_code == 404
    assert "def " not in r.text


def test_pose_validation(client, rig):
    good = {"format": "dnarig-pose", "version": 1, "rig": "demo", "lod": 1, "controls": {JAW: 0.25}}
    assert client.post("/api/pose/validate", json=good).json() == {"lod": 1, "controls": {JAW: 0.25}}
    bad = [
        {**good, "format": "other"},
        {**good, "version": 2},
        {**good, "controls": {"CTRL_nope.ty": 0.5}},
        {**good, "controls": {JAW: 5.0}},
        {**good, "controls": {JAW: "0.5"}},
        {**good, "controls": [0.5]},
        {**good, "lod": 7},
        {**good, "extra": 1},
        [1, 2],
    ]
    for doc in bad:
        r = client.post("/api/pose/validate", json=doc)
        assert r.status_code == 400 and r.json()["error"], doc
    for body in (b"{not json", b"\xff\xfe", b'{"controls": {"CTRL_C_jaw.ty": NaN}, "format": "dnarig-pose", "version": 1}'):
        r = client.post("/api/pose/validate", content=body)
        assert r.status_code == 400 and r.json()["error"]
    r = client.post("/api/pose/validate", content=b" " * (64 * 1024 + 1))
    assert r.status_code == 400 and "too large" in r.json()["error"]


def test_clip_upload_gives_slider_frames(client):
    csv = "# fps=24\nframe,CTRL_C_jaw.ty,CTRL_L_mouth_cornerPull.ty\n0,0,0\n1,0.5,0.25\n2,1.5,1\n"
    r = client.post("/api/clip?filename=talk.csv", content=csv.encode())
    data = r.json()
    assert r.status_code == 200, data
    assert data["fps"] == 24 and data["names"] == [JAW, "CTRL_L_mouth_cornerPull.ty"]
    assert data["frames"] == [[0, 0], [0.5, 0.25], [1.0, 1.0]] and data["clamped"] == 1  # 1.5 -> the range's 1
    for name, body in (("x.csv", b"frame,CTRL_unknown.ty\n0,1\n"), ("x.csv", b"frame,CTRL_C_jaw.ty\n0,abc\n"),
                       ("x.txt", b"whatever"), ("x.json", b"{")):
        r = client.post(f"/api/clip?filename={name}", content=body)
        assert r.status_code == 400 and r.json()["error"], name


def test_export_glb(client):
    r = client.post("/api/export/glb", json={"lod": 1, "controls": {JAW: 0.5}})
    assert r.status_code == 200 and r.content[:4] == b"glTF"
    assert struct.unpack_from("<I", r.content, 8)[0] == len(r.content)
    clip = {"fps": 30, "names": [JAW], "frames": [[0.0], [0.5], [1.0]]}
    r = client.post("/api/export/glb", json={"lod": 2, "clip": clip})
    assert r.status_code == 200 and r.content[:4] == b"glTF"
    for body in ({"lod": 0}, {"lod": 9, "controls": {}}, {"lod": 0, "controls": {JAW: 2}},
                 {"lod": 0, "clip": {"fps": 30, "names": [JAW], "frames": [[0.1, 0.2]]}},
                 {"lod": 0, "clip": {"fps": -1, "names": [JAW], "frames": [[0.1]]}}, {"x": 1}):
        r = client.post("/api/export/glb", json=body)
        assert r.status_code == 400 and r.json()["error"], body


# ------------------------------------------------------------------ WebSocket

@pytest.mark.parametrize("expression", sorted(DEMO_EXPRESSIONS))
def test_frames_equal_rig_and_deform(client, dna, rig, expression):
    controls = DEMO_EXPRESSIONS[expression]
    for lod in range(dna.descriptor.lod_count):
        with client.websocket_connect("/ws") as ws:
            frame = pose(ws, controls, lod=lod, id=40 + lod, skeleton=True)
        out, positions, normals, joints = expected(dna, rig, controls, lod)
        assert frame["id"] == 40 + lod
        p_err, n_err = on_grid(frame)
        assert (np.abs(frame["positions"] - positions) <= p_err).all()
        assert (np.abs(frame["normals"] - normals) <= n_err).all()
        assert np.array_equal(frame["joints"], joints)
        s = frame["summary"]
        assert s["lod"] == lod and s["vertex_count"] == len(positions)
        assert dict(s["raw"]) == {n: float(v) for n, v in zip(rig.raw_names, out.raw) if v != 0}
        assert dict(s["blend_shapes"]) == {n: float(v) for n, v in zip(rig.blend_shape_names, out.blend_shapes) if v}
        assert dict(s["animated_maps"]) == {n: float(v) for n, v in zip(rig.animated_map_names, out.animated_maps)
                                            if v}
        assert [v for _, v in s["psd"]] == sorted((float(v) for v in out.psd if v), key=abs, reverse=True)
        moved = {rig.joint_names[j] for j in np.flatnonzero(np.abs(out.joints).sum(axis=1))}
        assert {j["name"] for j in s["joints"]} <= moved
        assert len(s["joints"]) == min(len(moved), 12)


def test_jaw_moves_vertices_and_outputs(client):
    with client.websocket_connect("/ws") as ws:
        neutral = pose(ws, {})
        open_ = pose(ws, {JAW: 1.0}, id=2)
    assert neutral["summary"]["raw"] == [] and open_["summary"]["raw"]
    assert np.abs(open_["positions"] - neutral["positions"]).max() > 0.1
    assert neutral["joints"].shape == (0, 3)  # joints only when asked for


def test_later_frames_carry_only_the_moved_vertices(client, dna, rig):
    with client.websocket_connect("/ws") as ws:
        first = pose(ws, {})
        jaw = pose(ws, {JAW: 0.6}, id=2)
        same = pose(ws, {JAW: 0.6}, id=3)
        lod1 = pose(ws, {JAW: 0.6}, id=4, lod=1)
        fresh = pose(ws, {JAW: 0.6}, id=5, lod=1, epoch=1)  # the page's new, empty buffers
    _, rest, rest_n, _ = expected(dna, rig, {}, 0)
    _, open_, open_n, _ = expected(dna, rig, {JAW: 0.6}, 0)
    grid = first["grid"]
    assert same_grid(jaw["grid"], grid)  # the jaw pose stays on the grid the first frame set
    (qr, nr), (qo, no) = quantised(grid, rest, rest_n), quantised(grid, open_, open_n)
    moved = np.flatnonzero((qo != qr).any(axis=1) | (no != nr).any(axis=1))
    assert first["full"] and not jaw["full"] and 0 < len(moved) < len(rest)
    assert np.array_equal(jaw["indices"], moved) and jaw["summary"]["vertices_sent"] == len(moved)
    p_err, n_err = on_grid(jaw)
    assert (np.abs(jaw["positions"] - open_) <= p_err).all() and (np.abs(jaw["normals"] - open_n) <= n_err).all()
    assert len(same["indices"]) == 0 and np.array_equal(same["positions"], jaw["positions"])
    assert lod1["full"] and fresh["full"] and fresh["epoch"] == 1  # a new LOD or epoch starts over
    assert (np.abs(fresh["positions"] - expected(dna, rig, {JAW: 0.6}, 1)[1]) <= on_grid(fresh)[0]).all()


def test_float32_frames_are_exact_and_carry_the_moved_vertices(dna, rig):
    with TestClient(create_app(dna, frame_quantise=False)) as c, c.websocket_connect("/ws") as ws:
        first = pose(ws, {})
        jaw = pose(ws, {JAW: 0.6}, id=2, skeleton=True)
    _, rest, rest_n, _ = expected(dna, rig, {}, 0)
    _, open_, open_n, joints = expected(dna, rig, {JAW: 0.6}, 0)
    moved = np.flatnonzero((open_ != rest).any(axis=1) | (open_n != rest_n).any(axis=1))
    assert first["grid"] is None and first["full"] and np.array_equal(first["positions"], rest)
    assert not jaw["full"] and np.array_equal(jaw["indices"], moved)
    assert np.array_equal(jaw["positions"], open_) and np.array_equal(jaw["normals"], open_n)
    assert np.array_equal(jaw["joints"], joints)


def test_a_pose_off_the_grid_gets_a_full_frame_on_a_new_grid():
    stream, v = FrameStream(), 10
    rest = np.zeros((v, 3), np.float32)
    rest[:, 0] = np.arange(v)  # a 9-unit box: the grid spans -4.5 .. 13.5 in x
    normals = np.tile(np.float32([0, 0, 1]), (v, 1))
    first = decode_frame(stream.encode(1, 0, 0, {}, rest, normals, None))
    near = rest.copy()
    near[2, 0] = 13.0  # still on the grid: a delta
    far = near.copy()
    far[3, 0] = 20.0  # off it
    inside = decode_frame(stream.encode(2, 0, 0, {}, near, normals, None), first)
    outside = decode_frame(stream.encode(3, 0, 0, {}, far, normals, None), inside)
    assert np.allclose(first["grid"].origin, [-4.5, -0.5, -0.5]) and not inside["full"]
    assert inside["indices"].tolist() == [2] and abs(inside["positions"][2, 0] - 13.0) <= first["grid"].step[0] / 2
    assert outside["full"] and not same_grid(outside["grid"], first["grid"])
    assert abs(outside["positions"][3, 0] - 20.0) <= outside["grid"].step[0] / 2


BAD_MESSAGES = [
    ("not json", "not valid JSON"),
    ("[1, 2]", "JSON object"),
    ('{"type": "explode"}', "unknown message type"),
    ('{"controls": {}}', "unknown message type"),
    ('{"type": "pose", "controls": {"CTRL_nope.ty": 1}}', "unknown control"),
    ('{"type": "pose", "controls": {"CTRL_C_jaw.ty": 1.5}}', "outside its range"),
    ('{"type": "pose", "controls": {"CTRL_C_jaw.ty": -0.01}}', "outside its range"),
    ('{"type": "pose", "controls": {"CTRL_C_jaw.ty": NaN}}', "finite"),
    ('{"type": "pose", "controls": {"CTRL_C_jaw.ty": Infinity}}', "finite"),
    ('{"type": "pose", "controls": {"CTRL_C_jaw.ty": 1e999}}', "finite"),
    ('{"type": "pose", "controls": {"CTRL_C_jaw.ty": "0.5"}}', "finite number"),
    ('{"type": "pose", "controls": {"CTRL_C_jaw.ty": true}}', "finite number"),
    ('{"type": "pose", "controls": [0.5]}', "controls must be an object"),
    ('{"type": "pose", "lod": 3}', "lod"),
    ('{"type": "pose", "lod": -1}', "lod"),
    ('{"type": "pose", "lod": 1.0}', "lod"),
    ('{"type": "pose", "lod": "0"}', "lod"),
    ('{"type": "pose", "id": -4}', "id must be"),
    ('{"type": "pose", "id": "x"}', "id must be"),
    ('{"type": "pose", "skeleton": 1}', "skeleton"),
    ('{"type": "pose", "epoch": -1}', "epoch must be"),
    ('{"type": "pose", "evil": 1}', "unknown fields"),
    ('{"type": "pose", "controls": {"CTRL_C_jaw.ty": 0.1}, "pad": "' + "x" * 5000 + '"}', "too large"),
    ("[" * 5000 + "]" * 5000, "too large"),
    ("[" * 2000 + "]" * 2000, "JSON"),
]


@pytest.mark.parametrize("text, error", BAD_MESSAGES)
def test_bad_messages_get_an_error_and_the_socket_stays_open(client, text, error):
    with client.websocket_connect("/ws") as ws:
        ws.send_text(text)
        reply = json.loads(ws.receive_text())
        assert reply["type"] == "error" and error in reply["error"]
        frame = pose(ws, {JAW: 0.5}, id=9)  # still served
        assert frame["id"] == 9 and frame["summary"]["raw"]


def test_binary_message_is_refused(client):
    with client.websocket_connect("/ws") as ws:
        ws.send_bytes(b"\x00\x01")
        assert "binary" in json.loads(ws.receive_text())["error"]
        assert pose(ws, {}, id=3)["id"] == 3


def test_error_reply_carries_the_request_id(client):
    with client.websocket_connect("/ws") as ws:
        ws.send_text(json.dumps({"type": "pose", "id": 77, "lod": 99}))
        assert json.loads(ws.receive_text())["id"] == 77


def test_burst_is_coalesced_to_the_latest_state(dna, rig):
    app = create_app(dna)
    board = app.state.board
    real = board.evaluate

    def slow(controls, lod):  # slower than the burst below takes to send
        time.sleep(0.3)
        return real(controls, lod)

    board.evaluate = slow
    with TestClient(app) as c, c.websocket_connect("/ws") as ws:
        for k in range(10):
            ws.send_text(json.dumps({"type": "pose", "id": k, "controls": {JAW: k / 9}}))
        ids = [receive(ws)["id"]]
        while ids[-1] != 9:
            ids.append(receive(ws)["id"])
        last = pose(ws, {JAW: 0.5}, id=100)
    assert ids in ([9], [0, 9])  # the stale states 1..8 were dropped, never queued
    assert last["id"] == 100
    assert (np.abs(last["positions"] - expected(dna, rig, {JAW: 0.5}, 0)[1]) <= on_grid(last)[0]).all()


def test_non_finite_rig_outputs_are_reported_not_sent_as_nan(dna):
    app = create_app(dna)
    rig = app.state.board.rig
    real = rig.evaluate

    def with_nan(**kwargs):
        out = real(**kwargs)
        out.joints[3, 4] = np.nan
        out.blend_shapes[0] = np.inf
        return out

    rig.evaluate = with_nan
    with TestClient(app) as c, c.websocket_connect("/ws") as ws:
        frame = pose(ws, {JAW: 0.5})
    assert np.isfinite(frame["positions"]).all() and np.isfinite(frame["normals"]).all()
    warnings = frame["summary"]["warnings"]
    assert any(f"{rig.joint_names[3]}.ry" in w for w in warnings)
    assert any(rig.blend_shape_names[0] in w for w in warnings)
    assert [rig.blend_shape_names[0], None] == frame["summary"]["blend_shapes"][0]


def test_behavior_only_dna_serves_outputs_and_skeleton(dna, rig):
    import dataclasses
    with TestClient(create_app(dataclasses.replace(dna, geometry=None))) as c:
        assert [l["vertex_count"] for l in c.get("/api/rig").json()["lods"]] == [0] * dna.descriptor.lod_count
        with c.websocket_connect("/ws") as ws:
            frame = pose(ws, {JAW: 1.0}, skeleton=True)
    out, _, _, joints = expected(dna, rig, {JAW: 1.0}, 0)
    assert frame["positions"].shape == (0, 3)
    assert np.array_equal(frame["joints"], joints)
    assert dict(frame["summary"]["raw"]) == {n: float(v) for n, v in zip(rig.raw_names, out.raw) if v}


def test_a_frame_where_most_vertices_moved_goes_full():
    for quantise, vertex in ((True, 12), (False, 24)):
        stream, v = FrameStream(quantise=quantise), 100
        rest = np.random.default_rng(0).random((v, 3)).astype(np.float32)  # the grid spans -0.5 .. 1.5
        normals = np.tile(np.float32([0, 0, 1]), (v, 1))
        first = decode_frame(stream.encode(1, 0, 0, {}, rest, normals, None))
        few = rest.copy()
        few[[3, 50], 1] += 0.1  # 2 of 100 moved: a delta of 2 vertices
        delta = decode_frame(stream.encode(2, 0, 0, {}, few, normals, None), first)
        moved = -(-vertex * v // (vertex + 4))  # with its index a vertex costs vertex + 4 bytes
        many = few.copy()
        many[:moved, 2] += 0.1  # as many bytes with indices as a full frame
        most = decode_frame(stream.encode(3, 0, 0, {}, many, normals, None), delta)
        fewer_moved = many.copy()
        fewer_moved[:moved - 1, 2] += 0.1
        fewer = decode_frame(stream.encode(4, 0, 0, {}, fewer_moved, normals, None), most)
        assert first["full"] and not delta["full"] and delta["indices"].tolist() == [3, 50]
        assert (first["grid"] is not None) == quantise
        tol = first["grid"].step / 2 + 1e-6 if quantise else 0
        assert (np.abs(delta["positions"] - few) <= tol).all()
        assert most["full"] and most["summary"]["vertices_sent"] == v and (np.abs(most["positions"] - many) <= tol).all()
        assert not fewer["full"] and len(fewer["indices"]) == moved - 1
