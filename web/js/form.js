// form.js: a submission form for any process, generated from the input schema the server
// publishes (GET /processes/{id}: OGC process description, one JSON Schema per input).
//
// A field left empty is not sent, so the server applies its default (shown as the
// placeholder). Numbers are sent as typed: the server validates, and each error of a 400
// (an "errors" array of {pointer, message}, RFC 9457) is shown at the field whose JSON Pointer
// it names (or at the nearest enclosing field). "Edit as JSON" shows the inputs document the
// form would send, for inputs a form is clumsy at (rig data, vehicle lists).

import * as api from './api.js';
import { el, add, clear, unitOf, label, errorBox } from './dom.js';

function unitFromSchema(s, name) {
  if (!s) return '';
  const u = s['x-unit'] ?? s.unit ?? s['x-units'] ?? s.units;
  if (typeof u === 'string') return u;
  // hsusimd writes the unit at the end of the description: "... Unit: N s/m."
  const m = /\bUnits?:\s*(.+?)\.?\s*$/.exec(s.description || '');
  if (m) return m[1];
  return '';
}

// Parameter sets from GET /parameter-sets (presets and stored ones), for the form's selectors.
let SETS = [];
let PRESET_IDS = new Set();

function typesOf(s) {
  if (!s) return [];
  if (Array.isArray(s.type)) return s.type;
  return s.type ? [s.type] : [];
}

// Variants distinguished by a `type` member with one allowed value.
function variantTag(v) {
  const t = v && v.properties && v.properties.type;
  if (!t) return null;
  if (t.const !== undefined) return t.const;
  if (Array.isArray(t.enum) && t.enum.length === 1) return t.enum[0];
  return null;
}

function numberOrList(text) {
  const s = text.trim();
  if (s === '') return undefined;
  if (/^[[{"]/.test(s) || s === 'true' || s === 'false' || s === 'null') {
    try { return JSON.parse(s); } catch (e) { return s; }
  }
  if (s.includes(',') || /\s/.test(s)) {
    return s.split(/[\s,]+/).filter(Boolean).map((x) => (Number.isNaN(Number(x)) ? x : Number(x)));
  }
  return Number.isNaN(Number(s)) ? s : Number(s);
}

// One field; returns {node, read, set}. read() gives the value to send, or undefined.
function field(name, schema, pointer, depth) {
  schema = schema || {};
  const wrap = el('div', { class: 'field', dataset: { pointer } });
  const errSlot = el('div', { class: 'field-error', role: 'alert' });
  const title = schema.title && schema.title !== name ? schema.title : label(name);
  const unit = unitFromSchema(schema, name);
  const help = schema.description ? el('div', { class: 'help', text: schema.description }) : null;
  const id = `f${pointer.replace(/[^a-zA-Z0-9]/g, '_')}`;
  const lab = el('label', { for: id }, el('span', { class: 'fname', text: title }),
    unit ? el('span', { class: 'unit', text: ` [${unit}]` }) : null);
  const variants = schema.oneOf || schema.anyOf;
  const types = typesOf(schema);

  // Objects in variants (excitation, road, suspension): a select for `type`, then its fields.
  if (Array.isArray(variants) && variants.length && variants.every((v) => variantTag(v) !== null)) {
    const sel = el('select', { id, name: pointer }, el('option', { value: '', text: '(default)' }),
      variants.map((v) => el('option', { value: variantTag(v), text: variantTag(v) })));
    const holder = el('div', { class: 'subfields' });
    let current = null;
    const draw = () => {
      clear(holder);
      const v = variants.find((x) => String(variantTag(x)) === sel.value);
      current = v ? objectFields(v, pointer, depth + 1, ['type']) : null;
      if (current) add(holder, current.node);
    };
    sel.addEventListener('change', draw);
    add(wrap, el('fieldset', {}, el('legend', {}, lab), help, el('div', { class: 'row' }, el('span', { text: 'type ' }), sel), holder, errSlot));
    return {
      node: wrap,
      read: () => {
        if (!sel.value) return undefined;
        const o = current ? current.read() || {} : {};
        return { type: sel.value, ...o };
      },
      set: (v) => {
        if (v && typeof v === 'object' && v.type !== undefined) { sel.value = v.type; draw(); if (current) current.set(v); }
      },
    };
  }
  if (types.includes('object') && schema.properties) {
    const inner = objectFields(schema, pointer, depth + 1, []);
    const det = el('details', { open: depth < 1 && Object.keys(schema.properties).length <= 8 });
    add(det, el('summary', {}, lab), help, inner.node, errSlot);
    add(wrap, det);
    return { node: wrap, read: inner.read, set: inner.set };
  }
  let input;
  let read;
  let set;
  if (types.includes('boolean') && types.length === 1) {
    input = el('select', { id, name: pointer }, el('option', { value: '', text: `(default${schema.default !== undefined ? `: ${schema.default}` : ''})` }),
      el('option', { value: 'true', text: 'true' }), el('option', { value: 'false', text: 'false' }));
    read = () => (input.value === '' ? undefined : input.value === 'true');
    set = (v) => { input.value = v === undefined ? '' : String(!!v); };
  } else if (Array.isArray(schema.enum)) {
    input = el('select', { id, name: pointer }, el('option', { value: '', text: `(default${schema.default !== undefined ? `: ${schema.default}` : ''})` }),
      schema.enum.map((v) => el('option', { value: String(v), text: String(v) })));
    read = () => {
      if (input.value === '') return undefined;
      const v = schema.enum.find((x) => String(x) === input.value);
      return v === undefined ? input.value : v;
    };
    set = (v) => { input.value = v === undefined ? '' : String(v); };
  } else if (name === 'parameter_set' && types.includes('string') && SETS.length) {
    // Stored parameter sets (not the presets) to start from, any kind: the server checks it.
    const stored = SETS.filter((x) => !PRESET_IDS.has(x.id));
    input = el('select', { id, name: pointer }, el('option', { value: '', text: stored.length ? '(none)' : '(no stored sets)' }),
      stored.map((x) => el('option', { value: x.id, text: `${x.name || x.id} (${x.kind}, ${x.id})` })));
    read = () => (input.value === '' ? undefined : input.value);
    set = (v) => { input.value = v === undefined ? '' : String(v); };
  } else if ((types.includes('number') || types.includes('integer') || types.includes('string') || types.includes('array') || types.length === 0) &&
             !(types.includes('array') && schema.items && typesOf(schema.items).includes('object'))) {
    const ph = schema.default !== undefined ? (Array.isArray(schema.default) ? schema.default.join(', ') : String(schema.default)) : '';
    const isList = types.includes('array') || (Array.isArray(variants) && variants.some((v) => typesOf(v).includes('array')));
    input = el('input', { id, name: pointer, type: 'text', placeholder: ph, autocomplete: 'off', spellcheck: 'false',
      inputmode: types.includes('string') ? undefined : 'decimal', title: isList ? 'one number, or numbers separated by commas' : undefined });
    read = () => {
      if (types.length === 1 && types[0] === 'string') return input.value === '' ? undefined : input.value;
      return numberOrList(input.value);
    };
    set = (v) => { input.value = v === undefined ? '' : Array.isArray(v) ? v.join(', ') : typeof v === 'object' ? JSON.stringify(v) : String(v); };
  } else {
    input = el('textarea', { id, name: pointer, rows: 3, placeholder: schema.default !== undefined ? JSON.stringify(schema.default) : 'JSON', spellcheck: 'false' });
    read = () => {
      const s = input.value.trim();
      if (!s) return undefined;
      try { return JSON.parse(s); } catch (e) { return s; }
    };
    set = (v) => { input.value = v === undefined ? '' : JSON.stringify(v, null, 1); };
  }
  // Limits as published (OpenAPI 3.0 style: boolean exclusiveMinimum; or draft 2020-12: numbers).
  const limits = [];
  const lo = typeof schema.exclusiveMinimum === 'number' ? ['>', schema.exclusiveMinimum]
    : typeof schema.minimum === 'number' ? [schema.exclusiveMinimum === true ? '>' : '≥', schema.minimum] : null;
  const hi = typeof schema.exclusiveMaximum === 'number' ? ['<', schema.exclusiveMaximum]
    : typeof schema.maximum === 'number' ? [schema.exclusiveMaximum === true ? '<' : '≤', schema.maximum] : null;
  if (lo) limits.push(`${lo[0]} ${lo[1]}`);
  if (hi) limits.push(`${hi[0]} ${hi[1]}`);
  add(wrap, lab, el('div', { class: 'control' }, input, limits.length ? el('span', { class: 'limits', text: limits.join(', ') }) : null), help, errSlot);
  const defaultPh = input.getAttribute('placeholder');
  // A preset's value shown as the placeholder (what an empty field will be).
  const hint = (v) => {
    if (input.tagName !== 'INPUT') return;
    if (v === undefined) { if (defaultPh === null) input.removeAttribute('placeholder'); else input.setAttribute('placeholder', defaultPh); return; }
    input.setAttribute('placeholder', Array.isArray(v) ? v.join(', ') : typeof v === 'object' ? JSON.stringify(v) : String(v));
  };
  return { node: wrap, read, set, hint, input };
}

function objectFields(schema, pointer, depth, skip) {
  const node = el('div', { class: 'object' });
  const kids = [];
  const props = schema.properties || {};
  // `preset` first: a base to start from, then overrides.
  const names = Object.keys(props).filter((n) => !skip.includes(n));
  names.sort((a, b) => (b === 'preset') - (a === 'preset'));
  for (const n of names) {
    const f = field(n, props[n], `${pointer}/${n}`, depth);
    kids.push([n, f]);
    node.append(f.node);
  }
  // Choosing a preset shows its values (from GET /parameter-sets) as the fields' placeholders.
  const preset = kids.find(([n]) => n === 'preset');
  if (preset && preset[1].input) {
    const show = () => {
      const set = SETS.find((x) => x.id === preset[1].input.value || (x.name === preset[1].input.value && PRESET_IDS.has(x.id)));
      const vals = (set && set.values) || {};
      for (const [n, f] of kids) if (n !== 'preset' && f.hint) f.hint(set ? vals[n] : undefined);
    };
    preset[1].input.addEventListener('change', show);
  }
  return {
    node,
    read: () => {
      const o = {};
      for (const [n, f] of kids) { const v = f.read(); if (v !== undefined) o[n] = v; }
      return Object.keys(o).length ? o : undefined;
    },
    set: (v) => { for (const [n, f] of kids) f.set(v ? v[n] : undefined); },
  };
}

// Shows each error at the field whose pointer is the longest prefix of the error's pointer.
export function showErrors(form, errors) {
  form.querySelectorAll('.field.invalid').forEach((f) => f.classList.remove('invalid'));
  form.querySelectorAll('.field-error').forEach((e) => { e.textContent = ''; });
  const fields = [...form.querySelectorAll('.field[data-pointer]')];
  const unplaced = [];
  for (const e of errors || []) {
    const p = e.pointer || e.field || '';
    let best = null;
    for (const f of fields) {
      const fp = f.dataset.pointer;
      if ((p === fp || p.startsWith(`${fp}/`)) && (!best || fp.length > best.dataset.pointer.length)) best = f;
    }
    if (!best) { unplaced.push(e); continue; }
    best.classList.add('invalid');
    const slot = [...best.querySelectorAll('.field-error')].pop();
    slot.textContent = (slot.textContent ? `${slot.textContent}; ` : '') + `${e.message}${p !== best.dataset.pointer ? ` (${p})` : ''}`;
    for (let d = best.closest('details'); d; d = d.parentElement && d.parentElement.closest('details')) d.open = true;
  }
  const first = form.querySelector('.field.invalid');
  if (first) first.scrollIntoView({ block: 'center' });
  return unplaced;
}

export async function runPaperStudy(nav) {
  const st = await api.execute('hsu-sweep', { series: true }, ['paper']);
  nav(`#/jobs/${encodeURIComponent(st.jobID)}`);
}

export async function renderSubmit(root, processId, nav, processes) {
  clear(root);
  const chooser = el('select', { id: 'process-select', 'aria-label': 'process' },
    (processes || []).map((p) => el('option', { value: p.id, text: `${p.id}${p.title ? ` — ${p.title}` : ''}` })));
  chooser.value = processId;
  chooser.addEventListener('change', () => nav(`#/submit/${encodeURIComponent(chooser.value)}`));
  add(root, el('h1', { text: 'Submit a job' }), el('div', { class: 'row' }, el('label', {}, 'Process ', chooser)));
  let desc;
  try { desc = await api.get(`/processes/${encodeURIComponent(processId)}`); } catch (e) { add(root, errorBox(e)); return; }
  try {
    const ps = await api.get('/parameter-sets');
    SETS = (ps && (ps.parameter_sets || ps.sets || ps)) || [];
    if (!Array.isArray(SETS)) SETS = [];
    // Presets are the read-only entries: flagged, or named by a preset enum of the schema.
    const enums = new Set();
    JSON.stringify(desc, (k, v) => { if (k === 'preset' && v && Array.isArray(v.enum)) v.enum.forEach((x) => enums.add(x)); return v; });
    PRESET_IDS = new Set(SETS.filter((x) => x.preset === true || x.read_only === true || x.readOnly === true || enums.has(x.id)).map((x) => x.id));
  } catch (e) { SETS = []; PRESET_IDS = new Set(); }
  if (desc.description) add(root, el('p', { class: 'muted', text: desc.description }));
  const top = el('div', { class: 'form-errors', id: 'form-errors', role: 'alert' });
  const inputs = desc.inputs || {};
  const fields = [];
  const fieldsBox = el('div', { class: 'fields' });
  for (const [name, def] of Object.entries(inputs)) {
    const s = def.schema || def;
    const f = field(name, { ...s, title: def.title || s.title, description: def.description || s.description }, `/inputs/${name}`, 0);
    fields.push([name, f]);
    fieldsBox.append(f.node);
  }
  const readAll = () => {
    const o = {};
    for (const [n, f] of fields) { const v = f.read(); if (v !== undefined) o[n] = v; }
    return o;
  };
  const tags = el('input', { id: 'tags', name: 'tags', placeholder: 'comma-separated', value: 'dashboard' });
  const json = el('textarea', { id: 'inputs-json', rows: 16, spellcheck: 'false', class: 'json' });
  const jsonBox = el('div', { class: 'json-box', hidden: true },
    el('p', { class: 'muted', text: 'The inputs object as it will be sent. Editing it here replaces the form.' }), json);
  let jsonMode = false;
  const toggle = el('button', { type: 'button', id: 'toggle-json' }, 'Edit as JSON');
  toggle.addEventListener('click', () => {
    jsonMode = !jsonMode;
    if (jsonMode) json.value = JSON.stringify(readAll(), null, 2);
    else {
      try { const v = JSON.parse(json.value || '{}'); for (const [n, f] of fields) f.set(v[n]); } catch (e) { /* keep the form */ }
    }
    jsonBox.hidden = !jsonMode;
    fieldsBox.hidden = jsonMode;
    toggle.textContent = jsonMode ? 'Back to the form' : 'Edit as JSON';
  });
  const submit = el('button', { type: 'submit', id: 'submit-job', class: 'primary' }, 'Submit');
  const form = el('form', { id: 'job-form', dataset: { process: processId }, novalidate: true },
    top, fieldsBox, jsonBox,
    el('div', { class: 'row' }, el('label', {}, 'Tags ', tags)),
    el('div', { class: 'row actions' }, submit, toggle,
      processId === 'hsu-sweep' ? el('button', { type: 'button', id: 'paper-study-form', onclick: async () => {
        try { await runPaperStudy(nav); } catch (e) { top.replaceChildren(errorBox(e)); }
      } }, "Run the paper's study (35 runs with loops)") : null));
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    top.replaceChildren();
    let body;
    if (jsonMode) {
      try { body = JSON.parse(json.value || '{}'); } catch (e) { add(top, el('div', { class: 'error', text: `The JSON does not parse: ${e.message}` })); return; }
    } else body = readAll();
    const tagList = tags.value.split(',').map((t) => t.trim()).filter(Boolean);
    submit.disabled = true;
    try {
      const st = await api.execute(processId, body, tagList);
      nav(`#/jobs/${encodeURIComponent(st.jobID)}`);
    } catch (e) {
      const errs = (e.problem && e.problem.errors) || [];
      add(top, errorBox(e));
      if (errs.length) {
        const unplaced = jsonMode ? errs : showErrors(form, errs);
        if (unplaced.length) add(top, el('ul', {}, unplaced.map((x) => el('li', { text: `${x.pointer || ''}: ${x.message}` }))));
      }
    } finally { submit.disabled = false; }
  });
  add(root, form);
}
