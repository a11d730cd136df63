// dnarig view, layers panel: a timeline of layers mixed on the server, one frame at a time.
//
// The page keeps the clock (play / pause / scrub), each layer's state (enable, weight, solo) and
// the reactions triggered so far (each at the clock time of its button press); every change asks
// /api/layers/frame for the mixed GUI values at the clock time and puts them on the sliders
// (window.dnarigViewer.setControls), whose pose transport evaluates and draws them. At most one
// frame request is in flight; the latest state is sent when it returns.
const $ = (id) => document.getElementById(id);

const layers = {
  ready: false, info: null, states: [], events: [], time: 0, playing: false, framesShown: 0, errors: [],
};
window.dnarigLayers = layers;

let inFlight = false, dirty = false, playStart = 0;

async function requestFrame() {
  if (inFlight) { dirty = true; return; }
  inFlight = true;
  dirty = false;
  try {
    const r = await fetch("/api/layers/frame", {
      method: "POST", headers: { "content-type": "application/json" },
      body: JSON.stringify({ time: layers.time, layers: layers.states, events: layers.events }),
    });
    const body = await r.json();
    if (!r.ok) throw new Error(body.error || `HTTP ${r.status}`);
    if (window.dnarigViewer.setControls) window.dnarigViewer.setControls(body.controls);
    layers.lastTime = body.time;
    layers.framesShown += 1;
  } catch (e) {
    layers.errors.push(String(e.message || e));
  } finally {
    inFlight = false;
    if (dirty) requestFrame();
  }
}

function setTime(t) {
  const d = layers.info.duration;
  layers.time = t >= 0 && t < d ? t : d > 0 ? ((t % d) + d) % d : 0;
  $("layers-time").value = String(layers.time);
  $("layers-clock").textContent = `${layers.time.toFixed(2)} s`;
  requestFrame();
}

function tick(now) {
  if (!layers.playing) return;
  setTime((now - playStart) / 1000);
  requestAnimationFrame(tick);
}

function setPlaying(on) {
  layers.playing = on;
  $("layers-play").textContent = on ? "Pause" : "Play";
  if (on) {
    playStart = performance.now() - layers.time * 1000;
    requestAnimationFrame(tick);
  }
}

function row(layer, k) {
  const tr = document.createElement("tr");
  tr.dataset.layer = String(k);
  tr.innerHTML = `<td><input type="checkbox" class="layer-enabled" checked title="enable"></td>` +
    `<td class="layer-name" title="${layer.kind}, ${layer.mode}">${layer.name}</td>` +
    `<td><input type="range" class="layer-weight" min="0" max="1" step="0.01" value="1" title="weight"></td>` +
    `<td><label title="solo"><input type="checkbox" class="layer-solo">S</label></td>`;
  const state = layers.states[k];
  tr.querySelector(".layer-enabled").addEventListener("change", (e) => { state.enabled = e.target.checked; requestFrame(); });
  tr.querySelector(".layer-weight").addEventListener("input", (e) => { state.weight = Number(e.target.value); requestFrame(); });
  tr.querySelector(".layer-solo").addEventListener("change", (e) => { state.solo = e.target.checked; requestFrame(); });
  return tr;
}

function reactionButton(label, event, emotion) {
  const b = document.createElement("button");
  b.textContent = label;
  b.dataset.reaction = emotion || event;
  b.addEventListener("click", () => {
    layers.events.push(emotion ? { event, at: layers.time, emotion } : { event, at: layers.time });
    requestFrame();
  });
  return b;
}

async function start() {
  const r = await fetch("/api/layers");
  layers.info = await r.json();
  layers.states = layers.info.layers.map(() => ({ enabled: true, weight: 1, solo: false }));
  $("layers-count").textContent = `(${layers.info.layers.length})`;
  $("layers-time").max = String(layers.info.duration);
  $("layers-table").replaceChildren(...layers.info.layers.map(row));
  const box = $("layers-reactions");
  layers.info.reactions.forEach((name) => box.appendChild(reactionButton(name, name)));
  layers.info.emotions.forEach((name) => box.appendChild(reactionButton(name, "emotion", name)));
  $("layers-play").addEventListener("click", () => setPlaying(!layers.playing));
  $("layers-time").addEventListener("input", () => { setPlaying(false); setTime(Number($("layers-time").value)); });
  while (!window.dnarigViewer || !window.dnarigViewer.ready) await new Promise((ok) => setTimeout(ok, 50));
  layers.ready = true;
}

start().catch((e) => { layers.errors.push(String(e)); console.error(e); });
