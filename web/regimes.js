// Regime names as the API sends them (regime/regime.hpp), with the page's colour and shape.
// Colours are the Okabe–Ito palette, which stays distinguishable under the common forms of
// colour blindness; each regime also has its own shape so colour is never the only cue.

export const REGIMES = [
  { id: "elastic_quasistatic", label: "elastic-quasistatic", colour: "#0072B2", shape: "square" },
  { id: "elastic_inertial", label: "elastic-inertial", colour: "#009E73", shape: "diamond" },
  { id: "inertial_collisional", label: "inertial, collisional", colour: "#E69F00", shape: "circle" },
  { id: "inertial_noncollisional", label: "inertial, non-collisional", colour: "#D55E00", shape: "triangle" },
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
