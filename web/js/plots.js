// plots.js: the charts of a job's result, one function per process (issue 5), on Chart.js 3
// (Debian's libjs-chart.js, loaded as the global `Chart` by index.html).
//
// Every chart's canvas carries data-chart="<name>" so tests and people can find it; the
// Chart.js instance is reachable with Chart.getChart(canvas).

import { el, add, fmt, unitOf, label } from './dom.js';

// A perceptually ordered colour scale (viridis' end points and three stops), t in [0, 1].
const STOPS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
export function colour(t, alpha = 1) {
  const x = Math.max(0, Math.min(1, t)) * (STOPS.length - 1);
  const i = Math.min(STOPS.length - 2, Math.floor(x));
  const f = x - i;
  const c = STOPS[i].map((v, k) => Math.round(v + f * (STOPS[i + 1][k] - v)));
  return `rgba(${c[0]},${c[1]},${c[2]},${alpha})`;
}
const PALETTE = ['#1f77b4', '#d62728', '#2ca02c', '#ff7f0e', '#9467bd', '#8c564b', '#e377c2',
  '#17becf', '#7f7f7f', '#bcbd22'];
const pal = (i) => PALETTE[i % PALETTE.length];

function chartAvailable() { return typeof window.Chart === 'function'; }

function axisTitle(name) {
  const u = unitOf(name);
  return `${label(name)}${u ? ` [${u}]` : ''}`;
}

// A card with a title and a canvas; returns {card, canvas}.
function card(parent, name, title, note) {
  const canvas = el('canvas', { dataset: { chart: name }, 'aria-label': title, role: 'img' });
  const c = el('figure', { class: 'chart-card' },
    el('figcaption', {}, el('strong', { text: title }), note ? el('span', { class: 'muted', text: ` ${note}` }) : null),
    el('div', { class: 'chart-box' }, canvas));
  add(parent, c);
  return { card: c, canvas };
}

function make(canvas, config) {
  if (!chartAvailable()) {
    canvas.replaceWith(el('p', { class: 'error', text:
      'Chart.js is not loaded (javascript/chart.js/chart.min.js): install Debian\'s libjs-chart.js; hsusimd serves /usr/share/javascript at /javascript/ (--javascript-dir).' }));
    return null;
  }
  config.options = config.options || {};
  config.options.animation = false;
  config.options.responsive = true;
  config.options.maintainAspectRatio = false;
  return new window.Chart(canvas.getContext('2d'), config);
}

function xy(xs, ys) {
  const n = Math.min(xs.length, ys.length);
  const pts = new Array(n);
  for (let i = 0; i < n; i++) pts[i] = { x: xs[i], y: ys[i] };
  return pts;
}

function lineOpts(xName, yName, extra = {}) {
  return {
    plugins: { legend: { display: extra.legend !== false }, tooltip: { enabled: extra.tooltip !== false } },
    elements: { point: { radius: 0 }, line: { borderWidth: 1.5 } },
    scales: {
      x: { type: extra.xType || 'linear', title: { display: true, text: axisTitle(xName) } },
      y: { type: extra.yType || 'linear', title: { display: true, text: axisTitle(yName) } },
    },
  };
}

// A loop chart: force against z or against velocity, one dataset per loop.
function loopChart(parent, name, title, loops, xKey, note) {
  const { canvas } = card(parent, name, title, note);
  return make(canvas, {
    type: 'scatter',
    data: {
      datasets: loops.map((l) => ({
        label: l.label, data: xy(l.series[xKey], l.series.force),
        borderColor: l.colour, backgroundColor: l.colour, showLine: true, fill: false, pointRadius: 0, borderDash: l.dash || [],
      })),
    },
    options: lineOpts(xKey === 'z' ? 'z' : 'velocity', 'force', { legend: loops.length <= 12 }),
  });
}

function timeChart(parent, name, title, t, series, note) {
  const { canvas } = card(parent, name, title, note);
  const datasets = series.map((s, i) => ({
    label: s.label, data: xy(t, s.y), borderColor: s.colour || pal(i), backgroundColor: s.colour || pal(i),
    yAxisID: s.axis || 'y', borderDash: s.dash || [],
  }));
  const opts = lineOpts('t', series[0].unitName || series[0].label);
  if (series.some((s) => s.axis === 'y2')) {
    const s2 = series.find((s) => s.axis === 'y2');
    opts.scales.y2 = { type: 'linear', position: 'right', grid: { drawOnChartArea: false },
      title: { display: true, text: axisTitle(s2.unitName || s2.label) } };
  }
  return make(canvas, { type: 'line', data: { datasets }, options: opts });
}

// ---- hsu-sine: F-z and F-v loops, time series
export function plotSine(parent, result) {
  const s = result.series;
  if (!s || !s.t) {
    add(parent, el('p', { class: 'muted', text: 'No series in this result (run with "series": true to plot the loops).' }));
    return [];
  }
  const loop = [{ label: 'force', series: s, colour: pal(0) }];
  return [
    loopChart(parent, 'sine-fz', 'Force against rod displacement', loop, 'z', '(compression +)'),
    loopChart(parent, 'sine-fv', 'Force against rod velocity', loop, 'velocity'),
    timeChart(parent, 'sine-force-t', 'Force and displacement against time', s.t, [
      { label: 'force', y: s.force, unitName: 'force' },
      { label: 'z', y: s.z, axis: 'y2', unitName: 'z' },
    ]),
    s.p1 ? timeChart(parent, 'sine-pressure-t', 'Pressures against time', s.t, [
      { label: 'p1 (lower)', y: s.p1, unitName: 'pressure' },
      { label: 'p2 (upper)', y: s.p2, unitName: 'pressure' },
      { label: 'pg (gas)', y: s.pg, unitName: 'pressure' },
    ]) : null,
  ].filter(Boolean);
}

// ---- hsu-sweep: loops overlaid, coloured by amplitude or by frequency
export function plotSweep(parent, result, colourBy = 'amplitude') {
  const cases = result.cases || [];
  const charts = [];
  const withSeries = cases.filter((c) => c.series && c.series.z);
  const key = colourBy === 'frequency' ? 'frequency' : 'amplitude';
  const vals = cases.map((c) => c[key]);
  const lo = Math.min(...vals), hi = Math.max(...vals);
  const t = (v) => (hi > lo ? (v - lo) / (hi - lo) : 0.5);
  const legendNote = `colour by ${key}: ${fmt(lo)} ${unitOf(key)} (purple) to ${fmt(hi)} ${unitOf(key)} (yellow)`;
  if (withSeries.length) {
    const loops = withSeries.map((c) => ({
      label: `A ${fmt(c.amplitude)} m, f ${fmt(c.frequency)} Hz`, series: c.series, colour: colour(t(c[key]), 0.85),
    }));
    charts.push(loopChart(parent, 'sweep-fz', `Force–displacement loops (${withSeries.length})`, loops, 'z', legendNote));
    charts.push(loopChart(parent, 'sweep-fv', `Force–velocity loops (${withSeries.length})`, loops, 'velocity', legendNote));
  } else {
    add(parent, el('p', { class: 'muted', text: 'No loops in this result (the sweep ran without "series"). The summary curves below come from the summary table.' }));
  }
  // Summary curves: one line per amplitude, against frequency.
  const amps = [...new Set(cases.map((c) => c.amplitude))].sort((a, b) => a - b);
  for (const [metric, title] of [['compression_force_max', 'Maximum compression force'],
    ['dissipated_energy_per_cycle', 'Dissipated energy per cycle']]) {
    if (!cases.length || !(metric in (cases[0].summary || {}))) continue;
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
      options: { ...lineOpts('frequency', metric), elements: { point: { radius: 3 } } },
    }));
  }
  return charts;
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
    borderColor: 'rgba(120,120,120,0.6)', backgroundColor: 'rgba(120,120,120,0.6)' });
  datasets.push({ label: `fit, degree ${a.length - 1}`, data: curve, borderColor: pal(1), backgroundColor: pal(1), borderWidth: 2, pointRadius: 0, showLine: true });
  return [make(canvas, { type: 'scatter', data: { datasets }, options: lineOpts('z', 'force') })];
}

// ---- ride: body and seat time series
export function plotRide(parent, result) {
  const s = result.series;
  if (!s || !s.t) {
    add(parent, el('p', { class: 'muted', text: 'No series in this result (run with "series": true to plot time histories).' }));
    return [];
  }
  const charts = [];
  const has = (k) => Array.isArray(s[k]);
  const body = [];
  if (has('zb')) body.push({ label: 'body bounce zb', y: s.zb, unitName: 'body_displacement' });
  if (has('th')) body.push({ label: 'pitch th', y: s.th, axis: 'y2', unitName: 'pitch_angle' });
  if (body.length) charts.push(timeChart(parent, 'ride-body', 'Body bounce and pitch', s.t, body));
  const seatKeys = Object.keys(s).filter((k) => /seat|^a_s$|^as$/.test(k) && has(k));
  const accKeys = Object.keys(s).filter((k) => /^(zb_acc|ab|body_acc|zbdd|acc_zb)/.test(k) && has(k));
  const seat = [...seatKeys, ...accKeys].map((k) => ({ label: label(k), y: s[k], unitName: 'seat_acceleration' }));
  if (seat.length) charts.push(timeChart(parent, 'ride-seat', 'Seat acceleration', s.t, seat));
  const others = Object.keys(s).filter((k) => k !== 't' && has(k) && !['zb', 'th', ...seatKeys, ...accKeys].includes(k));
  if (others.length) {
    const sel = el('select', { 'aria-label': 'series to plot' }, others.map((k) => el('option', { value: k, text: k })));
    const holder = el('div');
    add(parent, el('label', { class: 'inline' }, 'Other series: ', sel), holder);
    const draw = () => {
      holder.replaceChildren();
      const k = sel.value;
      const v = s[k];
      const rows = Array.isArray(v[0]) ? v[0].map((_, j) => ({ label: `${k}[${j + 1}]`, y: v.map((r) => r[j]), unitName: k }))
        : [{ label: k, y: v, unitName: k }];
      timeChart(holder, 'ride-other', `${k} against time`, s.t, rows);
    };
    sel.addEventListener('change', draw);
    draw();
  }
  return charts;
}

// ---- ride-compare: side-by-side bars, each metric relative to the first vehicle
export function plotCompare(parent, result) {
  const res = result.results || [];
  if (!res.length) return [];
  const metrics = Object.keys(res[0].summary || {}).filter((m) => res.every((r) => typeof r.summary[m] === 'number'));
  const ref = res[0].summary;
  const { canvas } = card(parent, 'compare', 'Vehicles side by side', `each metric relative to ${res[0].name}`);
  const rel = make(canvas, {
    type: 'bar',
    data: {
      labels: metrics.map(label),
      datasets: res.map((r, i) => ({ label: r.name, backgroundColor: pal(i),
        data: metrics.map((m) => (ref[m] ? r.summary[m] / ref[m] : (r.summary[m] === 0 ? 1 : null))) })),
    },
    options: { scales: { y: { title: { display: true, text: `ratio to ${res[0].name}` } } } },
  });
  const sel = el('select', { 'aria-label': 'metric' }, metrics.map((m) => el('option', { value: m, text: label(m) })));
  if (metrics.includes('seat_acceleration_wk_rms')) sel.value = 'seat_acceleration_wk_rms';
  const { card: c2, canvas: cv2 } = card(parent, 'compare-metric', 'One metric, absolute');
  c2.querySelector('figcaption').append(' ', sel);
  const abs = make(cv2, {
    type: 'bar',
    data: { labels: res.map((r) => r.name), datasets: [{ label: label(sel.value), backgroundColor: res.map((_, i) => pal(i)),
      data: res.map((r) => r.summary[sel.value]) }] },
    options: { plugins: { legend: { display: false } }, scales: { y: { title: { display: true, text: axisTitle(sel.value) } } } },
  });
  sel.addEventListener('change', () => {
    if (!abs) return;
    abs.data.datasets[0].label = label(sel.value);
    abs.data.datasets[0].data = res.map((r) => r.summary[sel.value]);
    abs.options.scales.y.title.text = axisTitle(sel.value);
    abs.update();
  });
  return [rel, abs];
}

// ---- ride-frequency-response: amplitude ratios on log axes (exact response dashed)
export function plotFrequencyResponse(parent, result) {
  const f = result.frequencies || [];
  const charts = [];
  const groups = [
    ['fr-bounce', 'Body bounce and pitch per unit road amplitude', [['body_bounce', 'body bounce [m/m]'], ['pitch', 'pitch [rad/m]']]],
    ['fr-acc', 'Accelerations per unit road amplitude', [['body_acceleration', 'body acceleration [m/s²/m]'], ['pitch_acceleration', 'pitch acceleration [rad/s²/m]']]],
  ];
  for (const [name, title, keys] of groups) {
    const datasets = [];
    keys.forEach(([k, lab], i) => {
      if (!Array.isArray(result[k])) return;
      datasets.push({ label: lab, data: xy(f, result[k]), borderColor: pal(i), backgroundColor: pal(i), pointRadius: 3 });
      if (result.exact && Array.isArray(result.exact[k])) {
        datasets.push({ label: `${lab}, exact (linear)`, data: xy(result.exact.frequencies || f, result.exact[k]),
          borderColor: pal(i), borderDash: [6, 4], pointRadius: 0 });
      }
    });
    if (!datasets.length) continue;
    const { canvas } = card(parent, name, title, 'log axes');
    const opts = lineOpts('frequency', 'ratio', { xType: 'logarithmic', yType: 'logarithmic' });
    opts.scales.y.title.text = 'amplitude ratio';
    opts.elements.point.radius = 3;
    charts.push(make(canvas, { type: 'line', data: { datasets }, options: opts }));
  }
  return charts;
}

// ---- ride-modes: shapes as bars, one dataset per mode
export function plotModes(parent, result) {
  const modes = result.modes || [];
  if (!modes.length || !Array.isArray(modes[0].shape)) return [];
  const n = modes[0].shape.length;
  const dof = n === 8 ? ['zb', 'th', 'zw1', 'zw2', 'zw3', 'zw4', 'zw5', 'zw6'] : Array.from({ length: n }, (_, i) => `q${i + 1}`);
  const { canvas } = card(parent, 'modes', 'Mode shapes', 'components per coordinate, each shape as the server gives it');
  return [make(canvas, {
    type: 'bar',
    data: { labels: dof, datasets: modes.map((m, i) => ({ label: `mode ${i + 1}: ${fmt(m.frequency)} Hz${m.repeated ? ' (repeated)' : ''}`,
      backgroundColor: colour(modes.length > 1 ? i / (modes.length - 1) : 0.5, 0.85), data: m.shape })) },
    options: { scales: { y: { title: { display: true, text: 'shape component' } } } },
  })];
}

// ---- hsu-validate: measured and model force
export function plotValidate(parent, result) {
  const s = result.series;
  if (!s || !s.t) return [];
  const charts = [timeChart(parent, 'validate-t', 'Measured and model force', s.t, [
    { label: 'measured', y: s.force_measured, unitName: 'force' },
    { label: 'model', y: s.force_model, unitName: 'force', dash: [6, 4] },
  ])];
  if (s.z) {
    charts.push(loopChart(parent, 'validate-fz', 'Force against displacement', [
      { label: 'measured', series: { z: s.z, force: s.force_measured }, colour: pal(0) },
      { label: 'model', series: { z: s.z, force: s.force_model }, colour: pal(1), dash: [6, 4] }], 'z'));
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
  return [make(canvas, {
    type: 'bar',
    data: { labels: keys.map((k) => `${label(k)} [${unitOf(k) || (k.includes('energy') ? 'J' : 'N')}]`),
      datasets: [{ label: 'before', backgroundColor: pal(1), data: keys.map((k) => tiny(b[k])) },
        { label: 'after', backgroundColor: pal(2), data: keys.map((k) => tiny(a[k])) }] },
    options: { scales: { y: { type: 'logarithmic', title: { display: true, text: '|error|' } } } },
  })];
}

export function plotsFor(processId, parent, result, inputs, opts = {}) {
  switch (processId) {
    case 'hsu-sine': return plotSine(parent, result);
    case 'hsu-sweep': return plotSweep(parent, result, opts.colourBy);
    case 'hsu-fit': return plotFit(parent, result, inputs);
    case 'ride': return plotRide(parent, result);
    case 'ride-compare': return plotCompare(parent, result);
    case 'ride-frequency-response': return plotFrequencyResponse(parent, result);
    case 'ride-modes': return plotModes(parent, result);
    case 'hsu-validate': return plotValidate(parent, result);
    case 'hsu-calibrate': return plotCalibrate(parent, result);
    default: return [];
  }
}
