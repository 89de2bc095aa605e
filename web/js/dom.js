// dom.js: small DOM helpers and number formatting (units: units.js, from the schema and the
// result's `units` member, never from a field's name).

export function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k === 'class') e.className = v;
    else if (k === 'text') e.textContent = v;
    else if (k.startsWith('on') && typeof v === 'function') e.addEventListener(k.slice(2), v);
    else if (k === 'dataset') Object.assign(e.dataset, v);
    else e.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children.flat()) {
    if (c === undefined || c === null || c === false) continue;
    e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return e;
}

export function clear(node) { while (node.firstChild) node.removeChild(node.firstChild); return node; }

// Numbers as the engineer reads them: 5 significant digits, exponent when far from 1.
export function fmt(v) {
  if (v === null || v === undefined) return '–';
  if (typeof v === 'boolean') return v ? 'yes' : 'no';
  if (typeof v !== 'number') return String(v);
  if (!Number.isFinite(v)) return String(v);
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (Number.isInteger(v) && a < 1e7) return String(v);
  if (a >= 1e6 || a < 1e-3) return v.toExponential(4);
  const p = v.toPrecision(5);
  const r = Number(p);
  // 0.99999999 stays "1.0000": a value rounded to an integer must not look exact.
  return Number.isInteger(r) && !Number.isInteger(v) && !p.includes('e') ? p : r.toString();
}

export function fmtTime(iso) {
  if (!iso) return '–';
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? iso : d.toLocaleString();
}

export function label(name) { return name.replace(/_/g, ' '); }

export function statusBadge(status) {
  return el('span', { class: `badge st-${status}`, text: status });
}

export function progressBar(p, status) {
  const v = status === 'successful' ? 100 : Math.max(0, Math.min(100, Number(p) || 0));
  return el('div', { class: 'progress', title: `${v.toFixed(0)} %` },
    el('div', { class: `bar st-${status}`, style: `width:${v}%` }));
}

// Save text as a file in the browser (works with a bearer token, unlike a plain link).
export function download(name, text, type) {
  const blob = new Blob([text], { type });
  const a = el('a', { href: URL.createObjectURL(blob), download: name });
  document.body.append(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
}

export function errorBox(err) {
  const p = err && err.problem;
  return el('div', { class: 'error', role: 'alert' },
    el('strong', { text: err && err.status ? `HTTP ${err.status}: ` : 'Error: ' }),
    (p && (p.detail || p.title)) || String(err && err.message || err));
}

// parent.append without the null/false children that conditional markup produces.
export function add(parent, ...kids) {
  parent.append(...kids.flat().filter((k) => k !== null && k !== undefined && k !== false));
  return parent;
}
