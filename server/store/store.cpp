#include "server/store/store.hpp"

#include <openssl/rand.h>
#include <sqlite3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <utility>

#include "schema/canonical.hpp"

// The numbered SQL files of server/store/migrations, compiled in by server/embed.cmake.
namespace regimemap::embedded {
std::vector<std::pair<std::string, std::string>> migration_files();
}

namespace regimemap::schema {

using nlohmann::json;

const char* outcome_name(Outcome o) {
  switch (o) {
    case Outcome::ok:
      return "ok";
    case Outcome::duplicate:
      return "duplicate";
    case Outcome::stale:
      return "stale";
    case Outcome::not_found:
      return "not_found";
  }
  return "?";
}

std::string point_key(const std::vector<RunSpec>& runs) {
  std::vector<std::string> parts;
  for (const RunSpec& r : runs) parts.push_back(r.role + " " + r.key);
  std::sort(parts.begin(), parts.end());
  std::string text = "point";
  for (const std::string& p : parts) text += "\n" + p;
  return sha256_hex(text);
}

std::string point_status(int total, int done, int failed, int running, int cancelled,
                         bool classified) {
  if (classified) return "done";
  if (failed > 0) return "failed";
  if (cancelled > 0) return "cancelled";
  if (total > 0 && done == total) return "done";
  if (running > 0 || done > 0) return "running";
  return "queued";
}

namespace {

// A prepared statement borrowed from the cache; reset (and unbound) when it goes out of scope,
// so no statement stays active across a COMMIT.
class Query {
 public:
  Query(sqlite3* db, sqlite3_stmt* s) : db_(db), s_(s) {}
  Query(const Query&) = delete;
  Query& operator=(const Query&) = delete;
  ~Query() {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }
  Query& bind(int i, const std::string& v) {
    check(sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
    return *this;
  }
  Query& bind(int i, const char* v) { return bind(i, std::string(v)); }
  Query& bind(int i, double v) {
    check(sqlite3_bind_double(s_, i, v));
    return *this;
  }
  Query& bind(int i, long long v) {
    check(sqlite3_bind_int64(s_, i, v));
    return *this;
  }
  Query& bind(int i, int v) { return bind(i, static_cast<long long>(v)); }
  Query& bind_null(int i) {
    check(sqlite3_bind_null(s_, i));
    return *this;
  }
  Query& bind_opt(int i, const std::optional<double>& v) { return v ? bind(i, *v) : bind_null(i); }
  // true: a row is ready; false: done.
  bool step() {
    const int rc = sqlite3_step(s_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw StoreError(std::string("sqlite: ") + sqlite3_errmsg(db_) + " in: " + sqlite3_sql(s_));
  }
  void run() {
    while (step()) {
    }
  }
  bool is_null(int c) { return sqlite3_column_type(s_, c) == SQLITE_NULL; }
  std::string text(int c) {
    const unsigned char* t = sqlite3_column_text(s_, c);
    return t ? std::string(reinterpret_cast<const char*>(t), sqlite3_column_bytes(s_, c))
             : std::string();
  }
  double real(int c) { return sqlite3_column_double(s_, c); }
  long long integer(int c) { return sqlite3_column_int64(s_, c); }
  std::optional<double> opt_real(int c) {
    return is_null(c) ? std::nullopt : std::optional<double>(real(c));
  }
  json json_or_null(int c) { return is_null(c) ? json(nullptr) : json::parse(text(c)); }

 private:
  void check(int rc) {
    if (rc != SQLITE_OK) throw StoreError(std::string("sqlite bind: ") + sqlite3_errmsg(db_));
  }
  sqlite3* db_;
  sqlite3_stmt* s_;
};

double system_now() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

std::string random_token() {
  unsigned char b[16];
  if (RAND_bytes(b, sizeof b) != 1) throw StoreError("RAND_bytes failed");
  std::string hex;
  char h[3];
  for (unsigned char c : b) {
    std::snprintf(h, sizeof h, "%02x", c);
    hex += h;
  }
  return hex;
}

int migration_number(const std::string& name) {
  // "001_init.sql" -> 1
  std::size_t i = 0;
  int n = 0;
  while (i < name.size() && name[i] >= '0' && name[i] <= '9') n = n * 10 + (name[i++] - '0');
  if (i == 0 || i >= name.size() || name[i] != '_')
    throw StoreError("migration file name must start with a number and '_': " + name);
  return n;
}

}  // namespace

struct Store::Impl {
  Options opt;
  sqlite3* db = nullptr;
  std::map<std::string, sqlite3_stmt*> cache;

  ~Impl() {
    for (auto& [sql, s] : cache) sqlite3_finalize(s);
    if (db) sqlite3_close(db);
  }

  double now() const { return opt.clock ? opt.clock() : system_now(); }

  void exec(const std::string& sql) {
    char* err = nullptr;
    if (sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
      std::string m = err ? err : sqlite3_errmsg(db);
      sqlite3_free(err);
      throw StoreError("sqlite: " + m);
    }
  }

  Query q(const char* sql) {
    auto it = cache.find(sql);
    if (it == cache.end()) {
      sqlite3_stmt* s = nullptr;
      if (sqlite3_prepare_v3(db, sql, -1, SQLITE_PREPARE_PERSISTENT, &s, nullptr) != SQLITE_OK)
        throw StoreError(std::string("sqlite prepare: ") + sqlite3_errmsg(db) + " in: " + sql);
      it = cache.emplace(sql, s).first;
    }
    return Query(db, it->second);
  }

  // A statement without results: sql with its parameters ?1, ?2, ... bound to args in order.
  template <class... Args>
  void exec(const char* sql, const Args&... args) {
    Query s = q(sql);
    int i = 0;
    (s.bind(++i, args), ...);
    s.run();
  }

  // One write transaction: BEGIN IMMEDIATE takes the write lock up front (no upgrade deadlock).
  class Txn {
   public:
    explicit Txn(Impl& i) : i_(i) { i_.exec("BEGIN IMMEDIATE"); }
    ~Txn() {
      if (!done_) sqlite3_exec(i_.db, "ROLLBACK", nullptr, nullptr, nullptr);
    }
    void commit() {
      i_.exec("COMMIT");
      done_ = true;
    }

   private:
    Impl& i_;
    bool done_ = false;
  };

  void event(const std::string& key, const char* ev, const std::string& token,
             const std::string& owner, const std::string& detail) {
    auto s =
        q("INSERT INTO run_events (run_key, event, token, owner, detail, at) "
          "VALUES (?1, ?2, ?3, ?4, ?5, ?6)");
    s.bind(1, key).bind(2, ev);
    token.empty() ? s.bind_null(3) : s.bind(3, token);
    owner.empty() ? s.bind_null(4) : s.bind(4, owner);
    detail.empty() ? s.bind_null(5) : s.bind(5, detail);
    s.bind(6, now()).run();
  }

  // A refused result is worth a row only from a worker that once held the run (its lease was
  // lost): a token never issued for it is a forgery or a mistake, and a row per such call lets
  // anyone grow the database without limit.
  void stale_event(const std::string& key, const std::string& token, const std::string& detail) {
    auto s = q("SELECT 1 FROM run_events WHERE run_key = ?1 AND event = 'leased' AND token = ?2");
    s.bind(1, key).bind(2, token);
    if (s.step()) event(key, "stale", token, "", detail);
  }

  void migrate() {
    auto files = embedded::migration_files();
    std::sort(files.begin(), files.end());
    int latest = 0;
    for (auto& f : files) latest = std::max(latest, migration_number(f.first));
    for (auto& [name, sql] : files) {
      const int n = migration_number(name);
      Txn t(*this);
      const int v = user_version();
      if (v > latest)
        throw StoreError("database " + opt.path + " has schema version " + std::to_string(v) +
                         ", newer than this build (" + std::to_string(latest) + ")");
      if (v >= n) continue;
      exec(sql);
      exec("PRAGMA user_version = " + std::to_string(n));
      t.commit();
    }
  }

  int user_version() {
    auto s = q("PRAGMA user_version");
    return s.step() ? static_cast<int>(s.integer(0)) : 0;
  }

  long queued_count() {
    auto s = q("SELECT count(*) FROM runs WHERE status = 'queued'");
    s.step();
    return static_cast<long>(s.integer(0));
  }

  std::optional<std::string> run_status(const std::string& key) {
    auto s = q("SELECT status FROM runs WHERE key = ?1");
    s.bind(1, key);
    if (!s.step()) return std::nullopt;
    return s.text(0);
  }

  // Throws QueueFull when adding the new runs among these would exceed max_queued.
  void check_capacity(const std::vector<const RunSpec*>& runs) {
    std::set<std::string> fresh;
    for (const RunSpec* r : runs) {
      auto st = run_status(r->key);
      if (!st || *st == "cancelled") fresh.insert(r->key);
    }
    if (fresh.empty()) return;
    const long queued = queued_count();
    if (queued + static_cast<long>(fresh.size()) > opt.max_queued)
      throw QueueFull("the queue holds " + std::to_string(queued) + " runs (limit " +
                      std::to_string(opt.max_queued) + "); try again later");
  }

  enum class Enq { created, joined, cached };

  Enq enqueue(const RunSpec& r, Priority prio) {
    const int p = static_cast<int>(prio);
    const double t = now();
    std::string status;
    long long cur_prio = 0;
    {
      auto s = q("SELECT status, priority FROM runs WHERE key = ?1");
      s.bind(1, r.key);
      if (s.step()) {
        status = s.text(0);
        cur_prio = s.integer(1);
      }
    }
    if (status.empty()) {
      exec(
          "INSERT INTO runs (key, params, engine_version, status, priority, max_attempts, "
          "created_at, updated_at) VALUES (?1, ?2, ?3, 'queued', ?4, ?5, ?6, ?6)",
          r.key, r.params_json, opt.engine_version, p, opt.max_attempts, t);
      event(r.key, "enqueued", "", "", "priority " + std::to_string(p));
      return Enq::created;
    }
    if (status == "cancelled") {
      exec(
          "UPDATE runs SET status = 'queued', attempts = 0, not_before = 0, error = NULL, "
          "lease_token = NULL, lease_expires = NULL, progress = NULL, priority = ?2, "
          "updated_at = ?3 WHERE key = ?1",
          r.key, p, t);
      event(r.key, "requeued", "", "", "requested again after cancellation");
      return Enq::created;
    }
    if ((status == "queued" || status == "running") && cur_prio < p)
      exec("UPDATE runs SET priority = ?2, updated_at = ?3 WHERE key = ?1", r.key, p, t);
    return status == "done" || status == "failed" ? Enq::cached : Enq::joined;
  }

  // The point row for spec, created if new (with its point_runs); returns {id, created}.
  std::pair<long long, bool> upsert_point(const PointSpec& spec, bool interactive) {
    {
      auto s = q("SELECT id FROM points WHERE key = ?1");
      s.bind(1, spec.key);
      if (s.step()) {
        const long long id = s.integer(0);
        if (interactive)
          exec("UPDATE points SET interactive = 1 WHERE id = ?1 AND interactive = 0", id);
        return {id, false};
      }
    }
    std::string centre;
    for (const RunSpec& r : spec.runs)
      if (r.role == "center") centre = r.key;
    if (centre.empty()) throw std::invalid_argument("point " + spec.key + " has no center run");
    exec(
        "INSERT INTO points (key, mode, params, centre_run, kstar, interactive, created_at) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
        spec.key, spec.mode, spec.params_json, centre, spec.kstar, interactive ? 1 : 0, now());
    const long long id = sqlite3_last_insert_rowid(db);
    for (const RunSpec& r : spec.runs)
      exec(
          "INSERT OR IGNORE INTO point_runs (point_id, run_key, kstar, role) "
          "VALUES (?1, ?2, ?3, ?4)",
          id, r.key, r.kstar, r.role);
    return {id, true};
  }

  std::vector<RunState> point_runs(long long id) {
    std::vector<RunState> out;
    auto s =
        q("SELECT pr.run_key, pr.role, pr.kstar, r.status, r.attempts, r.progress, r.error "
          "FROM point_runs pr JOIN runs r ON r.key = pr.run_key "
          "WHERE pr.point_id = ?1 ORDER BY pr.kstar");
    s.bind(1, id);
    while (s.step()) {
      RunState r;
      r.key = s.text(0);
      r.role = s.text(1);
      r.kstar = s.real(2);
      r.status = s.text(3);
      r.attempts = static_cast<int>(s.integer(4));
      r.progress = s.json_or_null(5);
      r.error = s.text(6);
      out.push_back(std::move(r));
    }
    return out;
  }

  // a candidates column: its JSON array, [] when null or not an array
  static json candidates_of(Query& s, int col) {
    json c = s.json_or_null(col);
    return c.is_array() ? c : json::array();
  }

  std::optional<PointRecord> point_where(const char* sql, const std::function<void(Query&)>& b) {
    PointRecord p;
    {
      auto s = q(sql);
      b(s);
      if (!s.step()) return std::nullopt;
      p.id = s.integer(0);
      p.key = s.text(1);
      p.mode = s.text(2);
      p.params = json::parse(s.text(3));
      p.kstar = s.real(4);
      p.interactive = s.integer(5) != 0;
      p.classified = !s.is_null(6);
      p.regime = s.text(6);
      p.confidence = s.opt_real(7);
      p.evidence = s.json_or_null(8);
      p.candidates = candidates_of(s, 9);
      p.reason = s.text(10);
    }
    p.runs = point_runs(p.id);
    int done = 0, failed = 0, running = 0, cancelled = 0;
    for (const RunState& r : p.runs) {
      done += r.status == "done";
      running += r.status == "running";
      cancelled += r.status == "cancelled";
      if (r.status == "failed") {
        if (!failed) p.error = r.error;
        ++failed;
      }
    }
    p.status = point_status(static_cast<int>(p.runs.size()), done, failed, running, cancelled,
                            p.classified);
    return p;
  }

  static constexpr const char* kPointColumns =
      "SELECT id, key, mode, params, kstar, interactive, regime, confidence, evidence, candidates, "
      "reason FROM points ";

  std::optional<PointRecord> point_by_id(long long id) {
    static const std::string sql = std::string(kPointColumns) + "WHERE id = ?1";
    return point_where(sql.c_str(), [&](Query& s) { s.bind(1, id); });
  }
  std::optional<PointRecord> point_by_key(const std::string& key) {
    static const std::string sql = std::string(kPointColumns) + "WHERE key = ?1";
    return point_where(sql.c_str(), [&](Query& s) { s.bind(1, key); });
  }

  // Classifies the point if all its runs are done and it is not classified yet (returns
  // whether it did), then refines the maps that asked for it.
  bool maybe_classify(long long id) {
    if (!opt.classify) return false;
    std::string mode;
    {
      auto s = q("SELECT mode, regime FROM points WHERE id = ?1");
      s.bind(1, id);
      if (!s.step() || !s.is_null(1)) return false;
      mode = s.text(0);
    }
    std::vector<ClassifyRun> runs;
    {
      auto s =
          q("SELECT pr.run_key, pr.role, pr.kstar, r.status, r.summary "
            "FROM point_runs pr JOIN runs r ON r.key = pr.run_key "
            "WHERE pr.point_id = ?1 ORDER BY pr.kstar");
      s.bind(1, id);
      while (s.step()) {
        if (s.text(3) != "done") return false;
        runs.push_back({s.text(0), s.text(1), s.real(2), s.json_or_null(4)});
      }
    }
    Classification c;
    try {
      c = opt.classify(mode, runs);
    } catch (const std::exception& e) {
      c.regime = "failed";
      c.confidence.reset();
      c.evidence = json::object();
      c.candidates = json::array();
      c.reason = std::string("classification failed: ") + e.what();
    }
    q("UPDATE points SET regime = ?2, confidence = ?3, evidence = ?4, classified_at = ?5, "
      "candidates = ?6, reason = ?7 WHERE id = ?1")
        .bind(1, id)
        .bind(2, c.regime)
        .bind_opt(3, c.confidence)
        .bind(4, c.evidence.dump())
        .bind(5, now())
        .bind(6, (c.candidates.is_array() ? c.candidates : json::array()).dump())
        .bind(7, c.reason)
        .run();
    refine_maps_of(id);
    return true;
  }

  // A map point's state from its point and runs (grouped by point): id, regime, confidence,
  // evidence, run counts by status, the first failure, candidates and reason.
  static constexpr const char* kPointStateColumns =
      "p.id, p.regime, p.confidence, p.evidence, count(*), sum(r.status = 'done'), "
      "sum(r.status = 'failed'), sum(r.status = 'running'), sum(r.status = 'cancelled'), "
      "max(CASE WHEN r.status = 'failed' THEN r.error END), p.candidates, p.reason";
  static constexpr const char* kPointStateJoins =
      "JOIN points p ON p.id = mp.point_id JOIN point_runs pr ON pr.point_id = p.id "
      "JOIN runs r ON r.key = pr.run_key WHERE mp.map_id = ?1";
  static void read_point_state(Query& s, int c, MapPointState& p) {
    p.point_id = s.integer(c);
    const bool classified = !s.is_null(c + 1);
    p.regime = s.text(c + 1);
    p.confidence = s.opt_real(c + 2);
    p.evidence = s.json_or_null(c + 3);
    p.runs_total = static_cast<int>(s.integer(c + 4));
    p.runs_done = static_cast<int>(s.integer(c + 5));
    p.status = point_status(p.runs_total, p.runs_done, static_cast<int>(s.integer(c + 6)),
                            static_cast<int>(s.integer(c + 7)), static_cast<int>(s.integer(c + 8)),
                            classified);
    p.error = s.text(c + 9);
    p.candidates = candidates_of(s, c + 10);
    p.reason = s.text(c + 11);
  }

  std::optional<MapRecord> load_map(long long id) {
    MapRecord m;
    {
      auto s =
          q("SELECT id, request, mode, axis, axis_values, kstar_values, cancelled_at "
            "FROM maps WHERE id = ?1");
      s.bind(1, id);
      if (!s.step()) return std::nullopt;
      m.id = s.integer(0);
      m.request = json::parse(s.text(1));
      m.mode = s.text(2);
      m.axis = s.text(3);
      m.axis_values = json::parse(s.text(4)).get<std::vector<double>>();
      m.kstar_values = json::parse(s.text(5)).get<std::vector<double>>();
      m.cancelled = !s.is_null(6);
    }
    // grid points, then refined ones: their place, then the same point-state columns
    {
      static const std::string sql = "SELECT mp.grid_row, mp.grid_col, " +
                                     std::string(kPointStateColumns) + " FROM map_points mp " +
                                     kPointStateJoins +
                                     " GROUP BY mp.grid_row, mp.grid_col ORDER BY 1, 2";
      auto s = q(sql.c_str());
      s.bind(1, id);
      while (s.step()) {
        MapPointState p;
        p.row = static_cast<int>(s.integer(0));
        p.col = static_cast<int>(s.integer(1));
        read_point_state(s, 2, p);
        m.points.push_back(std::move(p));
      }
    }
    {
      static const std::string sql = "SELECT mp.along, mp.axis_value, mp.kstar, mp.level, " +
                                     std::string(kPointStateColumns) +
                                     " FROM map_refined_points mp " + kPointStateJoins +
                                     " GROUP BY p.id ORDER BY mp.created_at, p.id";
      auto s = q(sql.c_str());
      s.bind(1, id);
      while (s.step()) {
        RefinedPointState p;
        p.along = s.text(0);
        p.value = s.real(1);
        p.kstar = s.real(2);
        p.level = static_cast<int>(s.integer(3));
        p.row = p.col = -1;
        read_point_state(s, 4, p);
        m.refined.push_back(std::move(p));
      }
    }
    {
      auto s =
          q("SELECT count(*), coalesce(sum(status = 'done'), 0), "
            "coalesce(sum(status = 'failed'), 0) FROM runs WHERE key IN "
            "(SELECT pr.run_key FROM map_all_points mp JOIN point_runs pr "
            "ON pr.point_id = mp.point_id WHERE mp.map_id = ?1)");
      s.bind(1, id);
      s.step();
      m.runs_total = static_cast<int>(s.integer(0));
      m.runs_done = static_cast<int>(s.integer(1));
      m.runs_failed = static_cast<int>(s.integer(2));
    }
    if (m.cancelled) {
      m.status = "cancelled";
    } else {
      int done = 0, failed = 0, active = 0;
      auto count = [&](const MapPointState& p) {
        done += p.status == "done";
        failed += p.status == "failed" || p.status == "cancelled";
        active += p.status == "running" || (p.status == "queued" && p.runs_done > 0);
      };
      for (const MapPointState& p : m.points) count(p);
      for (const MapPointState& p : m.refined) count(p);
      const int n = static_cast<int>(m.points.size() + m.refined.size());
      if (done + failed == n)
        m.status = failed ? "failed" : "done";
      else
        m.status = active || done || failed ? "running" : "queued";
    }
    return m;
  }

  // Refinement (Options::refine): the midpoints each refined, live map of point `id` needs
  // now, added to the map. Recurses through maybe_classify when a midpoint's runs are cached;
  // the map's levels bound the depth.
  bool defer_refine = false;
  void refine_maps_of(long long point_id) {
    if (!opt.refine || defer_refine) return;
    std::vector<long long> maps;
    {
      auto s =
          q("SELECT DISTINCT m.id FROM map_all_points mp JOIN maps m ON m.id = mp.map_id "
            "WHERE mp.point_id = ?1 AND m.cancelled_at IS NULL "
            "AND coalesce(json_extract(m.request, '$.refine.levels'), 0) > 0");
      s.bind(1, point_id);
      while (s.step()) maps.push_back(s.integer(0));
    }
    for (long long m : maps) refine_map(m);
  }
  void refine_map(long long map_id) {
    if (!opt.refine) return;
    const std::optional<MapRecord> m = load_map(map_id);
    if (!m || m->cancelled || !m->request.is_object()) return;
    const json asked = m->request.value("refine", json());
    const json levels = asked.is_object() ? asked.value("levels", json(0)) : json(0);
    if (!levels.is_number() || levels.get<double>() <= 0) return;
    // a refinement that cannot be planned must not undo the completion that triggered it
    std::vector<RefinedPointSpec> add;
    try {
      add = opt.refine(*m);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "regimemap store: refining map %lld: %s\n", map_id, e.what());
      return;
    }
    std::vector<long long> fresh;
    for (const RefinedPointSpec& r : add) {
      for (const RunSpec& run : r.point.runs) enqueue(run, Priority::map);
      const long long pid = upsert_point(r.point, false).first;
      auto s =
          q("INSERT OR IGNORE INTO map_refined_points "
            "(map_id, point_id, along, axis_value, kstar, level, created_at) "
            "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)");
      s.bind(1, map_id).bind(2, pid).bind(3, r.along).bind(4, r.value).bind(5, r.kstar);
      s.bind(6, static_cast<long long>(r.level)).bind(7, now()).run();
      if (sqlite3_changes(db) > 0) fresh.push_back(pid);
    }
    for (long long pid : fresh) {
      if (!maybe_classify(pid)) refine_maps_of(pid);  // already classified (a shared point)
    }
  }

  double backoff(int attempts) const {
    const double b = opt.backoff_seconds * std::pow(2.0, std::max(0, attempts - 1));
    return std::min(b, opt.backoff_max_seconds);
  }

  // After a failed attempt: back to the queue after the back-off, or failed for good.
  FailResult retry_or_fail(const std::string& key, int attempts, int max_attempts,
                           const std::string& token, const std::string& owner,
                           const std::string& reason) {
    const double t = now();
    FailResult r;
    r.outcome = Outcome::ok;
    if (attempts >= max_attempts) {
      exec(
          "UPDATE runs SET status = 'failed', error = ?2, lease_expires = NULL, finished_at = ?3, "
          "updated_at = ?3 WHERE key = ?1",
          key, reason, t);
      event(key, "failed", token, owner,
            "after " + std::to_string(attempts) + " attempts: " + reason);
      r.status = "failed";
    } else {
      r.retry_at = t + backoff(attempts);
      exec(
          "UPDATE runs SET status = 'queued', error = ?2, lease_token = NULL, lease_expires = "
          "NULL, "
          "not_before = ?3, updated_at = ?4 WHERE key = ?1",
          key, reason, r.retry_at, t);
      event(key, "retry", token, owner, reason);
      r.status = "queued";
    }
    return r;
  }

  int reap_locked() {
    struct Expired {
      std::string key, token, owner;
      int attempts, max_attempts;
    };
    std::vector<Expired> ex;
    {
      auto s =
          q("SELECT key, lease_token, lease_owner, attempts, max_attempts FROM runs "
            "WHERE status = 'running' AND lease_expires < ?1");
      s.bind(1, now());
      while (s.step())
        ex.push_back({s.text(0), s.text(1), s.text(2), static_cast<int>(s.integer(3)),
                      static_cast<int>(s.integer(4))});
    }
    for (const Expired& e : ex) {
      event(e.key, "expired", e.token, e.owner, "");
      retry_or_fail(e.key, e.attempts, e.max_attempts, e.token, e.owner,
                    "lease expired: worker " + e.owner + " stopped heartbeating");
    }
    return static_cast<int>(ex.size());
  }

  // Looks up status and token of a run for a token-checked change.
  struct Held {
    bool found = false;
    std::string status, token, owner;
    int attempts = 0, max_attempts = 0;
  };
  Held held(const std::string& key) {
    Held h;
    auto s =
        q("SELECT status, lease_token, lease_owner, attempts, max_attempts FROM runs "
          "WHERE key = ?1");
    s.bind(1, key);
    if (!s.step()) return h;
    h.found = true;
    h.status = s.text(0);
    h.token = s.text(1);
    h.owner = s.text(2);
    h.attempts = static_cast<int>(s.integer(3));
    h.max_attempts = static_cast<int>(s.integer(4));
    return h;
  }

  void release_locked(const std::string& key, const std::string& token, const std::string& owner,
                      const std::string& why) {
    exec(
        "UPDATE runs SET status = 'queued', attempts = max(0, attempts - 1), not_before = 0, "
        "lease_token = NULL, lease_expires = NULL, updated_at = ?2 WHERE key = ?1",
        key, now());
    event(key, "released", token, owner, why);
  }
};

Store::Store(Options o) : impl_(std::make_unique<Impl>()) {
  Impl& i = *impl_;
  i.opt = std::move(o);
  if (i.opt.max_attempts < 1) throw std::invalid_argument("max_attempts must be >= 1");
  const std::filesystem::path parent = std::filesystem::path(i.opt.path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent);
  if (sqlite3_open_v2(i.opt.path.c_str(), &i.db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE,
                      nullptr) != SQLITE_OK) {
    const std::string m = i.db ? sqlite3_errmsg(i.db) : "out of memory";
    throw StoreError("cannot open database " + i.opt.path + ": " + m);
  }
  sqlite3_busy_timeout(i.db, i.opt.busy_timeout_ms);
  {
    auto s = i.q("PRAGMA journal_mode = WAL");
    if (!s.step() || s.text(0) != "wal")
      throw StoreError("database " + i.opt.path + " cannot use WAL mode");
  }
  i.exec("PRAGMA synchronous = FULL");
  i.exec("PRAGMA foreign_keys = ON");
  i.migrate();
}

Store::~Store() = default;

double Store::now() const {
  return impl_->now();
}
int Store::schema_version() {
  return impl_->user_version();
}
std::string Store::journal_mode() {
  auto s = impl_->q("PRAGMA journal_mode");
  return s.step() ? s.text(0) : "";
}

SubmitResult Store::submit_point(const PointSpec& spec, Priority priority) {
  Impl& i = *impl_;
  Impl::Txn t(i);
  std::vector<const RunSpec*> runs;
  for (const RunSpec& r : spec.runs) runs.push_back(&r);
  i.check_capacity(runs);
  SubmitResult res;
  for (const RunSpec& r : spec.runs) {
    switch (i.enqueue(r, priority)) {
      case Impl::Enq::created:
        ++res.runs_created;
        break;
      case Impl::Enq::joined:
        ++res.runs_joined;
        break;
      case Impl::Enq::cached:
        ++res.runs_cached;
        break;
    }
  }
  auto [id, created] = i.upsert_point(spec, priority == Priority::point);
  res.point_created = created;
  i.maybe_classify(id);
  res.point = *i.point_by_id(id);
  t.commit();
  return res;
}

Store::SubmittedRuns Store::submit_runs(const std::vector<RunSpec>& runs, Priority priority) {
  Impl& i = *impl_;
  SubmittedRuns out;
  {
    Impl::Txn t(i);
    std::vector<const RunSpec*> ptrs;
    for (const RunSpec& r : runs) ptrs.push_back(&r);
    i.check_capacity(ptrs);
    for (const RunSpec& r : runs)
      if (i.enqueue(r, priority) == Impl::Enq::created) ++out.created;
    out.runs.reserve(runs.size());
    for (const RunSpec& r : runs) out.runs.push_back(*run(r.key));  // as committed
    t.commit();
  }
  return out;
}

std::optional<PointRecord> Store::point(long long id) {
  return impl_->point_by_id(id);
}
std::optional<PointRecord> Store::point_by_key(const std::string& key) {
  return impl_->point_by_key(key);
}
std::optional<PointRecord> Store::classified_point(const std::string& key) {
  Impl& i = *impl_;
  {
    auto s = i.q("SELECT regime FROM points WHERE key = ?1");
    s.bind(1, key);
    if (!s.step() || s.is_null(0)) return std::nullopt;
  }
  return i.point_by_key(key);
}

long long Store::create_map(const MapSpec& spec) {
  const double started = begin_map(spec);
  for (std::size_t next = 0; next < spec.points.size();)
    next = add_map_points(spec, next, INFINITY);
  return finish_map(spec, started);
}

double Store::begin_map(const MapSpec& spec) {
  Impl& i = *impl_;
  if (spec.points.size() != spec.axis_values.size() * spec.kstar_values.size())
    throw std::invalid_argument("map points do not fill the grid");
  std::set<std::string> keys;
  std::vector<const RunSpec*> runs;
  for (const PointSpec& p : spec.points)
    for (const RunSpec& r : p.runs)
      if (keys.insert(r.key).second) runs.push_back(&r);
  // room for every run as if each were new: one count; only near the limit each run is looked
  // up (an exact check of 20,000 runs holds the writer for a tenth of a second)
  if (i.queued_count() + static_cast<long>(runs.size()) > i.opt.max_queued) {
    Impl::Txn t(i);
    i.check_capacity(runs);
    t.commit();
  }
  return i.now();
}

std::size_t Store::add_map_points(const MapSpec& spec, std::size_t from, double budget_seconds) {
  Impl& i = *impl_;
  const auto t0 = std::chrono::steady_clock::now();
  Impl::Txn t(i);
  i.defer_refine = true;  // the map does not exist yet; finish_map refines it
  std::size_t k = from;
  try {
    while (k < spec.points.size()) {
      const PointSpec& p = spec.points[k++];
      for (const RunSpec& r : p.runs) i.enqueue(r, Priority::map);
      i.maybe_classify(i.upsert_point(p, false).first);
      if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >=
          budget_seconds)
        break;
    }
  } catch (...) {
    i.defer_refine = false;
    throw;
  }
  i.defer_refine = false;
  t.commit();
  return k;
}

long long Store::finish_map(const MapSpec& spec, double started) {
  Impl& i = *impl_;
  Impl::Txn t(i);
  // runs of this map that a map cancelled since it began had taken away
  std::set<std::string> cancelled;
  {
    auto s = i.q("SELECT key FROM runs WHERE status = 'cancelled' AND updated_at >= ?1");
    s.bind(1, started);
    while (s.step()) cancelled.insert(s.text(0));
  }
  i.exec(
      "INSERT INTO maps (request, mode, axis, axis_values, kstar_values, created_at) "
      "VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
      spec.request_json, spec.mode, spec.axis, json(spec.axis_values).dump(),
      json(spec.kstar_values).dump(), i.now());
  const long long map_id = sqlite3_last_insert_rowid(i.db);
  const std::size_t cols = spec.kstar_values.size();
  i.defer_refine = true;  // until the grid is complete
  try {
    for (std::size_t k = 0; k < spec.points.size(); ++k) {
      const PointSpec& p = spec.points[k];
      for (const RunSpec& r : p.runs)
        if (cancelled.count(r.key)) i.enqueue(r, Priority::map);
      const long long pid = i.upsert_point(p, false).first;
      i.exec(
          "INSERT INTO map_points (map_id, grid_row, grid_col, point_id) VALUES (?1, ?2, ?3, ?4)",
          map_id, static_cast<long long>(k / cols), static_cast<long long>(k % cols), pid);
    }
  } catch (...) {
    i.defer_refine = false;
    throw;
  }
  i.defer_refine = false;
  i.refine_map(map_id);
  t.commit();
  return map_id;
}

std::optional<MapRecord> Store::map(long long id) {
  return impl_->load_map(id);
}

std::pair<long long, std::vector<MapRecord>> Store::list_maps(long long before, long limit) {
  Impl& i = *impl_;
  long long total = 0;
  {
    auto s = i.q("SELECT count(*) FROM maps");
    if (s.step()) total = s.integer(0);
  }
  std::vector<long long> ids;
  {
    auto s = i.q("SELECT id FROM maps WHERE ?1 = 0 OR id < ?1 ORDER BY id DESC LIMIT ?2");
    s.bind(1, before).bind(2, static_cast<long long>(limit));
    while (s.step()) ids.push_back(s.integer(0));
  }
  std::vector<MapRecord> out;
  for (long long id : ids)
    if (auto m = map(id)) out.push_back(std::move(*m));
  return {total, std::move(out)};
}

CancelResult Store::cancel_map(long long id) {
  Impl& i = *impl_;
  CancelResult res;
  Impl::Txn t(i);
  {
    auto s = i.q("SELECT cancelled_at FROM maps WHERE id = ?1");
    s.bind(1, id);
    if (!s.step()) return res;
    res.found = true;
    res.already = !s.is_null(0);
  }
  if (res.already) return res;
  const double now = i.now();
  i.exec("UPDATE maps SET cancelled_at = ?2 WHERE id = ?1", id, now);
  // the map's unfinished runs that no interactive point and no live map needs
  std::vector<std::pair<std::string, std::string>> victims;  // key, token
  {
    auto s =
        i.q("SELECT DISTINCT r.key, r.lease_token FROM map_all_points mp "
            "JOIN point_runs pr ON pr.point_id = mp.point_id JOIN runs r ON r.key = pr.run_key "
            "WHERE mp.map_id = ?1 AND r.status IN ('queued', 'running') AND NOT EXISTS ("
            "  SELECT 1 FROM point_runs pr2 JOIN points p2 ON p2.id = pr2.point_id "
            "  WHERE pr2.run_key = r.key AND (p2.interactive = 1 OR EXISTS ("
            "    SELECT 1 FROM map_all_points mp2 JOIN maps m2 ON m2.id = mp2.map_id "
            "    WHERE mp2.point_id = p2.id AND m2.cancelled_at IS NULL)))");
    s.bind(1, id);
    while (s.step()) victims.emplace_back(s.text(0), s.text(1));
  }
  for (auto& [key, token] : victims) {
    i.exec(
        "UPDATE runs SET status = 'cancelled', lease_expires = NULL, updated_at = ?2 "
        "WHERE key = ?1",
        key, now);
    i.event(key, "cancelled", token, "", "map " + std::to_string(id) + " cancelled");
  }
  res.runs_cancelled = static_cast<int>(victims.size());
  t.commit();
  return res;
}

CancelResult Store::cancel_runs(const std::vector<std::string>& keys, const std::string& why) {
  Impl& i = *impl_;
  CancelResult res;
  res.found = true;
  Impl::Txn t(i);
  const double now = i.now();
  for (const std::string& key : keys) {
    std::string token;
    {
      auto s =
          i.q("SELECT r.lease_token FROM runs r WHERE r.key = ?1 AND r.status IN ('queued', "
              "'running') AND NOT EXISTS ("
              "  SELECT 1 FROM point_runs pr2 JOIN points p2 ON p2.id = pr2.point_id "
              "  WHERE pr2.run_key = r.key AND (p2.interactive = 1 OR EXISTS ("
              "    SELECT 1 FROM map_all_points mp2 JOIN maps m2 ON m2.id = mp2.map_id "
              "    WHERE mp2.point_id = p2.id AND m2.cancelled_at IS NULL)))");
      s.bind(1, key);
      if (!s.step()) continue;
      token = s.text(0);
    }
    i.exec(
        "UPDATE runs SET status = 'cancelled', lease_expires = NULL, updated_at = ?2 "
        "WHERE key = ?1",
        key, now);
    i.event(key, "cancelled", token, "", why);
    ++res.runs_cancelled;
  }
  t.commit();
  return res;
}

std::optional<RunRecord> Store::run(const std::string& key) {
  auto s = impl_->q(
      "SELECT key, status, params, engine_version, error, lease_owner, h5_path, attempts, "
      "max_attempts, priority, progress, summary, created_at, started_at, finished_at, "
      "not_before FROM runs WHERE key = ?1");
  s.bind(1, key);
  if (!s.step()) return std::nullopt;
  RunRecord r;
  r.key = s.text(0);
  r.status = s.text(1);
  r.params_json = s.text(2);
  r.engine_version = s.text(3);
  r.error = s.text(4);
  r.lease_owner = s.text(5);
  r.h5_path = s.text(6);
  r.attempts = static_cast<int>(s.integer(7));
  r.max_attempts = static_cast<int>(s.integer(8));
  r.priority = static_cast<int>(s.integer(9));
  r.progress = s.json_or_null(10);
  r.summary = s.json_or_null(11);
  r.created_at = s.real(12);
  r.started_at = s.real(13);
  r.finished_at = s.real(14);
  r.not_before = s.real(15);
  return r;
}

std::optional<Lease> Store::lease(const std::string& owner, double lease_seconds,
                                  const std::string& engine_version) {
  Impl& i = *impl_;
  if (lease_seconds <= 0) lease_seconds = i.opt.lease_seconds;
  Impl::Txn t(i);
  i.reap_locked();
  const double now = i.now();
  Lease l;
  l.token = random_token();
  l.expires = now + lease_seconds;
  {
    // The claim: one statement picks the run, takes the lease and counts the attempt.
    auto s = i.q(
        "UPDATE runs SET status = 'running', attempts = attempts + 1, lease_token = ?1, "
        "lease_owner = ?2, lease_expires = ?3, started_at = ?4, updated_at = ?4, progress = NULL "
        "WHERE key = (SELECT key FROM runs WHERE status = 'queued' AND not_before <= ?4 "
        "AND (?5 = '' OR engine_version = ?5) ORDER BY priority DESC, rowid LIMIT 1) "
        "RETURNING key, params, attempts, engine_version");
    s.bind(1, l.token).bind(2, owner).bind(3, l.expires).bind(4, now).bind(5, engine_version);
    if (s.step()) {
      l.key = s.text(0);
      l.params_json = s.text(1);
      l.attempt = static_cast<int>(s.integer(2));
      l.engine_version = s.text(3);
      s.run();
    }
  }
  if (l.key.empty()) {
    t.commit();  // the reaper's changes
    return std::nullopt;
  }
  i.event(l.key, "leased", l.token, owner, "attempt " + std::to_string(l.attempt));
  t.commit();
  return l;
}

bool Store::lease_valid(const std::string& key, const std::string& token) {
  auto h = impl_->held(key);
  return h.found && h.status == "running" && h.token == token;
}

bool Store::completed_by(const std::string& key, const std::string& token) {
  auto h = impl_->held(key);
  return h.found && h.status == "done" && h.token == token;
}

Outcome Store::heartbeat(const std::string& key, const std::string& token, const json& progress,
                         double lease_seconds) {
  Impl& i = *impl_;
  if (lease_seconds <= 0) lease_seconds = i.opt.lease_seconds;
  const double now = i.now();
  i.exec(
      "UPDATE runs SET lease_expires = ?3, progress = ?4, updated_at = ?5 "
      "WHERE key = ?1 AND lease_token = ?2 AND status = 'running'",
      key, token, now + lease_seconds, progress.dump(), now);
  if (sqlite3_changes(i.db) == 1) return Outcome::ok;
  return i.held(key).found ? Outcome::stale : Outcome::not_found;
}

Outcome Store::complete(const std::string& key, const std::string& token, const json& summary,
                        const std::string& h5_path) {
  Impl& i = *impl_;
  Impl::Txn t(i);
  const Impl::Held h = i.held(key);
  if (!h.found) return Outcome::not_found;
  if (h.status == "done" && h.token == token) return Outcome::duplicate;
  if (h.status != "running" || h.token != token) {
    i.stale_event(key, token, "complete refused: run is " + h.status);
    t.commit();
    return Outcome::stale;
  }
  const double now = i.now();
  const json progress = {{"phase", "done"},
                         {"strain", summary.value("strain", json(nullptr))},
                         {"status", summary.value("status", json(nullptr))}};
  i.exec(
      "UPDATE runs SET status = 'done', summary = ?2, h5_path = ?3, error = NULL, "
      "lease_expires = NULL, progress = ?5, finished_at = ?4, updated_at = ?4 WHERE key = ?1",
      key, summary.dump(), h5_path, now, progress.dump());
  i.event(key, "completed", token, h.owner, "");
  std::vector<long long> points;
  {
    auto s = i.q("SELECT point_id FROM point_runs WHERE run_key = ?1");
    s.bind(1, key);
    while (s.step()) points.push_back(s.integer(0));
  }
  for (long long p : points) i.maybe_classify(p);
  t.commit();
  return Outcome::ok;
}

FailResult Store::fail(const std::string& key, const std::string& token,
                       const std::string& reason) {
  Impl& i = *impl_;
  Impl::Txn t(i);
  const Impl::Held h = i.held(key);
  FailResult r;
  if (!h.found) {
    r.outcome = Outcome::not_found;
    return r;
  }
  if (h.status != "running" || h.token != token) {
    i.stale_event(key, token, "fail refused: run is " + h.status);
    t.commit();
    r.outcome = Outcome::stale;
    return r;
  }
  r = i.retry_or_fail(key, h.attempts, h.max_attempts, token, h.owner, reason);
  t.commit();
  return r;
}

Outcome Store::release(const std::string& key, const std::string& token) {
  Impl& i = *impl_;
  Impl::Txn t(i);
  const Impl::Held h = i.held(key);
  if (!h.found) return Outcome::not_found;
  if (h.status != "running" || h.token != token) return Outcome::stale;
  i.release_locked(key, token, h.owner, "released by the worker");
  t.commit();
  return Outcome::ok;
}

int Store::release_owned_by(const std::string& owner_prefix) {
  Impl& i = *impl_;
  Impl::Txn t(i);
  std::vector<std::pair<std::string, std::string>> held;  // key, token
  std::vector<std::string> owners;
  {
    auto s =
        i.q("SELECT key, lease_token, lease_owner FROM runs WHERE status = 'running' "
            "AND substr(lease_owner, 1, length(?1)) = ?1");
    s.bind(1, owner_prefix);
    while (s.step()) {
      held.emplace_back(s.text(0), s.text(1));
      owners.push_back(s.text(2));
    }
  }
  for (std::size_t k = 0; k < held.size(); ++k)
    i.release_locked(held[k].first, held[k].second, owners[k], "worker stopped with the server");
  t.commit();
  return static_cast<int>(held.size());
}

int Store::reap() {
  Impl& i = *impl_;
  Impl::Txn t(i);
  const int n = i.reap_locked();
  t.commit();
  return n;
}

void Store::slurm_submitted(const std::string& job_id, int tasks, const std::string& server_url) {
  Impl& i = *impl_;
  const double now = i.now();
  i.exec("BEGIN IMMEDIATE");
  try {
    for (int t = 0; t < tasks; ++t)
      i.exec(
          "INSERT OR IGNORE INTO slurm_tasks "
          "(job_id, task, state, server_url, submitted_at, updated_at) "
          "VALUES (?1, ?2, 'PENDING', ?3, ?4, ?4)",
          job_id, t, server_url, now);
    i.exec("COMMIT");
  } catch (...) {
    i.exec("ROLLBACK");
    throw;
  }
}

namespace {
constexpr const char* kSlurmLive =
    "state NOT IN ('COMPLETED', 'FAILED', 'TIMEOUT', 'CANCELLED', "
    "'PREEMPTED', 'NODE_FAIL', 'OUT_OF_MEMORY', 'BOOT_FAIL', "
    "'DEADLINE', 'ENDED')";
}

std::vector<Store::SlurmTask> Store::slurm_live_tasks() {
  std::vector<SlurmTask> out;
  const std::string sql =
      std::string("SELECT job_id, task, state, submitted_at, server_url FROM slurm_tasks WHERE ") +
      kSlurmLive + " ORDER BY submitted_at, job_id, task";
  auto s = impl_->q(sql.c_str());
  while (s.step()) {
    SlurmTask t;
    t.job_id = s.text(0);
    t.task = static_cast<int>(s.integer(1));
    t.state = s.text(2);
    t.submitted_at = s.real(3);
    t.server_url = s.text(4);
    out.push_back(std::move(t));
  }
  return out;
}

void Store::slurm_set_state(const std::string& job_id, int task, const std::string& state) {
  impl_->exec(
      "UPDATE slurm_tasks SET state = ?3, updated_at = ?4 "
      "WHERE job_id = ?1 AND task = ?2 AND state != ?3",
      job_id, task, state, impl_->now());
}

std::map<std::string, long> Store::slurm_task_counts() {
  std::map<std::string, long> c;
  auto s = impl_->q("SELECT state, count(*) FROM slurm_tasks GROUP BY state");
  while (s.step()) c[s.text(0)] = static_cast<long>(s.integer(1));
  return c;
}

std::vector<std::string> Store::slurm_tasks_of_cancelled_runs() {
  std::vector<std::string> out;
  const std::string sql = std::string(
                              "SELECT t.job_id || '_' || t.task FROM slurm_tasks t JOIN runs r "
                              "ON r.lease_owner = 'slurm:' || t.job_id || '_' || t.task "
                              "WHERE r.status = 'cancelled' AND t.") +
                          kSlurmLive;
  auto s = impl_->q(sql.c_str());
  while (s.step()) out.push_back(s.text(0));
  return out;
}

std::map<std::string, long> Store::run_counts() {
  std::map<std::string, long> c{
      {"queued", 0}, {"running", 0}, {"done", 0}, {"failed", 0}, {"cancelled", 0}};
  auto s = impl_->q("SELECT status, count(*) FROM runs GROUP BY status");
  while (s.step()) c[s.text(0)] = static_cast<long>(s.integer(1));
  return c;
}

Outcome Store::checkpoint(const std::string& key, const std::string& token, const json& detail) {
  Impl& i = *impl_;
  auto h = i.held(key);
  if (!h.found) return Outcome::not_found;
  if (h.status != "running" || h.token != token) return Outcome::stale;
  i.event(key, "checkpoint", token, h.owner, detail.dump());
  return Outcome::ok;
}

std::optional<json> Store::last_checkpoint(const std::string& key) {
  auto s = impl_->q(
      "SELECT detail FROM run_events WHERE run_key = ?1 AND event = 'checkpoint' "
      "ORDER BY id DESC LIMIT 1");
  s.bind(1, key);
  if (!s.step()) return std::nullopt;
  return json::parse(s.text(0), nullptr, false);
}

long Store::count_events(const std::string& run_key, const std::string& event) {
  auto s = impl_->q("SELECT count(*) FROM run_events WHERE run_key = ?1 AND event = ?2");
  s.bind(1, run_key).bind(2, event);
  s.step();
  return static_cast<long>(s.integer(0));
}

long Store::active_lease_owners() {
  auto s = impl_->q("SELECT count(DISTINCT lease_owner) FROM runs WHERE status = 'running'");
  s.step();
  return static_cast<long>(s.integer(0));
}

}  // namespace regimemap::schema
