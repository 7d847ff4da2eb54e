// The flow map: one marker per point in the (ν or t*) × k* plane, regime boundaries as lines.
// d3 comes from vendor/d3.min.js (a classic script: d3's npm package ships no single-file ES
// module), so it is read from the global here.
import { markerStyle, qualityText, regimeInfo, regimeLabel, runQuality } from "./regimes.js";
import { num, plusMinus, sci } from "./format.js";
import { plotFrame } from "./dom.js";

const d3 = globalThis.d3;

// The size of an exported picture; on the page the plot is drawn at its own width so that its
// text stays readable on a narrow screen instead of shrinking with the picture.
export const EXPORT_SIZE = { width: 720, height: 480 };
const M = { top: 20, right: 24, bottom: 58, left: 84 };

// Axis titles with the scalings (docs/RUNS.md, "What a run does": units); the general forms for a law with n ≠ 1.
export function axisTitles(mode, exponent = 1) {
  const linear = Math.abs(exponent - 1) < 1e-12;
  const kstar = linear ? "stiffness k* = k/(ρd³γ̇²)" : "stiffness k* = kₙ/(ρd⁴⁻ⁿγ̇²)";
  if (mode === "stress")
    return { x: linear ? "applied stress t* = τ₀d/k" : "applied stress t* = τ₀d²⁻ⁿ/kₙ", y: kstar };
  return { x: "solid fraction ν", y: kstar };
}

function symbolType(shape) {
  return {
    square: d3.symbolSquare,
    diamond: d3.symbolDiamond,
    triangle: d3.symbolTriangle,
    cross: d3.symbolX,
    circle: d3.symbolCircle,
  }[shape] ?? d3.symbolCircle;
}

export const symbolPath = (shape, size = 150) => d3.symbol(symbolType(shape), size)();

// Log-axis ticks: powers of ten only, written 10ⁿ.
function logAxis(axis, scale) {
  const [a, b] = scale.domain();
  const lo = Math.ceil(Math.log10(Math.min(a, b)) - 1e-9), hi = Math.floor(Math.log10(Math.max(a, b)) + 1e-9);
  const ticks = [];
  const step = Math.max(1, Math.ceil((hi - lo + 1) / 8));
  for (let e = lo; e <= hi; e += step) ticks.push(10 ** e);
  if (ticks.length < 2) return axis(scale).ticks(4, "~g").tickFormat((v) => sci(v, 2));
  return axis(scale).tickValues(ticks).tickFormat((v) => sci(v));
}

function padLog([lo, hi], f) {
  return [lo / f, hi * f];
}

// A point's one-line description, for the tooltip and the marker's accessible name.
export function describe(p, axis) {
  const where = `${axis === "tstar" ? "t*" : "ν"} = ${axis === "tstar" ? sci(p.value, 4) : num(p.value, 4)}, k* = ${sci(p.kstar, 4)}`;
  if (p.status === "queued") return `${where}: queued`;
  if (p.status === "running") return `${where}: running (${p.runs_done ?? 0} of ${p.runs_total ?? "?"} runs done)`;
  if (p.status !== "done") return `${where}: ${p.status}${p.reason ? ` (${p.reason})` : ""}`;
  const e = p.evidence ?? {};
  const regime = p.regime === "uncertain"
    ? `uncertain (${(p.candidates ?? []).map(regimeLabel).join(" or ")})`
    : regimeLabel(p.regime);
  return `${where}: ${regime}, confidence ${num(p.confidence, 2)}, slope ${plusMinus(e.slope, e.slope_se, 2)}, ` +
    `t_c/T_bc ${num(e.contact_time_ratio, 3)}, Z ${num(e.coordination, 3)}; ${qualityText(runQuality(p))}`;
}

// Lines of constant inertial number I = (t* k*)^(-1/2) across a stress-mode map, k* = 1/(t* I^2)
// (slope -1 on the log-log axes): the points along one line share I, so a regime that depends on
// I alone is a band between two of them. I from 1, 2, 5 × 10ⁿ (decades only when that gives more
// than 7 lines), each clipped to the plot; returns [{I, from: [t*, k*], to: [t*, k*]}].
export function constantInertialLines([t0, t1], [k0, k1]) {
  const iOf = (t, k) => 1 / Math.sqrt(t * k);
  const iLo = iOf(t1, k1), iHi = iOf(t0, k0);
  const pick = (mantissas) => {
    const out = [];
    for (let e = Math.floor(Math.log10(iLo)) - 1; e <= Math.ceil(Math.log10(iHi)); ++e)
      for (const m of mantissas) {
        const I = Number((m * 10 ** e).toPrecision(3));
        if (I > iLo && I < iHi) out.push(I);
      }
    return out;
  };
  let is = pick([1, 2, 5]);
  if (is.length > 7) is = pick([1]);
  return is.map((I) => {
    // the t* range where k* = 1/(t* I²) lies inside [k0, k1], within [t0, t1]
    const a = Math.max(t0, 1 / (k1 * I * I)), b = Math.min(t1, 1 / (k0 * I * I));
    return { I, from: [a, 1 / (a * I * I)], to: [b, 1 / (b * I * I)] };
  }).filter((l) => l.to[0] > l.from[0]);
}

// Regimes as filled regions: each classified point's cell, in its regime colour (an uncertain
// point in its likelier candidate's, paler). Along ν (t*) a cell reaches to where the map's
// boundary crosses its column between it and the next point of that column, or half-way
// (geometrically in t*) where none crosses; along k* likewise within its row. A refinement
// midpoint along k* has a row but no column (it spans half-way to the neighbouring rows), one
// along ν a column but no row (half-way to the neighbouring columns). The outermost cells extend
// by half a grid step. Returns [{key, regime, colour, opacity, x0, x1, k0, k1}] in data
// coordinates.
export function regimeCells(model) {
  const rows = [...(model.rows ?? [])].sort((a, b) => a - b), ks = [...(model.kstars ?? [])].sort((a, b) => a - b);
  const stress = model.mode === "stress";
  const same = (a, b) => Math.abs(a - b) <= 1e-9 * Math.max(Math.abs(a), Math.abs(b));
  const midX = (a, b) => (stress ? Math.sqrt(a * b) : (a + b) / 2);
  const midK = (a, b) => Math.sqrt(a * b);
  // half a grid step beyond the outermost row or column
  const stepX = rows.length > 1 ? (stress ? Math.sqrt(rows[1] / rows[0]) : (rows[1] - rows[0]) / 2) : stress ? 1.25 : 0.01;
  const stepK = ks.length > 1 ? Math.sqrt(ks[1] / ks[0]) : 1.8;
  const outX = (v, side) => (stress ? v * stepX ** side : v + side * stepX);
  const outK = (k, side) => k * stepK ** side;
  // boundary crossings: along k* on a row ([row value, k*]), along ν in a column ([ν, column k*])
  const rowCross = [], colCross = [];
  for (const b of model.boundaries ?? [])
    b.polylines.forEach((pl, n) => pl.forEach(([v, k], i) => {
      const br = b.brackets?.[n]?.[i];
      if (br?.along === "axis") colCross.push([v, k]);
      else if (br?.along === "kstar" || (!br && rows.some((r) => same(r, v)))) rowCross.push([v, k]);
    }));
  // the extent of coordinate c between its neighbours lo and hi (undefined at an end)
  const extent = (c, lo, hi, crossings, mid, out) => {
    const edge = (n, side) => {
      if (n === undefined) return out(c, side);
      const [a, b] = c < n ? [c, n] : [n, c];
      return crossings.find((x) => x > a && x < b) ?? mid(c, n);
    };
    return [edge(lo, -1), edge(hi, 1)];
  };
  const done = model.points.filter((p) => !p.single && p.status === "done" &&
    ["done", "uncertain"].includes(markerStyle(p).state));
  const grid = done.filter((p) => !p.refined);
  // a grid point's extent along ν in its column and along k* in its row, refined points included
  const along = (p, alongK) => {
    const line = done.filter((q) => (alongK ? q.along !== "axis" && same(q.value, p.value) : q.along !== "kstar" && same(q.kstar, p.kstar)))
      .map((q) => (alongK ? q.kstar : q.value)).sort((a, b) => a - b);
    const c = alongK ? p.kstar : p.value, i = line.findIndex((v) => same(v, c));
    const axis = alongK ? ks : rows;
    const crossings = alongK ? rowCross.filter(([v]) => same(v, p.value)).map(([, k]) => k)
      : colCross.filter(([, k]) => same(k, p.kstar)).map(([v]) => v);
    return extent(c, line[i - 1] ?? neighbour(axis, c, -1), line[i + 1] ?? neighbour(axis, c, 1), crossings,
      alongK ? midK : midX, alongK ? outK : outX);
  };
  const cellOf = new Map(grid.map((p) => [p, { x: along(p, false), k: along(p, true) }]));
  // a midpoint's extent across its edge: the tighter of its two grid neighbours' (so that cells
  // never overlap where a map is refined both ways), half-way to the next rows or columns when
  // neither is classified
  const across = (p, alongK) => {
    const line = grid.filter((q) => (alongK ? same(q.value, p.value) : same(q.kstar, p.kstar)));
    const c = alongK ? p.kstar : p.value, get = (q) => (alongK ? q.kstar : q.value);
    const lo = line.filter((q) => get(q) < c).sort((a, b) => get(b) - get(a))[0];
    const hi = line.filter((q) => get(q) > c).sort((a, b) => get(a) - get(b))[0];
    const ranges = [lo, hi].filter((q) => q).map((q) => cellOf.get(q)[alongK ? "x" : "k"]);
    if (!ranges.length) {
      const v = alongK ? p.value : p.kstar, axis = alongK ? rows : ks;
      return extent(v, neighbour(axis, v, -1), neighbour(axis, v, 1), [], alongK ? midX : midK, alongK ? outX : outK);
    }
    return [Math.max(...ranges.map((r) => r[0])), Math.min(...ranges.map((r) => r[1]))];
  };
  // a midpoint along ν next to the midpoints of the same ν at the neighbouring k* columns: its
  // cell reaches to the crossing or half-way to them (the tighter grid neighbours would leave a
  // hole between two such midpoints where the grid cells beside them were refined along k*)
  const acrossColumn = (p) => {
    const [lo, hi] = across(p, false);
    const line = done.filter((q) => q.refined && q.along === "axis" && same(q.value, p.value));
    const crossings = rowCross.filter(([v]) => same(v, p.value)).map(([, k]) => k);
    const side = (dir) => {
      const g = neighbour(ks, p.kstar, dir);
      if (g === undefined || !line.some((q) => same(q.kstar, g))) return dir < 0 ? lo : hi;
      const [a, b] = p.kstar < g ? [p.kstar, g] : [g, p.kstar];
      return crossings.find((c) => c > a && c < b) ?? midK(p.kstar, g);
    };
    return [side(-1), side(1)];
  };
  const cells = [];
  for (const p of done) {
    let x, k;
    if (!p.refined) ({ x, k } = cellOf.get(p));
    else if (p.along === "kstar") [x, k] = [across(p, true), along(p, true)];
    else [x, k] = [along(p, false), acrossColumn(p)];
    const st = markerStyle(p);
    cells.push({
      key: p.key, regime: p.regime, colour: st.colour, opacity: st.state === "uncertain" ? 0.08 : 0.2,
      x0: x[0], x1: x[1], k0: k[0], k1: k[1],
    });
  }
  return cells;
}

// Where each regime's name goes: [{regime, text, x, y}] in pixels, one per regime with a cell
// wide and tall enough for it (about 6.5 px a character at 12 px), at its largest such cell's
// top-left corner.
export function regionLabels(cells, x, y) {
  const best = new Map();
  for (const c of cells) {
    const info = regimeInfo(c.regime);
    if (!info) continue;  // uncertain cells carry no name
    // the part of the cell inside the plot (outer cells reach past it and are clipped)
    const [px0, px1] = d3.extent(x.range()), [py0, py1] = d3.extent(y.range());
    const left = Math.max(px0, Math.min(x(c.x0), x(c.x1))), right = Math.min(px1, Math.max(x(c.x0), x(c.x1)));
    const top = Math.max(py0, Math.min(y(c.k0), y(c.k1))), bottom = Math.min(py1, Math.max(y(c.k0), y(c.k1)));
    const w = right - left, h = bottom - top;
    if (w < info.label.length * 6.5 + 10 || h < 60) continue;
    const area = w * h;
    if (!best.has(c.regime) || best.get(c.regime).area < area)
      best.set(c.regime, { regime: c.regime, text: info.label, x: left + 5, y: top + 15, area });
  }
  return [...best.values()];
}

// The grid value next to v (side -1 below, +1 above; sorted values), undefined past the end.
function neighbour(sorted, v, side) {
  return side < 0 ? [...sorted].reverse().find((x) => x < v * (1 - 1e-12) - 1e-300) : sorted.find((x) => x > v * (1 + 1e-12) + 1e-300);
}

// Every bracket of a map's boundaries (boundary_lines[].brackets, parallel to the polylines):
// [{key, regimes, along, lo: [value, k*], hi: [value, k*], decades}], one per edge crossing.
export function boundaryBrackets(boundaries) {
  const out = [];
  for (const b of boundaries ?? [])
    (b.brackets ?? []).forEach((line, n) => line.forEach((br, v) => {
      if (br) out.push({ key: `${b.regimes.join("|")}-${n}-${v}`, regimes: b.regimes, ...br });
    }));
  return out;
}

function bracketText(b, axis) {
  const where = b.along === "kstar"
    ? `between k* = ${sci(b.lo[1], 3)} and ${sci(b.hi[1], 3)} (${num(b.decades, 3)} decade)`
    : `between ${axis === "tstar" ? "t*" : "ν"} = ${axis === "tstar" ? sci(b.lo[0], 3) : num(b.lo[0], 4)} and ` +
      `${axis === "tstar" ? sci(b.hi[0], 3) : num(b.hi[0], 4)}`;
  return `boundary ${b.regimes.map(regimeLabel).join(" | ")}: located ${where}`;
}

// Draws (or updates: markers are keyed, so a point keeps its element as its state changes)
// the map into svg. model = {mode, axis, exponent, rows, kstars, points, boundaries};
// each point {key, id, value, kstar, status, regime, candidates, confidence, evidence, single}.
export function drawFlowMap(svg, model, { onHover, onSelect, selectedKey }, size = null) {
  const WIDTH = size?.width ?? Math.round(Math.min(1000, Math.max(340, svg.clientWidth || 720)));
  const HEIGHT = size?.height ?? Math.round(Math.max(300, Math.min(500, WIDTH * 0.66)));
  const root = d3.select(svg).attr("viewBox", `0 0 ${WIDTH} ${HEIGHT}`);
  const pw = WIDTH - M.left - M.right, ph = HEIGHT - M.top - M.bottom;
  const values = model.points.map((p) => p.value).concat(model.rows ?? []);
  const kstars = model.points.map((p) => p.kstar).concat(model.kstars ?? []);
  const stress = model.mode === "stress";

  let x;
  if (!values.length) x = stress ? d3.scaleLog([1e-5, 1e-2], [0, pw]) : d3.scaleLinear([0.45, 0.65], [0, pw]);
  else if (stress) x = d3.scaleLog(padLog(d3.extent(values), 1.6), [0, pw]);
  else {
    const [a, b] = d3.extent(values);
    const pad = Math.max(0.01, (b - a) * 0.1);
    x = d3.scaleLinear([a - pad, b + pad], [0, pw]);
  }
  const y = d3.scaleLog(kstars.length ? padLog(d3.extent(kstars), 1.8) : [1e2, 1e6], [ph, 0]);

  const frame = plotFrame(root, ["regions", "inertial-lines", "boundaries", "brackets", "quality", "markers", "region-labels", "boundary-labels"]).attr("transform", `translate(${M.left},${M.top})`);
  frame.select(".plot-bg").attr("width", pw).attr("height", ph);
  const xa = stress ? logAxis(d3.axisBottom, x) : d3.axisBottom(x).ticks(6);
  frame.select(".axis-x").attr("transform", `translate(0,${ph})`).call(xa);
  frame.select(".axis-y").call(logAxis(d3.axisLeft, y));
  const titles = axisTitles(model.mode, model.exponent ?? 1);
  frame.select(".axis-title-x").attr("x", pw / 2).attr("y", ph + 46).attr("text-anchor", "middle").text(titles.x);
  frame.select(".axis-title-y").attr("transform", `translate(${-64},${ph / 2}) rotate(-90)`)
    .attr("text-anchor", "middle").text(titles.y);
  // two short lines, so that the note stays clear of the axes on a narrow screen
  frame.select(".empty-note").attr("text-anchor", "middle").selectAll("tspan")
    .data(model.points.length ? [] : ["No map yet:", "request one with the form."]).join("tspan")
    .attr("x", pw / 2).attr("y", (t, i) => ph / 2 - 8 + i * 18).text((t) => t);

  // lines with under 80 px inside the plot (a corner cut) would only carry an unreadable label
  // shaded regimes under everything else, clipped to the plot
  root.selectAll("defs").data([0]).join((e) => e.append("defs").call((d) => d.append("clipPath").append("rect")));
  const clipId = `${svg.id || "flowmap-export"}-clip`;
  root.select("defs clipPath").attr("id", clipId).select("rect").attr("width", pw).attr("height", ph);
  frame.select("g.regions").attr("clip-path", `url(#${clipId})`).selectAll("rect.regime-region")
    .data(regimeCells(model), (c) => c.key).join("rect")
    .attr("class", "regime-region")
    .attr("data-key", (c) => c.key)
    .attr("data-regime", (c) => c.regime)
    .attr("x", (c) => Math.min(x(c.x0), x(c.x1))).attr("width", (c) => Math.abs(x(c.x1) - x(c.x0)))
    .attr("y", (c) => Math.min(y(c.k0), y(c.k1))).attr("height", (c) => Math.abs(y(c.k1) - y(c.k0)))
    .attr("fill", (c) => c.colour).attr("fill-opacity", (c) => c.opacity);

  // each regime's name in the plot, as on Campbell's maps: in the top-left corner of its largest
  // shaded cell that holds the text (away from the marker at the cell's centre); none where no
  // cell is wide enough (the legend still names it)
  const labels = regionLabels(regimeCells(model), x, y);
  frame.select("g.region-labels").selectAll("text.region-label").data(labels, (l) => l.regime).join("text")
    .attr("class", "region-label")
    .attr("data-regime", (l) => l.regime)
    .attr("x", (l) => l.x).attr("y", (l) => l.y)
    .text((l) => l.text);

  const iLines = (stress ? constantInertialLines(x.domain(), y.domain()) : [])
    .filter((l) => Math.hypot(x(l.to[0]) - x(l.from[0]), y(l.to[1]) - y(l.from[1])) >= 80);
  const il = frame.select("g.inertial-lines").selectAll("g.constant-inertial").data(iLines, (l) => l.I)
    .join((e) => {
      const g = e.append("g").attr("class", "constant-inertial");
      g.append("path");
      g.append("text").attr("class", "constant-inertial-label");
      return g;
    })
    .attr("data-inertial", (l) => l.I);
  il.select("path").attr("d", (l) => `M${x(l.from[0])},${y(l.from[1])}L${x(l.to[0])},${y(l.to[1])}`);
  // the label at the line's lower-right end, inside the plot
  il.select("text").attr("x", (l) => x(l.to[0]) - 6).attr("y", (l) => y(l.to[1]) - 9)
    .attr("text-anchor", "end").text((l) => `I = ${num(l.I, 2)}`);

  // Boundaries: polylines of [row value, k*]. A one-point polyline is a crossing within a single
  // row, drawn as a short tick across the row.
  const line = d3.line((c) => x(c[0]), (c) => y(c[1]));
  const segs = [];
  for (const b of model.boundaries ?? [])
    for (const pl of b.polylines) segs.push({ regimes: b.regimes, pl });
  frame.select("g.boundaries").selectAll("path.boundary").data(segs).join("path")
    .attr("class", "boundary")
    .attr("d", (s) => {
      if (s.pl.length > 1) return line(s.pl);
      const [cx, cy] = [x(s.pl[0][0]), y(s.pl[0][1])];
      return `M${cx - 18},${cy}H${cx + 18}`;
    })
    .each(function (s) {
      d3.select(this).selectAll("title").data([0]).join("title")
        .text(`boundary: ${s.regimes.map(regimeLabel).join(" | ")}`);
    });

  // each boundary polyline named by the regimes it parts (short names, as in the legend), beside
  // the middle of its middle segment
  const short = (id) => regimeInfo(id)?.short ?? id;
  frame.select("g.boundary-labels").selectAll("text.boundary-label")
    .data(segs.filter((sg) => sg.pl.length > 1).map((sg, i) => {
      const pts = sg.pl.map(([v, k]) => [x(v), y(k)]);
      const a = pts[Math.floor((pts.length - 1) / 2)], b = pts[Math.floor((pts.length - 1) / 2) + 1];
      // off the segment's middle along its normal, on the right of it, so the line never runs
      // through the text
      const len = Math.hypot(b[0] - a[0], b[1] - a[1]) || 1;
      let [nx, ny] = [-(b[1] - a[1]) / len, (b[0] - a[0]) / len];
      if (nx < 0) [nx, ny] = [-nx, -ny];
      const mx = (a[0] + b[0]) / 2, my = (a[1] + b[1]) / 2;
      return { key: `${sg.regimes.join("|")}-${i}`, text: sg.regimes.map(short).join(" | "), x: mx + nx * 7, y: my + ny * 7 + (ny >= 0 ? 10 : 0) };
    }), (l) => l.key)
    .join("text").attr("class", "boundary-label")
    .attr("x", (l) => l.x).attr("y", (l) => l.y).text((l) => l.text);

  // Brackets: where refinement (or the grid) located each boundary crossing, the two nearest
  // points that disagree, drawn as a capped bar between them along the edge it crosses.
  const brackets = boundaryBrackets(model.boundaries);
  const bg = frame.select("g.brackets").selectAll("g.boundary-bracket").data(brackets, (b) => b.key)
    .join((e) => {
      const g = e.append("g").attr("class", "boundary-bracket");
      g.append("path").attr("class", "bracket-band");
      g.append("path").attr("class", "bracket-caps");
      g.append("title");
      return g;
    })
    .attr("data-along", (b) => b.along)
    .attr("data-decades", (b) => (b.decades === undefined ? null : b.decades));
  // a translucent band between the two points, capped at each end
  bg.select("path.bracket-band").attr("d", (b) => `M${x(b.lo[0])},${y(b.lo[1])}L${x(b.hi[0])},${y(b.hi[1])}`);
  bg.select("path.bracket-caps").attr("d", (b) => {
    const [x0, y0, x1, y1] = [x(b.lo[0]), y(b.lo[1]), x(b.hi[0]), y(b.hi[1])];
    const c = 7;
    return b.along === "kstar" ? `M${x0 - c},${y0}H${x0 + c}M${x1 - c},${y1}H${x1 + c}`
      : `M${x0},${y0 - c}V${y0 + c}M${x1},${y1 - c}V${y1 + c}`;
  });
  bg.select("title").text((b) => bracketText(b, model.axis));

  const markers = frame.select("g.markers").selectAll("path.marker").data(model.points, (p) => p.key);
  markers.join(
    (enter) => enter.append("path")
      .attr("tabindex", 0)
      .attr("role", "button")
      .on("mouseenter focus", (ev, p) => onHover(p, ev.currentTarget))
      .on("mouseleave blur", () => onHover(null, null))
      .on("click", (ev, p) => onSelect(p))
      .on("keydown", (ev, p) => {
        if (ev.key === "Enter" || ev.key === " ") {
          ev.preventDefault();
          onSelect(p);
        }
      }),
  )
    .each(function (p) {
      const st = markerStyle(p);
      const el = d3.select(this);
      el.attr("class", `marker state-${st.state}${p.single ? " single" : ""}${p.refined ? " refined" : ""}${p.key === selectedKey ? " selected" : ""}`)
        .attr("data-status", p.status)
        .attr("data-regime", p.regime ?? "")
        .attr("data-likely", p.regime === "uncertain" ? p.candidates?.[0] ?? null : null)
        .attr("data-point-id", p.id)
        .attr("data-key", p.key)
        .attr("d", symbolPath(st.shape, p.single ? 190 : p.refined ? 80 : 150))
        .attr("data-refined", p.refined ? p.level : null)
        .attr("data-quality", runQuality(p).state)
        .attr("transform", `translate(${x(p.value)},${y(p.kstar)})`)
        .attr("fill", st.hollow ? "#ffffff" : st.colour)
        .attr("stroke", st.hollow || st.state === "failed" ? st.colour : "#1a1a1a")
        .attr("stroke-width", st.hollow ? 2.6 : st.state === "failed" ? 1.5 : st.state === "running" ? 2 : 0.9)
        .attr("stroke-dasharray", st.state === "queued" ? "2 2" : null)
        .attr("aria-label", describe(p, model.axis));
    });
  // strain-limited points: a dotted ring around the marker (its s.e. did not reach the target)
  frame.select("g.quality").selectAll("circle.strain-limited")
    .data(model.points.filter((p) => runQuality(p).state === "strain_limit"), (p) => p.key)
    .join("circle")
    .attr("class", "strain-limited")
    .attr("data-key", (p) => p.key)
    .attr("cx", (p) => x(p.value)).attr("cy", (p) => y(p.kstar))
    .attr("r", (p) => (p.single ? 13 : p.refined ? 9 : 12));
  return { x, y, width: WIDTH, height: HEIGHT };
}
