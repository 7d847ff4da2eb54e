-- Slurm job-array tasks the server submitted (serve --slurm), so a restarted server adopts
-- them instead of submitting again. A task's worker leases runs as "slurm:<job>_<task>"
-- (runs.lease_owner), which names the task that ran a run.
CREATE TABLE slurm_tasks (
  job_id       TEXT NOT NULL,     -- the array's job id (sbatch --parsable)
  task         INTEGER NOT NULL,  -- SLURM_ARRAY_TASK_ID
  state        TEXT NOT NULL,     -- squeue's: PENDING RUNNING COMPLETED FAILED TIMEOUT
                                  -- CANCELLED PREEMPTED NODE_FAIL ..., or ENDED once gone
  server_url   TEXT NOT NULL,     -- what its worker connects to (a restart elsewhere drops it)
  submitted_at REAL NOT NULL,
  updated_at   REAL NOT NULL,
  PRIMARY KEY (job_id, task)
);
CREATE INDEX slurm_tasks_by_state ON slurm_tasks (state);
