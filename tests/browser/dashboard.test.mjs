// dashboard.test.mjs: the dashboard in a real browser (Debian's Chromium driven by
// playwright-core) against a live hsusimd (started by tests/it_browser_slow.sh).
//
// Environment: HSUSIM_URL (the server, serving the dashboard at /), HSUSIM_TOKEN (bearer token
// the server was started with), HSUSIM_XORIGIN (another origin serving the same pages, allowed
// by the server's --cors-origin), ARTIFACTS (folder for the screenshots).
// Every check compares what the page shows with what the API returns for the same job.
import { chromium } from 'playwright-core';
import { createRequire } from 'node:module';
import { mkdirSync, readFileSync, statSync } from 'node:fs';
import { execFileSync } from 'node:child_process';

const BASE = process.env.HSUSIM_URL;
const TOKEN = process.env.HSUSIM_TOKEN || '';
const XORIGIN = process.env.HSUSIM_XORIGIN || '';
const ART = process.env.ARTIFACTS || 'artifacts';
const BIN = process.env.HSUSIM_BIN || '';
const SRC = process.env.HSUSIM_SRC || '..';
mkdirSync(ART, { recursive: true });

let passed = 0;
let failed = 0;
const T0 = Date.now();
const el = () => `[${((Date.now() - T0) / 1000).toFixed(1)} s] `;
function check(what, cond, detail) {
  if (cond) { passed++; console.log(`ok   - ${el()}${what}`); } else { failed++; console.log(`FAIL - ${el()}${what}${detail ? `: ${detail}` : ''}`); }
  return cond;
}

const auth = TOKEN ? { Authorization: `Bearer ${TOKEN}` } : {};
async function apiGet(path) {
  const r = await fetch(BASE + path, { headers: { Accept: 'application/json', ...auth } });
  if (!r.ok) throw new Error(`GET ${path}: HTTP ${r.status} ${await r.text()}`);
  return r.json();
}
async function apiSubmit(process, inputs, tags = ['browser-test']) {
  const r = await fetch(`${BASE}/processes/${process}/execution`, {
    method: 'POST',
    headers: { 'Content-Type': 'application/json', Prefer: 'respond-async', ...auth },
    body: JSON.stringify({ inputs, tags }),
  });
  const d = await r.json();
  if (r.status !== 201) throw new Error(`submit ${process}: HTTP ${r.status} ${JSON.stringify(d).slice(0, 300)}`);
  return d.jobID;
}
// The paper-test-unit's orifice area from the read-only presets of GET /parameter-sets.
function findOrifice(doc) {
  let found = null;
  const walk = (o) => {
    if (found !== null || !o || typeof o !== 'object') return;
    if ((o.name === 'paper-test-unit' || o.id === 'paper-test-unit' || o.preset === 'paper-test-unit') && o.values && typeof o.values.orifice_area === 'number') { found = o.values.orifice_area; return; }
    if (o['paper-test-unit'] && typeof o['paper-test-unit'].orifice_area === 'number') { found = o['paper-test-unit'].orifice_area; return; }
    Object.values(o).forEach(walk);
  };
  walk(doc);
  return found;
}
async function apiWait(id, seconds = 300) {
  const end = Date.now() + seconds * 1000;
  for (;;) {
    const s = await apiGet(`/jobs/${id}`);
    if (['successful', 'failed', 'dismissed'].includes(s.status)) return s;
    if (Date.now() > end) return s;
    await new Promise((r) => setTimeout(r, 200));
  }
}

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update',
    '--disable-sync', '--no-first-run', '--disable-quic'],
});
const context = await browser.newContext({ viewport: { width: 1360, height: 900 }, acceptDownloads: true });
const page = await context.newPage();
const pageErrors = [];
page.on('pageerror', (e) => pageErrors.push(String(e)));
page.on('console', (m) => { if (m.type() === 'error' && !/Failed to load resource: the server responded with a status of (400|401)/.test(m.text())) pageErrors.push(m.text()); });

// axe-core (WCAG 2 A/AA rules) on every page a screenshot is taken of: no serious or critical
// violation. Chart canvases are images with a text alternative (aria-label + data table).
// axe-core is injected into the page once per document (the dashboard changes pages by its
// hash route, so one injection serves many audits) and run there on the whole document; the
// page has no frames (checked), so the frame-by-frame run of @axe-core/playwright, which opens
// a blank page to merge the frames' results on every audit, is not needed: the test took
// 191 s with it and 132 s without, in one session on the same machine.
const AXE_SOURCE = readFileSync(createRequire(import.meta.url).resolve('axe-core/axe.min.js'), 'utf8');
const AXE_TAGS = ['wcag2a', 'wcag2aa', 'wcag21a', 'wcag21aa'];
async function axe(p, name) {
  if (!(await p.evaluate(() => typeof window.axe === 'object'))) await p.addScriptTag({ content: AXE_SOURCE });
  const frames = await p.evaluate(() => document.querySelectorAll('iframe, frame').length);
  check(`axe: ${name} has no frames (axe runs on the top document only)`, frames === 0, `${frames} frames`);
  const r = await p.evaluate((tags) => window.axe.run(document, { runOnly: { type: 'tag', values: tags } }), AXE_TAGS);
  const bad = r.violations.filter((v) => v.impact === 'serious' || v.impact === 'critical');
  check(`axe: ${name} has no serious or critical violation (${r.passes.length} rules pass)`, bad.length === 0,
    bad.map((v) => `${v.id}: ${v.nodes.slice(0, 2).map((n) => n.target.join(' ')).join(', ')}`).join('; '));
}
// A screenshot; axe on it unless it repeats a page already audited (axe takes 1-20 s a page).
async function shot(name, p = page, audit = true) {
  await p.waitForTimeout(150);
  await p.screenshot({ path: `${ART}/dashboard-${name}.png`, fullPage: true });
  if (audit) await axe(p, name);
}
async function openJob(id) {
  await page.goto(`${BASE}/#/jobs/${id}`);
  await page.waitForSelector('.page[data-final]', { timeout: 300000 });
}

try {
  // ---- 0. jobs of every process, made through the API, for the process pages
  const extra = {};
  const want = {
    'hsu-sine': { excitation: { type: 'sine', amplitude: 0.06, frequency: 1.0 }, series: true },
    'hsu-fit': { excitation: { type: 'sine', amplitude: 0.08, frequency: 1.0 } },
    ride: { road: { type: 'bump', height: 0.1, length: 1.0, speed: 5 }, duration: 4, output_rate: 500, series: true },
    'ride-compare': {
      vehicles: [{ name: 'torsion bar', preset: 'bmp1' }, { name: 'HSU', preset: 'bmp1', suspension: { type: 'hsu' } }],
      road: { type: 'bump', height: 0.1, length: 1.0, speed: 5 }, duration: 4, output_rate: 500,
    },
    'ride-frequency-response': { frequencies: [0.5, 1, 2, 4, 8], speed: 5 },
    'ride-modes': {},
    // Four runs: one roughness and one obstacle height at two speeds (MODEL 4).
    'ride-limit': { roughness: [0.0254], obstacles: [0.2], speeds: [4, 8], course_length: 60 },
  };
  const processes = (await apiGet('/processes')).processes.map((p) => p.id);
  const presets = await apiGet('/parameter-sets');
  const paperOrifice = findOrifice(presets);
  for (const [p, inputs] of Object.entries(want)) {
    if (!processes.includes(p)) { check(`process ${p} is published`, false); continue; }
    try { extra[p] = await apiSubmit(p, inputs); } catch (e) { check(`API accepts a ${p} job`, false, e.message); }
  }

  // hsu-validate on the hsu-sine run's own series as the "measurement" (the page must show
  // the model over it; the API's r2 is near 1 for this pair).
  if (extra['hsu-sine'] && processes.includes('hsu-validate')) {
    await apiWait(extra['hsu-sine']);
    const s = (await apiGet(`/jobs/${extra['hsu-sine']}/results`)).series;
    try { extra['hsu-validate'] = await apiSubmit('hsu-validate', { data: { name: 'hsu-sine run', t: s.t, z: s.z, force: s.force } }); } catch (e) { check('API accepts an hsu-validate job', false, e.message); }
    // Calibration from a wrong start (20 x the orifice area) on the same record: the truth is known.
    if (processes.includes('hsu-calibrate')) {
      try {
        extra['hsu-calibrate'] = await apiSubmit('hsu-calibrate', {
          unit: { preset: 'paper-test-unit', orifice_area: 20 * paperOrifice },
          records: [{ name: 'hsu-sine run', t: s.t, z: s.z, force: s.force }],
          free: { orifice_area: [1e-7, 1e-3] },
        });
      } catch (e) { check('API accepts an hsu-calibrate job', false, e.message); }
    }
  }

  // ---- 1. landing page = dashboard, token kept in this tab's session storage only
  await page.goto(`${BASE}/`);
  await page.waitForSelector('header .brand');
  check('GET / in a browser shows the dashboard', (await page.title()).startsWith('hsusim'));
  if (TOKEN) {
    await page.goto(`${BASE}/#/settings`);
    await page.fill('#api-token', TOKEN);
    await page.click('#settings-form button[type=submit]');
    await page.waitForSelector('#settings-msg:has-text("Saved")');
    const store = await page.evaluate(() => ({ s: sessionStorage.getItem('hsusim.token'), l: JSON.stringify(localStorage) }));
    check('token held in sessionStorage', store.s === TOKEN);
    check('token not in localStorage', !store.l.includes(TOKEN));
    await shot('settings');
  }

  // ---- 2. the paper's sweep through the form (hsu-sweep defaults, series on)
  await page.goto(`${BASE}/#/submit/hsu-sweep`);
  await page.waitForSelector('#job-form[data-process="hsu-sweep"]');
  await page.selectOption('select[name="/inputs/series"]', 'true');
  await shot('submit-form');
  const [resp] = await Promise.all([
    page.waitForResponse((r) => r.url().includes('/processes/hsu-sweep/execution') && r.request().method() === 'POST'),
    page.click('#submit-job'),
  ]);
  check('form submission answered 201', resp.status() === 201, `HTTP ${resp.status()}`);
  const sent = JSON.parse(resp.request().postData() || '{}');
  check('the form sent only series: true (paper defaults from the server)', JSON.stringify(sent.inputs) === '{"series":true}', JSON.stringify(sent.inputs));
  await page.waitForURL(/#\/jobs\/[^/?]+$/);
  const sweepId = decodeURIComponent(page.url().split('#/jobs/')[1]);
  await page.waitForSelector('.page[data-final]', { timeout: 300000 });
  const final = await page.getAttribute('.page', 'data-final');
  check('the sweep ends successful on its page', final === 'successful', final);
  await page.waitForSelector('canvas[data-chart="sweep-fz"]');
  const nSeries = await page.evaluate(() => window.Chart.getChart(document.querySelector('canvas[data-chart="sweep-fz"]')).data.datasets.length);
  check('the loop chart has 35 series', nSeries === 35, `got ${nSeries}`);
  const result = await apiGet(`/jobs/${sweepId}/results`);
  const chartPts = await page.evaluate(() => window.Chart.getChart(document.querySelector('canvas[data-chart="sweep-fz"]')).data.datasets.map((d) => d.data.length));
  // Loops over the analysed cycles only: samples analysed_first..analysed_last of each case.
  check('each loop has exactly its analysed samples (start-up cycle left out)', result.cases.every((c, i) => c.series &&
    c.series.analysed_first > 0 && c.series.analysed_last - c.series.analysed_first + 1 === chartPts[i]), JSON.stringify(chartPts.slice(0, 5)));
  // A table row highlights its loop: the others turn grey.
  await page.click('table[data-table="sweep-summary"] tbody tr[data-row="3"]');
  const hl = await page.evaluate(() => window.Chart.getChart(document.querySelector('canvas[data-chart="sweep-fz"]')).data.datasets.map((d) => d.borderWidth));
  check('clicking summary row 4 highlights loop 4 only', hl[3] > 2 && hl.filter((w) => w > 2).length === 1, JSON.stringify(hl.slice(0, 6)));
  await page.click('table[data-table="sweep-summary"] tbody tr[data-row="3"]');
  // The summary table against the API's numbers: the exact value (data-value) and the shown text.
  const table = await page.$$eval('table[data-table="sweep-summary"] tbody tr', (rows) => rows.map((r) =>
    Object.fromEntries([...r.querySelectorAll('td')].map((td) => [td.dataset.field, { v: td.dataset.value, t: td.textContent }]))));
  check('summary table has 35 rows', table.length === 35, `got ${table.length}`);
  let mism = [];
  result.cases.forEach((c, i) => {
    const row = table[i] || {};
    const fields = { amplitude: c.amplitude, frequency: c.frequency, ...c.summary };
    for (const [k, v] of Object.entries(fields)) {
      if (typeof v !== 'number') continue;
      const cell = row[k];
      if (!cell) { mism.push(`row ${i} lacks ${k}`); continue; }
      if (Number(cell.v) !== v) mism.push(`row ${i} ${k}: ${cell.v} vs ${v}`);
      const shown = Number(cell.t);
      if (!(Math.abs(shown - v) <= 5e-5 * Math.abs(v) + 1e-300)) mism.push(`row ${i} ${k}: shown ${cell.t} vs ${v}`);
    }
  });
  check('summary table matches the API (every number, exact and as shown to 5 digits)', mism.length === 0, mism.slice(0, 5).join('; '));
  const shownInputs = await page.$eval('pre[data-inputs]', (p) => ({ kind: p.dataset.inputs, doc: JSON.parse(p.textContent) }));
  check(`the job page shows the job's inputs (${shownInputs.kind})`, shownInputs.doc.series === true &&
    (shownInputs.kind === 'submitted' ? JSON.stringify(shownInputs.doc) === '{"series":true}' : shownInputs.doc.amplitudes.length === 5),
    JSON.stringify(shownInputs.doc).slice(0, 200));
  await shot('job-hsu-sweep');
  await page.selectOption('#colour-by', 'frequency');
  await page.waitForSelector('canvas[data-chart="sweep-fz"]');
  const nAfter = await page.evaluate(() => window.Chart.getChart(document.querySelector('canvas[data-chart="sweep-fz"]')).data.datasets.length);
  check('recoloured by frequency, still 35 loops', nAfter === 35);
  // Downloads carry the token and give the API's documents.
  const [dl] = await Promise.all([page.waitForEvent('download'), page.click('#download-csv')]);
  const csvPath = `${ART}/sweep.csv`;
  await dl.saveAs(csvPath);
  const csvLines = readFileSync(csvPath, 'utf8').trim().split('\n');
  check('CSV download has a header and 35 rows', csvLines.length === 36, `got ${csvLines.length}`);

  // ---- 3. the paper-study button
  await page.goto(`${BASE}/#/jobs`);
  await page.waitForSelector('table[data-table="jobs"]');
  const [r2] = await Promise.all([
    page.waitForResponse((r) => r.url().includes('/processes/hsu-sweep/execution')),
    page.click('#paper-study'),
  ]);
  const body2 = JSON.parse(r2.request().postData());
  check("the paper-study button submits hsu-sweep with series", r2.status() === 201 && body2.inputs.series === true);
  await page.waitForURL(/#\/jobs\/[^/?]+$/);

  // ---- 4. a validation error shown at the field it names
  await page.goto(`${BASE}/#/submit/hsu-sine`);
  await page.waitForSelector('#job-form[data-process="hsu-sine"]');
  // A preset to start from: its values become the placeholders of the fields it fills.
  const bmpUnit = (presets.parameter_sets || []).find((x) => x.id === 'bmp1-station-unit');
  check('the unit starts from its default preset (paper-test-unit), values shown',
    await page.inputValue('select[name="/inputs/unit/preset"]') === 'paper-test-unit' &&
    Number(await page.getAttribute('input[name="/inputs/unit/orifice_area"]', 'placeholder')) === paperOrifice);
  check('a required variant (excitation) offers no "(default)"', !(await page.$$eval('select[name="/inputs/excitation"] option', (o) => o.map((x) => x.textContent))).some((t) => /default/.test(t)));
  check('required fields are marked (amplitude: required attribute and *)', await page.$eval('input[name="/inputs/excitation/amplitude"]', (i) => i.required && !!i.closest('.field').querySelector('.req')));
  await page.selectOption('select[name="/inputs/unit/preset"]', 'bmp1-station-unit');
  const ph = await page.getAttribute('input[name="/inputs/unit/orifice_area"]', 'placeholder');
  check('choosing the unit preset shows its orifice area as the placeholder', !!bmpUnit && Number(ph) === bmpUnit.values.orifice_area, `${ph} vs ${bmpUnit && bmpUnit.values.orifice_area}`);
  await page.selectOption('select[name="/inputs/unit/preset"]', '');
  await page.selectOption('select[name="/inputs/excitation"]', 'sine');
  await page.fill('input[name="/inputs/excitation/amplitude"]', '-0.05');
  await page.fill('input[name="/inputs/excitation/frequency"]', '1');
  const [bad] = await Promise.all([
    page.waitForResponse((r) => r.url().includes('/processes/hsu-sine/execution')),
    page.click('#submit-job'),
  ]);
  const problem = await bad.json();
  check('the server answers 400 for a negative amplitude', bad.status() === 400, `HTTP ${bad.status()}`);
  const ptrs = (problem.errors || []).map((e) => e.pointer);
  check('the 400 names /inputs/excitation/amplitude', ptrs.includes('/inputs/excitation/amplitude'), JSON.stringify(ptrs));
  const fieldErr = await page.textContent('.field[data-pointer="/inputs/excitation/amplitude"] .field-error');
  const msg = (problem.errors || []).find((e) => e.pointer === '/inputs/excitation/amplitude');
  check('the message is shown at the amplitude field', !!msg && (fieldErr || '').includes(msg.message), `field shows "${fieldErr}"`);
  check('that field is marked invalid', await page.$eval('.field[data-pointer="/inputs/excitation/amplitude"]', (f) => f.classList.contains('invalid')));
  await shot('validation-error');

  // ---- 4b. one unit field overridden, no preset chosen, engineering units typed (a fresh form)
  await page.goto(`${BASE}/#/jobs`);
  await page.goto(`${BASE}/#/submit/hsu-sine`);
  await page.waitForSelector('#job-form[data-process="hsu-sine"]');
  await page.fill('input[name="/inputs/unit/bulk_modulus"]', '1,3e9');
  let sentEarly = false;
  const onReq = (r) => { if (r.url().includes('/execution')) sentEarly = true; };
  page.on('request', onReq);
  await page.click('#submit-job');
  await page.waitForTimeout(300);
  page.off('request', onReq);
  const nanMsg = await page.textContent('.field[data-pointer="/inputs/unit/bulk_modulus"] .field-error');
  check('"1,3e9" is "not a number" at the field, nothing sent', !sentEarly && /not a number/.test(nanMsg) &&
    await page.getAttribute('input[name="/inputs/unit/bulk_modulus"]', 'aria-invalid') === 'true', `"${nanMsg}" sent=${sentEarly}`);
  await shot('not-a-number', page, false);
  await page.fill('input[name="/inputs/unit/bulk_modulus"]', '');
  await page.fill('input[name="/inputs/unit/orifice_area"]', '2.5 mm^2');
  await page.fill('input[name="/inputs/excitation/amplitude"]', '60 mm');
  await page.fill('input[name="/inputs/excitation/frequency"]', '1');
  await page.locator('input[name="/inputs/excitation/frequency"]').blur();
  const sentNote = await page.textContent('.field[data-pointer="/inputs/unit/orifice_area"] .sent');
  check('the converted value is shown as it will be sent (2.5 mm^2 -> 2.5e-6 m²)', /2\.5e-6|0\.0000025/.test(sentNote), sentNote);
  await shot('units-typed', page, false);
  const [ovr] = await Promise.all([
    page.waitForResponse((r) => r.url().includes('/processes/hsu-sine/execution') && r.request().method() === 'POST'),
    page.click('#submit-job'),
  ]);
  const ovrBody = JSON.parse(ovr.request().postData());
  check('overriding one unit field without a preset: 201, sent {preset: paper-test-unit, orifice_area: 2.5e-6} and A = 0.06 m',
    ovr.status() === 201 && ovrBody.inputs.unit.preset === 'paper-test-unit' && ovrBody.inputs.unit.orifice_area === 2.5e-6 &&
    Object.keys(ovrBody.inputs.unit).length === 2 && ovrBody.inputs.excitation.amplitude === 0.06 && ovrBody.inputs.series === true,
    `${ovr.status()} ${JSON.stringify(ovrBody.inputs)}`);
  await page.waitForURL(/#\/jobs\/[^/?]+$/);
  const ovrId = (await ovr.json()).jobID;
  const ovrSt = await apiWait(ovrId);
  check('that job runs to success', ovrSt.status === 'successful', `${ovrSt.status} ${ovrSt.message || ''}`);

  // ---- 4c. ride-compare: the vehicle picker sends two named vehicles
  await page.goto(`${BASE}/#/submit/ride-compare`);
  await page.waitForSelector('#job-form[data-process="ride-compare"]');
  const picked = await page.$$eval('.list-item select[name$="/preset"]', (s) => s.map((x) => x.value));
  check('ride-compare starts with two vehicles picked from presets', picked.length === 2 && picked[0] === 'bmp1', JSON.stringify(picked));

  // ---- 5. every process's page with real data
  for (const [p, id] of Object.entries(extra)) {
    const st = await apiWait(id);
    await openJob(id);
    const fin = await page.getAttribute('.page', 'data-final');
    check(`${p} job page reaches ${st.status}`, fin === st.status && st.status === 'successful', `page ${fin}, API ${st.status} ${st.message || ''}`);
    const n = await page.$$eval('canvas[data-chart]', (cs) => cs.map((c) => (window.Chart.getChart(c) ? window.Chart.getChart(c).data.datasets.length : 0)));
    check(`${p} page draws its plots (${n.length} charts)`, n.length > 0 && n.every((k) => k > 0), JSON.stringify(n));
    await shot(`job-${p}`);
  }
  if (extra['ride-modes']) {
    const res = await apiGet(`/jobs/${extra['ride-modes']}/results`);
    await openJob(extra['ride-modes']);
    const shown = await page.$$eval('table[data-table="modes"] td[data-field="frequency"]', (tds) => tds.map((t) => Number(t.dataset.value)));
    check('modes table = the API\'s frequencies', JSON.stringify(shown) === JSON.stringify(res.modes.map((m) => m.frequency)));
  }
  if (extra['hsu-validate']) {
    const res = await apiGet(`/jobs/${extra['hsu-validate']}/results`);
    await openJob(extra['hsu-validate']);
    const r2 = await page.getAttribute('table[data-table="metrics"] td[data-field="r2"]', 'data-value');
    check('validation metrics table = the API\'s r2', Number(r2) === res.metrics.r2, `${r2} vs ${res.metrics.r2}`);
  }
  if (extra['hsu-calibrate']) {
    const res = await apiGet(`/jobs/${extra['hsu-calibrate']}/results`);
    await openJob(extra['hsu-calibrate']);
    const shown = Number(await page.getAttribute('table[data-table="parameters"] td[data-field="value"]', 'data-value'));
    check('calibration table = the API\'s fitted orifice area', shown === res.parameters.orifice_area, `${shown}`);
    check(`calibration recovers the orifice area of the run it was given (${paperOrifice} m²)`,
      paperOrifice !== null && Math.abs(res.parameters.orifice_area / paperOrifice - 1) < 1e-3, `${res.parameters.orifice_area}`);
    await page.click('#save-unit');
    await page.waitForSelector('#set-msg:has-text("Stored as parameter set")');
    const setId = (await page.textContent('#set-msg')).match(/parameter set (\S+):/)[1];
    const stored = await apiGet(`/parameter-sets/${setId}`);
    const vals = stored.values || stored;
    check('the fitted unit stored from the page is the result\'s unit', vals.orifice_area === res.unit.orifice_area, JSON.stringify(vals).slice(0, 120));
    await shot('job-hsu-calibrate-stored', page, false);
  }
  for (const p of ['ride', 'ride-compare']) {
    if (!extra[p]) continue;
    const res = await apiGet(`/jobs/${extra[p]}/results`);
    await openJob(extra[p]);
    const su = res.units.summary;
    const show = (u) => u.replace(/\^2\b/g, '²').replace(/ s\//g, '·s/');
    // Every acceleration number on the page: the kv rows (value, unit cells) and the compare table's unit column.
    const rows = await page.$$eval('table[data-table] tr', (trs) => trs.map((tr) => {
      const f = tr.querySelector('td[data-field]');
      const kv = tr.querySelector('td.unit');
      const th = tr.querySelector('th');
      const cells = [...tr.querySelectorAll('td')].map((t) => t.textContent);
      return { field: f && f.dataset.field, kvUnit: kv && kv.textContent, th: th && th.textContent, cells };
    }));
    const acc = rows.filter((r) => /acceleration/.test(r.field || '') || (p === 'ride-compare' && /acceleration/.test(r.cells[0] || '')));
    const bad = acc.filter((r) => {
      const k = p === 'ride' ? r.field : r.cells[0].replace(/ /g, '_');
      const want = show(su[k] || '?');
      return (p === 'ride' ? r.kvUnit : r.cells[1]) !== want;
    });
    check(`${p}: every acceleration number shows its unit from the result's units (${acc.length} rows)`, acc.length >= 6 && bad.length === 0,
      JSON.stringify(bad.slice(0, 3)));
  }
  if (extra.ride) {
    await openJob(extra.ride);
    const fig = 'figure[data-figure="ride-seat"]';
    const rng = () => page.evaluate(() => { const c = window.Chart.getChart(document.querySelector('canvas[data-chart="ride-seat"]')); return [c.scales.x.min, c.scales.x.max]; });
    const r0 = await rng();
    const box = await (await page.$('canvas[data-chart="ride-seat"]')).boundingBox();
    await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await page.mouse.wheel(0, -300);
    await page.waitForTimeout(100);
    const r1 = await rng();
    const linked = await page.evaluate(() => { const c = window.Chart.getChart(document.querySelector('canvas[data-chart="ride-body"]')); return [c.scales.x.min, c.scales.x.max]; });
    check('mouse wheel zooms the time axis in', r1[1] - r1[0] < 0.9 * (r0[1] - r0[0]) && r1[0] >= r0[0] && r1[1] <= r0[1], `${r0} -> ${r1}`);
    check('the other time chart of the job follows (linked time axis)', Math.abs(linked[0] - r1[0]) < 1e-9 && Math.abs(linked[1] - r1[1]) < 1e-9, `${linked}`);
    await page.click(`${fig} button[data-action="reset"]`);
    const r2 = await rng();
    check('Reset zoom restores the range', r2[0] === r0[0] && r2[1] === r0[1], `${r2} vs ${r0}`);
    await shot('ride-zoom', page, false);
    for (const kind of ['png', 'svg']) {
      const [d] = await Promise.all([page.waitForEvent('download'), page.click(`${fig} button[data-action="${kind}"]`)]);
      const path = `${ART}/ride-seat.${kind}`;
      await d.saveAs(path);
      const size = statSync(path).size;
      const head = readFileSync(path).subarray(0, 8);
      const ok = kind === 'png' ? head[1] === 0x50 && head[2] === 0x4e && size > 2000
        : /<svg[\s\S]*<polyline/.test(readFileSync(path, 'utf8')) && size > 2000;
      check(`exported ${kind.toUpperCase()} of a figure exists and is a non-empty ${kind} (${size} bytes)`, ok);
    }
  }
  if (extra['ride-limit']) {
    const res = await apiGet(`/jobs/${extra['ride-limit']}/results`);
    await openJob(extra['ride-limit']);
    // Hover the roughness curve's point: its tooltip lists the runs behind it, with units.
    const px = await page.evaluate(() => { const c = window.Chart.getChart(document.querySelector('canvas[data-chart="ride-limit-roughness"]'));
      const e = c.getDatasetMeta(0).data[0]; const r = c.canvas.getBoundingClientRect(); return { x: r.left + e.x, y: r.top + e.y }; });
    await page.mouse.move(px.x, px.y);
    await page.waitForTimeout(150);
    const tip = await page.evaluate(() => { const c = window.Chart.getChart(document.querySelector('canvas[data-chart="ride-limit-roughness"]'));
      return c.tooltip && c.tooltip.body ? c.tooltip.body.map((b) => [...b.lines, ...b.after]).flat() : []; });
    const runs = res.roughness[0].runs;
    check(`ride-limit: hovering a point shows its ${runs.length} runs with units`, runs.length > 0 &&
      runs.every((r) => tip.some((t) => t.includes(`v ${r.speed} m/s`) && t.includes(' W'))) && tip.some((t) => /limit speed [\d.]+ m\/s/.test(t)), JSON.stringify(tip));
    const shown = await page.$$eval('table[data-table="ride-limit-roughness"] td[data-field="limit_speed"]', (t) => t.map((x) => Number(x.dataset.value)));
    check('ride-limit table = the API\'s limit speeds', JSON.stringify(shown) === JSON.stringify(res.roughness.map((p) => p.limit_speed)), JSON.stringify(shown));
    await shot('ride-limit-hover', page, false);
  }
  if (extra['ride-frequency-response']) {
    await openJob(extra['ride-frequency-response']);
    const scales = await page.evaluate(() => { const c = window.Chart.getChart(document.querySelector('canvas[data-chart="fr-bounce"]')); return [c.scales.x.type, c.scales.y.type]; });
    check('frequency response on log axes', scales[0] === 'logarithmic' && scales[1] === 'logarithmic', scales.join(','));
  }

  // ---- 5b. two ride jobs overlaid in the compare view: one chart, one time axis, linked zoom
  if (extra.ride) {
    const rideIn = { ...want.ride, vehicle: { preset: 'bmp1-station-unit' } };
    const second = await apiSubmit('ride', rideIn, ['browser-test', 'cmp']);
    const first = await apiSubmit('ride', want.ride, ['browser-test', 'cmp']);
    await apiWait(second); await apiWait(first);
    await page.goto(`${BASE}/#/jobs?tag=cmp`);
    await page.waitForSelector(`tr[data-job="${first}"] input.pick:not([disabled])`);
    await page.check(`tr[data-job="${first}"] input.pick`);
    await page.check(`tr[data-job="${second}"] input.pick`);
    await shot('jobs-picked', page, false);
    await page.click('#compare-picked');
    await page.waitForSelector('canvas[data-chart="cmp-ride-seat_acceleration"]');
    const cmp = await page.evaluate(() => {
      const c = window.Chart.getChart(document.querySelector('canvas[data-chart="cmp-ride-seat_acceleration"]'));
      return { n: c.data.datasets.length, scales: Object.keys(c.scales), x: [c.scales.x.min, c.scales.x.max],
        y: c.data.datasets.map((d) => d.data.slice(0, 50).map((p) => p.y)), labels: c.data.datasets.map((d) => d.label) };
    });
    const [ra, rb] = [await apiGet(`/jobs/${second}/results`), await apiGet(`/jobs/${first}/results`)];
    const same = (got, want2) => got.every((v, i) => v === want2[i]);
    check('two ride jobs overlaid on one chart with one x and one y axis, each its own API series',
      cmp.n === 2 && cmp.scales.join() === 'x,y' && same(cmp.y[0], rb.series.seat_acceleration) && same(cmp.y[1], ra.series.seat_acceleration) &&
      cmp.x[0] <= 0 && cmp.x[1] >= want.ride.duration - 1e-9, JSON.stringify({ n: cmp.n, s: cmp.scales, x: cmp.x, l: cmp.labels }));
    const box = await (await page.$('canvas[data-chart="cmp-ride-seat_acceleration"]')).boundingBox();
    await page.mouse.move(box.x + box.width * 0.3, box.y + box.height / 2);
    await page.mouse.wheel(0, -400);
    await page.waitForTimeout(100);
    const lk = await page.evaluate(() => ['cmp-ride-seat_acceleration', 'cmp-ride-zb'].map((n) => {
      const c = window.Chart.getChart(document.querySelector(`canvas[data-chart="${n}"]`)); return [c.scales.x.min, c.scales.x.max]; }));
    check('compare view: zooming one time axis zooms the other (linked)', lk[0][1] - lk[0][0] < 0.9 * want.ride.duration &&
      Math.abs(lk[0][0] - lk[1][0]) < 1e-9 && Math.abs(lk[0][1] - lk[1][1]) < 1e-9, JSON.stringify(lk));
    await page.click('figure[data-figure="cmp-ride-zb"] button[data-action="reset"]');
    const su = ra.units.summary;
    const accRows = await page.$$eval('table[data-table="compare-summary"] tbody tr', (trs) => trs.map((tr) => ({ k: tr.querySelector('td').dataset.key, u: tr.querySelector('td.unit').textContent }))
      .filter((r) => /acceleration/.test(r.k)));
    const accBad = accRows.filter((r) => r.u !== su[r.k].replace(/\^2\b/g, '²'));
    check(`compare view: every acceleration number shows its unit (${accRows.length} rows)`, accRows.length >= 6 && accBad.length === 0, JSON.stringify(accBad));
    await shot('compare-ride');

    // Thermal gas (MODEL 6.3): the same ride with thermal station units draws one gas
    // temperature line per station, in K, equal to the API's series; the polytropic ride
    // (second) and the unit's polytropic hsu-sine draw none; a thermal hsu-sine draws its own.
    const thermalUnit = { preset: 'bmp1-station-unit', gas_model: 'thermal', thermal_time_constant: 1.0 };
    const th = await apiSubmit('ride', { ...want.ride, vehicle: { preset: 'bmp1-station-unit', suspension: { type: 'hsu', unit: thermalUnit } } }, ['browser-test']);
    const thSine = await apiSubmit('hsu-sine', { ...want['hsu-sine'], unit: { preset: 'paper-test-unit', gas_model: 'thermal', thermal_time_constant: 1.0 } }, ['browser-test']);
    const gasChart = (name) => page.evaluate((n) => { const cv = document.querySelector(`canvas[data-chart="${n}"]`); const c = cv && window.Chart.getChart(cv);
      return c ? { y: c.data.datasets.map((d) => d.data.map((q) => q.y)), title: c.options.scales.y.title.text } : null; }, name);
    await openJob(second);
    check('no gas temperature chart for a polytropic hsu ride', (await page.$('canvas[data-chart="ride-gas-temperature"]')) === null && (await page.$('canvas[data-chart="ride-seat"]')) !== null);
    await apiWait(th);
    const rt = await apiGet(`/jobs/${th}/results`);
    await openJob(th);
    const g = await gasChart('ride-gas-temperature');
    check('a thermal ride draws the gas temperature of each station in K, equal to the API\'s series',
      g && Array.isArray(rt.series.gas_temperature) && g.y.length === rt.series.gas_temperature.length && g.y.length === rt.stations.length &&
      g.y.every((ys, j) => same(ys, rt.series.gas_temperature[j]) && ys.length === rt.series.t.length) && /\bK\b/.test(g.title),
      JSON.stringify(g && { n: g.y.length, title: g.title }));
    await shot('job-ride-thermal');
    if (extra['hsu-sine']) {
      await openJob(extra['hsu-sine']);
      check('no gas temperature chart for a polytropic hsu-sine', (await page.$('canvas[data-chart="sine-gas-temperature"]')) === null && (await page.$('canvas[data-chart="sine-fz"]')) !== null);
    }
    await apiWait(thSine);
    const rs = await apiGet(`/jobs/${thSine}/results`);
    await openJob(thSine);
    const gs = await gasChart('sine-gas-temperature');
    const cap = await page.textContent('figure[data-figure="sine-gas-temperature"] figcaption').catch(() => '');
    check('a thermal hsu-sine draws its gas temperature in K and names its gas hysteresis energy',
      gs && gs.y.length === 1 && gs.y[0].length === rs.series.t.length && same(gs.y[0], rs.series.gas_temperature) && /\bK\b/.test(gs.title) && /gas hysteresis energy \S+ J/.test(cap),
      JSON.stringify(gs && { n: gs.y.length, title: gs.title, cap }));
  }

  // ---- 5c. a rig CSV uploaded through the page = hsusim rig-import of the same file
  if (BIN) {
    const csv = `${SRC}/examples/rig-60mm-1hz.csv`;
    const cli = JSON.parse(execFileSync(`${BIN}/hsusim`, ['rig-import', csv, '--length', 'mm', '--force', 'kN', '--time', 'ms',
      '--velocity-sign', 'rebound', '--frequency', '1', '--name', 'sample rig'], { encoding: 'utf8', maxBuffer: 1 << 26 }));
    await page.goto(`${BASE}/#/sets`);
    await page.waitForSelector('#rig-file');
    await page.setInputFiles('#rig-file', csv);
    await page.selectOption('#rig-length', 'mm');
    await page.selectOption('#rig-force', 'kN');
    await page.selectOption('#rig-time', 'ms');
    await page.selectOption('#rig-sign', 'rebound');
    await page.fill('#rig-frequency', '1');
    await page.fill('#rig-name', 'sample rig');
    const [up] = await Promise.all([page.waitForResponse((r) => r.url().includes('/parameter-sets?') && r.request().method() === 'POST'), page.click('#rig-send')]);
    check('the page sends the CSV as text/csv with the options in the query', up.status() === 201 &&
      /^text\/csv/.test(up.request().headers()['content-type']) && /length=mm/.test(up.url()) && /velocity_sign=rebound/.test(up.url()), `${up.status()} ${up.url()}`);
    await page.waitForSelector('#rig-stored');
    const rigId = await page.textContent('#rig-stored');
    const stored = await apiGet(`/parameter-sets/${rigId}`);
    check(`the uploaded rig CSV is stored with the record hsusim rig-import gives (${cli.values.t.length} samples)`,
      stored.kind === 'rig_data' && stored.name === 'sample rig' && JSON.stringify(stored.values) === JSON.stringify(cli.values));
    await shot('sets-uploaded');
    await page.click('#rig-stored');
    await page.waitForSelector('table[data-table="set-values"]');
    await shot('set');
    // Start a validation from it, through the form.
    await page.click('a[href*="submit/hsu-validate"]');
    await page.waitForSelector('#job-form[data-process="hsu-validate"]');
    const [vr] = await Promise.all([page.waitForResponse((r) => r.url().includes('/processes/hsu-validate/execution')), page.click('#submit-job')]);
    const vbody = JSON.parse(vr.request().postData());
    check('hsu-validate started from the stored rig set sends {"data": {"parameter_set": id}} and is accepted',
      vr.status() === 201 && vbody.inputs.data && vbody.inputs.data.parameter_set === rigId, `${vr.status()} ${JSON.stringify(vbody.inputs)}`);
    await page.waitForURL(/#\/jobs\/[^/?]+$/); // the page moves to the new job first
    // Delete it from its page (two clicks).
    await page.goto(`${BASE}/#/sets/${rigId}`);
    await page.waitForSelector('#set-delete');
    await page.click('#set-delete');
    await Promise.all([page.waitForURL(/#\/sets$/), page.click('#set-delete')]);
    const gone = await fetch(`${BASE}/parameter-sets/${rigId}`, { headers: auth });
    check('a stored set deleted from its page is gone (404)', gone.status === 404, `${gone.status}`);
  }

  // ---- 5d. a past job's inputs loaded into the form, edited and run
  if (extra['hsu-sine']) {
    await page.goto(`${BASE}/#/submit/hsu-sine?from=${extra['hsu-sine']}`);
    await page.waitForSelector('#loaded-from:has-text("inputs of job")');
    const amp = await page.inputValue('input[name="/inputs/excitation/amplitude"]');
    check('the inputs of a past job are loaded into the form', Number(amp) === want['hsu-sine'].excitation.amplitude, amp);
    await page.fill('input[name="/inputs/excitation/amplitude"]', '40 mm');
    const [er] = await Promise.all([page.waitForResponse((r) => r.url().includes('/processes/hsu-sine/execution')), page.click('#submit-job')]);
    const eb = JSON.parse(er.request().postData());
    await page.waitForURL(/#\/jobs\/[^/?]+$/);
    check('edited and run: 201 with amplitude 0.04 and the job\'s other inputs', er.status() === 201 && eb.inputs.excitation.amplitude === 0.04 &&
      eb.inputs.unit.orifice_area === paperOrifice, `${er.status()} ${JSON.stringify(eb.inputs).slice(0, 160)}`);
  }

  // ---- 5e. a phone (390 x 844): every page reflows, the document is never wider than the screen
  {
    const phone = await browser.newContext({ viewport: { width: 390, height: 844 }, deviceScaleFactor: 1 });
    await phone.addInitScript((t) => sessionStorage.setItem('hsusim.token', t), TOKEN);
    const p4 = await phone.newPage();
    p4.on('pageerror', (e) => pageErrors.push(`390px: ${e}`));
    const pages = [['jobs', '#/jobs'], ['submit-hsu-sine', '#/submit/hsu-sine'], ['submit-ride-compare', '#/submit/ride-compare'],
      ['job-hsu-sweep', `#/jobs/${sweepId}`], ['sets', '#/sets'], ['settings', '#/settings']];
    if (extra.ride) pages.push(['job-ride', `#/jobs/${extra.ride}`]);
    if (extra['ride-compare']) pages.push(['job-ride-compare', `#/jobs/${extra['ride-compare']}`]);
    for (const [name, hash] of pages) {
      await p4.goto(`${BASE}/${hash}`);
      await p4.waitForTimeout(hash.startsWith('#/jobs/') ? 1500 : 600);
      const w = await p4.evaluate(() => ({ doc: document.documentElement.scrollWidth, body: document.body.scrollWidth, vw: window.innerWidth }));
      check(`390 px: ${name} is no wider than the viewport (${w.doc} px)`, w.doc <= w.vw && w.body <= w.vw, JSON.stringify(w));
      await shot(`390-${name}`, p4, ['jobs', 'submit-ride-compare', 'job-ride', 'sets'].includes(name));
    }
    await phone.close();
  }

  // ---- 6. the list is live: a job submitted behind the page's back appears and finishes there
  await page.goto(`${BASE}/#/jobs`);
  await page.waitForSelector('table[data-table="jobs"] tbody tr[data-job]');
  // A ride of 200 s over an ISO 8608 class C road on hydro-gas units: a few seconds of work,
  // several times the list's 1 s refresh while a job runs. (60 s of road was 3.8 s of CPU
  // before the compiled vector operations and the tabulated road, 1.7 s after: on the idle
  // machine the list then first saw the job successful. 200 s: 4.3 s of CPU, measured.)
  const live = await apiSubmit('ride', { vehicle: { preset: 'bmp1', suspension: { type: 'hsu' } },
    road: { type: 'iso8608', class: 'C', speed: 10 }, duration: 200 }, ['browser-test', 'live']);
  await page.waitForSelector(`tr[data-job="${live}"]`, { timeout: 15000 });
  const liveSeen = [];
  let shotRunning = false;
  for (const end = Date.now() + 300000; Date.now() < end;) {
    const st = await page.getAttribute(`tr[data-job="${live}"]`, 'data-status');
    const pr = await page.getAttribute(`tr[data-job="${live}"] .progress`, 'title');
    if (!liveSeen.length || liveSeen[liveSeen.length - 1] !== `${st} ${pr}`) liveSeen.push(`${st} ${pr}`);
    if (st === 'running' && !shotRunning) { shotRunning = true; await shot('jobs-live', page, false); }
    if (st === 'successful') break;
    await page.waitForTimeout(200);
  }
  const pcts = liveSeen.map((x) => parseFloat(x.split(' ')[1]));
  check(`the list follows a new job without a reload, progress never going back (${liveSeen.join(' → ')})`,
    /^successful 100/.test(liveSeen[liveSeen.length - 1] || '') && liveSeen.some((x) => /^running /.test(x)) &&
    pcts.every((v, i) => i === 0 || v >= pcts[i - 1]));
  await shot('jobs');

  // ---- 7. dismiss a job from its page
  const victim = await apiSubmit('hsu-sweep', { series: true }, ['browser-test', 'dismiss-me']);
  await page.goto(`${BASE}/#/jobs/${victim}`);
  await page.waitForSelector('#dismiss');
  await page.click('#dismiss');
  await page.click('#dismiss');
  await page.waitForSelector('.badge.st-dismissed', { timeout: 30000 });
  const vs = await apiGet(`/jobs/${victim}`);
  check('dismissed from the page: the API says dismissed', vs.status === 'dismissed', vs.status);
  await shot('job-dismissed', page, false);

  // ---- 8. job list: filters and paging
  await page.goto(`${BASE}/#/jobs?process=hsu-sweep`);
  await page.waitForSelector('table[data-table="jobs"] tbody tr[data-job]');
  const procs = await page.$$eval('table[data-table="jobs"] tbody tr[data-job] td:nth-child(3)', (t) => t.map((x) => x.textContent));
  check('process filter shows only hsu-sweep jobs', procs.length >= 3 && procs.every((x) => x === 'hsu-sweep'), procs.join(','));
  await page.goto(`${BASE}/#/jobs?status=dismissed`);
  await page.waitForSelector('table[data-table="jobs"] tbody tr[data-job]');
  const sts = await page.$$eval('table[data-table="jobs"] tbody tr[data-job]', (t) => t.map((x) => x.dataset.status));
  check('status filter shows only dismissed jobs', sts.length >= 1 && sts.every((x) => x === 'dismissed'), sts.join(','));
  await page.goto(`${BASE}/#/jobs?tag=dismiss-me`);
  await page.waitForSelector('table[data-table="jobs"] tbody tr[data-job]');
  const tagged = await page.$$eval('table[data-table="jobs"] tbody tr[data-job]', (t) => t.map((x) => x.dataset.job));
  check('tag filter shows the one tagged job', tagged.length === 1 && tagged[0] === victim, tagged.join(','));
  const all = (await apiGet('/jobs?limit=1000')).jobs.map((j) => j.jobID);
  await page.goto(`${BASE}/#/jobs?limit=4`);
  const seen = [];
  for (let i = 0; i < 10; i++) {
    await page.waitForSelector('table[data-table="jobs"] tbody tr[data-job]');
    seen.push(...await page.$$eval('table[data-table="jobs"] tbody tr[data-job]', (t) => t.map((x) => x.dataset.job)));
    if (!await page.$('#page-next')) break;
    await Promise.all([page.waitForURL(/page=/), page.click('#page-next')]);
    await page.waitForFunction((prev) => !document.querySelector(`tr[data-job="${prev}"]`), seen[seen.length - 1]);
  }
  check(`paging by the next link shows every job once, newest first (${all.length} jobs)`,
    JSON.stringify(seen) === JSON.stringify(all.slice(0, seen.length)) && seen.length === Math.min(all.length, 40),
    `${seen.length} seen`);

  // ---- 9. without the token, a write is refused and the page says so
  if (TOKEN) {
    const p2 = await context.newPage();
    await p2.goto(`${BASE}/#/submit/hsu-sine`);
    await p2.waitForSelector('#job-form');
    const [r401] = await Promise.all([p2.waitForResponse((r) => r.url().includes('/execution')), p2.click('#submit-job')]);
    const shownErr = await p2.textContent('#form-errors');
    check('a new tab has no token: submit gets 401, shown on the page', r401.status() === 401 && /401/.test(shownErr), `${r401.status()} "${shownErr}"`);
    await p2.close();
  }

  // ---- 10. from another origin (CORS), with ?api= pointing at the server
  if (XORIGIN) {
    const p3 = await context.newPage();
    p3.on('pageerror', (e) => pageErrors.push(`cross-origin: ${e}`));
    await p3.goto(`${XORIGIN}/index.html?api=${encodeURIComponent(BASE)}#/jobs/${sweepId}`);
    await p3.evaluate((t) => sessionStorage.setItem('hsusim.token', t), TOKEN);
    await p3.reload();
    await p3.waitForSelector('.page[data-final]', { timeout: 60000 });
    const n3 = await p3.evaluate(() => { const c = document.querySelector('canvas[data-chart="sweep-fz"]'); return c ? window.Chart.getChart(c).data.datasets.length : 0; });
    check(`from another origin (${XORIGIN}) the sweep page loads with its 35 loops`, n3 === 35, `got ${n3}`);
    await p3.screenshot({ path: `${ART}/dashboard-cross-origin.png` });
    await p3.close();
  }
  check('no JavaScript errors on any page', pageErrors.length === 0, pageErrors.slice(0, 5).join(' | '));
} catch (e) {
  check('browser test ran to the end', false, e.stack || String(e));
  try { await page.screenshot({ path: `${ART}/dashboard-failure.png`, fullPage: true }); } catch (e2) { /* browser gone */ }
} finally {
  await browser.close();
}
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
