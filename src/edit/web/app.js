// The editor page's logic: reads the scene, sends edits (latest wins), shows the
// frames as they come, and draws the function, view-volume and transform windows.
'use strict';
const token = new URLSearchParams(location.search).get('token') || '';
const $ = (id) => document.getElementById(id);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
// State, visible to scripts and tests as window.cz.
const cz = (window.cz = {
  scene: null, proj: 0, lastSeq: 0, frame: null, sent: {}, latencies: [], warpVersion: -1,
  warpTriangles: 0, drag: null, ctrl: null, inFlight: false, queued: null, saved: null, shown: null,
});

async function api(method, path, body) {
  const opt = { method, headers: { 'X-Cezanne-Token': token } };
  if (body !== undefined) {
    opt.headers['Content-Type'] = 'application/json';
    opt.body = JSON.stringify(body);
  }
  const r = await fetch(path, opt);
  const type = r.headers.get('Content-Type') || '';
  const data = type.startsWith('application/json') ? await r.json() : null;
  return { ok: r.ok, status: r.status, data };
}

function showError(message) { $('error').textContent = message || ''; }
function status(text) { $('status').textContent = text; }

// Edits go one at a time; keys changed meanwhile are merged and sent next.
// `merge`: fold into the previous undo step (the moves of one drag after its first).
function edit(set, merge = false) {
  cz.queuedMerge = cz.queued ? cz.queuedMerge && merge : merge;
  cz.queued = Object.assign(cz.queued || {}, set);
  pump();
}
async function pump() {
  if (cz.inFlight || !cz.queued) return;
  const set = cz.queued, merge = cz.queuedMerge;
  cz.queued = null;
  cz.inFlight = true;
  const t0 = performance.now();
  try {
    const r = await api('POST', '/api/edit', merge ? { set, merge } : { set });
    if (r.ok) {
      const v = r.data.version, post = performance.now() - t0;
      // The frame may have come (and been shown) before this answer did.
      if (cz.frame && cz.frame.version >= v) cz.latencies.push(latency(v, t0, post, cz.frame, r.data.validate_ms));
      else cz.sent[v] = { t0, post, validate: r.data.validate_ms };
      showError('');
      // The windows are redrawn once the picture is up (or after 300 ms): the
      // scene's request and the redrawing do not compete with the first frame.
      if (!cz.drag) {
        if (!(cz.frame && cz.frame.version >= v))
          await Promise.race([new Promise((done) => { cz.shown = { version: v, done }; }), sleep(300)]);
        await loadScene();
      }
    } else {
      showError(r.data ? r.data.message : 'HTTP ' + r.status);
      if (!cz.drag) await loadScene();  // back to the last good values
    }
  } finally {
    cz.inFlight = false;
  }
  pump();
}
cz.edit = edit;

// From sending edit `version` to the first frame that shows it, decoded on the
// page; `post` the edit request's own round trip (`validate` the server's part
// of it), `frame` that frame's facts.
function latency(version, t0, post, frame, validate) {
  return { version, ms: frame.shownAt - t0, post, validate, received: frame.receivedAt - t0, stage: frame.stage, final: frame.final,
    width: frame.width, height: frame.height, timing: frame.timing };
}

// Frames: one long poll after another; each new one replaces the picture.
async function frameLoop() {
  for (;;) {
    try {
      const r = await fetch('/api/frame?format=rgb&wait=5000&seq=' + cz.lastSeq, { headers: { 'X-Cezanne-Token': token } });
      if (r.status !== 200) { await sleep(r.status === 204 ? 50 : 500); continue; }
      const seq = +r.headers.get('X-Cezanne-Seq');
      if (seq <= cz.lastSeq) continue;
      const version = +r.headers.get('X-Cezanne-Version');
      const stage = +r.headers.get('X-Cezanne-Stage');
      const final = r.headers.get('X-Cezanne-Final') === '1';
      const received = performance.now();
      // Raw 8-bit RGB: one read and a copy, no image decoding.
      const w = +r.headers.get('X-Cezanne-Width'), h = +r.headers.get('X-Cezanne-Height');
      const rgb = new Uint8Array(await r.arrayBuffer());
      if (rgb.length !== w * h * 3) continue;
      const canvas = $('preview');
      if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
      const pixels = new ImageData(w, h), d = pixels.data;
      for (let i = 0, j = 0; i < rgb.length; i += 3, j += 4) {
        d[j] = rgb[i]; d[j + 1] = rgb[i + 1]; d[j + 2] = rgb[i + 2]; d[j + 3] = 255;
      }
      canvas.getContext('2d').putImageData(pixels, 0, 0);
      const now = performance.now();
      cz.lastSeq = seq;
      cz.frame = { seq, version, stage, final, width: w, height: h,
        reshaded: r.headers.get('X-Cezanne-Reshaded') === '1', renderMs: +r.headers.get('X-Cezanne-Render-Ms'),
        timing: JSON.parse(r.headers.get('X-Cezanne-Timing') || '{}'), receivedAt: received, shownAt: now };
      if (cz.shown && version >= cz.shown.version) { cz.shown.done(); cz.shown = null; }
      for (const v of Object.keys(cz.sent)) {
        if (+v <= version) {
          cz.latencies.push(latency(+v, cz.sent[v].t0, cz.sent[v].post, cz.frame, cz.sent[v].validate));
          delete cz.sent[v];
        }
      }
      $('frameInfo').textContent = `${w}x${h} ${final ? 'final' : 'preview'}` +
        `${cz.frame.reshaded ? ' (reshaded)' : ''}, ${cz.frame.renderMs.toFixed(1)} ms`;
    } catch (e) {
      await sleep(500);
    }
  }
}

function currentProjection() { return cz.scene ? cz.scene.projections[cz.proj] : null; }
const key = (name) => `projection.${cz.proj}.${name}`;

async function loadScene() {
  const r = await api('GET', '/api/scene');
  if (!r.ok) { showError(r.data ? r.data.message : 'HTTP ' + r.status); return; }
  cz.scene = r.data;
  if (cz.proj >= cz.scene.projections.length) cz.proj = 0;
  $('file').textContent = cz.scene.file;
  $('undo').disabled = !cz.scene.can_undo;
  $('redo').disabled = !cz.scene.can_redo;
  $('view').value = cz.scene.view;
  const sel = $('projection');
  sel.innerHTML = '';
  cz.scene.projections.forEach((p, i) => sel.add(new Option(p.name, i)));
  sel.value = cz.proj;
  const p = currentProjection();
  cz.ctrl = { n: p.n.slice(), center: p.center.map((c) => c.slice()) };
  $('preset').value = '';
  setIfIdle('kx', p.skew[0]); setIfIdle('ky', p.skew[1]); setIfIdle('kz', p.skew[2]);
  setIfIdle('pivot', p.skew_pivot);
  $('surfKind').value = p.surface.kind;
  fillSurface(p.surface);
  drawFunctions();
  drawVolume();
  fillObjects();
  status(`version ${cz.scene.version}`);
  scheduleWarp();
}
function setIfIdle(id, v) { if (document.activeElement !== $(id)) $(id).value = +(+v).toFixed(6); }

// --- Function window -------------------------------------------------------
const pad = 28;
function curveFrame(canvas, lo, hi) {
  const w = canvas.width, h = canvas.height;
  const s = cz.scene;
  const [z0, z1] = s.depth_range;
  return {
    x: (t) => pad + t * (w - 2 * pad),
    xz: (z) => pad + (z1 > z0 ? (z - z0) / (z1 - z0) : 0) * (w - 2 * pad),
    y: (v) => h - pad + ((v - lo) / (hi - lo)) * (2 * pad - h),
    inv: (py) => lo + ((py - (h - pad)) / (2 * pad - h)) * (hi - lo),
    lo, hi, w, h,
  };
}
function rangeOf(values, minLo, minHi) {
  let lo = Math.min(minLo, ...values), hi = Math.max(minHi, ...values);
  const m = 0.15 * (hi - lo || 1);
  return [lo - m, hi + m];
}
function axes(ctx, f, label) {
  const s = cz.scene;
  ctx.clearRect(0, 0, f.w, f.h);
  ctx.strokeStyle = '#bbb'; ctx.fillStyle = '#555'; ctx.lineWidth = 1;
  ctx.strokeRect(pad, pad, f.w - 2 * pad, f.h - 2 * pad);
  ctx.font = '10px sans-serif';
  ctx.fillText(f.hi.toFixed(2), 2, pad + 4);
  ctx.fillText(f.lo.toFixed(2), 2, f.h - pad);
  ctx.fillText('z ' + s.depth_range[0].toPrecision(3), pad, f.h - 8);
  ctx.fillText(s.depth_range[1].toPrecision(3), f.w - pad - 24, f.h - 8);
  ctx.fillText(label, pad + 4, pad - 8);
  if (f.lo < 0 && f.hi > 0) {
    ctx.setLineDash([3, 3]); ctx.beginPath(); ctx.moveTo(pad, f.y(0)); ctx.lineTo(f.w - pad, f.y(0)); ctx.stroke();
    ctx.setLineDash([]);
  }
}
function series(ctx, f, zs, vals, ctrl, color) {
  ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.beginPath();
  zs.forEach((z, k) => (k ? ctx.lineTo(f.xz(z), f.y(vals[k])) : ctx.moveTo(f.xz(z), f.y(vals[k]))));
  ctx.stroke();
  ctx.lineWidth = 1; ctx.setLineDash([2, 3]); ctx.beginPath();
  ctrl.forEach((v, i) => (i ? ctx.lineTo(f.x(i / 3), f.y(v)) : ctx.moveTo(f.x(0), f.y(v))));
  ctx.stroke(); ctx.setLineDash([]);
  ctx.fillStyle = color;
  ctrl.forEach((v, i) => { ctx.beginPath(); ctx.arc(f.x(i / 3), f.y(v), 5, 0, 2 * Math.PI); ctx.fill(); });
}
function nFrame() {
  const c = $('nCurve');
  if (!(cz.drag && cz.drag.canvas === c)) cz.nRange = rangeOf(cz.ctrl.n.concat(currentProjection().curves.n), -2, 1);
  return curveFrame(c, cz.nRange[0], cz.nRange[1]);
}
function cFrame() {
  const c = $('cCurve');
  const p = currentProjection();
  const all = cz.ctrl.center.flat().concat(p.curves.cx, p.curves.cy);
  if (!(cz.drag && cz.drag.canvas === c)) cz.cRange = rangeOf(all, -0.5, 0.5);
  return curveFrame(c, cz.cRange[0], cz.cRange[1]);
}
function drawFunctions() {
  const p = currentProjection();
  if (!p) return;
  let c = $('nCurve'), ctx = c.getContext('2d'), f = nFrame();
  axes(ctx, f, 'n(z)');
  series(ctx, f, p.curves.z, p.curves.n, cz.ctrl.n, '#2a7');
  c = $('cCurve'); ctx = c.getContext('2d'); f = cFrame();
  axes(ctx, f, 'C(z)');
  series(ctx, f, p.curves.z, p.curves.cx, cz.ctrl.center.map((q) => q[0]), '#c33');
  series(ctx, f, p.curves.z, p.curves.cy, cz.ctrl.center.map((q) => q[1]), '#36c');
}
// Where the control handles are, in canvas pixels (for scripts and tests).
cz.handles = function (which) {
  if (which === 'n') { const f = nFrame(); return cz.ctrl.n.map((v, i) => ({ x: f.x(i / 3), y: f.y(v) })); }
  const f = cFrame();
  return cz.ctrl.center.flatMap((q, i) => [{ x: f.x(i / 3), y: f.y(q[0]) }, { x: f.x(i / 3), y: f.y(q[1]) }]);
};
function canvasPoint(canvas, e) {
  const r = canvas.getBoundingClientRect();
  return { x: ((e.clientX - r.left) * canvas.width) / r.width, y: ((e.clientY - r.top) * canvas.height) / r.height };
}
function dragCurve(canvas, which) {
  canvas.addEventListener('pointerdown', (e) => {
    if (!cz.scene) return;
    const q = canvasPoint(canvas, e);
    let best = -1, bd = 12;
    cz.handles(which).forEach((h, i) => { const d = Math.hypot(h.x - q.x, h.y - q.y); if (d < bd) { bd = d; best = i; } });
    if (best < 0) return;
    cz.drag = { canvas, which, index: best };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener('pointermove', (e) => {
    if (!cz.drag || cz.drag.canvas !== canvas) return;
    const f = which === 'n' ? nFrame() : cFrame();
    const v = Math.round(f.inv(canvasPoint(canvas, e).y) * 1000) / 1000;
    const merge = !!cz.drag.moved;
    cz.drag.moved = true;
    if (which === 'n') {
      cz.ctrl.n[cz.drag.index] = v;
      edit({ [key('n')]: cz.ctrl.n.slice() }, merge);
    } else {
      cz.ctrl.center[cz.drag.index >> 1][cz.drag.index & 1] = v;
      edit({ [key('center')]: cz.ctrl.center.map((c) => c.slice()) }, merge);
    }
    drawFunctions();
  });
  const end = () => { if (cz.drag && cz.drag.canvas === canvas) { cz.drag = null; if (!cz.inFlight) loadScene(); } };
  canvas.addEventListener('pointerup', end);
  canvas.addEventListener('pointercancel', end);
}

// --- View-volume window ----------------------------------------------------
function drawVolume() {
  const p = currentProjection(), s = cz.scene;
  const draw = (canvas, pts, half) => {
    const ctx = canvas.getContext('2d'), w = canvas.width, h = canvas.height;
    ctx.clearRect(0, 0, w, h);
    const zmax = 1.1 * Math.max(s.depth_range[1], ...pts.map((q) => q[1]));
    const t = Math.tan(half);
    const k = Math.min((h - 12) / zmax, (w / 2 - 6) / (t * zmax));
    const X = (x) => w / 2 + x * k, Y = (z) => h - 6 - z * k;
    ctx.strokeStyle = '#999'; ctx.beginPath();
    ctx.moveTo(X(-t * zmax), Y(zmax)); ctx.lineTo(X(0), Y(0)); ctx.lineTo(X(t * zmax), Y(zmax)); ctx.stroke();
    ctx.fillStyle = 'rgba(0,0,0,0.08)';
    const [z0, z1] = s.depth_range;
    ctx.beginPath(); ctx.moveTo(X(-t * z0), Y(z0)); ctx.lineTo(X(t * z0), Y(z0));
    ctx.lineTo(X(t * z1), Y(z1)); ctx.lineTo(X(-t * z1), Y(z1)); ctx.closePath(); ctx.fill();
    ctx.strokeStyle = '#c22'; ctx.lineWidth = 2; ctx.beginPath();
    pts.forEach((q, i) => (i ? ctx.lineTo(X(q[0]), Y(q[1])) : ctx.moveTo(X(q[0]), Y(q[1]))));
    ctx.stroke(); ctx.lineWidth = 1;
  };
  draw($('volTop'), p.profile.top, s.half_angles[0]);
  draw($('volSide'), p.profile.side, s.half_angles[1]);
}
function fillSurface(surface) {
  const kind = surface.kind;
  $('surfParam').style.display = kind === 'bezier' ? 'none' : '';
  $('surfParam').firstChild.textContent = kind === 'plane' ? 'distance ' : 'radius ';
  if (kind !== 'bezier') setIfIdle('surfValue', kind === 'plane' ? surface.distance : surface.radius);
  const grid = $('bezierGrid');
  grid.innerHTML = '';
  if (kind !== 'bezier') return;
  surface.depths.forEach((row, j) => {
    const tr = grid.insertRow();
    row.forEach((d, i) => {
      const inp = document.createElement('input');
      inp.type = 'number'; inp.step = '0.1'; inp.value = +d.toFixed(6);
      inp.dataset.test = `depth-${j}-${i}`;
      inp.addEventListener('change', () => {
        const depths = surface.depths.map((r) => r.slice());
        depths[j][i] = +inp.value;
        edit({ [key('surface')]: { kind: 'bezier', depths } });
      });
      tr.insertCell().appendChild(inp);
    });
  });
}
function surfaceEdit() {
  const kind = $('surfKind').value, p = currentProjection();
  const L = p.surface.distance || p.surface.radius || cz.scene.depth_range[1] / 2;
  const v = +$('surfValue').value || L;
  if (kind === 'plane') return { kind, distance: v };
  if (kind === 'bezier') {
    const depths = p.surface.kind === 'bezier' ? p.surface.depths : [0, 1, 2, 3].map(() => [v, v, v, v]);
    return { kind, depths };
  }
  return { kind, radius: v };
}

// --- Transform window ------------------------------------------------------
let warpTimer = null;
function scheduleWarp() {
  if (!cz.scene || cz.scene.version === cz.warpVersion) return;
  clearTimeout(warpTimer);
  warpTimer = setTimeout(loadWarp, 250);
}
async function loadWarp() {
  if (cz.inFlight || cz.drag) { scheduleWarp(); return; }
  const v = cz.scene.version;
  const r = await api('GET', '/api/warp');
  if (!r.ok) return;
  cz.warp = r.data;
  cz.warpVersion = v;
  drawTransform();
}
cz.orbit = { yaw: 0.6, pitch: 0.35 };
function drawTransform() {
  const c = $('transform'), ctx = c.getContext('2d'), w = c.width, h = c.height;
  ctx.fillStyle = '#fafafa'; ctx.fillRect(0, 0, w, h);
  if (!cz.warp) return;
  const [xmin, xmax, ymin, ymax] = cz.warp.window, [z0, z1] = cz.warp.depth_range;
  const cx = (xmin + xmax) / 2, hx = (xmax - xmin) / 2 || 1, cy = (ymin + ymax) / 2, hy = (ymax - ymin) / 2 || 1;
  const zc = (z0 + z1) / 2, hz = (z1 - z0) / 2 || 1;
  const { yaw, pitch } = cz.orbit, cyw = Math.cos(yaw), syw = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
  const scale = 0.32 * Math.min(w, h);
  // Normalized warped space: the window to [-1, 1]^2 (aspect kept), depth to [-1, 1].
  const aspect = hx / hy;
  const proj = (x, y, z) => {
    const X = ((x - cx) / hx) * aspect, Y = (y - cy) / hy, Z = (z - zc) / hz;
    const x1 = cyw * X + syw * Z, z1b = -syw * X + cyw * Z;
    const y1 = cp * Y - sp * z1b;
    return [w / 2 + scale * x1, h / 2 - scale * y1];
  };
  // The view volume's box, for orientation.
  ctx.strokeStyle = '#ccc'; ctx.lineWidth = 1;
  const corners = [];
  for (const z of [z0, z1]) for (const y of [ymin, ymax]) for (const x of [xmin, xmax]) corners.push(proj(x, y, z));
  for (const [a, b] of [[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]]) {
    ctx.beginPath(); ctx.moveTo(...corners[a]); ctx.lineTo(...corners[b]); ctx.stroke();
  }
  let drawn = 0;
  for (const piece of cz.warp.pieces) {
    const hue = (piece.objectId * 137.508) % 360;
    ctx.strokeStyle = `hsla(${hue},60%,40%,0.6)`;
    const v = piece.vertices, t = piece.triangles;
    const pts = [];
    for (let k = 0; k < v.length; k += 3) pts.push(proj(v[k], v[k + 1], v[k + 2]));
    ctx.beginPath();
    for (let k = 0; k < t.length; k += 3) {
      const a = pts[t[k]], b = pts[t[k + 1]], d = pts[t[k + 2]];
      ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.lineTo(d[0], d[1]); ctx.lineTo(a[0], a[1]);
      ++drawn;
    }
    ctx.stroke();
  }
  cz.warpTriangles = drawn;
  ctx.fillStyle = '#555'; ctx.font = '10px sans-serif';
  ctx.fillText(`x' y' (screen), z (eye depth ${z0.toPrecision(3)} .. ${z1.toPrecision(3)})`, 6, h - 6);
}
(function orbit() {
  const c = $('transform');
  let last = null;
  c.addEventListener('pointerdown', (e) => { last = [e.clientX, e.clientY]; c.setPointerCapture(e.pointerId); });
  c.addEventListener('pointermove', (e) => {
    if (!last) return;
    cz.orbit.yaw += (e.clientX - last[0]) * 0.01;
    cz.orbit.pitch = Math.max(-1.5, Math.min(1.5, cz.orbit.pitch + (e.clientY - last[1]) * 0.01));
    last = [e.clientX, e.clientY];
    drawTransform();
  });
  c.addEventListener('pointerup', () => (last = null));
})();

// --- Objects panel ---------------------------------------------------------
function fillObjects() {
  const s = cz.scene, t = $('objects');
  t.innerHTML = '<tr><th>object</th><th>shape</th><th>projection</th></tr>';
  s.objects.forEach((o, k) => {
    const tr = t.insertRow();
    tr.insertCell().textContent = o.name || `object ${k}`;
    tr.insertCell().textContent = o.shape;
    const sel = document.createElement('select');
    sel.dataset.test = `object-projection-${k}`;
    s.projections.forEach((p, i) => sel.add(new Option(p.name, i)));
    sel.value = o.projection;
    sel.addEventListener('change', () => edit({ [`object.${k}.projection`]: s.projections[+sel.value].name }));
    tr.insertCell().appendChild(sel);
  });
  const pt = $('projections');
  pt.innerHTML = '<tr><th>projection</th><th>fit</th><th>layer</th><th>objects</th></tr>';
  s.projections.forEach((p, i) => {
    const tr = pt.insertRow();
    tr.insertCell().textContent = p.name;
    const fit = document.createElement('input');
    fit.type = 'checkbox'; fit.checked = p.fit;
    fit.addEventListener('change', () => edit({ [`projection.${i}.fit`]: fit.checked }));
    tr.insertCell().appendChild(fit);
    const layer = document.createElement('input');
    layer.type = 'number'; layer.step = '1'; layer.value = p.layer;
    layer.addEventListener('change', () => edit({ [`projection.${i}.layer`]: Math.round(+layer.value) }));
    tr.insertCell().appendChild(layer);
    tr.insertCell().textContent = p.objects;
  });
}

// --- Wiring ----------------------------------------------------------------
async function history(which) {
  const r = await api('POST', '/api/' + which);
  if (r.ok) { cz.sent[r.data.version] = performance.now(); showError(''); }
  else showError(r.data ? r.data.message : 'HTTP ' + r.status);
  await loadScene();
}
async function save() {
  const r = await api('POST', '/api/save', { file: $('saveName').value.trim() || undefined });
  if (r.ok) { cz.saved = r.data.path; status('saved ' + r.data.path); showError(''); }
  else showError(r.data ? r.data.message : 'HTTP ' + r.status);
}
window.addEventListener('DOMContentLoaded', () => {
  dragCurve($('nCurve'), 'n');
  dragCurve($('cCurve'), 'c');
  $('projection').addEventListener('change', () => { cz.proj = +$('projection').value; loadScene(); });
  $('preset').addEventListener('change', () => {
    const v = $('preset').value;
    if (!v) return;
    edit({ [key('preset')]: v, [key('n')]: null, [key('center')]: null, [key('skew')]: null,
      [key('skew_pivot')]: null, [key('surface')]: null });
  });
  const skew = () => edit({ [key('skew')]: [+$('kx').value, +$('ky').value, +$('kz').value] });
  ['kx', 'ky', 'kz'].forEach((id) => $(id).addEventListener('change', skew));
  $('pivot').addEventListener('change', () => edit({ [key('skew_pivot')]: +$('pivot').value }));
  $('surfKind').addEventListener('change', () => edit({ [key('surface')]: surfaceEdit() }));
  $('surfValue').addEventListener('change', () => edit({ [key('surface')]: surfaceEdit() }));
  $('view').addEventListener('change', async () => {
    const r = await api('POST', '/api/view', { view: $('view').value });
    if (r.ok) cz.sent[r.data.version] = performance.now();
  });
  $('undo').addEventListener('click', () => history('undo'));
  $('redo').addEventListener('click', () => history('redo'));
  $('save').addEventListener('click', save);
  document.addEventListener('keydown', (e) => {
    if (!(e.ctrlKey || e.metaKey) || e.target.tagName === 'INPUT') return;
    if (e.key === 'z') { e.preventDefault(); history('undo'); }
    if (e.key === 'y') { e.preventDefault(); history('redo'); }
  });
  loadScene();
  frameLoop();
});
