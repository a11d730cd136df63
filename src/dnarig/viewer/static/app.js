// dnarig view: GUI sliders -> WebSocket -> server-side rig evaluation + deformation -> vertices.
//
// The page keeps one pose state (GUI values, LOD, skeleton flag). A change marks the state
// dirty; at most MAX_IN_FLIGHT requests are in flight (so the server evaluates the next pose
// while the page draws this one), and when a reply arrives the *latest* state is sent (stale
// states are never queued). Replies carry only the vertices that moved (protocol.py): each is
// scattered into the vertex arrays, only the changed ranges are uploaded, and the newest is
// drawn at the next animation frame. Latency = time from the first input event a request
// covers to the animation frame that rendered its reply; stats.phases splits it. URL options
// (for benchmarks/bench_viewer.py): ?inflight=N requests at a time, ?ranges=0 uploads whole
// vertex buffers instead of the changed ranges, ?aa=0|1 turns MSAA off or on (default: on,
// except on a software GL), ?dragscale=S draws at S times the resolution while the pose or the
// view is changing (default 0.5 on a software GL, else 1) and at full resolution once it settles,
// ?dragshading=0|1 turns the cheap shading of those frames off or on (default: on on a
// software GL).
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const $ = (id) => document.getElementById(id);
const HEADER_WORDS = 8;  // version, id, epoch, flags, json bytes, vertex count, vertices sent, joints
const FULL = 1;         // header flag: every vertex, no index block (protocol.py)
const QUANTISED = 2;    // header flag: int16 vertices on the grid (origin, step) after the summary
const OPTIONS = new URLSearchParams(location.search);
const MAX_IN_FLIGHT = Math.max(1, Number(OPTIONS.get("inflight") ?? 2));
const UPDATE_RANGES = OPTIONS.get("ranges") !== "0";
const RANGE_GAP = 64;   // changed vertices closer than this share one uploaded range
const MESH_COLORS = [[/teeth/i, 0xf2ead8], [/eye/i, 0xf4f4f4], [/tongue/i, 0xc85a64], [/.*/, 0xd9a88f]];

const viewer = {
  rig: null, values: {}, lod: 0, skeleton: false,
  ready: false, framesApplied: 0, renders: 0, lastSummary: null, vertexCount: 0, errors: [],
  playbacksFinished: 0,  // clip playbacks that ran to their last frame (tests wait on it)
  framesDrawn: 0,        // framesApplied when the last render ran
  reducedFrames: 0, reducedSize: null,  // frames drawn at DRAG_SCALE, and the last one's drawing buffer [w, h]
  stats: { latencies: [], server: [], phases: [] },
};
window.dnarigViewer = viewer;

// ------------------------------------------------------------------ three.js scene

const canvas = $("canvas");
/** Whether WebGL runs on a CPU rasteriser (SwiftShader, llvmpipe), where 4x MSAA costs about
 * as much as the rest of the frame (bench_viewer.py); a GPU resolves it nearly for free. */
function softwareGL() {
  const gl = document.createElement("canvas").getContext("webgl2");
  const info = gl && gl.getExtension("WEBGL_debug_renderer_info");
  const name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
  gl?.getExtension("WEBGL_lose_context")?.loseContext();
  return /swiftshader|llvmpipe|softpipe|software/i.test(name);
}
const SOFTWARE_GL = softwareGL();
const ANTIALIAS = OPTIONS.has("aa") ? OPTIONS.get("aa") !== "0" : !SOFTWARE_GL;
// While dragging, a software GL rasterises and shades every pixel on the CPU, so frames are drawn
// at DRAG_SCALE of the resolution (a quarter of the pixels) and redrawn sharp once the changes
// stop (SETTLE_MS, or twice the last latency on a slow machine, after the next animation frame,
// so a sharp frame does not hold up the drag), as interactive viewers do; the canvas keeps its
// size on the page.
const DRAG_SCALE = Number(OPTIONS.get("dragscale") ?? (SOFTWARE_GL ? 0.5 : 1));
const SETTLE_MS = 250;
// ?panelms=T: while dragging, the inspector panels are rebuilt at most every T ms (default 250;
// each rebuild costs Chromium a layout and a repaint of the panels, several ms on a software GL)
const PANEL_MS = Number(OPTIONS.get("panelms") ?? 250);
let panelsShown = -Infinity;  // when the panels last showed a summary
const DRAG_SHADING = OPTIONS.has("dragshading") ? OPTIONS.get("dragshading") !== "0" : SOFTWARE_GL;
const PIXEL_RATIO = window.devicePixelRatio || 1;
const renderer = new THREE.WebGLRenderer({ canvas, antialias: ANTIALIAS });
renderer.setPixelRatio(PIXEL_RATIO);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x2b2f36);
const camera = new THREE.PerspectiveCamera(30, 1, 0.1, 10000);
const orbit = new OrbitControls(camera, canvas);
orbit.enableDamping = false;
const hemi = new THREE.HemisphereLight(0xffffff, 0x404050, 1.6);
scene.add(hemi);
const key = new THREE.DirectionalLight(0xffffff, 1.8);  // follows the camera
camera.add(key);
key.position.set(0.5, 0.6, 1);
scene.add(camera);

let mesh = null;            // the LOD's joined mesh
let bones = null;           // skeleton line segments
const lodCache = new Map(); // lod -> {info, indices}
let framed = false;
let latencyMark = null;     // timings of the newest reply applied since the last render
let summaryShown = true;    // the inspector panels show viewer.lastSummary
let epoch = 0;              // names the vertex buffers the server's frames fill (a new LOD geometry: a new one)
let lastChange = -Infinity; // when the pose or the view last changed (the drawing resolution follows it)
let sharpPending = false;   // a reduced-resolution frame was drawn and the sharp one is not yet
let settleTimer = null;

/** Fit the drawing buffer (CSS size times the renderer's pixel ratio) and the camera to the view. */
function fitView() {
  const { clientWidth: w, clientHeight: h } = canvas.parentElement;
  renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
}

function resize() {
  fitView();
  requestRender();
}
window.addEventListener("resize", resize);

function median(list) {
  const sorted = [...list].sort((a, b) => a - b);
  return sorted[Math.floor(sorted.length / 2)];
}

// Draw on demand (a new frame, an orbit move, a resize): a software GL must not spin idle.
let renderQueued = false;
function requestRender() {
  if (renderQueued) return;
  renderQueued = true;
  requestAnimationFrame(render);
}

/** Draw at DRAG_SCALE while the pose or the view is changing (a pose reply being drawn, one
 * pending, or a change in the last SETTLE_MS), else at full resolution; once the changes stop,
 * the view is drawn sharp. */
function dragging(now) {
  return DRAG_SCALE < 1 && (latencyMark !== null || inFlight.size > 0 || dirtySince !== null ||
    now - lastChange < SETTLE_MS);
}

function setResolution(now, changing) {
  const ratio = changing ? PIXEL_RATIO * DRAG_SCALE : PIXEL_RATIO;
  if (renderer.getPixelRatio() !== ratio) {
    renderer.setPixelRatio(ratio);
    fitView();  // the drawing buffer only: the canvas keeps its CSS size
  }
  if (mesh) mesh.material = changing ? mesh.userData.drag : mesh.userData.sharp;
  if (changing && DRAG_SHADING) { scene.updateMatrixWorld(); updateDragLights(); }
  sharpPending = changing;
  if (changing) {
    viewer.reducedFrames += 1;
    viewer.reducedSize = [canvas.width, canvas.height];
    const lat = viewer.stats.latencies, delay = Math.max(SETTLE_MS, 2 * (lat[lat.length - 1] ?? 0));
    clearTimeout(settleTimer);
    requestAnimationFrame(() => {
      clearTimeout(settleTimer);
      settleTimer = setTimeout(requestRender, delay);
    });
  }
}

function render() {
  renderQueued = false;
  const start = performance.now(), changing = dragging(start);
  // the newest summary only, and while dragging at most every PANEL_MS (the settled redraw shows the last)
  if (!summaryShown && (!changing || start - panelsShown >= PANEL_MS)) {
    showSummary(viewer.lastSummary);
    summaryShown = true;
    panelsShown = start;
  }
  const drawStart = performance.now();
  setResolution(drawStart, changing);
  renderer.render(scene, camera);
  if (mesh) mesh.userData.fullUpload = false;  // uploaded (never culled, see loadLod)
  viewer.renders += 1;
  viewer.framesDrawn = viewer.framesApplied;
  if (latencyMark !== null) {
    const t = latencyMark, end = performance.now();
    const ms = end - t.input;
    latencyMark = null;
    const l = viewer.stats.latencies, srv = viewer.stats.server, ph = viewer.stats.phases;
    ph.push({ queue: t.sent - t.input, wire: t.received - t.sent - t.server, server: t.server,
              apply: t.applied - t.received, wait: start - t.applied, panels: drawStart - start, draw: end - drawStart });
    l.push(ms);
    srv.push(viewer.lastSummary.evaluate_ms);
    if (l.length > 500) { l.shift(); srv.shift(); ph.shift(); }
    $("stats").textContent = `latency: ${ms.toFixed(0)} ms (median ${median(l).toFixed(0)} ms, ` +
      `server median ${median(srv).toFixed(0)} ms, n=${l.length})`;
  }
}
orbit.addEventListener("change", () => { lastChange = performance.now(); requestRender(); });

// Back faces (the inside of the mouth and eye sockets, seen through the openings) drawn dark
// red, as the PNG renderer does, so an open mouth reads as a cavity.
function insideDark(material) {
  material.onBeforeCompile = (shader) => {
    shader.fragmentShader = shader.fragmentShader.replace("#include <color_fragment>",
      "#include <color_fragment>\n  if (!gl_FrontFacing) diffuseColor.rgb = vec3(0.30, 0.06, 0.06);");
  };
  return material;
}

// While changing, a software GL shades with a cheap Lambert: the same hemisphere and key lights,
// diffuse only (no specular, no energy terms), per pixel from the interpolated normal, back faces
// flat dark red. The sharp frame drawn once the changes stop uses the full MeshStandardMaterial.
const dragLights = {
  skyColor: { value: new THREE.Color() }, groundColor: { value: new THREE.Color() }, hemiDir: { value: new THREE.Vector3() },
  keyColor: { value: new THREE.Color() }, keyDir: { value: new THREE.Vector3() },
};
const LAMBERT_VERTEX = `
varying vec3 vNormal;
void main() {
  vNormal = normalMatrix * normal;
  gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);
}`;
const LAMBERT_FRAGMENT = `
uniform vec3 skyColor, groundColor, hemiDir, keyColor, keyDir, diffuse, inside;
varying vec3 vNormal;
void main() {
  vec3 n = normalize(vNormal);
  vec3 irradiance = mix(groundColor, skyColor, 0.5 * dot(n, hemiDir) + 0.5) + keyColor * max(dot(n, keyDir), 0.0);
  gl_FragColor = vec4(gl_FrontFacing ? diffuse * irradiance * 0.3183099 : inside, 1.0);  // 1 / pi: Lambert
  #include <colorspace_fragment>
}`;
const INSIDE = new THREE.Color().setRGB(0.28, 0.065, 0.065, THREE.LinearSRGBColorSpace);  // as the sharp frame lights the cavity

function dragMaterial(color) {
  return new THREE.ShaderMaterial({
    uniforms: { ...dragLights, diffuse: { value: new THREE.Color(color) }, inside: { value: INSIDE } },
    vertexShader: LAMBERT_VERTEX, fragmentShader: LAMBERT_FRAGMENT, side: THREE.DoubleSide,
  });
}

/** The scene's lights as the cheap shader's view-space uniforms (as three's lights give them). */
function updateDragLights() {
  const view = camera.matrixWorldInverse, a = new THREE.Vector3(), b = new THREE.Vector3();
  const L = dragLights;
  L.skyColor.value.copy(hemi.color).multiplyScalar(hemi.intensity);
  L.groundColor.value.copy(hemi.groundColor).multiplyScalar(hemi.intensity);
  L.hemiDir.value.setFromMatrixPosition(hemi.matrixWorld).transformDirection(view);
  L.keyColor.value.copy(key.color).multiplyScalar(key.intensity);
  L.keyDir.value.copy(a.setFromMatrixPosition(key.matrixWorld).sub(b.setFromMatrixPosition(key.target.matrixWorld)))
    .transformDirection(view);
}

async function loadLod(lod) {
  if (!lodCache.has(lod)) {
    const [info, buf] = await Promise.all([
      fetchJson(`/api/mesh/${lod}`),
      fetch(`/api/mesh/${lod}/indices`).then((r) => r.arrayBuffer()),
    ]);
    lodCache.set(lod, { info, indices: new Uint32Array(buf) });
  }
  epoch += 1;  // empty buffers: the next frame for them must be a full one
  const { info, indices } = lodCache.get(lod);
  const geo = new THREE.BufferGeometry();
  const v = info.vertex_count;
  geo.setAttribute("position", new THREE.BufferAttribute(new Float32Array(v * 3), 3).setUsage(THREE.DynamicDrawUsage));
  // normals as snorm16 (normalised int16, half the bytes to upload of float32; the frames' own precision)
  geo.setAttribute("normal", new THREE.BufferAttribute(new Int16Array(v * 3), 3, true).setUsage(THREE.DynamicDrawUsage));
  geo.setIndex(new THREE.BufferAttribute(indices, 1));
  const colors = info.meshes.map((m, k) => {
    geo.addGroup(m.first_triangle * 3, m.triangle_count * 3, k);
    return MESH_COLORS.find(([re]) => re.test(m.name))[1];
  });
  const materials = colors.map((color) =>
    insideDark(new THREE.MeshStandardMaterial({ color, roughness: 0.65, metalness: 0, side: THREE.DoubleSide })));
  if (mesh) {
    scene.remove(mesh);
    mesh.geometry.dispose();
    [...mesh.userData.sharp, ...mesh.userData.drag].forEach((m) => m.dispose());
  }
  mesh = new THREE.Mesh(geo, materials);
  mesh.userData.sharp = materials;
  mesh.userData.drag = DRAG_SHADING ? colors.map(dragMaterial) : materials;
  mesh.frustumCulled = false;  // so every render uploads the pending vertex ranges; one face is never off screen for long
  mesh.visible = false;  // until the first frame for this LOD fills the vertices
  scene.add(mesh);
  if (bones) { scene.remove(bones); bones.geometry.dispose(); }
  const pairs = info.joint_parents.map((p, j) => [j, p]).filter(([, p]) => p >= 0);
  const lineGeo = new THREE.BufferGeometry();
  lineGeo.setAttribute("position", new THREE.BufferAttribute(new Float32Array(pairs.length * 6), 3));
  bones = new THREE.LineSegments(lineGeo, new THREE.LineBasicMaterial({ color: 0x66ff99, depthTest: false }));
  bones.renderOrder = 1;
  bones.userData.pairs = pairs;
  bones.visible = false;
  scene.add(bones);
  viewer.lod = lod;
  viewer.vertexCount = v;
  $("counts").textContent = `LOD ${lod}: ${v} vertices, ${info.triangle_count} triangles, ${info.meshes.length} meshes`;
}

function frameCamera(positions) {
  const box = new THREE.Box3().setFromBufferAttribute(positions);
  const center = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3()).length() || 1;
  orbit.target.copy(center);
  camera.position.set(center.x, center.y, center.z + size * 1.9);
  camera.near = size / 100;
  camera.far = size * 100;
  camera.updateProjectionMatrix();
  orbit.update();
  framed = true;
}

/** Mark vertex ``indices`` (sorted) changed on ``attrs``: runs closer than RANGE_GAP share a range. */
function markRanges(attrs, indices) {
  let first = indices[0], last = first;
  const flush = () => attrs.forEach((a) => a.addUpdateRange(first * 3, (last - first + 1) * 3));
  for (let k = 1; k < indices.length; k++) {
    const i = indices[k];
    if (i - last > RANGE_GAP) { flush(); first = i; }
    last = i;
  }
  flush();
}

function applyFrame(buffer) {
  const received = performance.now();
  const [, id, frameEpoch, flags, textBytes, v, k, j] = new Uint32Array(buffer, 0, HEADER_WORDS);
  let at = HEADER_WORDS * 4;
  const summary = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, at, textBytes)));
  at += textBytes;
  const request = requestDone(id);
  // a reply for buffers we dropped (a LOD we left): the next one for the current epoch is full
  if (!mesh || frameEpoch !== epoch || summary.lod !== viewer.lod || v !== viewer.vertexCount) return;
  const full = (flags & FULL) !== 0, quantised = (flags & QUANTISED) !== 0;
  const grid = quantised ? new Float32Array(buffer, at, 6) : null;
  if (quantised) at += 24;
  const indices = full ? null : new Uint32Array(buffer, at, k);
  if (!full) at += 4 * k;
  // the k sent vertices: float32, or int16 grid indices and snorm16 normals (protocol.py)
  const sent = quantised ? new Int16Array(buffer, at, 6 * k) : new Float32Array(buffer, at, 6 * k);
  at += quantised ? 12 * k : 24 * k;
  const pos = mesh.geometry.attributes.position, nrm = mesh.geometry.attributes.normal;
  const p = pos.array, n = nrm.array;
  const ox = quantised ? grid[0] : 0, oy = quantised ? grid[1] : 0, oz = quantised ? grid[2] : 0;
  const sx = quantised ? grid[3] : 1, sy = quantised ? grid[4] : 1, sz = quantised ? grid[5] : 1;
  const ns = quantised ? 1 : 32767, bias = quantised ? 32768 : 0;  // the normal attribute holds snorm16
  for (let s = 0; s < k; s++) {
    const d = full ? s * 3 : indices[s] * 3, o = s * 3, q = (k + s) * 3;
    p[d] = ox + (sent[o] + bias) * sx; p[d + 1] = oy + (sent[o + 1] + bias) * sy; p[d + 2] = oz + (sent[o + 2] + bias) * sz;
    n[d] = Math.round(sent[q] * ns); n[d + 1] = Math.round(sent[q + 1] * ns); n[d + 2] = Math.round(sent[q + 2] * ns);
  }
  if (full) {
    pos.clearUpdateRanges(); nrm.clearUpdateRanges();  // the whole buffers go up at the next render
    mesh.userData.fullUpload = true;
  } else if (k > 0 && UPDATE_RANGES && !mesh.userData.fullUpload) {
    markRanges([pos, nrm], indices);
  }
  if (full || k > 0) pos.needsUpdate = nrm.needsUpdate = true;
  mesh.visible = v > 0;
  if (!framed && v > 0) frameCamera(pos);
  if (bones) {
    const joints = new Float32Array(buffer, at, j * 3);
    bones.visible = viewer.skeleton && j > 0;
    if (bones.visible) {
      const line = bones.geometry.attributes.position;
      bones.userData.pairs.forEach(([a, b], s) => {
        line.array.set(joints.subarray(a * 3, a * 3 + 3), s * 6);
        line.array.set(joints.subarray(b * 3, b * 3 + 3), s * 6 + 3);
      });
      line.needsUpdate = true;
      bones.geometry.computeBoundingSphere();
    }
  }
  viewer.lastSummary = summary;
  viewer.framesApplied += 1;
  summaryShown = false;
  if (request !== null) {
    latencyMark = { input: request.inputTime, sent: request.sent, received, applied: performance.now(),
                    server: summary.evaluate_ms };
  }
  requestRender();
}

// ------------------------------------------------------------------ requests (coalesced)

let socket = null;
let seq = 0;
const inFlight = new Map(); // id -> {inputTime, sent}
let dirtySince = null;      // time of the first input event not yet sent

function nonZero() {
  const out = {};
  for (const [k, v] of Object.entries(viewer.values)) if (v !== 0) out[k] = v;
  return out;
}

function changed() {
  lastChange = performance.now();
  if (dirtySince === null) dirtySince = lastChange;
  pump();
}

function pump() {
  if (inFlight.size >= MAX_IN_FLIGHT || dirtySince === null || !socket || socket.readyState !== WebSocket.OPEN) return;
  const id = ++seq;
  inFlight.set(id, { inputTime: dirtySince, sent: performance.now() });
  dirtySince = null;
  socket.send(JSON.stringify({ type: "pose", id, epoch, lod: viewer.lod, controls: nonZero(), skeleton: viewer.skeleton }));
}

/** Close request ``id`` and any older one (the server answers in order and may skip stale
 * ones), send the next; ``id``'s {inputTime, sent}, or null if it was not in flight. */
function requestDone(id) {
  const request = inFlight.get(id) ?? null;
  for (const k of inFlight.keys()) if (k <= id) inFlight.delete(k);
  pump();
  return request;
}

// Live Link Face (dnarig view --livelink-port): the sliders follow the newest packet's controls
function followLive() {
  const live = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws/live`);
  live.onmessage = (e) => {
    const msg = JSON.parse(e.data);
    for (const [name, value] of Object.entries(msg.controls)) if (sliders.has(name)) setValue(name, value);
    viewer.liveSeq = msg.seq;
    changed();
  };
}

function connect() {
  return new Promise((resolve) => {
    const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`;
    socket = new WebSocket(url);
    socket.binaryType = "arraybuffer";
    socket.onopen = () => { setStatus("connected", true); resolve(); pump(); };
    socket.onmessage = (e) => {
      if (typeof e.data === "string") {
        const msg = JSON.parse(e.data);
        viewer.errors.push(msg.error);
        setStatus(msg.error);
        requestDone(msg.id);
      } else {
        applyFrame(e.data);
      }
    };
    socket.onclose = () => {
      setStatus("disconnected from the server; reconnecting...");
      inFlight.clear();
      setTimeout(() => connect().then(changed), 1000);
    };
  });
}

// ------------------------------------------------------------------ controls

const sliders = new Map(); // name -> {input, output, row, control}

function shortName(name) { return name.replace(/^CTRL_/, ""); }
function defaultOf(c) { return Math.min(Math.max(0, c.min), c.max); }
function fmt(x) { return x === null ? "non-finite" : Math.abs(x) >= 100 ? x.toFixed(1) : x.toFixed(3); }

function setValue(name, value) {
  const s = sliders.get(name);
  viewer.values[name] = value;
  s.input.value = String(value);
  s.output.textContent = fmt(value);
  s.row.classList.toggle("active", value !== defaultOf(s.control));
}

function buildControls(rig) {
  const groups = $("groups");
  const regions = [...new Set(rig.controls.map((c) => c.region))];
  const order = ["brows", "eyes", "nose", "cheeks", "mouth", "jaw", "tongue", "neck", "other"];
  regions.sort((a, b) => order.indexOf(a) - order.indexOf(b));
  for (const region of regions) {
    const group = document.createElement("section");
    group.className = "group";
    group.dataset.region = region;
    const members = rig.controls.filter((c) => c.region === region);
    group.innerHTML = `<header><span>${region} <span class="n">(${members.length})</span></span><button>reset</button></header><div class="sliders"></div>`;
    group.querySelector("header").addEventListener("click", (e) => {
      if (e.target.tagName !== "BUTTON") group.classList.toggle("collapsed");
    });
    group.querySelector("button").addEventListener("click", () => {
      members.forEach((c) => setValue(c.name, defaultOf(c)));
      changed();
    });
    const box = group.querySelector(".sliders");
    for (const c of members) {
      const row = document.createElement("div");
      row.className = "slider";
      row.dataset.name = c.name;
      const id = `s-${c.name}`;
      row.innerHTML = `<label for="${id}" title="${c.name} [${c.min}, ${c.max}]">${shortName(c.name)}</label>` +
        `<input type="range" id="${id}" min="${c.min}" max="${c.max}" step="${(c.max - c.min) / 1000 || 1}"` +
        `${c.max > c.min ? "" : " disabled"}><output></output>`;
      const input = row.querySelector("input"), output = row.querySelector("output");
      sliders.set(c.name, { input, output, row, control: c });
      input.addEventListener("input", () => { setValue(c.name, Number(input.value)); changed(); });
      input.addEventListener("dblclick", () => { setValue(c.name, defaultOf(c)); changed(); });
      box.appendChild(row);
      setValue(c.name, defaultOf(c));
    }
    groups.appendChild(group);
  }
  $("search").addEventListener("input", () => {
    const q = $("search").value.trim().toLowerCase();
    for (const group of groups.children) {
      let shown = 0;
      for (const row of group.querySelectorAll(".slider")) {
        const hit = !q || row.dataset.name.toLowerCase().includes(q);
        row.classList.toggle("hidden", !hit);
        shown += hit;
      }
      group.classList.toggle("hidden", shown === 0);
    }
  });
  $("reset-all").addEventListener("click", () => {
    rig.controls.forEach((c) => setValue(c.name, defaultOf(c)));
    changed();
  });
}

// ------------------------------------------------------------------ inspector

function showSummary(s) {
  $("warnings").textContent = s.warnings.join("\n");
  const rows = {
    raw: s.raw.map(([n, v]) => [n, fmt(v)]),
    psd: s.psd.map(([n, v]) => [n, fmt(v)]),
    joints: s.joints.map((j) => [j.name, `t ${fmt(j.translation)} r ${fmt(j.rotation)}${j.scale ? ` s ${fmt(j.scale)}` : ""}`]),
    blend_shapes: s.blend_shapes.map(([n, v]) => [n, fmt(v)]),
    animated_maps: s.animated_maps.map(([n, v]) => [n, fmt(v)]),
  };
  for (const [key, list] of Object.entries(rows)) {
    const table = $(`panel-${key}`);
    table.replaceChildren(...list.slice(0, 200).map(([n, v]) => {
      const tr = document.createElement("tr");
      const a = document.createElement("td"), b = document.createElement("td");
      a.textContent = n; a.title = n; b.textContent = v; b.className = "v";
      tr.append(a, b);
      return tr;
    }));
    document.querySelector(`[data-count="${key}"]`).textContent = `(${list.length})`;
  }
}

// ------------------------------------------------------------------ poses, clips, export

function setStatus(text, ok = false) {
  const el = $("status");
  el.textContent = text;
  el.title = text;
  el.classList.toggle("ok", ok);
}

async function fetchJson(url, options) {
  const r = await fetch(url, options);
  const body = await r.json();
  if (!r.ok) throw new Error(body.error || `HTTP ${r.status}`);
  return body;
}

function download(blob, filename) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = filename;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}

function poseDocument() {
  return { format: "dnarig-pose", version: 1, rig: viewer.rig.name, lod: viewer.lod, controls: nonZero() };
}

async function loadPose(file) {
  const text = await file.text();
  let doc;
  try { doc = JSON.parse(text); } catch { throw new Error(`${file.name} is not JSON`); }
  const pose = await fetchJson("/api/pose/validate", { method: "POST", body: JSON.stringify(doc),
    headers: { "content-type": "application/json" } });
  viewer.rig.controls.forEach((c) => setValue(c.name, pose.controls[c.name] ?? defaultOf(c)));
  await switchLod(pose.lod);
  changed();
  setStatus(`loaded pose ${file.name}`, true);
}

const clip = { data: null, frame: 0, playing: false, start: 0 };

function showClipFrame(k) {
  const d = clip.data;
  clip.frame = Math.min(Math.max(k, 0), d.frames.length - 1);
  const values = d.frames[clip.frame];
  d.names.forEach((n, i) => { if (sliders.has(n)) setValue(n, values[i]); });
  $("clip-scrub").value = String(clip.frame);
  $("clip-frame").textContent = `${clip.frame + 1} / ${d.frames.length}`;
  changed();
}

function clipTick(now) {
  if (!clip.playing) return;
  const k = Math.floor(((now - clip.start) / 1000) * clip.data.fps);
  if (k >= clip.data.frames.length) {
    // a slow page may skip frames, but playback always ends on the last one
    if (clip.frame !== clip.data.frames.length - 1) showClipFrame(clip.data.frames.length - 1);
    setPlaying(false);
    viewer.playbacksFinished += 1;
    return;
  }
  if (k !== clip.frame) showClipFrame(k);
  requestAnimationFrame(clipTick);
}

function setPlaying(on) {
  clip.playing = on && clip.data !== null;
  $("clip-play").textContent = clip.playing ? "Pause" : "Play";
  if (clip.playing) {
    if (clip.frame >= clip.data.frames.length - 1) clip.frame = 0;
    clip.start = performance.now() - (clip.frame / clip.data.fps) * 1000;
    requestAnimationFrame(clipTick);
  }
}

async function loadClip(file) {
  const data = await fetchJson(`/api/clip?filename=${encodeURIComponent(file.name)}`, { method: "POST", body: file });
  clip.data = data;
  $("clip-scrub").max = String(data.frames.length - 1);
  $("clip-scrub").disabled = false;
  $("clip-play").disabled = false;
  showClipFrame(0);
  setStatus(`loaded clip ${file.name}: ${data.frames.length} frames at ${data.fps} fps`, true);
}

async function exportGlb() {
  const body = clip.data ? { lod: viewer.lod, clip: clip.data } : { lod: viewer.lod, controls: nonZero() };
  const r = await fetch("/api/export/glb", { method: "POST", body: JSON.stringify(body),
    headers: { "content-type": "application/json" } });
  if (!r.ok) throw new Error((await r.json()).error);
  download(await r.blob(), `${viewer.rig.name || "pose"}${clip.data ? "-clip" : ""}.glb`);
  setStatus("exported .glb", true);
}

async function switchLod(lod) {
  if (lod === viewer.lod && mesh) return;
  await loadLod(lod);
  $("lod").value = String(lod);
  changed();
}

function guard(fn) {
  return (...args) => fn(...args).catch((e) => { viewer.errors.push(String(e.message || e)); setStatus(String(e.message || e)); });
}

// ------------------------------------------------------------------ start

async function main() {
  const rig = await fetchJson("/api/rig");
  viewer.rig = rig;
  $("rig-name").textContent = rig.name || "dnarig view";
  document.title = `dnarig view: ${rig.name}`;
  rig.lods.forEach((l, k) => {
    const o = document.createElement("option");
    o.value = String(k);
    o.textContent = `${k} (${l.vertex_count} v)`;
    $("lod").appendChild(o);
  });
  buildControls(rig);
  $("lod").addEventListener("change", guard(() => switchLod(Number($("lod").value))));
  $("skeleton").addEventListener("change", () => { viewer.skeleton = $("skeleton").checked; changed(); });
  $("pose-save").addEventListener("click", () => {
    download(new Blob([JSON.stringify(poseDocument(), null, 1)], { type: "application/json" }), `${rig.name || "pose"}-pose.json`);
  });
  $("pose-load").addEventListener("change", guard(async (e) => { if (e.target.files[0]) await loadPose(e.target.files[0]); e.target.value = ""; }));
  $("clip-load").addEventListener("change", guard(async (e) => { if (e.target.files[0]) await loadClip(e.target.files[0]); e.target.value = ""; }));
  $("clip-play").addEventListener("click", () => setPlaying(!clip.playing));
  $("clip-scrub").addEventListener("input", () => { setPlaying(false); showClipFrame(Number($("clip-scrub").value)); });
  $("export-glb").addEventListener("click", guard(exportGlb));
  resize();
  await loadLod(0);
  await connect();
  if ((await fetchJson("/api/livelink")).enabled) followLive();
  changed();
  viewer.ready = true;
}

/** Screen box (CSS pixels, relative to the canvas) of the given vertices as last drawn. */
viewer.projectBox = (indices) => {
  const p = mesh.geometry.attributes.position, v = new THREE.Vector3(), r = canvas.getBoundingClientRect();
  const box = { x0: Infinity, y0: Infinity, x1: -Infinity, y1: -Infinity };
  for (const i of indices) {
    v.fromBufferAttribute(p, i).project(camera);
    const x = (v.x + 1) / 2 * r.width, y = (1 - v.y) / 2 * r.height;
    box.x0 = Math.min(box.x0, x); box.x1 = Math.max(box.x1, x);
    box.y0 = Math.min(box.y0, y); box.y1 = Math.max(box.y1, y);
  }
  return box;
};

/** True when every change has been sent, answered, applied and drawn at full resolution, with the
 * inspector panels showing the newest summary (tests wait on it). */
viewer.idle = () => inFlight.size === 0 && dirtySince === null && !renderQueued && !sharpPending &&
  summaryShown && viewer.framesDrawn === viewer.framesApplied;

/** Set every GUI control (those left out to their default) and send the pose (for layers.js). */
viewer.setControls = (values) => {
  viewer.rig.controls.forEach((c) => setValue(c.name, values[c.name] ?? defaultOf(c)));
  changed();
};

main().catch((e) => { viewer.errors.push(String(e)); setStatus(String(e)); console.error(e); });
