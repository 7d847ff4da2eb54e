// The evidence of a map's regimes: how each row's stresses scale with the stiffness k* (log–log),
// Campbell (2002)'s way of showing the regimes. In elastic scaling τd/k the elastic-quasistatic
// regime is flat (slope 0), the elastic-inertial falls as k*^(−1/2) (τ ∝ γ̇) and the inertial as
// k*^(−1) (τ ∝ γ̇², Bagnold); in inertial scaling τ/(ρd²γ̇²) = (τd/k)·k* the same regimes have
// slopes 1, ½ and 0. Then t_c/T_bc (collisional below ~1) and the coordination number Z. One
// curve per row (ν or t*), each point in its regime's colour and shape (regimes.js), from the
// map's own points (GET /api/v1/maps/{id}: each point's evidence). Stress-mode maps plot ν and
// τ_xy/τ_yy instead (STRESS_SCALING_PLOTS).
import { markerStyle, regimeLabel } from "./regimes.js";
import { finite, num, sci } from "./format.js";
import { plotFrame } from "./dom.js";
import { logAxis } from "./rheology.js";
import { symbolPath } from "./flowmap.js";

const d3 = globalThis.d3;
const M = { top: 12, right: 58, bottom: 44, left: 66 };

// The plots of a volume-mode map: id, y title, the value of a point (from its evidence), log y,
// guide slopes.
export const SCALING_PLOTS = [
  { id: "scaling-elastic-yy", title: "τ_yy d/k", get: (e) => e.stress_elastic_scaled?.yy, se: (e) => e.stress_elastic_scaled?.yy_se, log: true, guides: [0, -0.5, -1] },
  { id: "scaling-elastic-xy", title: "τ_xy d/k", get: (e) => e.stress_elastic_scaled?.xy, se: (e) => e.stress_elastic_scaled?.xy_se, log: true, guides: [0, -0.5, -1] },
  { id: "scaling-inertial-yy", title: "τ_yy/(ρd²γ̇²)", get: (e) => e.stress_inertial_scaled?.yy, se: (e) => e.stress_inertial_scaled?.yy_se, log: true, guides: [1, 0.5, 0] },
  { id: "scaling-inertial-xy", title: "τ_xy/(ρd²γ̇²)", get: (e) => e.stress_inertial_scaled?.xy, se: (e) => e.stress_inertial_scaled?.xy_se, log: true, guides: [1, 0.5, 0] },
  { id: "scaling-contact-time", title: "t_c/T_bc", get: (e) => e.contact_time_ratio, log: true, guides: [] },
  { id: "scaling-coordination", title: "coordination Z", get: (e) => e.coordination, se: (e) => e.coordination_se, log: false, guides: [], min: 0 },
];

// A stress-mode map imposes τ_yy d/k = t*, so the elastic scaling is flat by construction and
// says nothing. Campbell (2005) reads the regimes at fixed t* from the solid fraction ν and the
// stress ratio τ_xy/τ_yy against k*: both flat in the elastic-quasistatic regime (the flow
// forgets the shear rate), changing with k* where it is rate dependent. Then the inertial
// number I (I = (t* k*)^(−1/2) for rigid flow: slope −½), t_c/T_bc and Z.
export const STRESS_SCALING_PLOTS = [
  { id: "scaling-nu", title: "solid fraction ν", get: (e) => e.nu, se: (e) => e.nu_se, log: false, guides: [] },
  { id: "scaling-stress-ratio", title: "τ_xy/τ_yy", get: (e) => e.stress_ratio, se: (e) => e.stress_ratio_se, log: false, guides: [] },
  { id: "scaling-inertial-number", title: "inertial number I", get: (e) => e.inertial_number, log: true, guides: [-0.5] },
  { id: "scaling-contact-time", title: "t_c/T_bc", get: (e) => e.contact_time_ratio, log: true, guides: [] },
  { id: "scaling-coordination", title: "coordination Z", get: (e) => e.coordination, se: (e) => e.coordination_se, log: false, guides: [], min: 0 },
];

const SLOPE_TEXT = { 0: "0", "-0.5": "−½", "-1": "−1", 1: "1", 0.5: "½" };

// The curves of one plot: per map row, its finished points with a finite positive value, by k*.
// points: [{key, row, value, kstar, status, regime, candidates, evidence}] (app.js model()).
export function scalingCurves(points, rows, get, log, seOf = () => undefined) {
  return rows.map((rowValue) => ({
    rowValue,
    points: points
      .filter((p) => p.value === rowValue && p.status === "done" && p.evidence)
      .map((p) => ({ p, y: get(p.evidence), se: seOf(p.evidence) }))
      .filter(({ y }) => finite(y) && (!log || y > 0))
      .sort((a, b) => a.p.kstar - b.p.kstar),
  }));
}

// Label positions ys (baselines) moved apart to at least `gap` px, within [lo, hi], keeping
// their order: each pushed down from the one above it, then the stack pulled back up from hi.
export function spreadLabels(ys, gap, lo, hi) {
  const order = ys.map((v, i) => [Math.max(lo, Math.min(hi, v)), i]).sort((a, b) => a[0] - b[0]);
  for (let k = 1; k < order.length; k++) order[k][0] = Math.max(order[k][0], order[k - 1][0] + gap);
  for (let k = order.length - 1; k >= 0; k--) {
    const limit = k === order.length - 1 ? hi : order[k + 1][0] - gap;
    order[k][0] = Math.min(order[k][0], limit);
  }
  const out = new Array(ys.length);
  for (const [v, i] of order) out[i] = v;
  return out;
}

function drawOne(svg, plot, curves, { rowLabel, onHover, highlighted }) {
  const W = Math.round(Math.min(520, Math.max(280, svg.parentElement?.clientWidth || 380)));
  const H = Math.round(Math.max(210, Math.min(280, W * 0.66)));
  const pw = W - M.left - M.right, ph = H - M.top - M.bottom;
  const root = d3.select(svg).attr("viewBox", `0 0 ${W} ${H}`).attr("width", W).attr("height", H);
  const pts = curves.flatMap((c) => c.points.map((q) => ({ ...q, c })));
  const ks = pts.map((q) => q.p.kstar);
  const x = d3.scaleLog(ks.length ? [d3.min(ks) / 1.5, d3.max(ks) * 1.5] : [1e2, 1e6], [0, pw]);
  // ±1 s.e. of each point (its runs' batch-means errors), where the evidence has one
  const bar = (q) => (finite(q.se) && q.se > 0 ? [plot.log ? Math.max(q.y - q.se, q.y / 10) : q.y - q.se, q.y + q.se] : null);
  let y;
  if (plot.log) {
    const ys = pts.flatMap((q) => bar(q) ?? [q.y]);
    y = d3.scaleLog(ys.length ? [d3.min(ys) / 1.6, d3.max(ys) * 1.6] : [1e-4, 1], [ph, 0]);
  } else {
    const ys = pts.flatMap((q) => bar(q) ?? [q.y]);
    const [a, b] = ys.length ? d3.extent(ys) : [0, 10];
    const pad = Math.max((b - a) * 0.12, Math.abs(b) * 0.01, 1e-3);
    // a quantity that cannot be negative (Z) never gets a negative axis
    y = d3.scaleLinear([plot.min !== undefined ? Math.max(plot.min, a - pad) : a - pad, b + pad], [ph, 0]).nice(5);
  }
  root.selectAll("defs").data([0]).join((e) => e.append("defs").call((d) => d.append("clipPath").append("rect")));
  root.select("defs clipPath").attr("id", `${svg.id}-clip`).select("rect").attr("width", pw).attr("height", ph);
  const frame = plotFrame(root, ["guides", "curves", "errorbars", "markers"]).attr("transform", `translate(${M.left},${M.top})`);
  frame.select(".plot-bg").attr("width", pw).attr("height", ph);
  frame.select(".axis-x").attr("transform", `translate(0,${ph})`).call(logAxis(d3.axisBottom, x));
  frame.select(".axis-y").call(plot.log ? logAxis(d3.axisLeft, y) : d3.axisLeft(y).ticks(5));
  frame.select(".axis-title-x").attr("x", pw / 2).attr("y", ph + 36).attr("text-anchor", "middle").text("stiffness k*");
  frame.select(".axis-title-y").attr("transform", `translate(${-M.left + 14},${ph / 2}) rotate(-90)`)
    .attr("text-anchor", "middle").text(plot.title);
  frame.select(".empty-note").attr("x", pw / 2).attr("y", ph / 2).attr("text-anchor", "middle")
    .text(pts.length ? "" : "No finished point yet.");

  // guide slopes: a decade of k* long, from the first point of the first curve with data
  const anchor = curves.find((c) => c.points.length)?.points[0];
  const guides = anchor && plot.log ? plot.guides : [];
  // the lines are clipped to the plot, their labels not (they sit in the right margin)
  const g = frame.select("g.guides").selectAll("g.scaling-guide")
    .data(guides, (s) => s)
    .join((e) => e.append("g").attr("class", "scaling-guide").call((s) => {
      s.append("path");
      s.append("text");
    }))
    .attr("data-slope", (s) => s);
  const k0 = anchor?.p.kstar, y0 = anchor?.y;
  const end = (s) => [k0 * 10, y0 * 10 ** s];
  g.select("path").attr("clip-path", `url(#${svg.id}-clip)`).attr("d", (s) => `M${x(k0)},${y(y0)}L${x(end(s)[0])},${y(end(s)[1])}`);
  // the label where the line leaves the plot (or ends), kept inside the frame vertically
  const kEnd = k0 ? Math.min(x.invert(pw), k0 * 10) : 1;
  // the labels where the lines leave the plot (or end), pushed apart so that none overlaps
  // the guides' labels and the curves' labels share the right margin: pushed apart together
  const withPoints = curves.filter((c) => c.points.length);
  const rowY = withPoints.map((c) => y(c.points[c.points.length - 1].y) + 4);
  const allY = spreadLabels(guides.map((s) => y(y0 * (kEnd / k0) ** s) + 4).concat(rowY), 13, 8, ph - 2);
  const labelY = allY.slice(0, guides.length);
  const rowLabelY = new Map(withPoints.map((c, i) => [c.rowValue, allY[guides.length + i]]));
  g.select("text").attr("x", x(kEnd) + 3)
    .attr("y", (s, i) => labelY[i])
    .text((s) => `slope ${SLOPE_TEXT[s] ?? s}`);

  // one curve per row, labelled at its right end
  const line = d3.line((q) => x(q.p.kstar), (q) => y(q.y));
  const cg = frame.select("g.curves").selectAll("g.scaling-row").data(curves, (c) => c.rowValue)
    .join((e) => e.append("g").attr("class", "scaling-row").call((s) => {
      s.append("path").attr("class", "scaling-curve");
      s.append("text").attr("class", "scaling-row-label");
    }))
    .attr("data-row", (c) => c.rowValue);
  cg.select("path").attr("d", (c) => (c.points.length > 1 ? line(c.points) : null))
    .attr("data-points", (c) => c.points.length);
  cg.select("text").attr("x", (c) => (c.points.length ? x(c.points[c.points.length - 1].p.kstar) + 8 : 0))
    .attr("y", (c) => rowLabelY.get(c.rowValue) ?? 0)
    .text((c) => (c.points.length ? rowLabel(c.rowValue) : ""));

  frame.select("g.errorbars").selectAll("path.scaling-errorbar").data(pts.filter((q) => bar(q)), (q) => q.p.key)
    .join("path").attr("class", "scaling-errorbar")
    .attr("data-key", (q) => q.p.key)
    .attr("d", (q) => {
      const [lo, hi] = bar(q), cx = x(q.p.kstar);
      return `M${cx},${y(lo)}V${y(hi)}M${cx - 3},${y(lo)}H${cx + 3}M${cx - 3},${y(hi)}H${cx + 3}`;
    });
  frame.select("g.markers").selectAll("path.scaling-marker").data(pts, (q) => q.p.key)
    .join((e) => e.append("path").attr("class", "scaling-marker")
      .on("mouseenter", (ev, q) => onHover(q.p))
      .on("mouseleave", () => onHover(null))
      .call((s) => s.append("title")))
    .each(function (q) {
      const st = markerStyle(q.p);
      d3.select(this)
        .attr("data-key", q.p.key)
        .attr("data-regime", q.p.regime ?? "")
        .classed("linked", q.p.key === highlighted)
        .attr("d", symbolPath(st.shape, 70))
        .attr("transform", `translate(${x(q.p.kstar)},${y(q.y)})`)
        .attr("fill", st.hollow ? "#ffffff" : st.colour)
        .attr("stroke", st.hollow ? st.colour : "#1a1a1a")
        .attr("stroke-width", st.hollow ? 2 : 0.8)
        .select("title").text(`${rowLabel(q.c.rowValue)}, k* = ${sci(q.p.kstar, 3)}: ${plot.title} = ${num(q.y, 3)}` +
          `${finite(q.se) ? ` ± ${num(q.se, 2)}` : ""}; ` +
          `${q.p.regime === "uncertain" ? `uncertain (${(q.p.candidates ?? []).map(regimeLabel).join(" or ")})` : regimeLabel(q.p.regime)}`);
    });
}

// Renders the scaling plots of a map (hides the panel without one). model: app.js model();
// onHover(point | null) links a hovered point to the map; highlighted: the key hovered anywhere.
export function renderScaling(panel, model, { onHover, highlighted } = {}) {
  const rows = model.rows ?? [];
  if (!rows.length) {
    panel.hidden = true;
    return;
  }
  panel.hidden = false;
  const stress = model.mode === "stress";
  const rowLabel = (v) => (stress ? `t* = ${sci(v, 2)}` : `ν = ${num(v, 3)}`);
  const mapPoints = model.points.filter((p) => !p.single);
  const plots = stress ? STRESS_SCALING_PLOTS : SCALING_PLOTS;
  // one figure per plot of this mode, in order (a map of the other mode had other plots)
  const box = panel.querySelector(".scaling-plots");
  const want = new Set(plots.map((p) => p.id));
  for (const f of [...box.children]) if (!want.has(f.querySelector("svg")?.id)) f.remove();
  for (const plot of plots) {
    let svg = box.querySelector(`#${plot.id}`);
    if (!svg) {
      const fig = document.createElement("figure");
      fig.className = "scaling-figure";
      svg = document.createElementNS("http://www.w3.org/2000/svg", "svg");
      svg.id = plot.id;
      svg.setAttribute("class", "scaling-plot");
      svg.setAttribute("role", "img");
      fig.append(svg);
      box.append(fig);
    }
    box.append(svg.parentElement);
    const curves = scalingCurves(mapPoints, rows, plot.get, plot.log, plot.se);
    drawOne(svg, plot, curves, { rowLabel, onHover: onHover ?? (() => {}), highlighted });
    svg.setAttribute("aria-label", `${plot.title} against k*, one curve per ${stress ? "t*" : "ν"}`);
  }
  panel.querySelector("#scaling-title").textContent = stress
    ? "How ν and τ_xy/τ_yy change with stiffness at fixed t*"
    : "How the stresses scale with stiffness";
  panel.querySelector("#scaling-hint").textContent = stress
    ? "One curve per t* of the map, points in their regime's colour and shape. At fixed applied stress, ν and " +
      "τ_xy/τ_yy do not change with k* in the elastic-quasistatic regime and change where the flow is rate " +
      "dependent (Campbell 2005); τ_yy d/k is the imposed t* and not plotted. Hover a point to find it on the map."
    : "One curve per row of the map, points in their regime's colour and shape. Elastic scaling τd/k: slope 0 " +
      "elastic-quasistatic, −½ elastic-inertial, −1 inertial; inertial scaling τ/(ρd²γ̇²): 1, ½, 0. Hover a " +
      "point to find it on the map.";
}

// Marks every element of the page drawn for the point with this key (the map's marker, the
// scaling plots' markers) as linked; null clears.
export function highlightKey(key) {
  for (const e of document.querySelectorAll(".linked")) e.classList.remove("linked");
  if (key === null || key === undefined) return;
  for (const e of document.querySelectorAll(`[data-key="${CSS.escape(key)}"]`)) e.classList.add("linked");
}
