// The few calls the page makes to the regimemap API (server/openapi.json). Same origin only.

// An API error: the server's {error, field, detail} with the HTTP status.
export class ApiError extends Error {
  constructor(status, body) {
    super(body?.detail ?? `HTTP ${status}`);
    this.status = status;
    this.code = body?.error ?? "http_error";
    this.field = body?.field ?? null;
  }
}

let token = sessionStorage.getItem("regimemap-token") ?? "";

export function setToken(t) {
  token = t.trim();
  if (token) sessionStorage.setItem("regimemap-token", token);
  else sessionStorage.removeItem("regimemap-token");
}

async function call(method, path, body) {
  const headers = {};
  if (body !== undefined) headers["Content-Type"] = "application/json";
  // reads are open; a server with a token file wants it on writes only
  if (token && method !== "GET") headers.Authorization = `Bearer ${token}`;
  const res = await fetch(path, {
    method,
    headers,
    body: body === undefined ? undefined : JSON.stringify(body),
    cache: "no-store",
  });
  const text = await res.text();
  let json = null;
  try {
    json = text ? JSON.parse(text) : null;
  } catch {
    json = { detail: text.slice(0, 200) };
  }
  if (!res.ok) throw new ApiError(res.status, json);
  return json;
}

export const api = {
  maps: () => call("GET", "/api/v1/maps?limit=50"),
  map: (id) => call("GET", `/api/v1/maps/${id}`),
  createMap: (req) => call("POST", "/api/v1/maps", req),
  estimateMap: (req) => call("POST", "/api/v1/maps?estimate=1", req),
  estimatePoint: (req) => call("POST", "/api/v1/points?estimate=1", req),
  cancelMap: (id) => call("DELETE", `/api/v1/maps/${id}`),
  point: (id) => call("GET", `/api/v1/points/${id}`),
  createPoint: (req) => call("POST", "/api/v1/points", req),
  timeseries: (key) => call("GET", `/api/v1/runs/${key}/timeseries?max_points=1500`),
  // μ(I), φ(I) and their fits of a stress-mode map (422 for a volume-mode one)
  rheology: (id) => call("GET", `/api/v1/maps/${id}/rheology`),
  createCalibration: (req) => call("POST", "/api/v1/calibrations", req),
  // the budget and cost of a calibration, nothing started
  estimateCalibration: (req) => call("POST", "/api/v1/calibrations?estimate=1", req),
  // ends its process and the runs it sent that nothing else needs
  cancelCalibration: (id) => call("DELETE", `/api/v1/calibrations/${id}`),
  health: () => call("GET", "/api/v1/health"),
  calibration: (id) => call("GET", `/api/v1/calibrations/${id}`),
  openapi: () => call("GET", "/api/v1/openapi.json"),
};

export const links = {
  mapCsv: (id) => `/api/v1/maps/${id}?format=csv`,
  mapJson: (id) => `/api/v1/maps/${id}`,
  run: (key) => `/api/v1/runs/${key}`,
  h5: (key) => `/api/v1/runs/${key}/h5`,
  xdmf: (key) => `/api/v1/runs/${key}/xdmf`,
};
