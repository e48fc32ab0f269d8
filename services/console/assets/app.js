// The socrates operator console. No framework: one page, one event stream, fetch for actions.
'use strict';

const $ = (id) => document.getElementById(id);
let csrf = null;
let events = null;
const live = { robot: null, mission: null, events: [], health: [], questions: [], candidates: [], detections: { seq: 0, boxes: [] }, camera: null };
let mapInfo = null;
let mapImage = null;
let pickingPerson = false;

// ---------------------------------------------------------------- HTTP

async function api(path, body, method) {
  const opts = { method: method || (body === undefined ? 'GET' : 'POST'), headers: {}, credentials: 'same-origin' };
  if (body !== undefined) {
    opts.headers['content-type'] = 'application/json';
    opts.body = JSON.stringify(body);
  }
  if (opts.method !== 'GET' && csrf) opts.headers['x-csrf-token'] = csrf;
  const res = await fetch(path, opts);
  let data = null;
  try { data = await res.json(); } catch (_) { /* not JSON */ }
  if (!res.ok) {
    const err = new Error((data && data.error) || res.statusText);
    err.status = res.status;
    if (res.status === 401 && path !== '/api/login') showLogin('Your session ended: log in again.');
    throw err;
  }
  return data;
}

// ---------------------------------------------------------------- login

function showLogin(message) {
  if (events) { events.close(); events = null; }
  csrf = null;
  $('main-view').classList.add('hidden');
  $('login-view').classList.remove('hidden');
  $('login-error').textContent = message || '';
  $('login-password').focus();
}

$('login-form').addEventListener('submit', async (e) => {
  e.preventDefault();
  $('login-error').textContent = '';
  try {
    const s = await api('/api/login', { user: $('login-user').value, password: $('login-password').value });
    $('login-password').value = '';
    enter(s);
  } catch (err) {
    $('login-error').textContent = err.status === 401 ? 'Wrong password.' : err.message;
  }
});

$('logout').addEventListener('click', async () => {
  try { await api('/api/logout', {}); } catch (_) { /* already out */ }
  showLogin('Logged out.');
});

async function enter(session) {
  csrf = session.csrf;
  $('who').textContent = session.user;
  $('login-view').classList.add('hidden');
  $('main-view').classList.remove('hidden');
  await loadMaps();
  connect();
}

function connect() {
  if (events) events.close();
  events = new EventSource('/api/events');
  events.onmessage = (m) => {
    const u = JSON.parse(m.data);
    handle(u.type, u.data);
  };
  events.onerror = async () => {
    // Reconnects by itself unless the session is gone.
    try { await api('/api/session'); } catch (_) { /* showLogin ran */ }
  };
}

// ---------------------------------------------------------------- updates

function handle(type, data) {
  switch (type) {
    case 'snapshot':
      Object.assign(live, data);
      renderAll();
      break;
    case 'robot': live.robot = data; renderRobot(); drawMap(); break;
    case 'mission': live.mission = data; renderMission(); drawMap(); break;
    case 'event':
      live.events.push(data);
      if (live.events.length > 300) live.events.shift();
      renderTimeline();
      break;
    case 'health': live.health = data; renderHealth(); break;
    case 'camera': live.camera = data; refreshCamera(); break;
    case 'detections': live.detections = data; drawBoxes(); break;
    case 'question':
      live.questions.push(data);
      if (data.candidate_pose) {
        live.candidates = live.candidates.filter((c) => c.question_id !== data.question_id);
        live.candidates.push({ question_id: data.question_id, pose: data.candidate_pose, answer: 'pending' });
      }
      renderQuestion();
      drawMap();
      break;
    case 'question_closed': {
      live.questions = live.questions.filter((q) => q.question_id !== data.question_id);
      const c = live.candidates.find((c) => c.question_id === data.question_id);
      if (c) c.answer = /^yes/.test(data.why) ? 'yes' : /^no/.test(data.why) ? 'no' : 'withdrawn';
      $('question-line').textContent = `${data.question_id}: ${data.why}`;
      renderQuestion();
      drawMap();
      break;
    }
    default: break;
  }
}

function renderAll() {
  renderRobot(); renderMission(); renderTimeline(); renderHealth(); renderQuestion(); refreshCamera(); drawMap();
}

function phaseText(p) {
  if (p === null || p === undefined) return 'no mission';
  if (typeof p === 'string') return p;
  const name = Object.keys(p)[0];
  const inner = Object.values(p[name] || {}).join(', ');
  return inner ? `${name}: ${inner}` : name;
}

function renderMission() {
  const m = live.mission;
  $('mission-phase').textContent = m ? phaseText(m.phase) : 'no mission';
  $('header-phase').textContent = m ? `mission: ${phaseText(m.phase)}` : 'no mission';
  $('mission-line').textContent = m
    ? `${m.mission_id} · ${m.path_length_m.toFixed(1)} m · ${m.false_detections} false detection(s) · prior ${m.prior_source || '-'}`
    : '';
  const phase = m ? (typeof m.phase === 'string' ? m.phase : Object.keys(m.phase)[0]) : 'Idle';
  const running = m && !['Idle', 'Succeeded', 'Failed', 'Cancelled'].includes(phase);
  $('mission-start').disabled = !!running;
  $('mission-pause').disabled = !running || phase === 'Paused';
  $('mission-resume').disabled = phase !== 'Paused';
  $('mission-cancel').disabled = !running;
}

function renderRobot() {
  const r = live.robot;
  if (!r) { $('robot-line').textContent = 'no robot state'; return; }
  const p = r.pose;
  const flags = [
    r.stale ? 'STALE' : null,
    r.estopped ? 'E-STOPPED' : null,
    r.bumped ? 'bumped' : null,
    r.blocked_m != null ? `blocked ${r.blocked_m.toFixed(2)} m ahead` : null,
    r.driver ? `driven by ${r.driver}` : null,
  ].filter(Boolean);
  $('robot-line').textContent = `${r.backend} at (${p.x.toFixed(2)}, ${p.y.toFixed(2)}) ${(p.theta * 180 / Math.PI).toFixed(0)}° · ${r.odometer_m.toFixed(1)} m ${flags.join(' ')}`;
  $('estop').textContent = r.estopped ? 'STOPPED' : 'STOP';
}

function renderHealth() {
  const box = $('health');
  box.replaceChildren();
  for (const h of live.health) {
    const chip = document.createElement('span');
    let cls = 'down';
    let text = `${h.service} down`;
    if (h.alive) {
      cls = h.state === 'Ready' ? 'ok' : 'warn';
      text = h.state === 'Ready' || h.state === 'unknown' ? h.service : `${h.service} ${h.state.toLowerCase()}`;
    }
    if (h.service === 'robot' && h.alive && live.robot && live.robot.stale) { cls = 'down'; text = 'robot stale'; }
    chip.className = `chip ${cls}`;
    chip.dataset.service = h.service;
    chip.textContent = text;
    chip.title = [h.detail, h.rejected_messages ? `${h.rejected_messages} rejected messages` : ''].filter(Boolean).join(' · ');
    box.appendChild(chip);
  }
}

function renderTimeline() {
  // The latest appearance check, under the camera.
  const check = [...live.events].reverse().find((e) => e.kind === 'appearance');
  $('camera-evidence').textContent = check ? `last appearance check: ${check.message}` : '';
  const list = $('timeline');
  list.replaceChildren();
  for (const e of live.events.slice(-120).reverse()) {
    const li = document.createElement('li');
    li.className = e.severity;
    li.dataset.kind = e.kind;
    const t = new Date(e.stamp_ns / 1e6).toLocaleTimeString();
    const kind = document.createElement('span');
    kind.className = 'kind';
    kind.textContent = e.kind;
    li.append(`${t} `, kind, e.message);
    list.appendChild(li);
  }
}

function renderQuestion() {
  const q = live.questions[0];
  const card = $('question');
  if (!q) { card.classList.add('hidden'); card.dataset.questionId = ''; return; }
  card.classList.remove('hidden');
  if (card.dataset.questionId === q.question_id) return;
  card.dataset.questionId = q.question_id;
  card.dataset.x = q.candidate_pose ? q.candidate_pose.x : '';
  card.dataset.y = q.candidate_pose ? q.candidate_pose.y : '';
  $('question-crop').src = `/api/questions/${encodeURIComponent(q.question_id)}/crop.png`;
  $('question-appearance').textContent = `Looking for: “${q.appearance}”`;
  $('question-score').textContent = q.score.toFixed(2);
  const ul = $('question-evidence');
  ul.replaceChildren();
  for (const e of q.evidence) {
    const li = document.createElement('li');
    li.textContent = `${e.attribute}: wanted ${e.wanted}, measured ${e.measured} at ${e.region} (${e.score.toFixed(2)})${e.verifiable ? '' : ' — not verifiable'}`;
    ul.appendChild(li);
  }
  const at = q.candidate_pose ? ` at (${q.candidate_pose.x.toFixed(1)}, ${q.candidate_pose.y.toFixed(1)})` : '';
  $('question-line').textContent = `${q.question_id}${at}`;
  $('answer-yes').disabled = false;
  $('answer-no').disabled = false;
}

async function answer(isTarget) {
  const id = $('question').dataset.questionId;
  if (!id) return;
  $('answer-yes').disabled = true;
  $('answer-no').disabled = true;
  try {
    await api(`/api/questions/${encodeURIComponent(id)}/answer`, { is_target: isTarget });
    $('question-line').textContent = `${id}: answered ${isTarget ? 'yes' : 'no'}`;
  } catch (err) {
    $('question-line').textContent = err.message;
  }
}
$('answer-yes').addEventListener('click', () => answer(true));
$('answer-no').addEventListener('click', () => answer(false));

// ---------------------------------------------------------------- camera

let cameraPending = false;
let cameraShown = 0;
function refreshCamera() {
  const c = live.camera;
  if (!c || cameraPending || c.seq === cameraShown) return;
  cameraPending = true;
  const img = $('camera');
  img.onload = () => {
    cameraShown = c.seq;
    $('camera-line').textContent = `frame ${c.seq} · ${c.width}×${c.height}`;
    drawBoxes();
    setTimeout(() => { cameraPending = false; refreshCamera(); }, 400);
  };
  img.onerror = () => { setTimeout(() => { cameraPending = false; }, 1000); };
  img.src = `/api/camera.jpg?seq=${c.seq}`;
}

function drawBoxes() {
  const canvas = $('camera-boxes');
  const img = $('camera');
  const c = live.camera;
  canvas.width = img.clientWidth;
  canvas.height = img.clientHeight;
  const g = canvas.getContext('2d');
  g.clearRect(0, 0, canvas.width, canvas.height);
  if (!c || !c.width) return;
  const s = canvas.width / c.width;
  g.strokeStyle = '#ffd400';
  g.lineWidth = 2;
  for (const b of live.detections.boxes || []) g.strokeRect(b.x1 * s, b.y1 * s, (b.x2 - b.x1) * s, (b.y2 - b.y1) * s);
}

// ---------------------------------------------------------------- map

async function loadMaps() {
  const m = await api('/api/maps');
  const sel = $('mission-map');
  sel.replaceChildren();
  for (const name of m.maps) {
    const o = document.createElement('option');
    o.value = name; o.textContent = name;
    sel.appendChild(o);
  }
  if (m.default) sel.value = m.default;
  await loadMap(sel.value);
}

async function loadMap(name) {
  if (!name) return;
  mapInfo = await api(`/api/maps/${encodeURIComponent(name)}`);
  const img = new Image();
  img.onload = () => { mapImage = img; drawMap(); };
  img.src = `/api/maps/${encodeURIComponent(name)}/image.png`;
  const preset = $('mission-preset');
  preset.replaceChildren(new Option('(type below)', ''));
  for (const p of mapInfo.people.filter((p) => p.scenario_person)) preset.appendChild(new Option(`${p.id}: ${p.appearance}`, p.id));
  $('preset-label').classList.toggle('hidden', !mapInfo.sim);
}

$('mission-map').addEventListener('change', (e) => loadMap(e.target.value));
$('mission-preset').addEventListener('change', (e) => {
  const p = mapInfo && mapInfo.people.find((p) => p.id === e.target.value);
  if (p) { $('mission-appearance').value = p.appearance; $('mission-clue').value = p.clue; }
});

function toCanvas() {
  const canvas = $('map');
  const s = canvas.width / mapInfo.width;
  const h = mapInfo.height * s;
  if (Math.abs(canvas.height - h) > 1) canvas.height = Math.round(h);
  const [ox, oy] = mapInfo.origin;
  const r = mapInfo.resolution;
  return {
    s,
    px: (x, y) => [((x - ox) / r) * s, (mapInfo.height - (y - oy) / r) * s],
    world: (cx, cy) => [ox + (cx / s) * r, oy + (mapInfo.height - cy / s) * r],
    m: s / r,
  };
}

function drawMap() {
  if (!mapInfo || !mapImage) return;
  const canvas = $('map');
  const t = toCanvas();
  const g = canvas.getContext('2d');
  g.imageSmoothingEnabled = false;
  g.drawImage(mapImage, 0, 0, canvas.width, canvas.height);
  const m = live.mission && live.mission.prior ? live.mission : null;
  const prior = new Map((m ? m.prior : []).map((a) => [a.label, a.probability]));
  const maxP = Math.max(1e-9, ...prior.values());
  g.font = '12px system-ui';
  for (const a of mapInfo.areas) {
    const p = prior.has(a.label) ? prior.get(a.label) / maxP : 0;
    for (const poly of a.polygons) {
      g.beginPath();
      poly.forEach(([x, y], i) => { const [u, v] = t.px(x, y); if (i) g.lineTo(u, v); else g.moveTo(u, v); });
      g.closePath();
      g.fillStyle = `rgba(47, 111, 237, ${0.06 + 0.45 * p})`;
      g.fill();
      g.strokeStyle = 'rgba(47, 111, 237, 0.5)';
      g.stroke();
    }
    const poly = a.polygons[0];
    if (poly) {
      const cx = poly.reduce((s, q) => s + q[0], 0) / poly.length;
      const cy = poly.reduce((s, q) => s + q[1], 0) / poly.length;
      const [u, v] = t.px(cx, cy);
      g.fillStyle = '#1d2330';
      g.fillText(prior.has(a.label) ? `${a.label} ${prior.get(a.label).toFixed(2)}` : a.label, u - 20, v);
    }
  }
  if (live.mission && live.mission.plan && live.mission.plan.length) {
    g.strokeStyle = '#f08c00'; g.lineWidth = 2;
    g.beginPath();
    live.mission.plan.forEach((p, i) => { const [u, v] = t.px(p.x, p.y); if (i) g.lineTo(u, v); else g.moveTo(u, v); });
    g.stroke();
  }
  if (live.mission && live.mission.waypoints) {
    g.fillStyle = '#1e9e4a';
    for (const p of live.mission.waypoints) { const [u, v] = t.px(p.x, p.y); g.fillRect(u - 3, v - 3, 6, 6); }
  }
  for (const p of mapInfo.people || []) {
    const [u, v] = t.px(p.pose.x, p.pose.y);
    g.fillStyle = '#c026d3';
    g.beginPath(); g.arc(u, v, 5, 0, 2 * Math.PI); g.fill();
    g.fillText(p.id, u + 6, v - 6);
  }
  const colours = { pending: '#e0b000', yes: '#1e9e4a', no: '#c0261b', withdrawn: '#888' };
  for (const c of live.candidates || []) {
    const [u, v] = t.px(c.pose.x, c.pose.y);
    g.strokeStyle = colours[c.answer] || '#888'; g.lineWidth = 3;
    g.beginPath(); g.arc(u, v, 10, 0, 2 * Math.PI); g.stroke();
  }
  if (live.robot) {
    const p = live.robot.pose;
    const [u, v] = t.px(p.x, p.y);
    const r = Math.max(6, 0.35 * t.m);
    g.save(); g.translate(u, v); g.rotate(-p.theta);
    g.fillStyle = live.robot.estopped ? '#d91e18' : '#2f6fed';
    g.beginPath(); g.moveTo(r * 1.4, 0); g.lineTo(-r, r * 0.8); g.lineTo(-r, -r * 0.8); g.closePath(); g.fill();
    g.restore();
  }
}

$('map').addEventListener('click', (e) => {
  if (!pickingPerson || !mapInfo) return;
  const canvas = $('map');
  const rect = canvas.getBoundingClientRect();
  const t = toCanvas();
  const [x, y] = t.world((e.clientX - rect.left) * (canvas.width / rect.width), (e.clientY - rect.top) * (canvas.height / rect.height));
  $('rec-x').value = x.toFixed(2); $('rec-y').value = y.toFixed(2);
  pickingPerson = false;
  $('teleop-line').textContent = `person at (${x.toFixed(2)}, ${y.toFixed(2)})`;
});

// ---------------------------------------------------------------- mission

$('mission-form').addEventListener('submit', async (e) => {
  e.preventDefault();
  $('mission-error').textContent = '';
  try {
    const r = await api('/api/mission/start', {
      map: $('mission-map').value,
      appearance: $('mission-appearance').value,
      clue: $('mission-clue').value,
      method: $('mission-method').value,
      approach: $('mission-approach').value,
    });
    $('mission-line').textContent = `${r.mission_id} started`;
  } catch (err) {
    $('mission-error').textContent = err.message;
  }
});
for (const action of ['pause', 'resume', 'cancel']) {
  $(`mission-${action}`).addEventListener('click', async () => {
    $('mission-error').textContent = '';
    try { await api(`/api/mission/${action}`, {}); } catch (err) { $('mission-error').textContent = err.message; }
  });
}

// ---------------------------------------------------------------- robot

async function stop() {
  try {
    const r = await api('/api/robot/estop', {});
    $('teleop-line').textContent = r.confirmed ? 'robot E-stopped' : 'E-stop sent; the robot has not confirmed';
  } catch (err) { $('teleop-line').textContent = `E-stop: ${err.message}`; }
}
$('estop').addEventListener('click', stop);
$('reset').addEventListener('click', async () => {
  try {
    const r = await api('/api/robot/reset', {});
    $('teleop-line').textContent = r.confirmed ? 'E-stop cleared' : 'reset sent; the robot has not confirmed';
  } catch (err) { $('teleop-line').textContent = `reset: ${err.message}`; }
});

const held = new Set();
const KEYS = { w: [1, 0, 0], s: [-1, 0, 0], a: [0, 1, 0], d: [0, -1, 0], q: [0, 0, 1], e: [0, 0, -1] };
let teleopTimer = null;
function typing(e) { return ['INPUT', 'SELECT', 'TEXTAREA'].includes(e.target.tagName); }
document.addEventListener('keydown', (e) => {
  if (e.key === 'Escape') { stop(); return; }
  const k = e.key.toLowerCase();
  if (typing(e) || !KEYS[k] || $('main-view').classList.contains('hidden')) return;
  held.add(k);
  if (!teleopTimer) { sendTeleop(); teleopTimer = setInterval(sendTeleop, 150); }
});
document.addEventListener('keyup', (e) => {
  held.delete(e.key.toLowerCase());
  if (!held.size && teleopTimer) { clearInterval(teleopTimer); teleopTimer = null; sendTeleop(); }
});
window.addEventListener('blur', () => { held.clear(); });
async function sendTeleop() {
  let [vx, vy, omega] = [0, 0, 0];
  for (const k of held) { vx += KEYS[k][0] * 0.5; vy += KEYS[k][1] * 0.4; omega += KEYS[k][2] * 0.8; }
  try { await api('/api/robot/teleop', { vx, vy, omega }); $('teleop-line').textContent = `teleop ${vx.toFixed(1)} ${vy.toFixed(1)} ${omega.toFixed(1)}`; } catch (err) { $('teleop-line').textContent = err.message; }
}

$('rec-pick').addEventListener('click', () => { pickingPerson = true; $('teleop-line').textContent = 'click where the person stands'; });
$('rec-start').addEventListener('click', async () => {
  try {
    await api('/api/record/start', { person: { x: +$('rec-x').value, y: +$('rec-y').value, theta: +$('rec-theta').value }, gaze: $('rec-gaze').checked });
    $('teleop-line').textContent = 'recording: drive up to the person and stop within 0.6 m';
  } catch (err) { $('teleop-line').textContent = err.message; }
});
$('rec-stop').addEventListener('click', async () => {
  try {
    const r = await api('/api/record/stop', {});
    $('teleop-line').textContent = `saved ${r.id} (${r.states} states${r.complete ? '' : ', ended early'}) to ${r.file}`;
  } catch (err) { $('teleop-line').textContent = err.message; }
});

// ---------------------------------------------------------------- start

window.addEventListener('resize', () => { drawMap(); drawBoxes(); });
(async () => {
  try { enter(await api('/api/session')); } catch (_) { showLogin(''); }
})();
