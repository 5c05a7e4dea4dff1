// The page of gaintune serve: job list, submit, a job's live convergence chart (from its events
// cursor), and a finished job's designs, responses and downloads. Talks only to /api/v1.
'use strict';

const state = { job: null, cursor: 0, series: {}, chart: null, responseChart: null, result: null, following: null };

function token() { return localStorage.getItem('gaintune-token') || ''; }
function headers(extra) {
  const h = Object.assign({}, extra || {});
  if (token()) h['Authorization'] = 'Bearer ' + token();
  return h;
}
// An answer that is not 2xx; status 401 (no token, or a wrong one) is also shown in #auth-message
// and stops the page's polling until a token is entered (the change handler of #token).
class ApiError extends Error {
  constructor(status, message) { super(message); this.status = status; }
}
const auth = { blocked: false };
function authMessage(used) {
  return used ? 'the server refused this token (401): enter the right one above' : 'this server needs a token: enter it above';
}
function authFailed(used) {
  if (used !== token()) return;  // the answer to a request sent with a token since replaced
  auth.blocked = true;
  const m = document.getElementById('auth-message');
  m.textContent = authMessage(used);
  m.hidden = false;
}
function authPassed() {
  if (!auth.blocked && document.getElementById('auth-message').hidden) return;
  auth.blocked = false;
  const m = document.getElementById('auth-message');
  m.textContent = '';
  m.hidden = true;
}
// fetch with the token; resolves to the Response when it is 2xx, else throws an ApiError.
async function send(method, path, body) {
  const used = token();
  const init = { method, headers: headers(body ? { 'Content-Type': 'application/json' } : {}) };
  if (body) init.body = JSON.stringify(body);
  const r = await fetch(path, init);
  if (r.ok) {
    if (path.startsWith('/api/') && used === token()) authPassed();
    return r;
  }
  let message = r.status + ' ' + r.statusText;
  try { const j = JSON.parse(await r.text()); if (j && j.error) message = j.error; } catch (e) { /* not JSON */ }
  if (r.status === 401) {
    authFailed(used);
    message = authMessage(used);
  }
  throw new ApiError(r.status, message);
}
async function api(method, path, body) {
  const text = await (await send(method, path, body)).text();
  try { return JSON.parse(text); } catch (e) { return text; /* not JSON (a CSV artifact) */ }
}
function fmt(v, digits) {
  if (v === null || v === undefined) return '–';
  if (typeof v !== 'number') return String(v);
  return Math.abs(v) >= 1e5 || (Math.abs(v) < 1e-3 && v !== 0) ? v.toExponential(digits || 3) : v.toPrecision(digits || 4);
}
function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (k === 'class') e.className = v; else if (k.startsWith('data-')) e.setAttribute(k, v); else e[k] = v;
  }
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

// ---- job list -----------------------------------------------------------------------------------
// One request at a time: a call while one is under way shares it (no pile-up of slow polls).
// (A new token starts a request of its own.)
let jobsInFlight = null;
function refreshJobs() {
  if (!jobsInFlight || jobsInFlight.token !== token()) {
    const p = loadJobs().finally(() => { if (jobsInFlight === p) jobsInFlight = null; });
    p.token = token();
    jobsInFlight = p;
  }
  return jobsInFlight;
}
async function loadJobs() {
  const message = document.getElementById('jobs-message');
  try {
    const list = await api('GET', '/api/v1/jobs?limit=50');
    const body = document.querySelector('#jobs-table tbody');
    body.replaceChildren(...list.jobs.map((j) => {
      const prog = (j.progress && j.progress.designs || []).map((d) => d.name + ' ' + d.evaluations + '/' + d.budget).join(', ');
      const tr = el('tr', { 'data-id': j.id, class: j.id === state.job ? 'selected' : '' },
        el('td', {}, el('code', {}, j.id)), el('td', {}, j.command), el('td', {}, j.problem_name),
        el('td', { class: 'status status-' + j.status }, j.status), el('td', {}, (j.created_at || '').replace('T', ' ').slice(0, 19)),
        el('td', {}, prog));
      tr.addEventListener('click', () => openJob(j.id));
      return tr;
    }));
    message.textContent = '';
  } catch (e) {
    // A 401 is said once, in #auth-message; the table is emptied (it may belong to another token).
    if (e.status === 401) document.querySelector('#jobs-table tbody').replaceChildren();
    message.textContent = e.status === 401 ? '' : 'job list: ' + e.message;
  }
}
// Polls the job list every 3 s, one request at a time; stops while the server wants a token.
let jobsTimer = null;
async function pollJobs() {
  clearTimeout(jobsTimer);
  jobsTimer = null;
  await refreshJobs();
  if (!auth.blocked && jobsTimer === null) jobsTimer = setTimeout(pollJobs, 3000);
}

// ---- submit -------------------------------------------------------------------------------------
async function problemText() {
  const shipped = document.getElementById('shipped').value;
  if (shipped) {
    const r = await fetch('/problems/' + shipped + '.json');
    if (!r.ok) throw new Error('shipped problem ' + shipped + ': ' + r.status);
    return { text: await r.text(), name: 'problems/' + shipped + '.json' };
  }
  const f = document.getElementById('problem-file').files[0];
  if (!f) throw new Error('choose a shipped problem or a file');
  return { text: await f.text(), name: f.name };
}
async function submit(ev) {
  ev.preventDefault();
  const msg = document.getElementById('submit-message');
  msg.textContent = '';
  try {
    const p = await problemText();
    const body = { problem: p.text, problem_file: p.name, command: document.getElementById('command').value };
    const designs = document.getElementById('designs').value.split(',').map((s) => s.trim()).filter((s) => s);
    if (designs.length) body.designs = designs;
    const r = await api('POST', '/api/v1/jobs', body);
    await refreshJobs();
    openJob(r.id);
  } catch (e) {
    msg.textContent = e.message;
  }
}

// ---- one job ------------------------------------------------------------------------------------
function convergenceChart() {
  if (state.chart) state.chart.destroy();
  state.series = {};
  state.chart = new Chart(document.getElementById('convergence-chart'), {
    type: 'line', data: { datasets: [] },
    options: { animation: false, parsing: false, responsive: true, maintainAspectRatio: false,
      scales: { x: { type: 'linear', title: { display: true, text: 'evaluations' } },
                y: { type: 'logarithmic', title: { display: true, text: 'best objective' } } } } });
}
const palette = ['#1d5fbf', '#b3261e', '#1b7f3b', '#7a5a00', '#6a1b9a', '#00838f', '#ef6c00'];
function addPoint(design, x, y) {
  if (!(y > 0)) return;
  let s = state.series[design];
  if (!s) {
    s = { label: design, data: [], borderColor: palette[Object.keys(state.series).length % palette.length], pointRadius: 0, borderWidth: 2 };
    state.series[design] = s;
    state.chart.data.datasets.push(s);
  }
  s.data.push({ x, y });
}

async function openJob(id) {
  state.job = id;
  state.cursor = 0;
  state.result = null;
  history.replaceState(null, '', '?job=' + encodeURIComponent(id));
  document.getElementById('job-panel').hidden = false;
  document.getElementById('result-panel').hidden = true;
  document.getElementById('job-id').textContent = id;
  document.getElementById('job-error').textContent = '';
  document.querySelectorAll('#jobs-table tbody tr').forEach((tr) => tr.classList.toggle('selected', tr.dataset.id === id));
  convergenceChart();
  const ticket = Symbol(id);
  state.following = ticket;
  state.stalled = false;
  followEvents(id, ticket);
}

function showStatus(status, error) {
  const s = document.getElementById('job-status');
  s.textContent = status;
  s.className = 'status status-' + status;
  document.getElementById('cancel-button').hidden = !(status === 'queued' || status === 'running');
  document.getElementById('job-error').textContent = error || '';
}

// Follows a job's events (long polls) until it is finished; a 401 stops it (state.stalled: the
// token's change reopens the job), other errors are retried with a growing delay (2 s to 30 s).
async function followEvents(id, ticket) {
  let delay = 2000;
  while (state.following === ticket) {
    let ev;
    try {
      ev = await api('GET', '/api/v1/jobs/' + id + '/events?after=' + state.cursor + '&wait_s=10');
    } catch (e) {
      if (state.following !== ticket) return;
      if (e.status === 401) {
        state.stalled = true;
        document.getElementById('job-error').textContent = '';
        return;
      }
      document.getElementById('job-error').textContent = e.message + ' (trying again in ' + delay / 1000 + ' s)';
      await new Promise((r) => setTimeout(r, delay));
      delay = Math.min(2 * delay, 30000);
      continue;
    }
    delay = 2000;
    if (state.following !== ticket) return;
    for (const e of ev.events) {
      state.cursor = e.sequence;
      if ((e.kind === 'tuner_progress' || e.kind === 'design_finished') && e.evaluations > 0)
        addPoint(e.design, e.evaluations, e.best_objective);
    }
    if (ev.events.length) state.chart.update();
    showStatus(ev.status);
    if (['succeeded', 'failed', 'cancelled'].includes(ev.status) && ev.events.length === 0) {
      try {
        const job = await api('GET', '/api/v1/jobs/' + id);
        if (state.following !== ticket) return;
        showStatus(job.status, job.error);
        refreshJobs();
        if (job.result_url) await showResult(job);
      } catch (e) {
        if (state.following !== ticket) return;
        if (e.status === 401) state.stalled = true;
        else document.getElementById('job-error').textContent = 'result: ' + e.message;
      }
      return;
    }
  }
}

function requirementsCell(d) {
  if (!d.requirements) return el('td', {}, '–');
  const cs = d.requirements.constraints || [];
  const td = el('td', { class: d.requirements.feasible ? 'met' : 'unmet' }, d.requirements.feasible ? 'all met' : 'not met');
  for (const c of cs) td.append(el('div', { class: c.holds ? 'met' : 'unmet' }, (c.holds ? '✓ ' : '✗ ') + c.metric + ' ' + fmt(c.value) + (c.max !== undefined ? ' ≤ ' + fmt(c.max) : '') + (c.min !== undefined ? ' ≥ ' + fmt(c.min) : '')));
  return td;
}

async function showResult(job) {
  const doc = await api('GET', job.result_url);
  state.result = doc;
  document.getElementById('result-panel').hidden = false;
  const body = document.querySelector('#designs-table tbody');
  body.replaceChildren();
  const designs = doc.designs || [];
  for (const d of designs) {
    const scen = Object.entries(d.scenarios || {});
    const rows = Math.max(1, scen.length);
    scen.forEach(([name, s], i) => {
      const outs = Object.values(s.outputs || {});
      const first = outs[0] || {};
      const tr = el('tr', { 'data-design': d.name, 'data-scenario': name });
      if (i === 0) {
        const objective = d.requirements ? d.requirements.objective : null;
        tr.append(el('td', { rowSpan: rows, class: 'design-name' }, d.name), el('td', { rowSpan: rows }, d.method),
          el('td', { rowSpan: rows }, el('code', {}, JSON.stringify((d.K || []).map((r) => r.map((v) => Number(fmt(v, 4))))))),
          el('td', { rowSpan: rows, class: 'objective' }, fmt(objective, 6)));
        const rq = requirementsCell(d);
        rq.rowSpan = rows;
        tr.append(rq);
      }
      tr.append(el('td', {}, name), el('td', {}, fmt(first.settling_time_s)),
        el('td', {}, fmt(first.overshoot_percent) + ' / ' + fmt(first.rebound_percent)),
        el('td', {}, fmt(s.peak_control_N)),
        el('td', {}, fmt(s.comfort_aw) + (s.seat_comfort_aw !== undefined ? ' (seat ' + fmt(s.seat_comfort_aw) + ')' : '')));
      body.append(tr);
    });
  }
  // Responses: the CSV trajectories of each design on the chosen scenario.
  const arts = await api('GET', '/api/v1/jobs/' + job.id + '/artifacts');
  const csvs = arts.artifacts.filter((a) => a.path.startsWith('csv/') && a.path.endsWith('.csv'));
  const scenarios = [...new Set(csvs.map((a) => a.path.slice(4, -4).split('__')[1]).filter((s) => s))];
  const sel = document.getElementById('scenario-select');
  sel.replaceChildren(...scenarios.map((s) => el('option', { value: s }, s)));
  sel.onchange = () => plotResponses(job.id, csvs, sel.value);
  document.getElementById('signal-select').onchange = () => plotResponses(job.id, csvs, sel.value);
  if (scenarios.length) plotResponses(job.id, csvs, scenarios.includes('road_step') ? 'road_step' : scenarios[0]);
  if (scenarios.includes('road_step')) sel.value = 'road_step';
  document.getElementById('downloads').replaceChildren(...arts.artifacts.map(downloadItem));
  document.getElementById('downloads-message').textContent = '';
  const ex = document.getElementById('export-design');
  ex.replaceChildren(...designs.filter((d) => d.K && !d.error).map((d) => el('option', { value: d.name }, d.name)));
}

// Downloads: a plain link cannot send the Authorization header, so a click fetches the artifact
// with it and saves the bytes through a Blob URL under the artifact's file name.
function downloadItem(a) {
  const name = a.path.split('/').pop();
  const link = el('a', { href: a.url, download: name, class: 'download', 'data-path': a.path }, a.path);
  link.addEventListener('click', (ev) => { ev.preventDefault(); download(a.url, name); });
  return el('li', {}, link, ' (' + a.size + ' bytes)');
}
async function download(url, name) {
  const message = document.getElementById('downloads-message');
  message.textContent = '';
  try {
    const blob = await (await send('GET', url)).blob();
    const href = URL.createObjectURL(blob);
    const save = el('a', { href, download: name });
    document.body.append(save);
    save.click();
    save.remove();
    setTimeout(() => URL.revokeObjectURL(href), 60000);
  } catch (e) {
    message.textContent = name + ': ' + e.message;
  }
}

function parseCsv(text) {
  const lines = text.trim().split('\n');
  const head = lines[0].split(',');
  const cols = head.map(() => []);
  for (let i = 1; i < lines.length; i++) {
    const v = lines[i].split(',');
    for (let c = 0; c < head.length; c++) cols[c].push(Number(v[c]));
  }
  return { head, cols };
}

async function plotResponses(id, csvs, scenario) {
  const files = csvs.filter((a) => a.path.endsWith('__' + scenario + '.csv'));
  const data = [];
  for (const f of files) data.push({ design: f.path.slice(4).split('__')[0], csv: parseCsv(await api('GET', f.url)) });
  if (!data.length) return;
  const signals = data[0].csv.head.slice(1);
  const ss = document.getElementById('signal-select');
  if (![...ss.options].map((o) => o.value).join() || ![...ss.options].some((o) => o.value === ss.value) || ss.dataset.scenario !== scenario) {
    const keep = ss.value;
    ss.replaceChildren(...signals.map((s) => el('option', { value: s }, s)));
    ss.value = signals.includes(keep) ? keep : signals[Math.min(1, signals.length - 1)];
    ss.dataset.scenario = scenario;
  }
  const signal = ss.value;
  const datasets = data.map((d, i) => {
    const c = d.csv.head.indexOf(signal);
    const t = d.csv.cols[0], y = d.csv.cols[c];
    const step = Math.max(1, Math.floor(t.length / 1500));
    const pts = [];
    for (let k = 0; k < t.length; k += step) pts.push({ x: t[k], y: y[k] });
    return { label: d.design, data: pts, borderColor: palette[i % palette.length], pointRadius: 0, borderWidth: 1.5 };
  });
  if (state.responseChart) state.responseChart.destroy();
  state.responseChart = new Chart(document.getElementById('response-chart'), {
    type: 'line', data: { datasets },
    options: { animation: false, parsing: false, responsive: true, maintainAspectRatio: false,
      scales: { x: { type: 'linear', title: { display: true, text: 't [s]' } }, y: { title: { display: true, text: signal } } } } });
}

async function exportFirmware(ev) {
  ev.preventDefault();
  const msg = document.getElementById('export-message');
  msg.textContent = '';
  try {
    // The server takes the job's problem and the design's gain from its result (from_job).
    const name = document.getElementById('export-design').value;
    const r = await api('POST', '/api/v1/jobs', { command: 'export', from_job: state.job,
      options: { design: name, sample_time_s: Number(document.getElementById('export-ts').value) } });
    await refreshJobs();
    openJob(r.id);
  } catch (e) {
    msg.textContent = e.message;
  }
}

document.getElementById('submit-form').addEventListener('submit', submit);
document.getElementById('export-form').addEventListener('submit', exportFirmware);
document.getElementById('cancel-button').addEventListener('click', async () => {
  try { await api('POST', '/api/v1/jobs/' + state.job + '/cancel'); } catch (e) { document.getElementById('job-error').textContent = e.message; }
});
const tokenInput = document.getElementById('token');
tokenInput.value = token();
tokenInput.addEventListener('change', () => {
  localStorage.setItem('gaintune-token', tokenInput.value.trim());
  authPassed();  // until the server says otherwise
  pollJobs();
  if (state.job && state.stalled) openJob(state.job);
});
pollJobs();
const params = new URLSearchParams(location.search);
if (params.get('job')) openJob(params.get('job'));
