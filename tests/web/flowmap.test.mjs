// The flow-map page (issue 6) in headless Chromium against a real `regimemap serve` on loopback
// with two real worker processes. Runs are tiny (100 particles, strain 4); the workers sleep
// 60 ms in each progress report (REGIMEMAP_TEST_PROGRESS_DELAY_MS, the service tests' hook) so a
// run lasts about a second and the page can be watched going from queued to done.
//
//   node flowmap.test.mjs --exe build/regimemap --web web --artifacts DIR [--chromium PATH]
//
// Every request the browser makes to anything but this server fails the test. Screenshots,
// the downloads and the server log go to DIR. The last steps request a rheology sweep
// (POST /api/v1/rheology, a stress-mode map over I) and check its μ(I) and φ(I) plots.
import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { chromium } from "playwright-core";

const { prettyText } = await import(new URL(`file://${path.resolve(process.argv[process.argv.indexOf("--web") + 1], "format.js")}`).href);

const arg = (name, fallback) => {
  const i = process.argv.indexOf(`--${name}`);
  return i > 0 ? process.argv[i + 1] : fallback;
};
const EXE = arg("exe");
const WEB = arg("web");
const ART = arg("artifacts", path.join(os.tmpdir(), "regimemap-web-artifacts"));
const CHROMIUM = arg("chromium", process.env.CHROMIUM ?? "/usr/bin/chromium");
if (!EXE || !WEB) {
  console.error("usage: node flowmap.test.mjs --exe REGIMEMAP --web WEB_DIR --artifacts DIR");
  process.exit(2);
}
fs.mkdirSync(ART, { recursive: true });
for (const f of fs.readdirSync(ART)) fs.rmSync(path.join(ART, f), { force: true, recursive: true });

const t0 = Date.now();
const log = (msg) => console.log(`[${((Date.now() - t0) / 1000).toFixed(1)} s] ${msg}`);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// The palette of the four physical regimes (web/regimes.js): a done marker is one of these, or
// white (hollow: uncertain), or black (failed).
const PALETTE = ["#0072B2", "#009E73", "#E69F00", "#D55E00"].map((c) => c.toLowerCase());
const CSV_HEADER = "row,col,nu,kstar,point_id,status,regime,confidence,quality,strain_limited_runs,slope,slope_se," +
  "contact_time_ratio,coordination,inertial_number,nu_measured,stress_ratio,stress_elastic_scaled_yy," +
  "stress_elastic_scaled_xy,stress_inertial_scaled_yy,stress_inertial_scaled_xy,particles,max_strain,target_se,mu,eps," +
  "law,replicas,refine_levels";
const TINY = { particles: "100", max_strain: "4", growth_strain: "0.5", min_blocks: "4" };

// ---- the server ------------------------------------------------------------------------------

const dir = fs.mkdtempSync(path.join(os.tmpdir(), "regimemap-web-"));
const server = spawn(EXE, ["serve", "--port", "0", "--db", path.join(dir, "db.sqlite"), "--results",
  path.join(dir, "runs"), "--web", WEB, "--workers", "2", "--shutdown-grace", "2"], {
  env: { ...process.env, REGIMEMAP_TEST_PROGRESS_DELAY_MS: "60" },
  stdio: ["ignore", "pipe", fs.openSync(path.join(ART, "server.log"), "w")],
});
const base = await new Promise((resolve, reject) => {
  let text = "";
  const timer = setTimeout(() => reject(new Error(`server did not start: ${text}`)), 30000);
  server.stdout.on("data", (d) => {
    text += d;
    const m = /listening on (http:\/\/127\.0\.0\.1:\d+)/.exec(text);
    if (m) {
      clearTimeout(timer);
      resolve(m[1]);
    }
  });
  server.on("exit", (code) => reject(new Error(`server exited (${code}): ${text}`)));
});
log(`server at ${base}`);

const apiGet = async (p) => {
  const r = await fetch(base + p);
  assert.equal(r.status, 200, `GET ${p}: ${r.status}`);
  return r.json();
};
const apiPost = async (p, body) => {
  const r = await fetch(base + p, { method: "POST", body: JSON.stringify(body), headers: { "Content-Type": "application/json" } });
  return { status: r.status, json: await r.json() };
};

// The page formats numbers with 3 significant digits and a true minus (web/format.js num()).
const num3 = (v) => Number(v.toPrecision(3)).toString().replace("-", "−");

// ---- the browser -----------------------------------------------------------------------------

const browser = await chromium.launch({ executablePath: CHROMIUM, headless: true, args: ["--no-sandbox"] });
const context = await browser.newContext({ viewport: { width: 1280, height: 800 }, acceptDownloads: true });
const external = [];
const origin = new URL(base).origin;
await context.route("**/*", (route) => {
  const url = route.request().url();
  if (new URL(url).origin === origin) return route.continue();
  external.push(url);
  return route.abort("blockedbyclient");
});
// The page's CSP would stop an external load before the network (and the route above) sees
// it: count its violations as attempts too.
await context.addInitScript(() => {
  window.__blocked = [];
  document.addEventListener("securitypolicyviolation", (e) => window.__blocked.push(e.blockedURI));
});
const page = await context.newPage();
const pageErrors = [];
page.on("pageerror", (e) => pageErrors.push(String(e)));
// the page's own files (not the API, whose 4xx the page shows): none missing (a /favicon.ico too)
const missing = [];
page.on("response", (r) => {
  const u = new URL(r.url());
  if (!u.pathname.startsWith("/api/") && r.status() >= 400) missing.push(`${u.pathname} ${r.status()}`);
});
const shot = async (name, opts = {}) => {
  await page.screenshot({ path: path.join(ART, name), ...opts });
  log(`screenshot ${name}`);
};

// The WCAG contrast ratio of two computed colours "rgb(r, g, b)".
function contrast(a, b) {
  const lum = (c) => {
    const [r, g, bl] = c.match(/[\d.]+/g).slice(0, 3).map((v) => {
      const x = Number(v) / 255;
      return x <= 0.03928 ? x / 12.92 : ((x + 0.055) / 1.055) ** 2.4;
    });
    return 0.2126 * r + 0.7152 * g + 0.0722 * bl;
  };
  const [hi, lo] = [lum(a), lum(b)].sort((x, y) => y - x);
  return (hi + 0.05) / (lo + 0.05);
}

// Text boxes [{text, x0, x1, y0, y1}] that must not overlap (1 px of tolerance).
function assertNoOverlap(boxes, what) {
  for (let i = 0; i < boxes.length; i++) for (let j = i + 1; j < boxes.length; j++) {
    const a = boxes[i], b = boxes[j];
    const ox = Math.min(a.x1, b.x1) - Math.max(a.x0, b.x0), oy = Math.min(a.y1, b.y1) - Math.max(a.y0, b.y0);
    assert.ok(ox <= 1 || oy <= 1, `${what}: "${a.text}" and "${b.text}" overlap`);
  }
}

// No box of `a` overlaps a box of `b`.
function assertApart(a, b, what) {
  for (const p of a) for (const q of b) {
    const ox = Math.min(p.x1, q.x1) - Math.max(p.x0, q.x0), oy = Math.min(p.y1, q.y1) - Math.max(p.y0, q.y0);
    assert.ok(ox <= 1 || oy <= 1, `${what}: "${p.text}" and "${q.text}" overlap`);
  }
}

// The elements that reach past the viewport's right edge (what makes a page scroll sideways).
const tooWide = () => page.evaluate(() => [...document.querySelectorAll("body *")]
  .filter((e) => e.getBoundingClientRect().right > window.innerWidth + 1 && !e.closest(".table-scroll, .table-wrap"))
  .slice(0, 8).map((e) => `${e.tagName.toLowerCase()}#${e.id}.${e.getAttribute("class") ?? ""} (${Math.round(e.getBoundingClientRect().right)} px)`).join(", "));

async function fill(fields) {
  for (const [name, value] of Object.entries(fields)) await page.fill(`[name="${name}"]`, value);
}

let failed = false;
try {
  // ---- load ----
  await page.goto(base + "/");
  await page.waitForSelector("#legend li:nth-child(9)");
  assert.match(await page.textContent(".empty-note"), /No map yet/);
  await page.evaluate(() => { window.__sameDocument = true; });
  // every form control has a label
  const unlabelled = await page.$$eval("#request-form input, #request-form select",
    (els) => els.filter((e) => e.labels.length === 0).map((e) => e.name));
  assert.deepEqual(unlabelled, [], "form controls without a label");
  // buttons keep their contrast when hovered (WCAG AA: 4.5 for text), the primary ones too
  for (const sel of ['#request-form button[type="submit"]', '#calibration-form button[type="submit"]']) {
    await page.hover(sel);
    await sleep(50);
    const [fg, bg] = await page.$eval(sel, (b) => [getComputedStyle(b).color, getComputedStyle(b).backgroundColor]);
    const ratio = contrast(fg, bg);
    assert.ok(ratio >= 4.5, `${sel} hovered: ${fg} on ${bg} is ${ratio.toFixed(2)}:1`);
    if (sel.startsWith("#request-form")) await page.locator("#request-form .actions").screenshot({ path: path.join(ART, "button-hover.png") });
  }
  await page.mouse.move(0, 0);
  log("page loaded");

  // ---- a bad value shows the server's message next to the field ----
  await page.click("#more-settings > summary");  // More run settings
  await fill({ values: "0.5, 0.9", kmin: "1e3", kmax: "1e4", kcount: "3", mu: "0.5", eps: "0.7", ...TINY });
  await page.press('[name="values"]', "Enter");  // keyboard submit
  await page.waitForFunction(() => document.querySelector("#error-values").textContent !== "");
  const request = (over = {}) => ({
    mode: "volume", nu: [0.5, 0.6], kstar: { min: 1000, max: 10000, count: 3 }, mu: 0.5, eps: 0.7,
    particles: 100, max_strain: 4, growth_strain: 0.5, min_blocks: 4, law: "linear", ...over,
  });
  let direct = await apiPost("/api/v1/maps", request({ nu: [0.5, 0.9] }));
  assert.equal(direct.status, 400);
  assert.equal(direct.json.field, "nu[1]");
  assert.equal(await page.textContent("#error-values"), direct.json.detail);
  assert.equal(await page.getAttribute('[name="values"]', "aria-invalid"), "true");
  assert.equal(await page.evaluate(() => document.activeElement.name), "values");
  await shot("form-error-1280.png");

  await fill({ values: "0.5, 0.6", mu: "-1" });
  await page.click('#request-form button[type="submit"]');
  await page.waitForFunction(() => document.querySelector("#error-mu").textContent !== "");
  direct = await apiPost("/api/v1/maps", request({ mu: -1 }));
  assert.equal(direct.status, 400);
  assert.equal(direct.json.field, "mu");
  assert.equal(await page.textContent("#error-mu"), direct.json.detail);
  assert.equal(await page.textContent("#error-values"), "", "the fixed field's message is cleared");
  assert.equal((await apiGet("/api/v1/maps")).total, 0, "no map was created by the bad requests");
  log(`field errors shown: "${direct.json.detail}"`);

  // ---- a tiny map: markers appear, then change state and colour as runs finish ----
  await page.evaluate(() => {
    // what each marker looked like over time, sampled every 50 ms
    window.__seen = {};
    window.__sample = () => {
      for (const m of document.querySelectorAll("path.marker")) {
        const k = m.dataset.key, s = `${m.dataset.status}|${m.getAttribute("fill")}`;
        const list = (window.__seen[k] ??= []);
        if (list[list.length - 1] !== s) list.push(s);
      }
    };
    setInterval(window.__sample, 50);
  });
  await fill({ mu: "0.5" });
  await page.click('#request-form button[type="submit"]');
  await page.waitForFunction(() => document.querySelectorAll("path.marker").length === 6, null, { timeout: 15000 });
  log("6 markers on the map");
  await page.waitForFunction(() => {
    const s = [...document.querySelectorAll("path.marker")].map((m) => m.dataset.status);
    return s.includes("done") && s.some((x) => x !== "done");
  }, null, { timeout: 60000 });
  await shot("map-running-1280.png");
  await page.waitForFunction(() => [...document.querySelectorAll("path.marker")].every((m) => m.dataset.status === "done"),
    null, { timeout: 90000 });
  log("all markers done");
  const seen = await page.evaluate(() => {
    window.__sample();
    return window.__seen;
  });
  assert.equal(Object.keys(seen).length, 6);
  let sawRunning = 0;
  for (const [key, states] of Object.entries(seen)) {
    const [firstStatus, firstFill] = states[0].split("|");
    const [lastStatus, lastFill] = states[states.length - 1].split("|");
    assert.ok(firstStatus === "queued" || firstStatus === "running", `${key} first seen ${states[0]}`);
    assert.equal(lastStatus, "done", `${key}: ${states}`);
    assert.notEqual(firstFill, lastFill, `${key} changed colour: ${states}`);
    assert.ok(PALETTE.includes(lastFill.toLowerCase()) || lastFill === "#ffffff", `${key} ends in a regime colour: ${lastFill}`);
    sawRunning += states.some((s) => s.startsWith("running|"));
  }
  assert.ok(sawRunning >= 1, "some marker was seen running");
  assert.equal(await page.evaluate(() => window.__sameDocument), true, "the page updated without a reload");

  const map = await apiGet("/api/v1/maps/1");
  assert.equal(map.status, "done");
  for (const p of map.points) {
    const m = await page.$(`path.marker[data-key="m1-${p.row}-${p.col}"]`);
    assert.equal(await m.getAttribute("data-regime"), p.regime, `marker (${p.row}, ${p.col})`);
    const cls = await m.getAttribute("class");
    if (p.regime === "uncertain") {
      assert.match(cls, /state-uncertain/);
      assert.equal(await m.getAttribute("fill"), "#ffffff", "uncertain points are hollow");
    } else {
      assert.match(cls, /state-done/);
    }
  }
  const polylines = map.boundary_lines.reduce((n, b) => n + b.polylines.length, 0);
  assert.equal(await page.locator("#flowmap path.boundary").count(), polylines, "one line per boundary polyline");
  assert.equal(await page.textContent(".axis-title-x"), "solid fraction ν");
  assert.equal(await page.textContent(".axis-title-y"), "stiffness k* = k/(ρd³γ̇²)");
  const item = page.locator('#maps li[data-id="1"][data-status="done"]');
  await item.waitFor({ timeout: 5000 });
  // 6 grid runs, each at the default 2 replicas (independent packings)
  assert.equal(await item.locator("progress").evaluate((p) => [p.value, p.max].join("/")), "12/12");
  assert.equal(await page.locator("#rheology").isHidden(), true, "no rheology panel for a volume-mode map");
  await shot("map-done-1280.png");
  // regions are named in the plot, and no name covers another or a marker (bounding boxes)
  const boxesOf = (sel) => page.locator(sel).evaluateAll((es) => es.map((e) => {
    const r = e.getBoundingClientRect();
    return { text: e.textContent || e.dataset.key, x0: r.left, x1: r.right, y0: r.top, y1: r.bottom };
  }));
  const regionNames = await boxesOf("#flowmap text.region-label");
  const shownRegimes = new Set(map.points.filter((p) => p.regime && p.regime !== "uncertain").map((p) => p.regime));
  const named = await page.locator("#flowmap text.region-label").evaluateAll((ts) => ts.map((t) => t.dataset.regime));
  assert.ok(named.length >= 1, "at least one region named in the plot");
  for (const r of named) assert.ok(shownRegimes.has(r), `a named region is one of the map's regimes: ${r}`);
  // each boundary named by the regimes it parts (the legend's short names)
  const bLabels = await boxesOf("#flowmap text.boundary-label");
  assert.equal(bLabels.length, map.boundary_lines.reduce((n, b) => n + b.polylines.filter((pl) => pl.length > 1).length, 0));
  for (const b of bLabels) assert.match(b.text, /^(EQ|EI|IC|INC) \| (EQ|EI|IC|INC)$/);
  assertNoOverlap(regionNames.concat(bLabels), "region and boundary names");
  const [plotBox] = await boxesOf("#flowmap .plot-bg");
  for (const n of regionNames)
    assert.ok(n.x0 >= plotBox.x0 && n.x1 <= plotBox.x1 && n.y0 >= plotBox.y0 && n.y1 <= plotBox.y1, `"${n.text}" inside the plot`);
  assertApart(regionNames.concat(bLabels), (await boxesOf("#flowmap path.marker")).concat(await boxesOf("#flowmap circle.strain-limited")),
    "region names and markers");

  // ---- run quality: a point whose runs stopped at the strain limit (strain 4 is short of the
  // 3 % s.e. target at N = 100) is flagged on its marker, in its tooltip, detail and CSV ----
  const limitedPts = map.points.filter((p) => p.quality === "strain_limit");
  assert.ok(limitedPts.length >= 1, `map 1 has strain-limited points: ${map.points.map((p) => p.quality)}`);
  for (const p of map.points) {
    const used = p.evidence.runs.filter((r) => r.used);
    const limited = used.filter((r) => r.status === "strain_limit").length;
    assert.equal(p.evidence.strain_limited_runs, limited, `point ${p.id}: the count is its runs'`);
    assert.equal(p.quality, limited ? "strain_limit" : "converged");
    const key = `m1-${p.row}-${p.col}`;
    assert.equal(await page.getAttribute(`#flowmap path.marker[data-key="${key}"]`, "data-quality"), p.quality);
    assert.equal(await page.locator(`#flowmap circle.strain-limited[data-key="${key}"]`).count(), limited ? 1 : 0,
      `${key}: a ring when strain-limited`);
  }
  const lim = limitedPts[0], limKey = `m1-${lim.row}-${lim.col}`;
  await page.evaluate(() => window.scrollTo(0, 0));
  await page.hover(`#flowmap path.marker[data-key="${limKey}"]`);
  await page.waitForSelector("#tooltip:not([hidden])");
  assert.match(await page.textContent("#tooltip"),
    new RegExp(`strain-limited: ${lim.evidence.strain_limited_runs} of \\d+ runs stopped at the strain limit`));
  // the map with the tooltip up (a clip of the page: an element screenshot scrolls, which ends the hover)
  await page.screenshot({ path: path.join(ART, "quality-map.png"), clip: await page.locator(".plot-wrap").boundingBox() });
  await page.mouse.move(5, 5);
  assert.match(await page.textContent("#legend"), /strain-limited/);
  log(`strain-limited points flagged: ${limitedPts.map((p) => `(${p.row}, ${p.col}) ${p.evidence.strain_limited_runs}`).join(", ")}`);

  // ---- shaded regions: one cell per classified point, in its colour, under its marker; where
  // a boundary crosses a row, the cells of that row meet at the crossing ----
  const regionCells = () => page.locator("#flowmap rect.regime-region").evaluateAll((rs) => rs.map((r) => ({
    key: r.dataset.key, fill: r.getAttribute("fill"), x: +r.getAttribute("x"), y: +r.getAttribute("y"),
    w: +r.getAttribute("width"), h: +r.getAttribute("height"),
  })));
  const noOverlaps = (cells) => {
    for (let i = 0; i < cells.length; i++) for (let j = i + 1; j < cells.length; j++) {
      const a = cells[i], b = cells[j];
      const ox = Math.min(a.x + a.w, b.x + b.w) - Math.max(a.x, b.x), oy = Math.min(a.y + a.h, b.y + b.h) - Math.max(a.y, b.y);
      assert.ok(ox <= 0.5 || oy <= 0.5, `cells ${a.key} and ${b.key} do not overlap`);
    }
  };
  const cells = await regionCells();
  assert.equal(cells.length, map.points.filter((p) => p.status === "done").length, "one region cell per classified point");
  for (const c of cells) {
    const m = page.locator(`#flowmap path.marker[data-key="${c.key}"]`);
    const [mx, my] = (await m.getAttribute("transform")).match(/[-\d.]+/g).map(Number);
    assert.ok(mx > c.x && mx < c.x + c.w && my > c.y && my < c.y + c.h, `${c.key}: its marker inside its cell`);
    const mf = await m.getAttribute("fill");
    if (mf !== "#ffffff") assert.equal(c.fill, mf, `${c.key}: the cell in the marker's colour`);
  }
  noOverlaps(cells);

  // ---- the scaling plots: one curve per ν, a point per finished grid point, linked to the map ----
  await page.waitForSelector("#scaling:not([hidden])", { timeout: 5000 });
  const rowsOf = (get) => map.rows.map((v) => map.points.filter((p) => p.nu === v && p.status === "done" &&
    Number.isFinite(get(p.evidence ?? {})) && get(p.evidence ?? {}) > 0).length);
  for (const [id, get] of [["scaling-elastic-yy", (e) => e.stress_elastic_scaled?.yy],
    ["scaling-elastic-xy", (e) => e.stress_elastic_scaled?.xy],
    ["scaling-inertial-yy", (e) => e.stress_inertial_scaled?.yy],
    ["scaling-contact-time", (e) => e.contact_time_ratio], ["scaling-coordination", (e) => e.coordination]]) {
    const curves = await page.locator(`#${id} g.scaling-row`).evaluateAll((gs) => gs.map((g) => ({
      row: Number(g.dataset.row), points: Number(g.querySelector("path").dataset.points),
      label: g.querySelector("text").textContent,
    })));
    assert.equal(curves.length, map.rows.length, `${id}: one curve per ν`);
    assert.deepEqual(curves.map((c) => c.row), map.rows, `${id}: the curves are the map's rows`);
    assert.deepEqual(curves.map((c) => c.points), rowsOf(get), `${id}: points per curve`);
    assert.match(curves[0].label, /^ν = /);
    assert.equal(await page.locator(`#${id} path.scaling-marker`).count(), rowsOf(get).reduce((a, b) => a + b, 0));
  }
  // ±1 s.e. error bars where the evidence has an s.e.
  assert.equal(await page.locator("#scaling-elastic-yy path.scaling-errorbar").count(),
    map.points.filter((p) => p.status === "done" && p.evidence.stress_elastic_scaled?.yy_se > 0).length, "an error bar per point");
  assert.deepEqual(await page.locator("#scaling-elastic-yy g.scaling-guide").evaluateAll((gs) => gs.map((g) => g.dataset.slope)),
    ["0", "-0.5", "-1"], "elastic scaling guides: slopes 0, −½, −1");
  assert.deepEqual(await page.locator("#scaling-inertial-yy g.scaling-guide").evaluateAll((gs) => gs.map((g) => g.dataset.slope)),
    ["1", "0.5", "0"], "inertial scaling guides: slopes 1, ½, 0");
  // each scaling marker in the colour of its map marker (its regime)
  for (const [key, fill] of await page.locator("#scaling-elastic-yy path.scaling-marker").evaluateAll((ms) =>
    ms.map((m) => [m.dataset.key, m.getAttribute("fill")]))) {
    assert.equal(fill, await page.getAttribute(`#flowmap path.marker[data-key="${key}"]`, "fill"), `colour of ${key}`);
  }
  // hovering a scaling point marks the map's marker, and the other way round
  const someKey = await page.getAttribute("#scaling-elastic-yy path.scaling-marker", "data-key");
  await page.hover(`#scaling-elastic-yy path.scaling-marker[data-key="${someKey}"]`);
  await page.waitForSelector(`#flowmap path.marker.linked[data-key="${someKey}"]`, { timeout: 3000 });
  const otherKey = (await page.locator("#flowmap path.marker").evaluateAll((ms) => ms.map((m) => m.dataset.key)))
    .find((k) => k !== someKey);
  await page.hover(`#flowmap path.marker[data-key="${otherKey}"]`);
  await page.waitForFunction((k) => document.querySelectorAll(`#scaling path.scaling-marker.linked[data-key="${k}"]`).length >= 5,
    otherKey, { timeout: 3000 });
  assert.equal(await page.locator(`#flowmap path.marker.linked[data-key="${someKey}"]`).count(), 0, "the old link is cleared");
  // the guide labels do not overlap one another (their bounding boxes)
  for (const id of ["scaling-elastic-yy", "scaling-elastic-xy", "scaling-inertial-yy", "scaling-inertial-xy"]) {
    const boxes = await page.locator(`#${id} g.scaling-guide text, #${id} text.scaling-row-label`).evaluateAll((ts) => ts.map((t) => {
      const r = t.getBoundingClientRect();
      return { text: t.textContent, x0: r.left, x1: r.right, y0: r.top, y1: r.bottom };
    }));
    assertNoOverlap(boxes, id);
  }
  await page.mouse.move(0, 0);
  await page.locator("#scaling").screenshot({ path: path.join(ART, "scaling.png") });
  log("scaling plots checked; screenshot scaling.png");
  log(`map done: ${map.points.map((p) => p.regime).join(", ")}; ${polylines} boundary line(s)`);

  // ---- hover and detail ----
  const target = map.points.find((p) => p.row === 0 && p.col === 1);  // three-point slope
  const marker = `path.marker[data-key="m1-0-1"]`;
  await page.hover(marker);
  await page.waitForSelector("#tooltip:not([hidden])");
  assert.match(await page.textContent("#tooltip"), /confidence .*slope .*t_c\/T_bc .*Z /);
  await page.mouse.move(5, 5);

  await page.focus(marker);  // keyboard: a focused marker opens with Enter
  await page.keyboard.press("Enter");
  await page.waitForSelector("#detail .ts-plot path.ts-yy", { timeout: 15000 });
  const point = await apiGet(`/api/v1/points/${target.id}`);
  assert.match(await page.textContent("#detail-title"), new RegExp(`^Point ${target.id}:`));
  const dd = (f) => page.textContent(`#detail dd[data-field="${f}"]`);
  assert.equal(await dd("confidence"), num3(point.confidence));
  assert.equal(await dd("slope"), `${num3(point.evidence.slope)} ± ${Number(point.evidence.slope_se.toPrecision(2)).toString()}`);
  assert.equal(await dd("contact_time_ratio"), num3(point.evidence.contact_time_ratio));
  assert.equal(await dd("coordination"), num3(point.evidence.coordination));
  assert.match(await dd("stress_elastic_scaled"), /\d.*, .*\d/);
  assert.match(await dd("stress_inertial_scaled"), /\d.*, .*\d/);
  assert.equal(await page.locator("#detail table.runs tbody tr").count(), point.runs.length);
  for (const u of point.evidence.runs) {
    const tr = page.locator(`#detail tr[data-key="${u.key}"]`).first();
    assert.equal(await tr.getAttribute("data-quality"), u.status, `run ${u.key}: its summary's status`);
    assert.match(await tr.locator('td[data-field="status"]').textContent(), new RegExp(`^${u.status.replace("_", " ")}`));
    assert.equal(await tr.locator('td[data-field="strain"]').textContent(), `${num3(u.strain)} of ${num3(u.max_strain)}`);
    assert.match(await tr.locator('td[data-field="relative_se"]').textContent(), /^[\d.]+ \(0\.03\)$/);
    assert.match(await tr.locator('td[data-field="seed"]').textContent(), /^\d+$/);
  }
  if (point.quality === "strain_limit")
    assert.match(await page.textContent('#detail [data-field="quality"]'), /^strain-limited: /);
  const centre = point.runs.find((r) => r.role === "center");
  const row = page.locator(`#detail tr[data-key="${centre.key}"]`);
  assert.equal(await row.locator("a.run-summary").getAttribute("href"), `/api/v1/runs/${centre.key}`);
  const h5href = await row.locator("a.run-h5").getAttribute("href");
  const h5 = Buffer.from(await (await fetch(base + h5href)).arrayBuffer());
  assert.equal(h5.subarray(0, 4).toString("latin1"), "\x89HDF", "the HDF5 link serves the run file");
  const run = await apiGet(`/api/v1/runs/${centre.key}`);
  const win = page.locator("#detail rect.steady-window").first();
  assert.equal(Number(await win.getAttribute("data-start")), run.summary.transient_strain);
  assert.equal(Number(await win.getAttribute("data-end")), run.summary.strain);
  assert.ok(Number(await win.getAttribute("width")) > 0, "the steady window is drawn");
  assert.ok(Number(await page.getAttribute("#detail path.ts-yy", "data-points")) > 100, "the stress series has its rows");
  await page.locator("#detail").scrollIntoViewIfNeeded();
  await page.locator("#detail").screenshot({ path: path.join(ART, "quality-detail.png") });
  await shot("detail-1280.png", { fullPage: true });
  log(`detail of point ${target.id}: ${await dd("slope")}`);

  // ---- downloads ----
  const download = async (selector) => {
    const [d] = await Promise.all([page.waitForEvent("download"), page.click(selector)]);
    const file = path.join(ART, d.suggestedFilename());
    await d.saveAs(file);
    return file;
  };
  const csv = fs.readFileSync(await download("#dl-csv"), "utf8").trim().split("\n");
  assert.equal(csv[0], CSV_HEADER);
  assert.equal(csv.length, 7);
  const cols = CSV_HEADER.split(",");
  for (const line of csv.slice(1)) {
    const f = Object.fromEntries(line.split(",").map((v, i) => [cols[i], v]));
    assert.equal(f.status, "done");
    assert.equal(f.regime, await page.getAttribute(`path.marker[data-key="m1-${f.row}-${f.col}"]`, "data-regime"));
    const p = map.points.find((q) => q.row === Number(f.row) && q.col === Number(f.col));
    assert.equal(f.quality, p.quality);
    assert.equal(Number(f.strain_limited_runs), p.evidence.strain_limited_runs);
    // to the CSV's 12 significant digits
    const same12 = (a, b, what) => assert.ok(Math.abs(Number(a) - b) <= 1e-11 * Math.abs(b), `${what}: ${a} against ${b}`);
    same12(f.coordination, p.evidence.coordination, "Z");
    same12(f.inertial_number, p.evidence.inertial_number, "I");
    same12(f.stress_elastic_scaled_yy, p.evidence.stress_elastic_scaled.yy, "τ_yy d/k");
    assert.deepEqual([f.particles, f.max_strain, f.mu, f.eps, f.law, f.replicas, f.refine_levels],
      ["100", "4", "0.5", "0.7", "linear", "2", "0"], "the run settings on each line");
  }
  const svg = fs.readFileSync(await download("#dl-svg"), "utf8");
  assert.match(svg, /^<svg[^>]*xmlns="http:\/\/www.w3.org\/2000\/svg"/);
  assert.equal((svg.match(/class="marker /g) ?? []).length, 6);
  assert.match(svg, /class="legend"/);
  // the exported legend explains what the picture shows: a finished map has nothing queued or running
  const legendText = [...svg.matchAll(/class="legend-text"[^>]*>([^<]*)</g)].map((m) => m[1]);
  for (const word of ["queued", "running", "failed"]) assert.ok(!legendText.includes(word), `legend lists ${word}: ${legendText}`);
  assert.ok(legendText.some((t) => t.startsWith("regime boundary")) === /class="boundary"/.test(svg), `legend: ${legendText}`);
  // a caption a journal figure needs: the run settings, the rule, the engine's version
  const health = await apiGet("/api/v1/health");
  const caption = [...svg.matchAll(/<tspan[^>]*>([^<]*)<\/tspan>/g)].map((m) => m[1]).join(" ");
  for (const part of ["linear contacts, μ = 0.5, ε = 0.7", "N = 100 particles, max strain 4", "2 replicas (seeds) per run",
    "refinement 0 levels", `regimemap engine ${health.engine_version}.`])
    assert.ok(caption.includes(part), `the caption says "${part}": ${caption}`);
  // the map as JSON: the API's own view
  const json = JSON.parse(fs.readFileSync(await download("#dl-json"), "utf8"));
  assert.equal(json.id, 1);
  assert.deepEqual(json.points.map((p) => p.regime), map.points.map((p) => p.regime));
  assert.equal(json.settings.particles, 100);
  const png = fs.readFileSync(await download("#dl-png"));
  assert.equal(png.subarray(0, 8).toString("latin1"), "\x89PNG\r\n\x1a\n");
  assert.ok(png.length > 10000, `PNG of ${png.length} bytes`);
  // PDF: the figure alone goes to the print dialog (its "Save as PDF"); printed here as Chromium would
  await page.evaluate(() => { window.__print = window.print; window.print = () => { window.__printed = true; }; });
  await page.click("#dl-pdf");
  assert.equal(await page.evaluate(() => window.__printed), true, "the print dialog was asked for");
  assert.match(await page.textContent("#print-figure"), /regimemap engine /, "the printed figure has its caption");
  await page.emulateMedia({ media: "print" });
  assert.equal(await page.locator("#flowmap").isVisible(), false, "only the figure prints");
  const pdf = await page.pdf({ landscape: true, format: "A4", printBackground: true });
  fs.writeFileSync(path.join(ART, "regimemap-map-1.pdf"), pdf);
  assert.equal(pdf.subarray(0, 5).toString("latin1"), "%PDF-");
  await page.emulateMedia({ media: "screen" });
  await page.evaluate(() => { window.dispatchEvent(new Event("afterprint")); window.print = window.__print; });
  assert.equal(await page.locator("#print-figure").isHidden(), true);
  log(`downloads: CSV ${csv.length - 1} rows, SVG ${svg.length} B, PNG ${png.length} B, PDF ${pdf.length} B`);

  // ---- the form takes the settings of the map on display ----
  await fill({ values: "0.1", particles: "999" });
  await page.click("#fill-from-map");
  assert.equal(await page.inputValue('[name="values"]'), "0.5, 0.6");
  assert.equal(await page.inputValue('[name="particles"]'), "100");
  assert.equal(await page.inputValue('[name="max_strain"]'), "4");
  assert.equal(await page.inputValue('[name="replicas"]'), "2");
  assert.match(await page.textContent("#form-status"), /map 1's settings/);

  // ---- a point through the form; it shares two runs with the map ----
  await page.check('[name="kind"][value="point"]');
  await fill({ value: "0.5", kstar: "1e4" });
  await page.click('#request-form button[type="submit"]');
  await page.waitForSelector("#points li");
  const pid = Number(await page.getAttribute("#points li", "data-id"));
  await page.waitForSelector(`path.marker.single[data-key="p${pid}"]`);
  await page.waitForFunction((k) => document.querySelector(`path.marker[data-key="${k}"]`)?.dataset.status === "done",
    `p${pid}`, { timeout: 60000 });
  assert.equal(await page.getAttribute(`#points li[data-id="${pid}"]`, "data-status"), "done");
  log(`point ${pid} done`);

  // ---- a map cancelled from its list entry ----
  await page.check('[name="kind"][value="map"]');
  await fill({ values: "0.58", kmin: "1e5", kmax: "1e6", kcount: "4", max_strain: "20" });
  await page.click('#request-form button[type="submit"]');
  await page.waitForSelector('#maps li[data-id="2"] .cancel');
  await page.click('#maps li[data-id="2"] .cancel');
  await page.waitForSelector('#maps li[data-id="2"][data-status="cancelled"]', { timeout: 15000 });
  assert.equal(await page.locator('#maps li[data-id="2"] .cancel').count(), 0);
  assert.equal((await apiGet("/api/v1/maps/2")).status, "cancelled");
  log("map 2 cancelled");

  // ---- a refined map: map 1's grid again, asking for one level of refinement from the form.
  // The grid's runs are cached; the map adds the midpoint of every pair of neighbours that
  // disagree (or where one is uncertain), and each boundary crossing carries its bracket ----
  await fill({ values: "0.5, 0.6", kmin: "1e3", kmax: "1e4", kcount: "3", max_strain: "4" });
  await page.selectOption('[name="refine"]', "1");
  await page.click('#request-form button[type="submit"]');
  await page.waitForSelector('#maps li[data-id="3"]', { timeout: 10000 });
  let refined;
  for (const until = Date.now() + 120000; ; await sleep(1000)) {
    refined = await apiGet("/api/v1/maps/3");
    if (["done", "failed", "cancelled"].includes(refined.status)) break;
    assert.ok(Date.now() < until, `refined map 3 still ${refined.status}`);
  }
  assert.equal(refined.status, "done");
  assert.deepEqual(refined.refine, { levels: 1, along: "both" });
  assert.deepEqual(refined.request.refine, { levels: 1, along: "both" });
  const best = (p) => (p.regime === "uncertain" ? p.candidates?.[0] : p.regime);
  const disagree = (a, b) => a.status === "done" && b.status === "done" && best(a) && best(b) &&
    (best(a) !== best(b) || a.regime === "uncertain" || b.regime === "uncertain");
  const at = (r, c) => refined.points.find((p) => p.row === r && p.col === c);
  const near = (a, b) => Math.abs(a - b) <= 1e-9 * Math.abs(b);
  // the midpoints expected: every disagreeing pair of grid neighbours, along k* and along ν
  const expected = [];
  for (let r = 0; r < refined.rows.length; r++) for (let c = 0; c < refined.kstar.length; c++) {
    if (c + 1 < refined.kstar.length && disagree(at(r, c), at(r, c + 1)))
      expected.push({ along: "kstar", nu: refined.rows[r], kstar: Math.sqrt(refined.kstar[c] * refined.kstar[c + 1]) });
    if (r + 1 < refined.rows.length && disagree(at(r, c), at(r + 1, c)))
      expected.push({ along: "axis", nu: (refined.rows[r] + refined.rows[r + 1]) / 2, kstar: refined.kstar[c] });
  }
  assert.ok(expected.length >= 1, `the tiny map has neighbours that disagree: ${refined.points.map(best)}`);
  assert.equal(refined.refined.length, expected.length,
    `one midpoint per disagreeing pair: ${JSON.stringify(refined.refined.map((p) => [p.along, p.nu, p.kstar]))}`);
  for (const e of expected) {
    const p = refined.refined.find((q) => q.along === e.along && near(q.nu, e.nu) && near(q.kstar, e.kstar));
    assert.ok(p, `a midpoint at ${JSON.stringify(e)}`);
    assert.equal(p.level, 1);
    assert.equal(p.status, "done");
  }
  // brackets: every crossing has one; along k* a refined edge's is half the grid step (0.25 decade)
  const brs = refined.boundary_lines.flatMap((b) => b.brackets.flat().filter((x) => x));
  assert.ok(brs.length >= 1, "the refined map's boundaries carry brackets");
  for (const b of brs) {
    if (b.along !== "kstar") continue;
    const split = refined.refined.some((q) => q.along === "kstar" && near(q.nu, b.lo[0]) &&
      q.kstar > Math.min(b.lo[1], b.hi[1]) / 1.0001 && q.kstar < Math.max(b.lo[1], b.hi[1]) * 1.0001);
    const onRefinedEdge = expected.some((e) => e.along === "kstar" && near(e.nu, b.lo[0]) &&
      e.kstar > Math.min(b.lo[1], b.hi[1]) / 3.2 && e.kstar < Math.max(b.lo[1], b.hi[1]) * 3.2);
    if (onRefinedEdge || split) assert.ok(Math.abs(b.decades - 0.25) < 1e-9, `bracket ${JSON.stringify(b)}: 0.25 decade`);
  }
  await page.click('#maps li[data-id="3"] .open');
  await page.waitForFunction((n) => document.querySelectorAll('#flowmap path.marker[data-key^="m3-"]').length === n,
    6 + expected.length, { timeout: 10000 });
  assert.equal(await page.locator("#flowmap path.marker.refined").count(), expected.length, "refined points drawn as markers");
  for (const p of refined.refined)
    assert.equal(await page.getAttribute(`#flowmap path.marker[data-key="m3-r${p.id}"]`, "data-regime"), p.regime ?? "");
  assert.equal(await page.locator("#flowmap g.boundary-bracket").count(), brs.length, "one drawn bracket per crossing");
  for (const t of await page.locator("#flowmap g.boundary-bracket title").allTextContents())
    assert.match(t, /^boundary .*: located between /, `bracket title ${t}`);
  assert.match(await page.textContent("#map-status"), new RegExp(`${expected.length} added by refinement, up to 1 level`));
  // the regions: a cell per classified point, refined ones included, none overlapping
  const rcells = await regionCells();
  assert.equal(rcells.length, refined.points.concat(refined.refined).filter((p) => p.status === "done").length,
    "one region cell per classified grid or refined point");
  noOverlaps(rcells);
  await page.locator("#flowmap").screenshot({ path: path.join(ART, "map-refined.png") });
  log(`refined map 3: ${expected.length} midpoint(s) ${expected.map((e) => e.along).join(", ")}; ` +
    `${brs.length} bracket(s) ${brs.map((b) => (b.along === "kstar" ? `${num3(b.decades)} dec` : `ν ${b.lo[0]}–${b.hi[0]}`)).join(", ")}; screenshot map-refined.png`);
  await page.selectOption('[name="refine"]', "0");

  // ---- a rheology sweep: μ(I) and φ(I) of a stress-mode map, drawn as its runs finish ----
  assert.equal(await page.locator("#rheology").isHidden(), true, "map 2 (volume mode) has no rheology panel");
  const sweep = await apiPost("/api/v1/rheology", {
    tstar: 1e-3, inertial: { min: 0.05, max: 0.3, count: 4 }, mu: 0.5, eps: 0.7, particles: 100,
    max_strain: 4, growth_strain: 0.5, min_blocks: 4, replicas: 2,
  });
  assert.equal(sweep.status, 202, JSON.stringify(sweep.json));
  const rid = sweep.json.id;
  assert.equal(sweep.json.map, `/api/v1/maps/${rid}`);
  await page.waitForSelector(`#maps li[data-id="${rid}"] .open`, { timeout: 10000 });
  await page.click(`#maps li[data-id="${rid}"] .open`);
  await page.waitForSelector("#rheology:not([hidden])", { timeout: 10000 });
  // what the panel showed while the map ran: status, points, hollow (pending) points
  await page.evaluate(() => {
    window.__rheo = [];
    window.__rheoTimer = setInterval(() => {
      const s = `${document.querySelector("#rheology").dataset.status}|` +
        `${document.querySelectorAll("#rheology-mu circle.rheology-point").length}`;
      if (window.__rheo[window.__rheo.length - 1] !== s) window.__rheo.push(s);
    }, 100);
  });
  let view;
  for (const until = Date.now() + 150000; ; await sleep(1000)) {
    view = await apiGet(`/api/v1/maps/${rid}/rheology`);
    if (["done", "failed", "cancelled"].includes(view.status)) break;
    assert.ok(Date.now() < until, `rheology map ${rid} still ${view.status}`);
  }
  assert.equal(view.status, "done");
  fs.writeFileSync(path.join(ART, "rheology.json"), JSON.stringify(view, null, 1));
  assert.deepEqual(await apiGet(`/api/v1/rheology/${rid}`), view, "both addresses give the same view");
  assert.equal(view.kind, "rheology");
  assert.equal(view.rows.length, 1);
  const rep = view.report;
  const withData = rep.levels.filter((l) => l.runs > 0);
  assert.equal(rep.levels.length, 4);
  assert.equal(withData.length, 4, `levels with runs: ${rep.levels.map((l) => l.runs)}`);
  await page.waitForSelector('#rheology[data-status="done"]', { timeout: 10000 });
  const seenRheo = await page.evaluate(() => {
    clearInterval(window.__rheoTimer);
    return window.__rheo;
  });
  for (const plot of ["mu", "phi"]) {
    const circles = page.locator(`#rheology-${plot} circle.rheology-point`);
    assert.equal(await circles.count(), withData.length, `${plot}: one point per level with runs`);
    const kstars = (await circles.evaluateAll((cs) => cs.map((c) => Number(c.dataset.kstar)))).sort((a, b) => a - b);
    assert.deepEqual(kstars, withData.map((l) => l.kstar).sort((a, b) => a - b), `${plot}: the levels' k*`);
    // a log I axis with its powers of ten written 10ⁿ (0.05–0.3 shows 10⁻¹)
    const ticks = await page.locator(`#rheology-${plot} .axis-x .tick text`).allTextContents();
    assert.ok(ticks.includes("10⁻¹"), `${plot} x ticks: ${ticks.join(" ")}`);
  }
  // the points sit in the order of their values: larger μ higher up (smaller cy)
  const cys = await page.locator("#rheology-mu circle.rheology-point").evaluateAll((cs) =>
    cs.map((c) => [Number(c.dataset.kstar), Number(c.getAttribute("cy"))]));
  const byK = new Map(cys);
  for (const a of withData) for (const b of withData) {
    if (a.mu > b.mu + 1e-12) assert.ok(byK.get(a.kstar) < byK.get(b.kstar), `μ ${a.mu} drawn above μ ${b.mu}`);
  }
  // the fit drawn is the one the page says: Jop et al. / β free when ok, else the linear law
  const expectLaw = (main, linear) => (rep.fits[main].ok ? main : rep.fits[linear].ok ? linear : null);
  for (const [plot, main, linear] of [["mu", "mu", "mu_linear"], ["phi", "phi", "phi_linear"]]) {
    const law = expectLaw(main, linear);
    const fits = page.locator(`#rheology-${plot} path.rheology-fit`);
    const caption = await page.textContent(`#rheology-${plot}-caption`);
    if (plot === "phi") assert.ok(law, `a φ(I) fit: ${rep.fits.phi.why_not}; ${rep.fits.phi_linear.why_not}`);
    if (!law) {
      assert.equal(await fits.count(), 0);
      assert.ok(caption.includes(rep.fits[main].why_not), `${plot} caption says why: ${caption}`);
      continue;
    }
    assert.equal(await fits.count(), 1, `${plot}: one fitted curve`);
    assert.equal(await fits.getAttribute("data-law"), law);
    assert.match(await fits.getAttribute("d"), /^M[\d.-]+,[\d.-]+L/, `${plot}: the curve has a path`);
    // the law's ±1 s.e. band, from the report's 33 band points
    const band = page.locator(`#rheology-${plot} path.rheology-band`);
    assert.equal(await band.count(), 1, `${plot}: one band`);
    assert.equal(await band.getAttribute("data-law"), law);
    assert.equal(Number(await band.getAttribute("data-points")), rep.fits[law].band.length);
    assert.equal(rep.fits[law].band.length, 33);
    for (const [I, v, se] of rep.fits[law].band) assert.ok(se > 0 && Number.isFinite(v) && I > 0, `band point ${I} ${v} ${se}`);
    assert.match(caption, /χ²\/dof = /, `${plot} caption: ${caption}`);
    if (law === linear) assert.ok(caption.includes(rep.fits[main].why_not), `${plot} caption says why not ${main}: ${caption}`);
  }
  // the stress-mode map itself: dashed lines of constant I = (t* k*)^(-1/2), labelled, and each
  // level's marker on the line of its own I where there is one (I = 0.05 here)
  const iLines = await page.locator("#flowmap g.constant-inertial").evaluateAll((gs) => gs.map((g) => ({
    I: Number(g.dataset.inertial), d: g.querySelector("path").getAttribute("d"),
    label: g.querySelector("text").textContent,
  })));
  assert.ok(iLines.length >= 2, `constant-I lines: ${JSON.stringify(iLines)}`);
  for (const l of iLines) assert.match(l.label, /^I = [\d.]+$/, `label ${l.label}`);
  const on05 = iLines.find((l) => Math.abs(l.I - 0.05) < 1e-12);
  assert.ok(on05, `a line at I = 0.05: ${iLines.map((l) => l.I)}`);
  const [x1, y1, x2, y2] = on05.d.match(/[-\d.]+/g).map(Number);
  const centres = await page.locator(`#flowmap path.marker[data-key^="m${rid}-"]`).evaluateAll((ms) =>
    ms.map((m) => m.getAttribute("transform").match(/[-\d.]+/g).map(Number)));
  assert.equal(centres.length, 4, "one marker per level");
  const dist = ([px, py]) => Math.abs((y2 - y1) * px - (x2 - x1) * py + x2 * y1 - y2 * x1) / Math.hypot(x2 - x1, y2 - y1);
  const ds = centres.map(dist).sort((a, b) => a - b);
  assert.ok(ds[0] < 1.5, `the I = 0.05 marker lies on its line: distances ${ds.map((d) => d.toFixed(1))}`);
  assert.ok(ds[1] > 5, `the other levels do not: ${ds.map((d) => d.toFixed(1))}`);
  await page.locator("#flowmap").screenshot({ path: path.join(ART, "stress-map.png") });
  // its evidence plots: ν and τ_xy/τ_yy against k* (Campbell 2005), not the imposed τ_yy d/k
  assert.equal(await page.locator("#scaling-elastic-yy").count(), 0, "no τ_yy d/k plot for a stress-mode map");
  const rmap = await apiGet(`/api/v1/maps/${rid}`);
  for (const [id, get] of [["scaling-nu", (e) => e.nu], ["scaling-stress-ratio", (e) => e.stress_ratio]]) {
    const curves = await page.locator(`#${id} g.scaling-row`).evaluateAll((gs) => gs.map((g) => Number(g.querySelector("path").dataset.points)));
    assert.deepEqual(curves, rmap.rows.map((v) => rmap.points.filter((p) => p.tstar === v && p.status === "done" &&
      Number.isFinite(get(p.evidence))).length), `${id}: a point per finished level`);
    assert.ok(curves[0] >= 2, `${id}: a curve`);
  }
  assert.equal(await page.textContent("#scaling-nu .axis-title-y"), "solid fraction ν");
  assert.equal(await page.textContent("#scaling-stress-ratio .axis-title-y"), "τ_xy/τ_yy");
  await page.locator("#scaling").screenshot({ path: path.join(ART, "stress-scaling.png") });
  await page.locator("#rheology").scrollIntoViewIfNeeded();
  await page.locator("#rheology").screenshot({ path: path.join(ART, "rheology.png") });
  log(`screenshot rheology.png`);
  log(`rheology map ${rid}: I ${withData.map((l) => num3(l.inertial_number)).join(", ")}; ` +
    `μ ${withData.map((l) => num3(l.mu)).join(", ")}; φ ${withData.map((l) => num3(l.nu)).join(", ")}; ` +
    `fits μ ${expectLaw("mu", "mu_linear")}, φ ${expectLaw("phi", "phi_linear")}; panel went ${seenRheo.join(" → ")}`);

  // ---- a calibration from the page: a bad CSV names its field and line, a good one reports ----
  const calHead = "material.name,soft\nmaterial.diameter_m,0.001\nmaterial.density_kg_m3,1000\n" +
    "material.exponent,1\nmaterial.k_n,1\nmaterial.mu,0.5\nmaterial.eps,0.7\n" +
    "mode,nu,shear_rate_s,tau_yy_pa,tau_yy_u_pa,tau_xy_pa,tau_xy_u_pa\n";
  const badCsv = path.join(dir, "bad.csv"), goodCsv = path.join(dir, "good.csv");
  fs.writeFileSync(badCsv, calHead + "volume,0.59,10,0.2,0.01,0.07,0.004\nvolume,0.9,10,0.2,0.01,0.07,0.004\n");
  fs.writeFileSync(goodCsv, calHead + "volume,0.59,10,0.2,0.01,0.07,0.004\nvolume,0.62,10,1.0,0.05,0.35,0.02\n" +
    "volume,0.62,20,1.0,0.05,0.35,0.02\n");
  await page.locator("#calibration").scrollIntoViewIfNeeded();
  await page.click('#calibration-form button[type="submit"]');
  assert.match(await page.textContent("#cal-error"), /^data_csv: choose a CSV file/, "no file: says so");
  await page.setInputFiles("#cal-file", badCsv);
  await page.click('#calibration-form button[type="submit"]');
  await page.waitForFunction(() => document.querySelector("#cal-error").dataset.field === "data_csv.nu", null, { timeout: 5000 });
  const calErr = await page.textContent("#cal-error");
  assert.match(calErr, /^data_csv\.nu: /, `the field: ${calErr}`);
  assert.match(calErr, /line 10/, `the line: ${calErr}`);
  await page.locator("#calibration").screenshot({ path: path.join(ART, "calibration-error.png") });
  await page.setInputFiles("#cal-file", goodCsv);
  for (const c of await page.locator('#cal-candidates input[name="candidate"]').all())
    await c.setChecked((await c.getAttribute("value")) === "cohesion");
  await page.fill("#cal-particles", "100");
  await page.fill("#cal-max-strain", "4");
  // before the click: the runs and the time it will take, from the server's estimate
  await page.locator("#cal-max-strain").dispatchEvent("change");
  await page.waitForFunction(() => document.querySelector("#cal-estimate").dataset.runs, null, { timeout: 10000 });
  const estText = await page.textContent("#cal-estimate");
  assert.match(estText, /^This starts about \d+ runs \(budget \d+; all candidates need about \d+, the least is \d+\): about [\d.]+ CPU-hours, about .* min on \d+ workers?; at most [\d.]+ CPU-hours where rows are raised to \d+ particles\.$/, estText);
  // a bad budget is named with its range before anything starts
  await page.fill("#cal-run-budget", "abc");
  await page.locator("#cal-run-budget").dispatchEvent("change");
  await page.waitForFunction(() => /^run_budget: /.test(document.querySelector("#cal-estimate").textContent), null, { timeout: 10000 });
  assert.match(await page.textContent("#cal-estimate"), /^run_budget: run_budget must be an integer in \[1, 100000\], got "abc"$/);
  await page.fill("#cal-run-budget", "");  // typing is enough: the estimate follows the input
  await page.waitForFunction(() => /^This starts/.test(document.querySelector("#cal-estimate").textContent), null, { timeout: 10000 });
  await page.click('#calibration-form button[type="submit"]');
  await page.waitForSelector("#calibrations li[data-status]", { timeout: 5000 });
  assert.equal(await page.locator("#cal-error").isHidden(), true, "the good CSV is accepted");
  const calId = await page.getAttribute("#calibrations li", "data-id");
  await page.waitForSelector(`#cal-report[data-id="${calId}"]:not([hidden])`, { timeout: 240000 });
  const cal = await apiGet(`/api/v1/calibrations/${calId}`);
  assert.equal(cal.status, "done");
  assert.equal(cal.request?.particles ?? 100, 100);
  const rowsN = cal.report.rows.length;
  const withAfter = cal.report.rows.filter((r) => Number.isFinite(r.simulated_after)).length;
  assert.equal(await page.locator("#cal-measured g.cal-point").count(), rowsN + withAfter, "measured vs simulated: before and after per row");
  assert.equal(await page.locator('#cal-measured g.cal-point[data-stage="before"]').count(), rowsN);
  assert.ok(await page.locator("#cal-residual g.cal-residual").count() > 0, "residual points");
  assert.ok(await page.getAttribute("#cal-residual", "data-covariate"), "the residual plot names its covariate");
  // log axes written 10ⁿ or as decimals, never the report's old 3.16 / 2.2e+03
  for (const t of await page.locator("#cal-measured .axis-x .tick text").allTextContents())
    assert.ok(!/e[+-]/.test(t), `tick ${t}`);
  assert.equal(await page.locator("#cal-report table.cal-candidates tbody tr").count(), cal.report.candidates.length);
  // each candidate's reason, as the report gives it
  for (const c of cal.report.candidates) {
    const why = await page.textContent(`#cal-report tr[data-candidate="${c.name}"] td.cal-decided-by`);
    assert.ok(c.decided_by, `report.json gives ${c.name} a reason`);
    assert.equal(why, prettyText(c.decided_by), `${c.name}: its reason`);
  }
  assert.ok(!(await page.textContent("#cal-report")).includes("(fixed)"), "no parameter is called fixed");
  assert.match(await page.textContent("#cal-report .cal-budget"), new RegExp(`^Runs: ${cal.report.budget.total} of a budget of ${cal.report.run_budget} `));
  const dl = await apiGet(await page.getAttribute("#cal-report a.cal-json", "href"));
  assert.deepEqual(dl, cal.report, "report.json download is the report");
  assert.match(await page.getAttribute("#cal-report a.cal-md", "href"), /report\.md$/);
  await page.locator("#calibration").screenshot({ path: path.join(ART, "calibration.png") });
  log(`calibration ${calId} done: ${rowsN} rows, effect ${cal.report.effect ?? "none"}; screenshot calibration.png`);

  // ---- Cancel ends a calibration's process and its runs ----
  await page.fill("#cal-max-strain", "40");  // runs that last long enough to be cancelled
  await page.click('#calibration-form button[type="submit"]');
  await page.waitForFunction((prev) => document.querySelector("#calibrations li")?.dataset.id !== prev, calId, { timeout: 5000 });
  const cancelId = await page.getAttribute("#calibrations li", "data-id");
  // wait until it has sent runs to the queue
  for (const until = Date.now() + 60000; ; await sleep(250)) {
    const h = await apiGet("/api/v1/health");
    if (h.runs.queued + h.runs.running > 0) break;
    assert.ok(Date.now() < until, "the calibration queued no runs");
  }
  const cancelledBefore = (await apiGet("/api/v1/health")).runs.cancelled;
  await page.click(`#calibrations li[data-id="${cancelId}"] .cancel`);
  await page.waitForSelector(`#calibrations li[data-id="${cancelId}"][data-status="cancelled"]`, { timeout: 15000 });
  assert.match(await page.textContent(`#calibrations li[data-id="${cancelId}"] .status`), /^cancelled: cancelled on request/);
  assert.equal(await page.locator(`#calibrations li[data-id="${cancelId}"] .cancel`).count(), 0);
  const cancelled = await apiGet(`/api/v1/calibrations/${cancelId}`);
  assert.equal(cancelled.status, "cancelled");
  // its runs leave the queue: none queued, the running ones stopped by their workers
  for (const until = Date.now() + 20000; ; await sleep(250)) {
    const h = await apiGet("/api/v1/health");
    if (h.runs.queued + h.runs.running === 0) {
      assert.ok(h.runs.cancelled > cancelledBefore, `its runs cancelled: ${JSON.stringify(h.runs)}`);
      break;
    }
    assert.ok(Date.now() < until, `the cancelled calibration's runs still in the queue: ${JSON.stringify(h.runs)}`);
  }
  await page.fill("#cal-max-strain", "4");
  log(`calibration ${cancelId} cancelled from the page: its runs left the queue`);

  // ---- 1280 x 800 and a narrow screen: no sideways scrolling ----
  await page.click('#maps li[data-id="1"] .open');
  await page.waitForFunction(() => document.querySelectorAll('path.marker[data-key^="m1-"]').length === 6);
  assert.equal(await page.locator("#rheology").isHidden(), true, "the panel goes when a volume map is shown");
  await page.evaluate(() => window.scrollTo(0, 0));
  await shot("overview-1280.png");
  assert.ok(await page.evaluate(() => document.documentElement.scrollWidth <= window.innerWidth));
  await page.setViewportSize({ width: 390, height: 844 });
  await sleep(300);
  assert.ok(await page.evaluate(() => document.documentElement.scrollWidth <= window.innerWidth),
    `no horizontal scrolling at 390 px; too wide: ${await tooWide()}`);
  assert.ok((await page.locator("#flowmap").boundingBox()).width <= 390);
  await shot("narrow-390.png", { fullPage: true });
  await page.click(`#maps li[data-id="${rid}"] .open`);
  await page.waitForSelector('#rheology[data-status="done"]:not([hidden])');
  await sleep(300);
  assert.ok(await page.evaluate(() => document.documentElement.scrollWidth <= window.innerWidth),
    "no horizontal scrolling at 390 px with the rheology plots");
  await page.locator("#rheology").screenshot({ path: path.join(ART, "rheology-390.png") });

  assert.deepEqual(external, [], "requests to anything but the server");
  assert.deepEqual(await page.evaluate(() => window.__blocked), [], "loads refused by the page's CSP");
  assert.deepEqual(pageErrors, [], "uncaught errors in the page");
  assert.deepEqual(missing, [], "files of the page that were not found");
  log("PASS");
} catch (err) {
  failed = true;
  console.error(err);
  if (pageErrors.length) console.error(`errors in the page: ${pageErrors.join("; ")}`);
  await page.screenshot({ path: path.join(ART, "failure.png"), fullPage: true }).catch(() => {});
} finally {
  await browser.close();
  server.kill("SIGTERM");
  await new Promise((r) => (server.exitCode !== null ? r() : server.on("exit", r)));
  if (!failed) fs.rmSync(dir, { recursive: true, force: true });
  else console.error(`server folder kept: ${dir}; log: ${path.join(ART, "server.log")}`);
  log(`artefacts in ${ART}`);
}
process.exit(failed ? 1 : 0);
