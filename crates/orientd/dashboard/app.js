// The dashboard: health, the paged stream list, and one chosen stream live.
// Every text from the daemon goes into the page through textContent (never
// innerHTML), so ids and messages cannot become markup.

import {
  AuthError, forgetToken, getJson, openAttitudeSocket, setToken, token,
} from './api.js';
import { AttitudeScene } from './scene.js';
import { StreamPlots } from './plots.js';

const PAGE = 50;
const STALE_MS = 2000;
const LIST_MS = 1000;
const HEALTH_MS = 2000;
const FORCES_MS = 200;
const WS_HZ = 30;

const $ = (id) => document.getElementById(id);

const state = {
  offset: 0,
  filter: '',
  matched: 0,
  selected: null,
  prevCounts: new Map(), // id -> {accepted, at}: the list's rates
  prevIngest: null,
  authFailed: false,
};

function setText(id, text) {
  const el = $(id);
  if (el.textContent !== text) el.textContent = text;
}

function fmtDuration(s) {
  if (s < 60) return `${s.toFixed(s < 10 ? 1 : 0)} s`;
  if (s < 3600) return `${Math.floor(s / 60)} min ${Math.floor(s % 60)} s`;
  if (s < 86400) return `${Math.floor(s / 3600)} h ${Math.floor((s % 3600) / 60)} min`;
  return `${Math.floor(s / 86400)} d ${Math.floor((s % 86400) / 3600)} h`;
}

function fmtRate(r) {
  if (r === null) return '—';
  if (r >= 1e4) return `${(r / 1e3).toFixed(0)} k`;
  return r >= 100 ? r.toFixed(0) : r.toFixed(1);
}

const vec = (v, d = 3) => v.map((x) => x.toFixed(d).padStart(d + 3)).join(' ');

// ---------------------------------------------------------------------------
// Auth
// ---------------------------------------------------------------------------

function showLogin(message) {
  state.authFailed = true;
  $('main').hidden = true;
  $('login').hidden = false;
  setText('login-error', message || '');
  setText('h-status', 'token needed');
  $('token').focus();
}

function authMessage(e) {
  if (!token()) return '';
  return e.status === 403
    ? `This token may not read (403): ${e.message}`
    : `The daemon refused this token (401): ${e.message}`;
}

function onAuthError(e) {
  timers.forEach(clearInterval);
  timers = [];
  detail.close();
  showLogin(authMessage(e));
}

$('login-form').addEventListener('submit', (ev) => {
  ev.preventDefault();
  const err = setToken($('token').value);
  if (err) {
    setText('login-error', err);
    return;
  }
  $('token').value = '';
  start();
});

$('logout').addEventListener('click', () => {
  forgetToken();
  location.reload();
});

// ---------------------------------------------------------------------------
// Health
// ---------------------------------------------------------------------------

async function pollHealth() {
  try {
    const h = await getJson('/v1/dashboard/health');
    $('logout').hidden = !h.auth || !token();
    const now = performance.now();
    const total = h.samples_accepted.http + h.samples_accepted.shm;
    let rate = null;
    if (state.prevIngest && total >= state.prevIngest.total) {
      rate = (total - state.prevIngest.total) / ((now - state.prevIngest.at) / 1000);
    }
    state.prevIngest = { total, at: now };
    setText('h-status', `up · v${h.version}`);
    $('h-status').className = 'ok';
    setText('h-uptime', fmtDuration(h.uptime_s));
    setText('h-durability', h.durability === 'snapshot'
      ? `snapshot ${h.snapshot_interval_ms} ms` : h.durability);
    setText('h-streams', String(h.streams));
    setText('h-ingest', rate === null ? '—' : `${fmtRate(rate)} samples/s`);
    setText('h-ws', String(h.ws_clients));
    return true;
  } catch (e) {
    if (e instanceof AuthError) {
      onAuthError(e);
      return false;
    }
    setText('h-status', e.message);
    $('h-status').className = 'bad';
    state.prevIngest = null;
    return true;
  }
}

// ---------------------------------------------------------------------------
// The stream list (one page at a time, filtered by the daemon)
// ---------------------------------------------------------------------------

function rowCells(tr) {
  if (tr.cells.length === 0) {
    const idCell = document.createElement('td');
    const b = document.createElement('button');
    b.type = 'button';
    b.className = 'pick';
    idCell.appendChild(b);
    tr.appendChild(idCell);
    for (let i = 0; i < 6; i++) {
      const td = document.createElement('td');
      if (i > 0) td.className = 'num';
      tr.appendChild(td);
    }
  }
  return tr.cells;
}

function renderRows(page) {
  const body = $('stream-rows');
  const now = performance.now();
  const seen = new Map();
  page.streams.forEach((s, i) => {
    let tr = body.rows[i];
    if (!tr) tr = body.insertRow();
    const c = rowCells(tr);
    tr.dataset.id = s.id;
    tr.classList.toggle('selected', s.id === state.selected);
    c[0].firstChild.textContent = s.id;
    const est = s.config.estimator ? `${s.config.estimator} / ` : '';
    c[1].textContent = est + s.config.integrator;
    c[2].textContent = String(s.counters.accepted);
    const prev = state.prevCounts.get(s.id);
    let rate = null;
    if (prev && s.counters.accepted >= prev.accepted) {
      rate = (s.counters.accepted - prev.accepted) / ((now - prev.at) / 1000);
    }
    seen.set(s.id, { accepted: s.counters.accepted, at: now });
    c[3].textContent = fmtRate(rate);
    c[4].textContent = s.age_s === null ? '—' : fmtDuration(s.age_s);
    c[4].classList.toggle('stale', s.age_s !== null && s.age_s * 1000 > STALE_MS);
    const rejected = Object.values(s.counters.rejected || {}).reduce((a, b) => a + b, 0);
    c[5].textContent = String(rejected);
    c[5].title = Object.entries(s.counters.rejected || {}).map(([k, v]) => `${k}: ${v}`).join(', ');
    c[6].textContent = String(s.counters.gaps);
  });
  while (body.rows.length > page.streams.length) body.deleteRow(-1);
  state.prevCounts = seen;
  state.matched = page.matched;
  const first = page.matched === 0 ? 0 : page.offset + 1;
  const last = page.offset + page.streams.length;
  const of = page.matched === page.total ? `${page.total}` : `${page.matched} matching (${page.total} in all)`;
  setText('page-info', `${first}–${last} of ${of}`);
  $('prev').disabled = page.offset === 0;
  $('next').disabled = last >= page.matched;
}

let listBusy = false;
async function pollList() {
  if (listBusy) return;
  listBusy = true;
  try {
    const q = new URLSearchParams({ offset: String(state.offset), limit: String(PAGE) });
    if (state.filter) q.set('filter', state.filter);
    const page = await getJson(`/v1/dashboard/streams?${q}`);
    if (page.streams.length === 0 && page.offset > 0 && page.matched > 0) {
      state.offset = Math.max(0, Math.floor((page.matched - 1) / PAGE) * PAGE);
    }
    renderRows(page);
    setText('list-error', '');
  } catch (e) {
    if (e instanceof AuthError) onAuthError(e);
    else setText('list-error', e.message);
  } finally {
    listBusy = false;
  }
}

$('filter').addEventListener('input', () => {
  state.filter = $('filter').value.trim();
  state.offset = 0;
  state.prevCounts.clear();
  pollList();
});
$('prev').addEventListener('click', () => {
  state.offset = Math.max(0, state.offset - PAGE);
  pollList();
});
$('next').addEventListener('click', () => {
  if (state.offset + PAGE < state.matched) state.offset += PAGE;
  pollList();
});
$('stream-rows').addEventListener('click', (ev) => {
  const tr = ev.target.closest('tr');
  if (tr && tr.dataset.id) choose(tr.dataset.id);
});

function choose(id) {
  state.selected = id;
  for (const tr of $('stream-rows').rows) tr.classList.toggle('selected', tr.dataset.id === id);
  history.replaceState(null, '', `#stream=${encodeURIComponent(id)}`);
  detail.open(id);
}

// ---------------------------------------------------------------------------
// The chosen stream: WebSocket, 3D, readouts, plots, forces
// ---------------------------------------------------------------------------

class Detail {
  constructor() {
    this.id = null;
    this.ws = null;
    this.scene = null;
    this.plots = null;
    this.lastMsg = 0;
    this.retry = 0;
    this.retryTimer = null;
    this.forcesBusy = false;
    this.status = '';
    setInterval(() => this.checkStale(), 250);
    setInterval(() => this.pollForces(), FORCES_MS);
  }

  ensureViews() {
    if (this.scene) return;
    try {
      this.scene = new AttitudeScene($('scene'));
    } catch (e) {
      setText('scene', `no 3D view: ${e.message}`);
      this.scene = { setAttitude() {} };
    }
    this.plots = new StreamPlots($('plots'));
  }

  open(id) {
    this.close();
    this.id = id;
    $('detail-empty').hidden = true;
    $('detail-body').hidden = false;
    setText('d-id', id);
    this.ensureViews();
    this.plots.reset();
    this.lastMsg = 0;
    this.retry = 0;
    this.connect();
  }

  close() {
    if (this.retryTimer) clearTimeout(this.retryTimer);
    this.retryTimer = null;
    if (this.ws) {
      this.ws.onclose = null;
      this.ws.onmessage = null;
      this.ws.close();
    }
    this.ws = null;
    this.id = null;
  }

  setStatus(text, cls) {
    this.status = text;
    setText('d-state', text);
    $('d-state').className = `badge ${cls}`;
  }

  connect() {
    const id = this.id;
    this.setStatus('connecting', 'wait');
    let ws;
    try {
      ws = openAttitudeSocket(id, WS_HZ);
    } catch (e) {
      this.setStatus(`cannot open the WebSocket: ${e.message}`, 'bad');
      return;
    }
    this.ws = ws;
    ws.onopen = () => {
      this.retry = 0;
      this.setStatus('live', 'ok');
    };
    ws.onmessage = (ev) => {
      if (this.id !== id) return;
      let doc;
      try {
        doc = JSON.parse(ev.data);
      } catch (_) {
        return;
      }
      this.lastMsg = performance.now();
      this.show(doc);
    };
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      if (ev.code === 1001 && ev.reason === 'stream deleted') {
        this.setStatus('stream deleted', 'bad');
        return;
      }
      // A refused handshake (401/403, unknown stream) and a daemon restart
      // look alike here: ask over HTTP, then retry with backoff.
      this.diagnose(id).then((why) => {
        if (this.id !== id || why === 'auth') return;
        this.retry = Math.min(this.retry + 1, 5);
        this.setStatus(why || `reconnecting (${ev.reason || 'connection lost'})`, 'bad');
        this.retryTimer = setTimeout(() => {
          if (this.id === id) this.connect();
        }, 500 * this.retry);
      });
    };
  }

  async diagnose(id) {
    try {
      await getJson(`/v1/streams/${encodeURIComponent(id)}`);
      return null;
    } catch (e) {
      if (e instanceof AuthError) {
        onAuthError(e);
        return 'auth';
      }
      if (e.status === 404) return 'no such stream (waiting for it)';
      return `reconnecting (${e.message})`;
    }
  }

  checkStale() {
    if (!this.ws || this.ws.readyState !== WebSocket.OPEN) return;
    const stale = this.lastMsg === 0 || performance.now() - this.lastMsg > STALE_MS;
    if (stale && this.status !== 'stale') this.setStatus('stale', 'warn');
    if (!stale && this.status !== 'live') this.setStatus('live', 'ok');
  }

  show(doc) {
    this.scene.setAttitude(doc.quaternion);
    const e = doc.euler;
    const deg = 180 / Math.PI;
    for (const k of ['roll', 'pitch', 'yaw']) {
      const el = $(k);
      el.dataset.rad = String(e[k]);
      el.textContent = `${(e[k] * deg).toFixed(2).padStart(7)}°  ${e[k].toFixed(4).padStart(7)} rad`;
    }
    setText('rate', vec(doc.angular_velocity));
    const optional = [
      ['row-bias', 'bias', Array.isArray(doc.gyro_bias), () => vec(doc.gyro_bias, 5)],
      ['row-sigma', 'sigma', typeof doc.gyro_bias_sigma === 'number', () => doc.gyro_bias_sigma.toExponential(2)],
      ['row-rest', 'rest', typeof doc.rest === 'boolean', () => (doc.rest ? 'yes' : 'no')],
      ['row-mag', 'mag', typeof doc.mag_disturbed === 'boolean', () => (doc.mag_disturbed ? 'yes' : 'no')],
    ];
    for (const [row, cell, present, text] of optional) {
      $(row).hidden = !present;
      if (present) setText(cell, text());
    }
    const t = doc.t_ns === null ? '—' : String(doc.t_ns);
    setText('t-ns', t);
    $('detail-body').dataset.tNs = t;
    setText('samples', String(doc.samples));
    this.plots.addAttitude(doc);
  }

  async pollForces() {
    const id = this.id;
    if (!id || this.forcesBusy || !this.ws || this.status !== 'live') return;
    this.forcesBusy = true;
    try {
      const f = await getJson(`/v1/streams/${encodeURIComponent(id)}/forces`);
      if (this.id === id) {
        setText('force', vec(f.body.total));
        this.plots.addForces(f);
      }
    } catch (e) {
      if (e instanceof AuthError) onAuthError(e);
    } finally {
      this.forcesBusy = false;
    }
  }
}

const detail = new Detail();

// ---------------------------------------------------------------------------
// Start
// ---------------------------------------------------------------------------

let timers = [];
async function start() {
  timers.forEach(clearInterval);
  timers = [];
  state.authFailed = false;
  const ok = await pollHealth();
  if (!ok) return;
  $('login').hidden = true;
  $('main').hidden = false;
  await pollList();
  if (state.authFailed) return;
  timers.push(setInterval(pollHealth, HEALTH_MS), setInterval(pollList, LIST_MS));
  const m = /^#stream=(.+)$/.exec(location.hash);
  if (m && !state.selected) {
    choose(decodeURIComponent(m[1]));
  }
}

start();
