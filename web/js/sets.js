// sets.js: the parameter-set page (#/sets): every stored set and preset (GET /parameter-sets),
// one set's values, delete (stored sets only; presets are read-only), a rig CSV uploaded to
// the server's reader (POST /parameter-sets with Content-Type text/csv: the code of
// `hsusim rig-import`, the unit and sign options as query parameters), and links that start a
// job from a set. Also storeButton(): "store as a parameter set" for a unit, vehicle or road.

import * as api from './api.js';
import { el, add, clear, fmt, fmtTime, errorBox } from './dom.js';

// Input name -> parameter-set kind (API.md: hsu_unit, vehicle, road, rig_data).
export const KIND_OF_INPUT = { unit: 'hsu_unit', vehicle: 'vehicle', road: 'road', data: 'rig_data' };

// Where a set of a kind is used: [process, input] pairs for "start a job from it".
const USES = {
  hsu_unit: [['hsu-sine', 'unit'], ['hsu-sweep', 'unit'], ['hsu-calibrate', 'unit']],
  vehicle: [['ride', 'vehicle'], ['ride-frequency-response', 'vehicle'], ['ride-modes', 'vehicle'], ['ride-compare', 'vehicles']],
  road: [['ride', 'road'], ['ride-compare', 'road']],
  rig_data: [['hsu-validate', 'data'], ['hsu-calibrate', 'records'], ['hsu-fit', 'data']],
};

// A name box and a button that store `read()` as a parameter set of `kind`.
export function storeButton(kind, read, what, idBase) {
  const name = el('input', { id: `${idBase}-name`, value: `${what} ${new Date().toISOString().slice(0, 16)}`, size: 24 });
  const msg = el('span', { class: 'muted', id: `${idBase}-msg`, 'aria-live': 'polite' });
  const btn = el('button', { type: 'button', id: `${idBase}-store` }, `Store the ${what} as a parameter set`);
  btn.addEventListener('click', async () => {
    const values = read();
    if (!values || typeof values !== 'object') { msg.textContent = `No ${what} to store: fill or choose it first.`; return; }
    btn.disabled = true;
    try {
      const d = await api.postJson('/parameter-sets', { kind, name: name.value, values });
      msg.replaceChildren(`Stored as `, el('a', { href: `#/sets/${encodeURIComponent(d.id)}`, text: d.id }), ` (${kind}).`);
    } catch (e) { msg.replaceChildren(errorBox(e)); } finally { btn.disabled = false; }
  });
  return el('div', { class: 'row store' }, el('label', { for: `${idBase}-name`, text: 'Name' }), name, btn, msg);
}

function useLinks(set) {
  return (USES[set.kind] || []).map(([p, at]) => el('a', { class: 'button small', href: `#/submit/${p}?set=${encodeURIComponent(set.id)}&at=${at}`, text: `${p} (${at})` }));
}

function uploadForm(onDone) {
  const file = el('input', { type: 'file', id: 'rig-file', accept: '.csv,text/csv,text/plain', 'aria-describedby': 'rig-help' });
  const sel = (id, opts, lab) => el('div', { class: 'field' }, el('label', { for: id, text: lab }),
    el('div', { class: 'control' }, el('select', { id }, opts.map((o) => el('option', { value: o, text: o })))));
  const freq = el('input', { id: 'rig-frequency', inputmode: 'decimal', placeholder: 'from the z crossings', size: 12 });
  const name = el('input', { id: 'rig-name', placeholder: 'the file name', size: 24 });
  const msg = el('div', { id: 'rig-msg', 'aria-live': 'polite' });
  const form = el('form', { id: 'rig-upload', class: 'panel' },
    el('h2', { text: 'Upload a rig record (CSV)' }),
    el('p', { class: 'muted', id: 'rig-help', text: 'The server reads the file as hsusim rig-import does: delimiter , ; or tab, # comment lines, a header naming t, z and force (or their positions); converted to SI and to compression positive, and stored as a parameter set of kind rig_data. A sample: examples/rig-60mm-1hz.csv (mm, kN, ms, rebound positive, 1 Hz).' }),
    el('div', { class: 'field' }, el('label', { for: 'rig-file', text: 'CSV file' }), el('div', { class: 'control' }, file)),
    sel('rig-length', ['m', 'mm'], 'length unit'), sel('rig-force', ['N', 'kN'], 'force unit'), sel('rig-time', ['s', 'ms'], 'time unit'),
    sel('rig-sign', ['compression', 'rebound'], 'positive stroke'),
    el('div', { class: 'field' }, el('label', { for: 'rig-frequency', text: 'frequency [Hz]' }), el('div', { class: 'control' }, freq)),
    el('div', { class: 'field' }, el('label', { for: 'rig-name', text: 'name' }), el('div', { class: 'control' }, name)),
    el('div', { class: 'row' }, el('button', { type: 'submit', class: 'primary', id: 'rig-send' }, 'Upload and store')), msg);
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    msg.replaceChildren();
    const f = file.files && file.files[0];
    if (!f) { msg.replaceChildren(el('p', { class: 'error', text: 'Choose a CSV file first.' })); return; }
    const q = new URLSearchParams({ length: form.querySelector('#rig-length').value, force: form.querySelector('#rig-force').value,
      time: form.querySelector('#rig-time').value, velocity_sign: form.querySelector('#rig-sign').value, name: name.value.trim() || f.name });
    if (freq.value.trim()) q.set('frequency', freq.value.trim());
    try {
      const d = await api.postText(`/parameter-sets?${q}`, await f.text(), 'text/csv');
      msg.replaceChildren(el('p', {}, 'Stored as ', el('a', { href: `#/sets/${encodeURIComponent(d.id)}`, id: 'rig-stored', text: d.id }),
        ` (${(d.values.t || []).length} samples). Use it: `, ...useLinks(d)));
      onDone();
    } catch (e) {
      const errs = (e.problem && e.problem.errors) || [];
      msg.replaceChildren(errorBox(e), errs.length ? el('ul', {}, errs.slice(0, 20).map((x) => el('li', { text: `${x.pointer}: ${x.message}` }))) : '');
    }
  });
  return form;
}

function valuesTable(values) {
  const rows = Object.entries(values || {});
  return el('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': 'values' }, el('table', { class: 'grid', dataset: { table: 'set-values' } },
    el('thead', {}, el('tr', {}, el('th', { scope: 'col', text: 'member' }), el('th', { scope: 'col', text: 'value' }))),
    el('tbody', {}, rows.map(([k, v]) => el('tr', {}, el('td', { text: k }),
      el('td', { class: typeof v === 'number' ? 'num' : '', text: Array.isArray(v) ? (v.length > 8 ? `${v.length} values: ${v.slice(0, 4).map(fmt).join(', ')}, …` : v.map((x) => (typeof x === 'object' ? JSON.stringify(x) : fmt(x))).join(', '))
        : v && typeof v === 'object' ? JSON.stringify(v) : fmt(v) }))))));
}

export async function renderSets(root, id, nav) {
  clear(root);
  if (id) {
    add(root, el('p', {}, el('a', { href: '#/sets', text: '← all parameter sets' })));
    let set;
    try { set = await api.get(`/parameter-sets/${encodeURIComponent(id)}`); } catch (e) { add(root, errorBox(e)); return; }
    const del = el('button', { type: 'button', class: 'danger', id: 'set-delete', disabled: !!set.read_only }, set.read_only ? 'Preset (read-only)' : 'Delete');
    del.addEventListener('click', async () => {
      if (del.dataset.armed !== '1') { del.dataset.armed = '1'; del.textContent = 'Click again to delete'; return; }
      try { await api.del(`/parameter-sets/${encodeURIComponent(id)}`); nav('#/sets'); } catch (e) { add(root, errorBox(e)); }
    });
    add(root, el('h1', {}, `${set.name || set.id} `, el('code', { text: set.id })),
      el('p', { class: 'muted', text: `kind ${set.kind}${set.created ? `, stored ${fmtTime(typeof set.created === 'number' ? new Date(set.created).toISOString() : set.created)}` : ''}${set.read_only ? ', preset' : ''}` }),
      el('div', { class: 'row' }, 'Start a job from it: ', ...useLinks(set), del),
      el('section', { class: 'panel' }, el('h2', { text: 'Values' }), valuesTable(set.values),
        el('details', {}, el('summary', { text: 'as JSON' }), el('pre', { class: 'json', tabindex: 0, id: 'set-json', text: JSON.stringify(set.values, null, 2) }))));
    return;
  }
  add(root, el('h1', { text: 'Parameter sets' }));
  const list = el('div');
  const load = async () => {
    let d;
    try { d = await api.get('/parameter-sets'); } catch (e) { list.replaceChildren(errorBox(e)); return; }
    const sets = d.parameter_sets || [];
    list.replaceChildren(el('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': 'parameter sets' },
      el('table', { class: 'grid sets', dataset: { table: 'sets' } },
        el('thead', {}, el('tr', {}, ['id', 'name', 'kind', 'stored', 'use'].map((h) => el('th', { scope: 'col', text: h })))),
        el('tbody', {}, sets.map((x) => el('tr', { dataset: { set: x.id, kind: x.kind } },
          el('td', {}, el('a', { href: `#/sets/${encodeURIComponent(x.id)}`, text: x.id })),
          el('td', { text: x.name || '' }), el('td', { text: x.kind }),
          el('td', { text: x.read_only ? 'preset' : x.created ? fmtTime(typeof x.created === 'number' ? new Date(x.created).toISOString() : x.created) : '' }),
          el('td', {}, el('div', { class: 'row' }, ...useLinks(x)))))))));
  };
  add(root, uploadForm(load), el('section', { class: 'panel' }, el('h2', { text: 'Stored sets and presets' }), list));
  await load();
}
