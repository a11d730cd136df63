"""Which face-board design is faster end to end: vertex streaming (the shipped ``dnarig view``)
or GPU skinning + morph targets (the exported .glb drawn by three.js), issue #7.

    .venv/bin/python benchmarks/bench_viewer.py [--rigs demo,metahuman] [--designs stream,gpu]
        [--variants all|0,3,...] [--gl swiftshader|llvmpipe] [--rounds 1] [--changes 30] [--sustain 3]
        [--json PATH] [--screenshots DIR] [--timeout 240]

Runs headless Debian Chromium against a uvicorn server in a thread, for each rig at LOD 0 and
each design. Its WebGL is a software GL: SwiftShader (the default, as the browser tests use) or,
with ``--gl llvmpipe``, the system's Mesa llvmpipe through ANGLE's EGL back end; the renderer the
page got is printed with the results.

* **stream**: the board of :mod:`dnarig.viewer` (``create_app``); the server evaluates the rig,
  deforms the meshes and sends the vertex positions and normals that moved. It is measured
  once per :data:`VARIANTS` entry, each adding one of issue 12's changes (moved vertices only,
  changed-range uploads, two requests in flight, no per-message deflate, no MSAA on a
  software GL, half resolution while dragging, a cheap Lambert while dragging, inspector panels
  rebuilt at most 4 times a second while dragging, int16 vertices), with the page's
  own split of each latency sample (``stats.phases``). ``--rounds N`` measures every variant once
  per round, interleaved.
* **gpu**: ``benchmarks/viewer_gpu/`` served by :func:`gpu_app`; the page loads
  :func:`dnarig.exchange.gltf.export_glb`'s file with three's GLTFLoader and per pose receives only
  the LOD's joint local TRS (the exporter's ``neutral + delta`` composition) and the blend
  shape channel weights; three skins and morphs in the vertex shader.

Measured per (design, rig): **load** (navigation to the first pose drawn, server warm),
**latency** (median / p90 of ``--changes`` single jaw-slider changes, each waited for: from the
input event to the end of the animation frame that rendered the reply, with a 1-pixel
``readPixels`` forcing the GL to finish that frame), **sustained fps** (new poses drawn per
second while the slider moves every 16 ms for ``--sustain`` seconds), **Chromium CPU per frame**
(CPU seconds of all Chromium processes over the sustained drag, per frame drawn: on a shared
machine far steadier than the wall-clock figures) and **bytes per update**
(server -> page; page -> server in the JSON). A page that does not load or draw within
``--timeout`` seconds is reported as such.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import socket
import struct
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Optional

import numpy as np
import psutil
import uvicorn
from playwright.sync_api import Browser, Error as PlaywrightError, Page, sync_playwright
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from harness import median_seconds
from dnarig.rigs.demo_head import demo_head
from dnarig.exchange.gltf import export_glb
from dnarig.exchange.gltf import matrix_to_quaternion
from dnarig.dna.model import DNA
from dnarig.rig.rig import Rig
from dnarig.rig.skeleton import Skeleton
from dnarig.rigs.synth import synthesize
from dnarig.viewer import create_app
from dnarig.viewer.protocol import FrameStream
from dnarig.viewer.server import STATIC_DIR

HERE = Path(__file__).resolve().parent
GPU_DIR = HERE / "viewer_gpu"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
#: Chromium flags per software GL: SwiftShader (shipped with Chromium, through ANGLE's Vulkan back
#: end; what the browser tests use) or the system's Mesa llvmpipe (ANGLE over EGL; needs libegl-mesa0
#: and libgl1-mesa-dri). The page reports the renderer it got, printed with the results.
GL_ARGS = {
    "swiftshader": CHROMIUM_ARGS,
    "llvmpipe": [a for a in CHROMIUM_ARGS if a not in ("--disable-gpu", "--use-angle=swiftshader",
                                                       "--enable-unsafe-swiftshader")]
                + ["--use-gl=angle", "--use-angle=gl-egl", "--ignore-gpu-blocklist"],
}
VIEWPORT = {"width": 1280, "height": 760}
CONTROL = "CTRL_C_jaw.ty"
RIGS: dict[str, Callable[[], DNA]] = {
    "demo": demo_head,
    "metahuman": lambda: synthesize("metahuman-head", 0, geometry=True),
}
_GPU_HEADER = struct.Struct("<3I")  # id, joint count, channel count

# Per design: the page object, the JS that sets the jaw control through the page's own input
# path, and the readiness predicate (first pose applied and rendered).
PAGES = {
    "stream": {"obj": "window.dnarigViewer",
               "set": "(v) => { const i = document.querySelector('.slider[data-name=\"%s\"] input'); "
                      "i.value = String(v); i.dispatchEvent(new Event('input')); }" % CONTROL},
    "gpu": {"obj": "window.gpuBench", "set": "(v) => window.gpuBench.set('%s', v)" % CONTROL},
}

# In-page driver. Latency samples are the page's own (input event -> end of the rAF callback
# that called renderer.render for the reply) plus the time a 1-pixel readPixels then takes,
# i.e. until the GL has actually finished drawing that frame (SwiftShader rasterises on the CPU).
# fps counts renders: both pages render only when a reply has been applied.
DRIVER = """async ([n, lo, hi]) => {
  const page = %(obj)s, set = %(set)s;
  const gl = document.querySelector('canvas').getContext('webgl2');
  const px = new Uint8Array(4);
  const lat = page.stats.latencies, push = lat.push;
  let resolveSample = null;
  lat.push = function (ms) {
    const t = performance.now();
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const finished = ms + performance.now() - t;
    if (resolveSample) { const r = resolveSample; resolveSample = null; r([ms, finished]); }
    return push.call(this, ms);
  };
  const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
  const issued = [], finished = [];
  for (let k = 0; k < n; k++) {
    const sample = new Promise((r) => { resolveSample = r; });
    set(lo + (hi - lo) * (0.05 + 0.9 * ((k * 7) %% n) / n));
    const [a, b] = await sample;
    issued.push(a); finished.push(b);
    await sleep(30);
  }
  lat.push = push;
  const phases = page.stats.phases ? page.stats.phases.slice(-n) : [];
  await sleep(200);
  return {issued, finished, phases};
}"""

# In-page sustained drag: the slider moves every 16 ms for sustainMs; renders counted.
SUSTAIN = """async ([sustainMs, lo, hi]) => {
  const page = %(obj)s, set = %(set)s;
  const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
  const f0 = page.framesApplied, r0 = page.renders, t0 = performance.now();
  let k = 0;
  const timer = setInterval(() => set(lo + (hi - lo) * (0.5 + 0.45 * Math.sin(k++ / 10))), 16);
  await sleep(sustainMs);
  clearInterval(timer);
  const seconds = (performance.now() - t0) / 1000, renders = page.renders - r0;
  return {changes: k, seconds, renders, fps: renders / seconds, applied_per_s: (page.framesApplied - f0) / seconds};
}"""


# ---------------------------------------------------------------------------------- GPU-path server

class GpuPoser:
    """Per pose, what the GPU page needs: the LOD's joint local TRS and the channel weights."""

    def __init__(self, dna: DNA, lod: int = 0) -> None:
        self.rig = Rig(dna)
        self.skeleton = Skeleton.from_dna(dna)
        self.lod = lod
        self.joints = np.asarray(self.rig.joint_indices(lod), np.int64)
        self.lock = threading.Lock()

    def frame(self, id: int, controls: dict) -> bytes:
        """The binary reply: header (id, J, C), float32 ``(J, 10)`` TRS, float32 ``(C,)`` weights.

        TRS as :func:`dnarig.exchange.gltf.export_glb` bakes animation: translation and rotation from
        :meth:`Skeleton.local_matrices` of the Euler deltas with scale left out, ``s = 1 + ds``."""
        gui = np.zeros(len(self.rig.gui_names), np.float32)
        for name, value in controls.items():
            gui[self.rig.gui_index(name)] = value
        with self.lock:
            out = self.rig.evaluate(gui=gui, lod=self.lod)
        d = np.nan_to_num(np.asarray(out.joints, np.float64), nan=0.0, posinf=0.0, neginf=0.0)
        unscaled = d.copy()
        unscaled[:, 6:9] = 0
        local = self.skeleton.local_matrices(unscaled)[self.joints]
        trs = np.concatenate([local[:, :3, 3], matrix_to_quaternion(local[:, :3, :3]),
                              1.0 + d[self.joints, 6:9]], axis=1).astype("<f4")
        weights = np.nan_to_num(np.asarray(out.blend_shapes, np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        return _GPU_HEADER.pack(id, len(trs), len(weights)) + trs.tobytes() + weights.astype("<f4").tobytes()


def gpu_app(dna: DNA, glb: bytes) -> Starlette:
    """The GPU-path bench server: the page, three (the viewer's vendored copy), the GLTFLoader
    addons, the .glb, the rig's channel names and LOD joints, and the pose WebSocket."""
    poser = GpuPoser(dna)
    poser.frame(0, {})  # warm: numba kernels compiled before the page asks

    async def index(request: Request) -> Response:
        return FileResponse(GPU_DIR / "index.html")

    async def model(request: Request) -> Response:
        return Response(glb, media_type="model/gltf-binary")

    async def script(request: Request) -> Response:
        return FileResponse(GPU_DIR / "gpu.js", media_type="text/javascript")

    async def info(request: Request) -> Response:
        return JSONResponse({"channels": list(poser.rig.blend_shape_names), "lod_joints": poser.joints.tolist()})

    async def ws(socket_: WebSocket) -> None:
        await socket_.accept()
        try:
            while True:
                msg = json.loads(await socket_.receive_text())
                await socket_.send_bytes(await run_in_threadpool(poser.frame, int(msg["id"]), msg["controls"]))
        except WebSocketDisconnect:
            pass

    return Starlette(routes=[
        Route("/", index), Route("/model.glb", model), Route("/api/info", info), WebSocketRoute("/ws", ws),
        Route("/bench/gpu.js", script),
        Mount("/three", StaticFiles(directory=STATIC_DIR / "vendor")),
        Mount("/addons", StaticFiles(directory=GPU_DIR / "vendor")),
    ])


# ---------------------------------------------------------------------------------- harness

@contextlib.contextmanager
def serving(app: Starlette, deflate: bool = False) -> Iterator[str]:
    """The base URL of a uvicorn server for ``app`` on a free port, in a background thread
    (WebSocket per-message deflate as ``deflate``; ``dnarig view`` turns it off)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(64)
    srv = uvicorn.Server(uvicorn.Config(app, log_level="warning", ws_max_size=64 * 1024 * 1024,
                                        ws_per_message_deflate=deflate))
    thread = threading.Thread(target=srv.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not srv.started:
        time.sleep(0.02)
    try:
        yield f"http://127.0.0.1:{sock.getsockname()[1]}"
    finally:
        srv.should_exit = True
        thread.join(10)


def browser_cpu_seconds() -> float:
    """CPU seconds used so far by this process's Chromium descendants (browser, GPU process with
    the software GL, renderers): per drawn frame, a figure that a loaded machine changes far less
    than wall-clock ones."""
    total = 0.0
    for child in psutil.Process().children(recursive=True):
        with contextlib.suppress(psutil.Error):
            if "chrom" in child.name():
                t = child.cpu_times()
                total += t.user + t.system
    return total


def run_in_page(page: Page, script: str, args: list, timeout: float) -> dict:
    """Start the async ``script`` with ``args`` in ``page`` and wait for its result (started,
    then waited for: a wait times out even while the page's main thread is stuck in GL)."""
    page.evaluate("([script, args]) => { window.benchRun = null; (0, eval)(script)(args).then("
                  "(r) => { window.benchRun = r; }, (e) => { window.benchRun = {error: String(e)}; }); }",
                  [script, args])
    page.wait_for_function("window.benchRun !== null", timeout=timeout * 1000, polling=100)
    run = page.evaluate("window.benchRun")
    if "error" in run:
        raise PlaywrightError(run["error"])
    return run


def percentile(values: list[float], q: float) -> float:
    """The ``q`` quantile (0..1) of ``values``, linear interpolation."""
    return float(np.quantile(np.asarray(values, np.float64), q))


def measure_page(browser: Browser, url: str, design: str, lo: float, hi: float, changes: int,
                 sustain: float, timeout: float, shot: Optional[Path]) -> dict:
    """Load the design's page at ``url`` and run :data:`DRIVER`; the figures, or the failure
    (with a screenshot of the canvas at ``shot`` when given)."""
    spec = PAGES[design]
    page = browser.new_page(viewport=VIEWPORT)
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text)
            if m.type in ("error", "warning") and "GL Driver Message" not in m.text else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("crash", lambda p: errors.append("page crashed"))
    result: dict[str, Any] = {"design": design}
    try:
        start = time.perf_counter()
        page.goto(url)
        page.wait_for_function(f"{spec['obj']} && {spec['obj']}.ready && {spec['obj']}.stats.latencies.length > 0",
                               timeout=timeout * 1000, polling=10)
        result["load_s"] = time.perf_counter() - start
        result["renderer"] = page.evaluate("(() => { const gl = document.createElement('canvas').getContext('webgl2');"
                                           " return gl.getParameter(gl.getExtension('WEBGL_debug_renderer_info')"
                                           ".UNMASKED_RENDERER_WEBGL); })()")
        # settled: the load's frames (and the board's sharp redraw after them) drawn, not a timer
        page.wait_for_function(f"!{spec['obj']}.idle || {spec['obj']}.idle()", timeout=timeout * 1000, polling=10)
        run = run_in_page(page, DRIVER % spec, [changes, lo, hi], timeout)
        cpu, server_cpu = browser_cpu_seconds(), time.process_time()
        run.update(run_in_page(page, SUSTAIN % spec, [sustain * 1000, lo, hi], timeout))
        cpu, server_cpu = browser_cpu_seconds() - cpu, time.process_time() - server_cpu
        if shot is not None:
            page.locator("canvas").first.screenshot(path=str(shot), timeout=timeout * 1000)
        result.update({
            "latency_ms_median": percentile(run["finished"], 0.5), "latency_ms_p90": percentile(run["finished"], 0.9),
            "issued_ms_median": percentile(run["issued"], 0.5), "issued_ms_p90": percentile(run["issued"], 0.9),
            "fps": run["fps"], "frames_applied_per_s": run["applied_per_s"], "changes_sent": run["changes"],
            "browser_cpu_ms_per_frame": 1e3 * cpu / max(run["renders"], 1),
            "server_cpu_ms_per_frame": 1e3 * server_cpu / max(run["renders"], 1),
            "latency_samples_ms": [round(x, 2) for x in run["finished"]], "ok": True})
        if run["phases"]:
            result["phases_ms"] = {key: percentile([p[key] for p in run["phases"]], 0.5) for key in run["phases"][0]}
        result["canvas"] = page.evaluate("(({width, height}) => [width, height])"
                                         "(document.querySelector('canvas').getBoundingClientRect())")
        if design == "gpu":
            result["page"] = page.evaluate("({loadPhases: gpuBench.loadPhases, morphTargets: gpuBench.morphTargets})")
    except PlaywrightError as e:
        result.update({"ok": False, "failure": str(e).splitlines()[0][:300]})
    result["console"] = errors[:10]
    with contextlib.suppress(PlaywrightError):
        page.close(run_before_unload=False)
    return result


def stream_replies(app: Starlette, poses: list[dict], deltas: bool, quantise: bool) -> Callable[[], bytes]:
    """A function giving the board's next WebSocket reply as the slider alternates between
    ``poses`` (after a first, full frame: a delta frame when ``deltas``; int16 when ``quantise``)."""
    stream, board, k = FrameStream(deltas, quantise), app.state.board, [0]

    def reply() -> bytes:
        ev = board.evaluate(poses[k[0] % len(poses)], 0)
        k[0] += 1
        return stream.encode(1, 0, 0, ev.summary, ev.positions, ev.normals, None)

    reply()
    return reply


#: the streaming variants measured, each adding one change to the one before:
#: (label, create_app frame_deltas, create_app frame_quantise, page query, WebSocket per-message deflate)
VARIANTS = [
    ("full frames, whole upload, 1 in flight", False, False, "?inflight=1&ranges=0&aa=1&panelms=0", True),
    ("+ moved vertices only", True, False, "?inflight=1&ranges=0&aa=1&panelms=0", True),
    ("+ changed ranges uploaded", True, False, "?inflight=1&aa=1&panelms=0", True),
    ("+ 2 requests in flight", True, False, "?aa=1&panelms=0", True),
    ("+ no per-message deflate", True, False, "?aa=1&panelms=0", False),
    ("+ no MSAA on software GL", True, False, "?dragscale=1&panelms=0", False),
    ("+ half resolution while dragging", True, False, "?dragshading=0&panelms=0", False),
    ("+ cheap Lambert shading while dragging", True, False, "?panelms=0", False),
    ("+ inspector panels at most 4 times a second while dragging", True, False, "", False),
    ("+ int16 vertices (shipped)", True, True, "", False),
]


def server_ms(reply: Callable[[], bytes], repeat: int = 15) -> float:
    """Median milliseconds the server spends building one reply."""
    return median_seconds(reply, repeat) * 1e3


def _shot(args: argparse.Namespace, rig: str, design: str) -> Optional[Path]:
    """Where the canvas of ``design`` on ``rig`` is saved (``--screenshots``), if anywhere."""
    return Path(args.screenshots) / f"{rig}-{design}.png" if args.screenshots else None


def bench_rig(browser: Browser, name: str, args: argparse.Namespace) -> list[dict]:
    """Both designs on rig ``name``."""
    dna = RIGS[name]()
    rows = []
    app = create_app(dna)
    board = app.state.board
    control = board.controls[board.control_index[CONTROL]]
    lo, hi = max(control.minimum, 0.0), control.maximum
    probe = {CONTROL: lo + 0.5 * (hi - lo)}
    step = {CONTROL: lo + 0.52 * (hi - lo)}  # one slider step while dragging
    board.evaluate(probe, 0)  # warm: meshes built and numba kernels compiled before the page asks
    up = len(json.dumps({"type": "pose", "id": 1, "epoch": 1, "lod": 0, "controls": probe, "skeleton": False}))
    chosen = [k for k in range(len(VARIANTS)) if args.variants == "all" or str(k) in args.variants.split(",")]
    for round_ in range(args.rounds):  # interleaved: each round measures every variant once
        for k in chosen:
            label, deltas, quantise, query, deflate = VARIANTS[k]
            app = create_app(dna, frame_deltas=deltas, frame_quantise=quantise)
            app.state.board.evaluate(probe, 0)
            reply = stream_replies(app, [probe, step], deltas, quantise)
            down = len(reply())
            server = server_ms(reply)
            with serving(app, deflate) as url:
                row = measure_page(browser, url + "/" + query, "stream", lo, hi, args.changes, args.sustain,
                                   args.timeout, _shot(args, name, f"stream{k}"))
            row.update(rig=name, variant=label, round=round_, vertices=board.lod_meshes(0).vertex_count,
                       bytes_down=down, bytes_up=up, server_ms=server)
            rows.append(row)
            print(f"{name} round {round_} {label}: {row.get('latency_ms_median', float('nan')):.1f} ms, "
                  f"{row.get('fps', float('nan')):.1f} fps, browser CPU "
                  f"{row.get('browser_cpu_ms_per_frame', float('nan')):.1f} ms/frame {row.get('phases_ms', '')}",
                  flush=True)
    if "gpu" not in args.designs.split(","):
        return rows

    t = time.perf_counter()
    path = Path(args.workdir) / f"{name}.glb"
    export_glb(dna, path, lod=0, rig=board.rig)
    export_s = time.perf_counter() - t
    glb = path.read_bytes()
    gapp = gpu_app(dna, glb)
    poser = GpuPoser(dna)
    down = len(poser.frame(1, probe))
    server = server_ms(lambda: poser.frame(1, probe))
    up = len(json.dumps({"id": 1, "controls": probe}))
    with serving(gapp) as url:
        w, h = rows[0].get("canvas", (800, 600))  # the board's canvas size, so both draw as many pixels
        row = measure_page(browser, f"{url}/?w={round(w)}&h={round(h)}", "gpu", lo, hi, args.changes,
                           args.sustain, args.timeout, _shot(args, name, "gpu"))
    row.update(rig=name, vertices=board.lod_meshes(0).vertex_count, bytes_down=down, bytes_up=up, server_ms=server,
               glb_bytes=len(glb), export_s=export_s, joints_sent=len(poser.joints),
               channels_sent=len(poser.rig.blend_shape_names))
    rows.append(row)
    return rows


def table(rows: list[dict]) -> str:
    """The results as a text table."""
    def cell(row: dict, key: str, fmt: str) -> str:
        value = row.get(key)
        return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, fmt)

    head = f"{'design':<8} {'rig':<10} {'variant':<50} {'verts':>6} {'load s':>7} {'lat med':>8} {'lat p90':>8} " \
           f"{'fps':>6} {'cpu/frame':>9} {'bytes/update':>12} {'server ms':>9}  note"
    lines = [head, "-" * len(head)]
    for r in rows:
        note = "" if r.get("ok") else f"FAILED: {r.get('failure', '')[:60]}"
        lines.append(f"{r['design']:<8} {r['rig']:<10} {r.get('variant', ''):<50} {r['vertices']:>6} "
                     f"{cell(r, 'load_s', '7.2f')} {cell(r, 'latency_ms_median', '8.1f')} "
                     f"{cell(r, 'latency_ms_p90', '8.1f')} {cell(r, 'fps', '6.1f')} "
                     f"{cell(r, 'browser_cpu_ms_per_frame', '9.1f')} {r['bytes_down']:>12} "
                     f"{r['server_ms']:>9.1f}  {note}")
    lines.append("latency in ms: input event -> reply frame rendered and GL-finished (readPixels); fps = new poses "
                 "drawn per second under 16 ms slider changes; cpu/frame = Chromium's CPU ms (all its processes) per "
                 "frame drawn while dragging; bytes = server -> page per slider step; server ms = "
                 "evaluating and encoding one reply (median)")
    phased = [r for r in rows if r.get("phases_ms")]
    if phased:
        keys = list(phased[0]["phases_ms"])
        lines += ["", "where the latency goes (page timestamps, medians in ms): queue = input -> sent, wire = sent -> "
                  "received less server, apply = parse + scatter, wait = applied -> animation frame, panels = "
                  "inspector DOM, draw = renderer.render (GL finish not included)",
                  f"{'rig':<10} {'variant':<50} " + " ".join(f"{k:>7}" for k in keys)]
        lines += [f"{r['rig']:<10} {r['variant']:<50} " + " ".join(f"{r['phases_ms'][k]:>7.1f}" for k in keys)
                  for r in phased]
    return "\n".join(lines)


def main(argv: Optional[list[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rigs", default="demo,metahuman", help="comma-separated, from: " + ", ".join(RIGS))
    ap.add_argument("--designs", default="stream,gpu", help="comma-separated, from: stream, gpu")
    ap.add_argument("--variants", default="all", help="streaming variants to run, by index (see VARIANTS), or all")
    ap.add_argument("--gl", choices=sorted(GL_ARGS), default="swiftshader",
                    help="Chromium's software GL: SwiftShader (bundled, the tests' default) or Mesa llvmpipe (EGL)")
    ap.add_argument("--rounds", type=int, default=1, help="rounds over the streaming variants (interleaved)")
    ap.add_argument("--changes", type=int, default=30, help="single slider changes timed per page")
    ap.add_argument("--sustain", type=float, default=3.0, help="seconds of 16 ms slider changes")
    ap.add_argument("--timeout", type=float, default=240.0, help="seconds a page may take to load or run")
    ap.add_argument("--workdir", default="/tmp", help="where the exported .glb files go")
    ap.add_argument("--json", dest="json_path", help="also write the rows as JSON here")
    ap.add_argument("--screenshots", help="save each page's canvas after its run in this folder")
    args = ap.parse_args(argv)
    if args.screenshots:
        Path(args.screenshots).mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=GL_ARGS[args.gl])
        try:
            for name in args.rigs.split(","):
                rows.extend(bench_rig(browser, name, args))
                print(f"{name}: done", flush=True)
        finally:
            browser.close()
    print(f"GL: {args.gl}, renderer: {next((r['renderer'] for r in rows if r.get('renderer')), '?')}")
    print(table(rows))
    if args.json_path:
        Path(args.json_path).write_text(json.dumps({"rows": rows, "args": vars(args)}, indent=1))


if __name__ == "__main__":
    main()
