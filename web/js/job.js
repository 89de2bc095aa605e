// job.js: one job's page: status with live progress, inputs, summary tables, the plots that
// fit its process, dismiss, download (JSON, CSV) and "run again".

import * as api from './api.js';
import { el, add, clear, fmt, fmtTime, unitOf, label, statusBadge, progressBar, download, errorBox } from './dom.js';
import { plotsFor } from './plots.js';

const FINAL = new Set(['successful', 'failed', 'dismissed']);

// A two-column table of name, value (unit); data-field/data-value keep the exact numbers.
function kvTable(name, obj) {
  const rows = Object.entries(obj || {}).filter(([, v]) => typeof v !== 'object' || v === null);
  return el('table', { class: 'kv', dataset: { table: name } },
    el('tbody', {}, rows.map(([k, v]) => el('tr', {},
      el('th', { text: label(k) }),
      el('td', { class: 'num', dataset: { field: k, value: typeof v === 'number' ? String(v) : '' }, text: fmt(v) }),
      el('td', { class: 'unit', text: unitOf(k) })))));
}

// A table with one row per item and the given columns ([key, getter]).
function gridTable(name, items, columns) {
  return el('div', { class: 'table-wrap' }, el('table', { class: 'grid', dataset: { table: name } },
    el('thead', {}, el('tr', {}, columns.map(([k]) => {
      const u = unitOf(k);
      return el('th', { text: `${label(k)}${u ? ` [${u}]` : ''}` });
    }))),
    el('tbody', {}, items.map((it, i) => el('tr', { dataset: { row: String(i) } }, columns.map(([k, get]) => {
      const v = get(it);
      return el('td', { class: typeof v === 'number' ? 'num' : '', dataset: { field: k, value: typeof v === 'number' ? String(v) : '' }, text: fmt(v) });
    }))))));
}

// Stores a fitted unit as a parameter set (POST /parameter-sets, kind hsu_unit).
function saveUnitButton(unit) {
  const name = el('input', { id: 'set-name', value: `calibrated ${new Date().toISOString().slice(0, 16)}`, size: 28 });
  const msg = el('span', { class: 'muted', id: 'set-msg' });
  const btn = el('button', { type: 'button', id: 'save-unit', onclick: async () => {
    btn.disabled = true;
    try {
      const d = await api.postJson('/parameter-sets', { kind: 'hsu_unit', name: name.value, values: unit });
      msg.textContent = `Stored as parameter set ${d.id}: use {"parameter_set": "${d.id}"} as a unit.`;
    } catch (e) { msg.replaceChildren(errorBox(e)); } finally { btn.disabled = false; }
  } }, 'Store the fitted unit as a parameter set');
  return [el('label', {}, 'Name ', name), btn, msg];
}

// MODEL 1.7: a chamber pressure below zero means the pure-oil equations have left physics.
function pressureWarning(n) {
  return el('p', { class: 'error', id: 'pressure-warning', text: `${n === 1 ? 'The minimum chamber pressure is' : `In ${n} runs the minimum chamber pressure is`} below zero: the pure-oil model has left physics there (MODEL 1.7; entrained_air > 0 models cavitation, MODEL 1.2b).` });
}

function section(title, ...children) {
  return el('section', { class: 'panel' }, el('h2', { text: title }), ...children);
}

export function resultTables(processId, result) {
  const out = [];
  switch (processId) {
    case 'hsu-sine':
      if (result.summary && result.summary.min_pressure < 0) out.push(pressureWarning(1));
      out.push(section('Summary', kvTable('summary', result.summary)));
      if (result.solver) out.push(section('Solver', kvTable('solver', result.solver)));
      break;
    case 'hsu-sweep': {
      const cases = result.cases || [];
      const keys = [];
      for (const c of cases) for (const k of Object.keys(c.summary || {})) if (!keys.includes(k)) keys.push(k);
      out.push(section(`Summary of the ${cases.length} runs`, gridTable('sweep-summary', cases, [
        ['amplitude', (c) => c.amplitude], ['frequency', (c) => c.frequency],
        ...keys.map((k) => [k, (c) => (c.summary ? c.summary[k] : (c.error ? 'error' : null))]),
      ])));
      const neg = cases.filter((c) => c.summary && c.summary.min_pressure < 0).length;
      if (neg) out.unshift(pressureWarning(neg));
      const failed = cases.filter((c) => c.error);
      if (failed.length) out.push(section('Runs that failed', el('ul', {}, failed.map((c) =>
        el('li', { text: `A ${fmt(c.amplitude)} m, f ${fmt(c.frequency)} Hz: ${(c.error && (c.error.detail || c.error.title || c.error.error)) || JSON.stringify(c.error)}` })))));
      break;
    }
    case 'hsu-fit': {
      const a = result.coefficients || [];
      out.push(section('Fit', kvTable('fit', { r2: result.r2, rms_residual: result.rms_residual }),
        gridTable('coefficients', a.map((v, k) => ({ k, v })), [['power', (r) => `z^${r.k}`], ['coefficient', (r) => r.v]]),
        result.paper_form ? el('div', {}, el('h3', { text: 'Paper form F = c1 d⁴ − c2 d³ + c3 d² − c4 d + c5' }), kvTable('paper-form', result.paper_form)) : null));
      break;
    }
    case 'ride':
      out.push(section('Summary', kvTable('summary', result.summary)));
      if (Array.isArray(result.stations)) {
        const keys = Object.keys(result.stations[0] || {});
        out.push(section('Stations', gridTable('stations', result.stations.map((s, i) => ({ ...s, station: i + 1 })),
          [['station', (s) => s.station], ...keys.map((k) => [k, (s) => s[k]])])));
      }
      break;
    case 'ride-compare': {
      const res = result.results || [];
      const keys = Object.keys((res[0] && res[0].summary) || {});
      out.push(section('Side by side', gridTable('compare', keys.map((k) => ({ k })),
        [['metric', (r) => label(r.k)], ...res.map((v) => [v.name, (r) => v.summary[r.k]])])));
      break;
    }
    case 'ride-frequency-response': {
      const f = result.frequencies || [];
      const keys = ['body_bounce', 'pitch', 'body_acceleration', 'pitch_acceleration'].filter((k) => Array.isArray(result[k]));
      out.push(section('Amplitude ratios per unit road amplitude', gridTable('frequency-response', f.map((v, i) => ({ v, i })),
        [['frequency', (r) => r.v], ...keys.map((k) => [k, (r) => result[k][r.i]]),
          ...(result.exact ? keys.filter((k) => Array.isArray(result.exact[k])).map((k) => [`${k}_exact`, (r) => result.exact[k][r.i]]) : [])])));
      break;
    }
    case 'ride-modes':
      out.push(section('Modes', gridTable('modes', (result.modes || []).map((m, i) => ({ ...m, n: i + 1 })), [
        ['mode', (m) => m.n], ['frequency', (m) => m.frequency], ['damped_frequency', (m) => m.damped_frequency],
        ['damping_ratio', (m) => m.damping_ratio], ['repeated', (m) => !!m.repeated],
        ['shape', (m) => (Array.isArray(m.shape) ? m.shape.map(fmt).join(', ') : '')],
      ])));
      break;
    case 'hsu-validate':
      out.push(section('Metrics', kvTable('metrics', result.metrics)));
      if (Array.isArray(result.cycles) && result.cycles.length) {
        const keys = Object.keys(result.cycles[0]);
        out.push(section('Per cycle', gridTable('cycles', result.cycles, keys.map((k) => [k, (c) => c[k]]))));
      }
      break;
    case 'hsu-calibrate': {
      const p = result.parameters || {};
      const se = result.standard_errors || {}, st = result.start || {}, bd = result.bounds || {}, ab = result.at_bound || {};
      const names = result.parameter_order || Object.keys(p);
      out.push(section(`Fitted parameters (${result.iterations ?? '?'} iterations${result.converged === false ? ', NOT converged' : ''}${result.termination ? `: ${result.termination}` : ''})`,
        gridTable('parameters', names.map((k) => ({ k })), [
          ['parameter', (r) => r.k], ['start', (r) => st[r.k]], ['value', (r) => p[r.k]], ['standard_error', (r) => se[r.k]],
          ['lower', (r) => (bd[r.k] || [])[0]], ['upper', (r) => (bd[r.k] || [])[1]], ['at_bound', (r) => !!ab[r.k]],
        ]),
        result.unit ? el('div', { class: 'row' }, saveUnitButton(result.unit)) : null));
      const b = result.before || {}, a = result.after || {};
      out.push(section('Before and after', gridTable('before-after', Object.keys(a).map((k) => ({ k })), [
        ['metric', (r) => label(r.k)], ['before', (r) => b[r.k]], ['after', (r) => a[r.k]]])));
      break;
    }
    default:
      break;
  }
  if (!out.length) out.push(section('Result', el('pre', { class: 'json', text: JSON.stringify(result, null, 2).slice(0, 20000) })));
  return out;
}

// The job's inputs: from the status document or a link the server gives ({inputs, resolved:
// true}); else what this tab submitted, if it did ({inputs, resolved: false}); else null.
async function loadInputs(status) {
  if (status.inputs) return { inputs: status.inputs, resolved: true };
  const link = (status.links || []).find((l) => /inputs/.test(l.rel || '') || /\/inputs$/.test(l.href || ''));
  if (link) {
    try {
      const d = await api.get(link.href);
      return { inputs: d && d.inputs ? d.inputs : d, resolved: true };
    } catch (e) { /* fall through */ }
  }
  const mine = api.submittedInputs(status.jobID);
  return mine ? { inputs: mine, resolved: false } : null;
}

function inputsView(got) {
  if (!got) return el('p', { class: 'muted', text: 'The server does not publish this job\'s inputs, and this tab did not submit it.' });
  return el('div', {},
    got.resolved ? null : el('p', { class: 'muted', text: 'As submitted from this tab (the server does not publish the resolved inputs; empty fields took their defaults).' }),
    el('pre', { class: 'json', dataset: { inputs: got.resolved ? 'resolved' : 'submitted' }, text: JSON.stringify(got.inputs, null, 2) }));
}

export async function renderJob(root, jobId, nav) {
  clear(root);
  const head = el('div', { class: 'job-head' });
  const body = el('div');
  add(root, el('p', {}, el('a', { href: '#/jobs', text: '← all jobs' })), head, body);
  let status;
  let stopped = false;
  let plotted = false;
  let armed = false;
  const charts = [];
  const view = { colourBy: 'amplitude' };

  const drawHead = () => {
    clear(head);
    // Two clicks (no modal dialog); the armed state outlives the redraws of a running job.
    const dismiss = el('button', { class: 'danger', id: 'dismiss', type: 'button' }, armed ? 'Click again to dismiss' : 'Dismiss');
    dismiss.addEventListener('click', async () => {
      if (!armed) {
        armed = true;
        dismiss.textContent = 'Click again to dismiss';
        setTimeout(() => { armed = false; if (dismiss.isConnected) dismiss.textContent = 'Dismiss'; }, 5000);
        return;
      }
      dismiss.disabled = true;
      try {
        status = await api.del(`/jobs/${encodeURIComponent(jobId)}`);
        stopped = true;
        drawHead();
        charts.splice(0).forEach((c) => c && c.destroy());
        add(clear(body), el('p', { class: 'muted', text: 'Dismissed: the job is cancelled or its result deleted.' }));
        root.dataset.final = status.status;
      } catch (e) { add(head, errorBox(e)); }
    });
    const done = status.status === 'successful';
    add(head, 
      el('h1', {}, `${status.processID} `, el('code', { text: jobId })),
      el('div', { class: 'row' }, statusBadge(status.status), progressBar(status.progress, status.status),
        el('span', { class: 'muted', id: 'progress-text', text: `${fmt(status.progress ?? 0)} %` })),
      el('dl', { class: 'times' },
        el('dt', { text: 'created' }), el('dd', { text: fmtTime(status.created) }),
        el('dt', { text: 'started' }), el('dd', { text: fmtTime(status.started) }),
        el('dt', { text: 'finished' }), el('dd', { text: fmtTime(status.finished) }),
        status.tags ? el('dt', { text: 'tags' }) : null, status.tags ? el('dd', { text: status.tags.join(', ') }) : null),
      status.message ? el('p', { class: status.status === 'failed' ? 'error' : 'muted', id: 'job-message', text: status.message }) : null,
      el('div', { class: 'row actions' },
        el('button', { type: 'button', id: 'download-json', disabled: !done, onclick: async () => {
          try { download(`${jobId}.json`, await api.getText(`/jobs/${encodeURIComponent(jobId)}/results`, 'application/json'), 'application/json'); } catch (e) { add(head, errorBox(e)); }
        } }, 'Download JSON'),
        el('button', { type: 'button', id: 'download-csv', disabled: !done, onclick: async () => {
          try { download(`${jobId}.csv`, await api.getText(`/jobs/${encodeURIComponent(jobId)}/results?format=csv`, 'text/csv'), 'text/csv'); } catch (e) { add(head, errorBox(e)); }
        } }, 'Download CSV'),
        status.status === 'dismissed' ? null : dismiss),
    );
  };

  const drawResult = async () => {
    plotted = true;
    const got = await loadInputs(status);
    const inputs = got ? got.inputs : null;
    let result;
    try {
      result = await api.get(`/jobs/${encodeURIComponent(jobId)}/results`);
    } catch (e) {
      add(body, errorBox(e));
      return;
    }
    const plots = el('section', { class: 'panel plots' }, el('h2', { text: 'Plots' }));
    if (status.processID === 'hsu-sweep') {
      const sel = el('select', { id: 'colour-by', 'aria-label': 'colour loops by' },
        el('option', { value: 'amplitude', text: 'amplitude' }), el('option', { value: 'frequency', text: 'frequency' }));
      sel.value = view.colourBy;
      sel.addEventListener('change', () => {
        view.colourBy = sel.value;
        charts.splice(0).forEach((c) => c && c.destroy());
        plotArea.replaceChildren();
        charts.push(...plotsFor(status.processID, plotArea, result, inputs, view));
      });
      add(plots, el('label', { class: 'inline' }, 'Colour loops by ', sel));
    }
    const plotArea = el('div', { class: 'chart-grid' });
    add(plots, plotArea);
    add(body, plots);
    charts.push(...plotsFor(status.processID, plotArea, result, inputs, view));
    add(body, ...resultTables(status.processID, result));
    if (status.processID === 'hsu-sine' && !result.series && inputs) {
      add(body, el('p', {}, el('button', { type: 'button', onclick: () => rerun({ ...inputs, series: true }) }, 'Run again with series')));
    }
    add(body, section('Inputs', inputsView(got),
      inputs ? el('button', { type: 'button', onclick: () => rerun(inputs) }, 'Run again with these inputs') : null));
  };

  const rerun = async (inputs) => {
    try {
      const st = await api.execute(status.processID, inputs, ['dashboard']);
      nav(`#/jobs/${encodeURIComponent(st.jobID)}`);
    } catch (e) { body.prepend(errorBox(e)); }
  };

  const drawFailure = async () => {
    plotted = true;
    try {
      const problem = await api.get(`/jobs/${encodeURIComponent(jobId)}/results`);
      add(body, section('Error', el('pre', { class: 'json', text: JSON.stringify(problem, null, 2) })));
    } catch (e) {
      if (e.problem) add(body, section('Error', el('pre', { class: 'json', text: JSON.stringify(e.problem, null, 2) })));
    }
    add(body, section('Inputs', inputsView(await loadInputs(status))));
  };

  const poll = async () => {
    if (stopped || !root.isConnected) return;
    try {
      status = await api.get(`/jobs/${encodeURIComponent(jobId)}`);
    } catch (e) {
      add(clear(head), errorBox(e));
      return;
    }
    drawHead();
    if (status.status === 'successful' && !plotted) await drawResult();
    else if (status.status === 'failed' && !plotted) await drawFailure();
    if (!FINAL.has(status.status)) setTimeout(poll, 500);
    else root.dataset.final = status.status;
  };
  await poll();
  return () => { stopped = true; charts.forEach((c) => c && c.destroy()); };
}
