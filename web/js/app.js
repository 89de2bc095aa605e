// app.js: the dashboard's router (hash routes, so the server only serves files):
//   #/jobs[?process=&status=&tag=&page=]   job list        #/jobs/{id}   one job
//   #/submit/{process}[?from=job]          submission form #/settings    API URL and token
//   #/compare?jobs=a,b                     jobs overlaid   #/sets        parameter sets

import * as api from './api.js';
import { el, add, clear, errorBox } from './dom.js';
import { renderJobs } from './jobs.js';
import { renderJob } from './job.js';
import { renderSubmit, runPaperStudy } from './form.js';
import { renderCompare } from './compare.js';
import { renderSets } from './sets.js';

const main = document.getElementById('main');
let cleanup = null;
let processes = null;

function nav(hash) {
  if (location.hash === hash) route(); else location.hash = hash;
}

async function loadProcesses() {
  if (processes) return processes;
  try {
    const d = await api.get('/processes');
    processes = d.processes || d || [];
  } catch (e) {
    processes = null;
    throw e;
  }
  return processes;
}

function renderSettings(root) {
  clear(root);
  const base = el('input', { id: 'api-base', size: 40, value: api.apiBase(), placeholder: location.origin });
  const tok = el('input', { id: 'api-token', type: 'password', size: 40, value: api.token(), autocomplete: 'off' });
  const msg = el('p', { class: 'muted', id: 'settings-msg' });
  add(root, el('h1', { text: 'Settings' }),
    el('form', { id: 'settings-form', onsubmit: (ev) => {
      ev.preventDefault();
      api.setApiBase(base.value);
      api.setToken(tok.value);
      processes = null;
      msg.textContent = `Saved. API: ${api.apiBase() || location.origin}; token ${api.token() ? 'set for this tab' : 'not set'}.`;
      drawStatus();
    } },
    el('div', { class: 'field' }, el('label', { for: 'api-base' }, 'API base URL'), base,
      el('div', { class: 'help', text: 'Empty: the server this page came from. Another origin needs hsusimd --cors-origin for this page\'s origin.' })),
    el('div', { class: 'field' }, el('label', { for: 'api-token' }, 'Bearer token'), tok,
      el('div', { class: 'help', text: 'Kept in this tab\'s session storage only; closing the tab forgets it.' })),
    el('div', { class: 'row' }, el('button', { type: 'submit', class: 'primary' }, 'Save'),
      el('button', { type: 'button', onclick: () => { api.setToken(''); tok.value = ''; msg.textContent = 'Token forgotten.'; drawStatus(); } }, 'Forget token'))),
    msg);
}

async function drawStatus() {
  const s = document.getElementById('server-status');
  if (!s) return;
  s.textContent = `${api.apiBase() || 'this server'}${api.token() ? ' · token set' : ''}`;
  try {
    const r = await fetch(api.url('/readyz'));
    s.className = r.ok ? 'ok' : 'bad';
    s.title = r.ok ? 'ready' : `readyz: HTTP ${r.status}`;
  } catch (e) {
    s.className = 'bad';
    s.title = String(e);
  }
}

async function route() {
  if (cleanup) { try { cleanup(); } catch (e) { /* page already gone */ } cleanup = null; }
  const root = el('div', { class: 'page' });
  add(clear(main), root);
  const hash = location.hash.replace(/^#/, '') || '/jobs';
  const [path, query] = hash.split('?');
  const params = new URLSearchParams(query || '');
  const parts = path.split('/').filter(Boolean).map(decodeURIComponent);
  document.querySelectorAll('nav a[data-route]').forEach((a) => a.classList.toggle('active', a.dataset.route === parts[0]));
  try {
    if (parts[0] === 'jobs' && parts[1]) {
      document.title = `hsusim · job ${parts[1].slice(0, 8)}`;
      cleanup = await renderJob(root, parts[1], nav);
    } else if (parts[0] === 'submit') {
      const procs = await loadProcesses();
      const id = parts[1] || (procs[0] && procs[0].id) || 'hsu-sine';
      document.title = `hsusim · submit ${id}`;
      await renderSubmit(root, id, nav, procs, params);
    } else if (parts[0] === 'sets') {
      document.title = 'hsusim · parameter sets';
      await renderSets(root, parts[1], nav);
    } else if (parts[0] === 'compare') {
      document.title = 'hsusim · compare';
      cleanup = await renderCompare(root, params, nav);
    } else if (parts[0] === 'settings') {
      document.title = 'hsusim · settings';
      renderSettings(root);
    } else {
      document.title = 'hsusim · jobs';
      let procs = [];
      try { procs = await loadProcesses(); } catch (e) { add(root, errorBox(e)); }
      cleanup = await renderJobs(root, params, nav, procs);
    }
  } catch (e) {
    add(root, errorBox(e));
  }
}

document.getElementById('paper-study').addEventListener('click', async (ev) => {
  ev.target.disabled = true;
  try { await runPaperStudy(nav); } catch (e) { main.prepend(errorBox(e)); } finally { ev.target.disabled = false; }
});
window.addEventListener('hashchange', route);
drawStatus();
route();
