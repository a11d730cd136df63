// GPU-path bench page: the dnarig-exported .glb drawn by three.js (SkinnedMesh + morph targets
// evaluated in the vertex shader); per pose the bench server sends only the LOD's joint local
// TRS and the blend shape channel weights. Same request discipline as the shipped board (one
// request in flight, the latest state sent when its reply arrives) and the same latency
// definition (first input event a request covers -> the animation frame that rendered its reply).
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";

const HEADER_WORDS = 3;  // id, joint count, channel count (see bench_viewer.py)
const TRS = 10;          // per joint: translation 3, quaternion xyzw 4, scale 3
const params = new URLSearchParams(location.search);
const width = Number(params.get("w") || 800), height = Number(params.get("h") || 600);

const bench = {
  ready: false, framesApplied: 0, renders: 0, values: {}, errors: [], loadPhases: {},
  stats: { latencies: [] },
};
window.gpuBench = bench;

const canvas = document.getElementById("canvas");
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
renderer.setSize(width, height);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x2b2f36);
const camera = new THREE.PerspectiveCamera(30, width / height, 0.001, 1000);
scene.add(new THREE.HemisphereLight(0xffffff, 0x404050, 1.6));
const key = new THREE.DirectionalLight(0xffffff, 1.8);
camera.add(key);
key.position.set(0.5, 0.6, 1);
scene.add(camera);

let bones = [];        // glTF node j = DNA joint j
let lodJoints = [];    // DNA joint index of each TRS row
let morphMeshes = [];  // [{mesh, channels: channel index per morph target}]
let latencyMark = null;

let renderQueued = false;
function requestRender() {
  if (renderQueued) return;
  renderQueued = true;
  requestAnimationFrame(render);
}

function render() {
  renderQueued = false;
  renderer.render(scene, camera);
  bench.renders += 1;
  if (latencyMark !== null) {
    const ms = performance.now() - latencyMark;
    latencyMark = null;
    bench.stats.latencies.push(ms);
  }
}

function frameCamera(root) {
  const box = new THREE.Box3().setFromObject(root, true);
  const center = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3()).length() || 1;
  camera.position.set(center.x, center.y, center.z + size * 1.9);
  camera.lookAt(center);
  camera.near = size / 100;
  camera.far = size * 100;
  camera.updateProjectionMatrix();
}

function applyFrame(buffer) {
  const [id, j, c] = new Uint32Array(buffer, 0, HEADER_WORDS);
  const floats = new Float32Array(buffer, HEADER_WORDS * 4);
  const inputTime = requestDone(id);
  for (let k = 0; k < j; k++) {
    const b = bones[lodJoints[k]], o = k * TRS;
    b.position.set(floats[o], floats[o + 1], floats[o + 2]);
    b.quaternion.set(floats[o + 3], floats[o + 4], floats[o + 5], floats[o + 6]);
    b.scale.set(floats[o + 7], floats[o + 8], floats[o + 9]);
  }
  const weights = floats.subarray(j * TRS, j * TRS + c);
  for (const { mesh, channels } of morphMeshes) {
    const infl = mesh.morphTargetInfluences;
    for (let i = 0; i < channels.length; i++) infl[i] = weights[channels[i]];
  }
  bench.framesApplied += 1;
  if (inputTime !== null) latencyMark = inputTime;
  requestRender();
}

// ------------------------------------------------------------------ requests (coalesced, as app.js)

let socket = null, seq = 0, inFlight = null, dirtySince = null;

function changed() {
  if (dirtySince === null) dirtySince = performance.now();
  pump();
}

function pump() {
  if (inFlight || dirtySince === null || !socket || socket.readyState !== WebSocket.OPEN) return;
  const id = ++seq;
  inFlight = { id, inputTime: dirtySince };
  dirtySince = null;
  const controls = {};
  for (const [k, v] of Object.entries(bench.values)) if (v !== 0) controls[k] = v;
  socket.send(JSON.stringify({ id, controls }));
}

function requestDone(id) {
  let inputTime = null;
  if (inFlight && inFlight.id === id) { inputTime = inFlight.inputTime; inFlight = null; }
  pump();
  return inputTime;
}

function connect() {
  return new Promise((resolve) => {
    socket = new WebSocket(`ws://${location.host}/ws`);
    socket.binaryType = "arraybuffer";
    socket.onopen = () => resolve();
    socket.onmessage = (e) => {
      if (typeof e.data === "string") { bench.errors.push(JSON.parse(e.data).error); return; }
      applyFrame(e.data);
    };
  });
}

/** Set GUI control ``name`` to ``value`` through the same path a slider's input event takes. */
bench.set = (name, value) => { bench.values[name] = value; changed(); };

async function main() {
  const t0 = performance.now();
  const [info, gltf] = await Promise.all([
    fetch("/api/info").then((r) => r.json()),
    new GLTFLoader().loadAsync("/model.glb"),
  ]);
  bench.loadPhases.fetchParse = performance.now() - t0;
  lodJoints = info.lod_joints;
  const channelOf = new Map(info.channels.map((n, i) => [n, i]));
  gltf.scene.traverse((o) => {
    if (o.isSkinnedMesh && bones.length === 0) bones = o.skeleton.bones;
    if (o.isMesh && o.morphTargetInfluences) {
      const names = Object.entries(o.morphTargetDictionary).sort((a, b) => a[1] - b[1]).map(([n]) => n);
      morphMeshes.push({ mesh: o, channels: names.map((n) => channelOf.get(n)) });
    }
    if (o.isMesh) { o.frustumCulled = false; o.material.side = THREE.DoubleSide; }
  });
  bench.morphTargets = morphMeshes.map(({ mesh }) => mesh.morphTargetInfluences.length);
  scene.add(gltf.scene);
  frameCamera(gltf.scene);
  const t1 = performance.now();
  renderer.compile(scene, camera);
  bench.loadPhases.compile = performance.now() - t1;
  await connect();
  changed();
  bench.ready = true;
}

main().catch((e) => { bench.errors.push(String(e)); console.error(e); });
