// The legend, as HTML on the page (readable at any width) and as SVG in the exported picture.
import { FAILED_COLOUR, QUEUED_COLOUR, REGIMES, RUNNING_COLOUR } from "./regimes.js";

const d3 = globalThis.d3;

// Each entry with the selector of what it explains in a drawn map (an exported picture lists
// only what it shows).
const ENTRIES = [
  ...REGIMES.map((r) => ({ label: `${r.label} (${r.short})`, shape: r.shape, fill: r.colour, stroke: "#1a1a1a", shows: `.marker[data-regime="${r.id}"], .marker[data-likely="${r.id}"]` })),
  { label: "uncertain (hollow)", shape: "circle", fill: "#ffffff", stroke: "#444", width: 2.4, shows: ".marker.state-uncertain" },
  { label: "failed", shape: "cross", fill: FAILED_COLOUR, stroke: FAILED_COLOUR, shows: ".marker.state-failed" },
  { label: "queued", shape: "circle", fill: QUEUED_COLOUR, stroke: "#1a1a1a", dash: "2 2", shows: ".marker.state-queued" },
  { label: "running", shape: "circle", fill: RUNNING_COLOUR, stroke: "#1a1a1a", width: 2, cls: "state-running", shows: ".marker.state-running" },
  { label: "strain-limited: s.e. above target (ring)", ring: true, shows: "circle.strain-limited" },
  { label: "regime boundary (labelled EQ | EI, …)", line: true, shows: "path.boundary" },
  { label: "boundary located between (bracket)", bracket: true, shows: "g.boundary-bracket" },
];

const TYPES = () => ({
  square: d3.symbolSquare, diamond: d3.symbolDiamond, triangle: d3.symbolTriangle,
  cross: d3.symbolX, circle: d3.symbolCircle,
});

function swatch(g, e) {
  if (e.bracket) {
    const b = g.append("g").attr("class", "boundary-bracket");
    b.append("path").attr("class", "bracket-band").attr("d", "M-9,0H9");
    b.append("path").attr("class", "bracket-caps").attr("d", "M-9,-6V6M9,-6V6");
    return;
  }
  if (e.ring) {
    g.append("path").attr("d", d3.symbol(d3.symbolCircle, 60)()).attr("fill", "#888").attr("stroke", "#1a1a1a").attr("stroke-width", 0.9);
    g.append("circle").attr("class", "strain-limited").attr("r", 8.5);
    return;
  }
  if (e.line) {
    g.append("path").attr("class", "boundary").attr("d", "M-10,0H10");
    return;
  }
  g.append("path")
    .attr("class", e.cls ?? null)
    .attr("d", d3.symbol(TYPES()[e.shape], 110)())
    .attr("fill", e.fill).attr("stroke", e.stroke)
    .attr("stroke-width", e.width ?? 0.9)
    .attr("stroke-dasharray", e.dash ?? null);
}

export function renderLegend(ul) {
  const items = d3.select(ul).selectAll("li").data(ENTRIES).join("li");
  items.selectAll("*").remove();
  items.each(function (e) {
    const svg = d3.select(this).append("svg").attr("viewBox", "-12 -10 24 20")
      .attr("width", 24).attr("height", 20).attr("aria-hidden", "true");
    swatch(svg.append("g"), e);
    d3.select(this).append("span").text(e.label);
  });
}

// Appends the legend below the plot of an exported SVG (rows of two): the entries for what the
// picture shows (a finished map's has no queued or running entry); returns its height.
export function appendSvgLegend(svgNode, top, width) {
  const cols = 2, rowH = 22, colW = (width - 40) / cols;
  const shown = ENTRIES.filter((e) => svgNode.querySelector(e.shows));
  const g = d3.select(svgNode).append("g").attr("class", "legend").attr("transform", `translate(20,${top})`);
  shown.forEach((e, i) => {
    const item = g.append("g").attr("class", "legend-item").attr("transform", `translate(${(i % cols) * colW + 12},${Math.floor(i / cols) * rowH + 12})`);
    swatch(item, e);
    item.append("text").attr("x", 18).attr("y", 4).attr("class", "legend-text").text(e.label);
  });
  return Math.ceil(shown.length / cols) * rowH + 16;
}
