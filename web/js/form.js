// form.js: a submission form for any process, generated from the input schema the server
// publishes (GET /processes/{id}: OGC process description, one JSON Schema per input).
//
// A field left empty is not sent, so the server applies its default (shown as the
// placeholder). A parameter object with presets (unit, vehicle, suspension) starts from its
// default preset, whose values are the placeholders: overriding one field sends
// {"preset": <default>, field: value}, so the other fields keep the preset's values.
// Numbers may be typed with an engineering unit ("2 mm^2", "20 bar", "1.3 GPa", "15 kN"):
// they are converted to the field's SI unit before submission (units.js) and the value sent
// is shown beside the field; text that is no number says so at the field before anything is
// sent. The server validates the rest: each error of a 400 (an "errors" array of {pointer,
// message}, RFC 9457) is shown at the field whose JSON Pointer it names (or at the nearest
// enclosing field). "Edit as JSON" shows the inputs document the form would send.

import * as api from './api.js';
import { el, add, clear, label, errorBox, fmt } from './dom.js';
import { schemaUnit, parseQuantities, showUnit, unitsFor } from './units.js';
import { storeButton, KIND_OF_INPUT } from './sets.js';

// Parameter sets from GET /parameter-sets (presets and stored ones), for the form's selectors.
let SETS = [];
let PRESET_IDS = new Set();
// Per form: the SI unit of each unit field by name (for calibration bounds, "unit of the
// field"), and the client-side errors of the last read ({pointer, message}).
let UNIT_FIELDS = {};
let READ_ERRORS = [];

// Processes whose result pages draw plots from `series`: the form turns series on for them.
const PLOTTED = new Set(['hsu-sine', 'hsu-sweep', 'ride', 'ride-compare', 'hsu-validate']);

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

let idSeq = 0;
function fieldId(pointer) { return `f${pointer.replace(/[^a-zA-Z0-9]/g, '_')}_${++idSeq}`; }

// The preset an absent parameter object takes: the schema's default {"preset": X}, else the
// preset the description names ("absent: preset X"), if it is one of the enum's values.
function defaultPresetOf(schema, enumValues) {
  const d = schema && schema.default;
  if (d && typeof d === 'object' && typeof d.preset === 'string') return d.preset;
  const m = /absent:\s*(?:preset\s+)?`?([\w.-]+)`?/i.exec((schema && schema.description) || '');
  if (m && (!enumValues || enumValues.includes(m[1]))) return m[1];
  return '';
}

// Marks a field's input as invalid (or valid) with its message, for eyes and screen readers.
function setFieldError(wrap, input, errSlot, message) {
  errSlot.textContent = message || '';
  wrap.classList.toggle('invalid', !!message);
  if (input) {
    if (message) input.setAttribute('aria-invalid', 'true'); else input.removeAttribute('aria-invalid');
  }
}

function describedBy(...nodes) {
  return nodes.filter(Boolean).map((n) => n.id).join(' ') || undefined;
}

// One field; returns {node, read, set, hint, input}. read() gives the value to send, or
// undefined; a value that cannot be read is reported in READ_ERRORS and at the field.
// opts: {required, inPreset (an enclosing object starts from a preset), processId}.
function field(name, schema, pointer, depth, opts = {}) {
  schema = schema || {};
  const wrap = el('div', { class: 'field', dataset: { pointer } });
  const id = fieldId(pointer);
  const errSlot = el('div', { class: 'field-error', id: `${id}-err`, role: 'alert' });
  const title = schema.title && schema.title !== name ? schema.title : label(name);
  let unit = schemaUnit(schema);
  if (/^unit of the field$/i.test(unit)) unit = UNIT_FIELDS[name] || '';
  const help = schema.description ? el('div', { class: 'help', id: `${id}-help`, text: schema.description.replace(/Unit: unit of the field\.?/, unit ? `Unit: ${unit} (the unit field's).` : '') }) : null;
  const required = !!opts.required;
  const lab = el('label', { for: id }, el('span', { class: 'fname', text: title }),
    unit ? el('span', { class: 'unit', text: ` [${showUnit(unit)}]` }) : null,
    required ? el('span', { class: 'req', title: 'required', text: ' *' }) : null);
  const variants = schema.oneOf || schema.anyOf;
  const types = typesOf(schema);

  // Objects in variants (excitation, road, suspension): a select for `type`, then its fields.
  if (Array.isArray(variants) && variants.length && variants.every((v) => variantTag(v) !== null)) {
    const none = required ? null
      : el('option', { value: '', text: opts.inPreset ? '(as the preset)' : schema.default !== undefined ? `(default: ${JSON.stringify(schema.default)})` : '(none)' });
    const sel = el('select', { id, name: pointer, required: required || undefined, 'aria-describedby': describedBy(help, errSlot) }, none,
      variants.map((v) => el('option', { value: variantTag(v), text: variantTag(v) })));
    const holder = el('div', { class: 'subfields' });
    let current = null;
    const draw = () => {
      clear(holder);
      const v = variants.find((x) => String(variantTag(x)) === sel.value);
      current = v ? objectFields(v, pointer, depth + 1, ['type'], { inPreset: opts.inPreset, processId: opts.processId }) : null;
      if (current) add(holder, current.node);
    };
    sel.addEventListener('change', draw);
    draw();
    add(wrap, el('fieldset', {}, el('legend', {}, lab), help, el('div', { class: 'row' }, el('label', { for: id, text: 'type' }), sel), holder, errSlot));
    return {
      node: wrap,
      input: sel,
      read: () => {
        if (!sel.value) return undefined;
        const o = current ? current.read() || {} : {};
        return { type: sel.value, ...o };
      },
      set: (v) => {
        if (v && typeof v === 'object' && v.type !== undefined) { sel.value = v.type; draw(); if (current) current.set(v); } else if (!required) { sel.value = ''; draw(); }
      },
    };
  }
  if (types.includes('object') && schema.properties) {
    const inner = objectFields(schema, pointer, depth + 1, [], { inPreset: opts.inPreset, processId: opts.processId });
    const det = el('details', { open: depth < 1 || Object.keys(schema.properties).length <= 8 });
    add(det, el('summary', {}, lab), help, inner.node, errSlot);
    add(wrap, det);
    return { node: wrap, read: inner.read, set: inner.set };
  }
  // A list of parameter objects that start from presets (ride-compare's vehicles): one
  // sub-form per entry, each starting from the first preset, with add and remove buttons.
  if (types.includes('array') && schema.items && schema.items.properties && schema.items.properties.preset &&
      Array.isArray(schema.items.properties.preset.enum)) {
    return listField(name, schema, pointer, depth, { wrap, lab, help, errSlot, required, opts });
  }
  let input;
  let read;
  let set;
  let sentNote = null;
  if (types.includes('boolean') && types.length === 1) {
    input = el('select', { id, name: pointer }, el('option', { value: '', text: `(default${schema.default !== undefined ? `: ${schema.default}` : ''})` }),
      el('option', { value: 'true', text: 'true' }), el('option', { value: 'false', text: 'false' }));
    read = () => (input.value === '' ? undefined : input.value === 'true');
    set = (v) => { input.value = v === undefined ? '' : String(!!v); };
    // Plots need the series: on by default in the form for the processes that draw them.
    if (name === 'series' && depth === 0 && PLOTTED.has(opts.processId)) input.value = 'true';
  } else if (Array.isArray(schema.enum) && name !== 'preset') {
    input = el('select', { id, name: pointer }, required ? null : el('option', { value: '', text: `(default${schema.default !== undefined ? `: ${schema.default}` : ''})` }),
      schema.enum.map((v) => el('option', { value: String(v), text: String(v) })));
    read = () => {
      if (input.value === '') return undefined;
      const v = schema.enum.find((x) => String(x) === input.value);
      return v === undefined ? input.value : v;
    };
    set = (v) => { input.value = v === undefined ? '' : String(v); };
  } else if (name === 'preset' && Array.isArray(schema.enum)) {
    input = el('select', { id, name: pointer }, el('option', { value: '', text: '(none: every field given here)' }),
      schema.enum.map((v) => el('option', { value: String(v), text: String(v) })));
    read = () => (input.value === '' ? undefined : input.value);
    set = (v) => { input.value = v === undefined ? '' : String(v); };
  } else if (name === 'parameter_set' && types.includes('string')) {
    // Stored parameter sets (not the presets) to start from, any kind: the server checks it.
    const stored = SETS.filter((x) => !PRESET_IDS.has(x.id));
    input = el('select', { id, name: pointer }, el('option', { value: '', text: stored.length ? '(none)' : '(no stored sets)' }),
      stored.map((x) => el('option', { value: x.id, text: `${x.name || x.id} (${x.kind}, ${x.id})` })));
    read = () => (input.value === '' ? undefined : input.value);
    set = (v) => {
      if (v !== undefined && ![...input.options].some((o) => o.value === String(v))) input.append(el('option', { value: String(v), text: String(v) }));
      input.value = v === undefined ? '' : String(v);
    };
  } else if ((types.includes('number') || types.includes('integer') || types.includes('string') || types.includes('array') || types.length === 0) &&
             !(types.includes('array') && schema.items && typesOf(schema.items).includes('object'))) {
    const ph = schema.default !== undefined ? (Array.isArray(schema.default) ? schema.default.join(', ') : String(schema.default)) : '';
    const isList = types.includes('array') || (Array.isArray(variants) && variants.some((v) => typesOf(v).includes('array')));
    const isText = types.length === 1 && types[0] === 'string';
    sentNote = el('span', { class: 'sent', id: `${id}-sent`, 'aria-live': 'polite' });
    input = el('input', { id, name: pointer, type: 'text', placeholder: ph, autocomplete: 'off', spellcheck: 'false',
      inputmode: isText ? undefined : 'decimal', title: isList ? 'one number, or numbers separated by commas; a unit after the last applies to all' : undefined });
    // Typed text -> value, with the unit conversion; {error} when it is no number.
    const parse = () => {
      const s = input.value.trim();
      if (s === '') return { value: undefined };
      if (isText) return { value: input.value };
      if (/^[[{"]/.test(s) || s === 'true' || s === 'false' || s === 'null') {
        try { return { value: JSON.parse(s) }; } catch (e) { return { error: `not valid JSON: ${e.message}` }; }
      }
      const q = parseQuantities(s, unit, isList && (/[,;]/.test(s) || /\d\s+[-+.\d]/.test(s)));
      if (q.error) return q;
      if (types.includes('integer') && typeof q.value === 'number' && !Number.isInteger(q.value)) return { error: `not a whole number: "${s}"` };
      return q;
    };
    const note = () => {
      const q = parse();
      setFieldError(wrap, input, errSlot, q.error);
      const shown = q.error || q.value === undefined ? '' : Array.isArray(q.value) ? q.value.map(fmt).join(', ') : String(q.value);
      // "Shown as sent": the SI value when the text was converted or is not plain.
      const plain = !q.error && q.value !== undefined && String(input.value).trim() === shown;
      sentNote.textContent = shown && !plain ? `sent as ${shown}${unit ? ` ${showUnit(unit)}` : ''}` : '';
      return q;
    };
    input.addEventListener('change', note);
    read = () => {
      const q = note();
      if (q.error) { READ_ERRORS.push({ pointer, message: q.error }); return undefined; }
      return q.value;
    };
    set = (v) => { input.value = v === undefined ? '' : Array.isArray(v) ? v.join(', ') : typeof v === 'object' ? JSON.stringify(v) : String(v); note(); };
  } else {
    input = el('textarea', { id, name: pointer, rows: 3, placeholder: schema.default !== undefined ? JSON.stringify(schema.default) : 'JSON', spellcheck: 'false' });
    read = () => {
      const s = input.value.trim();
      if (!s) return undefined;
      try { return JSON.parse(s); } catch (e) { READ_ERRORS.push({ pointer, message: `not valid JSON: ${e.message}` }); return undefined; }
    };
    set = (v) => { input.value = v === undefined ? '' : JSON.stringify(v, null, 1); };
  }
  // Limits as published (OpenAPI 3.0 style: boolean exclusiveMinimum; or draft 2020-12: numbers).
  const limits = [];
  const lim = schema.items && typesOf(schema).includes('array') && schema.minimum === undefined ? schema.items : schema;
  const lo = typeof lim.exclusiveMinimum === 'number' ? ['>', lim.exclusiveMinimum]
    : typeof lim.minimum === 'number' && lim.minimum > -1e29 ? [lim.exclusiveMinimum === true ? '>' : '≥', lim.minimum] : null;
  const hi = typeof lim.exclusiveMaximum === 'number' ? ['<', lim.exclusiveMaximum]
    : typeof lim.maximum === 'number' && lim.maximum < 1e29 ? [lim.exclusiveMaximum === true ? '<' : '≤', lim.maximum] : null;
  if (lo) limits.push(`${lo[0]} ${fmt(lo[1])}`);
  if (hi) limits.push(`${hi[0]} ${fmt(hi[1])}`);
  const typedUnits = unit ? unitsFor(unit).filter((u) => u !== unit) : [];
  const limNode = limits.length || typedUnits.length
    ? el('span', { class: 'limits', id: `${id}-lim`, text: [limits.length ? `${limits.join(', ')}${unit ? ` ${showUnit(unit)}` : ''}` : '',
      typedUnits.length ? `also ${typedUnits.slice(0, 4).join(', ')}` : ''].filter(Boolean).join('; ') }) : null;
  input.setAttribute('aria-describedby', describedBy(limNode, help, sentNote, errSlot));
  if (required) { input.setAttribute('required', ''); input.setAttribute('aria-required', 'true'); }
  add(wrap, lab, el('div', { class: 'control' }, input, sentNote, limNode), help, errSlot);
  const defaultPh = input.getAttribute('placeholder');
  // A preset's value shown as the placeholder (what an empty field will be).
  const hint = (v) => {
    if (input.tagName !== 'INPUT') return;
    if (v === undefined) { if (defaultPh === null) input.removeAttribute('placeholder'); else input.setAttribute('placeholder', defaultPh); return; }
    input.setAttribute('placeholder', Array.isArray(v) ? v.join(', ') : typeof v === 'object' ? JSON.stringify(v) : String(v));
  };
  return { node: wrap, read, set, hint, input };
}

// A list of preset-based objects (vehicles): entries with their own sub-forms.
function listField(name, schema, pointer, depth, ctx) {
  const { wrap, lab, help, errSlot } = ctx;
  const items = [];
  const box = el('div', { class: 'list-items' });
  const enumV = schema.items.properties.preset.enum;
  const redraw = () => {
    clear(box);
    items.forEach((it, k) => {
      it.legend.textContent = `${label(name).replace(/s$/, '')} ${k + 1}`;
      add(box, it.node);
    });
  };
  const addItem = (value) => {
    const k = items.length;
    const f = objectFields(schema.items, `${pointer}/${k}`, depth + 1, [], { alwaysPreset: true, processId: ctx.opts.processId });
    const legend = el('legend');
    const rm = el('button', { type: 'button', class: 'small', 'aria-label': `remove entry ${k + 1}` }, 'Remove');
    const node = el('fieldset', { class: 'list-item', dataset: { pointer: `${pointer}/${k}` } }, legend, rm, f.node);
    const it = { f, node, legend };
    rm.addEventListener('click', () => { items.splice(items.indexOf(it), 1); renumber(); });
    items.push(it);
    f.set(value || { preset: enumV[0], name: `${enumV[0]} ${k + 1}` });
    redraw();
  };
  // Pointers follow the entry's place in the list, so the server's errors land on it.
  const renumber = () => {
    const vals = items.map((it) => it.f.read());
    items.splice(0);
    vals.forEach((v) => addItem(v));
    redraw();
  };
  const addBtn = el('button', { type: 'button', id: `add-${name}` }, `Add ${label(name).replace(/s$/, '')}`);
  addBtn.addEventListener('click', () => addItem());
  add(wrap, el('fieldset', {}, el('legend', {}, lab), help, box, el('div', { class: 'row' }, addBtn), errSlot));
  addItem();
  if (name === 'vehicles') addItem({ preset: enumV.includes('bmp1-station-unit') ? 'bmp1-station-unit' : enumV[0], name: 'hydro-gas' });
  return {
    node: wrap,
    read: () => {
      const v = items.map((it) => it.f.read()).filter((x) => x !== undefined);
      return v.length ? v : undefined;
    },
    set: (v) => { items.splice(0); (Array.isArray(v) ? v : []).forEach((x) => addItem(x)); if (!items.length) addItem(); redraw(); },
  };
}

function objectFields(schema, pointer, depth, skip, opts = {}) {
  const node = el('div', { class: 'object' });
  const kids = [];
  const props = schema.properties || {};
  const hasPreset = !!props.preset;
  const req = new Set(hasPreset ? [] : (schema.required || []));
  // `preset` first: a base to start from, then overrides.
  const names = Object.keys(props).filter((n) => !skip.includes(n));
  names.sort((a, b) => (b === 'preset') - (a === 'preset'));
  // In a list entry only the preset, stored set and name show; the overrides fold away.
  const rest = opts.alwaysPreset ? el('details', { class: 'overrides' }, el('summary', { text: 'fields (each overrides the preset)' })) : null;
  for (const n of names) {
    const f = field(n, props[n], `${pointer}/${n}`, depth,
      { required: req.has(n), inPreset: opts.inPreset || (hasPreset && n !== 'preset'), processId: opts.processId });
    kids.push([n, f]);
    (rest && !['preset', 'parameter_set', 'name'].includes(n) ? rest : node).append(f.node);
  }
  if (rest) node.append(rest);
  // The preset to start from: the default one selected, its values shown as placeholders.
  const preset = kids.find(([n]) => n === 'preset');
  const pset = kids.find(([n]) => n === 'parameter_set');
  const enumV = hasPreset && Array.isArray(props.preset.enum) ? props.preset.enum : null;
  const dflt = enumV ? defaultPresetOf(schema, enumV) || (opts.alwaysPreset ? enumV[0] : '') : '';
  let show = null;
  if (preset && preset[1].input) {
    show = () => {
      const id = (pset && pset[1].input && pset[1].input.value) || preset[1].input.value;
      // Presets of several kinds share names (bmp1-station-unit is a unit and a vehicle):
      // the one whose values name the most of this object's fields.
      const overlap = (x) => Object.keys(x.values || {}).filter((k) => k in props).length;
      const set = SETS.filter((x) => x.id === id || (x.name === id && PRESET_IDS.has(x.id)))
        .sort((a, b) => overlap(b) - overlap(a))[0];
      const vals = (set && set.values) || {};
      for (const [n, f] of kids) if (n !== 'preset' && n !== 'parameter_set' && f.hint) f.hint(set ? vals[n] : undefined);
    };
    preset[1].input.value = dflt;
    preset[1].input.addEventListener('change', show);
    if (pset && pset[1].input) pset[1].input.addEventListener('change', show);
    show();
  }
  return {
    node,
    read: () => {
      const o = {};
      for (const [n, f] of kids) {
        if (n === 'preset') continue;
        const v = f.read(); if (v !== undefined) o[n] = v;
      }
      const p = preset ? preset[1].read() : undefined;
      // Nothing given and the default preset kept: leave the object out (the server's default).
      if (p !== undefined && !o.parameter_set && (Object.keys(o).length || p !== dflt || opts.alwaysPreset)) return { preset: p, ...o };
      return Object.keys(o).length ? o : undefined;
    },
    set: (v) => {
      for (const [n, f] of kids) f.set(v ? v[n] : undefined);
      // A stored object without a preset gives every field: no preset then.
      if (preset && v && v.preset === undefined) preset[1].set(v.parameter_set || !Object.keys(v).length ? (v.parameter_set ? undefined : dflt) : undefined);
      if (preset && !v) preset[1].set(dflt || undefined);
      if (show) show();
    },
  };
}

// Shows each error at the field whose pointer is the longest prefix of the error's pointer.
export function showErrors(form, errors) {
  form.querySelectorAll('.field.invalid').forEach((f) => f.classList.remove('invalid'));
  form.querySelectorAll('[aria-invalid]').forEach((i) => i.removeAttribute('aria-invalid'));
  form.querySelectorAll('.field-error').forEach((e) => { e.textContent = ''; });
  const fields = [...form.querySelectorAll('.field[data-pointer], .list-item[data-pointer]')];
  const unplaced = [];
  for (const e of errors || []) {
    const p = e.pointer || e.field || '';
    let best = null;
    for (const f of fields) {
      const fp = f.dataset.pointer;
      if ((p === fp || p.startsWith(`${fp}/`)) && (!best || fp.length > best.dataset.pointer.length)) best = f;
    }
    if (!best || !best.classList.contains('field')) {
      best = best ? best.closest('.field') : null;
      if (!best) { unplaced.push(e); continue; }
    }
    best.classList.add('invalid');
    const slot = [...best.querySelectorAll('.field-error')].pop();
    slot.textContent = (slot.textContent ? `${slot.textContent}; ` : '') + `${e.message}${p !== best.dataset.pointer ? ` (${p})` : ''}`;
    const input = best.querySelector(':scope > .control > input, :scope > .control > select, :scope > .control > textarea');
    if (input) input.setAttribute('aria-invalid', 'true');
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

export async function loadSets(desc) {
  try {
    const ps = await api.get('/parameter-sets');
    SETS = (ps && (ps.parameter_sets || ps.sets || ps)) || [];
    if (!Array.isArray(SETS)) SETS = [];
    // Presets are the read-only entries: flagged, or named by a preset enum of the schema.
    const enums = new Set();
    if (desc) JSON.stringify(desc, (k, v) => { if (k === 'preset' && v && Array.isArray(v.enum)) v.enum.forEach((x) => enums.add(x)); return v; });
    PRESET_IDS = new Set(SETS.filter((x) => x.preset === true || x.read_only === true || x.readOnly === true || enums.has(x.id)).map((x) => x.id));
  } catch (e) { SETS = []; PRESET_IDS = new Set(); }
  return SETS;
}

// params: the route's query; ?from=<jobId> loads that job's inputs (GET /jobs/{id}/inputs)
// into the form, ?set=<id>&at=<input> a stored parameter set into one input.
export async function renderSubmit(root, processId, nav, processes, params) {
  clear(root);
  const chooser = el('select', { id: 'process-select' },
    (processes || []).map((p) => el('option', { value: p.id, text: `${p.id}${p.title ? ` — ${p.title}` : ''}` })));
  chooser.value = processId;
  chooser.addEventListener('change', () => nav(`#/submit/${encodeURIComponent(chooser.value)}`));
  add(root, el('h1', { text: 'Submit a job' }), el('div', { class: 'row' }, el('label', { for: 'process-select' }, 'Process'), chooser));
  let desc;
  try { desc = await api.get(`/processes/${encodeURIComponent(processId)}`); } catch (e) { add(root, errorBox(e)); return; }
  await loadSets(desc);
  if (desc.description) add(root, el('p', { class: 'muted', text: desc.description }));
  const top = el('div', { class: 'form-errors', id: 'form-errors', role: 'alert' });
  const inputs = desc.inputs || {};
  // The unit fields' SI units, for inputs whose unit is "unit of the field" (calibration bounds).
  UNIT_FIELDS = {};
  const unitSchema = inputs.unit && (inputs.unit.schema || inputs.unit);
  for (const [n, s] of Object.entries((unitSchema && unitSchema.properties) || {})) UNIT_FIELDS[n] = schemaUnit(s);
  const fields = [];
  const fieldsBox = el('div', { class: 'fields' });
  for (const [name, def] of Object.entries(inputs)) {
    const s = def.schema || def;
    const f = field(name, { ...s, title: def.title || s.title, description: def.description || s.description }, `/inputs/${name}`, 0,
      { required: (def.minOccurs || 0) >= 1, processId });
    fields.push([name, f]);
    fieldsBox.append(f.node);
    // A unit, vehicle or road as filled in here can be stored for later jobs.
    if (['unit', 'vehicle', 'road'].includes(name)) {
      const box = f.node.querySelector(':scope > details, :scope > fieldset') || f.node;
      box.append(storeButton(KIND_OF_INPUT[name], () => { READ_ERRORS = []; const v = f.read(); return v || (name === 'unit' ? { preset: 'paper-test-unit' } : undefined); }, name, `store-${name}`));
    }
  }
  const readAll = () => {
    const o = {};
    for (const [n, f] of fields) { const v = f.read(); if (v !== undefined) o[n] = v; }
    return o;
  };
  const setAll = (v) => { for (const [n, f] of fields) f.set(v ? v[n] : undefined); };
  const loaded = el('p', { class: 'muted', id: 'loaded-from' });
  const from = params && params.get('from');
  if (from) {
    try {
      const d = await api.get(`/jobs/${encodeURIComponent(from)}/inputs`);
      setAll((d && d.inputs) || d || {});
      loaded.textContent = `The inputs of job ${from} (as the server resolved them): edit and submit as a new job.`;
    } catch (e) { add(top, errorBox(e)); }
  }
  const setId = params && params.get('set');
  const at = params && params.get('at');
  if (setId && at) {
    const f = fields.find(([n]) => n === at);
    const isArr = f && typesOf((inputs[at].schema || inputs[at])).includes('array');
    if (f) { f[1].set(isArr ? [{ parameter_set: setId, ...(at === 'vehicles' ? { name: setId } : {}) }] : { parameter_set: setId }); loaded.textContent = `Input ${at} starts from parameter set ${setId}.`; }
  }
  const tags = el('input', { id: 'tags', name: 'tags', placeholder: 'comma-separated', value: 'dashboard' });
  const json = el('textarea', { id: 'inputs-json', rows: 16, spellcheck: 'false', class: 'json', 'aria-label': 'inputs as JSON' });
  const jsonBox = el('div', { class: 'json-box', hidden: true },
    el('p', { class: 'muted', text: 'The inputs object as it will be sent. Editing it here replaces the form.' }), json);
  let jsonMode = false;
  const toggle = el('button', { type: 'button', id: 'toggle-json' }, 'Edit as JSON');
  toggle.addEventListener('click', () => {
    jsonMode = !jsonMode;
    READ_ERRORS = [];
    if (jsonMode) json.value = JSON.stringify(readAll(), null, 2);
    else {
      try { setAll(JSON.parse(json.value || '{}')); } catch (e) { /* keep the form */ }
    }
    jsonBox.hidden = !jsonMode;
    fieldsBox.hidden = jsonMode;
    toggle.textContent = jsonMode ? 'Back to the form' : 'Edit as JSON';
  });
  const submit = el('button', { type: 'submit', id: 'submit-job', class: 'primary' }, 'Submit');
  const form = el('form', { id: 'job-form', dataset: { process: processId }, novalidate: true },
    loaded, top, el('p', { class: 'muted small' }, el('span', { class: 'req', text: '*' }), ' required. Numbers in SI or with a unit (2 mm^2, 20 bar, 1.3 GPa, 15 kN); empty fields take the placeholder (the default or the preset\'s value).'),
    fieldsBox, jsonBox,
    el('div', { class: 'row' }, el('label', { for: 'tags' }, 'Tags'), tags),
    el('div', { class: 'row actions' }, submit, toggle,
      processId === 'hsu-sweep' ? el('button', { type: 'button', id: 'paper-study-form', onclick: async () => {
        try { await runPaperStudy(nav); } catch (e) { top.replaceChildren(errorBox(e)); }
      } }, "Run the paper's study (35 runs with loops)") : null));
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    top.replaceChildren();
    let body;
    READ_ERRORS = [];
    if (jsonMode) {
      try { body = JSON.parse(json.value || '{}'); } catch (e) { add(top, el('div', { class: 'error', text: `The JSON does not parse: ${e.message}` })); return; }
    } else body = readAll();
    if (READ_ERRORS.length) {
      const errs = READ_ERRORS;
      add(top, el('div', { class: 'error', text: `${errs.length === 1 ? 'One field needs' : `${errs.length} fields need`} a fix before the job is sent.` }));
      const unplaced = showErrors(form, errs);
      if (unplaced.length) add(top, el('ul', {}, unplaced.map((x) => el('li', { text: `${x.pointer}: ${x.message}` }))));
      return;
    }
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
