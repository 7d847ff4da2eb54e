// The rheology of a stress-mode map (GET /api/v1/maps/{id}/rheology): μ = τ_xy/τ_yy and the
// solid fraction ν (the φ of the μ(I) literature; ν on the whole page) against the inertial number I (log), one series per t* row, each level with
// its ±1 s.e. error bar (the scatter between replicas) and the fitted law: Jop et al.'s μ(I) when
// that fit is ok, else the linear one; φ = φ_c − b I^β when ok, else β = 1. The captions give the
// law, its parameters ± s.e. and χ²/dof, or why a fit was not made.
import { finite, num, sci } from "./format.js";
import { el, plotFrame } from "./dom.js";

const d3 = globalThis.d3;

// one colour per t* row (Okabe–Ito's reddish purple and sky blue, black, greys); a one-row map (a rheology sweep) uses the first
// (not the four regime colours of the map: a row is not a regime)
const ROW_COLOURS = ["#000000", "#CC79A7", "#56B4E9", "#7a7a7a", "#8c5a00", "#3d2b8f"];
const M = { top: 12, right: 16, bottom: 44, left: 62 };

// The laws as the page writes them, by the API's fit key (fits.{key}.law says the same in ASCII).
const LAWS = {
  mu: { text: "μ = μ_s + (μ₂ − μ_s)/(1 + I₀/I)", name: "Jop et al. 2006",
    f: (p) => (I) => p.mu_s + (p.mu_2 - p.mu_s) / (1 + p.I_0 / I) },
  mu_linear: { text: "μ = μ_s + a I", name: "linear", f: (p) => (I) => p.mu_s + p.a * I },
  phi: { text: "ν = ν_c − b I^β", name: "β free", f: (p) => (I) => p.phi_c - p.b * I ** p.beta },
  phi_linear: { text: "ν = ν_c − b I", name: "linear (β = 1)", f: (p) => (I) => p.phi_c - p.b * I },
};
const PARAM_NAMES = { mu_s: "μ_s", mu_2: "μ₂", I_0: "I₀", a: "a", phi_c: "ν_c", b: "b", beta: "β" };

const minus = (s) => s.replace(/-/g, "−");

// A value to the precision of its standard error (two significant digits of the s.e.).
export function valueSe(v, se) {
  if (!finite(v)) return "—";
  if (!finite(se) || se <= 0) return num(v, 4);
  const decimals = Math.min(12, Math.max(0, 1 - Math.floor(Math.log10(se))));
  if (Math.abs(v) >= 1e5 || (Math.abs(v) < 1e-4 && v !== 0)) return `${sci(v, 3)} ± ${sci(se, 2)}`;
  return `${minus(v.toFixed(decimals))} ± ${se.toFixed(decimals)}`;
}


// Log ticks: every 1–9 × 10ⁿ inside the domain; powers of ten labelled 10ⁿ, and where fewer than
// two of them are in view, 2 and 5 × 10ⁿ labelled as decimals too, so the axis can be read.
export function logTicks([a, b]) {
  const lo = Math.floor(Math.log10(a)), hi = Math.ceil(Math.log10(b));
  const ticks = [];
  for (let e = lo; e <= hi; e++) {
    for (let m = 1; m <= 9; m++) {
      const v = Number((m * 10 ** e).toPrecision(12));
      if (v >= a * (1 - 1e-9) && v <= b * (1 + 1e-9)) ticks.push({ v, m });
    }
  }
  // within one decade step: plain ticks
  if (ticks.length < 2) return d3.ticks(a, b, 4).map((v) => ({ v, m: 0, label: num(v, 2) }));
  const majors = ticks.filter((t) => t.m === 1).length;
  const step = Math.max(1, Math.ceil(majors / 6));  // many decades: every step-th power of ten
  let k = 0;
  for (const t of ticks) {
    if (t.m === 1) t.label = k++ % step === 0 ? sci(t.v) : "";
    else t.label = majors < 2 && (t.m === 2 || t.m === 5) ? num(t.v, 2) : "";
  }
  // less than a decade in view: the first and last ticks say where the axis is
  if (ticks.length && ticks.filter((t) => t.label).length < 2) {
    for (const t of [ticks[0], ticks[ticks.length - 1]]) t.label ||= num(t.v, 2);
  }
  return ticks;
}

// A log axis drawn with logTicks: call as selection.call(logAxis(d3.axisBottom, scale)); labelled
// ticks long (6 px), the others short (3 px).
export function logAxis(axisFn, scale) {
  const labels = new Map(logTicks(scale.domain()).map((t) => [t.v, t.label]));
  const bottom = axisFn === d3.axisBottom;
  return (g) => {
    g.call(axisFn(scale).tickValues([...labels.keys()]).tickFormat((v) => labels.get(v)));
    g.selectAll(".tick line").attr(bottom ? "y2" : "x2", (v) => (labels.get(v) ? 6 : 3) * (bottom ? 1 : -1));
  };
}

function padLog([lo, hi], f) {
  return [lo / f, hi * f];
}

// The series of one plot: for each t* row its levels with data and its fit (or none).
function seriesOf(rows, quantity) {
  return rows.map((r, i) => {
    const colour = ROW_COLOURS[i % ROW_COLOURS.length];
    const value = quantity === "mu" ? (l) => [l.mu, l.mu_se] : (l) => [l.nu, l.nu_se];
    const points = (r.levels ?? []).map((l, index) => ({ l, index })).filter(({ l }) => l.runs > 0)
      .map(({ l, index }) => {
        const [y, se] = value(l);
        return { index, x: l.inertial_number, xse: l.inertial_number_se, y, se, level: l };
      });
    const fits = r.fits ?? {};
    const main = quantity === "mu" ? "mu" : "phi";
    const fallback = quantity === "mu" ? "mu_linear" : "phi_linear";
    const key = fits[main]?.ok ? main : fits[fallback]?.ok ? fallback : null;
    let fn = null;
    if (key) {
      const p = Object.fromEntries(Object.entries(fits[key].parameters ?? {}).map(([n, v]) => [n, v?.value]));
      if (Object.values(p).every(finite)) fn = LAWS[key].f(p);
    }
    // the law's ±1 s.e. band (the report's, from the parameters' covariance)
    const band = key ? (fits[key].band ?? []).filter((b) => b.every(finite)) : [];
    return { row: r, colour, points, key, fn, fits, main, fallback, band };
  });
}

// A nominal I per level, k* = 1/(t* I²): the x range stays put while levels fill in.
function nominalI(r) {
  return (r.levels ?? []).map((l) => 1 / Math.sqrt(r.tstar * l.kstar)).filter(finite);
}

function drawPlot(svg, series, { yTitle, xValues, emptyRange }) {
  const W = Math.round(Math.min(640, Math.max(280, svg.parentElement?.clientWidth || 420)));
  const H = Math.round(Math.max(220, Math.min(300, W * 0.68)));
  const pw = W - M.left - M.right, ph = H - M.top - M.bottom;
  const root = d3.select(svg).attr("viewBox", `0 0 ${W} ${H}`).attr("width", W).attr("height", H);

  const pts = series.flatMap((s) => s.points).filter((p) => finite(p.x) && finite(p.y));
  const xs = xValues.concat(pts.flatMap((p) => [p.x - (finite(p.xse) ? p.xse : 0), p.x + (finite(p.xse) ? p.xse : 0)]))
    .filter((v) => finite(v) && v > 0);
  const x = d3.scaleLog(xs.length ? padLog(d3.extent(xs), 1.35) : [1e-3, 1], [0, pw]);
  const ys = pts.flatMap((p) => (finite(p.se) ? [p.y - p.se, p.y + p.se] : [p.y]));
  let ydom = ys.length ? d3.extent(ys) : emptyRange;
  const span = ydom[1] - ydom[0];
  const pad = span > 0 ? span * 0.12 : Math.max(Math.abs(ydom[0]) * 0.02, 1e-3);
  ydom = [ydom[0] - pad, ydom[1] + pad];
  const y = d3.scaleLinear(ydom, [ph, 0]).nice(5);

  root.selectAll("defs").data([0]).join((e) => e.append("defs").call((d) => d.append("clipPath").append("rect")));
  root.select("defs clipPath").attr("id", `${svg.id}-clip`).select("rect").attr("width", pw).attr("height", ph);
  const frame = plotFrame(root, ["fits", "points"]).attr("transform", `translate(${M.left},${M.top})`);
  frame.select(".plot-bg").attr("width", pw).attr("height", ph);
  frame.select(".axis-x").attr("transform", `translate(0,${ph})`).call(logAxis(d3.axisBottom, x));
  frame.select(".axis-y").call(d3.axisLeft(y).ticks(5));
  frame.select(".axis-title-x").attr("x", pw / 2).attr("y", ph + 36).attr("text-anchor", "middle").text("inertial number I");
  frame.select(".axis-title-y").attr("transform", `translate(${-M.left + 14},${ph / 2}) rotate(-90)`)
    .attr("text-anchor", "middle").text(yTitle);
  frame.select(".empty-note").attr("x", pw / 2).attr("y", ph / 2).attr("text-anchor", "middle")
    .text(pts.length ? "" : "No level has data yet.");

  // the fitted curves and bands over the series' own data (a fifth of a decade beyond it at
  // most), not past it: a law is evidence only where it was fitted
  const within = (sr) => {
    const xs = sr.points.map((p) => p.x).filter((v) => finite(v) && v > 0);
    return xs.length ? [d3.min(xs) / 10 ** 0.2, d3.max(xs) * 10 ** 0.2] : [0, 0];
  };
  const gridOf = (sr) => {
    const [a, b] = within(sr);
    return d3.range(121).map((i) => a * (b / a) ** (i / 120));
  };
  const line = d3.line().defined((d) => finite(d[1])).x((d) => x(d[0])).y((d) => y(d[1]));
  const area = d3.area().x((b) => x(b[0])).y0((b) => y(b[1] - b[2])).y1((b) => y(b[1] + b[2]));
  frame.select("g.fits").selectAll("path.rheology-band").data(series.filter((s) => s.band.length > 1), (s) => s.row.tstar)
    .join((e) => e.insert("path", ":first-child").attr("class", "rheology-band"))
    .attr("data-law", (s) => s.key)
    .attr("data-points", (s) => s.band.length)
    .attr("fill", (s) => s.colour)
    .attr("d", (s) => {
      const [a, b] = within(s);
      return area(s.band.filter((q) => q[0] >= a && q[0] <= b));
    });
  frame.select("g.fits").attr("clip-path", `url(#${svg.id}-clip)`)
    .selectAll("path.rheology-fit").data(series.filter((s) => s.fn), (s) => s.row.tstar).join("path")
    .attr("class", "rheology-fit")
    .attr("data-law", (s) => s.key)
    .attr("stroke", (s) => s.colour)
    .attr("d", (s) => line(gridOf(s).map((I) => [I, s.fn(I)])));

  // error bars (±1 s.e., with caps) and points, one group per level with data
  const groups = frame.select("g.points").selectAll("g.rheology-level")
    .data(series.flatMap((s) => s.points.filter((p) => finite(p.x) && finite(p.y)).map((p) => ({ ...p, s }))),
      (p) => `${p.s.row.tstar}-${p.index}`)
    .join((e) => e.append("g").attr("class", "rheology-level").call((g) => {
      g.append("path").attr("class", "rheology-errorbar");
      g.append("circle").attr("class", "rheology-point").append("title");
    }));
  groups.select("path.rheology-errorbar").attr("stroke", (p) => p.s.colour).attr("d", (p) => {
    if (!finite(p.se) || p.se <= 0) return null;
    const cx = x(p.x), y0 = y(p.y - p.se), y1 = y(p.y + p.se);
    return `M${cx},${y0}V${y1}M${cx - 4},${y0}h8M${cx - 4},${y1}h8`;
  });
  groups.select("circle.rheology-point")
    .attr("cx", (p) => x(p.x)).attr("cy", (p) => y(p.y)).attr("r", 4.5)
    .attr("stroke", (p) => p.s.colour)
    // a level with runs still pending or not converged is drawn hollow
    .attr("fill", (p) => (p.level.pending > 0 || p.level.unconverged > 0 ? "#ffffff" : p.s.colour))
    .attr("data-kstar", (p) => p.level.kstar)
    .attr("data-runs", (p) => p.level.runs)
    .attr("data-pending", (p) => p.level.pending)
    .attr("data-unconverged", (p) => p.level.unconverged)
    .select("title").text((p) => {
      const l = p.level;
      const extra = [l.pending ? `${l.pending} pending` : "", l.unconverged ? `${l.unconverged} not converged` : "",
        l.failed ? `${l.failed} failed` : ""].filter(Boolean).join(", ");
      return `t* = ${sci(p.s.row.tstar)}, k* = ${sci(l.kstar)}: I = ${valueSe(p.x, p.xse)}, ` +
        `${yTitle.split(" ")[0]} = ${valueSe(p.y, p.se)} (${l.runs} run${l.runs === 1 ? "" : "s"}${extra ? `; ${extra}` : ""})`;
    });
  return { x, y, width: W, height: H };
}

const PARAM_ORDER = Object.keys(PARAM_NAMES);

// in the order the law is written (the API's object has them alphabetically)
function paramText(fit) {
  const rank = (n) => (PARAM_ORDER.includes(n) ? PARAM_ORDER.indexOf(n) : PARAM_ORDER.length);
  return Object.entries(fit.parameters ?? {}).sort(([a], [b]) => rank(a) - rank(b))
    .map(([n, p]) => `${PARAM_NAMES[n] ?? n} = ${valueSe(p?.value, p?.se)}`).join(", ");
}

// One caption line per row: the law shown with its numbers; why the preferred law is not shown.
function fitCaption(s, multiRow) {
  const line = el("p", { class: "rheology-fit-text", "data-law": s.key ?? "" });
  if (multiRow) {
    const sw = el("span", { class: "swatch", "aria-hidden": "true" });
    sw.style.background = s.colour;
    line.append(sw, `t* = ${sci(s.row.tstar)}: `);
  }
  const main = s.fits[s.main], fb = s.fits[s.fallback];
  if (s.key) {
    const f = s.fits[s.key];
    const law = LAWS[s.key];
    line.append(el("span", { class: "law", title: f.law }, law.text), ` (${law.name}): ${paramText(f)}; ` +
      `χ²/dof = ${num(f.chi2_per_dof, 2)} (${f.dof} dof, ${f.points} levels, p = ${num(f.chi2_p_value, 2)})` +
      `${f.law_error > 0 ? `; the law misses the levels by ±${num(f.law_error, 2)} beyond their errors` : ""}` +
      `${f.se_scaled_by_chi2 ? "; s.e. scaled by √(χ²/dof)" : ""}; band ±1 s.e. of the law.`);
    if (s.key === s.fallback && main)
      line.append(" ", el("span", { class: "why-not" }, `${LAWS[s.main].text} not used: ${main.why_not ?? "not ok"}.`));
  } else {
    line.append(el("span", { class: "why-not" },
      `No fit: ${LAWS[s.main].text}: ${main?.why_not ?? "not in the report"}; ` +
      `${LAWS[s.fallback].text}: ${fb?.why_not ?? "not in the report"}.`));
  }
  return line;
}

// Renders the view (or hides the panel when view is null). The panel holds #rheology-mu and
// #rheology-phi (index.html); redraws in place, so it can follow a running map.
export function renderRheology(panel, view, error = null) {
  if (!view && !error) {
    panel.hidden = true;
    panel._view = null;
    return;
  }
  panel.hidden = false;
  const status = panel.querySelector("#rheology-status");
  if (error) {
    status.textContent = `Rheology: ${error}`;
    status.classList.add("error");
    return;
  }
  status.classList.remove("error");
  const width = panel.clientWidth;
  if (panel._view === view && panel._width === width) return;  // nothing new since the last poll
  panel._view = view;
  panel._width = width;
  const rows = view.rows ?? (view.report ? [view.report] : []);
  const multi = rows.length > 1;

  const levels = rows.flatMap((r) => r.levels ?? []);
  const withData = levels.filter((l) => l.runs > 0).length;
  const pending = levels.filter((l) => l.pending > 0).length;
  const unconverged = levels.filter((l) => l.unconverged > 0).length;
  const what = view.kind === "rheology" ? "rheology sweep" : "stress-mode map";
  status.textContent = `${what}, ${rows.length === 1 ? `t* = ${sci(rows[0].tstar)}` : `${rows.length} t* rows`}: ` +
    `${withData} of ${levels.length} levels with data${pending ? `, ${pending} with runs pending` : ""}` +
    `${unconverged ? `, ${unconverged} with runs not converged` : ""}; ` +
    `${view.runs_done} of ${view.runs_total} runs done${view.runs_failed ? `, ${view.runs_failed} failed` : ""}. ` +
    "Error bars ±1 s.e. (replica scatter); hollow: runs pending or not converged.";
  panel.dataset.status = view.status;

  const plots = [
    { id: "rheology-mu", quantity: "mu", yTitle: "μ = τ_xy/τ_yy", emptyRange: [0, 0.8] },
    { id: "rheology-phi", quantity: "phi", yTitle: "solid fraction ν", emptyRange: [0.5, 0.65] },
  ];
  const xValues = rows.flatMap(nominalI);
  for (const p of plots) {
    const svg = panel.querySelector(`#${p.id}`);
    const series = seriesOf(rows, p.quantity);
    drawPlot(svg, series, { yTitle: p.yTitle, xValues, emptyRange: p.emptyRange });
    svg.setAttribute("aria-label", `${p.yTitle} against the inertial number I`);
    panel.querySelector(`#${p.id}-caption`).replaceChildren(...series.map((s) => fitCaption(s, multi)));
  }

  // the comparison with published values and the report's notes
  const notes = panel.querySelector("#rheology-notes");
  const items = [];
  for (const r of rows) {
    for (const c of r.comparison ?? []) {
      const pub = (r.published ?? []).find((p) => p.quantity === c.quantity && p.source === c.source);
      items.push(el("li", {}, `${multi ? `t* = ${sci(r.tstar)}: ` : ""}${PARAM_NAMES[c.quantity] ?? c.quantity}: ` +
        `fit ${valueSe(c.fit, c.fit_se)} (${c.fit_law}), ${c.source} ${num(c.published, 3)}` +
        `${pub?.conditions ? ` (${pub.conditions})` : ""}` +
        `${finite(c.difference_in_se) ? `, ${num(c.difference_in_se, 2)} s.e. apart` : ""}` +
        `${pub && !pub.checked_against_source_text ? "; published value not checked against the source text" : ""}.`));
    }
    for (const n of r.notes ?? []) items.push(el("li", { class: "note" }, `${multi ? `t* = ${sci(r.tstar)}: ` : ""}${n}`));
  }
  notes.replaceChildren(...items);
  panel.querySelector("#rheology-more").hidden = items.length === 0;
}
