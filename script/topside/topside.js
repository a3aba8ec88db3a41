// The topside console's page: everything arrives on one WebSocket from auv-topside
// (JSON batches of bus messages {c: channel, u: utime, m: message}, bridge messages
// {t: ...}, and camera frames as binary messages). Times shown are message times
// (the vehicle's clock), so a playback and a warped simulation read the same.
'use strict';

const HISTORY_US = 60e6;
const $ = (id) => document.getElementById(id);

const S = {
  mode: null, pool: {}, now: null, t0: null,
  state: null, states: [], thrust: [], truth: null, track: [], truthTrack: [],
  waypoint: null, pings: [], binsSeen: [], drops: [], markers: [],
  heartbeats: {}, events: [], errors: [], queue: [], current: null,
  arming: null, frames: {}, commands: false, playback: null,
  dirty: true, drawn: [], lastDrawnUtime: null, notices: [],
};
window.topside = S; // for the tests and for a curious operator's console

let ws = null;

function connect() {
  const url = (location.protocol === 'https:' ? 'wss://' : 'ws://') + location.host + '/ws';
  ws = new WebSocket(url);
  ws.binaryType = 'arraybuffer';
  ws.onopen = () => { $('link').textContent = 'connected'; $('link').className = 'ok'; };
  ws.onclose = () => {
    $('link').textContent = 'disconnected: retrying'; $('link').className = 'bad';
    setTimeout(connect, 1000);
  };
  ws.onmessage = (ev) => {
    if (typeof ev.data === 'string') {
      const items = JSON.parse(ev.data);
      for (const it of (Array.isArray(items) ? items : [items])) {
        try { take(it); } catch (e) { console.error('topside: a message the page could not show', it, e); }
      }
    } else {
      takeFrame(ev.data);
    }
    S.dirty = true;
  };
}

function send(obj) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(obj));
}

function notice(text, cls) {
  const n = $('notice');
  n.textContent = text;
  n.className = cls || '';
  S.notices.push(text);
}

// ---------------------------------------------------------------- messages

function take(it) {
  if (it.t) return bridge(it);
  const m = it.m, c = it.c;
  if (S.t0 === null && (c === 'STATE' || c === 'HEARTBEAT')) S.t0 = it.u;
  if ((c === 'STATE' || c === 'HEARTBEAT') && (S.now === null || it.u > S.now)) S.now = it.u;
  switch (c) {
    case 'STATE':
      if (m.position[0] === null || m.position[1] === null) break; // not a number: nothing to draw
      S.state = m; S.states.push(m);
      if (!S.track.length || m.utime - S.track[S.track.length - 1][0] >= 5e5)
        S.track.push([m.utime, m.position[0], m.position[1], m.position[2]]);
      trim(S.states);
      break;
    case 'SIM_TRUTH':
      S.truth = m;
      if (!S.truthTrack.length || m.utime - S.truthTrack[S.truthTrack.length - 1][0] >= 5e5)
        S.truthTrack.push([m.utime, m.position[0], m.position[1], m.position[2]]);
      S.markers = (m.marker_x || []).map((x, i) => [x, m.marker_y[i], m.marker_landed[i]]);
      break;
    case 'THRUST': S.thrust.push(m); trim(S.thrust); break;
    case 'WAYPOINT': S.waypoint = m; break;
    case 'PING':
      if (m.valid && m.world_valid && S.state)
        S.pings.push({ utime: m.utime, x: S.state.position[0], y: S.state.position[1], b: m.world_bearing });
      if (S.pings.length > 20) S.pings.shift();
      break;
    case 'DROPPER_STATUS':
      if (m.accepted && S.state) S.drops.push([S.state.position[0], S.state.position[1]]);
      break;
    case 'HEARTBEAT': S.heartbeats[m.name] = m; break;
    case 'ERROR':
      S.errors.push(m); if (S.errors.length > 100) S.errors.shift();
      renderErrors();
      break;
    case 'BEHAVIOR_EVENT': behaviorEvent(m); break;
    case 'COMMAND':
      S.events.push({ utime: m.utime, kind: 'sent', behavior: '', text: m.name + ' ' + m.argument + ' (counter ' + m.counter + ')' });
      renderEvents();
      break;
    case 'ARMING': S.arming = m; renderArming(); break;
  }
}

function trim(list) {
  const last = list.length ? list[list.length - 1].utime : 0;
  let i = 0;
  while (i < list.length && list[i].utime < last - HISTORY_US) i++;
  if (i) list.splice(0, i);
}

function behaviorEvent(m) {
  if (m.kind === 'enter') S.current = m.behavior;
  else if (m.kind === 'leave' && S.current === m.behavior) S.current = null;
  else if (m.kind === 'mission_end') S.current = null;
  if (m.kind === 'queue') S.queue = m.text ? m.text.split('\n') : [];
  else { S.events.push(m); if (S.events.length > 200) S.events.shift(); }
  $('current').textContent = S.current || '–';
  $('queue').textContent = S.queue.length ? S.queue.join(' → ') : 'nothing';
  renderEvents();
}

function bridge(it) {
  switch (it.t) {
    case 'hello':
      S.mode = it.mode; S.pool = it.pool || {}; S.commands = it.commands;
      if (it.t0) S.t0 = it.t0;
      $('mode').textContent = it.mode === 'playback' ? 'playback of ' + it.name : 'live';
      for (const id of ['abort', 'start', 'cameras-on', 'cameras-off', 'cameras-mission']) {
        $(id).disabled = it.mode !== 'live' || !it.commands;
        $(id).title = it.mode !== 'live' ? 'playback: no vehicle to command' : (it.commands ? $(id).title : it.command_problem);
      }
      if (it.mode === 'live' && !it.commands) notice('commands off: ' + it.command_problem, 'warn');
      if (it.mode === 'playback') {
        $('timeline').hidden = false;
        $('scrub').min = it.start; $('scrub').max = it.end; $('scrub').step = 'any'; // any time, not steps from the start
        S.t0 = it.start;
      }
      renderArming();
      break;
    case 'reset':
      Object.assign(S, { state: null, states: [], thrust: [], truth: null, waypoint: null, pings: [], binsSeen: [],
        drops: [], markers: [], heartbeats: {}, events: [], errors: [], queue: [], current: null, arming: null,
        now: it.time });
      renderEvents(); renderErrors(); renderArming();
      break;
    case 'track': S.track = it.track; S.truthTrack = it.truth; break;
    case 'playback':
      S.playback = it;
      $('play').textContent = it.playing ? 'Pause' : 'Play';
      $('speed').value = String(it.speed);
      showTime(it.time);
      break;
    case 'time':
      if (S.playback) S.playback.time = it.time;
      showTime(it.time);
      break;
    case 'sent': notice(it.name + (it.argument ? ' ' + it.argument : '') + ' sent (counter ' + it.counter + ')', 'ok'); break;
    case 'error': notice('bridge: ' + it.error, 'bad'); break;
  }
}

function showTime(t) {
  if (!scrubbing) $('scrub').value = t;
  $('scrub-time').textContent = secs(t).toFixed(1) + ' s of ' + secs(+$('scrub').max).toFixed(1) + ' s';
}

function takeFrame(buf) {
  const n = new DataView(buf).getUint32(0);
  const head = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  const m = head.m;
  const cam = m.camera === 'front' ? 'front' : 'down';
  const box = $('cam-' + cam);
  const img = box.querySelector('img');
  const old = img.src;
  img.src = URL.createObjectURL(new Blob([new Uint8Array(buf, 4 + n)], { type: 'image/jpeg' }));
  if (old.startsWith('blob:')) URL.revokeObjectURL(old);
  S.frames[cam] = m;
  for (const d of m.detections)
    if (d.has_position && d.position_world[0] !== null) {
      S.binsSeen.push([d.position_world[0], d.position_world[1]]);
      if (S.binsSeen.length > 300) S.binsSeen.shift();
    }
  drawDetections(box.querySelector('canvas'), m);
  const bins = m.detections.filter((d) => d.kind === 'bin').length;
  box.querySelector('.info').textContent = cam + ': frame ' + m.sequence + ' at ' + secs(m.utime).toFixed(1) + ' s, ' +
    m.width + '×' + m.height + ', ' + bins + (bins === 1 ? ' bin' : ' bins') + ' detected, vision ' +
    fix(m.vision_ms, 1) + ' ms';
  box.dataset.detections = String(m.detections.length);
  box.dataset.sequence = String(m.sequence);
}

function drawDetections(canvas, m) {
  canvas.width = 320; canvas.height = 240;
  const g = canvas.getContext('2d');
  g.clearRect(0, 0, 320, 240);
  const sx = 320 / (m.width || 320), sy = 240 / (m.height || 240);
  g.lineWidth = 2; g.strokeStyle = '#4ff0ff'; g.fillStyle = '#4ff0ff'; g.font = '11px sans-serif';
  for (const d of m.detections) {
    g.beginPath();
    d.corners_px.forEach((p, i) => (i ? g.lineTo : g.moveTo).call(g, p[0] * sx, p[1] * sy));
    g.closePath(); g.stroke();
    g.fillText(d.kind + ' ' + fix(d.score, 2), d.center_px[0] * sx + 4, d.center_px[1] * sy - 4);
  }
}

// ---------------------------------------------------------------- panels

// A number that may be null (NaN on the bus), fixed to n places.
function fix(v, n) { return v === null || v === undefined ? '–' : v.toFixed(n); }
function secs(u) { return S.t0 === null || u === null ? 0 : (u - S.t0) / 1e6; }
function esc(s) { return String(s).replace(/[&<>]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;' }[c])); }

function renderEvents() {
  $('events').innerHTML = S.events.slice(-60).reverse().map((e) =>
    '<li><span class="t">' + secs(e.utime).toFixed(1) + '</span>' + esc(e.kind) + ' ' + esc(e.behavior) +
    (e.text ? ': ' + esc(e.text) : '') + '</li>').join('');
}

function renderErrors() {
  $('errors').innerHTML = S.errors.slice(-60).reverse().map((e) =>
    '<li class="' + (e.level >= 3 ? 'bad' : 'warn') + '"><span class="t">' + secs(e.utime).toFixed(1) + '</span>' +
    esc(e.process) + ': ' + (e.where ? esc(e.where) + ': ' : '') + esc(e.message) + '</li>').join('');
}

function renderArming() {
  const el = $('arming-state');
  if (!S.arming) { el.textContent = 'no arming state on the bus'; el.className = 'warn'; return; }
  el.className = '';
  el.textContent = Object.entries(S.arming).filter(([k]) => k !== 'utime').map(([k, v]) => k + ' ' + v).join(', ');
}

const STATES = ['starting', 'ok', 'degraded', 'failed', 'stopping'];
function renderHealth() {
  const rows = Object.values(S.heartbeats).sort((a, b) => a.name.localeCompare(b.name)).map((h) => {
    const c = {};
    h.counter_names.forEach((n, i) => { c[n] = h.counters[i]; });
    const age = S.now === null ? 0 : (S.now - h.utime) / 1e6;
    const cls = age > 3 || h.state >= 3 ? 'bad' : (h.state === 2 ? 'warn' : 'ok');
    return '<tr class="' + cls + '"><td>' + esc(h.name) + '</td><td>' + h.pid + '</td><td>' +
      esc(STATES[h.state] || h.state) + (h.status ? ': ' + esc(h.status) : '') + '</td><td>' + age.toFixed(1) +
      ' s ago</td><td>' + (h.restarts || 0) + '</td><td>' + (h.cpu_percent === null || h.cpu_percent === undefined
        ? '–' : h.cpu_percent.toFixed(1) + ' %') + '</td><td>' + (c.log_lines_dropped || 0) + '</td></tr>';
  });
  $('health').tBodies[0].innerHTML = rows.join('');
}

function renderPose() {
  const s = S.state;
  if (!s) { $('pose').textContent = 'no state yet'; return; }
  const deg = s.heading === null ? null : s.heading * 180 / Math.PI;
  $('pose').textContent = 't ' + secs(s.utime).toFixed(1) + ' s  x ' + fix(s.position[0], 2) + '  y ' +
    fix(s.position[1], 2) + '  depth ' + fix(s.depth, 2) + ' m  heading ' + fix(deg, 0) + '°' +
    (s.position_valid ? '' : '  (position not known)');
  $('pose').dataset.utime = String(s.utime);
  $('clock').textContent = 't = ' + secs(S.now).toFixed(1) + ' s';
}

// ---------------------------------------------------------------- the map

function mapTransform(canvas) {
  const min = S.pool.min_corner || [-5, -5, 0], size = S.pool.size || [20, 15, 0];
  const m = 16, k = Math.min((canvas.width - 2 * m) / size[0], (canvas.height - 2 * m) / size[1]);
  return { k, x: (x) => m + (x - min[0]) * k, y: (y) => canvas.height - m - (y - min[1]) * k, min, size };
}

function line(g, T, pts, style, dash) {
  if (pts.length < 2) return;
  g.strokeStyle = style; g.setLineDash(dash || []); g.beginPath();
  pts.forEach((p, i) => (i ? g.lineTo : g.moveTo).call(g, T.x(p[1]), T.y(p[2])));
  g.stroke(); g.setLineDash([]);
}

function pingerEstimate() {
  // Least squares point nearest every bearing line (p + t d): sum (I - d d^T)(x - p) = 0.
  let a = 0, b = 0, c = 0, r0 = 0, r1 = 0;
  for (const p of S.pings) {
    const dx = Math.cos(p.b), dy = Math.sin(p.b);
    const m00 = 1 - dx * dx, m01 = -dx * dy, m11 = 1 - dy * dy;
    a += m00; b += m01; c += m11; r0 += m00 * p.x + m01 * p.y; r1 += m01 * p.x + m11 * p.y;
  }
  const det = a * c - b * b;
  if (S.pings.length < 3 || Math.abs(det) < 1e-3) return null;
  return [(c * r0 - b * r1) / det, (a * r1 - b * r0) / det];
}

function drawMap() {
  const canvas = $('map'), g = canvas.getContext('2d'), T = mapTransform(canvas);
  g.clearRect(0, 0, canvas.width, canvas.height);
  g.strokeStyle = '#2f6f8f'; g.lineWidth = 1;
  for (let x = Math.ceil(T.min[0]); x <= T.min[0] + T.size[0]; x++) {
    g.beginPath(); g.moveTo(T.x(x), T.y(T.min[1])); g.lineTo(T.x(x), T.y(T.min[1] + T.size[1])); g.stroke();
  }
  for (let y = Math.ceil(T.min[1]); y <= T.min[1] + T.size[1]; y++) {
    g.beginPath(); g.moveTo(T.x(T.min[0]), T.y(y)); g.lineTo(T.x(T.min[0] + T.size[0]), T.y(y)); g.stroke();
  }
  g.strokeStyle = '#8fd0ef'; g.lineWidth = 2;
  g.strokeRect(T.x(T.min[0]), T.y(T.min[1] + T.size[1]), T.size[0] * T.k, T.size[1] * T.k);
  for (const bin of S.pool.bins || []) { // [x, y, yaw]; 0.91 m by 0.61 m
    const [x, y, yaw] = [bin[0], bin[1], bin[2] || 0], L = 0.455, W = 0.305;
    g.strokeStyle = '#f0f0f0'; g.beginPath();
    [[L, W], [-L, W], [-L, -W], [L, -W]].forEach(([u, v], i) =>
      (i ? g.lineTo : g.moveTo).call(g, T.x(x + u * Math.cos(yaw) - v * Math.sin(yaw)), T.y(y + u * Math.sin(yaw) + v * Math.cos(yaw))));
    g.closePath(); g.stroke();
  }
  if (S.pool.pinger) star(g, T.x(S.pool.pinger[0]), T.y(S.pool.pinger[1]), '#b48cff');
  g.lineWidth = 1.5;
  line(g, T, S.truthTrack, '#e0e0e0', [4, 4]);
  const track = S.state ? S.track.concat([[S.state.utime, S.state.position[0], S.state.position[1]]]) : S.track;
  line(g, T, track, '#ffd84a');
  g.fillStyle = '#4ff0ff';
  for (const [x, y] of S.binsSeen) g.fillRect(T.x(x) - 1.5, T.y(y) - 1.5, 3, 3);
  g.strokeStyle = 'rgba(180,140,255,0.6)';
  for (const p of S.pings.slice(-10)) {
    g.beginPath(); g.moveTo(T.x(p.x), T.y(p.y));
    g.lineTo(T.x(p.x + 30 * Math.cos(p.b)), T.y(p.y + 30 * Math.sin(p.b))); g.stroke();
  }
  const est = pingerEstimate();
  if (est) { g.strokeStyle = '#b48cff'; g.beginPath(); g.arc(T.x(est[0]), T.y(est[1]), 7, 0, 7); g.stroke(); }
  g.fillStyle = '#ff4040';
  for (const [x, y] of S.markers.length ? S.markers : S.drops) { g.beginPath(); g.arc(T.x(x), T.y(y), 4, 0, 7); g.fill(); }
  if (S.waypoint && S.waypoint.mode === 1) cross(g, T.x(S.waypoint.position[0]), T.y(S.waypoint.position[1]), '#ff5fd2');
  if (S.truth) vehicle(g, T, S.truth.position, S.truth.heading, '#e0e0e0', false);
  if (S.state) vehicle(g, T, S.state.position, S.state.heading, '#ffd84a', true);
}

function vehicle(g, T, p, h, color, fill) {
  const x = T.x(p[0]), y = T.y(p[1]), r = 9;
  g.beginPath();
  g.moveTo(x + r * Math.cos(h), y - r * Math.sin(h));
  g.lineTo(x + r * Math.cos(h + 2.5), y - r * Math.sin(h + 2.5));
  g.lineTo(x + r * Math.cos(h - 2.5), y - r * Math.sin(h - 2.5));
  g.closePath();
  g.strokeStyle = color; g.fillStyle = color;
  if (fill) g.fill(); else g.stroke();
}

function cross(g, x, y, color) {
  g.strokeStyle = color; g.lineWidth = 2; g.beginPath();
  g.moveTo(x - 6, y - 6); g.lineTo(x + 6, y + 6); g.moveTo(x + 6, y - 6); g.lineTo(x - 6, y + 6); g.stroke();
  g.lineWidth = 1.5;
}

function star(g, x, y, color) {
  g.fillStyle = color; g.beginPath();
  for (let i = 0; i < 10; i++) {
    const r = i % 2 ? 4 : 10, a = -Math.PI / 2 + i * Math.PI / 5;
    (i ? g.lineTo : g.moveTo).call(g, x + r * Math.cos(a), y + r * Math.sin(a));
  }
  g.closePath(); g.fill();
}

// ---------------------------------------------------------------- plots

const THRUST_COLOURS = ['#ff8a65', '#81c784', '#64b5f6', '#ba68c8', '#fff176', '#4dd0e1'];
function drawPlots() {
  const canvas = $('plots'), g = canvas.getContext('2d');
  g.clearRect(0, 0, canvas.width, canvas.height);
  const end = S.now === null ? 0 : S.now, start = end - HISTORY_US;
  const strips = [
    { name: 'depth (m)', series: [S.states.map((s) => [s.utime, s.depth])], down: true, colours: ['#64b5f6'] },
    { name: 'heading (°)', series: [S.states.map((s) => [s.utime, s.heading * 180 / Math.PI])], colours: ['#ffd84a'] },
    { name: 'thrust (N)', series: [0, 1, 2, 3, 4, 5].filter((i) => S.thrust.some((t) => t.n > i))
      .map((i) => S.thrust.map((t) => [t.utime, t.force[i]])), colours: THRUST_COLOURS },
  ];
  const h = canvas.height / strips.length;
  strips.forEach((st, k) => {
    const top = k * h + 14, bottom = (k + 1) * h - 6, left = 44, right = canvas.width - 6;
    let lo = Infinity, hi = -Infinity;
    for (const s of st.series) for (const [, v] of s) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
    const pad = (hi - lo) * 0.08; lo -= pad; hi += pad;
    const X = (u) => left + (u - start) / HISTORY_US * (right - left);
    const Y = (v) => st.down ? top + (v - lo) / (hi - lo) * (bottom - top) : bottom - (v - lo) / (hi - lo) * (bottom - top);
    g.strokeStyle = '#2a3a4a'; g.strokeRect(left, top, right - left, bottom - top);
    g.fillStyle = '#9fb3c4'; g.font = '11px sans-serif';
    g.fillText(st.name, left, top - 3);
    g.fillText(hi.toFixed(1), 2, st.down ? bottom : top + 9); g.fillText(lo.toFixed(1), 2, st.down ? top + 9 : bottom);
    st.series.forEach((s, i) => {
      g.strokeStyle = st.colours[i % st.colours.length]; g.beginPath();
      let first = true;
      for (const [u, v] of s) {
        if (u < start || v === null) continue;
        (first ? g.moveTo : g.lineTo).call(g, X(u), Y(v)); first = false;
      }
      g.stroke();
    });
  });
}

// ---------------------------------------------------------------- the loop

function frame() {
  requestAnimationFrame(frame); // first: a panel that throws must not stop the drawing
  if (S.dirty) {
    S.dirty = false;
    drawMap(); drawPlots(); renderPose(); renderHealth();
    if (S.state && S.state.utime !== S.lastDrawnUtime) {
      // When each state was drawn (wall clock, us) and where: bench-topside's latency, the tests.
      S.lastDrawnUtime = S.state.utime;
      S.drawn.push([S.state.utime, Date.now() * 1000, S.state.position[0], S.state.position[1]]);
      if (S.drawn.length > 5000) S.drawn.splice(0, 1000);
    }
  }
}

// ---------------------------------------------------------------- controls

let scrubbing = false;
$('abort').onclick = () => { $('abort-confirm').hidden = false; };
$('abort-no').onclick = () => { $('abort-confirm').hidden = true; };
$('abort-yes').onclick = () => { $('abort-confirm').hidden = true; send({ t: 'command', name: 'abort', argument: '' }); };
$('start').onclick = () => send({ t: 'command', name: 'start', argument: '' });
for (const a of ['on', 'off', 'mission']) $('cameras-' + a).onclick = () => send({ t: 'command', name: 'cameras', argument: a });
$('play').onclick = () => send({ t: S.playback && S.playback.playing ? 'pause' : 'play' });
$('speed').onchange = () => send({ t: 'speed', value: parseFloat($('speed').value) });
$('scrub').oninput = () => { scrubbing = true; showTime(+$('scrub').value); };
$('scrub').onchange = () => { scrubbing = false; send({ t: 'seek', time: +$('scrub').value }); };
// For tests and keyboards: seek to a message time (us).
window.topsideSeek = (utime) => send({ t: 'seek', time: utime });

connect();
requestAnimationFrame(frame);
