// The SQLite job queue and cache behind `regimemap serve` (issue 5; DESIGN.md section 5).
//
// One Store owns one SQLite connection and is used from one thread (the server's DB thread).
// Promises, each kept by one transaction:
//  - Runs are keyed by schema::run_key. Enqueueing a known key is a cache hit (done), joins the
//    queued or running run, or revives a cancelled one; it never creates a duplicate.
//  - lease() is one BEGIN IMMEDIATE transaction: it returns expired leases to the queue (the
//    reaper), then claims the highest-priority eligible run with one UPDATE ... RETURNING that
//    sets a fresh lease token and counts the attempt.
//  - heartbeat/complete/fail/release require the current lease token; a stale token changes
//    nothing. complete() with the token that already completed the run is a no-op success.
//  - A run that fails (or whose lease expires) max_attempts times is `failed` with the last
//    reason; earlier failures return it to the queue after an exponential back-off.
//  - Interactive points (priority 10) lease before map runs (priority 0).
//  - cancel_map() cancels the map's queued and running runs that no other request needs.
//  - When a point's runs are all done, it is classified (Options::classify) in the transaction
//    that completed the last run; in that transaction a refined map adds the midpoints that
//    classification calls for (Options::refine). A map is done when its grid and refined
//    points are, and no midpoint is left to add.
// Every state change is also appended to run_events.
#pragma once
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace regimemap::schema {

// SQLite trouble (I/O error, corrupt file, database newer than this build): not the client's fault.
struct StoreError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
// Enqueueing would exceed Options::max_queued runs waiting (the HTTP layer answers 429).
struct QueueFull : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Interactive points lease first, then the runs of calibrations (a user waits on the loop, which
// asks for a few runs at a time), then map runs.
enum class Priority : int { map = 0, calibration = 5, point = 10 };

// A run a point needs: its key, canonical parameters and role around the point.
struct RunSpec {
  std::string key;
  std::string params_json;  // canonical parameter JSON
  double kstar = 0;
  std::string role;  // lower | center | upper
  // its estimated cost at most (engine/run_cost.hpp), for the request's answer; not stored
  double steps = 0, particle_steps = 0, cpu_hours = 0;
};

struct PointSpec {
  std::string key;          // point_key(runs)
  std::string mode;         // volume | stress
  std::string params_json;  // canonical parameters of the centre run
  double kstar = 0;
  std::vector<RunSpec> runs;  // the centre and its neighbours, any order
};

// What classify returns; each part has its column (evidence and candidates as JSON).
struct Classification {
  std::string regime;
  std::optional<double> confidence;
  nlohmann::json evidence;
  nlohmann::json candidates = nlohmann::json::array();  // uncertain: the two, likelier first
  std::string reason;                                   // the decision in words, or why it failed
};

// One run around a point, as the classifier sees it.
struct ClassifyRun {
  std::string key, role;
  double kstar = 0;
  nlohmann::json summary;  // the run summary JSON
};
using Classifier =
    std::function<Classification(const std::string& mode, const std::vector<ClassifyRun>& runs)>;

struct RunState {
  std::string key, status, role, error;
  double kstar = 0;
  int attempts = 0;
  nlohmann::json progress;  // null until the first heartbeat
};

struct PointRecord {
  long long id = 0;
  std::string key, mode;
  nlohmann::json params;
  double kstar = 0;
  bool interactive = false;
  std::string status;          // queued | running | done | failed | cancelled
  std::string error;           // first failed run's reason
  std::vector<RunState> runs;  // by k*
  bool classified = false;
  std::string regime;
  std::optional<double> confidence;
  nlohmann::json evidence;
  nlohmann::json candidates = nlohmann::json::array();
  std::string reason;  // of the classification (error: of a failed run)
};

struct SubmitResult {
  PointRecord point;
  bool point_created = false;
  int runs_created = 0, runs_joined = 0, runs_cached = 0;
};

struct MapSpec {
  std::string request_json, mode, axis;
  std::vector<double> axis_values, kstar_values;
  // row-major: points[row * kstar_values.size() + col]
  std::vector<PointSpec> points;
};

struct MapPointState {
  int row = 0, col = 0;
  long long point_id = 0;
  std::string status, regime, error;
  std::optional<double> confidence;
  nlohmann::json evidence;
  nlohmann::json candidates = nlohmann::json::array();
  std::string reason;  // of the classification (error: of a failed run)
  int runs_total = 0, runs_done = 0;
};

// A point a refined map added (regime::refinement_midpoints): along "kstar" or "axis".
struct RefinedPointState : MapPointState {
  std::string along;
  double value = 0, kstar = 0;  // nu or tstar, k*
  int level = 1;
};

// A refinement midpoint to add to a map: the point and where it lies.
struct RefinedPointSpec {
  PointSpec point;
  std::string along;
  double value = 0, kstar = 0;
  int level = 1;
};

struct MapRecord {
  long long id = 0;
  nlohmann::json request;
  std::string mode, axis, status;
  std::vector<double> axis_values, kstar_values;
  bool cancelled = false;
  std::vector<MapPointState> points;       // row-major
  std::vector<RefinedPointState> refined;  // in the order they were added
  int runs_total = 0, runs_done = 0, runs_failed = 0;
};

struct RunRecord {
  std::string key, status, params_json, engine_version, error, lease_owner, h5_path;
  int attempts = 0, max_attempts = 0, priority = 0;
  nlohmann::json progress, summary;
  double created_at = 0, started_at = 0, finished_at = 0, not_before = 0;
};

struct Lease {
  std::string key, token, params_json, engine_version;
  int attempt = 0;
  double expires = 0;
};

enum class Outcome {
  ok,         // the change was made
  duplicate,  // complete(): this token already completed the run; nothing changed
  stale,      // the token is not the run's current lease (expired and re-leased, cancelled...)
  not_found,  // no such run
};
const char* outcome_name(Outcome o);

struct FailResult {
  Outcome outcome = Outcome::stale;
  std::string status;  // queued (will retry) | failed (attempts used up)
  double retry_at = 0;
};

struct CancelResult {
  bool found = false, already = false;
  int runs_cancelled = 0;
};

class Store {
 public:
  struct Options {
    std::string path;
    int max_attempts = 3;
    double lease_seconds = 30;
    double backoff_seconds = 5;  // first retry after this; doubles per attempt
    double backoff_max_seconds = 300;
    long max_queued = 1000000;  // runs waiting; beyond this enqueue throws QueueFull
    int busy_timeout_ms = 5000;
    std::function<double()> clock;  // Unix seconds; default: the system clock
    Classifier classify;            // default: none (points stay unclassified)
    // A map that asked for refinement ("refine": {"levels": L > 0} in its request): the
    // midpoints it needs next, given the map as it stands. Called in the transaction that
    // classified one of the map's points (and once when the map is created); the points it
    // returns are added to the map, their runs queued at map priority (no capacity check: the
    // levels bound them) and classified at once when cached. Default: none.
    std::function<std::vector<RefinedPointSpec>(const MapRecord&)> refine;
    std::string engine_version;  // recorded with new runs
  };

  explicit Store(Options o);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  int schema_version();        // PRAGMA user_version after migrations
  std::string journal_mode();  // "wal"

  // Points and maps.
  SubmitResult submit_point(const PointSpec& spec, Priority priority);
  std::optional<PointRecord> point(long long id);
  std::optional<PointRecord> point_by_key(const std::string& key);
  // A read-only look-up for the cache fast path: the point if it exists and is classified.
  std::optional<PointRecord> classified_point(const std::string& key);
  long long create_map(const MapSpec& spec);
  // The same in steps, each its own short transaction, so that leases, heartbeats and health
  // go on between them (a 50 x 50 map at 8 replicas is 20,000 runs): begin_map checks the
  // queue's room for all of it (QueueFull) and returns its start time; add_map_points enqueues
  // the runs and points of spec.points from `from` on for about `budget` seconds and returns
  // where it stopped; finish_map (once add_map_points reached the end) records the map and its
  // grid in one transaction, queues again the map's runs that a cancellation took meanwhile,
  // and refines it. Until then no map is visible; a server that dies between the steps leaves
  // queued runs that no map names (they run, like any other).
  double begin_map(const MapSpec& spec);
  std::size_t add_map_points(const MapSpec& spec, std::size_t from, double budget_seconds);
  long long finish_map(const MapSpec& spec, double started);
  std::optional<MapRecord> map(long long id);
  // A page of maps, newest first: ids below `before` (0: from the newest), at most `limit`;
  // with the number of maps in all.
  std::pair<long long, std::vector<MapRecord>> list_maps(long long before, long limit);
  CancelResult cancel_map(long long id);
  // Cancels the runs of `keys` that are queued or running and that no interactive point and no
  // live map needs (a cancelled calibration's runs); `why` goes into each run's event. Returns
  // how many it cancelled (found: true).
  CancelResult cancel_runs(const std::vector<std::string>& keys, const std::string& why);

  // Runs on their own, not as a point (POST /api/v1/runs: a calibration is a client of the
  // queue). Each is created, joined (queued or running; its priority raised to `priority` if
  // lower) or answered from the cache (done or failed), as submit_point does for a point's
  // runs; a cancelled run is queued again. Returns the runs' records in the order given.
  // Throws QueueFull (nothing enqueued) when the new runs would exceed Options::max_queued.
  struct SubmittedRuns {
    std::vector<RunRecord> runs;  // in the order given, as committed
    int created = 0;              // queued by this call (new, or revived after cancellation)
  };
  SubmittedRuns submit_runs(const std::vector<RunSpec>& runs, Priority priority);

  // Runs and leases.
  std::optional<RunRecord> run(const std::string& key);
  // Claims the next run for owner; nullopt when none is eligible. lease_seconds <= 0: default.
  // A non-empty engine_version claims only runs queued for that engine version.
  std::optional<Lease> lease(const std::string& owner, double lease_seconds = 0,
                             const std::string& engine_version = "");
  bool lease_valid(const std::string& key, const std::string& token);
  // True if this token's completion is the run's result (done, by that lease).
  bool completed_by(const std::string& key, const std::string& token);
  Outcome heartbeat(const std::string& key, const std::string& token,
                    const nlohmann::json& progress, double lease_seconds = 0);
  // Records the summary and the run file (h5_path, relative to the results folder) of the lease
  // `token`; the file is already in place (the server moves it into the lease's own folder
  // first, so no file is touched inside the transaction).
  Outcome complete(const std::string& key, const std::string& token, const nlohmann::json& summary,
                   const std::string& h5_path);
  FailResult fail(const std::string& key, const std::string& token, const std::string& reason);
  // Returns a lease to the queue without counting the attempt (a worker told to stop).
  Outcome release(const std::string& key, const std::string& token);
  // Releases every running lease whose owner starts with prefix (local workers of a server
  // that stopped); returns how many.
  int release_owned_by(const std::string& owner_prefix);
  // Returns expired leases to the queue (or fails them); returns how many.
  int reap();

  // A checkpoint the lease holder uploaded (detail: its strain and size), kept as a run event;
  // stale (nothing recorded) for any other token.
  Outcome checkpoint(const std::string& key, const std::string& token,
                     const nlohmann::json& detail);
  // The detail of the run's latest checkpoint event, if any.
  std::optional<nlohmann::json> last_checkpoint(const std::string& key);

  // Slurm job-array tasks (serve --slurm; server/slurm.hpp).
  struct SlurmTask {
    std::string job_id, state, server_url;
    int task = 0;
    double submitted_at = 0;
  };
  void slurm_submitted(const std::string& job_id, int tasks, const std::string& server_url);
  // Tasks not known to have ended (PENDING, RUNNING, and squeue's other live states).
  std::vector<SlurmTask> slurm_live_tasks();
  void slurm_set_state(const std::string& job_id, int task, const std::string& state);
  std::map<std::string, long> slurm_task_counts();  // by state
  // "<job>_<task>" of live tasks whose leased run has been cancelled since.
  std::vector<std::string> slurm_tasks_of_cancelled_runs();

  // Counts for /metrics and tests.
  std::map<std::string, long> run_counts();  // by status
  long count_events(const std::string& run_key, const std::string& event);
  long active_lease_owners();

  double now() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Content key of a point: sha256 over its runs' roles and keys.
std::string point_key(const std::vector<RunSpec>& runs);

// Point status from its runs' statuses (and whether it is classified).
std::string point_status(int total, int done, int failed, int running, int cancelled,
                         bool classified);

}  // namespace regimemap::schema
