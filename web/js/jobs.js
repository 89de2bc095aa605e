// jobs.js: the job list: newest first, live status and progress, filters by process, status
// and tag (the server's query parameters), paging by the `next` link the server returns.

import * as api from './api.js';
import { el, add, clear, fmtTime, statusBadge, progressBar, errorBox } from './dom.js';

const STATUSES = ['accepted', 'running', 'successful', 'failed', 'dismissed'];

// Jobs picked for the compare view: id -> process (kept across the list's refreshes and pages).
const PICKED = new Map();

export async function renderJobs(root, params, nav, processes) {
  clear(root);
  const limit = Number(params.get('limit')) || 20;
  const filters = { process: params.get('process') || '', status: params.get('status') || '', tag: params.get('tag') || '' };
  // The page being shown: the first page from the filters, or a `next` href from the server.
  const pageHref = params.get('page') || '';
  const history = (params.get('prev') || '').split('|').filter(Boolean);

  const procSel = el('select', { name: 'process', id: 'filter-process' }, el('option', { value: '', text: 'any process' }),
    (processes || []).map((p) => el('option', { value: p.id, text: p.id })));
  const statSel = el('select', { name: 'status', id: 'filter-status' }, el('option', { value: '', text: 'any status' }),
    STATUSES.map((s) => el('option', { value: s, text: s })));
  const tagIn = el('input', { name: 'tag', id: 'filter-tag', placeholder: 'tag', size: 12 });
  procSel.value = filters.process; statSel.value = filters.status; tagIn.value = filters.tag;
  const apply = (ev) => {
    if (ev) ev.preventDefault();
    const q = new URLSearchParams();
    if (procSel.value) q.set('process', procSel.value);
    if (statSel.value) q.set('status', statSel.value);
    if (tagIn.value.trim()) q.set('tag', tagIn.value.trim());
    nav(`#/jobs?${q}`);
  };
  procSel.addEventListener('change', apply);
  statSel.addEventListener('change', apply);
  const form = el('form', { class: 'filters row', onsubmit: apply }, el('label', {}, 'Process ', procSel),
    el('label', {}, 'Status ', statSel), el('label', {}, 'Tag ', tagIn), el('button', { type: 'submit' }, 'Filter'));

  const tbody = el('tbody');
  const table = el('table', { class: 'grid jobs', dataset: { table: 'jobs' } },
    el('thead', {}, el('tr', {}, el('th', { scope: 'col', text: 'pick' }), ['job', 'process', 'status', 'progress', 'created', 'tags', 'message'].map((h) => el('th', { scope: 'col', text: h })))),
    tbody);
  const cmpBtn = el('button', { type: 'button', id: 'compare-picked', class: 'primary' });
  const cmpMsg = el('span', { class: 'muted', id: 'compare-msg', 'aria-live': 'polite' });
  const drawPicked = () => {
    const procs = [...new Set(PICKED.values())];
    cmpBtn.textContent = `Compare ${PICKED.size} picked`;
    cmpBtn.disabled = PICKED.size < 2 || procs.length !== 1;
    cmpMsg.textContent = PICKED.size < 2 ? 'pick two or more finished jobs of one process to overlay them'
      : procs.length !== 1 ? `the picked jobs are of ${procs.length} processes (${procs.join(', ')}): pick one process` : '';
  };
  cmpBtn.addEventListener('click', () => nav(`#/compare?jobs=${[...PICKED.keys()].map(encodeURIComponent).join(',')}`));
  const clearBtn = el('button', { type: 'button', id: 'compare-clear', onclick: () => { PICKED.clear(); tbody.querySelectorAll('input[type=checkbox]').forEach((c) => { c.checked = false; }); drawPicked(); } }, 'Clear picks');
  drawPicked();
  const pager = el('div', { class: 'row pager' });
  const info = el('p', { class: 'muted', id: 'jobs-info' });
  add(root, el('h1', { text: 'Jobs' }), form, el('div', { class: 'row' }, cmpBtn, clearBtn, cmpMsg),
    el('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': 'jobs' }, table), pager, info);

  let timer = null;
  let alive = true;
  const firstPage = () => {
    const q = new URLSearchParams({ limit: String(limit) });
    for (const [k, v] of Object.entries(filters)) if (v) q.set(k, v);
    return `/jobs?${q}`;
  };
  const load = async () => {
    if (!alive || !root.isConnected) return;
    let doc;
    try { doc = await api.get(pageHref || firstPage()); } catch (e) { add(clear(info), errorBox(e)); return; }
    const jobs = doc.jobs || [];
    clear(tbody);
    for (const j of jobs) {
      const href = `#/jobs/${encodeURIComponent(j.jobID)}`;
      const pick = el('input', { type: 'checkbox', class: 'pick', 'aria-label': `pick job ${j.jobID.slice(0, 8)} (${j.processID}) for comparison`, disabled: j.status !== 'successful' });
      pick.checked = PICKED.has(j.jobID);
      pick.addEventListener('change', () => { if (pick.checked) PICKED.set(j.jobID, j.processID); else PICKED.delete(j.jobID); drawPicked(); });
      tbody.append(el('tr', { dataset: { job: j.jobID, status: j.status } },
        el('td', {}, pick),
        el('td', {}, el('a', { href }, el('code', { text: j.jobID.slice(0, 13) }))),
        el('td', { text: j.processID }),
        el('td', {}, statusBadge(j.status)),
        el('td', {}, progressBar(j.progress, j.status)),
        el('td', { text: fmtTime(j.created) }),
        el('td', { text: (j.tags || []).join(', ') }),
        el('td', { class: 'muted', text: j.message || '' })));
    }
    if (!jobs.length) tbody.append(el('tr', {}, el('td', { colspan: 8, class: 'muted', text: 'No jobs match.' })));
    const next = (doc.links || []).find((l) => l.rel === 'next');
    clear(pager);
    if (history.length || pageHref) {
      const prev = history.slice(0, -1);
      const back = history[history.length - 1];
      const q = new URLSearchParams(params);
      if (back && back !== '-') q.set('page', back); else q.delete('page');
      if (prev.length) q.set('prev', prev.join('|')); else q.delete('prev');
      add(pager, el('a', { class: 'button', href: `#/jobs?${q}`, id: 'page-prev' }, '← newer'));
    }
    if (next) {
      const q = new URLSearchParams(params);
      q.set('page', next.href);
      q.set('prev', [...history, pageHref || '-'].join('|'));
      add(pager, el('a', { class: 'button', href: `#/jobs?${q}`, id: 'page-next' }, 'older →'));
    }
    info.textContent = `${jobs.length} jobs on this page${doc.numberMatched !== undefined ? ` of ${doc.numberMatched}` : ''}; refreshed ${new Date().toLocaleTimeString()}`;
    // Live: fast while something runs, slow otherwise.
    const busy = jobs.some((j) => j.status === 'accepted' || j.status === 'running');
    timer = setTimeout(load, busy ? 1000 : 2000);
  };
  await load();
  return () => { alive = false; clearTimeout(timer); };
}
