// The regocal web page: hash routes over the HTTP API (docs/openapi.json).
//   #jobs, #diagnoses, #runs          lists (jobs and diagnoses refresh every 2 s)
//   #job/ID, #diagnosis/ID, #run/KEY  one item (#run/KEY/files: the run, scrolled to its files)
//   #job/ID/cancel, #diagnosis/ID/cancel  the cancel action of that item (what its button does)
// Read-only requests send no token. An action refused for want of the token asks for it in the
// page and keeps it in `token`, a variable of this page: never in localStorage, sessionStorage or
// a cookie.
"use strict";

let token = null;
let timer = null;

const $ = (sel) => document.querySelector(sel);
const esc = (s) => String(s ?? "").replace(/[&<>"']/g, (c) => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;"}[c]));
const num = (v, digits = 4) => (typeof v === "number" && isFinite(v) ? Number(v.toPrecision(digits)).toString() : "-");

function notice(text, kind) {
  const n = $("#notice");
  n.textContent = text || "";
  n.className = kind || "";
}

function showTokenState() {
  $("#token-state").textContent = token ? "token in memory (this tab only)" : "no token in memory";
  $("#forget-token").hidden = !token;
}

async function api(path, options = {}) {
  const r = await fetch(path, options);
  const text = await r.text();
  let body = null;
  try { body = text ? JSON.parse(text) : null; } catch (e) { body = text; }
  if (!r.ok) {
    const err = body && body.error ? body.error : {status: r.status, field: null, message: String(text)};
    const e = new Error(`${err.status}${err.field ? " (" + err.field + ")" : ""}: ${err.message}`);
    e.status = r.status;
    throw e;
  }
  return body;
}

// An action: sent with the token in memory, if any (a server without a token needs none). When
// the server refuses it (401), the refusal is shown with a form for the token; the token entered
// there is kept in memory and the action is sent again. No blocking dialog.
async function act(method, path, what) {
  const headers = token ? {Authorization: "Bearer " + token} : {};
  try {
    const body = await api(path, {method, headers});
    notice(`${what}: ${body && body.state ? body.state : "done"}`, "ok");
    return body;
  } catch (e) {
    if (e.status === 401) {
      token = null;
      showTokenState();
      askToken(`${what} refused by the server: ${e.message}`, () => act(method, path, what).then(route));
    } else {
      notice(`${what} refused by the server: ${e.message}`, "error");
    }
    return null;
  }
}

function askToken(message, retry) {
  const n = $("#notice");
  n.className = "error";
  n.innerHTML = `${esc(message)} <form id="token-form">token <input type="password" id="token-input" autocomplete="off">
    <button>send again</button></form>`;
  $("#token-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    const t = $("#token-input").value.trim();
    if (!t) return;
    token = t;
    showTokenState();
    notice("");
    retry();
  });
}

function bar(done, budget) {
  if (!budget) return "";
  return `<progress max="${budget}" value="${Math.min(done, budget)}"></progress> ${done}/${budget}`;
}

function timeLeft(p) {
  if (!p || p.time_left_s === null || p.time_left_s === undefined) return "-";
  const s = p.time_left_s;
  return s < 120 ? `${s.toFixed(0)} s` : s < 7200 ? `${(s / 60).toFixed(0)} min` : `${(s / 3600).toFixed(1)} h`;
}

function stateCell(state) { return `<td class="state-${esc(state)}">${esc(state)}</td>`; }
const active = (state) => state === "queued" || state === "running";

// ---- lists ----

async function jobsView() {
  const d = await api("/v1/jobs?limit=200");
  const rows = d.jobs.map((j) => {
    const p = j.progress || {};
    return `<tr data-job="${j.id}"><td><a href="#job/${j.id}">${j.id}</a></td><td>${esc(j.name)}</td><td>${esc(j.simulant)}</td>${stateCell(j.state)}
      <td>${bar(p.evaluations_done || 0, p.evaluations_budget || 0)}</td><td class="num">${num(p.best_misfit)}</td>
      <td class="num">${timeLeft(p)}</td><td>${esc(p.stage)}</td><td>${esc(j.created_at)}</td>
      <td>${active(j.state) ? `<button data-cancel-job="${j.id}">cancel</button>` : ""}</td></tr>`;
  });
  $("#view").innerHTML = `<h2>Calibration jobs</h2><table id="jobs"><tr><th>id</th><th>name</th><th>simulant</th><th>state</th>
    <th>evaluations</th><th>best misfit</th><th>time left</th><th>stage</th><th>created</th><th></th></tr>${rows.join("")}</table>
    ${d.jobs.length ? "" : '<p class="muted">no jobs yet: <code>regocal submit JOB.json --server URL</code></p>'}`;
  document.querySelectorAll("[data-cancel-job]").forEach((b) =>
    b.addEventListener("click", () => act("DELETE", `/v1/jobs/${b.dataset.cancelJob}`, `cancel job ${b.dataset.cancelJob}`)));
  return true;
}

async function diagnosesView() {
  const d = await api("/v1/diagnoses?limit=200");
  const rows = d.diagnoses.map((j) => {
    const p = j.progress || {};
    return `<tr><td><a href="#diagnosis/${j.id}">${j.id}</a></td><td>${esc(j.name)}</td><td>${esc(j.simulant)}</td>${stateCell(j.state)}
      <td>${esc(p.stage)}</td><td class="num">${p.evaluations_done ?? "-"}</td><td>${esc(p.message)}</td><td>${esc(j.created_at)}</td>
      <td>${active(j.state) ? `<button data-cancel-diagnosis="${j.id}">cancel</button>` : ""}</td></tr>`;
  });
  $("#view").innerHTML = `<h2>Diagnoses</h2><table id="diagnoses"><tr><th>id</th><th>name</th><th>simulant</th><th>state</th><th>stage</th>
    <th>evaluations</th><th>message</th><th>created</th><th></th></tr>${rows.join("")}</table>`;
  document.querySelectorAll("[data-cancel-diagnosis]").forEach((b) =>
    b.addEventListener("click", () => act("DELETE", `/v1/diagnoses/${b.dataset.cancelDiagnosis}`, `cancel diagnosis ${b.dataset.cancelDiagnosis}`)));
  return true;
}

// Past runs: the filters of GET /v1/runs (experiment, simulant, param=dotted.key=min:max).
function runsQuery(form) {
  const q = new URLSearchParams();
  for (const name of ["experiment", "simulant"]) if (form[name].value.trim()) q.append(name, form[name].value.trim());
  if (form.param_key.value.trim()) q.append("param", `${form.param_key.value.trim()}=${form.param_min.value.trim()}:${form.param_max.value.trim()}`);
  return q;
}

async function runsView() {
  const version = await api("/v1/version");
  const saved = new URLSearchParams(location.hash.split("?")[1] || "");
  const options = ['<option value="">any</option>'].concat(version.experiments.map((e) =>
    `<option ${saved.get("experiment") === e ? "selected" : ""}>${esc(e)}</option>`));
  const [pk, range] = (saved.get("param") || "").split("=");
  const [pmin, pmax] = (range || ":").split(":");
  $("#view").innerHTML = `<h2>Past runs</h2>
    <form class="search" id="run-search">
      <label>experiment<select name="experiment">${options.join("")}</select></label>
      <label>simulant<input name="simulant" value="${esc(saved.get("simulant"))}" placeholder="LHS-1"></label>
      <label>parameter (dotted key)<input name="param_key" value="${esc(pk)}" placeholder="pairs.lhs1-lhs1.sliding_friction" size="32"></label>
      <label>min<input name="param_min" value="${esc(pmin)}" size="8"></label>
      <label>max<input name="param_max" value="${esc(pmax)}" size="8"></label>
      <button>search</button> <button type="button" id="runs-csv">download CSV</button>
    </form><div id="run-list">searching...</div>`;
  const form = $("#run-search");
  form.addEventListener("submit", (ev) => { ev.preventDefault(); location.hash = "runs?" + runsQuery(form).toString(); });
  $("#runs-csv").addEventListener("click", () => downloadCsv(runsQuery(form)));
  const q = runsQuery(form);
  q.append("limit", "200");
  try {
    const d = await api("/v1/runs?" + q.toString());
    const rows = d.runs.map((r) => `<tr><td><a href="#run/${esc(r.key)}"><code>${esc(r.key.slice(0, 12))}</code></a></td><td>${esc(r.experiment)}</td>
      <td>${esc(r.simulant)}</td><td>${esc(r.fidelity)}</td><td class="num">${r.seed ?? "-"}</td><td class="num">${num(r.wall_s, 3)}</td><td>${esc(r.created_at)}</td>
      <td><a href="#run/${esc(r.key)}/files" data-files="${esc(r.key)}">files</a></td></tr>`);
    $("#run-list").innerHTML = `<table id="runs"><tr><th>key</th><th>experiment</th><th>simulant</th><th>fidelity</th><th>seed</th><th>wall [s]</th>
      <th>created</th><th>VTK / CSV</th></tr>${rows.join("")}</table><p class="muted">${d.runs.length} run(s)${d.next ? ", more: narrow the search" : ""}</p>`;
  } catch (e) {
    $("#run-list").innerHTML = `<p class="error">${esc(e.message)}</p>`;
  }
  return false;
}

// GET /v1/runs with Accept: text/csv, saved as a file (a plain link cannot send that header).
async function downloadCsv(q) {
  const r = await fetch("/v1/runs?" + q.toString(), {headers: {Accept: "text/csv"}});
  if (!r.ok) { notice(`CSV export refused: ${r.status} ${await r.text()}`, "error"); return; }
  saveBlob(await r.blob(), "runs.csv");
}

function saveBlob(blob, name) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = name;
  document.body.appendChild(a);
  a.click();
  a.remove();
}

// ---- items ----

function bytes(n) {
  return n < 1e3 ? `${n} B` : n < 1e6 ? `${(n / 1e3).toFixed(1)} kB` : `${(n / 1e6).toFixed(1)} MB`;
}

// The engine files the server kept for the run (GET /v1/simulations/{key}/files), each a download.
function runFiles(listing) {
  if (!listing.files.length) return `<p class="muted" id="no-run-files">No files: ${esc(listing.note)}. Re-run its config with
    <code>regocal simulate CONFIG --out DIR</code> for the VTK and CSV files.</p>`;
  const rows = listing.files.map((f) => `<tr><td><a href="${esc(f.url)}" download data-run-file="${esc(f.name)}">${esc(f.name)}</a></td>
    <td class="num">${bytes(f.size_bytes)}</td></tr>`);
  return `<table id="run-files"><tr><th>file</th><th>size</th></tr>${rows.join("")}</table>
    <p class="muted">${listing.files.length} file(s), ${bytes(listing.total_bytes)}; VTK files open in ParaView.</p>`;
}

async function runView(key, action) {
  const r = await api(`/v1/runs/${encodeURIComponent(key)}`);
  const listing = await api(`/v1/simulations/${encodeURIComponent(r.key)}/files`);
  $("#view").innerHTML = `<h2>Run <code>${esc(r.key)}</code></h2>
    <p>${esc(r.experiment)}, ${esc(r.simulant || "no simulant")}, engine ${esc(r.engine_version)}, ${num(r.wall_s, 3)} s wall, stored ${esc(r.created_at)}</p>
    <p><button id="dl-run">download run JSON</button></p>
    <h3 id="files">Files</h3>${runFiles(listing)}
    <h3>Inputs</h3><pre>${esc(JSON.stringify(r.inputs, null, 2))}</pre><h3>Results</h3><pre>${esc(JSON.stringify(r.results, null, 2))}</pre>`;
  $("#dl-run").addEventListener("click", () => saveBlob(new Blob([JSON.stringify(r, null, 2)], {type: "application/json"}), `run-${r.key.slice(0, 12)}.json`));
  if (action === "files") $("#files").scrollIntoView();
  return false;
}

function parametersTable(result) {
  const rows = Object.entries(result.parameters || {}).map(([name, p]) => `<tr><td>${esc(name)}</td><td class="num">${num(p.value)}</td>
    <td class="num">&plusmn; ${num(p.stderr, 2)}</td><td>${esc(p.unit)}</td><td>[${num(p.bounds[0])}, ${num(p.bounds[1])}]</td><td>${esc(p.solve)}</td>
    <td>${p.determined ? "yes" : "<b>no</b>"}</td></tr>`);
  return `<table id="parameters"><tr><th>parameter</th><th>value</th><th>standard error</th><th>unit</th><th>bounds</th><th>solved by</th>
    <th>determined</th></tr>${rows.join("")}</table>`;
}

function targetsTable(result) {
  const rows = Object.entries(result.residuals || {}).map(([name, t]) => `<tr><td>${esc(name)}</td><td>${esc(t.experiment)}: ${esc(t.field)}</td>
    <td class="num">${num(t.measured)} &plusmn; ${num(t.sigma, 2)}</td><td class="num">${num(t.simulated)}</td><td class="num">${num(t.surrogate)}
    &plusmn; ${num(t.surrogate_sd, 2)}</td><td class="num">${num(t.normalised_residual, 3)}</td><td>${esc(t.unit)}</td></tr>`);
  return `<table id="targets"><tr><th>target</th><th>field</th><th>measured</th><th>DEM</th><th>surrogate</th><th>(DEM - measured) / sigma</th>
    <th>unit</th></tr>${rows.join("")}</table>`;
}

function ridgeReport(result) {
  const r = result.ridge;
  if (!r) return "<p>No ridge: the targets pin the searched parameters down together.</p>";
  const dir = Object.entries(r.direction || {}).map(([k, v]) => `${esc(k)} ${num(v, 3)}`).join(", ");
  return `<p>Ridge along ${esc((r.parameters || []).join(", "))} (direction ${dir}; condition number ${esc(r.condition_number)},
    largest |correlation| ${num(r.max_abs_correlation, 3)}).</p><p>What would break it: ${esc(r.breaker)}</p>`;
}

function plots(job) {
  const names = (job.result && job.result.plots) || [];
  return `<div class="plots" id="plots">${names.map((n) =>
    `<img alt="${esc(n)}" data-plot="${esc(n)}" src="/v1/jobs/${job.id}/plots/${encodeURIComponent(n)}">`).join("")}</div>`;
}

// Marks each plot rendered="yes" once it has drawn (the page's own check, read by the web test).
// Listeners, not inline handlers: the page's Content-Security-Policy allows no inline script.
function watchPlots() {
  document.querySelectorAll("img[data-plot]").forEach((img) => {
    const mark = () => { img.dataset.rendered = img.complete && img.naturalWidth > 0 ? "yes" : "no"; };
    if (img.complete) mark();
    img.addEventListener("load", mark);
    img.addEventListener("error", mark);
  });
}

async function jobView(id, action) {
  if (action === "cancel") await act("DELETE", `/v1/jobs/${id}`, `cancel job ${id}`);
  const j = await api(`/v1/jobs/${id}`);
  const p = j.progress || {};
  let html = `<h2>Job ${j.id}: ${esc(j.name)}</h2><p>simulant ${esc(j.simulant)}, <span class="state-${esc(j.state)}" id="job-state">${esc(j.state)}</span>,
    attempt ${j.attempts}, created ${esc(j.created_at)} ${active(j.state) ? `<button id="cancel">cancel</button>` : ""}</p>
    <p>${bar(p.evaluations_done || 0, p.evaluations_budget || 0)} evaluations (${p.evaluations_cached ?? 0} cached), best misfit ${num(p.best_misfit)},
    time left ${timeLeft(p)}, stage ${esc(p.stage)}</p>`;
  if (j.error) html += `<p class="state-failed">${esc(j.error)}</p>`;
  const r = j.result;
  if (r) {
    html += `<h3>Parameters</h3>${parametersTable(r)}<h3>Targets against the DEM</h3>${targetsTable(r)}
      <p>misfit ${num(r.misfit)} (threshold ${num(r.misfit_threshold)}), ${esc(r.stop_reason)}; ${r.evaluations_simulated} simulated,
      ${r.evaluations_cached} cached</p><h3>Misfit history</h3><p id="misfit-history">${(r.misfit_history || []).map((m) => num(m, 3)).join(", ")}</p>
      <h3>Ridge report</h3>${ridgeReport(r)}<h3>Plots</h3>${plots(j)}`;
  }
  $("#view").innerHTML = html;
  watchPlots();
  if ($("#cancel")) $("#cancel").addEventListener("click", () => act("DELETE", `/v1/jobs/${id}`, `cancel job ${id}`).then(route));
  return active(j.state);
}

// Markdown of report.md (diagnosis_markdown): headings, paragraphs, lists, tables, code, emphasis.
function markdown(md) {
  const inline = (s) => esc(s).replace(/`([^`]+)`/g, "<code>$1</code>").replace(/\*\*([^*]+)\*\*/g, "<b>$1</b>").replace(/\*([^*]+)\*/g, "<i>$1</i>");
  const out = [];
  const lines = md.split("\n");
  for (let i = 0; i < lines.length; i++) {
    const line = lines[i];
    if (/^#{1,6} /.test(line)) {
      const n = line.match(/^#+/)[0].length;
      out.push(`<h${n}>${inline(line.slice(n + 1))}</h${n}>`);
    } else if (/^\s*\|/.test(line)) {
      const rows = [];
      while (i < lines.length && /^\s*\|/.test(lines[i])) rows.push(lines[i++]);
      i--;
      const cells = (r) => r.trim().replace(/^\||\|$/g, "").split("|").map((c) => c.trim());
      const body = rows.filter((r, k) => !(k === 1 && /^[\s|:-]+$/.test(r)));
      out.push("<table>" + body.map((r, k) => "<tr>" + cells(r).map((c) => (k === 0 ? `<th>${inline(c)}</th>` : `<td>${inline(c)}</td>`)).join("") + "</tr>").join("") + "</table>");
    } else if (/^\s*[-*] /.test(line)) {
      const items = [];
      while (i < lines.length && /^\s*[-*] /.test(lines[i])) items.push(lines[i++].replace(/^\s*[-*] /, ""));
      i--;
      out.push("<ul>" + items.map((t) => `<li>${inline(t)}</li>`).join("") + "</ul>");
    } else if (/^```/.test(line)) {
      const code = [];
      for (i++; i < lines.length && !/^```/.test(lines[i]); i++) code.push(lines[i]);
      out.push(`<pre>${esc(code.join("\n"))}</pre>`);
    } else if (line.trim()) {
      out.push(`<p>${inline(line)}</p>`);
    }
  }
  return out.join("\n");
}

async function diagnosisView(id, action) {
  if (action === "cancel") await act("DELETE", `/v1/diagnoses/${id}`, `cancel diagnosis ${id}`);
  const d = await api(`/v1/diagnoses/${id}`);
  const p = d.progress || {};
  let html = `<h2>Diagnosis ${d.id}: ${esc(d.name)}</h2><p><span class="state-${esc(d.state)}">${esc(d.state)}</span>, stage ${esc(p.stage)},
    ${p.evaluations_done ?? 0} evaluations; ${esc(p.message)} ${active(d.state) ? `<button id="cancel">cancel</button>` : ""}</p>`;
  if (d.error) html += `<p class="state-failed">${esc(d.error)}</p>`;
  if (d.state === "succeeded") {
    const r = await fetch(`/v1/diagnoses/${id}/report.md`);
    html += `<div class="report" id="report">${markdown(await r.text())}</div>`;
    const files = Object.values((d.result && d.result.plots) || {});
    html += `<h3>Plots</h3><div class="plots" id="plots">${files.map((f) =>
      `<img alt="${esc(f)}" data-plot="${esc(f)}" src="/v1/diagnoses/${d.id}/plots/${encodeURIComponent(f)}">`).join("")}</div>`;
  }
  $("#view").innerHTML = html;
  watchPlots();
  if ($("#cancel")) $("#cancel").addEventListener("click", () => act("DELETE", `/v1/diagnoses/${id}`, `cancel diagnosis ${id}`).then(route));
  return active(d.state);
}

// ---- routing ----

async function route() {
  clearTimeout(timer);
  const [path] = (location.hash.slice(1) || "jobs").split("?");
  const [page, id, action] = path.split("/");
  const views = {jobs: jobsView, diagnoses: diagnosesView, runs: runsView,
                 job: () => jobView(id, action), diagnosis: () => diagnosisView(id, action), run: () => runView(id, action)};
  try {
    // An action runs once: the address drops it, so a refresh or a reload does not repeat it
    // (#run/KEY/files is a place on the page, not an action).
    const live = await (views[page] || jobsView)();
    if (action === "cancel") history.replaceState(null, "", `#${page}/${id}`);
    if (live) timer = setTimeout(route, 2000);  // lists and running items follow their progress
    document.body.dataset.ready = "yes";
  } catch (e) {
    $("#view").innerHTML = `<p class="state-failed">${esc(e.message)}</p>`;
    document.body.dataset.ready = "yes";
  }
}

$("#forget-token").addEventListener("click", () => { token = null; showTokenState(); });
window.addEventListener("hashchange", () => { if (!$("#token-form")) notice(""); route(); });
showTokenState();
route();
