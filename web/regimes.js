// Regime names as the API sends them (regime/regime.hpp), with the page's colour and shape.
// Colours are the Okabe–Ito palette, which stays distinguishable under the common forms of
// colour blindness; each regime also has its own shape so colour is never the only cue.

export const REGIMES = [
  { id: "elastic_quasistatic", label: "elastic-quasistatic", short: "EQ", colour: "#0072B2", shape: "square" },
  { id: "elastic_inertial", label: "elastic-inertial", short: "EI", colour: "#009E73", shape: "diamond" },
  { id: "inertial_collisional", label: "inertial, collisional", short: "IC", colour: "#E69F00", shape: "circle" },
  { id: "inertial_noncollisional", label: "inertial, non-collisional", short: "INC", colour: "#D55E00", shape: "triangle" },
];

const BY_ID = new Map(REGIMES.map((r) => [r.id, r]));

export const QUEUED_COLOUR = "#b8b8b8";
export const RUNNING_COLOUR = "#6f6f6f";
export const FAILED_COLOUR = "#000000";

export function regimeInfo(id) {
  return BY_ID.get(id);
}

export function regimeLabel(id) {
  if (id === "uncertain") return "uncertain";
  if (id === "failed") return "failed";
  return BY_ID.get(id)?.label ?? id ?? "—";
}

// How a point is drawn: its state (queued | running | done | uncertain | failed), colour and
// shape. An uncertain point is hollow, in the colour and shape of its more likely candidate.
export function markerStyle(point) {
  const status = point.status;
  if (status === "queued") return { state: "queued", colour: QUEUED_COLOUR, shape: "circle", hollow: false };
  if (status === "running") return { state: "running", colour: RUNNING_COLOUR, shape: "circle", hollow: false };
  if (status !== "done") return { state: "failed", colour: FAILED_COLOUR, shape: "cross", hollow: false };
  if (point.regime === "uncertain") {
    const likely = BY_ID.get(point.candidates?.[0]);
    return { state: "uncertain", colour: likely?.colour ?? FAILED_COLOUR, shape: likely?.shape ?? "circle", hollow: true };
  }
  const r = BY_ID.get(point.regime);
  if (!r) return { state: "failed", colour: FAILED_COLOUR, shape: "cross", hollow: false };
  return { state: "done", colour: r.colour, shape: r.shape, hollow: false };
}

// A point's run quality: how many of the runs its decisions rest on stopped at their strain
// limit short of their s.e. target (the classifier counts their s.e. twice, docs/REGIMES.md).
// state: "strain_limit", "converged", or null while the point is not classified.
export function runQuality(point) {
  const e = point.evidence;
  if (point.status !== "done" || !e?.runs) return { state: null, limited: 0, used: 0 };
  const used = e.runs.filter((r) => r.used);
  const limited = Number.isInteger(e.strain_limited_runs) ? e.strain_limited_runs
    : used.filter((r) => r.status === "strain_limit").length;
  return { state: limited > 0 ? "strain_limit" : "converged", limited, used: used.length };
}

// The quality in words, for tooltips and the detail.
export function qualityText(q) {
  if (!q.state) return "";
  if (q.state === "converged") return `all ${q.used} runs reached their s.e. target`;
  return `strain-limited: ${q.limited} of ${q.used} runs stopped at the strain limit short of their s.e. target`;
}
