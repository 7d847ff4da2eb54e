// A point's evidence: the classification, the numbers it rests on, its runs with links to their
// summaries and HDF5 files, and the stress time series of its centre run with the steady-state
// window the means come from.
import { api, links } from "./api.js";
import { el } from "./dom.js";
import { num, plusMinus, prettyText, sci } from "./format.js";
import { markerStyle, qualityText, regimeLabel, runQuality } from "./regimes.js";

const d3 = globalThis.d3;


function row(dl, term, value, key) {
  dl.append(el("dt", {}, term), el("dd", { "data-field": key }, value));
}

// The regime in words: uncertain names its candidates, failed its reason.
function regimeText(p) {
  if (p.status !== "done") return p.status;
  if (p.regime === "uncertain")
    return `uncertain: ${(p.candidates ?? []).map(regimeLabel).join(" or ")}`;
  return regimeLabel(p.regime);
}

// Renders point p (GET /api/v1/points/{id}) into the panel; `where` gives its map coordinates.
export function renderDetail(panel, p, axisName) {
  panel.replaceChildren();
  const st = markerStyle(p);
  const coord = axisName === "tstar" ? `t* = ${sci(p.tstar)}` : `ν = ${num(p.nu)}`;
  panel.append(el("h2", { id: "detail-title" }, `Point ${p.id}: ${coord}, k* = ${sci(p.kstar)}`));
  const badge = el("p", { class: `regime-badge state-${st.state}`, "data-field": "regime" });
  badge.style.setProperty("--regime-colour", st.colour);
  badge.append(el("span", { class: "dot", "aria-hidden": "true" }), regimeText(p));
  panel.append(badge);
  if (p.reason) panel.append(el("p", { class: "reason" }, prettyText(p.reason)));
  const q = runQuality(p);
  if (q.state) panel.append(el("p", { class: `quality quality-${q.state}`, "data-field": "quality" }, qualityText(q)));

  const e = p.evidence ?? {};
  const dl = el("dl", { class: "evidence" });
  row(dl, "confidence", num(p.confidence, 3), "confidence");
  row(dl, "slope d ln τ̂_yy / d ln K̂", plusMinus(e.slope, e.slope_se, 3), "slope");
  if (p.mode === "stress") {
    row(dl, "dν / d ln k*", plusMinus(e.nu_sensitivity, e.nu_sensitivity_se, 3), "nu_sensitivity");
    row(dl, "d(τ_xy/τ_yy) / d ln k*", plusMinus(e.stress_ratio_sensitivity, e.stress_ratio_sensitivity_se, 3), "stress_ratio_sensitivity");
  }
  row(dl, "contact time t_c/T_bc", num(e.contact_time_ratio, 3), "contact_time_ratio");
  row(dl, "coordination Z", num(e.coordination, 3), "coordination");
  row(dl, "τ̂_yy, τ̂_xy = (τd²⁻ⁿ/kₙ)^(1/n)", `${sci(e.stress_elastic_scaled?.yy)}, ${sci(e.stress_elastic_scaled?.xy)}`, "stress_elastic_scaled");
  row(dl, "τ_yy, τ_xy / (ρd²γ̇²)", `${sci(e.stress_inertial_scaled?.yy)}, ${sci(e.stress_inertial_scaled?.xy)}`, "stress_inertial_scaled");
  row(dl, "stress ratio τ_xy/τ_yy", num(e.stress_ratio, 3), "stress_ratio");
  row(dl, "inertial number I", num(e.inertial_number, 3), "inertial_number");
  if (p.mode === "stress") row(dl, "solid fraction ν", num(e.nu, 4), "nu");
  row(dl, "method", e.method ?? "—", "method");
  panel.append(dl);

  // each run with its quality: what the classifier saw (evidence.runs: seed, status, strain
  // reached, relative s.e. of τ_yy against the target) next to the queue's state and files
  const used = new Map((e.runs ?? []).map((u) => [u.key, u]));
  const table = el("table", { class: "runs" });
  table.append(el("caption", {}, "Runs"));
  const th = (t) => el("th", { scope: "col" }, t);
  table.append(el("thead", {}, el("tr", {}, th("role"), th("seed"), th("k*"), th("status"), th("strain γ reached"),
    th("rel. s.e. τ_yy (target)"), th("files"))));
  const body = el("tbody");
  for (const r of p.runs ?? []) {
    const u = used.get(r.key);
    const files = el("td");
    if (r.status === "done") {
      files.append(el("a", { href: links.run(r.key), class: "run-summary", target: "_blank" }, "summary"), " · ",
        el("a", { href: links.h5(r.key), class: "run-h5", download: `${r.key}.h5` }, "HDF5"), " · ",
        el("a", { href: links.xdmf(r.key), download: `${r.key}.h5.xdmf` }, "XDMF"));
    } else {
      files.append("—");
    }
    const pr = r.progress;
    const strain = u && Number.isFinite(u.strain) ? `${num(u.strain, 3)} of ${num(u.max_strain, 3)}`
      : pr && Number.isFinite(pr.strain) ? `${num(pr.strain, 3)} of ${num(pr.max_strain, 3)}` : "—";
    const se = u && Number.isFinite(u.relative_se_yy) ? `${num(u.relative_se_yy, 2)} (${num(u.target_se, 2)})` : "—";
    // the run's own status once it has a summary (converged | strain limit | failed)
    const status = u ? u.status.replace("_", " ") : r.status;
    body.append(el("tr", { "data-role": r.role, "data-key": r.key, "data-quality": u?.status ?? "" },
      el("td", {}, r.role), el("td", { "data-field": "seed" }, u ? String(u.seed) : "—"), el("td", {}, sci(r.kstar)),
      el("td", { "data-field": "status" }, status + (r.error ? `: ${r.error}` : "") + (u && !u.used && u.reason ? ` (not used: ${u.reason})` : "")),
      el("td", { "data-field": "strain" }, strain), el("td", { "data-field": "relative_se" }, se), files));
  }
  table.append(body);
  panel.append(el("div", { class: "table-scroll" }, table));

  const centre = (p.runs ?? []).find((r) => r.role === "center");
  const plot = el("figure", { class: "timeseries" });
  panel.append(plot);
  if (centre?.status === "done") {
    plot.append(el("figcaption", {}, p.mode === "stress"
      ? "Stresses and solid fraction ν of the centre run against strain; shaded: the steady-state window the means come from."
      : "Stresses of the centre run against strain; shaded: the steady-state window the means come from."));
    api.timeseries(centre.key).then((ts) => drawTimeSeries(plot, ts, p.mode)).catch((err) => {
      plot.append(el("p", { class: "error" }, `time series: ${err.message}`));
    });
  } else {
    plot.append(el("figcaption", {}, "The stress time series appears when the centre run is done."));
  }
}

// One quantity panel against strain: the steady window shaded (neutral grey: the regime colours
// mean regimes on this page), its means as dashed lines. series: [{name, cls, v, mean}].
function drawSeries(figure, ts, series, yTitle, label) {
  const W = Math.round(Math.min(640, Math.max(300, figure.clientWidth || 520))), H = 236;
  const m = { top: 12, right: 16, bottom: 46, left: 70 };
  const pw = W - m.left - m.right, ph = H - m.top - m.bottom;
  const strain = ts.strain;
  const vals = series.flatMap((s) => s.v).filter(Number.isFinite);
  const x = d3.scaleLinear(d3.extent(strain), [0, pw]);
  const [lo, hi] = d3.extent(vals);
  // stresses from 0; ν (and anything far from 0) around its own range
  const y = (series[0].fromZero ? d3.scaleLinear([Math.min(0, lo), hi * 1.08], [ph, 0])
    : d3.scaleLinear([lo - (hi - lo) * 0.08, hi + (hi - lo) * 0.08], [ph, 0])).nice();
  const svg = d3.select(figure).append("svg").attr("viewBox", `0 0 ${W} ${H}`).attr("class", "ts-plot")
    .attr("role", "img").attr("aria-label", `${label} of run ${ts.key}`);
  const g = svg.append("g").attr("transform", `translate(${m.left},${m.top})`);
  const s = ts.steady;
  g.append("rect").attr("class", "steady-window")
    .attr("x", x(s.start_strain)).attr("width", Math.max(0, x(s.end_strain) - x(s.start_strain)))
    .attr("y", 0).attr("height", ph)
    .attr("data-start", s.start_strain).attr("data-end", s.end_strain)
    .append("title").text(`steady state: strain ${num(s.start_strain)} to ${num(s.end_strain)}`);
  // plain numbers on both axes (100, 150, not 1e+2, 1.5e+2)
  g.append("g").attr("class", "axis axis-x").attr("transform", `translate(0,${ph})`)
    .call(d3.axisBottom(x).ticks(6).tickFormat((v) => num(v, 3)));
  g.append("g").attr("class", "axis axis-y").call(d3.axisLeft(y).ticks(5).tickFormat((v) => (Math.abs(v) >= 1e-3 || v === 0 ? num(v, 3) : sci(v, 2))));
  g.append("text").attr("class", "axis-title").attr("x", pw / 2).attr("y", ph + 40).attr("text-anchor", "middle").text("shear strain γt");
  g.append("text").attr("class", "axis-title").attr("transform", `translate(${-m.left + 14},${ph / 2}) rotate(-90)`)
    .attr("text-anchor", "middle").text(yTitle);
  for (const ser of series) {
    const line = d3.line().defined((i) => Number.isFinite(ser.v[i])).x((i) => x(strain[i])).y((i) => y(ser.v[i]));
    g.append("path").attr("class", `ts-line ${ser.cls}`).attr("d", line(d3.range(strain.length)))
      .attr("data-points", strain.length);
    if (Number.isFinite(ser.mean))
      g.append("line").attr("class", `ts-mean ${ser.cls}`)
        .attr("x1", x(s.start_strain)).attr("x2", x(s.end_strain)).attr("y1", y(ser.mean)).attr("y2", y(ser.mean));
  }
  const key = g.append("g").attr("class", "ts-key").attr("transform", `translate(${pw - 150},4)`);
  series.forEach((ser, i) => {
    key.append("line").attr("class", `ts-line ${ser.cls}`).attr("x1", 0).attr("x2", 18).attr("y1", 8 + i * 16).attr("y2", 8 + i * 16);
    key.append("text").attr("x", 24).attr("y", 12 + i * 16).text(ser.name);
  });
  key.append("rect").attr("class", "steady-window").attr("x", 70).attr("y", 2).attr("width", 14).attr("height", 12);
  key.append("text").attr("x", 88).attr("y", 12).text("steady");
}

// τ_yy and τ_xy against strain; in stress mode (τ_yy imposed) also the solid fraction ν, the
// quantity that shows the flow settling.
function drawTimeSeries(figure, ts, mode) {
  const s = ts.steady;
  drawSeries(figure, ts, [
    { name: "τ_yy", cls: "ts-yy", v: ts.series.stress_yy ?? [], mean: s.mean?.stress_yy, fromZero: true },
    { name: "τ_xy", cls: "ts-xy", v: ts.series.stress_xy ?? [], mean: s.mean?.stress_xy },
  ], "stress / (ρd²γ̇²)", "stress time series");
  if (mode === "stress" && ts.series.nu)
    drawSeries(figure, ts, [{ name: "ν", cls: "ts-nu", v: ts.series.nu, mean: s.mean?.nu }], "solid fraction ν",
      "solid fraction time series");
}
