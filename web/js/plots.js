// plots.js: the charts of a job's result, one function per process, on chartkit.js (Chart.js 3
// from Debian's libjs-chart.js, with zoom, pan, reset, tooltips with units, PNG/SVG export and
// a data table under every figure).
//
// Units come from the result's `units` member, never from a name; pressures are drawn in MPa
// (value_MPa = value_Pa * 1e-6; tables and downloads keep Pa). Loops are drawn over the
// analysed samples only (series.analysed_first..analysed_last, the start-up cycles are the
// settle_cycles the metrics skip); the start-up part is drawn grey and thin when asked.
// Every chart's canvas carries data-chart="<name>"; the Chart.js instance is
// Chart.getChart(canvas).

import { el, add, fmt, label } from './dom.js';
import { resultUnit, plotScale } from './units.js';
import { card, make } from './chartkit.js';

// A perceptually ordered colour scale: viridis from its purple to its green-yellow (the last,
// bright yellow stop is left out: 1.3:1 on white is unreadable), t in [0, 1].
const STOPS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [53, 183, 121], [144, 190, 30]];
export function colour(t, alpha = 1) {
  const x = Math.max(0, Math.min(1, t)) * (STOPS.length - 1);
  const i = Math.min(STOPS.length - 2, Math.floor(x));
  const f = x - i;
  const c = STOPS[i].map((v, k) => Math.round(v + f * (STOPS[i + 1][k] - v)));
  return `rgba(${c[0]},${c[1]},${c[2]},${alpha})`;
}
// Categorical colours, each at least 3:1 against white (WCAG 1.4.11 for graphics).
const PALETTE = ['#1f5fa8', '#c62828', '#2e7d32', '#b35c00', '#6a3d9a', '#7b4a2e', '#ad1f74',
  '#00727a', '#555555', '#7a6a00'];
export const pal = (i) => PALETTE[i % PALETTE.length];

function xy(xs, ys, f = 1, from = 0, to = Infinity) {
  const n = Math.min(xs.length, ys.length, to + 1);
  const pts = [];
  for (let i = Math.max(0, from); i < n; i++) pts.push({ x: xs[i], y: ys[i] * f });
  return pts;
}

// An axis description {label, unit} for result member k in section sec, scaled for plotting.
function ax(units, sec, k, lab) {
  const u = resultUnit(units, sec, k);
  return { label: lab || label(k), unit: plotScale(u).unit, factor: plotScale(u).factor };
}

function lineOpts(extra = {}) {
  return {
    plugins: { legend: { display: extra.legend !== false } },
    elements: { point: { radius: 0 }, line: { borderWidth: 1.5 } },
    scales: {
      x: { type: extra.xType || 'linear' },
      y: { type: extra.yType || 'linear' },
    },
  };
}

// The analysed part of a unit series: [first, last] sample indices (all when not stated).
function analysed(s) {
  const n = (s.t || s.z || []).length;
  const a = Number.isInteger(s.analysed_first) ? s.analysed_first : 0;
  const b = Number.isInteger(s.analysed_last) ? s.analysed_last : n - 1;
  return [a, b];
}

// A loop chart: force against z or against velocity, one dataset per loop, over the analysed
// cycles; with startUp the start-up samples are drawn grey underneath.
export function loopChart(parent, name, title, loops, xKey, units, note, opts = {}) {
  const { canvas } = card(parent, name, title, note);
  const datasets = [];
  for (const l of loops) {
    const [a, b] = analysed(l.series);
    if (opts.startUp && a > 0) {
      datasets.push({ label: `${l.label} (start-up, not analysed)`, data: xy(l.series[xKey], l.series.force, 1, 0, a),
        borderColor: 'rgba(120,120,120,0.55)', backgroundColor: 'rgba(120,120,120,0.55)', showLine: true, pointRadius: 0, borderWidth: 1, startUp: true });
    }
    datasets.push({ label: l.label, data: xy(l.series[xKey], l.series.force, 1, a, b), caseKey: l.key,
      borderColor: l.colour, backgroundColor: l.colour, showLine: true, fill: false, pointRadius: 0, borderDash: l.dash || [] });
  }
  return make(canvas, { type: 'scatter', data: { datasets }, options: lineOpts({ legend: loops.length <= 12 }) },
    { name, title, x: ax(units, 'series', xKey, xKey === 'z' ? 'z' : 'velocity'), y: ax(units, 'series', 'force', 'force'), zoom: 'xy' });
}

// Series against time. series: [{label, y, key (units member), axis: 'y'|'y2', dash, colour}].
export function timeChart(parent, name, title, t, series, units, note, opts = {}) {
  const { canvas } = card(parent, name, title, note);
  const yA = ax(units, 'series', series[0].key, series[0].axisLabel || series[0].label);
  const s2 = series.find((s) => s.axis === 'y2');
  const y2A = s2 ? ax(units, 'series', s2.key, s2.axisLabel || s2.label) : null;
  const datasets = series.map((s, i) => {
    const f = s.axis === 'y2' ? y2A.factor : yA.factor;
    return { label: s.label, data: xy(s.t || t, s.y, f), borderColor: s.colour || pal(i), backgroundColor: s.colour || pal(i),
      yAxisID: s.axis || 'y', borderDash: s.dash || [], borderWidth: s.width || 1.5, order: s.order || 0 };
  });
  const o = lineOpts();
  if (y2A) o.scales.y2 = { type: 'linear', position: 'right', grid: { drawOnChartArea: false } };
  return make(canvas, { type: 'line', data: { datasets }, options: o },
    { name, title, x: { label: 't', unit: resultUnit(units, 'series', 't') || 's' }, y: yA, y2: y2A, zoom: 'x', link: opts.link });
}

// The result's series, or null after saying in parent that it has none (what: what they would plot).
function seriesOrSay(parent, result, what) {
  const s = result.series;
  if (s && s.t) return s;
  add(parent, el('p', { class: 'muted', text: `No series in this result (run with "series": true to plot ${what}).` }));
  return null;
}

// ---- hsu-sine: F-z and F-v loops, time series
export function plotSine(parent, result, view = {}) {
  const s = seriesOrSay(parent, result, 'the loops');
  const u = result.units;
  if (!s) return [];
  const loop = [{ label: 'force', series: s, colour: pal(0) }];
  const [a] = analysed(s);
  const note = a > 0 ? `analysed cycles (from t = ${fmt(s.t[a])} s)${view.startUp ? '; start-up grey' : ''}` : '';
  return [
    loopChart(parent, 'sine-fz', 'Force against rod displacement (compression +)', loop, 'z', u, note, view),
    loopChart(parent, 'sine-fv', 'Force against rod velocity', loop, 'velocity', u, note, view),
    timeChart(parent, 'sine-force-t', 'Force and displacement against time', s.t, [
      { label: 'force', y: s.force, key: 'force' },
      { label: 'z', y: s.z, key: 'z', axis: 'y2' },
    ], u, '', { link: view.link }),
    // The gas pressure follows p2 closely: drawn last (on top), dashed and thicker.
    s.p1 ? timeChart(parent, 'sine-pressure-t', 'Pressures against time', s.t, [
      { label: 'p1 (lower)', y: s.p1, key: 'p1', axisLabel: 'pressure', order: 2 },
      { label: 'p2 (upper)', y: s.p2, key: 'p2', order: 1 },
      { label: 'pg (gas)', y: s.pg, key: 'pg', dash: [7, 4], width: 2.5, order: 0, colour: '#111111' },
    ], u, 'in MPa', { link: view.link }) : null,
    // Thermal gas only (MODEL 6.3): the gas temperature, K; absent for a polytropic unit.
    Array.isArray(s.gas_temperature) ? timeChart(parent, 'sine-gas-temperature', 'Gas temperature against time', s.t, [
      { label: 'gas temperature', y: s.gas_temperature, key: 'gas_temperature' },
    ], u, `thermal gas${result.summary && Number.isFinite(result.summary.gas_hysteresis_energy) ? `; gas hysteresis energy ${fmt(result.summary.gas_hysteresis_energy)} ${resultUnit(u, 'summary', 'gas_hysteresis_energy') || 'J'}` : ''}`, { link: view.link }) : null,
  ].filter(Boolean);
}

// ---- hsu-sweep: loops overlaid, coloured by amplitude or by frequency, filterable
export function sweepLoops(result, colourBy, filter) {
  const cases = result.cases || [];
  const key = colourBy === 'frequency' ? 'frequency' : 'amplitude';
  const vals = cases.map((c) => c[key]);
  const lo = Math.min(...vals), hi = Math.max(...vals);
  const t = (v) => (hi > lo ? (v - lo) / (hi - lo) : 0.5);
  return {
    lo, hi, key,
    loops: cases.map((c, i) => ({ c, i })).filter(({ c }) => c.series && c.series.z && (!filter || filter(c))).map(({ c, i }) => ({
      label: `A ${fmt(c.amplitude)} m, f ${fmt(c.frequency)} Hz`, key: i, series: c.series, colour: colour(t(c[key]), 0.9),
    })),
  };
}

export function plotSweep(parent, result, view = {}) {
  const cases = result.cases || [];
  const charts = [];
  const u = result.units;
  const { lo, hi, key, loops } = sweepLoops(result, view.colourBy, view.filter);
  const inU = view.inputUnits || {};
  const legendNote = `colour by ${key}: ${fmt(lo)} ${inU[key] || ''} (purple) to ${fmt(hi)} ${inU[key] || ''} (green); analysed cycles only${view.startUp ? ', start-up grey' : ''}`;
  if (loops.length) {
    charts.push(loopChart(parent, 'sweep-fz', `Force–displacement loops (${loops.length})`, loops, 'z', u, legendNote, view));
    charts.push(loopChart(parent, 'sweep-fv', `Force–velocity loops (${loops.length})`, loops, 'velocity', u, legendNote, view));
  } else {
    add(parent, el('p', { class: 'muted', text: 'No loops in this result (the sweep ran without "series", or the filter matches none). The summary curves below come from the summary table.' }));
  }
  // Summary curves: one line per amplitude, against frequency.
  const amps = [...new Set(cases.map((c) => c.amplitude))].sort((a, b) => a - b);
  for (const [metric, title] of [['compression_force_max', 'Maximum compression force'],
    ['dissipated_energy_per_cycle', 'Dissipated energy per cycle']]) {
    if (!cases.length || !(metric in (cases.find((c) => c.summary) || {}).summary || {})) continue;
    const { canvas } = card(parent, `sweep-${metric}`, `${title} against frequency`, 'one line per amplitude');
    charts.push(make(canvas, {
      type: 'line',
      data: {
        datasets: amps.map((a, i) => {
          const cs = cases.filter((c) => c.amplitude === a && c.summary).sort((x, y) => x.frequency - y.frequency);
          const col = colour(amps.length > 1 ? i / (amps.length - 1) : 0.5);
          return { label: `A ${fmt(a)} m`, data: cs.map((c) => ({ x: c.frequency, y: c.summary[metric] })),
            borderColor: col, backgroundColor: col, pointRadius: 3 };
        }),
      },
      options: { ...lineOpts(), elements: { point: { radius: 3 } } },
    }, { name: `sweep-${metric}`, title, x: { label: 'frequency', unit: inU.frequency || 'Hz' }, y: ax(u, 'summary', metric, label(metric)), zoom: 'xy' }));
  }
  return charts;
}

// Highlights one loop (a sweep table row): the others grey and thin; null restores them.
export function highlightLoop(charts, caseKey) {
  for (const ch of charts) {
    if (!ch || !ch.data) continue;
    let touched = false;
    for (const ds of ch.data.datasets) {
      if (ds.caseKey === undefined) continue;
      touched = true;
      if (ds.$colour === undefined) ds.$colour = ds.borderColor;
      const on = caseKey === null || ds.caseKey === caseKey;
      ds.borderColor = on ? ds.$colour : 'rgba(170,170,170,0.35)';
      ds.borderWidth = caseKey !== null && on ? 3.5 : 1.5;
      ds.order = caseKey !== null && on ? -1 : 0;
    }
    if (touched) ch.update('none');
  }
}

// ---- hsu-fit: the fitted polynomial over the data
export function plotFit(parent, result, inputs) {
  const a = result.coefficients || [];
  const poly = (z) => a.reduceRight((acc, c) => acc * z + c, 0);
  let data = null;
  if (result.data && result.data.z) data = result.data;
  else if (result.series && result.series.z) data = result.series;
  else if (inputs && inputs.data && inputs.data.z) data = inputs.data;
  let zmin, zmax;
  if (data) { zmin = Math.min(...data.z); zmax = Math.max(...data.z); } else {
    const A = (inputs && inputs.excitation && inputs.excitation.amplitude) || 0.1;
    zmin = -A; zmax = A;
  }
  const curve = [];
  for (let i = 0; i <= 200; i++) { const z = zmin + (zmax - zmin) * i / 200; curve.push({ x: z, y: poly(z) }); }
  const { canvas } = card(parent, 'fit', 'Fitted force–displacement polynomial', data ? 'over the data it was fitted to' : '(the result carries no data points)');
  const datasets = [];
  if (data) datasets.push({ label: 'data', data: xy(data.z, data.force), showLine: false, pointRadius: 2,
    borderColor: 'rgba(90,90,90,0.7)', backgroundColor: 'rgba(90,90,90,0.7)' });
  datasets.push({ label: `fit, degree ${a.length - 1}`, data: curve, borderColor: pal(1), backgroundColor: pal(1), borderWidth: 2, pointRadius: 0, showLine: true });
  return [make(canvas, { type: 'scatter', data: { datasets }, options: lineOpts() },
    { name: 'fit', title: 'Fitted polynomial', x: { label: 'z', unit: resultUnit(result.units, 'data', 'z') || 'm' }, y: { label: 'force', unit: resultUnit(result.units, 'data', 'force') || 'N' } })];
}

// ---- ride: body and seat time series
export function plotRide(parent, result, view = {}) {
  const s = seriesOrSay(parent, result, 'time histories');
  const u = result.units;
  if (!s) return [];
  const charts = [];
  const has = (k) => Array.isArray(s[k]) && !Array.isArray(s[k][0]);
  const body = [];
  if (has('zb')) body.push({ label: 'body bounce zb', y: s.zb, key: 'zb', axisLabel: 'body bounce' });
  if (has('th')) body.push({ label: 'pitch th', y: s.th, key: 'th', axis: 'y2', axisLabel: 'pitch' });
  if (body.length) charts.push(timeChart(parent, 'ride-body', 'Body bounce and pitch', s.t, body, u, '', { link: view.link || 'ride' }));
  const acc = ['seat_acceleration', 'seat_acceleration_wk', 'zb_acceleration'].filter(has)
    .map((k) => ({ label: label(k), y: s[k], key: k, axisLabel: 'acceleration' }));
  if (acc.length) charts.push(timeChart(parent, 'ride-seat', 'Seat and body acceleration', s.t, acc, u, '', { link: view.link || 'ride' }));
  // Thermal gas stations (MODEL 6.3): one line per station that reports gas temperatures (its
  // stations entry carries gas_temperature_min); no chart for a polytropic or torsion-bar vehicle.
  const gas = Array.isArray(s.gas_temperature) && Array.isArray(s.gas_temperature[0]) ? s.gas_temperature
    .map((y, j) => ({ label: `station ${j + 1}`, y, key: 'gas_temperature', axisLabel: 'gas temperature', j }))
    .filter((r) => !Array.isArray(result.stations) || !result.stations[r.j] || Number.isFinite(result.stations[r.j].gas_temperature_min)) : [];
  if (gas.length) charts.push(timeChart(parent, 'ride-gas-temperature', 'Gas temperature of the thermal stations', s.t, gas, u, 'thermal gas stations', { link: view.link || 'ride' }));
  const others = Object.keys(s).filter((k) => k !== 't' && Array.isArray(s[k]) && !['zb', 'th', 'gas_temperature', ...acc.map((a) => a.key)].includes(k));
  if (others.length) {
    const sel = el('select', { id: 'ride-other-series' }, others.map((k) => el('option', { value: k, text: k })));
    const holder = el('div');
    add(parent, el('div', { class: 'row' }, el('label', { for: 'ride-other-series', text: 'Other series' }), sel), holder);
    let other = null;
    const draw = () => {
      if (other) other.destroy();
      holder.replaceChildren();
      const k = sel.value;
      const v = s[k];
      const rows = Array.isArray(v[0]) ? v.map((r, j) => ({ label: `${k} station ${j + 1}`, y: r, key: k }))
        : [{ label: k, y: v, key: k }];
      other = timeChart(holder, 'ride-other', `${k} against time`, s.t, rows, u, '', { link: view.link || 'ride' });
    };
    sel.addEventListener('change', draw);
    draw();
  }
  return charts;
}

// ---- ride-compare: side-by-side bars, each metric relative to the first vehicle
export function plotCompare(parent, result) {
  const res = (result.results || []).filter((r) => r.summary);
  if (!res.length) return [];
  const u = result.units;
  const metrics = Object.keys(res[0].summary || {}).filter((m) => res.every((r) => typeof r.summary[m] === 'number'));
  const ref = res[0].summary;
  const charts = [];
  const { canvas } = card(parent, 'compare', 'Vehicles side by side', `each metric relative to ${res[0].name}`);
  charts.push(make(canvas, {
    type: 'bar',
    data: {
      labels: metrics.map(label),
      datasets: res.map((r, i) => ({ label: r.name, backgroundColor: pal(i),
        data: metrics.map((m) => (ref[m] ? r.summary[m] / ref[m] : (r.summary[m] === 0 ? 1 : null))) })),
    },
    options: { scales: { x: { type: 'category' }, y: { type: 'linear' } } },
  }, { name: 'compare', title: 'ratios', y: { label: `ratio to ${res[0].name}`, unit: '' }, zoom: 'y' }));
  const sel = el('select', { id: 'compare-metric-select', 'aria-label': 'metric' }, metrics.map((m) => el('option', { value: m, text: label(m) })));
  if (metrics.includes('seat_acceleration_wk_rms')) sel.value = 'seat_acceleration_wk_rms';
  const { card: c2, canvas: cv2 } = card(parent, 'compare-metric', 'One metric, absolute');
  c2.querySelector('figcaption').append(' ', sel);
  const yAx = () => ({ label: label(sel.value), unit: resultUnit(u, 'summary', sel.value) });
  const abs = make(cv2, {
    type: 'bar',
    data: { labels: res.map((r) => r.name), datasets: [{ label: label(sel.value), backgroundColor: res.map((_, i) => pal(i)),
      data: res.map((r) => r.summary[sel.value]) }] },
    options: { plugins: { legend: { display: false } }, scales: { x: { type: 'category' }, y: { type: 'linear' } } },
  }, { name: 'compare-metric', title: 'one metric', y: yAx(), zoom: 'y' });
  charts.push(abs);
  sel.addEventListener('change', () => {
    if (!abs) return;
    abs.data.datasets[0].label = label(sel.value);
    abs.data.datasets[0].data = res.map((r) => r.summary[sel.value]);
    const a = yAx();
    abs.$hsu.y = a;
    abs.options.scales.y.title.text = `${a.label}${a.unit ? ` [${a.unit}]` : ''}`;
    abs.update();
  });
  // With series (ride-compare "series": true): each vehicle's seat acceleration over one time axis.
  const withSeries = (result.results || []).filter((r) => r.series && r.series.t);
  if (withSeries.length) {
    const k = withSeries[0].series.seat_acceleration_wk ? 'seat_acceleration_wk' : 'seat_acceleration';
    charts.push(timeChart(parent, 'compare-seat-t', `${label(k)} of each vehicle`, null,
      withSeries.map((r, i) => ({ label: r.name, t: r.series.t, y: r.series[k], key: k, axisLabel: label(k), colour: pal(i) })), u, '', { link: 'compare' }));
    charts.push(timeChart(parent, 'compare-zb-t', 'Body bounce of each vehicle', null,
      withSeries.map((r, i) => ({ label: r.name, t: r.series.t, y: r.series.zb, key: 'zb', axisLabel: 'body bounce', colour: pal(i) })), u, '', { link: 'compare' }));
  }
  return charts;
}

// ---- ride-frequency-response: amplitude ratios on log axes (exact response dashed)
export function frChart(parent, name, title, items, keys, units) {
  const datasets = [];
  items.forEach(({ result, prefix }, j) => {
    keys.forEach((k, i) => {
      if (!Array.isArray(result[k])) return;
      const c = pal(items.length > 1 ? j : i);
      datasets.push({ label: `${prefix || ''}${label(k)}`, data: xy(result.frequencies, result[k]), borderColor: c, backgroundColor: c, pointRadius: 3, borderDash: items.length > 1 && i ? [2, 2] : [] });
      if (result.exact && Array.isArray(result.exact[k])) {
        datasets.push({ label: `${prefix || ''}${label(k)}, exact (linear)`, data: xy(result.exact.frequencies || result.frequencies, result.exact[k]),
          borderColor: c, backgroundColor: c, borderDash: [6, 4], pointRadius: 0 });
      }
    });
  });
  if (!datasets.length) return null;
  const { canvas } = card(parent, name, title, 'log axes');
  const o = lineOpts({ xType: 'logarithmic', yType: 'logarithmic' });
  o.elements.point.radius = 3;
  const us = [...new Set(keys.map((k) => resultUnit(units, null, k)).filter(Boolean))];
  return make(canvas, { type: 'line', data: { datasets }, options: o },
    { name, title, x: { label: 'frequency', unit: resultUnit(units, null, 'frequencies') || 'Hz' }, y: { label: 'amplitude ratio', unit: us.join(', ') }, zoom: 'xy' });
}

export function plotFrequencyResponse(parent, result) {
  return [
    frChart(parent, 'fr-bounce', 'Body bounce and pitch per unit road amplitude', [{ result }], ['body_bounce', 'pitch'], result.units),
    frChart(parent, 'fr-acc', 'Accelerations per unit road amplitude', [{ result }], ['body_acceleration', 'pitch_acceleration'], result.units),
  ].filter(Boolean);
}

// ---- ride-modes: each mode shape as a line over the vehicle's coordinates
export function plotModes(parent, result) {
  const modes = result.modes || [];
  if (!modes.length || !Array.isArray(modes[0].shape)) return [];
  const n = modes[0].shape.length;
  const dof = Array.isArray(result.dof) && result.dof.length === n ? result.dof : Array.from({ length: n }, (_, i) => `q${i + 1}`);
  const { canvas } = card(parent, 'modes', 'Mode shapes',
    'zb body bounce (m), th pitch (rad), zw_i wheel i from the front (m); largest entry of each shape +1');
  return [make(canvas, {
    type: 'line',
    data: { labels: dof, datasets: modes.map((m, i) => ({ label: `mode ${i + 1}: ${fmt(m.frequency)} Hz${m.repeated ? ' (repeated)' : ''}`,
      borderColor: colour(modes.length > 1 ? i / (modes.length - 1) : 0.5), backgroundColor: colour(modes.length > 1 ? i / (modes.length - 1) : 0.5),
      pointRadius: 3, data: m.shape })) },
    options: { scales: { x: { type: 'category' }, y: { type: 'linear' } } },
  }, { name: 'modes', title: 'Mode shapes', y: { label: 'shape component (m or rad)', unit: '' }, zoom: 'y' })];
}

// ---- hsu-validate: measured and model force
export function plotValidate(parent, result) {
  const s = result.series;
  if (!s || !s.t) return [];
  const u = result.units;
  const uu = { series: { t: resultUnit(u, 'series', 't') || 's', force: resultUnit(u, 'series', 'force_measured') || 'N', z: resultUnit(u, 'series', 'z') || 'm' } };
  const charts = [timeChart(parent, 'validate-t', 'Measured and model force', s.t, [
    { label: 'measured', y: s.force_measured, key: 'force', axisLabel: 'force' },
    { label: 'model', y: s.force_model, key: 'force', dash: [6, 4] },
  ], uu)];
  if (s.z) {
    charts.push(loopChart(parent, 'validate-fz', 'Force against displacement', [
      { label: 'measured', series: { z: s.z, force: s.force_measured }, colour: pal(0) },
      { label: 'model', series: { z: s.z, force: s.force_model }, colour: pal(1), dash: [6, 4] }], 'z', uu));
  }
  return charts;
}

// ---- hsu-calibrate: error metrics before and after the fit (log axis, magnitudes)
export function plotCalibrate(parent, result) {
  const b = result.before || {}, a = result.after || {};
  const keys = ['rms_error', 'max_abs_error', 'compression_force_max_error', 'rebound_force_min_error', 'dissipated_energy_error']
    .filter((k) => typeof b[k] === 'number' && typeof a[k] === 'number');
  if (!keys.length) return [];
  const { canvas } = card(parent, 'calibrate', 'Model against measurement, before and after the fit', '|error|, log axis');
  const tiny = (v) => Math.max(Math.abs(v), 1e-12);
  const unitOfMetric = (k) => resultUnit(result.units, 'before', k) || (/energy/.test(k) ? 'J' : 'N');
  return [make(canvas, {
    type: 'bar',
    data: { labels: keys.map((k) => `${label(k)} [${unitOfMetric(k)}]`),
      datasets: [{ label: 'before', backgroundColor: pal(1), data: keys.map((k) => tiny(b[k])) },
        { label: 'after', backgroundColor: pal(2), data: keys.map((k) => tiny(a[k])) }] },
    options: { scales: { x: { type: 'category' }, y: { type: 'logarithmic' } } },
  }, { name: 'calibrate', title: 'errors', y: { label: '|error| (unit in the bar label)', unit: '' }, zoom: 'y' })];
}

// ---- ride-limit (MODEL 4): limit speed against roughness and against obstacle height; each
// point's runs in its tooltip. items: [{result, name}] (one per job or vehicle, overlaid).
export function plotRideLimit(parent, items) {
  const charts = [];
  const curves = [
    ['roughness', 'ride-limit-roughness', 'Limit speed against road roughness', 'rms', 'RMS roughness', 'absorbed_power', 'W'],
    ['obstacles', 'ride-limit-obstacles', 'Limit speed against obstacle height', 'height', 'obstacle height', 'peak_acceleration', 'g'],
  ];
  for (const [member, name, title, xk, xl, rk, ru] of curves) {
    const withCurve = items.filter(({ result }) => Array.isArray(result[member]) && result[member].length);
    if (!withCurve.length) continue;
    const u0 = withCurve[0].result.units;
    const { canvas } = card(parent, name, title, 'hover a point for its runs');
    const datasets = withCurve.map(({ result, name: nm }, i) => ({
      label: nm || 'limit speed', borderColor: pal(i), backgroundColor: pal(i), pointRadius: 4, showLine: true,
      data: result[member].map((p) => ({ x: p[xk], y: p.limit_speed, point: p })),
    }));
    const runUnit = resultUnit(u0, member, rk) || resultUnit(u0, 'runs', rk) || ru;
    charts.push(make(canvas, { type: 'scatter', data: { datasets }, options: lineOpts() }, {
      name, title, x: { label: xl, unit: resultUnit(u0, member, xk) || 'm' }, y: { label: 'limit speed', unit: resultUnit(u0, member, 'limit_speed') || 'm/s' }, zoom: 'xy',
      runs: (ds, k) => {
        const p = ds.data[k] && ds.data[k].point;
        if (!p) return '';
        return [`limited by ${p.limited_by || '–'}`, ...(p.runs || []).map((r) => `  v ${fmt(r.speed)} m/s: ${label(rk)} ${fmt(r[rk])} ${runUnit}`)];
      },
    }));
  }
  return charts;
}

export function plotsFor(processId, parent, result, inputs, opts = {}) {
  switch (processId) {
    case 'hsu-sine': return plotSine(parent, result, opts);
    case 'hsu-sweep': return plotSweep(parent, result, opts);
    case 'hsu-fit': return plotFit(parent, result, inputs);
    case 'ride': return plotRide(parent, result, opts);
    case 'ride-compare': return plotCompare(parent, result);
    case 'ride-frequency-response': return plotFrequencyResponse(parent, result);
    case 'ride-modes': return plotModes(parent, result);
    case 'hsu-validate': return plotValidate(parent, result);
    case 'hsu-calibrate': return plotCalibrate(parent, result);
    case 'ride-limit': return plotRideLimit(parent, [{ result, name: 'limit speed' }]);
    default: return [];
  }
}
