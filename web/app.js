// The page: keeps the list of maps, the selected map and the requested points up to date by
// polling the API (a second per active map; finished maps and points never change, so they are
// fetched once), and redraws the flow map in place so markers change state without a reload.
import { api, links } from "./api.js";
import { renderDetail } from "./detail.js";
import { downloadPng, downloadSvg, printFigure } from "./export.js";
import { describe, drawFlowMap } from "./flowmap.js";
import { setupForm } from "./form.js";
import { num, sci } from "./format.js";
import { renderLegend } from "./legend.js";
import { regimeLabel } from "./regimes.js";
import { renderRheology } from "./rheology.js";
import { highlightKey, renderScaling } from "./scaling.js";
import { setupCalibration } from "./calibration.js";

const POLL_MS = 1000;
const TERMINAL = new Set(["done", "failed", "cancelled"]);
const $ = (sel) => document.querySelector(sel);

const state = {
  maps: [],               // GET /api/v1/maps entries
  mapId: null,            // the map on display
  map: null,              // its GET /api/v1/maps/{id}
  points: new Map(),      // requested points by id (ids kept in localStorage)
  selected: null,         // {key, id, axis} of the point in the detail panel
  detail: null,           // its GET /api/v1/points/{id}
  rheology: null,         // GET /api/v1/maps/{id}/rheology of the map on display (stress mode)
  rheologyError: null,    // why that could not be fetched
  mode: "volume",         // of the plot when no map is shown
  hoverKey: null,         // the point hovered on the map or a scaling plot (linked in both)
  engineVersion: null,    // GET /api/v1/health's, for the captions of exported figures
};

const storedPoints = () => JSON.parse(localStorage.getItem("regimemap-points") ?? "[]");
function rememberPoint(id) {
  const ids = storedPoints().filter((x) => x !== id);
  ids.unshift(id);
  localStorage.setItem("regimemap-points", JSON.stringify(ids.slice(0, 50)));
}

function exponentOf(req) {
  if (!req) return 1;
  if (req.law === "hertz") return 1.5;
  if (req.law === "power") return Number(req.exponent ?? 1);
  return 1;
}

// The caption of an exported figure: what a reader needs to reproduce it (the map's run settings
// as the server applied them, the classification rule, the engine's version).
export function mapCaption(m, engineVersion) {
  const st = m.settings ?? {};
  const axis = m.axis === "tstar" ? "applied stress t*" : "solid fraction ν";
  const rows = m.rows.map((v) => (m.axis === "tstar" ? sci(v) : num(v))).join(", ");
  const k = m.kstar;
  const levels = st.refine_levels ?? 0;
  const limited = m.points.concat(m.refined ?? []).filter((p) => p.quality === "strain_limit").length;
  return `Flow map ${m.id}: ${axis} ${rows} × stiffness k* ${sci(k[0])}–${sci(k[k.length - 1])} (${k.length} columns). ` +
    `Soft-sphere DEM in steady simple shear, ${st.law ?? "linear"} contacts, μ = ${num(st.mu)}, ε = ${num(st.eps)}, ` +
    `N = ${st.particles} particles, max strain ${num(st.max_strain)}, target relative s.e. ${num(st.target_se)}, ` +
    `${st.replicas} replica${st.replicas === 1 ? "" : "s"} (seeds) per run, refinement ${levels} level${levels === 1 ? "" : "s"}. ` +
    `Regimes from the local slope of the scaled stress against k* (${m.mode === "stress" ? "and ν, τ_xy/τ_yy at fixed t*" : "τ_yy d/k"}) ` +
    `and t_c/T_bc; hollow: uncertain; ringed: ${limited} point${limited === 1 ? "" : "s"} whose runs stopped at the strain ` +
    `limit above their s.e. target. regimemap engine ${engineVersion ?? "?"}.`;
}

function mapTitle(m) {
  const r = m.request ?? {};
  const axis = m.axis === "tstar" ? "t*" : "ν";
  const rows = m.rows.map((v) => (m.axis === "tstar" ? sci(v) : num(v))).join(", ");
  const k = m.kstar;
  return `Map ${m.id}: ${axis} ${rows} × k* ${sci(k[0])}–${sci(k[k.length - 1])} (${k.length}), ` +
    `μ ${num(r.mu)}, ε ${num(r.eps)}, ${r.law ?? "linear"}, N ${r.particles ?? 1000}`;
}

// What the plot shows: the map's points, plus requested points of the same mode.
function model() {
  const m = state.map;
  const mode = m?.mode ?? state.mode;
  const axis = mode === "stress" ? "tstar" : "nu";
  const pts = (m?.points ?? []).map((p) => ({
    key: `m${m.id}-${p.row}-${p.col}`, id: p.id, row: p.row, col: p.col, value: p[m.axis], kstar: p.kstar, status: p.status,
    regime: p.regime, candidates: p.candidates, confidence: p.confidence, evidence: p.evidence,
    runs_done: p.runs_done, runs_total: p.runs_total, reason: p.reason,
  }));
  // midpoints a refined map added between neighbours that disagreed: no grid place
  for (const p of m?.refined ?? [])
    pts.push({
      key: `m${m.id}-r${p.id}`, id: p.id, value: p[m.axis], kstar: p.kstar, status: p.status,
      regime: p.regime, candidates: p.candidates, confidence: p.confidence, evidence: p.evidence,
      runs_done: p.runs_done, runs_total: p.runs_total, reason: p.reason, refined: true, level: p.level,
      along: p.along,
    });
  for (const p of state.points.values()) {
    if (p.mode !== mode) continue;
    pts.push({
      key: `p${p.id}`, id: p.id, value: p[axis], kstar: p.kstar, status: p.status, regime: p.regime,
      candidates: p.candidates, confidence: p.confidence, evidence: p.evidence, reason: p.reason,
      runs_done: p.runs.filter((r) => r.status === "done").length, runs_total: p.runs.length, single: true,
    });
  }
  return {
    mode, axis, exponent: exponentOf(m?.request), rows: m?.rows, kstars: m?.kstar, points: pts,
    boundaries: m?.boundary_lines ?? [],
  };
}

const tooltip = $("#tooltip");
function hover(p, target) {
  state.hoverKey = p?.key ?? null;
  highlightKey(state.hoverKey);
  if (!p) {
    tooltip.hidden = true;
    return;
  }
  tooltip.textContent = describe(p, model().axis);
  tooltip.hidden = false;
  const wrap = $(".plot-wrap").getBoundingClientRect();
  const r = target.getBoundingClientRect();
  const left = Math.min(r.left - wrap.left + 14, wrap.width - tooltip.offsetWidth - 4);
  tooltip.style.left = `${Math.max(4, left)}px`;
  tooltip.style.top = `${Math.max(4, r.top - wrap.top - tooltip.offsetHeight - 8)}px`;
}

function select(p) {
  hover(null, null);
  state.selected = { key: p.key, id: p.id, axis: model().axis };
  state.detail = null;
  draw();
  refreshDetail().then(() => $("#detail").scrollIntoView({ block: "nearest" }));
}

async function refreshDetail() {
  const s = state.selected;
  if (!s) return;
  if (state.detail && TERMINAL.has(state.detail.status) && state.detail.id === s.id) return;
  try {
    state.detail = await api.point(s.id);
    renderDetail($("#detail"), state.detail, s.axis);
  } catch (err) {
    $("#detail").textContent = `Point ${s.id}: ${err.message}`;
  }
}

// The rheology of the map on display, while it is a stress-mode map: fetched with each poll of the
// map until the map is finished, then once more (the last runs' levels and the final fits).
async function refreshRheology(force) {
  const m = state.map;
  if (!m || m.mode !== "stress") return;
  const r = state.rheology;
  if (!force && r && r.id === m.id && TERMINAL.has(r.status) && !state.rheologyError) return;
  try {
    state.rheology = await api.rheology(m.id);
    state.rheologyError = null;
  } catch (err) {
    state.rheologyError = err.message;
  }
}

function draw() {
  const m = model();
  drawFlowMap($("#flowmap"), m, { onHover: hover, onSelect: select, selectedKey: state.selected?.key });
  $("#plot-title").textContent = state.map ? mapTitle(state.map) : "Flow map";
  const has = !!state.map;
  for (const [sel, href, ext] of [["#dl-csv", links.mapCsv, "csv"], ["#dl-json", links.mapJson, "json"]]) {
    const a = $(sel);
    if (has) {
      a.href = href(state.map.id);
      a.download = `regimemap-map-${state.map.id}.${ext}`;
      a.removeAttribute("aria-disabled");
    } else {
      a.removeAttribute("href");
      a.setAttribute("aria-disabled", "true");
    }
  }
  const stress = state.map?.mode === "stress";
  const rheo = stress && state.rheology?.id === state.map.id ? state.rheology : null;
  renderRheology($("#rheology"), rheo, stress ? state.rheologyError : null);
  renderScaling($("#scaling"), m, {
    highlighted: state.hoverKey,
    onHover: (p) => {
      state.hoverKey = p?.key ?? null;
      highlightKey(state.hoverKey);
    },
  });
  highlightKey(state.hoverKey);
  $("#dl-svg").disabled = !m.points.length;
  $("#dl-png").disabled = !m.points.length;
  $("#dl-pdf").disabled = !m.points.length;
  if (state.map) {
    const pr = state.map.progress;
    const refined = state.map.refined ?? [];
    const all = state.map.points.concat(refined);
    const done = all.filter((p) => TERMINAL.has(p.status)).length;
    const levels = state.map.refine?.levels ?? 0;
    $("#map-status").textContent = `${state.map.status}: ${pr.runs_done} of ${pr.runs_total} runs done` +
      `${pr.runs_failed ? `, ${pr.runs_failed} failed` : ""}; ${done} of ${all.length} points finished` +
      (levels ? ` (${refined.length} added by refinement, up to ${levels} level${levels > 1 ? "s" : ""}).` : ".");
    $("#map-status").dataset.status = state.map.status;
  } else {
    $("#map-status").textContent = "";
  }
  drawLists();
}

function jobItem(list, id, { title, status, statusText, done, total, text, onOpen, onCancel, current }) {
  let li = list.querySelector(`li[data-id="${id}"]`);
  if (!li) {
    li = document.createElement("li");
    li.dataset.id = id;
    li.innerHTML = `<button type="button" class="open"></button>
      <div class="bar"><progress max="1" value="0"></progress><span class="progress-text"></span></div>
      <span class="status"></span>`;
    li.querySelector(".open").addEventListener("click", () => li._open());
    list.append(li);
  }
  li._open = onOpen;
  li.dataset.status = status;
  li.classList.toggle("current", !!current);
  const open = li.querySelector(".open");
  open.textContent = title;
  open.setAttribute("aria-pressed", current ? "true" : "false");
  const bar = li.querySelector("progress");
  bar.max = Math.max(total, 1);
  bar.value = done;
  bar.setAttribute("aria-label", `${title}: ${done} of ${total} runs done`);
  li.querySelector(".progress-text").textContent = text;
  li.querySelector(".status").textContent = statusText ?? status;
  let cancel = li.querySelector(".cancel");
  if (onCancel && !TERMINAL.has(status)) {
    if (!cancel) {
      cancel = document.createElement("button");
      cancel.type = "button";
      cancel.className = "cancel";
      cancel.textContent = "Cancel";
      li.append(cancel);
    }
    cancel.onclick = onCancel;
    cancel.setAttribute("aria-label", `Cancel ${title}`);
  } else if (cancel) {
    cancel.remove();
  }
  return li;
}

function drawLists() {
  const maps = $("#maps");
  const ids = new Set(state.maps.map((m) => String(m.id)));
  for (const li of [...maps.children]) if (!ids.has(li.dataset.id)) li.remove();
  for (const m of state.maps) {
    const pr = m.progress;
    jobItem(maps, m.id, {
      title: mapTitle(m), status: m.status, done: pr.runs_done, total: pr.runs_total, current: m.id === state.mapId,
      text: `${pr.runs_done}/${pr.runs_total} runs · ${pr.points_done}/${pr.points_total} points`,
      onOpen: () => showMap(m.id),
      onCancel: async () => {
        try {
          await api.cancelMap(m.id);
        } catch (err) {
          $("#map-status").textContent = `cancel: ${err.message}`;
        }
        await poll(true);
      },
    });
  }
  // newest first, as the API lists them
  for (const m of state.maps) maps.append(maps.querySelector(`li[data-id="${m.id}"]`));
  $("#maps-empty").hidden = state.maps.length > 0;

  const points = $("#points");
  for (const p of state.points.values()) {
    const done = p.runs.filter((r) => r.status === "done").length;
    const axis = p.mode === "stress" ? `t* ${sci(p.tstar)}` : `ν ${num(p.nu)}`;
    const what = p.status === "done" ? regimeLabel(p.regime) : p.status;
    jobItem(points, p.id, {
      title: `Point ${p.id}: ${axis}, k* ${sci(p.kstar)}`, status: p.status, statusText: what, done, total: p.runs.length,
      text: `${done}/${p.runs.length} runs`,
      onOpen: () => {
        if (state.map && state.map.mode !== p.mode) showMap(null, p.mode);
        select({ key: `p${p.id}`, id: p.id });
      },
    });
  }
  $("#points-empty").hidden = state.points.size > 0;
}

function showMap(id, mode) {
  state.mapId = id;
  state.map = null;
  if (mode) state.mode = mode;
  history.replaceState(null, "", id ? `#map=${id}` : "#");
  draw();
  poll(true);
}

// The list entry of the map on display follows that map, which is polled more often.
function syncListEntry(m) {
  const entry = state.maps.find((e) => e.id === m.id);
  if (!entry) return;
  const all = m.points.concat(m.refined ?? []);
  const finished = all.filter((p) => TERMINAL.has(p.status)).length;
  entry.status = m.status;
  entry.progress = {
    ...m.progress, points_total: all.length, points_finished: finished,
    points_done: all.filter((p) => p.status === "done").length,
  };
}

let polling = false;
let again = false;  // a forced poll asked for while one was in flight
let lastList = 0;
async function poll(force = false) {
  if (polling) {
    again ||= force;
    return;
  }
  polling = true;
  try {
    const now = Date.now();
    const active = (state.map && !TERMINAL.has(state.map.status)) || state.maps.some((m) => !TERMINAL.has(m.status));
    if (force || now - lastList > (active ? POLL_MS : 5 * POLL_MS)) {
      state.maps = (await api.maps()).maps;
      lastList = now;
      if (state.mapId === null && state.map === null && state.maps.length && !location.hash.includes("map=")) {
        state.mapId = state.maps[0].id;  // the newest map, until the user picks another
      }
    }
    if (state.mapId !== null && (force || !state.map || state.map.id !== state.mapId || !TERMINAL.has(state.map.status))) {
      state.map = await api.map(state.mapId);
      syncListEntry(state.map);
    }
    await refreshRheology(force);
    for (const [id, p] of state.points) {
      if (!TERMINAL.has(p.status)) state.points.set(id, await api.point(id));
    }
    await refreshDetail();
    draw();
    $("#server-status").textContent = "";
  } catch (err) {
    $("#server-status").textContent = `Server not reachable or refused: ${err.message}. Retrying…`;
  } finally {
    polling = false;
    if (again) {
      again = false;
      poll(true);
    }
  }
}

async function start() {
  renderLegend($("#legend"));
  setupCalibration($("#calibration"));
  const hash = /map=(\d+)/.exec(location.hash);
  if (hash) state.mapId = Number(hash[1]);
  for (const id of storedPoints()) {
    try {
      state.points.set(id, await api.point(id));
    } catch {
      // a point of another server or database: forget it
    }
  }
  setupForm($("#request-form"), {
    shownMap: () => state.map,
    onMap: (id) => showMap(id),
    onPoint: (p) => {
      rememberPoint(p.id);
      state.points.set(p.id, p);
      if (state.map && state.map.mode !== p.mode) showMap(null, p.mode);
      else if (!state.map) state.mode = p.mode;
      draw();
    },
  });
  const title = () => (state.map ? mapTitle(state.map) : "regimemap points");
  const name = () => (state.map ? `regimemap-map-${state.map.id}` : "regimemap-points");
  const render = (svg, size) => drawFlowMap(svg, model(), { onHover() {}, onSelect() {}, selectedKey: null }, size);
  const caption = () => (state.map ? mapCaption(state.map, state.engineVersion) : "");
  $("#dl-svg").addEventListener("click", () => downloadSvg(render, `${name()}.svg`, title(), caption()));
  $("#dl-png").addEventListener("click", () => downloadPng(render, `${name()}.png`, title(), caption()));
  $("#dl-pdf").addEventListener("click", () => printFigure(render, title(), caption()));
  api.health().then((h) => { state.engineVersion = h.engine_version; }).catch(() => {});
  // redraw at the new width (the plot keeps its text size rather than scaling)
  let pending = false;
  window.addEventListener("resize", () => {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => {
      pending = false;
      draw();
    });
  });
  draw();
  await poll(true);
  setInterval(poll, POLL_MS);
}

start();
