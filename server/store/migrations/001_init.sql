-- 001_init: the run queue and cache, points, maps and the run event log.
-- Applied by schema/store.cpp in one transaction that also sets PRAGMA user_version = 1.
-- Times are Unix seconds (REAL) so leases survive a server restart.

-- One row per distinct run (canonical parameters + engine version): the queue and the cache.
CREATE TABLE runs (
  key            TEXT PRIMARY KEY CHECK (length(key) = 64),  -- schema::run_key
  params         TEXT NOT NULL,                               -- canonical parameter JSON
  engine_version TEXT NOT NULL,
  status         TEXT NOT NULL DEFAULT 'queued'
                 CHECK (status IN ('queued', 'running', 'done', 'failed', 'cancelled')),
  priority       INTEGER NOT NULL DEFAULT 0,  -- higher is leased first (points 10, maps 0)
  attempts       INTEGER NOT NULL DEFAULT 0,  -- leases granted (released leases do not count)
  max_attempts   INTEGER NOT NULL DEFAULT 3,
  not_before     REAL NOT NULL DEFAULT 0,     -- retry back-off: not leased before this time
  lease_token    TEXT,                        -- kept after completion (idempotent completes)
  lease_owner    TEXT,
  lease_expires  REAL,
  progress       TEXT,                        -- JSON of the last heartbeat
  summary        TEXT,                        -- run summary JSON (DESIGN section 9) once done
  h5_path        TEXT,                        -- file name under the results directory
  error          TEXT,                        -- last failure reason
  created_at     REAL NOT NULL,
  updated_at     REAL NOT NULL,
  started_at     REAL,
  finished_at    REAL
);
-- The claim: WHERE status = 'queued' ORDER BY priority DESC, rowid (rowid ends every index).
CREATE INDEX runs_queue ON runs (status, priority DESC);
CREATE INDEX runs_expiry ON runs (lease_expires) WHERE status = 'running';

-- A classified point: a centre run and its neighbours in k*.
CREATE TABLE points (
  id            INTEGER PRIMARY KEY,
  key           TEXT NOT NULL UNIQUE,   -- sha256 over the centre and neighbour run keys
  mode          TEXT NOT NULL CHECK (mode IN ('volume', 'stress')),
  params        TEXT NOT NULL,          -- canonical parameter JSON of the centre run
  centre_run    TEXT NOT NULL REFERENCES runs (key),
  kstar         REAL NOT NULL,
  interactive   INTEGER NOT NULL DEFAULT 0,  -- requested through POST /api/v1/points
  regime        TEXT,                        -- set when classified
  confidence    REAL,
  evidence      TEXT,                        -- JSON
  classified_at REAL,
  created_at    REAL NOT NULL
);

CREATE TABLE point_runs (
  point_id INTEGER NOT NULL REFERENCES points (id),
  run_key  TEXT NOT NULL REFERENCES runs (key),
  kstar    REAL NOT NULL,
  role     TEXT NOT NULL CHECK (role IN ('lower', 'center', 'upper')),
  PRIMARY KEY (point_id, run_key)
) WITHOUT ROWID;
CREATE INDEX point_runs_by_run ON point_runs (run_key);

-- A map: a grid of points (nu or tstar rows x log-spaced k* columns) for fixed mu, eps, ...
CREATE TABLE maps (
  id           INTEGER PRIMARY KEY,
  request      TEXT NOT NULL,   -- the request JSON as accepted
  mode         TEXT NOT NULL CHECK (mode IN ('volume', 'stress')),
  axis         TEXT NOT NULL CHECK (axis IN ('nu', 'tstar')),
  axis_values  TEXT NOT NULL,   -- JSON array (rows)
  kstar_values TEXT NOT NULL,   -- JSON array (columns)
  cancelled_at REAL,
  created_at   REAL NOT NULL
);

CREATE TABLE map_points (
  map_id   INTEGER NOT NULL REFERENCES maps (id),
  grid_row INTEGER NOT NULL,
  grid_col INTEGER NOT NULL,
  point_id INTEGER NOT NULL REFERENCES points (id),
  PRIMARY KEY (map_id, grid_row, grid_col)
) WITHOUT ROWID;
CREATE INDEX map_points_by_point ON map_points (point_id);

-- Append-only log of every run state change (audits "exactly once").
CREATE TABLE run_events (
  id      INTEGER PRIMARY KEY,
  run_key TEXT NOT NULL,
  event   TEXT NOT NULL,  -- enqueued leased heartbeat-lost completed duplicate stale retry
                          -- failed expired released cancelled requeued
  token   TEXT,
  owner   TEXT,
  detail  TEXT,
  at      REAL NOT NULL
);
CREATE INDEX run_events_by_run ON run_events (run_key);
