// chartkit.js: what every figure of the dashboard has, on top of Chart.js 3 (Debian's
// libjs-chart.js, the global `Chart`): a card with a caption, zoom (mouse wheel, buttons) and
// pan (drag) with a reset, axes that can be linked across figures (the time axis of overlaid
// runs), tooltips that name the case, the series and the units, PNG and SVG export, and the
// figure's data as a table (the text alternative of the picture).
//
// Zoom about a point c by a factor k keeps c fixed: [lo, hi] -> [c - (c - lo) k, c + (hi - c) k],
// on log10 of the values for a logarithmic axis. Pan by d pixels shifts both ends by the value
// difference of d pixels. Chart.js's scales give value <-> pixel (getValueForPixel).

import { el, add, fmt, download } from './dom.js';
import { showUnit } from './units.js';

export function chartAvailable() { return typeof window.Chart === 'function'; }

const LINKS = new Map(); // link group name -> Set of charts sharing their x range

function axisText(a) {
  if (!a) return '';
  return `${a.label}${a.unit ? ` [${showUnit(a.unit)}]` : ''}`;
}

// A card with a title, tool buttons and a canvas; returns {card, canvas, tools}.
export function card(parent, name, title, note) {
  const canvas = el('canvas', { dataset: { chart: name }, role: 'img', 'aria-label': `${title} (chart; its data is in the table below it)` });
  const tools = el('div', { class: 'chart-tools', role: 'toolbar', 'aria-label': `${title}: zoom and export` });
  const c = el('figure', { class: 'chart-card', dataset: { figure: name } },
    el('figcaption', {}, el('strong', { text: title }), note ? el('span', { class: 'muted', text: ` ${note}` }) : null),
    tools, el('div', { class: 'chart-box' }, canvas));
  add(parent, c);
  return { card: c, canvas, tools };
}

function axesOf(chart) {
  const z = (chart.$hsu && chart.$hsu.zoom) || 'xy';
  return Object.keys(chart.scales).filter((id) => (z.includes('x') && id.startsWith('x')) || (z.includes('y') && id.startsWith('y')))
    .filter((id) => chart.scales[id].type !== 'category');
}

function setRange(chart, id, lo, hi) {
  const o = chart.options.scales[id];
  if (!o || !Number.isFinite(lo) || !Number.isFinite(hi) || !(hi > lo)) return;
  o.min = lo; o.max = hi;
}

function zoomAxis(chart, id, k, px) {
  const s = chart.scales[id];
  if (!s) return;
  const horiz = s.isHorizontal();
  const p = px === undefined ? (horiz ? (s.left + s.right) / 2 : (s.top + s.bottom) / 2) : px;
  if (s.type === 'logarithmic') {
    const lo = Math.log10(s.min), hi = Math.log10(s.max), c = Math.log10(s.getValueForPixel(p));
    setRange(chart, id, 10 ** (c - (c - lo) * k), 10 ** (c + (hi - c) * k));
  } else {
    const c = s.getValueForPixel(p);
    setRange(chart, id, c - (c - s.min) * k, c + (s.max - c) * k);
  }
}

function panAxis(chart, id, dpx) {
  const s = chart.scales[id];
  if (!s) return;
  const horiz = s.isHorizontal();
  const a = horiz ? s.left : s.top;
  const v0 = s.getValueForPixel(a), v1 = s.getValueForPixel(a - dpx);
  if (s.type === 'logarithmic') {
    const r = v1 / v0;
    setRange(chart, id, s.min * r, s.max * r);
  } else setRange(chart, id, s.min + (v1 - v0), s.max + (v1 - v0));
}

// After a zoom or pan of `chart`, the other charts of its link group take its x range.
function propagate(chart) {
  const g = chart.$hsu && chart.$hsu.link && LINKS.get(chart.$hsu.link);
  chart.update('none');
  if (!g) return;
  const x = chart.scales.x;
  for (const other of g) {
    if (other === chart || !other.canvas || !other.canvas.isConnected) continue;
    setRange(other, 'x', x.min, x.max);
    other.update('none');
  }
}

// The chart's scales back to their original limits (no update; resetZoom also does its links).
function resetZoomOnly(chart) {
  const orig = chart.$hsu.orig;
  for (const id of Object.keys(chart.options.scales)) {
    const o = chart.options.scales[id];
    if (!orig[id]) continue;
    if (orig[id].min === undefined) delete o.min; else o.min = orig[id].min;
    if (orig[id].max === undefined) delete o.max; else o.max = orig[id].max;
  }
}

export function resetZoom(chart) {
  resetZoomOnly(chart);
  const g = chart.$hsu.link && LINKS.get(chart.$hsu.link);
  chart.update('none');
  if (g) for (const other of g) if (other !== chart && other.$hsu) { resetZoomOnly(other); other.update('none'); }
}

function attachZoom(chart, canvas) {
  canvas.addEventListener('wheel', (ev) => {
    ev.preventDefault();
    const k = ev.deltaY < 0 ? 0.8 : 1.25;
    const r = canvas.getBoundingClientRect();
    for (const id of axesOf(chart)) zoomAxis(chart, id, k, chart.scales[id].isHorizontal() ? ev.clientX - r.left : ev.clientY - r.top);
    propagate(chart);
  }, { passive: false });
  let drag = null;
  canvas.addEventListener('pointerdown', (ev) => { drag = { x: ev.clientX, y: ev.clientY }; canvas.setPointerCapture(ev.pointerId); });
  canvas.addEventListener('pointermove', (ev) => {
    if (!drag) return;
    const dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
    if (Math.abs(dx) + Math.abs(dy) < 3) return;
    drag = { x: ev.clientX, y: ev.clientY };
    for (const id of axesOf(chart)) panAxis(chart, id, chart.scales[id].isHorizontal() ? dx : dy);
    propagate(chart);
  });
  const end = () => { drag = null; };
  canvas.addEventListener('pointerup', end);
  canvas.addEventListener('pointercancel', end);
  canvas.addEventListener('dblclick', () => resetZoom(chart));
}

// The figure as an SVG document, from Chart.js's laid-out scales and elements: axes with their
// ticks and titles, a polyline per line dataset, circles for points, rectangles for bars.
export function chartSvg(chart) {
  const W = chart.width, H = chart.height;
  const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]));
  const out = [`<svg xmlns="http://www.w3.org/2000/svg" width="${W}" height="${H}" viewBox="0 0 ${W} ${H}" font-family="DejaVu Sans, sans-serif" font-size="11">`,
    `<rect width="${W}" height="${H}" fill="#fff"/>`];
  const area = chart.chartArea;
  out.push(`<defs><clipPath id="area"><rect x="${area.left}" y="${area.top}" width="${area.right - area.left}" height="${area.bottom - area.top}"/></clipPath></defs>`);
  for (const s of Object.values(chart.scales)) {
    const horiz = s.isHorizontal();
    out.push(horiz ? `<line x1="${s.left}" y1="${s.top}" x2="${s.right}" y2="${s.top}" stroke="#555"/>`
      : `<line x1="${s.position === 'right' ? s.left : s.right}" y1="${s.top}" x2="${s.position === 'right' ? s.left : s.right}" y2="${s.bottom}" stroke="#555"/>`);
    (s.ticks || []).forEach((t, i) => {
      const p = s.getPixelForTick(i);
      const txt = t.label === undefined ? '' : Array.isArray(t.label) ? t.label.join(' ') : t.label;
      if (horiz) out.push(`<line x1="${p}" y1="${s.top}" x2="${p}" y2="${s.top + 4}" stroke="#555"/><text x="${p}" y="${s.top + 15}" text-anchor="middle">${esc(txt)}</text>`);
      else {
        const xr = s.position === 'right' ? s.left + 6 : s.right - 6;
        out.push(`<text x="${xr}" y="${p + 4}" text-anchor="${s.position === 'right' ? 'start' : 'end'}">${esc(txt)}</text>`);
        if (s.position !== 'right' && s.id === 'y') out.push(`<line x1="${area.left}" y1="${p}" x2="${area.right}" y2="${p}" stroke="#e6e6e6"/>`);
      }
    });
    const title = s.options.title && s.options.title.display ? s.options.title.text : '';
    if (title) {
      out.push(horiz ? `<text x="${(s.left + s.right) / 2}" y="${s.bottom - 2}" text-anchor="middle">${esc(title)}</text>`
        : `<text transform="translate(${s.position === 'right' ? s.right - 4 : s.left + 12},${(s.top + s.bottom) / 2}) rotate(-90)" text-anchor="middle">${esc(title)}</text>`);
    }
  }
  out.push('<g clip-path="url(#area)">');
  chart.data.datasets.forEach((ds, i) => {
    const meta = chart.getDatasetMeta(i);
    if (meta.hidden || !chart.isDatasetVisible(i)) return;
    const col = esc(Array.isArray(ds.borderColor) ? ds.borderColor[0] : ds.borderColor || ds.backgroundColor || '#333');
    const fillc = (k) => esc(Array.isArray(ds.backgroundColor) ? ds.backgroundColor[k] : ds.backgroundColor || col);
    if (meta.type === 'bar') {
      meta.data.forEach((e, k) => {
        const p = e.getProps(['x', 'y', 'base', 'width'], true);
        out.push(`<rect x="${p.x - p.width / 2}" y="${Math.min(p.y, p.base)}" width="${p.width}" height="${Math.abs(p.base - p.y)}" fill="${fillc(k)}"/>`);
      });
      return;
    }
    const pts = meta.data.map((e) => e.getProps(['x', 'y'], true)).filter((p) => Number.isFinite(p.x) && Number.isFinite(p.y));
    const line = ds.showLine !== false && (meta.type === 'line' || ds.showLine);
    if (line && pts.length > 1) {
      out.push(`<polyline fill="none" stroke="${col}" stroke-width="${ds.borderWidth || 1.5}"${ds.borderDash && ds.borderDash.length ? ` stroke-dasharray="${ds.borderDash.join(' ')}"` : ''} points="${pts.map((p) => `${p.x.toFixed(1)},${p.y.toFixed(1)}`).join(' ')}"/>`);
    }
    const r = ds.pointRadius === undefined ? (line ? 0 : 2) : ds.pointRadius;
    if (r > 0) for (const p of pts) out.push(`<circle cx="${p.x.toFixed(1)}" cy="${p.y.toFixed(1)}" r="${r}" fill="${fillc(0)}"/>`);
  });
  out.push('</g>');
  // Legend: the visible datasets, at most 20 rows.
  const vis = chart.data.datasets.map((d, i) => [d, i]).filter(([, i]) => chart.isDatasetVisible(i)).slice(0, 20);
  vis.forEach(([d], k) => {
    const col = esc(Array.isArray(d.backgroundColor) ? d.backgroundColor[0] : d.borderColor || d.backgroundColor || '#333');
    out.push(`<rect x="${area.right - 150}" y="${area.top + 4 + 13 * k}" width="10" height="10" fill="${col}"/><text x="${area.right - 136}" y="${area.top + 13 + 13 * k}">${esc(d.label || '')}</text>`);
  });
  out.push('</svg>');
  return out.join('\n');
}

// The figure as a PNG (white background: the canvas itself is transparent).
export function chartPng(chart) {
  const c = document.createElement('canvas');
  c.width = chart.canvas.width; c.height = chart.canvas.height;
  const g = c.getContext('2d');
  g.fillStyle = '#fff'; g.fillRect(0, 0, c.width, c.height);
  g.drawImage(chart.canvas, 0, 0);
  return c.toDataURL('image/png');
}

function dataUrlToBlob(url) {
  const [head, b64] = url.split(',');
  const bin = atob(b64);
  const a = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) a[i] = bin.charCodeAt(i);
  return new Blob([a], { type: head.replace(/^data:|;base64$/g, '') });
}

// The data table of a figure: one row per point (dataset, x, y), rendered when opened, at
// most MAX_ROWS rows (the full data is in the job's CSV and JSON downloads).
const MAX_ROWS = 3000;
function dataTable(chart, meta) {
  const det = el('details', { class: 'chart-data' }, el('summary', { text: 'Data table' }));
  det.addEventListener('toggle', () => {
    if (!det.open || det.querySelector('table')) return;
    const rows = [];
    const labels = chart.data.labels;
    chart.data.datasets.forEach((ds) => {
      ds.data.forEach((p, k) => {
        if (rows.length >= MAX_ROWS) return;
        const x = p && typeof p === 'object' ? p.x : labels ? labels[k] : k;
        const y = p && typeof p === 'object' ? p.y : p;
        rows.push([ds.label || '', x, y]);
      });
    });
    const total = chart.data.datasets.reduce((n, ds) => n + ds.data.length, 0);
    add(det, el('div', { class: 'table-wrap small-table', tabindex: 0, role: 'region', 'aria-label': `data of ${meta.title}` },
      el('table', { class: 'grid' }, el('thead', {}, el('tr', {}, el('th', { scope: 'col', text: 'series' }),
        el('th', { scope: 'col', text: axisText(meta.x) || 'x' }), el('th', { scope: 'col', text: axisText(meta.y) || 'y' }))),
      el('tbody', {}, rows.map(([s, x, y]) => el('tr', {}, el('td', { text: s }), el('td', { class: 'num', text: fmt(x) }), el('td', { class: 'num', text: fmt(y) })))))),
    total > rows.length ? el('p', { class: 'muted', text: `The first ${rows.length} of ${total} points; Download CSV or JSON has all of them.` }) : null);
  });
  return det;
}

// meta: {name, title, x: {label, unit}, y: {label, unit}, y2: {label, unit}, zoom: 'x'|'xy',
//        link: group name (shared x range), runs(ds, index): extra tooltip lines}
export function make(canvas, config, meta = {}) {
  if (!chartAvailable()) {
    canvas.replaceWith(el('p', { class: 'error', text:
      'Chart.js is not loaded (javascript/chart.js/chart.min.js): install Debian\'s libjs-chart.js; hsusimd serves /usr/share/javascript at /javascript/ (--javascript-dir).' }));
    return null;
  }
  config.options = config.options || {};
  const o = config.options;
  o.animation = false;
  o.responsive = true;
  o.maintainAspectRatio = false;
  o.scales = o.scales || {};
  if (meta.x && o.scales.x) o.scales.x.title = { display: true, text: axisText(meta.x) };
  if (meta.y && o.scales.y) o.scales.y.title = { display: true, text: axisText(meta.y) };
  if (meta.y2 && o.scales.y2) o.scales.y2.title = { display: true, text: axisText(meta.y2) };
  o.plugins = o.plugins || {};
  const unitOfAxis = (id) => (id && id.startsWith('y2') ? meta.y2 : id && id.startsWith('y') ? meta.y : meta.x) || {};
  o.plugins.tooltip = {
    ...(o.plugins.tooltip || {}),
    callbacks: {
      label: (ctx) => {
        const ds = ctx.dataset;
        const yu = unitOfAxis(ds.yAxisID || 'y');
        const p = ctx.raw;
        if (p && typeof p === 'object' && 'x' in p) {
          return `${ds.label}: ${meta.x ? meta.x.label : 'x'} ${fmt(p.x)} ${showUnit(meta.x && meta.x.unit)}, ${yu.label || 'y'} ${fmt(p.y)} ${showUnit(yu.unit)}`.replace(/\s+,/g, ',');
        }
        return `${ds.label}: ${fmt(ctx.parsed.y)} ${showUnit(yu.unit)}`;
      },
      afterLabel: meta.runs ? (ctx) => meta.runs(ctx.dataset, ctx.dataIndex) : undefined,
    },
  };
  // A tooltip over 35 loops of 600 points searches only the nearest point, not all.
  o.interaction = o.interaction || { mode: 'nearest', intersect: false, axis: 'xy' };
  const chart = new window.Chart(canvas.getContext('2d'), config);
  const orig = {};
  for (const [id, s] of Object.entries(o.scales)) orig[id] = { min: s.min, max: s.max };
  chart.$hsu = { ...meta, orig };
  if (meta.link) {
    if (!LINKS.has(meta.link)) LINKS.set(meta.link, new Set());
    const g = LINKS.get(meta.link);
    for (const c of [...g]) if (!c.canvas || !c.canvas.isConnected) g.delete(c);
    g.add(chart);
  }
  attachZoom(chart, canvas);
  const fig = canvas.closest('figure');
  const tools = fig && fig.querySelector('.chart-tools');
  const name = meta.name || canvas.dataset.chart || 'figure';
  if (tools) {
    const btn = (action, text, fn, aria) => el('button', { type: 'button', class: 'small', dataset: { action }, 'aria-label': aria || undefined, onclick: fn }, text);
    add(tools,
      btn('zoom-in', '+', () => { for (const id of axesOf(chart)) zoomAxis(chart, id, 0.8); propagate(chart); }, 'zoom in'),
      btn('zoom-out', '−', () => { for (const id of axesOf(chart)) zoomAxis(chart, id, 1.25); propagate(chart); }, 'zoom out'),
      btn('reset', 'Reset zoom', () => resetZoom(chart)),
      btn('png', 'PNG', () => { const u = URL.createObjectURL(dataUrlToBlob(chartPng(chart))); const a = el('a', { href: u, download: `${name}.png` }); document.body.append(a); a.click(); setTimeout(() => { URL.revokeObjectURL(u); a.remove(); }, 1000); }, `download ${meta.title || name} as PNG`),
      btn('svg', 'SVG', () => download(`${name}.svg`, chartSvg(chart), 'image/svg+xml'), `download ${meta.title || name} as SVG`));
    add(fig, dataTable(chart, { ...meta, title: meta.title || name }));
  }
  return chart;
}
