// The isospline viewer page: it talks to the server only through the HTTP API (README.md,
// "Viewer"). Controls edit a local copy of the scene and POST partial scenes to /api/scene; frames
// come by polling GET /api/frame.png: small while the user drags, then full size, then more
// samples per pixel while nothing changes. A newer frame request (or a scene change) cancels the
// frame in flight on the server, so the view lags the mouse by at most one small frame.
"use strict";

(() => {
  const $ = (id) => document.getElementById(id);
  const params = new URLSearchParams(location.search);
  // The token of a non-default bind arrived as ?token=; the server keeps it in a cookie, so the
  // address bar (and screenshots, bookmarks) need not show it.
  if (params.has("token")) history.replaceState(null, "", location.pathname);
  const maxIdleSpp = Math.max(1, parseInt(params.get("maxspp") || "16", 10) || 16);
  const DRAG_SCALE = 0.25;    // frames while dragging: a quarter of the size (1/16 of the pixels)
  const DRAG_PAUSE_MS = 200;  // input older than this counts as stopped

  const state = {
    scene: null,         // the last scene the server confirmed
    volume: null,        // GET /api/volume: range, histogram, world box
    model: null,         // the local copy the controls edit
    generation: -1,      // the server's generation of `scene`
    pending: null,       // partial scene not yet posted
    posting: false,
    frameBusy: false,
    lastDrag: 0,         // time of the last drag input
    shown: { generation: -1, level: -1, width: 0, height: 0, spp: 0 },
    frameUrl: null,      // object URL of the frame shown
    framePng: null,      // its bytes (Blob)
    frames: 0,
    errors: 0,
  };

  // ---------- HTTP ----------

  async function api(path, options = {}) {
    const response = await fetch(path, { credentials: "same-origin", cache: "no-store", ...options });
    if (!response.ok && response.status !== 409) {
      let message = response.status + " " + response.statusText;
      try { message = (await response.json()).error || message; } catch (e) { /* not JSON */ }
      const error = new Error(message);
      error.status = response.status;
      throw error;
    }
    return response;
  }

  function showMessage(text) { $("message").textContent = text || ""; }

  // ---------- progressive frames ----------

  function levels() {
    const full = state.model.image;
    const list = [
      { width: Math.max(1, Math.round(full.width * DRAG_SCALE)), height: Math.max(1, Math.round(full.height * DRAG_SCALE)), spp: 1 },
      { width: full.width, height: full.height, spp: full.samples_per_pixel },
    ];
    for (const spp of [4, 16]) if (spp > full.samples_per_pixel && spp <= maxIdleSpp) list.push({ width: full.width, height: full.height, spp });
    return list;
  }

  const dragging = () => performance.now() - state.lastDrag < DRAG_PAUSE_MS;

  // The level the next frame should have, or -1 when the view is as good as it gets.
  function nextLevel() {
    const list = levels();
    const shown = state.shown;
    if (dragging()) return shown.generation === state.generation && shown.level === 0 ? -1 : 0;
    if (shown.generation !== state.generation) return 1;
    return shown.level + 1 < list.length ? shown.level + 1 : -1;
  }

  let refineTimer = null;
  async function pumpFrames() {
    if (state.frameBusy || state.posting || state.pending || !state.model) return;
    const level = nextLevel();
    if (level < 0) {
      // Still dragging without a change: look again when the drag pauses.
      if (dragging() && !refineTimer) refineTimer = setTimeout(() => { refineTimer = null; pumpFrames(); }, DRAG_PAUSE_MS);
      return;
    }
    const { width, height, spp } = levels()[level];
    state.frameBusy = true;
    try {
      const response = await api(`/api/frame.png?width=${width}&height=${height}&spp=${spp}`);
      if (response.status === 200) {
        const generation = parseInt(response.headers.get("X-Isospline-Generation"), 10);
        const blob = await response.blob();
        if (generation === state.generation) {
          if (state.frameUrl) URL.revokeObjectURL(state.frameUrl);
          state.frameUrl = URL.createObjectURL(blob);
          state.framePng = blob;
          state.shown = { generation, level, width, height, spp };
          state.frames++;
          $("view").src = state.frameUrl;
          updateStats(width, height, spp);
        }
      }
      // 409: a newer request cancelled this frame; the loop asks again.
    } catch (error) {
      state.errors++;
      showMessage(error.message);
      await new Promise((resolve) => setTimeout(resolve, 500));
    } finally {
      state.frameBusy = false;
    }
    pumpFrames();
  }

  async function updateStats(width, height, spp) {
    try {
      const stats = await (await api("/api/stats")).json();
      $("stat-frame").textContent = `${width}×${height}, ${spp} spp`;
      $("stat-mrays").textContent = ((stats.rays_per_s || 0) / 1e6).toFixed(2);
      $("stat-cells").textContent = (stats.active_cells || 0).toLocaleString("en");
      $("stat-build").textContent = ((stats.load_s || 0) + (stats.prefilter_s || 0) + (stats.bounds_s || 0) + (stats.build_s || 0)).toFixed(3) + " s";
      $("stat-render").textContent = (stats.render_s || 0).toFixed(3) + " s";
    } catch (e) { /* stats are cosmetic */ }
  }

  // ---------- scene changes ----------

  function mergeInto(target, patch) {
    for (const [key, value] of Object.entries(patch)) {
      if (value && typeof value === "object" && !Array.isArray(value) && target[key] && typeof target[key] === "object" && !Array.isArray(target[key]))
        mergeInto(target[key], value);
      else target[key] = value;
    }
    return target;
  }

  // Queues a partial scene (merged with what is queued) and posts it as soon as none is in flight.
  function change(patch, { drag = false } = {}) {
    state.pending = mergeInto(state.pending || {}, JSON.parse(JSON.stringify(patch)));
    if (drag) state.lastDrag = performance.now();
    postPending();
  }

  async function postPending() {
    if (state.posting || !state.pending) return;
    const patch = state.pending;
    state.pending = null;
    state.posting = true;
    try {
      const response = await api("/api/scene", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(patch) });
      state.scene = await response.json();
      state.generation = parseInt(response.headers.get("X-Isospline-Generation"), 10);
      showMessage("");
    } catch (error) {
      // The server refused the change and kept its scene: show why and return the controls to it.
      state.errors++;
      showMessage(error.message);
      await loadScene();
    } finally {
      state.posting = false;
    }
    if (state.pending) postPending();
    else pumpFrames();
  }

  async function loadScene() {
    const response = await api("/api/scene");
    state.scene = await response.json();
    state.generation = parseInt(response.headers.get("X-Isospline-Generation"), 10);
    state.model = JSON.parse(JSON.stringify(state.scene));
    buildControls();
  }

  // The whole surfaces list of the model, with nulls removing what the server has beyond it.
  function surfacesPatch() {
    const list = state.model.surfaces.map((s) => ({ ...s }));
    for (let i = list.length; i < state.scene.surfaces.length; i++) list.push(null);
    return { surfaces: list };
  }

  // ---------- colours: the scene's are linear RGB, the colour picker's sRGB ----------

  const toSrgb = (c) => (c <= 0.0031308 ? 12.92 * c : 1.055 * Math.pow(c, 1 / 2.4) - 0.055);
  const toLinear = (c) => (c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4));
  const hexFromLinear = (rgb) => "#" + rgb.map((c) => Math.round(255 * Math.min(1, Math.max(0, toSrgb(c)))).toString(16).padStart(2, "0")).join("");
  const linearFromHex = (hex) => [1, 3, 5].map((i) => +toLinear(parseInt(hex.substr(i, 2), 16) / 255).toFixed(4));

  // ---------- controls ----------

  function drawHistogram(canvas) {
    const counts = state.volume.histogram.counts;
    const w = (canvas.width = canvas.clientWidth * devicePixelRatio || 256);
    const h = (canvas.height = canvas.clientHeight * devicePixelRatio || 34);
    const ctx = canvas.getContext("2d");
    const top = Math.log1p(Math.max(...counts));
    ctx.fillStyle = "#4a5060";
    counts.forEach((c, i) => {
      const bar = (Math.log1p(c) / top) * h * 0.9;
      ctx.fillRect((i * w) / counts.length, h - bar, Math.ceil(w / counts.length), bar);
    });
  }

  function surfaceControl(surface, index) {
    const { min, max } = state.volume;
    const step = max > min ? (max - min) / 1000 : 1;
    const box = document.createElement("div");
    box.className = "surface";
    box.innerHTML = `
      <div class="row"><b>${index + 1}</b>
        <input type="number" class="iso-value" step="any" aria-label="isovalue">
        <input type="color" class="color" aria-label="colour">
        <button type="button" class="remove" title="remove this surface">&times;</button></div>
      <div class="iso-track"><canvas></canvas>
        <input type="range" class="iso" min="${min}" max="${max}" step="${step}" aria-label="isovalue"></div>
      <label>opacity <input type="range" class="opacity" min="0.05" max="1" step="0.01"></label>`;
    const iso = box.querySelector(".iso");
    const isoValue = box.querySelector(".iso-value");
    iso.value = isoValue.value = surface.iso;
    box.querySelector(".color").value = hexFromLinear(surface.color);
    box.querySelector(".opacity").value = surface.opacity;
    iso.addEventListener("input", () => {
      surface.iso = +(+iso.value).toPrecision(6);
      isoValue.value = surface.iso;
      change(surfacesPatch(), { drag: true });
    });
    iso.addEventListener("change", () => { state.lastDrag = 0; pumpFrames(); });
    isoValue.addEventListener("change", () => {
      surface.iso = +isoValue.value;
      iso.value = surface.iso;
      change(surfacesPatch());
    });
    box.querySelector(".color").addEventListener("input", (e) => {
      surface.color = linearFromHex(e.target.value);
      change(surfacesPatch(), { drag: true });
    });
    box.querySelector(".opacity").addEventListener("input", (e) => {
      surface.opacity = +e.target.value;
      change(surfacesPatch(), { drag: true });
    });
    box.querySelector(".remove").addEventListener("click", () => {
      if (state.model.surfaces.length === 1) return showMessage("a scene needs at least one surface");
      state.model.surfaces.splice(index, 1);
      change(surfacesPatch());
      buildSurfaces();
    });
    requestAnimationFrame(() => drawHistogram(box.querySelector("canvas")));
    return box;
  }

  function buildSurfaces() {
    const list = $("surfaces");
    list.replaceChildren(...state.model.surfaces.map(surfaceControl));
  }

  function clipAxisRange() {
    const axis = +$("clip-axis").value;
    const [lo, hi] = state.volume.world_box;
    return [lo[axis], hi[axis], axis];
  }

  function clipPatch() {
    if (!$("clip-on").checked) return { clip: { planes: [] } };
    const [lo, hi, axis] = clipAxisRange();
    const at = lo + ((hi - lo) * $("clip-pos").value) / 1000;
    const sign = $("clip-flip").checked ? -1 : 1;
    const n = [0, 0, 0];
    n[axis] = sign;
    return { clip: { planes: [[...n, -sign * at]] } };
  }

  function buildControls() {
    const m = state.model;
    buildSurfaces();
    $("normals").value = m.normals;
    $("reconstruction").value = m.reconstruction;
    $("shadows").checked = !!m.shadows;
    $("ao").checked = (m.ambient_occlusion && m.ambient_occlusion.samples) > 0;
    const size = $("size");
    if (![...size.options].some((o) => +o.value === m.image.width && m.image.width === m.image.height)) {
      const option = new Option(`${m.image.width} × ${m.image.height}`, `${m.image.width}x${m.image.height}`);
      size.add(option, 0);
    }
    size.value = m.image.width === m.image.height && [...size.options].some((o) => o.value === String(m.image.width))
      ? String(m.image.width) : `${m.image.width}x${m.image.height}`;
    // An axis-aligned first plane shows on the clip controls.
    const plane = (m.clip.planes || [])[0];
    $("clip-on").checked = !!plane;
    const axis = plane ? [0, 1, 2].find((k) => plane[k] !== 0 && plane.filter((x, i) => i < 3 && i !== k && x !== 0).length === 0) : undefined;
    if (axis !== undefined) {
      $("clip-axis").value = String(axis);
      $("clip-flip").checked = plane[axis] < 0;
      const [lo, hi] = clipAxisRange();
      $("clip-pos").value = String(Math.round((1000 * (-plane[3] / plane[axis] - lo)) / (hi - lo)));
    }
  }

  function wireControls() {
    $("normals").addEventListener("change", (e) => change({ normals: (state.model.normals = e.target.value) }));
    $("reconstruction").addEventListener("change", (e) => change({ reconstruction: (state.model.reconstruction = e.target.value) }));
    $("shadows").addEventListener("change", (e) => {
      state.model.shadows = e.target.checked;
      // Shadows come from directional lights: add one over the viewer's shoulder if there is none.
      const patch = { shadows: e.target.checked };
      if (e.target.checked && !state.model.lights.some((l) => l.type === "directional")) {
        state.model.lights = [...state.model.lights, { type: "directional", direction: [-0.4, 0.6, -1], intensity: 0.7 }];
        patch.lights = state.model.lights;
      }
      change(patch);
    });
    $("ao").addEventListener("change", (e) => {
      const [lo, hi] = state.volume.world_box;
      const diagonal = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
      change({ ambient_occlusion: e.target.checked ? { samples: 8, radius: +(0.08 * diagonal).toPrecision(3) } : { samples: 0 } });
    });
    $("size").addEventListener("change", (e) => {
      const [w, h] = e.target.value.split("x").map(Number);
      state.model.image.width = w;
      state.model.image.height = h || w;
      change({ image: { width: state.model.image.width, height: state.model.image.height } });
    });
    for (const id of ["clip-on", "clip-axis", "clip-flip"]) $(id).addEventListener("change", () => change(clipPatch()));
    $("clip-pos").addEventListener("input", () => {
      if (!$("clip-on").checked) $("clip-on").checked = true;
      change(clipPatch(), { drag: true });
    });
    $("add-surface").addEventListener("click", () => {
      const { min, max } = state.volume;
      const last = state.model.surfaces[state.model.surfaces.length - 1];
      state.model.surfaces.push({ iso: +(last ? (last.iso + max) / 2 : (min + max) / 2).toPrecision(6), opacity: 0.5 });
      // The server picks the palette colour; take the model back from its answer.
      change(surfacesPatch());
      const once = setInterval(() => {
        if (!state.posting && !state.pending) {
          clearInterval(once);
          state.model.surfaces = JSON.parse(JSON.stringify(state.scene.surfaces));
          buildSurfaces();
        }
      }, 50);
    });
    $("reset-camera").addEventListener("click", () => {
      state.model.camera = { type: "auto", azimuth: 30, elevation: 25, zoom: 1, fov: 35 };
      change({ camera: state.model.camera });
    });
    $("save-png").addEventListener("click", savePng);
    $("save-scene").addEventListener("click", saveScene);
  }

  // ---------- saving: the PNG as shown, and a scene that `isospline render` renders to it ----------

  function shownSpp() {
    const s = state.shown;
    return s.generation === state.generation && s.level >= 1 ? s.spp : state.model.image.samples_per_pixel;
  }

  function download(blob, name) {
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = name;
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  }

  async function savePng() {
    const { width, height } = state.model.image;
    const response = await api(`/api/image.png?width=${width}&height=${height}&spp=${shownSpp()}`);
    download(await response.blob(), "isospline.png");
  }

  async function saveScene() {
    const scene = await (await api("/api/scene")).json();
    scene.image.samples_per_pixel = shownSpp();
    scene.output = { ...scene.output, path: "isospline.png" };
    download(new Blob([JSON.stringify(scene, null, 2) + "\n"], { type: "application/json" }), "isospline_scene.json");
  }

  // ---------- mouse: orbit, pan, zoom ----------

  const sub = (a, b) => a.map((x, i) => x - b[i]);
  const add = (a, b) => a.map((x, i) => x + b[i]);
  const scale = (a, s) => a.map((x) => x * s);
  const dot = (a, b) => a.reduce((s, x, i) => s + x * b[i], 0);
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const normalize = (a) => scale(a, 1 / Math.hypot(...a));
  const round = (a) => a.map((x) => +x.toPrecision(7));

  function orbit(dx, dy) {
    const cam = state.model.camera;
    if (cam.type === "auto") {
      cam.azimuth = +(cam.azimuth - dx * 0.4).toFixed(3);
      cam.elevation = +Math.min(89, Math.max(-89, cam.elevation + dy * 0.4)).toFixed(3);
    } else {
      const offset = sub(cam.eye, cam.look_at);
      const r = Math.hypot(...offset);
      let azimuth = Math.atan2(offset[0], -offset[1]) - (dx * 0.4 * Math.PI) / 180;
      let elevation = Math.asin(offset[2] / r) + (dy * 0.4 * Math.PI) / 180;
      elevation = Math.min(1.55, Math.max(-1.55, elevation));
      const towards = [Math.cos(elevation) * Math.sin(azimuth), -Math.cos(elevation) * Math.cos(azimuth), Math.sin(elevation)];
      cam.eye = round(add(cam.look_at, scale(towards, r)));
      cam.up = [0, 0, 1];
    }
    change({ camera: cam }, { drag: true });
  }

  function zoom(factor) {
    const cam = state.model.camera;
    if (cam.type === "auto") cam.zoom = +(cam.zoom * factor).toPrecision(6);
    else if (cam.type === "orthographic") cam.height = +(cam.height / factor).toPrecision(6);
    else cam.eye = round(add(cam.look_at, scale(sub(cam.eye, cam.look_at), 1 / factor)));
    change({ camera: cam }, { drag: true });
  }

  let panReady = null;
  async function pan(dx, dy) {
    let cam = state.model.camera;
    if (cam.type === "auto") {
      // Panning moves the look-at point, which an auto camera does not have: switch to the same
      // view as an explicit perspective camera first.
      if (!panReady) panReady = api("/api/camera").then((r) => r.json()).then((c) => { state.model.camera = c; panReady = null; });
      await panReady;
      cam = state.model.camera;
    }
    const forward = normalize(sub(cam.look_at, cam.eye));
    const right = normalize(cross(forward, cam.up || [0, 0, 1]));
    const up = cross(right, forward);
    const viewHeight = cam.type === "orthographic" ? cam.height
      : 2 * Math.hypot(...sub(cam.look_at, cam.eye)) * Math.tan(((cam.fov || 35) * Math.PI) / 360);
    const perPixel = viewHeight / $("view").clientHeight;
    const move = add(scale(right, -dx * perPixel), scale(up, dy * perPixel));
    cam.eye = round(add(cam.eye, move));
    cam.look_at = round(add(cam.look_at, move));
    change({ camera: cam }, { drag: true });
  }

  function wireMouse() {
    const view = $("view");
    let last = null;
    view.addEventListener("contextmenu", (e) => e.preventDefault());
    view.addEventListener("pointerdown", (e) => {
      last = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button !== 0 };
      view.setPointerCapture(e.pointerId);
      view.classList.add("dragging");
    });
    view.addEventListener("pointermove", (e) => {
      if (!last || !state.model) return;
      const dx = e.clientX - last.x, dy = e.clientY - last.y;
      if (!dx && !dy) return;
      last.x = e.clientX;
      last.y = e.clientY;
      if (last.pan) pan(dx, dy);
      else orbit(dx, dy);
    });
    const end = () => {
      if (!last) return;
      last = null;
      view.classList.remove("dragging");
      state.lastDrag = 0;  // refine at once
      pumpFrames();
    };
    view.addEventListener("pointerup", end);
    view.addEventListener("pointercancel", end);
    view.addEventListener("wheel", (e) => {
      e.preventDefault();
      zoom(Math.exp(-e.deltaY * 0.0015));
    }, { passive: false });
  }

  // ---------- start ----------

  async function start() {
    try {
      state.volume = await (await api("/api/volume")).json();
      $("volume-name").textContent = `${state.volume.dims.join("×")} ${state.volume.format}`;
      await loadScene();
      wireControls();
      wireMouse();
      pumpFrames();
    } catch (error) {
      showMessage("cannot reach the viewer: " + error.message);
    }
  }

  // For scripts and tests: the state, whether the view has settled, and the PNG shown.
  window.isospline = {
    state,
    idle: () => !!state.model && !state.posting && !state.pending && !state.frameBusy && !dragging() && nextLevel() < 0,
    shownPng: () => new Promise((resolve) => {
      if (!state.framePng) return resolve(null);
      const reader = new FileReader();
      reader.onload = () => resolve(reader.result.split(",")[1]);
      reader.readAsDataURL(state.framePng);
    }),
  };
  start();
})();
