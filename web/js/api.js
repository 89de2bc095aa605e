// api.js: the HTTP client of the dashboard (API.md "HTTP resources").
//
// The API base URL is empty (same origin as the page) unless set in the settings page or by
// ?api=URL in the page address; it is kept in localStorage (it is no secret). The bearer
// token is kept in sessionStorage only: it lives as long as the browser tab and is never
// written anywhere else. Cross-origin use needs hsusimd started with --cors-origin for the
// page's origin.

const BASE_KEY = 'hsusim.apiBase';
const TOKEN_KEY = 'hsusim.token';

export function apiBase() {
  const q = new URLSearchParams(location.search).get('api');
  if (q !== null) localStorage.setItem(BASE_KEY, q.replace(/\/+$/, ''));
  return (localStorage.getItem(BASE_KEY) || '').replace(/\/+$/, '');
}
export function setApiBase(url) {
  localStorage.setItem(BASE_KEY, (url || '').trim().replace(/\/+$/, ''));
}
export function token() { return sessionStorage.getItem(TOKEN_KEY) || ''; }
export function setToken(t) {
  if (t) sessionStorage.setItem(TOKEN_KEY, t.trim());
  else sessionStorage.removeItem(TOKEN_KEY);
}

// An absolute URL for a path ("/jobs") or for an href the server returned (absolute or not).
export function url(pathOrHref) {
  if (/^https?:\/\//i.test(pathOrHref)) return pathOrHref;
  const base = apiBase() || location.origin;
  return new URL(pathOrHref, base + '/').href;
}

export class ApiError extends Error {
  constructor(status, problem, text) {
    super((problem && (problem.detail || problem.title)) || text || `HTTP ${status}`);
    this.status = status;
    this.problem = problem; // RFC 9457 document, with "errors" [{pointer, message}] on a 400
  }
}

function headers(extra) {
  const h = { Accept: 'application/json', ...extra };
  const t = token();
  if (t) h.Authorization = `Bearer ${t}`;
  return h;
}

async function parse(resp) {
  const type = resp.headers.get('Content-Type') || '';
  const text = await resp.text();
  let doc = null;
  if (/json/.test(type) || /^\s*[{[]/.test(text)) {
    try { doc = JSON.parse(text); } catch (e) { doc = null; }
  }
  if (!resp.ok) throw new ApiError(resp.status, doc, text.slice(0, 300));
  return { doc, text, resp };
}

export async function get(path) {
  const r = await fetch(url(path), { headers: headers() });
  return (await parse(r)).doc;
}

export async function getText(path, accept) {
  const r = await fetch(url(path), { headers: headers({ Accept: accept }) });
  return (await parse(r)).text;
}

export async function postJson(path, body) {
  const r = await fetch(url(path), {
    method: 'POST', headers: headers({ 'Content-Type': 'application/json' }), body: JSON.stringify(body),
  });
  return (await parse(r)).doc;
}

// A text body (a rig's CSV export: text/csv), answered with JSON.
export async function postText(path, text, type) {
  const r = await fetch(url(path), { method: 'POST', headers: headers({ 'Content-Type': type }), body: text });
  return (await parse(r)).doc;
}

export async function del(path) {
  const r = await fetch(url(path), { method: 'DELETE', headers: headers() });
  return (await parse(r)).doc;
}

// Submits a job asynchronously; returns the status document (with jobID).
export async function execute(processId, inputs, tags) {
  const body = { inputs };
  if (tags && tags.length) body.tags = tags;
  const r = await fetch(url(`/processes/${encodeURIComponent(processId)}/execution`), {
    method: 'POST',
    headers: headers({ 'Content-Type': 'application/json', Prefer: 'respond-async' }),
    body: JSON.stringify(body),
  });
  const { doc, resp } = await parse(r);
  if (doc && !doc.jobID) {
    const loc = resp.headers.get('Location');
    if (loc) doc.jobID = loc.replace(/.*\/jobs\//, '');
  }
  // What this tab submitted, for the job page when the server does not publish a job's inputs.
  if (doc && doc.jobID) {
    try { sessionStorage.setItem(`hsusim.submitted.${doc.jobID}`, JSON.stringify(inputs)); } catch (e) { /* storage full */ }
  }
  return doc;
}

export function submittedInputs(jobId) {
  try { return JSON.parse(sessionStorage.getItem(`hsusim.submitted.${jobId}`) || 'null'); } catch (e) { return null; }
}
