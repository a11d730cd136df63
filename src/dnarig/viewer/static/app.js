// dnarig view: GUI sliders -> WebSocket -> server-side rig evaluation + deformation -> vertices.
//
// The page keeps one pose state (GUI values, LOD, skeleton flag). A change marks the state
// dirty; at most one request is in flight, and when its reply arrives the *latest* state is sent
// (stale states are never queued). Latency = time from the first input event a request covers
// to the animation frame that rendered its reply.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const $ = (id) => document.getElementById(id);
const HEADER_WORDS = 5;  // version, id, json bytes, vertex count, joint count (see protocol.py)
const MESH_COLORS = [[/teeth/i, 0xf2ead8], [/eye/i, 0xf4f4f4], [/tongue/i, 0xc85a64], [/.*/, 0xd9a88f]];

const viewer = {
  rig: null, values: {}, lod: 0, skeleton: false,
  ready: false, framesApplied: 0, renders: 0, lastSummary: null, vertexCount: 0, errors: [],
  playbacksFinished: 0,  // clip playbacks that ran to their last frame (tests wait on it)
  stats: { latencies: [], server: [] },
};
window.dnarigViewer = viewer;

// ------------------------------------------------------------------ three.js scene

const canvas = $("canvas");
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x2b2f36);
const camera = new THREE.PerspectiveCamera(30, 1, 0.1, 10000);
const orbit = new OrbitControls(camera, canvas);
orbit.enableDamping = false;
scene.add(new THREE.HemisphereLight(0xffffff, 0x404050, 1.6));
const key = new THREE.DirectionalLight(0xffffff, 1.8);  // follows the camera
camera.add(key);
key.position.set(0.5, 0.6, 1);
scene.add(camera);

let mesh = null;            // the LOD's joined mesh
let bones = null;           // skeleton line segments
const lodCache = new Map(); // lod -> {info, indices}
let framed = false;
let latencyMark = null;     // input time whose reply was just applied, measured after render

function resize() {
  const { clientWidth: w, clientHeight: h } = canvas.parentElement;
  renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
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

function render() {
  renderQueued = false;
  renderer.render(scene, camera);
  viewer.renders += 1;
  if (latencyMark !== null) {
    const ms = performance.now() - latencyMark;
    latencyMark = null;
    const l = viewer.stats.latencies, srv = viewer.stats.server;
    l.push(ms);
    srv.push(viewer.lastSummary.evaluate_ms);
    if (l.length > 500) { l.shift(); srv.shift(); }
    $("stats").textContent = `latency: ${ms.toFixed(0)} ms (median ${median(l).toFixed(0)} ms, ` +
      `server median ${median(srv).toFixed(0)} ms, n=${l.length})`;
  }
}
orbit.addEventListener("change", requestRender);

// Back faces (the inside of the mouth and eye sockets, seen through the openings) drawn dark
// red, as the PNG renderer does, so an open mouth reads as a cavity.
function insideDark(material) {
  material.onBeforeCompile = (shader) => {
    shader.fragmentShader = shader.fragmentShader.replace("#include <color_fragment>",
      "#include <color_fragment>\n  if (!gl_FrontFacing) diffuseColor.rgb = vec3(0.30, 0.06, 0.06);");
  };
  return material;
}

async function loadLod(lod) {
  if (!lodCache.has(lod)) {
    const [info, buf] = await Promise.all([
      fetchJson(`/api/mesh/${lod}`),
      fetch(`/api/mesh/${lod}/indices`).then((r) => r.arrayBuffer()),
    ]);
    lodCache.set(lod, { info, indices: new Uint32Array(buf) });
  }
  const { info, indices } = lodCache.get(lod);
  const geo = new THREE.BufferGeometry();
  const v = info.vertex_count;
  geo.setAttribute("position", new THREE.BufferAttribute(new Float32Array(v * 3), 3).setUsage(THREE.DynamicDrawUsage));
  geo.setAttribute("normal", new THREE.BufferAttribute(new Float32Array(v * 3), 3).setUsage(THREE.DynamicDrawUsage));
  geo.setIndex(new THREE.BufferAttribute(indices, 1));
  const materials = info.meshes.map((m, k) => {
    geo.addGroup(m.first_triangle * 3, m.triangle_count * 3, k);
    const color = MESH_COLORS.find(([re]) => re.test(m.name))[1];
    return insideDark(new THREE.MeshStandardMaterial({ color, roughness: 0.65, metalness: 0, side: THREE.DoubleSide }));
  });
  if (mesh) { scene.remove(mesh); mesh.geometry.dispose(); mesh.material.forEach((m) => m.dispose()); }
  mesh = new THREE.Mesh(geo, materials);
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

function applyFrame(buffer) {
  const head = new Uint32Array(buffer, 0, HEADER_WORDS);
  const [, id, textBytes, v, j] = head;
  const at = HEADER_WORDS * 4;
  const summary = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, at, textBytes)));
  const floats = new Float32Array(buffer, at + textBytes);
  const inputTime = requestDone(id);
  if (!mesh || summary.lod !== viewer.lod || v !== viewer.vertexCount) return;  // a reply for a LOD we left
  const pos = mesh.geometry.attributes.position, nrm = mesh.geometry.attributes.normal;
  pos.array.set(floats.subarray(0, v * 3));
  nrm.array.set(floats.subarray(v * 3, v * 6));
  pos.needsUpdate = true;
  nrm.needsUpdate = true;
  mesh.geometry.computeBoundingSphere();
  mesh.visible = v > 0;
  if (!framed && v > 0) frameCamera(pos);
  if (bones) {
    const joints = floats.subarray(v * 6, v * 6 + j * 3);
    bones.visible = viewer.skeleton && j > 0;
    if (bones.visible) {
      const line = bones.geometry.attributes.position;
      bones.userData.pairs.forEach(([a, b], k) => {
        line.array.set(joints.subarray(a * 3, a * 3 + 3), k * 6);
        line.array.set(joints.subarray(b * 3, b * 3 + 3), k * 6 + 3);
      });
      line.needsUpdate = true;
      bones.geometry.computeBoundingSphere();
    }
  }
  viewer.lastSummary = summary;
  viewer.framesApplied += 1;
  showSummary(summary);
  if (inputTime !== null) latencyMark = inputTime;
  requestRender();
}

// ------------------------------------------------------------------ requests (coalesced)

let socket = null;
let seq = 0;
let inFlight = null;   // {id, inputTime}
let dirtySince = null; // time of the first input event not yet sent

function nonZero() {
  const out = {};
  for (const [k, v] of Object.entries(viewer.values)) if (v !== 0) out[k] = v;
  return out;
}

function changed() {
  if (dirtySince === null) dirtySince = performance.now();
  pump();
}

function pump() {
  if (inFlight || dirtySince === null || !socket || socket.readyState !== WebSocket.OPEN) return;
  const id = ++seq;
  inFlight = { id, inputTime: dirtySince };
  dirtySince = null;
  socket.send(JSON.stringify({ type: "pose", id, lod: viewer.lod, controls: nonZero(), skeleton: viewer.skeleton }));
}

/** Close the request ``id`` (if it is the one in flight), send the next; its input time or null. */
function requestDone(id) {
  let inputTime = null;
  if (inFlight && inFlight.id === id) {
    inputTime = inFlight.inputTime;
    inFlight = null;
  }
  pump();
  return inputTime;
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
      inFlight = null;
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

main().catch((e) => { viewer.errors.push(String(e)); setStatus(String(e)); console.error(e); });
