// job.js: one job's page: status with live progress, inputs, summary tables, the plots that
// fit its process, dismiss, download (JSON, CSV) and "run again".

import * as api from './api.js';
import { el, add, clear, fmt, fmtTime, label, statusBadge, progressBar, download, errorBox } from './dom.js';
import { resultUnit, showUnit, schemaUnit } from './units.js';
import { plotsFor, highlightLoop } from './plots.js';
import { storeButton, KIND_OF_INPUT } from './sets.js';

const FINAL = new Set(['successful', 'failed', 'dismissed']);

// A two-column table of name, value, unit; data-field/data-value keep the exact numbers.
// unit(k) gives the unit of member k (from the result's `units`); one level of nested
// objects is shown as "parent member" rows (solver.accuracy).
function kvTable(name, obj, unit = () => '') {
  const rows = [];
  for (const [k, v] of Object.entries(obj || {})) {
    if (v && typeof v === 'object' && !Array.isArray(v)) {
      for (const [k2, v2] of Object.entries(v)) if (typeof v2 !== 'object' || v2 === null) rows.push([`${k}.${k2}`, v2, unit(k2)]);
    } else if (typeof v !== 'object' || v === null) rows.push([k, v, unit(k)]);
  }
  return el('table', { class: 'kv', dataset: { table: name } },
    el('tbody', {}, rows.map(([k, v, u]) => el('tr', {},
      el('th', { scope: 'row', text: label(k) }),
      el('td', { class: 'num', dataset: { field: k, value: typeof v === 'number' ? String(v) : '' }, text: fmt(v) }),
      el('td', { class: 'unit', text: showUnit(u) })))));
}

// A table with one row per item and the given columns ([key, getter, unit]); the unit goes
// into the header. The table scrolls in its own box (focusable, so keyboards can scroll it).
function gridTable(name, items, columns, caption) {
  return el('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': caption || label(name) }, el('table', { class: 'grid', dataset: { table: name } },
    el('thead', {}, el('tr', {}, columns.map(([k, , u]) => el('th', { scope: 'col', text: `${label(k)}${u ? ` [${showUnit(u)}]` : ''}` })))),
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

// What each validity warning means (MODEL 6.1), one sentence per code; the server's own
// message follows it.
const WARNING_TEXT = {
  cavitation: 'A chamber pressure fell below the vapour pressure: the oil would cavitate, and the pure-oil equations no longer describe the unit there.',
  pressure_over_rating: 'A chamber pressure exceeded the rated pressure of the unit (its seals and walls are not rated for it).',
  jet_velocity: 'The jet through an orifice or valve exceeded 0.3 of the speed of sound in the oil: the incompressible orifice law no longer holds.',
  gas_overcompression: 'The gas volume fell below 10 % of its charge volume: the polytropic gas law is far outside its range.',
  heating: 'The mean dissipated power would heat the oil by more than 1 K/s: a thermal model is needed for runs this long.',
  outside_fit_range: 'A station\'s fitted force polynomial was used outside the stroke range it was fitted over (it continues along its tangent there, MODEL 6.4).',
};

// The warnings of a result (or of its cases or vehicles), grouped by code: one sentence per
// code, where it happened and the worst value; each warning's own message in a fold.
function warningsSection(list, unit) {
  if (!list.length) return null;
  const codes = [...new Set(list.map(({ w }) => w.code || 'warning'))];
  return el('section', { class: 'panel warnings', id: 'warnings', role: 'status' }, el('h2', { text: `Warnings (${list.length})` }),
    el('ul', {}, codes.map((code) => {
      const these = list.filter(({ w }) => (w.code || 'warning') === code);
      const worst = these.reduce((m, x) => (typeof x.w.value === 'number' && typeof x.w.limit === 'number' &&
        (!m || Math.abs(x.w.value - x.w.limit) > Math.abs(m.w.value - m.w.limit)) ? x : m), null);
      const where = [...new Set(these.map((x) => x.where).filter(Boolean))];
      const u = showUnit(unit(these[0].w));
      return el('li', { dataset: { code } },
        el('strong', { text: `${code}` }), ` (${these.length}${where.length ? ` in ${where.length === 1 ? where[0] : `${where.length} runs or vehicles`}` : ''}): `,
        WARNING_TEXT[code] || '',
        worst ? ` Worst: ${fmt(worst.w.value)}${u ? ` ${u}` : ''} against the limit ${fmt(worst.w.limit)}${u ? ` ${u}` : ''}${worst.w.chamber ? `, ${worst.w.chamber} chamber` : ''}${worst.w.station !== undefined ? `, station ${worst.w.station}` : ''}${typeof worst.w.time === 'number' ? `, t = ${fmt(worst.w.time)} s` : ''}${worst.where ? ` (${worst.where})` : ''}.` : '',
        el('details', {}, el('summary', { text: 'each one' }), el('ul', {}, these.slice(0, 200).map(({ w, where: wh }) =>
          el('li', { class: 'muted', text: `${wh ? `${wh}: ` : ''}${w.message || JSON.stringify(w)}` })))));
    })));
}

// Units of a warning's value by code (MODEL 6.1): pressures in Pa, jet speed in m/s, heating in K/s.
const WARNING_UNIT = { cavitation: 'Pa', pressure_over_rating: 'Pa', jet_velocity: 'm/s', gas_overcompression: '', heating: 'K/s' };

// The solver member: counters, the tolerances used (rtol, atol_scale) and the accuracy check.
function solverSection(solver) {
  if (!solver || typeof solver !== 'object') return null;
  const acc = solver.accuracy;
  return section('Solver', acc ? el('p', { id: 'solver-accuracy', text: `Tolerances rtol ${fmt(solver.rtol)}, atol scale ${fmt(solver.atol_scale)}; accuracy check: the result changed by at most ${fmt(acc.max_relative_change)} (relative${acc.member ? `, in ${acc.member}` : ''}) when the tolerances were tightened.` })
    : (solver.rtol !== undefined ? el('p', { id: 'solver-accuracy', text: `Tolerances rtol ${fmt(solver.rtol)}, atol scale ${fmt(solver.atol_scale)} (no accuracy check: submit with "accuracy_check": true for one).` }) : null),
  kvTable('solver', solver));
}

// ctx: {inputUnits: {name: SI unit} from the process's input schemas}.
export function resultTables(processId, result, ctx = {}) {
  const out = [];
  const units = result.units || {};
  const inU = ctx.inputUnits || {};
  const U = (sec) => (k) => resultUnit(units, sec, k) || inU[k] || '';
  const warned = [];
  for (const w of result.warnings || []) warned.push({ w });
  for (const [i, c] of (result.cases || []).entries()) for (const w of c.warnings || []) warned.push({ w, where: `A ${fmt(c.amplitude)} m, f ${fmt(c.frequency)} Hz` });
  for (const r of result.results || []) for (const w of r.warnings || []) warned.push({ w, where: r.name });
  const ws = warningsSection(warned, (w) => resultUnit(units, 'warnings', w.code) || WARNING_UNIT[w.code] || '');
  if (ws) out.push(ws);
  switch (processId) {
    case 'hsu-sine':
      if (result.summary && result.summary.min_pressure < 0 && !warned.length) out.push(pressureWarning(1));
      out.push(section('Summary', kvTable('summary', result.summary, U('summary'))));
      break;
    case 'hsu-sweep': {
      const cases = result.cases || [];
      const keys = [];
      for (const c of cases) for (const k of Object.keys(c.summary || {})) if (!keys.includes(k)) keys.push(k);
      out.push(section(`Summary of the ${cases.length} runs`, gridTable('sweep-summary', cases, [
        ['amplitude', (c) => c.amplitude, inU.amplitude || inU.amplitudes], ['frequency', (c) => c.frequency, inU.frequency || inU.frequencies],
        ...keys.map((k) => [k, (c) => (c.summary ? c.summary[k] : (c.error ? 'error' : null)), U('summary')(k)]),
        ...(cases.some((c) => (c.warnings || []).length) ? [['warnings', (c) => (c.warnings || []).map((w) => w.code).join(', ')]] : []),
      ], 'summary of the runs; click a row to highlight its loops')));
      const neg = cases.filter((c) => c.summary && c.summary.min_pressure < 0).length;
      if (neg && !warned.length) out.unshift(pressureWarning(neg));
      const failed = cases.filter((c) => c.error);
      if (failed.length) out.push(section('Runs that failed', el('ul', {}, failed.map((c) =>
        el('li', { text: `A ${fmt(c.amplitude)} m, f ${fmt(c.frequency)} Hz: ${(c.error && (c.error.detail || c.error.title || c.error.error)) || JSON.stringify(c.error)}` })))));
      break;
    }
    case 'hsu-fit': {
      const a = result.coefficients || [];
      out.push(section('Fit', kvTable('fit', { r2: result.r2, rms_residual: result.rms_residual }, U('fit')),
        gridTable('coefficients', a.map((v, k) => ({ k, v })), [['power', (r) => `z^${r.k}`], ['coefficient', (r) => r.v], ['unit', (r) => (r.k === 0 ? 'N' : `N/m^${r.k}`)]]),
        result.paper_form ? el('div', {}, el('h3', { text: 'Paper form F = c1 d⁴ − c2 d³ + c3 d² − c4 d + c5' }), kvTable('paper-form', result.paper_form, U('paper_form'))) : null));
      break;
    }
    case 'ride':
      out.push(section('Summary', kvTable('summary', result.summary, U('summary'))));
      if (Array.isArray(result.stations)) {
        const keys = Object.keys(result.stations[0] || {});
        out.push(section('Stations', gridTable('stations', result.stations.map((s, i) => ({ ...s, station: i + 1 })),
          [['station', (s) => s.station], ...keys.map((k) => [k, (s) => s[k], U('stations')(k)])])));
      }
      break;
    case 'ride-compare': {
      const res = (result.results || []).filter((r) => r.summary);
      const keys = Object.keys((res[0] && res[0].summary) || {});
      const ref = res[0];
      out.push(section('Side by side', gridTable('compare', keys.map((k) => ({ k })),
        [['metric', (r) => label(r.k)], ['unit', (r) => showUnit(U('summary')(r.k))],
          ...res.map((v) => [v.name, (r) => v.summary[r.k]]),
          ...res.slice(1).map((v) => [`${v.name} / ${ref.name}`, (r) => (typeof v.summary[r.k] === 'number' && ref.summary[r.k] ? v.summary[r.k] / ref.summary[r.k] : null)])],
        'metrics of each vehicle, with the ratio to the first')));
      break;
    }
    case 'ride-frequency-response': {
      const f = result.frequencies || [];
      const keys = ['body_bounce', 'pitch', 'body_acceleration', 'pitch_acceleration', 'body_bounce_phase', 'pitch_phase'].filter((k) => Array.isArray(result[k]));
      out.push(section('Amplitude ratios per unit road amplitude', gridTable('frequency-response', f.map((v, i) => ({ v, i })),
        [['frequency', (r) => r.v, U()('frequencies')], ...keys.map((k) => [k, (r) => result[k][r.i], U()(k)]),
          ...(result.exact ? keys.filter((k) => Array.isArray(result.exact[k])).map((k) => [`${k}_exact`, (r) => result.exact[k][r.i], U()(k)]) : [])])));
      break;
    }
    case 'ride-modes': {
      const dof = result.dof || [];
      out.push(section('Modes', gridTable('modes', (result.modes || []).map((m, i) => ({ ...m, n: i + 1 })), [
        ['mode', (m) => m.n], ['frequency', (m) => m.frequency, U()('frequency')], ['damped_frequency', (m) => m.damped_frequency, U()('damped_frequency')],
        ['damping_ratio', (m) => m.damping_ratio], ['repeated', (m) => !!m.repeated],
        ...dof.map((d, j) => [d, (m) => (Array.isArray(m.shape) ? m.shape[j] : null), /^th/.test(d) ? 'rad' : 'm']),
      ]), el('p', { class: 'muted', id: 'modes-coordinates', text: `Shape coordinates: zb body bounce (m, up +), th body pitch (rad, nose up +), zw_1 … zw_${Math.max(1, dof.length - 2)} road-wheel displacements (m, up +) from the front station; ${units.shape || 'each shape scaled so its largest entry is +1'}.` })));
      break;
    }
    case 'hsu-validate':
      out.push(section('Metrics', kvTable('metrics', result.metrics, U('metrics'))));
      if (Array.isArray(result.cycles) && result.cycles.length) {
        const keys = Object.keys(result.cycles[0]);
        out.push(section('Per cycle', gridTable('cycles', result.cycles, keys.map((k) => [k, (c) => c[k], U('cycles')(k)]))));
      }
      break;
    case 'hsu-calibrate': {
      const p = result.parameters || {};
      const se = result.standard_errors || {}, st = result.start || {}, bd = result.bounds || {}, ab = result.at_bound || {};
      const names = result.parameter_order || Object.keys(p);
      out.push(section(`Fitted parameters (${result.iterations ?? '?'} iterations${result.converged === false ? ', NOT converged' : ''}${result.termination ? `: ${result.termination}` : ''})`,
        gridTable('parameters', names.map((k) => ({ k })), [
          ['parameter', (r) => r.k], ['unit', (r) => showUnit(resultUnit(units, 'parameters', r.k) || (ctx.unitFieldUnits || {})[r.k] || '')],
          ['start', (r) => st[r.k]], ['value', (r) => p[r.k]], ['standard_error', (r) => se[r.k]],
          ['lower', (r) => (bd[r.k] || [])[0]], ['upper', (r) => (bd[r.k] || [])[1]], ['at_bound', (r) => !!ab[r.k]],
        ]),
        result.unit ? el('div', { class: 'row' }, saveUnitButton(result.unit)) : null));
      const b = result.before || {}, a = result.after || {};
      out.push(section('Before and after', gridTable('before-after', Object.keys(a).map((k) => ({ k })), [
        ['metric', (r) => label(r.k)], ['unit', (r) => showUnit(U('before')(r.k))], ['before', (r) => b[r.k]], ['after', (r) => a[r.k]]])));
      break;
    }
    case 'ride-limit':
      for (const [member, title, xk] of [['roughness', 'Limit speed against RMS roughness', 'rms'], ['obstacles', 'Limit speed against obstacle height', 'height']]) {
        const pts = result[member] || [];
        if (!pts.length) continue;
        const keys = Object.keys(pts[0]).filter((k) => k !== 'runs' && k !== xk);
        out.push(section(title, gridTable(`ride-limit-${member}`, pts, [[xk, (p) => p[xk], U(member)(xk)],
          ...keys.map((k) => [k, (p) => p[k], U(member)(k)]), ['runs', (p) => (p.runs || []).length]])));
      }
      break;
    default:
      break;
  }
  const sv = solverSection(result.solver);
  if (sv) out.push(sv);
  if (!out.length) out.push(section('Result', el('pre', { class: 'json', tabindex: 0, text: JSON.stringify(result, null, 2).slice(0, 20000) })));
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
    el('pre', { class: 'json', tabindex: 0, dataset: { inputs: got.resolved ? 'resolved' : 'submitted' }, text: JSON.stringify(got.inputs, null, 2) }));
}

// The SI units of a process's inputs (by name, and singular: amplitudes -> amplitude) and of
// its unit's fields, from GET /processes/{id}, for the result columns that echo inputs.
const DESC_CACHE = new Map();
async function inputUnitsOf(processId) {
  const out = { inputUnits: {}, unitFieldUnits: {} };
  try {
    if (!DESC_CACHE.has(processId)) DESC_CACHE.set(processId, await api.get(`/processes/${encodeURIComponent(processId)}`));
    const inputs = DESC_CACHE.get(processId).inputs || {};
    for (const [n, d] of Object.entries(inputs)) {
      const u = schemaUnit({ description: d.description }) || schemaUnit(d.schema);
      if (u) { out.inputUnits[n] = u; out.inputUnits[n.replace(/ies$/, 'y').replace(/s$/, '')] = u; }
    }
    const us = inputs.unit && inputs.unit.schema;
    for (const [n, s] of Object.entries((us && us.properties) || {})) out.unitFieldUnits[n] = schemaUnit(s);
  } catch (e) { /* units of echoed inputs stay blank */ }
  return out;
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
    const iu = await inputUnitsOf(status.processID);
    view.inputUnits = iu.inputUnits;
    const plots = el('section', { class: 'panel plots' }, el('h2', { text: 'Plots' }),
      el('p', { class: 'muted small', text: 'Mouse wheel or + / − zoom, drag pans, double click or Reset zoom restores; PNG and SVG save a figure; each figure\'s data is in its Data table.' }));
    const plotArea = el('div', { class: 'chart-grid' });
    const redraw = () => {
      charts.splice(0).forEach((c) => c && c.destroy());
      plotArea.replaceChildren();
      charts.push(...plotsFor(status.processID, plotArea, result, inputs, view));
    };
    if (status.processID === 'hsu-sweep' || status.processID === 'hsu-sine') {
      const ctl = el('div', { class: 'row' });
      if (status.processID === 'hsu-sweep') {
        const sel = el('select', { id: 'colour-by' },
          el('option', { value: 'amplitude', text: 'amplitude' }), el('option', { value: 'frequency', text: 'frequency' }));
        sel.value = view.colourBy;
        sel.addEventListener('change', () => { view.colourBy = sel.value; redraw(); });
        // A filter for 35 loops: one amplitude or one frequency at a time.
        const cases = result.cases || [];
        const amps = [...new Set(cases.map((c) => c.amplitude))].sort((x, y) => x - y);
        const freqs = [...new Set(cases.map((c) => c.frequency))].sort((x, y) => x - y);
        const au = iu.inputUnits.amplitude || 'm', fu = iu.inputUnits.frequency || 'Hz';
        const filt = el('select', { id: 'loop-filter' }, el('option', { value: '', text: `all ${cases.length} loops` }),
          el('optgroup', { label: 'amplitude' }, amps.map((v) => el('option', { value: `amplitude=${v}`, text: `A ${fmt(v)} ${au}` }))),
          el('optgroup', { label: 'frequency' }, freqs.map((v) => el('option', { value: `frequency=${v}`, text: `f ${fmt(v)} ${fu}` }))));
        filt.addEventListener('change', () => {
          const [k, v] = filt.value.split('=');
          view.filter = filt.value ? (c) => c[k] === Number(v) : null;
          redraw();
        });
        add(ctl, el('label', { for: 'colour-by', text: 'Colour loops by' }), sel, el('label', { for: 'loop-filter', text: 'Show' }), filt);
      }
      const su = el('input', { type: 'checkbox', id: 'show-startup' });
      su.checked = !!view.startUp;
      su.addEventListener('change', () => { view.startUp = su.checked; redraw(); });
      add(ctl, su, el('label', { for: 'show-startup', text: 'show the start-up cycles (grey, not analysed)' }));
      add(plots, ctl);
    }
    add(plots, plotArea);
    add(body, plots);
    charts.push(...plotsFor(status.processID, plotArea, result, inputs, view));
    add(body, ...resultTables(status.processID, result, iu));
    // A sweep table row highlights its loop (click or Enter); a second click restores all.
    const st = body.querySelector('table[data-table="sweep-summary"]');
    if (st) {
      let current = null;
      st.querySelectorAll('tbody tr').forEach((tr) => {
        tr.tabIndex = 0;
        const pick = () => {
          const k = Number(tr.dataset.row);
          current = current === k ? null : k;
          st.querySelectorAll('tbody tr').forEach((r) => r.classList.toggle('selected', Number(r.dataset.row) === current));
          highlightLoop(charts, current);
        };
        tr.addEventListener('click', pick);
        tr.addEventListener('keydown', (ev) => { if (ev.key === 'Enter' || ev.key === ' ') { ev.preventDefault(); pick(); } });
      });
    }
    if (status.processID === 'hsu-sine' && !result.series && inputs) {
      add(body, el('p', {}, el('button', { type: 'button', onclick: () => rerun({ ...inputs, series: true }) }, 'Run again with series')));
    }
    add(body, section('Inputs', inputsView(got),
      el('div', { class: 'row' },
        inputs ? el('button', { type: 'button', id: 'rerun', onclick: () => rerun(inputs) }, 'Run again with these inputs') : null,
        el('a', { class: 'button', id: 'edit-inputs', href: `#/submit/${encodeURIComponent(status.processID)}?from=${encodeURIComponent(jobId)}` }, 'Edit these inputs in the form')),
      ...['unit', 'vehicle', 'road'].filter((k) => inputs && inputs[k] && typeof inputs[k] === 'object')
        .map((k) => storeButton(KIND_OF_INPUT[k], () => inputs[k], `job's ${k}`, `job-store-${k}`))));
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
      add(body, section('Error', el('pre', { class: 'json', tabindex: 0, text: JSON.stringify(problem, null, 2) })));
    } catch (e) {
      if (e.problem) add(body, section('Error', el('pre', { class: 'json', tabindex: 0, text: JSON.stringify(e.problem, null, 2) })));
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
