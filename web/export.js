// The map picture as a standalone SVG file or a PNG, legend included. The page's CSS does not
// travel with an SVG file, so the rules the plot relies on are written into the copy.
import { appendSvgLegend } from "./legend.js";
import { EXPORT_SIZE } from "./flowmap.js";

const EXPORT_CSS = `
text { font: 12px "DejaVu Sans", Arial, sans-serif; fill: #1a1a1a; }
.axis-title { font-size: 13px; }
.plot-bg { fill: #ffffff; stroke: #999; }
.axis path, .axis line { stroke: #555; }
.boundary { fill: none; stroke: #222; stroke-width: 2.2; }
.boundary-bracket .bracket-band { fill: none; stroke: #222; stroke-width: 7; stroke-opacity: 0.16; }
.boundary-bracket .bracket-caps { fill: none; stroke: #222; stroke-width: 1.6; }
.constant-inertial path { fill: none; stroke: #8a8a8a; stroke-width: 1; stroke-dasharray: 5 4; }
.constant-inertial-label { font-size: 11px; fill: #4a4a4a; }
.marker.selected { stroke: #000; stroke-width: 3; }
.region-label { font-size: 12px; font-style: italic; fill: #1a1a1a; paint-order: stroke; stroke: #fff; stroke-width: 3px; }
.boundary-label { font-size: 11px; font-weight: bold; fill: #1a1a1a; paint-order: stroke; stroke: #fff; stroke-width: 3px; }
.strain-limited { fill: none; stroke: #1a1a1a; stroke-width: 1.4; stroke-dasharray: 1.5 2.2; }
.empty-note { fill: #666; }
.map-title { font-size: 14px; font-weight: bold; }
.caption { font-size: 11px; fill: #333; }
`;

// render(svg, size) draws the map into a fresh SVG element at the export size.
// caption: a paragraph set under the legend, wrapped to the picture's width.
export function svgMarkup(render, title, caption = "") {
  const copy = document.createElementNS("http://www.w3.org/2000/svg", "svg");
  const { width: WIDTH, height: HEIGHT } = EXPORT_SIZE;
  render(copy, EXPORT_SIZE);
  copy.setAttribute("xmlns", "http://www.w3.org/2000/svg");
  const style = document.createElementNS("http://www.w3.org/2000/svg", "style");
  style.textContent = EXPORT_CSS;
  copy.insertBefore(style, copy.firstChild);
  const bg = document.createElementNS("http://www.w3.org/2000/svg", "rect");
  bg.setAttribute("width", "100%");
  bg.setAttribute("height", "100%");
  bg.setAttribute("fill", "#ffffff");
  copy.insertBefore(bg, style.nextSibling);
  const frame = copy.querySelector("g.frame");
  const titleH = title ? 24 : 0;
  if (title) {
    frame.setAttribute("transform", frame.getAttribute("transform").replace(/,(\d+(\.\d+)?)\)/, (m, y) => `,${+y + titleH})`));
    const t = document.createElementNS("http://www.w3.org/2000/svg", "text");
    t.setAttribute("x", "20");
    t.setAttribute("y", "20");
    t.setAttribute("class", "map-title");
    t.textContent = title;
    copy.appendChild(t);
  }
  const legendH = appendSvgLegend(copy, HEIGHT + titleH, WIDTH);
  const captionH = appendCaption(copy, caption, HEIGHT + titleH + legendH, WIDTH);
  const h = HEIGHT + titleH + legendH + captionH;
  copy.setAttribute("viewBox", `0 0 ${WIDTH} ${h}`);
  copy.setAttribute("width", String(WIDTH));
  copy.setAttribute("height", String(h));
  copy.removeAttribute("class");
  copy.querySelectorAll("[tabindex]").forEach((el) => {
    el.removeAttribute("tabindex");
    el.removeAttribute("role");
  });
  return { text: new XMLSerializer().serializeToString(copy), width: WIDTH, height: h };
}

// The caption in lines of at most ~6 px a character at 11 px; returns its height.
function appendCaption(svg, caption, top, width) {
  if (!caption) return 0;
  const perLine = Math.floor((width - 40) / 6);
  const lines = [];
  let line = "";
  for (const word of caption.split(" ")) {
    if (line && line.length + 1 + word.length > perLine) {
      lines.push(line);
      line = word;
    } else {
      line = line ? `${line} ${word}` : word;
    }
  }
  if (line) lines.push(line);
  const t = document.createElementNS("http://www.w3.org/2000/svg", "text");
  t.setAttribute("class", "caption");
  lines.forEach((l, i) => {
    const span = document.createElementNS("http://www.w3.org/2000/svg", "tspan");
    span.setAttribute("x", "20");
    span.setAttribute("y", String(top + 14 + i * 15));
    span.textContent = l;
    t.appendChild(span);
  });
  svg.appendChild(t);
  return lines.length * 15 + 12;
}

function save(blob, name) {
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

export function downloadSvg(render, name, title, caption) {
  const { text } = svgMarkup(render, title, caption);
  save(new Blob([text], { type: "image/svg+xml" }), name);
}

// Renders the SVG at twice its size so the PNG stays sharp on slides.
export async function downloadPng(render, name, title, caption) {
  const { text, width, height } = svgMarkup(render, title, caption);
  const url = URL.createObjectURL(new Blob([text], { type: "image/svg+xml" }));
  try {
    const img = new Image();
    img.src = url;
    await img.decode();
    const scale = 2;
    const canvas = document.createElement("canvas");
    canvas.width = width * scale;
    canvas.height = height * scale;
    const ctx = canvas.getContext("2d");
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    ctx.drawImage(img, 0, 0, canvas.width, canvas.height);
    const blob = await new Promise((ok) => canvas.toBlob(ok, "image/png"));
    save(blob, name);
  } finally {
    URL.revokeObjectURL(url);
  }
}

// The figure (map, legend, caption) alone on the page for the print dialog, whose "Save as PDF"
// gives a vector PDF: the page is hidden while it prints (style.css, @media print).
export function printFigure(render, title, caption) {
  const { text } = svgMarkup(render, title, caption);
  const box = document.querySelector("#print-figure");
  box.innerHTML = text;
  box.hidden = false;
  document.body.classList.add("printing-figure");
  const done = () => {
    document.body.classList.remove("printing-figure");
    box.hidden = true;
    box.replaceChildren();
    window.removeEventListener("afterprint", done);
  };
  window.addEventListener("afterprint", done);
  window.print();
}
