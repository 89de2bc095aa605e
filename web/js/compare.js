// compare.js: several jobs of one process overlaid on shared axes (#/compare?jobs=a,b,...):
// time series with one linked time axis (zoom one, all follow), loops, frequency responses,
// ride-limit curves, mode frequencies, and a table of every summary number with its unit and
// its ratio to the first job.

import * as api from './api.js';
import { el, add, clear, fmt, label, errorBox } from './dom.js';
import { resultUnit, showUnit } from './units.js';
import { pal, loopChart, timeChart, frChart, plotRideLimit } from './plots.js';

// A short name for a job in legends: its first tag that is not a default one, else its id.
function jobName(st, i) {
  const tags = (st.tags || []).filter((t) => !['dashboard', 'browser-test', 'paper'].includes(t));
  return `${i + 1}: ${tags[0] || st.jobID.slice(0, 8)}`;
}

// Rows [metric, unit, value per job, ratio of each job to the first] of a summary-like member.
function compareTable(name, items, member, units) {
  const keys = [];
  for (const it of items) for (const [k, v] of Object.entries(it.result[member] || {})) if (typeof v === 'number' && !keys.includes(k)) keys.push(k);
  if (!keys.length) return null;
  const ref = items[0].result[member] || {};
  return el('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': `${member} of each job` },
    el('table', { class: 'grid', dataset: { table: name } },
      el('thead', {}, el('tr', {}, el('th', { scope: 'col', text: 'metric' }), el('th', { scope: 'col', text: 'unit' }),
        items.map((it) => el('th', { scope: 'col', text: it.name })),
        items.slice(1).map((it) => el('th', { scope: 'col', text: `${it.name} / ${items[0].name}` })))),
      el('tbody', {}, keys.map((k) => el('tr', {},
        el('td', { dataset: { field: 'metric', key: k }, text: label(k) }),
        el('td', { class: 'unit', text: showUnit(resultUnit(units, member, k)) }),
        items.map((it) => {
          const v = (it.result[member] || {})[k];
          return el('td', { class: 'num', dataset: { field: k, value: typeof v === 'number' ? String(v) : '' }, text: fmt(v) });
        }),
        items.slice(1).map((it) => {
          const v = (it.result[member] || {})[k];
          return el('td', { class: 'num', text: fmt(typeof v === 'number' && ref[k] ? v / ref[k] : null) });
        }))))));
}

function section(title, ...kids) {
  return el('section', { class: 'panel' }, el('h2', { text: title }), ...kids);
}

export async function renderCompare(root, params, nav) {
  clear(root);
  const ids = (params.get('jobs') || '').split(',').map((s) => s.trim()).filter(Boolean);
  add(root, el('p', {}, el('a', { href: '#/jobs', text: '← all jobs' })), el('h1', { text: `Compare ${ids.length} jobs` }));
  if (ids.length < 2) {
    add(root, el('p', { class: 'muted', text: 'Pick two or more finished jobs of one process in the job list (the boxes in its first column), then Compare.' }));
    return () => {};
  }
  let items;
  try {
    items = await Promise.all(ids.map(async (id, i) => {
      const st = await api.get(`/jobs/${encodeURIComponent(id)}`);
      const result = st.status === 'successful' ? await api.get(`/jobs/${encodeURIComponent(id)}/results`) : null;
      return { id, st, result, name: jobName(st, i) };
    }));
  } catch (e) { add(root, errorBox(e)); return () => {}; }
  const notDone = items.filter((it) => !it.result);
  if (notDone.length) add(root, el('p', { class: 'error', text: `Not finished successfully, left out: ${notDone.map((it) => `${it.id} (${it.st.status})`).join(', ')}.` }));
  items = items.filter((it) => it.result);
  const procs = [...new Set(items.map((it) => it.st.processID))];
  if (procs.length !== 1) {
    add(root, el('p', { class: 'error', text: `These jobs are of ${procs.length} processes (${procs.join(', ')}): pick jobs of one process.` }));
    return () => {};
  }
  const proc = procs[0];
  root.dataset.process = proc;
  add(root, el('ul', { class: 'job-legend' }, items.map((it, i) => el('li', {},
    el('span', { class: 'swatch', style: `background:${pal(i)}` }), ' ', el('a', { href: `#/jobs/${encodeURIComponent(it.id)}`, text: it.name }),
    el('span', { class: 'muted', text: ` ${proc}, ${it.id}` })))));
  const plots = el('div', { class: 'chart-grid' });
  add(root, section('Overlaid', el('p', { class: 'muted small', text: 'One colour per job. Time axes are linked: zoom or pan one, the others follow; Reset zoom restores all.' }), plots));
  const charts = [];
  const units = items[0].result.units;
  const link = `compare-${ids.join(',')}`;
  const timeOf = (k, lab) => items.filter((it) => it.result.series && Array.isArray(it.result.series[k]))
    .map((it, i) => ({ label: it.name, t: it.result.series.t, y: it.result.series[k], key: k, axisLabel: lab || label(k), colour: pal(items.indexOf(it) >= 0 ? items.indexOf(it) : i) }));
  switch (proc) {
    case 'ride': {
      for (const [k, title] of [['seat_acceleration_wk', 'Wk-weighted seat acceleration'], ['seat_acceleration', 'Seat acceleration'], ['zb', 'Body bounce'], ['th', 'Pitch']]) {
        const s = timeOf(k);
        if (s.length) charts.push(timeChart(plots, `cmp-ride-${k}`, title, null, s, units, '', { link }));
      }
      if (!charts.length) add(plots, el('p', { class: 'muted', text: 'These ride jobs ran without "series": only their numbers are compared below.' }));
      add(root, section('Summary', compareTable('compare-summary', items, 'summary', units)));
      break;
    }
    case 'ride-compare': {
      // Every vehicle of every job, named "job: vehicle".
      const flat = [];
      for (const it of items) for (const r of it.result.results || []) if (r.summary) flat.push({ name: `${it.name}: ${r.name}`, result: r });
      for (const [k, title] of [['seat_acceleration_wk', 'Wk-weighted seat acceleration'], ['zb', 'Body bounce']]) {
        const s = flat.filter((f) => f.result.series && f.result.series[k]).map((f, i) => ({ label: f.name, t: f.result.series.t, y: f.result.series[k], key: k, axisLabel: label(k), colour: pal(i) }));
        if (s.length) charts.push(timeChart(plots, `cmp-rc-${k}`, title, null, s, units, '', { link }));
      }
      if (!charts.length) add(plots, el('p', { class: 'muted', text: 'No series in these results (ride-compare with "series": true gives them).' }));
      add(root, section('Summary of every vehicle', compareTable('compare-summary', flat, 'summary', units)));
      break;
    }
    case 'hsu-sine': {
      const loops = items.filter((it) => it.result.series).map((it, i) => ({ label: it.name, series: it.result.series, colour: pal(i) }));
      if (loops.length) {
        charts.push(loopChart(plots, 'cmp-sine-fz', 'Force against rod displacement', loops, 'z', units, 'analysed cycles'));
        charts.push(loopChart(plots, 'cmp-sine-fv', 'Force against rod velocity', loops, 'velocity', units, 'analysed cycles'));
        charts.push(timeChart(plots, 'cmp-sine-force', 'Force against time', null, timeOf('force'), units, '', { link }));
      }
      add(root, section('Summary', compareTable('compare-summary', items, 'summary', units)));
      break;
    }
    case 'hsu-sweep': {
      // The same case (amplitude, frequency) of each job overlaid, chosen by a selector.
      const cases = items[0].result.cases || [];
      const sel = el('select', { id: 'cmp-case' }, cases.map((c, i) => el('option', { value: String(i), text: `A ${fmt(c.amplitude)} m, f ${fmt(c.frequency)} Hz` })));
      const holder = el('div', { class: 'chart-grid' });
      add(plots, el('div', { class: 'row' }, el('label', { for: 'cmp-case', text: 'Loops of the case' }), sel), holder);
      let mine = [];
      const draw = () => {
        mine.forEach((c) => c && c.destroy());
        holder.replaceChildren();
        const c0 = cases[Number(sel.value)];
        const loops = items.map((it, i) => ({ it, i, c: (it.result.cases || []).find((c) => c.amplitude === c0.amplitude && c.frequency === c0.frequency) }))
          .filter((x) => x.c && x.c.series).map((x) => ({ label: x.it.name, series: x.c.series, colour: pal(x.i) }));
        mine = loops.length ? [loopChart(holder, 'cmp-sweep-fz', 'Force against displacement', loops, 'z', units, 'analysed cycles'),
          loopChart(holder, 'cmp-sweep-fv', 'Force against velocity', loops, 'velocity', units, 'analysed cycles')]
          : [add(holder, el('p', { class: 'muted', text: 'No loops (the sweeps ran without series).' })) && null];
      };
      sel.addEventListener('change', draw);
      if (cases.length) draw();
      charts.push({ destroy: () => mine.forEach((c) => c && c.destroy()) });
      const rows = [];
      items.forEach((it) => (it.result.cases || []).forEach((c) => rows.push({ name: `${it.name}: A ${fmt(c.amplitude)} f ${fmt(c.frequency)}`, result: c })));
      add(root, section('Summary of every case', compareTable('compare-summary', rows, 'summary', units)));
      break;
    }
    case 'ride-frequency-response': {
      const its = items.map((it) => ({ result: it.result, prefix: `${it.name}: ` }));
      charts.push(frChart(plots, 'cmp-fr-bounce', 'Body bounce and pitch per unit road amplitude', its, ['body_bounce', 'pitch'], units));
      charts.push(frChart(plots, 'cmp-fr-acc', 'Accelerations per unit road amplitude', its, ['body_acceleration', 'pitch_acceleration'], units));
      break;
    }
    case 'ride-limit':
      charts.push(...plotRideLimit(plots, items.map((it) => ({ result: it.result, name: it.name }))));
      break;
    case 'ride-modes': {
      const n = Math.max(...items.map((it) => (it.result.modes || []).length));
      const rows = Array.from({ length: n }, (_, k) => ({ k }));
      add(root, section('Mode frequencies', el('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': 'mode frequencies' },
        el('table', { class: 'grid', dataset: { table: 'compare-modes' } },
          el('thead', {}, el('tr', {}, el('th', { scope: 'col', text: 'mode' }), items.map((it) => el('th', { scope: 'col', text: `${it.name} [${showUnit(resultUnit(units, null, 'frequency') || 'Hz')}]` })))),
          el('tbody', {}, rows.map(({ k }) => el('tr', {}, el('td', { text: String(k + 1) }),
            items.map((it) => el('td', { class: 'num', text: fmt(((it.result.modes || [])[k] || {}).frequency) })))))))));
      break;
    }
    default:
      for (const m of ['summary', 'metrics', 'after']) {
        const t = compareTable(`compare-${m}`, items, m, units);
        if (t) add(root, section(label(m), t));
      }
  }
  return () => charts.forEach((c) => c && c.destroy());
}
