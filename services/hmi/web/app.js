// The cstr-hmi page: everything comes from the API of the server that served it (docs/hmi.md).
'use strict';

const MARK_CODES = ['swap.applied', 'failover', 'setpoint.requested', 'disturbance.requested'];
// A mark's label, and the shorter one it gets where the full one would collide with another.
const MARK_SHORT = { swap: 'sw', failover: 'fo', setpoint: 'sp', disturbance: 'dist' };
const MARK_ROWS = 3;        // rows of labels at the top of the C_B trend
const MARK_ROW_PX = 12;     // height of a row; the labels' font is 10px (.mark-label in style.css)
const MARK_GAP_PX = 4;      // at least this much between two labels of a row
const SEVERITY = { info: 0, warning: 1, alarm: 2, critical: 3 };

// What the page shows, also read by the browser test (tests/hmi/browser_test.mjs).
const hmi = {
  loop: null,
  token: sessionStorage.getItem('cstr-hmi-token'),
  data: { t: [], seq: [], model_time: [], c_b: [], setpoint: [], setpoint_in_force: [], d: [], c_af: [], mode: [] },
  windowS: 300,
  events: [],
  marks: [],
  markLines: [],   // the C_B trend's marks as last drawn: {x (CSS px in the plot), text}
  markLabels: [],  // those of them with a label
  user: null,      // {name, role} from /loops, when the server says who is signed in
  controllers: [], // the controllers as last shown (the tune form's choices)
  forecast: null,  // the forecast of the controller in charge ({controller, seq, from, step, c_b}), if it predicts
  forecastDrawn: null,  // ... as last drawn ahead of the trend: {t (wall s), c_b}
  lastAction: null,
  live: null,
  dirty: false,
  redraws: 0,  // trend redraws so far (the browser test counts them per second)
  review: { t: [], seq: [], c_b: [], setpoint: [], setpoint_in_force: [], d: [], c_af: [], mode: [] },  // from /history
};
window.hmi = hmi;

const $ = (id) => document.getElementById(id);

function text(el, s) { el.textContent = s === undefined || s === null ? '-' : String(s); }

function cell(row, value, cls) {
  const td = document.createElement('td');
  text(td, value);
  if (cls) td.className = cls;
  row.appendChild(td);
  return td;
}

class Unauthorized extends Error {}

async function api(path, options = {}) {
  const headers = { Authorization: 'Bearer ' + hmi.token };
  if (options.body !== undefined) headers['Content-Type'] = 'application/json';
  const r = await fetch('/api/v1' + path, {
    method: options.method || 'GET',
    headers,
    body: options.body === undefined ? undefined : JSON.stringify(options.body),
    cache: 'no-store',
    signal: options.signal,
  });
  if (r.status === 401) throw new Unauthorized((await r.json()).error);
  return { status: r.status, body: await r.json() };
}

function askToken(message) {
  $('login-error').textContent = message || '';
  if (!$('login').open) $('login').showModal();
}

$('login-form').addEventListener('submit', (ev) => {
  ev.preventDefault();
  hmi.token = $('token').value.trim();
  sessionStorage.setItem('cstr-hmi-token', hmi.token);
  $('login').close();
  start();
});

$('logout').addEventListener('click', () => {
  sessionStorage.removeItem('cstr-hmi-token');
  hmi.token = null;
  hmi.user = null;
  showUser();
  if (hmi.live) hmi.live.abort();
  askToken('');
});

// --- trends -----------------------------------------------------------------------------------

function shadeFailsafe(u, d = hmi.data, marks = hmi.marks) {
  // Fail-safe periods as bands behind the curves, and operator/supervisor changes as marks.
  const { ctx } = u;
  const top = u.bbox.top;
  const height = u.bbox.height;
  ctx.save();
  ctx.fillStyle = 'rgba(192, 57, 43, 0.18)';
  let start = null;
  for (let i = 0; i <= d.t.length; i++) {
    const fs = i < d.t.length && d.mode[i] === 'failsafe';
    if (fs && start === null) start = d.t[i];
    if (!fs && start !== null) {
      const x0 = u.valToPos(start, 'x', true);
      const x1 = u.valToPos(i < d.t.length ? d.t[i] : d.t[d.t.length - 1], 'x', true);
      ctx.fillRect(x0, top, Math.max(1, x1 - x0), height);
      start = null;
    }
  }
  ctx.strokeStyle = 'rgba(60, 60, 160, 0.7)';
  ctx.setLineDash([4, 3]);
  const inWindow = d.t.length === 0 ? [] : marks.filter((m) => m.t >= d.t[0]);
  for (const m of inWindow) {
    const x = u.valToPos(m.t, 'x', true);
    ctx.beginPath();
    ctx.moveTo(x, top);
    ctx.lineTo(x, top + height);
    ctx.stroke();
  }
  ctx.restore();
  if (u === plots.cb) showMarkLabels(u, inWindow);
}

// --- the marks' labels: HTML over the C_B trend, laid out so that no two overlap -------------

const measureCtx = document.createElement('canvas').getContext('2d');
const labelWidths = new Map();

function labelWidth(s) {
  // The rendered width of a .mark-label (10px font, 2px padding each side), cached per text.
  if (!labelWidths.has(s)) {
    measureCtx.font = '10px sans-serif';
    labelWidths.set(s, Math.ceil(measureCtx.measureText(s).width) + 4);
  }
  return labelWidths.get(s);
}

// Where each mark's label goes: marks [{x, label, short}] (x in CSS px, plot width `width`), newest
// (rightmost) first so that the latest change is always named. A label sits right of its line, or
// left of it at the right edge, in the first of MARK_ROWS rows where it overlaps no other; failing
// that its short form; failing that none (the line stays, and hovering it names the event).
function layoutMarkLabels(marks, width) {
  const rows = Array.from({ length: MARK_ROWS }, () => []);
  const fits = (row, x0, x1) => row.every(([a, b]) => x1 + MARK_GAP_PX <= a || x0 >= b + MARK_GAP_PX);
  return marks.map((m) => {
    for (const s of [m.label, m.short]) {
      const w = labelWidth(s);
      const x0 = m.x + 2 + w <= width ? m.x + 2 : m.x - 2 - w;
      if (x0 < 0) continue;
      const r = rows.findIndex((row) => fits(row, x0, x0 + w));
      if (r >= 0) {
        rows[r].push([x0, x0 + w]);
        return { text: s, left: x0, row: r };
      }
    }
    return null;
  });
}

function showMarkLabels(u, marks) {
  const box = plots.cbLabels;
  if (!box) return;
  const width = u.bbox.width / uPlot.pxRatio;
  const placed = marks.map((m) => ({ ...m, x: u.valToPos(m.t, 'x') })).sort((a, b) => b.x - a.x);
  const layout = layoutMarkLabels(placed, width);
  while (box.children.length < placed.length) {
    const span = document.createElement('span');
    span.className = 'mark-label';
    box.appendChild(span);
  }
  hmi.markLabels = [];
  [...box.children].forEach((span, i) => {
    const at = i < placed.length ? layout[i] : null;
    span.hidden = !at;
    if (!at) return;
    hmi.markLabels.push({ x: placed[i].x, text: placed[i].text });
    if (span.textContent !== at.text) span.textContent = at.text;
    span.title = placed[i].text;
    span.style.left = at.left + 'px';
    span.style.top = at.row * MARK_ROW_PX + 'px';
  });
  hmi.markLines = placed.map((m) => ({ x: m.x, text: m.text }));
}

function markUnder(u, ev) {
  // The full text of the mark nearest the pointer (within 4 px), for the trend's tooltip.
  const x = ev.clientX - u.over.getBoundingClientRect().left;
  let best = null;
  for (const m of hmi.markLines || []) {
    if (Math.abs(m.x - x) <= 4 && (!best || Math.abs(m.x - x) < Math.abs(best.x - x))) best = m;
  }
  return best ? best.text : '';
}

const plots = {};

// The review charts draw the same way from hmi.review (without the live marks).
function makePlot(el, label, series, shade = (u) => shadeFailsafe(u)) {
  const width = Math.max(500, el.parentElement.clientWidth - 20);
  return new uPlot({
    width,
    height: el.id === 'trend-cb' || el.id === 'review-cb' ? 240 : 140,
    title: label,
    // Tight around the data (not from 0): a step of a few percent must be visible.
    scales: {
      x: { time: true },
      y: { range: (u, min, max) => { const pad = Math.max((max - min) * 0.1, 0.01 * Math.abs(max) || 0.01); return [min - pad, max + pad]; } },
    },
    series: [{}, ...series],
    axes: [{}, { size: 60 }],
    legend: { live: false },
    hooks: { drawClear: [shade] },
  }, [[], ...series.map(() => [])], el);
}

function buildPlots() {
  plots.cb = makePlot($('trend-cb'), 'C_B and setpoint [mol/L]', [
    { label: 'C_B', stroke: '#1565c0', width: 2 },
    { label: 'setpoint', stroke: '#ef6c00', dash: [6, 4] },
    { label: 'in force', stroke: '#c62828', width: 1 },
    { label: 'forecast', stroke: '#8e24aa', width: 2, dash: [2, 3] },
  ]);
  plots.d = makePlot($('trend-d'), 'D, dilution rate [1/min]', [{ label: 'D', stroke: '#2e7d32' }]);
  plots.caf = makePlot($('trend-caf'), 'C_Af, feed [mol/L]', [{ label: 'C_Af', stroke: '#6a1b9a' }]);
  plots.cbLabels = document.createElement('div');
  plots.cbLabels.className = 'mark-labels';
  plots.cb.over.appendChild(plots.cbLabels);
  plots.cb.over.addEventListener('mousemove', (ev) => { plots.cb.over.title = markUnder(plots.cb, ev); });
  const shadeReview = (u) => shadeFailsafe(u, hmi.review, []);
  plots.reviewCb = makePlot($('review-cb'), 'Review: C_B and setpoint [mol/L]', [
    { label: 'C_B', stroke: '#1565c0', width: 2 },
    { label: 'setpoint', stroke: '#ef6c00', dash: [6, 4] },
    { label: 'in force', stroke: '#c62828', width: 1 },
  ], shadeReview);
  plots.reviewD = makePlot($('review-d'), 'Review: D, dilution rate [1/min]', [{ label: 'D', stroke: '#2e7d32' }], shadeReview);
}

async function loadReview() {
  const q = new URLSearchParams();
  if ($('review-from').value.trim()) q.set('from', $('review-from').value.trim());
  if ($('review-to').value.trim()) q.set('to', $('review-to').value.trim());
  const { status, body } = await api(`/loops/${hmi.loop}/history?${q}`);
  const out = $('review-result');
  if (status !== 200) {
    out.className = 'error';
    text(out, body.error || `HTTP ${status}`);
    return;
  }
  for (const key of Object.keys(hmi.review)) hmi.review[key] = body[key] || [];
  plots.reviewCb.setData([body.t, body.c_b, body.setpoint, body.setpoint_in_force || body.setpoint]);
  plots.reviewD.setData([body.t, body.d]);
  out.className = 'ok';
  text(out, `${body.from} .. ${body.to}: ${body.samples} samples` +
    (body.decimated ? `, ${body.points} drawn (evenly thinned to at most ${body.max_points})` : ''));
}

$('review-form').addEventListener('submit', (ev) => {
  ev.preventDefault();
  loadReview().catch((e) => { if (e instanceof Unauthorized) askToken(e.message); else text($('review-result'), e.message); });
});

function trimWindow() {
  const d = hmi.data;
  if (d.t.length === 0) return;
  const from = d.t[d.t.length - 1] - hmi.windowS;
  let k = 0;
  while (k < d.t.length && d.t[k] < from) k++;
  if (k > 0) for (const key of Object.keys(d)) d[key].splice(0, k);
}

function append(batch) {
  // At most ~4000 points per window: a newer sample closer than that to the one before replaces
  // the newest point instead of adding one, so the head still moves with every sample.
  const d = hmi.data;
  if (batch.restart) for (const key of Object.keys(d)) d[key] = [];
  const spacing = hmi.windowS / 4000;
  const keys = Object.keys(d);
  for (let i = 0; i < (batch.t || []).length; i++) {
    const n = d.t.length;
    const replace = n >= 2 && batch.t[i] - d.t[n - 2] < spacing && batch.mode[i] === d.mode[n - 1];
    for (const key of keys) {
      if (replace) d[key][n - 1] = batch[key][i];
      else d[key].push(batch[key][i]);
    }
  }
  trimWindow();
  hmi.dirty = true;
}

function redraw() {
  // At most once per frame, however fast samples come (>= 10 updates per second at 10 Hz and up).
  if (hmi.dirty && plots.cb) {
    hmi.dirty = false;
    hmi.redraws++;
    const d = hmi.data;
    // The forecast continues from the newest C_B, on points of its own past the newest sample.
    const f = forecastAhead(d);
    hmi.forecastDrawn = f;
    const ahead = f ? f.t.map(() => null) : [];
    const line = d.t.map(() => null);
    if (f && line.length) line[line.length - 1] = d.c_b[d.c_b.length - 1];
    plots.cb.setData([d.t.concat(f ? f.t : []), d.c_b.concat(ahead), d.setpoint.concat(ahead),
      d.setpoint_in_force.concat(ahead), line.concat(f ? f.c_b : [])]);
    plots.d.setData([d.t, d.d]);
    plots.caf.setData([d.t, d.c_af]);
    const n = d.t.length;
    if (n > 0) {
      const inForce = d.setpoint_in_force[n - 1], requested = d.setpoint[n - 1];
      // The setpoint the loop holds, and the requested one when the feed makes it unreachable.
      text($('newest'), 'sample ' + d.seq[n - 1] + ', C_B ' + d.c_b[n - 1].toFixed(4) + ', setpoint in force ' +
        inForce.toFixed(4) + (requested > inForce + 1e-9 ? ' (requested ' + requested.toFixed(4) + ': unreachable)' : ''));
      const mode = d.mode[n - 1];
      text($('plant-state'), mode);
      $('plant-state').className = 'badge ' + mode;
    }
  }
  requestAnimationFrame(redraw);
}

async function loadTrend() {
  const { status, body } = await api(`/loops/${hmi.loop}/trend?seconds=${hmi.windowS}`);
  if (status !== 200) return 0;
  for (const key of Object.keys(hmi.data)) hmi.data[key] = body[key] || [];
  hmi.dirty = true;
  return body.seq.length ? body.seq[body.seq.length - 1] : 0;
}

async function followLive(after) {
  // Server-sent events read through fetch, so the token goes in a header, never in a URL.
  if (hmi.live) hmi.live.abort();
  const ctrl = new AbortController();
  hmi.live = ctrl;
  const loop = hmi.loop;
  while (!ctrl.signal.aborted && loop === hmi.loop) {
    try {
      const r = await fetch(`/api/v1/loops/${loop}/live?after=${after}`, {
        headers: { Authorization: 'Bearer ' + hmi.token }, signal: ctrl.signal, cache: 'no-store',
      });
      if (r.status === 401) { askToken('the token was refused'); return; }
      const reader = r.body.getReader();
      const decoder = new TextDecoder();
      let buffer = '';
      for (;;) {
        const { value, done } = await reader.read();
        if (done) break;
        buffer += decoder.decode(value, { stream: true });
        let end;
        while ((end = buffer.indexOf('\n\n')) >= 0) {
          const chunk = buffer.slice(0, end);
          buffer = buffer.slice(end + 2);
          for (const line of chunk.split('\n')) {
            if (!line.startsWith('data: ')) continue;
            const batch = JSON.parse(line.slice(6));
            append(batch);
            if (batch.seq.length) after = batch.seq[batch.seq.length - 1];
          }
        }
      }
    } catch (e) {
      if (ctrl.signal.aborted) return;
    }
    await new Promise((res) => setTimeout(res, 1000));  // the server went away: try again
  }
}

// --- status, controllers, alarms, events ------------------------------------------------------

function paramText(v) {
  return typeof v === 'number' ? v.toPrecision(4) : String(v);
}

function paramsCell(row, p, span) {
  // A controller's parameters on a row of their own, one unbreakable `key=value` each.
  const td = cell(row, '', 'params');
  td.colSpan = span;
  for (const [k, v] of Object.entries(p || {})) {
    const item = document.createElement('span');
    item.className = 'param';
    item.textContent = `${k}=${paramText(v)}`;
    td.append(item, ' ');
  }
}

// Tables with buttons are rebuilt only when what they show changes, so a button is never swapped
// under the operator's pointer by a refresh.
const shown = { controllers: '', alarms: '' };

// What a controller steers C_B to: the setpoint in force, or its economic target (mpc's max_yield).
const aimsAt = (c) => (typeof c.target_c_b === 'number' ? `C_B = ${c.target_c_b.toFixed(4)} mol/L (max yield)` : 'setpoint');

// What the controller in charge predicts (mpc's plan), on the trend's wall clock: model minutes
// become wall seconds at the rate of the newest samples (the plant's time scale). null: nothing to
// draw (no forecast, or too few samples to know the rate).
function forecastAhead(d) {
  const f = hmi.forecast, n = d.t.length;
  if (!f || n < 2) return null;
  const m = Math.max(0, n - 200);
  const model = d.model_time[n - 1] - d.model_time[m];
  if (!(model > 0)) return null;
  const rate = (d.t[n - 1] - d.t[m]) / model;  // wall seconds per model minute
  const t = [], c_b = [];
  f.c_b.forEach((v, j) => {
    const wall = d.t[n - 1] + (f.from + (j + 1) * f.step - d.model_time[n - 1]) * rate;
    if (wall > d.t[n - 1]) { t.push(wall); c_b.push(v); }
  });
  return t.length ? { t, c_b } : null;
}

function showForecast(list) {
  const inCharge = list.find((c) => c.role === 'active' && c.alive && c.forecast);
  hmi.forecast = inCharge ? { controller: inCharge.id, ...inCharge.forecast } : null;
  const f = hmi.forecast;
  text($('forecast'), f ? `${f.controller} predicts C_B ${f.c_b[0].toFixed(4)} -> ${f.c_b[f.c_b.length - 1].toFixed(4)} mol/L ` +
    `over the next ${(f.c_b.length * f.step).toFixed(2)} min (dotted, ahead of the trend)` : '');
  hmi.dirty = true;
}

function showControllers(status) {
  const list = status.controllers || [];
  showForecast(list);
  const key = JSON.stringify(list.map((c) => [c.id, c.algorithm, c.role, c.alive, c.strength, c.parameters]));
  const tbody = $('controllers').tBodies[0];
  if (key === shown.controllers) {
    for (const c of list) {
      const row = tbody.querySelector(`tr[data-controller="${CSS.escape(c.id)}"]`);
      if (!row) continue;
      text(row.cells[3], c.alive ? `alive (${c.last_status_ms} ms)` : 'LOST');
      text(row.cells[5], aimsAt(c));  // the target moves with the feed's estimate: updated in place
    }
    return;
  }
  shown.controllers = key;
  hmi.controllers = list;
  tbody.replaceChildren();
  for (const c of list) {
    const row = tbody.insertRow();
    row.dataset.controller = c.id;
    row.className = 'controller';
    cell(row, c.id);
    cell(row, c.algorithm);
    cell(row, c.role, c.role === 'active' ? 'ok' : c.role === 'standby' ? '' : 'error');
    cell(row, c.alive ? `alive (${c.last_status_ms} ms)` : 'LOST', c.alive ? '' : 'error');
    cell(row, c.strength);
    cell(row, aimsAt(c));
    const td = cell(row, '', 'act');
    paramsCell(tbody.insertRow(), c.parameters, row.cells.length);
    if (c.role === 'standby' && c.alive) {
      const b = document.createElement('button');
      b.textContent = 'Swap';
      b.className = 'swap';
      b.dataset.controller = c.id;
      b.addEventListener('click', () => act(`/loops/${hmi.loop}/swap`, { controller: c.id }, `swap to ${c.id}`));
      td.appendChild(b);
    }
  }
  fillTune();
}

// --- the engineer's tune form (shown only when /loops says the user is an engineer) ------------

function showUser() {
  const u = hmi.user;
  text($('user'), u ? `${u.name} (${u.role})` : '');
  $('tune').hidden = !(u && u.role === 'engineer');
}

function tunedController() {
  return (hmi.controllers || []).find((c) => c.id === $('tune-controller').value);
}

function showTuneValue() {
  const c = tunedController();
  const v = c && c.parameters ? c.parameters[$('tune-parameter').value] : undefined;
  $('tune-value').value = v === undefined ? '' : String(v);
}

function fillTuneParameters(resetValue) {
  // The selected controller's parameters; what the engineer picked or typed is kept.
  const sel = $('tune-parameter');
  const keep = sel.value;
  const names = Object.keys((tunedController() || {}).parameters || {});
  sel.replaceChildren(...names.map((k) => new Option(k, k)));
  if (names.includes(keep)) sel.value = keep;
  else resetValue = true;
  // An empty field shows the value in force, but never while the engineer is typing in it: a
  // refresh between clearing it and typing would put the old value in front of the new one.
  const editing = document.activeElement === $('tune-value');
  if (resetValue || ($('tune-value').value === '' && !editing)) showTuneValue();
}

function fillTune() {
  const sel = $('tune-controller');
  const keep = sel.value;
  const list = hmi.controllers || [];
  sel.replaceChildren(...list.map((c) => new Option(`${c.id} (${c.algorithm}, ${c.role})`, c.id)));
  if (list.some((c) => c.id === keep)) sel.value = keep;
  fillTuneParameters(sel.value !== keep);
}

$('tune-controller').addEventListener('change', () => fillTuneParameters(true));
$('tune-parameter').addEventListener('change', showTuneValue);

function confirmForce(what) {
  // A forced tuning overrides the supervisor's stability checks: only after an explicit yes.
  return new Promise((resolve) => {
    const d = $('force-confirm');
    text($('force-what'), what);
    d.returnValue = '';
    d.addEventListener('close', () => resolve(d.returnValue === 'force'), { once: true });
    d.showModal();
  });
}

$('tune-form').addEventListener('submit', async (ev) => {
  ev.preventDefault();
  const id = $('tune-controller').value, name = $('tune-parameter').value;
  const raw = $('tune-value').value.trim();
  // A number as a number; a word (a choice such as switching=sat) as a string.
  const value = raw !== '' && Number.isFinite(Number(raw)) ? Number(raw) : raw;
  const force = $('tune-force').checked;
  const what = `tune ${id} ${name}=${raw}` + (force ? ' (forced)' : '');
  if (force && !(await confirmForce(what))) {
    $('tune-result').className = '';
    text($('tune-result'), `${what}: not sent (force not confirmed)`);
    return;
  }
  $('tune-force').checked = false;  // forcing is never left on for the next change
  act(`/loops/${hmi.loop}/tune`, { controller: id, parameters: { [name]: value }, force }, what, $('tune-result'));
});

function showAlarms(body) {
  const key = JSON.stringify((body.alarms || []).map((a) => [a.id, a.state, a.count, a.acknowledged_by]));
  if (key === shown.alarms) return;
  shown.alarms = key;
  const tbody = $('alarms').tBodies[0];
  tbody.replaceChildren();
  for (const a of body.alarms || []) {
    const row = tbody.insertRow();
    cell(row, a.id);
    cell(row, a.state);
    cell(row, a.severity, 'sev-' + a.severity);
    cell(row, a.code);
    cell(row, a.text);
    const td = cell(row, a.acknowledged_by ? 'ack by ' + a.acknowledged_by : '');
    if (!a.acknowledged_by) {
      const b = document.createElement('button');
      b.textContent = 'Acknowledge';
      b.className = 'ack';
      b.addEventListener('click', () => act(`/loops/${hmi.loop}/alarms/${a.id}/ack`, {}, `acknowledge alarm ${a.id}`));
      td.appendChild(b);
    }
  }
}

function clock(ns) {
  const d = new Date(ns / 1e6);
  return d.toLocaleTimeString([], { hour12: false }) + '.' + String(d.getMilliseconds()).padStart(3, '0');
}

function showEvents() {
  const filter = $('event-filter').value.trim().toLowerCase();
  const min = Number($('event-severity').value);
  const tbody = $('events').tBodies[0];
  tbody.replaceChildren();
  const list = hmi.events.filter((e) => (SEVERITY[e.severity] ?? 0) >= min &&
    (!filter || `${e.code} ${e.source} ${e.text}`.toLowerCase().includes(filter)));
  for (const e of list.slice().reverse()) {
    const row = tbody.insertRow();
    cell(row, clock(e.wall_time_ns));
    cell(row, e.severity, 'sev-' + e.severity);
    cell(row, e.source);
    cell(row, e.code);
    cell(row, e.text);
  }
}
$('event-filter').addEventListener('input', showEvents);
$('event-severity').addEventListener('change', showEvents);

function updateMarks() {
  hmi.marks = hmi.events
    .filter((e) => MARK_CODES.some((c) => e.code.startsWith(c)))
    .map((e) => {
      const label = e.code.replace('.requested', '').replace('.applied', '');
      return { t: e.wall_time_ns / 1e9, label, short: MARK_SHORT[label] || label.slice(0, 4),
        text: `${clock(e.wall_time_ns)} ${e.code}: ${e.text}` };
    });
  hmi.dirty = true;
}

async function refresh() {
  if (!hmi.loop || !hmi.token) return;
  try {
    const [status, alarms, events] = await Promise.all([
      api(`/loops/${hmi.loop}`), api(`/loops/${hmi.loop}/alarms`), api(`/loops/${hmi.loop}/events`)]);
    if (status.status === 200) {
      showControllers(status.body);
      $('controllers').classList.toggle('stale', !!status.body.hmi.problem);
    }
    if (alarms.status === 200) showAlarms(alarms.body);
    if (events.status === 200) {
      hmi.events = events.body.events || [];
      showEvents();
      updateMarks();
    }
  } catch (e) {
    if (e instanceof Unauthorized) askToken(e.message);
  }
}

// --- actions ----------------------------------------------------------------------------------

async function act(path, body, what, out = $('action-result')) {
  out.className = '';
  text(out, what + ': sent, waiting for the plant...');
  try {
    const r = await api(path, { method: 'POST', body });
    // A refusal shows the supervisor's reason verbatim.
    hmi.lastAction = { what, status: r.status, body: r.body };
    out.className = r.status === 200 ? 'ok' : 'error';
    text(out, r.status === 200 ? `${what}: ${r.body.message ?? 'done'}` : `${what} refused (${r.status}): ${r.body.error}`);
  } catch (e) {
    if (e instanceof Unauthorized) askToken(e.message);
    else text(out, `${what}: ${e}`);
  }
  refresh();
}

$('setpoint-form').addEventListener('submit', (ev) => {
  ev.preventDefault();
  const v = Number($('setpoint').value);
  act(`/loops/${hmi.loop}/setpoint`, { c_b: v }, `setpoint C_B = ${v}`);
});
$('caf-form').addEventListener('submit', (ev) => {
  ev.preventDefault();
  const v = Number($('caf').value);
  act(`/loops/${hmi.loop}/disturbance`, { c_af: v }, `C_Af = ${v}`);
});

// --- start ------------------------------------------------------------------------------------

async function selectLoop(loop) {
  hmi.loop = loop;
  const after = await loadTrend();
  followLive(after);
  refresh();
}

$('loop').addEventListener('change', () => selectLoop($('loop').value));
$('window').addEventListener('change', async () => {
  hmi.windowS = Number($('window').value);
  await loadTrend();
});

let refreshTimer = null;

async function start() {
  if (!hmi.token) { askToken(''); return; }
  let loops;
  try {
    const { body } = await api('/loops');
    loops = body.loops;
    hmi.user = body.user || null;  // absent (older servers): no user shown, no tune form
  } catch (e) {
    askToken(e instanceof Unauthorized ? e.message : String(e));
    return;
  }
  showUser();
  const select = $('loop');
  select.replaceChildren();
  for (const l of loops) select.add(new Option(l.id, l.id));
  if (!plots.cb) { buildPlots(); requestAnimationFrame(redraw); }
  hmi.windowS = Number($('window').value);
  await selectLoop(loops[0].id);
  if (refreshTimer === null) refreshTimer = setInterval(refresh, 1000);
}

start();
