// The request form. All validation is the server's: the form sends what was typed (a value that
// is not a number goes as the text, so the API says what is wrong with it) and shows each error
// next to the field the API names.
import { api, ApiError, setToken } from "./api.js";

const OPTIONAL = ["particles", "max_strain", "target_se", "seed", "growth_strain", "min_blocks", "replicas"];

// A typed value: a number when it reads as one, else the text itself; undefined when empty.
function typed(text) {
  const s = text.trim();
  if (s === "") return undefined;
  const v = Number(s);
  return Number.isFinite(v) ? v : s;
}

function list(text) {
  return text.split(/[\s,;]+/).filter((s) => s !== "").map(typed);
}

// API field -> the form field that shows its message (nu[2] -> the list, kstar.min -> k* min).
function fieldFor(apiField, kind) {
  if (!apiField) return null;
  const base = apiField.replace(/\[\d+\]$/, "");
  if (base === "nu" || base === "tstar") return kind === "map" ? "values" : "value";
  if (apiField === "kstar") return kind === "map" ? "kmin" : "kstar";
  const sub = {
    "kstar.min": "kmin", "kstar.max": "kmax", "kstar.count": "kcount", refine: "refine", "refine.levels": "refine",
    "refine.along": "refine", Authorization: "token",
  };
  if (sub[apiField]) return sub[apiField];
  if (["mode", "mu", "eps", "law", "exponent", ...OPTIONAL].includes(apiField)) return apiField;
  return null;
}

export function setupForm(form, { onMap, onPoint, shownMap }) {
  const $ = (name) => form.querySelector(`[name="${name}"]`);
  const kind = () => form.querySelector('[name="kind"]:checked').value;
  const mode = () => $("mode").value;

  // The labels and visible fields follow the request kind, the mode and the law.
  function sync() {
    const k = kind(), stress = mode() === "stress";
    form.dataset.kind = k;
    form.querySelector("#label-values").textContent = stress ? "t* values (comma-separated)" : "ν values (comma-separated)";
    form.querySelector("#label-value").textContent = stress ? "t* = τ₀d/k" : "ν (solid fraction)";
    for (const el of form.querySelectorAll("[data-kind]")) {
      const shown = el.dataset.kind === k;
      el.hidden = !shown;
      for (const input of el.querySelectorAll("input, select")) input.disabled = !shown;
    }
    const power = $("law").value === "power";
    form.querySelector("#row-exponent").hidden = !power;
    $("exponent").disabled = !power;
  }
  form.addEventListener("change", sync);
  sync();

  function clearErrors() {
    for (const p of form.querySelectorAll(".field-error")) p.textContent = "";
    for (const i of form.querySelectorAll("[aria-invalid]")) i.removeAttribute("aria-invalid");
    form.querySelector("#form-error").textContent = "";
  }

  function showError(err) {
    const name = err instanceof ApiError ? fieldFor(err.field, kind()) : null;
    const input = name && $(name);
    if (input) {
      if (name === "token") form.querySelector("#more-settings").open = true;
      form.querySelector(`#error-${name}`).textContent = err.message;
      input.setAttribute("aria-invalid", "true");
      input.focus();
    } else {
      form.querySelector("#form-error").textContent = err.message;
    }
  }

  function body() {
    const k = kind(), axis = mode() === "stress" ? "tstar" : "nu";
    const b = { mode: mode() };
    if (k === "map") {
      b[axis] = list($("values").value);
      const ks = {};
      for (const [f, n] of [["min", "kmin"], ["max", "kmax"], ["count", "kcount"]]) {
        const v = typed($(n).value);
        if (v !== undefined) ks[f] = v;
      }
      b.kstar = ks;
      const levels = typed($("refine").value);
      if (levels) b.refine = { levels };
    } else {
      for (const [f, n] of [[axis, "value"], ["kstar", "kstar"]]) {
        const v = typed($(n).value);
        if (v !== undefined) b[f] = v;
      }
    }
    for (const f of ["mu", "eps", ...OPTIONAL]) {
      const v = typed($(f).value);
      if (v !== undefined) b[f] = v;
    }
    b.law = $("law").value;
    if (b.law === "power") {
      const v = typed($("exponent").value);
      if (v !== undefined) b.exponent = v;
    }
    return b;
  }

  // the cost of what the form asks, before it is sent (the server's estimate; queues nothing)
  let estimateTimer = null, estimateSeq = 0;
  function estimate() {
    clearTimeout(estimateTimer);
    estimateTimer = setTimeout(async () => {
      const seq = ++estimateSeq;
      const out = form.querySelector("#form-estimate");
      try {
        const res = kind() === "map" ? await api.estimateMap(body()) : await api.estimatePoint(body());
        if (seq !== estimateSeq) return;
        const c = res.cost;
        out.textContent = `Estimated: ${c.runs} runs, at most ${c.cpu_hours.toPrecision(2)} CPU-hours ` +
          `(dearest run ${c.max_run_cpu_hours.toPrecision(2)}; limit ${c.limit_run_cpu_hours} a run).`;
      } catch (err) {
        if (seq !== estimateSeq) return;
        // a refusal on cost is worth saying now; other errors show when the form is sent
        out.textContent = err instanceof ApiError && err.field === "cost" ? err.message : "";
      }
    }, 400);
  }
  form.addEventListener("input", estimate);
  form.addEventListener("change", estimate);
  estimate();

  // the map on display, into the form: its rows, k* range and run settings as the server applied
  // them, to repeat it or change one thing
  form.querySelector("#fill-from-map").addEventListener("click", () => {
    const m = shownMap?.();
    const note = form.querySelector("#form-status");
    if (!m) {
      note.textContent = "No map on display to take settings from.";
      return;
    }
    const st = m.settings ?? {};
    form.querySelector('[name="kind"][value="map"]').checked = true;
    $("mode").value = m.mode;
    $("values").value = m.rows.join(", ");
    $("kmin").value = String(m.kstar[0]);
    $("kmax").value = String(m.kstar[m.kstar.length - 1]);
    $("kcount").value = String(m.kstar.length);
    for (const f of ["mu", "eps", "particles", "max_strain", "target_se", "seed", "replicas"])
      if (st[f] !== undefined) $(f).value = String(st[f]);
    for (const f of ["growth_strain", "min_blocks"]) $(f).value = m.request?.[f] !== undefined ? String(m.request[f]) : "";
    $("law").value = st.law ?? "linear";
    if (st.law === "power") $("exponent").value = String(st.exponent);
    $("refine").value = String(st.refine_levels ?? 0);
    sync();
    estimate();
    note.textContent = `The form holds map ${m.id}'s settings.`;
  });

  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    clearErrors();
    setToken($("token").value);
    const button = form.querySelector('button[type="submit"]');
    button.disabled = true;
    const status = form.querySelector("#form-status");
    status.textContent = "Sending…";
    try {
      if (kind() === "map") {
        const res = await api.createMap(body());
        // what the request started; the map's own status line (above the plot) follows its runs
        status.textContent = `Map ${res.id} requested (${res.points} grid points, ${res.runs} runs to start` +
          `${body().refine ? "; refinement adds runs where neighbours disagree" : ""}); shown above.`;
        onMap(res.id);
      } else {
        const res = await api.createPoint(body());
        status.textContent = res.cached ? `Point ${res.id}: already known.` : `Point ${res.id} queued.`;
        onPoint(res);
      }
    } catch (err) {
      status.textContent = "";
      showError(err);
    } finally {
      button.disabled = false;
    }
  });
}
