"""The viewer's web app (Starlette) and :func:`serve` (uvicorn).

Routes
------
``GET /``                      the page (``static/index.html``)
``GET /static/...``            files of the package's ``static`` folder only
``GET /api/rig``               controls with ranges and regions, LOD sizes
``GET /api/mesh/{lod}``        the LOD's meshes (names, vertex/triangle ranges), joint parents
``GET /api/mesh/{lod}/indices`` the LOD's triangles, little-endian uint32 ``(T, 3)``
``POST /api/pose/validate``    a pose file in, ``{"lod", "controls"}`` out (or 400)
``POST /api/clip?filename=..`` a clip file (CSV/JSON) in, its frames as GUI values out
``POST /api/export/glb``       ``{"lod", "controls"}`` or ``{"lod", "clip": {...}}`` in, a .glb out
``WS   /ws``                   pose messages in, binary frames out (:mod:`.protocol`)

Every request is checked; a bad one gets a 4xx JSON ``{"error": ...}`` (HTTP) or an
``error`` message (WebSocket) and the connection stays open.
"""

from __future__ import annotations

import asyncio
import json
import socket
import tempfile
import threading
import webbrowser
from pathlib import Path
from typing import Any, Optional

import numpy as np
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from dnarig.anim.clip import Clip
from dnarig.exchange.clip_files import read_clip
from dnarig.exchange.gltf import export_glb
from dnarig.dna.model import DNA
from dnarig.viewer.board import Board
from dnarig.viewer.layers import layer_routes
from dnarig.viewer.livelink import LiveLink
from dnarig.viewer.protocol import FrameStream, ProtocolError, check_controls, check_lod, parse_message, parse_pose

__all__ = ["create_app", "serve", "STATIC_DIR", "UVICORN_OPTIONS"]

STATIC_DIR = Path(__file__).with_name("static")
CLIP_SUFFIXES = (".csv", ".json", ".npz", ".dnaclip")
#: uvicorn settings for the viewer: no per-message deflate, which costs ~50 ms of server CPU per
#: MetaHuman-scale frame (and the page's inflate) to save ~10 % of float32 bytes
UVICORN_OPTIONS = {"ws_per_message_deflate": False}


def _error(message: str, status: int = 400) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


async def _read_body(request: Request, limit: int) -> bytes:
    """The request body, refusing more than ``limit`` bytes (ProtocolError)."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise ProtocolError(f"request body too large (limit {limit} bytes)")
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise ProtocolError(f"request body too large (limit {limit} bytes)")
        chunks.append(chunk)
    return b"".join(chunks)


async def _read_json(request: Request, limit: int) -> Any:
    body = await _read_body(request, limit)
    try:
        return json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise ProtocolError("request body is not valid JSON") from None


def _clip_frames(board: Board, body: bytes, suffix: str) -> dict:
    """Read an uploaded clip with :func:`dnarig.exchange.clip_files.read_clip` and turn it into slider
    values: ``{"fps", "names", "frames": [[...]], "clamped"}``, the names being the clip's
    controls in the rig's order and ``clamped`` the count of values pulled into a slider range."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"upload{suffix}"
        path.write_bytes(body)
        clip = read_clip(path)
    if clip.kind != "gui":
        raise ProtocolError("the viewer plays GUI clips (kind=gui); this one drives raw controls")
    values = clip.to_controls(board.rig)  # checks the names
    used = sorted({board.control_index[n] for n in clip.names})
    lo = np.array([board.controls[i].minimum for i in used], np.float32)
    hi = np.array([board.controls[i].maximum for i in used], np.float32)
    frames = values[:, used]
    clamped = np.clip(frames, lo, hi)
    return {"fps": clip.fps, "names": [board.controls[i].name for i in used],
            "frames": clamped.astype(np.float64).tolist(), "clamped": int(np.count_nonzero(clamped != frames))}


def _export_clip(board: Board, data: dict, ranges: dict) -> Clip:
    """The :class:`dnarig.anim.clip.Clip` an export request describes: its ``clip``
    (``{"fps", "names", "frames"}``) or its ``controls`` as a one-frame clip."""
    if ("clip" in data) == ("controls" in data):
        raise ProtocolError("export needs exactly one of 'controls' or 'clip'")
    if "controls" in data:
        controls = check_controls(data["controls"], ranges)
        fps, names, frames = 30.0, list(controls), [list(controls.values())]
    else:
        spec = data["clip"]
        if not isinstance(spec, dict) or not {"fps", "names", "frames"} <= set(spec):
            raise ProtocolError("clip must be an object with 'fps', 'names' and 'frames'")
        fps, names, frames = spec["fps"], spec["names"], spec["frames"]
        if not isinstance(fps, (int, float)) or isinstance(fps, bool) or not 0 < fps < 1e4:
            raise ProtocolError(f"clip fps must be a positive number, got {fps!r}")
        if not isinstance(names, list) or not isinstance(frames, list) or not frames:
            raise ProtocolError("clip names and frames must be lists, with at least one frame")
        if not all(isinstance(n, str) for n in names) or len(set(names)) != len(names):
            raise ProtocolError("clip names must be distinct control names")
        for k, row in enumerate(frames):
            if not isinstance(row, list) or len(row) != len(names):
                raise ProtocolError(f"clip frame {k} must list {len(names)} values")
            try:
                check_controls(dict(zip(names, row)), ranges)
            except ProtocolError as e:
                raise ProtocolError(f"clip frame {k}: {e}") from None
    return Clip(float(fps), tuple(names), np.asarray(frames, np.float32).reshape(len(frames), len(names)), "gui")


def _export(board: Board, lod: int, clip: Clip) -> bytes:
    """Run :func:`dnarig.exchange.gltf.export_glb` into a temporary file; its bytes."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "export.glb"
        export_glb(board.dna, path, lod=lod, clip=clip, rig=board.rig)
        return path.read_bytes()


def create_app(dna: DNA, *, max_message_bytes: int = 64 * 1024, max_upload_bytes: int = 16 * 1024 * 1024,
               livelink_port: Optional[int] = None, frame_deltas: bool = True, frame_quantise: bool = True) -> Starlette:
    """The viewer app for ``dna`` (needs its definition and behavior layers; meshes are drawn
    when it has geometry). WebSocket messages over ``max_message_bytes`` and uploads over
    ``max_upload_bytes`` are refused with an error. ``frame_deltas=False`` sends every frame
    full instead of only the vertices that moved, and ``frame_quantise=False`` float32 vertices
    instead of int16 (both for comparison, ``benchmarks/bench_viewer.py``)."""
    board = Board(dna)
    ranges = {c.name: (c.minimum, c.maximum) for c in board.controls}
    evaluate_lock = threading.Lock()  # one evaluation at a time: the numba kernels share their thread pool

    def frame(stream: FrameStream, req) -> bytes:
        """Evaluate ``req`` (a :class:`PoseRequest`) and encode its frame on ``stream``."""
        with evaluate_lock:
            ev = board.evaluate(req.controls, req.lod)
        return stream.encode(req.id, req.epoch, req.lod, ev.summary, ev.positions, ev.normals,
                             ev.joint_positions if req.skeleton else None)

    def export(lod: int, clip: Clip) -> bytes:
        with evaluate_lock:
            return _export(board, lod, clip)

    async def index(request: Request) -> Response:
        return FileResponse(STATIC_DIR / "index.html")

    async def rig_info(request: Request) -> Response:
        return JSONResponse(board.describe())

    def _lod(request: Request) -> int:
        return check_lod(request.path_params["lod"], board.lod_count)

    async def mesh_info(request: Request) -> Response:
        try:
            lod = _lod(request)
        except ProtocolError as e:
            return _error(str(e))
        meshes = board.lod_meshes(lod)
        return JSONResponse({"lod": lod, "vertex_count": meshes.vertex_count,
                             "triangle_count": int(len(meshes.indices)), "meshes": list(meshes.meshes),
                             "joint_names": [board.rig.joint_names[j] for j in board.rig.joint_indices(lod)]
                             if board.skeleton is not None else [],
                             "joint_parents": board.joint_parents(lod)})

    async def mesh_indices(request: Request) -> Response:
        try:
            lod = _lod(request)
        except ProtocolError as e:
            return _error(str(e))
        data = np.ascontiguousarray(board.lod_meshes(lod).indices, "<u4").tobytes()
        return Response(data, media_type="application/octet-stream")

    async def validate_pose(request: Request) -> Response:
        try:
            return JSONResponse(parse_pose(await _read_json(request, max_upload_bytes), ranges, board.lod_count))
        except ProtocolError as e:
            return _error(str(e))

    async def load_clip(request: Request) -> Response:
        suffix = Path(request.query_params.get("filename", "clip.csv")).suffix.lower()
        if suffix not in CLIP_SUFFIXES:
            return _error(f"clip files must end in {' or '.join(CLIP_SUFFIXES)}, got {suffix or 'no suffix'!r}")
        try:
            body = await _read_body(request, max_upload_bytes)
        except ProtocolError as e:
            return _error(str(e), 413)
        try:
            frames = await run_in_threadpool(_clip_frames, board, body, suffix)
        except Exception as e:  # a bad upload of any kind is the client's error, reported back
            return _error(f"could not read the clip: {e}")
        return JSONResponse(frames)

    async def export_glb(request: Request) -> Response:
        try:
            data = await _read_json(request, max_upload_bytes)
            if not isinstance(data, dict) or set(data) - {"lod", "controls", "clip"}:
                raise ProtocolError("export takes an object with 'lod' and 'controls' or 'clip'")
            lod = check_lod(data.get("lod", 0), board.lod_count)
            clip = _export_clip(board, data, ranges)
        except ProtocolError as e:
            return _error(str(e))
        try:
            glb = await run_in_threadpool(export, lod, clip)
        except Exception as e:  # reported, never a crash
            return _error(f"export failed: {e}", 500)
        return Response(glb, media_type="model/gltf-binary",
                        headers={"Content-Disposition": f'attachment; filename="{board.name or "pose"}.glb"'})

    async def websocket(ws: WebSocket) -> None:
        await ws.accept()
        send_lock = asyncio.Lock()
        pending: dict = {}
        wake = asyncio.Event()
        stream = FrameStream(frame_deltas, frame_quantise)  # the vertices this page was last sent: later frames carry what moved

        async def send_error(message: str, id: Optional[int]) -> None:
            async with send_lock:
                await ws.send_text(json.dumps({"type": "error", "id": id, "error": message}))

        async def worker() -> None:
            while True:
                await wake.wait()
                wake.clear()
                req = pending.pop("latest", None)  # only the newest request is ever evaluated
                if req is None:
                    continue
                try:
                    data = await run_in_threadpool(frame, stream, req)
                except Exception as e:  # reported to the page; the connection stays up
                    await send_error(f"evaluation failed: {e}", req.id)
                    continue
                async with send_lock:
                    await ws.send_bytes(data)

        task = asyncio.create_task(worker())
        try:
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    break
                if message.get("text") is None:
                    await send_error("binary messages are not accepted; send JSON text", None)
                    continue
                try:
                    pending["latest"] = parse_message(message["text"], ranges, board.lod_count, max_message_bytes)
                    wake.set()
                except ProtocolError as e:
                    await send_error(str(e), e.id)
        except WebSocketDisconnect:
            pass
        finally:
            task.cancel()

    routes = [
        Route("/", index),
        Route("/api/rig", rig_info),
        Route("/api/mesh/{lod:int}", mesh_info),
        Route("/api/mesh/{lod:int}/indices", mesh_indices),
        Route("/api/pose/validate", validate_pose, methods=["POST"]),
        Route("/api/clip", load_clip, methods=["POST"]),
        Route("/api/export/glb", export_glb, methods=["POST"]),
        WebSocketRoute("/ws", websocket),
        Mount("/static", StaticFiles(directory=STATIC_DIR), name="static"),
    ]
    routes += layer_routes(board)  # the layers panel (viewer/layers.py)
    live = LiveLink(board.rig, livelink_port) if livelink_port is not None else None  # Live Link Face packets
    routes = (live.routes() if live else LiveLink.disabled_routes()) + routes
    app = Starlette(routes=routes, lifespan=live.lifespan if live else None)
    app.state.board, app.state.livelink = board, live
    return app


def serve(dna: DNA, host: str = "127.0.0.1", port: int = 8000, open_browser: bool = True,
          livelink_port: Optional[int] = None) -> None:
    """Serve the viewer for ``dna`` until interrupted; ``port=0`` picks a free port. Prints
    the URL (and opens it in a browser unless ``open_browser`` is false)."""
    import uvicorn

    app = create_app(dna, livelink_port=livelink_port)
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(128)
    bound = sock.getsockname()[1]
    shown = f"[{host}]" if family == socket.AF_INET6 else host
    url = f"http://{shown}:{bound}/"
    print(f"dnarig view: serving {app.state.board.name or 'rig'} at {url} (Ctrl+C to stop)", flush=True)
    if livelink_port is not None:
        print(f"dnarig view: listening for Live Link Face packets on UDP port {livelink_port}", flush=True)
    if open_browser:
        threading.Timer(0.5, webbrowser.open, args=(url,)).start()
    uvicorn.Server(uvicorn.Config(app, log_level="warning", **UVICORN_OPTIONS)).run(sockets=[sock])
