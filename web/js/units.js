// units.js: units as the schema and the result state them, and engineering units typed by a
// person, converted to the SI unit the server wants.
//
// The SI unit of an input comes from its schema (`x-unit`/`unit` if published, else the
// "Unit: m^2." sentence hsusimd ends a description with); the unit of a result value from the
// result's `units` member (flat {name: unit} or per section {summary: {...}, series: {...}}).
// No unit is ever guessed from a field's name.
//
// Typed input: "<number> [unit]", e.g. "2.009 mm^2", "2 mm2", "20 bar", "1.3 GPa", "15 kN s/m".
// value_SI = number * factor, where factor is the typed unit's size in the field's SI unit
// (UNIT_TABLE below). A unit of another dimension is an error naming the units that fit.

// Canonical spelling: "m²"/"m2" -> "m^2", "N·s/m"/"N*s/m"/"Ns/m" -> "N s/m", spaces collapsed.
export function normUnit(u) {
  if (typeof u !== 'string') return '';
  let s = u.trim().replace(/²/g, '^2').replace(/³/g, '^3').replace(/[·*⋅]/g, ' ')
    .replace(/\s+/g, ' ').replace(/\s*\/\s*/g, '/').replace(/\s*\^\s*/g, '^');
  s = s.replace(/([a-zA-Z])([23])(?![\d.])/g, '$1^$2'); // mm2 -> mm^2
  s = s.replace(/^(k?N)s\//, '$1 s/'); // Ns/m -> N s/m
  return s;
}

// Typed unit (canonical spelling) -> [SI unit (canonical spelling), size in that SI unit].
const UNIT_TABLE = {
  m: ['m', 1], mm: ['m', 1e-3], cm: ['m', 1e-2], km: ['m', 1e3], um: ['m', 1e-6], 'µm': ['m', 1e-6],
  'm^2': ['m^2', 1], 'mm^2': ['m^2', 1e-6], 'cm^2': ['m^2', 1e-4],
  'm^3': ['m^3', 1], 'mm^3': ['m^3', 1e-9], 'cm^3': ['m^3', 1e-6], 'dm^3': ['m^3', 1e-3], l: ['m^3', 1e-3], L: ['m^3', 1e-3], ml: ['m^3', 1e-6],
  Pa: ['Pa', 1], kPa: ['Pa', 1e3], MPa: ['Pa', 1e6], GPa: ['Pa', 1e9], bar: ['Pa', 1e5], mbar: ['Pa', 1e2],
  N: ['N', 1], kN: ['N', 1e3], MN: ['N', 1e6],
  kg: ['kg', 1], g: ['kg', 1e-3], t: ['kg', 1e3],
  s: ['s', 1], ms: ['s', 1e-3], min: ['s', 60],
  Hz: ['Hz', 1], kHz: ['Hz', 1e3],
  'N/m': ['N/m', 1], 'kN/m': ['N/m', 1e3], 'MN/m': ['N/m', 1e6], 'N/mm': ['N/m', 1e3], 'kN/mm': ['N/m', 1e6],
  'N s/m': ['N s/m', 1], 'kN s/m': ['N s/m', 1e3], 'N s/mm': ['N s/m', 1e3], 'kN s/mm': ['N s/m', 1e6],
  'm/s': ['m/s', 1], 'km/h': ['m/s', 1 / 3.6], 'mm/s': ['m/s', 1e-3],
  'kg/m^3': ['kg/m^3', 1], 'g/cm^3': ['kg/m^3', 1e3], 'kg/l': ['kg/m^3', 1e3],
  'kg m^2': ['kg m^2', 1],
  rad: ['rad', 1], deg: ['rad', Math.PI / 180], '°': ['rad', Math.PI / 180],
};

// The units a person may type for a field whose SI unit is `si` (for messages and help).
export function unitsFor(si) {
  const n = normUnit(si);
  return Object.keys(UNIT_TABLE).filter((k) => UNIT_TABLE[k][0] === n && !/^(um|µm|L|°)$/.test(k));
}

// The SI unit of an input field from its schema; '' when it has none ("-" is dimensionless).
export function schemaUnit(s) {
  if (!s) return '';
  const u = s['x-unit'] ?? s.unit ?? s['x-units'];
  let r = typeof u === 'string' ? u : '';
  if (!r) {
    const m = /\bUnits?:\s*(.+?)\.?\s*$/.exec(s.description || '');
    if (m) r = m[1];
  }
  r = r.replace(/\s*\(.*\)\s*$/, ''); // "s (data_units.time)" -> "s"
  return r === '-' ? '' : r;
}

const NUM = /^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?/;

// One typed quantity -> {value} in the field's SI unit, or {error}. `si` is the field's unit.
export function parseQuantity(text, si) {
  const s = String(text).trim();
  const m = NUM.exec(s);
  if (!m) return { error: `not a number: "${s}"` };
  const rest = s.slice(m[0].length).trim();
  const v = Number(m[0]);
  if (!rest) return { value: v };
  if (/^,\d/.test(rest)) return { error: `not a number: "${s}" (write the decimal separator as a point: ${s.replace(',', '.')})` };
  const typed = normUnit(rest);
  const want = normUnit(si);
  if (want && typed === want) return { value: v, unit: typed };
  const row = UNIT_TABLE[typed];
  if (!row) return { error: `not a number: "${s}"${want ? ` (a number in ${si}, or with one of ${unitsFor(si).join(', ') || si})` : ''}` };
  if (!want) return { error: `"${rest}" given, but this field has no unit` };
  if (row[0] !== want) return { error: `${rest} is not a unit of ${si}${unitsFor(si).length ? ` (use ${unitsFor(si).join(', ')})` : ''}` };
  // Round to 15 significant digits so 2.009 mm^2 is sent as 2.009e-6, not 2.0089999999999998e-6.
  return { value: Number((v * row[1]).toPrecision(15)), unit: typed };
}

// A number or a list of numbers as typed; a unit after the last number applies to every
// number without its own ("40, 60, 80 mm"). Returns {value} (a number or an array) or {error}.
export function parseQuantities(text, si, isList) {
  const s = String(text).trim();
  if (!isList) return parseQuantity(s, si);
  let items = /[,;]/.test(s) ? s.split(/[,;]/) : s.split(/\s+(?=[-+.\d])/);
  items = items.map((x) => x.trim()).filter(Boolean);
  const last = items.length ? NUM.exec(items[items.length - 1]) : null;
  const tail = last ? items[items.length - 1].slice(last[0].length).trim() : '';
  const out = [];
  let converted = false;
  for (const it of items) {
    const q = parseQuantity(NUM.test(it) && it.replace(NUM, '').trim() === '' && tail ? `${it} ${tail}` : it, si);
    if (q.error) return q;
    if (q.unit && normUnit(q.unit) !== normUnit(si)) converted = true;
    out.push(q.value);
  }
  return { value: out, converted };
}

// The unit of a result value: units[section][key], else units[key]; '' when not stated.
export function resultUnit(units, section, key) {
  if (!units || typeof units !== 'object') return '';
  const sec = section && units[section];
  let u = sec && typeof sec === 'object' ? sec[key] : undefined;
  if (u === undefined) u = units[key];
  // "-" and "- (error / measured)" are dimensionless: no unit shown.
  return typeof u === 'string' && !/^-(\s|$)/.test(u) ? u : '';
}

// How a unit is printed: m^2 -> m², m/s^2 -> m/s², N s/m -> N·s/m.
export function showUnit(u) {
  if (!u) return '';
  return u.replace(/\^2\b/g, '²').replace(/\^3\b/g, '³').replace(/ s\//g, '·s/').replace(/kg m²/g, 'kg·m²');
}

// Plot scaling: pressures drawn in MPa (the values stay in Pa in tables and downloads).
export function plotScale(unit) {
  if (unit === 'Pa') return { factor: 1e-6, unit: 'MPa' };
  return { factor: 1, unit };
}
