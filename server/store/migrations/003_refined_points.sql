-- Points a refined map added between neighbouring points that disagree (issue 20): each is a
-- point like any other (its runs in point_runs), placed by its coordinates rather than a grid
-- cell. The map's request JSON holds the refinement asked for ("refine": {"levels", "along"}).
CREATE TABLE map_refined_points (
  map_id     INTEGER NOT NULL REFERENCES maps (id),
  point_id   INTEGER NOT NULL REFERENCES points (id),
  along      TEXT NOT NULL CHECK (along IN ('kstar', 'axis')),  -- the grid edge it refines
  axis_value REAL NOT NULL,                                      -- nu or tstar
  kstar      REAL NOT NULL,
  level      INTEGER NOT NULL CHECK (level >= 1),                -- 1: a grid edge's midpoint
  created_at REAL NOT NULL,
  PRIMARY KEY (map_id, point_id)
) WITHOUT ROWID;
CREATE INDEX map_refined_points_by_point ON map_refined_points (point_id);

-- Every point of a map, on the grid or refined.
CREATE VIEW map_all_points (map_id, point_id) AS
  SELECT map_id, point_id FROM map_points
  UNION ALL SELECT map_id, point_id FROM map_refined_points;
