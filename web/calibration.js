// Calibrations on the page: upload a measured-data CSV (docs/CALIBRATION.md), pick the candidate
// effects, watch the calibration run (POST /api/v1/calibrations, then GET …/{id} until it is done)
// and read its report: measured against simulated stresses (log–log, before and after, the
// measured uncertainty as error bars), the residual ln(sim/measured) against the covariate the
// diagnosis named, the candidates table, and the report files to download.
import { api, ApiError } from "./api.js";
import { el, plotFrame } from "./dom.js";
import { finite, num, prettyText, sci } from "./format.js";
import { logAxis } from "./rheology.js";

const d3 = globalThis.d3;
const POLL_MS = 1000;
const M = { top: 14, right: 18, bottom: 46, left: 70 };
const BEFORE = "#0072B2", AFTER = "#D55E00";  // Okabe–Ito, as the report's own plots
const STORE = "regimemap-calibrations";

// The candidate effects this build offers, with their labels: from the served schema (the
// calibration's one table, calibrate/candidates.cpp), so the page never lists its own.
export async function candidateChoices() {
  const doc = await api.openapi();
  const items = doc.paths["/api/v1/calibrations"].post.requestBody.content["application/json"]
    .schema.properties.candidates.items;
  return items.enum.map((id) => [id, items["x-labels"]?.[id] ?? id]);
}

// The covariate of a residual relation and where a report row keeps its value (calibrate/report.cpp).
const COVARIATES = {
  ln_contact_force: { label: "mean contact force F [N]", get: (r) => r.contact_force_mean_n },
  ln_stress: { label: "measured stress [Pa]", get: (r) => r.measured },
  ln_shear_rate: { label: "shear rate γ̇ [1/s]", get: (r) => r.shear_rate_s },
  ln_inertial_number: { label: "inertial number I", get: (r) => r.inertial_number },
  ln_contact_time_ratio: { label: "t_c/T_bc", get: (r) => r.contact_time_ratio },
  nu: { label: "solid fraction ν", get: (r) => r.nu, linear: true },
};

const stored = () => JSON.parse(localStorage.getItem(STORE) ?? "[]");
function remember(id) {
  localStorage.setItem(STORE, JSON.stringify([String(id), ...stored().filter((x) => x !== String(id))].slice(0, 20)));
}

function logScale(values, range) {
  const v = values.filter((x) => finite(x) && x > 0);
  const [a, b] = v.length ? d3.extent(v) : [1, 10];
  return d3.scaleLog([a / 1.4, b * 1.4], range);
}

function frameOf(svg, layers) {
  const W = Math.round(Math.min(560, Math.max(280, svg.parentElement?.clientWidth || 420)));
  const H = Math.round(Math.max(230, Math.min(320, W * 0.7)));
  const root = d3.select(svg).attr("viewBox", `0 0 ${W} ${H}`).attr("width", W).attr("height", H);
  const pw = W - M.left - M.right, ph = H - M.top - M.bottom;
  const frame = plotFrame(root, layers).attr("transform", `translate(${M.left},${M.top})`);
  frame.select(".plot-bg").attr("width", pw).attr("height", ph);
  return { frame, pw, ph };
}

function titles(frame, pw, ph, xTitle, yTitle) {
  frame.select(".axis-title-x").attr("x", pw / 2).attr("y", ph + 38).attr("text-anchor", "middle").text(xTitle);
  frame.select(".axis-title-y").attr("transform", `translate(${-M.left + 14},${ph / 2}) rotate(-90)`)
    .attr("text-anchor", "middle").text(yTitle);
}

// Points of both plots: one per report row and stage (before: the declared material, after: the
// adopted effect), hollow for held-out rows.
function stagePoints(rows, value) {
  const out = [];
  for (const r of rows) {
    for (const [stage, colour] of [["before", BEFORE], ["after", AFTER]]) {
      const v = value(r, stage);
      if (finite(v)) out.push({ r, stage, colour, v });
    }
  }
  return out;
}

function drawPoints(frame, layer, pts, cls) {
  const g = frame.select(`g.${layer}`).selectAll(`g.${cls}`).data(pts, (p) => `${p.r.line}-${p.r.quantity}-${p.stage}`)
    .join((e) => e.append("g").attr("class", cls).call((s) => {
      s.append("path").attr("class", "cal-errorbar");
      s.append("circle").append("title");
    }));
  return g;
}

// measured against simulated, log–log, with y = x
export function drawMeasuredVsSimulated(svg, report) {
  const rows = report.rows ?? [];
  const { frame, pw, ph } = frameOf(svg, ["diagonal", "points"]);
  const pts = stagePoints(rows, (r, s) => r[`simulated_${s}`]);
  const all = rows.flatMap((r) => [r.measured, r.simulated_before, r.simulated_after]);
  const x = logScale(all, [0, pw]);
  const y = logScale(all, [ph, 0]);
  x.domain(y.domain());
  frame.select(".axis-x").attr("transform", `translate(0,${ph})`).call(logAxis(d3.axisBottom, x));
  frame.select(".axis-y").call(logAxis(d3.axisLeft, y));
  titles(frame, pw, ph, "measured stress [Pa]", "simulated stress [Pa]");
  const [a, b] = x.domain();
  frame.select("g.diagonal").selectAll("path").data([0]).join("path").attr("class", "cal-diagonal")
    .attr("d", `M${x(a)},${y(a)}L${x(b)},${y(b)}`);
  const g = drawPoints(frame, "points", pts, "cal-point");
  g.attr("data-stage", (p) => p.stage).attr("data-heldout", (p) => String(!!p.r.heldout));
  g.select("path.cal-errorbar").attr("stroke", (p) => p.colour).attr("d", (p) => {
    const u = p.r.measured_u;
    if (!finite(u) || u <= 0 || p.r.measured - u <= 0) return null;
    const cy = y(p.v), x0 = x(p.r.measured - u), x1 = x(p.r.measured + u);
    return `M${x0},${cy}H${x1}`;
  });
  g.select("circle").attr("cx", (p) => x(p.r.measured)).attr("cy", (p) => y(p.v)).attr("r", 4)
    .attr("stroke", (p) => p.colour).attr("fill", (p) => (p.r.heldout ? "#ffffff" : p.colour))
    .select("title").text((p) => `line ${p.r.line}, ${p.r.quantity}: measured ${sci(p.r.measured, 3)} ± ` +
      `${sci(p.r.measured_u, 2)} Pa, simulated ${p.stage} ${sci(p.v, 3)} Pa${p.r.heldout ? " (held out)" : ""}`);
  frame.select(".empty-note").attr("x", pw / 2).attr("y", ph / 2).attr("text-anchor", "middle").text(pts.length ? "" : "No rows.");
  return { x, y, points: pts.length };
}

// The covariate the report's diagnosis named (the strongest relation before the fit).
export function reportCovariate(report) {
  const p = report.diagnosis_before?.pattern;
  if (p?.covariate && COVARIATES[p.covariate]) return p.covariate;
  const rel = (report.diagnosis_before?.relations ?? []).filter((r) => COVARIATES[r.covariate])
    .sort((a, b) => Math.abs(b.t) - Math.abs(a.t))[0];
  return rel?.covariate ?? "ln_contact_force";
}

// residual ln(simulated/measured) against the covariate, before and after, with the measured
// relative uncertainty as the error bar
export function drawResidual(svg, report) {
  const rows = report.rows ?? [];
  const cov = reportCovariate(report);
  const c = COVARIATES[cov];
  const { frame, pw, ph } = frameOf(svg, ["zero", "points"]);
  const pts = stagePoints(rows, (r, s) => r[`residual_${s}`]).filter((p) => finite(c.get(p.r)) && (c.linear || c.get(p.r) > 0));
  const xs = pts.map((p) => c.get(p.r));
  let x;
  if (c.linear) {
    const [a, b] = xs.length ? d3.extent(xs) : [0, 1];
    const pad = Math.max((b - a) * 0.08, 0.005);
    x = d3.scaleLinear([a - pad, b + pad], [0, pw]);
  } else {
    x = logScale(xs, [0, pw]);
  }
  const ys = pts.flatMap((p) => [p.v - (p.r.measured_u / p.r.measured || 0), p.v + (p.r.measured_u / p.r.measured || 0)]);
  const [ya, yb] = ys.length ? d3.extent(ys.concat([0])) : [-0.5, 0.5];
  const y = d3.scaleLinear([ya - 0.05, yb + 0.05], [ph, 0]).nice(5);
  frame.select(".axis-x").attr("transform", `translate(0,${ph})`)
    .call(c.linear ? d3.axisBottom(x).ticks(5) : logAxis(d3.axisBottom, x));
  frame.select(".axis-y").call(d3.axisLeft(y).ticks(6));
  titles(frame, pw, ph, c.label, "residual ln(simulated/measured)");
  frame.select("g.zero").selectAll("path").data([0]).join("path").attr("class", "cal-diagonal")
    .attr("d", `M0,${y(0)}H${pw}`);
  const g = drawPoints(frame, "points", pts, "cal-residual");
  g.attr("data-stage", (p) => p.stage);
  g.select("path.cal-errorbar").attr("stroke", (p) => p.colour).attr("d", (p) => {
    const e = p.r.measured_u / p.r.measured;
    if (!finite(e) || e <= 0) return null;
    const cx = x(c.get(p.r));
    return `M${cx},${y(p.v - e)}V${y(p.v + e)}`;
  });
  g.select("circle").attr("cx", (p) => x(c.get(p.r))).attr("cy", (p) => y(p.v)).attr("r", 4)
    .attr("stroke", (p) => p.colour).attr("fill", (p) => (p.r.heldout ? "#ffffff" : p.colour))
    .select("title").text((p) => `line ${p.r.line}, ${p.r.quantity}: ${c.label} ${num(c.get(p.r), 3)}, residual ${p.stage} ${num(p.v, 3)}`);
  svg.dataset.covariate = cov;
  return { covariate: cov, points: pts.length };
}

// A parameter without a standard error was fitted but its s.e. could not be determined (e.g. at
// a bound, or a flat direction of χ²): said so, not called fixed.
const paramText = (ps) => Object.entries(ps ?? {})
  .map(([n, p]) => `${prettyText(n)} = ${num(p.value, 4)}${finite(p.se) ? ` ± ${num(p.se, 2)}` : " (s.e. not determined)"}`).join(", ");

function candidatesTable(report) {
  const head = el("tr", {}, ...["candidate", "ΔAICc", "parameters", "rms log error (fit)", "held-out rms log error", "supported", "why (decided by)"]
    .map((h) => el("th", { scope: "col" }, h)));
  const body = (report.candidates ?? []).map((c) => el("tr", { "data-candidate": c.name, class: c.name === report.effect ? "adopted" : null },
    el("td", {}, c.name === report.effect ? `${c.name} (adopted)` : c.name),
    el("td", {}, num(c.delta_aicc, 3)),
    el("td", {}, paramText(c.parameters)),
    el("td", {}, num(c.rms_log_error, 3)),
    el("td", {}, num(c.heldout_rms_log_error, 3)),
    el("td", {}, c.supported ? "yes" : "no"),
    el("td", { class: "cal-decided-by" }, prettyText(c.decided_by) ?? "—")));
  return el("table", { class: "cal-candidates" }, el("thead", {}, head), el("tbody", {}, ...body));
}

// What the calibration spent of its run budget.
function budgetText(rep) {
  const total = rep.budget?.total ?? rep.runs;
  const used = Object.entries(rep.budget?.used ?? rep.runs_by_phase ?? {}).map(([k, v]) => `${k} ${v}`).join(", ");
  return `Runs: ${total ?? "—"} of a budget of ${rep.run_budget ?? "—"} (${rep.runs_executed ?? "—"} executed, ` +
    `${rep.runs_cached ?? "—"} from the cache${used ? `; by phase: ${used}` : ""}).`;
}

// The estimate of POST …?estimate=1 in words: runs and time before the click.
export function estimateText(est, workers) {
  const b = est.budget, c = est.cost;
  const runs = Math.min(b.run_budget, b.full);
  const cpuH = c.dearest_row_cpu_hours * runs;
  // rows the error model raises run at up to max_particles: the bound
  const atMostH = c.cpu_hours_at_most != null && c.runs ? (c.cpu_hours_at_most / c.runs) * runs : cpuH;
  const w = Math.max(1, workers || 1);
  const minutes = (cpuH * 60) / w;
  return `This starts about ${runs} runs (budget ${b.run_budget}; all candidates need about ${b.full}, ` +
    `the least is ${b.least}): about ${num(cpuH, 2)} CPU-hours, about ${minutes < 1 ? "< 1" : num(minutes, 2)} min ` +
    `on ${w} worker${w === 1 ? "" : "s"}; at most ${num(atMostH, 2)} CPU-hours where rows are raised to ` +
    `${c.max_particles ?? "max"} particles.`;
}

function renderReport(box, cal) {
  const rep = cal.report;
  box.replaceChildren();
  box.hidden = false;
  box.dataset.id = cal.id;
  const effect = rep.effect ? `adopted: ${rep.effect}` : "no effect adopted";
  box.append(
    el("h3", {}, `Calibration ${cal.id}: ${rep.material?.name ?? ""}, ${effect}`),
    el("p", { class: "cal-summary" },
      `rms log error ${num(rep.rms_log_error_before, 3)} → ${num(rep.rms_log_error_after, 3)} on ${rep.fit_rows} fitted rows; ` +
      `held out (${rep.heldout_rows} rows) ${num(rep.heldout_rms_log_error_before, 3)} → ${num(rep.heldout_rms_log_error_after, 3)}; ` +
      `χ²/dof ${num(rep.chi2_per_dof_before, 3)} → ${num(rep.chi2_per_dof_after, 3)}. ${prettyText(rep.diagnosis_before?.summary ?? "")}`),
    rep.parameters ? el("p", {}, `Fitted: ${paramText(rep.parameters)}.`) : "",
    el("p", { class: "cal-budget" }, budgetText(rep)),
  );
  const plots = el("div", { class: "cal-plots" });
  const f1 = el("figure", { class: "cal-figure" });
  const s1 = document.createElementNS("http://www.w3.org/2000/svg", "svg");
  s1.id = "cal-measured";
  s1.setAttribute("role", "img");
  s1.setAttribute("aria-label", "measured against simulated stress, before and after");
  f1.append(s1, el("figcaption", {}, "Measured against simulated (log–log): blue before (declared material), " +
    "vermillion after; hollow: held-out rows; bars: measured ± u; line: simulated = measured."));
  const f2 = el("figure", { class: "cal-figure" });
  const s2 = document.createElementNS("http://www.w3.org/2000/svg", "svg");
  s2.id = "cal-residual";
  s2.setAttribute("role", "img");
  s2.setAttribute("aria-label", "residual against the covariate");
  f2.append(s2, el("figcaption", {}, "Residual ln(simulated/measured) against the covariate the diagnosis named, before and after."));
  plots.append(f1, f2);
  box.append(plots, el("h4", {}, "Candidates"), el("div", { class: "table-wrap" }, candidatesTable(rep)));
  const base = `/api/v1/calibrations/${cal.id}`;
  box.append(el("p", { class: "cal-downloads" }, "Download: ",
    el("a", { href: `${base}/report.json`, download: `calibration-${cal.id}-report.json`, class: "cal-json" }, "report.json"), " · ",
    el("a", { href: `${base}/report.md`, download: `calibration-${cal.id}-report.md`, class: "cal-md" }, "report.md")));
  drawMeasuredVsSimulated(s1, rep);
  drawResidual(s2, rep);
}

// Wires the calibration section of the page (index.html #calibration).
export function setupCalibration(section) {
  const form = section.querySelector("#calibration-form");
  const error = section.querySelector("#cal-error");
  const list = section.querySelector("#calibrations");
  const box = section.querySelector("#cal-report");
  const checks = section.querySelector("#cal-candidates");
  candidateChoices().then((choices) => {
    for (const [id, label] of choices) {
      checks.append(el("label", { class: "check" },
        Object.assign(el("input", { type: "checkbox", name: "candidate", value: id }), { checked: true }), ` ${label}`));
    }
  }).catch((e) => {
    error.textContent = `the candidate effects could not be read from the server's schema: ${e.message}`;
  });
  const cals = new Map();
  let shown = null;

  function drawList() {
    for (const [id, c] of [...cals].sort((a, b) => Number(b[0]) - Number(a[0]))) {
      let li = list.querySelector(`li[data-id="${id}"]`);
      if (!li) {
        li = el("li", { "data-id": id }, el("button", { type: "button", class: "open" }), el("span", { class: "status" }));
        li.querySelector(".open").addEventListener("click", () => show(id));
        list.append(li);
      }
      li.dataset.status = c.status;
      const pr = c.progress;
      li.querySelector(".open").textContent = `Calibration ${id}${c.report?.material?.name ? `: ${c.report.material.name}` : ""}`;
      li.querySelector(".status").textContent = c.status === "running" && pr
        ? `running: ${pr.phase ?? ""}, ${pr.runs ?? 0} runs, ${num(pr.elapsed_seconds ?? 0, 3)} s`
        : c.reason ? `${c.status}: ${c.reason}` : c.status ?? "";
      let cancel = li.querySelector(".cancel");
      if (c.status === "running" && !cancel) {
        cancel = el("button", { type: "button", class: "cancel", "aria-label": `Cancel calibration ${id}` }, "Cancel");
        cancel.addEventListener("click", async () => {
          cancel.disabled = true;
          try {
            await api.cancelCalibration(id);
          } catch (err) {
            li.querySelector(".status").textContent = `cancel: ${err.message}`;
          }
          cals.set(id, await api.calibration(id));
          drawList();
        });
        li.append(cancel);
      } else if (c.status !== "running" && cancel) {
        cancel.remove();
      }
      list.append(li);
    }
    section.querySelector("#calibrations-empty").hidden = cals.size > 0;
  }

  function show(id) {
    shown = id;
    const c = cals.get(id);
    if (c?.status === "done" && c.report) renderReport(box, c);
    else box.hidden = true;
  }

  async function refresh() {
    for (const [id, c] of cals) {
      if (c.status !== "running" && c.status !== undefined) continue;
      try {
        const s = await api.calibration(id);
        cals.set(id, s);
        if (s.status === "done" && (shown === null || shown === id)) show(id);
      } catch (err) {
        if (err instanceof ApiError && err.status === 404) cals.delete(id);
      }
    }
    drawList();
  }

  // the settings typed, as sent: a value that is not a number is sent as typed, so the server's
  // message names the field and its range
  const settings = () => {
    const body = {};
    for (const [name, key, int] of [["cal-particles", "particles", true], ["cal-max-strain", "max_strain", false],
      ["cal-seed", "seed", true], ["cal-run-budget", "run_budget", true]]) {
      const v = form.querySelector(`#${name}`).value.trim();
      if (!v) continue;
      const n = Number(v);
      body[key] = Number.isFinite(n) && (!int || Number.isInteger(n)) ? n : v;
    }
    return body;
  };
  // the estimate, before the click: whenever the file or a setting changes
  const estimate = section.querySelector("#cal-estimate");
  let workers = 1;
  api.health().then((h) => { workers = h.workers || 1; }).catch(() => {});
  let asked = 0;
  async function refreshEstimate() {
    const file = form.querySelector("#cal-file").files[0];
    if (!file) {
      estimate.textContent = "";
      return;
    }
    const n = ++asked;
    const body = { data_csv: await file.text(), ...settings() };
    const cands = [...form.querySelectorAll('input[name="candidate"]:checked')].map((i) => i.value);
    if (cands.length) body.candidates = cands;
    try {
      const est = await api.estimateCalibration(body);
      if (n === asked) {
        estimate.textContent = estimateText(est, workers);
        estimate.dataset.runs = String(Math.min(est.budget.run_budget, est.budget.full));
      }
    } catch (err) {
      if (n === asked) {
        estimate.textContent = err.field ? `${err.field}: ${err.message}` : err.message;
        delete estimate.dataset.runs;
      }
    }
  }
  form.addEventListener("change", refreshEstimate);
  let typing = null;
  form.addEventListener("input", () => {
    clearTimeout(typing);
    typing = setTimeout(refreshEstimate, 300);
  });

  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    error.textContent = "";
    error.hidden = true;
    const file = form.querySelector("#cal-file").files[0];
    if (!file) {
      error.textContent = "data_csv: choose a CSV file of measured data (docs/CALIBRATION.md)";
      error.hidden = false;
      return;
    }
    const body = { data_csv: await file.text() };
    const cands = [...form.querySelectorAll('input[name="candidate"]:checked')].map((i) => i.value);
    if (cands.length) body.candidates = cands;
    Object.assign(body, settings());
    try {
      const r = await api.createCalibration(body);
      remember(r.id);
      cals.set(String(r.id), { id: String(r.id), status: "running" });
      shown = String(r.id);
      box.hidden = true;
      drawList();
      section.querySelector("#cal-submitted").textContent = `Calibration ${r.id} started.`;
    } catch (err) {
      // the server names the field (data_csv.<column>, particles, ...) and the line
      error.textContent = err.field ? `${err.field}: ${err.message}` : err.message;
      error.dataset.field = err.field ?? "";
      error.hidden = false;
    }
  });

  for (const id of stored()) cals.set(id, { id, status: undefined });
  refresh();
  setInterval(refresh, POLL_MS);
}
