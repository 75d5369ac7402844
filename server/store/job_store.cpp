#include "store/job_store.h"

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <limits>
#include <mutex>
#include <system_error>
#include <utility>

#include <fmt/format.h>

namespace rod::server {
namespace {

namespace fs = std::filesystem;

/// The schema this code reads and writes, kept in `PRAGMA user_version`. Version 0 is a
/// fresh (empty) file; a newer version is refused, since its meaning is unknown here.
constexpr int kSchemaVersion = 4;
/// How long a statement waits for another connection's lock (say, an operator's sqlite3
/// shell) before it fails with SQLITE_BUSY, in milliseconds.
constexpr int kBusyTimeoutMs = 5000;
/// Bytes of one tile rectangle in frames.tiles: int32 x0, y0, x1, y1, little-endian.
constexpr std::size_t kRectBytes = 16;
/// read_blob() reads in chunks of this many bytes (the size is not trusted in advance).
constexpr std::size_t kReadChunkBytes = std::size_t{1} << 20;

// The schema, version 4 (version 1 lacked frames.maps, version 2 frames.extra and
// .first_tiles, version 3 frames.reach; open() upgrades them step by step). Tables keep a rowid (no WITHOUT ROWID): frame and tile rows hold
// blobs of up to megabytes, which WITHOUT ROWID tables store badly.
//  - tiles rows exist for tiles that failed but are not done yet (done = 0), so that
//    failures count across restarts; only done rows are results.
//  - tiles reference the job, not the frame plan: a replaced plan keeps finished tiles.
//  - cache_batches.seq is global arrival order (AUTOINCREMENT: never reused).
constexpr const char* kSchema = R"sql(
CREATE TABLE jobs(
  seq INTEGER PRIMARY KEY AUTOINCREMENT,
  spec BLOB NOT NULL,
  state INTEGER NOT NULL,
  error TEXT NOT NULL DEFAULT '',
  created REAL NOT NULL,
  finished REAL NOT NULL DEFAULT 0,
  leases INTEGER NOT NULL DEFAULT 0);
CREATE INDEX jobs_by_state ON jobs(state, seq);
CREATE TABLE frames(
  job INTEGER NOT NULL REFERENCES jobs(seq),
  frame_index INTEGER NOT NULL,
  width INTEGER NOT NULL,
  height INTEGER NOT NULL,
  tiles BLOB NOT NULL,
  rays BLOB NOT NULL,
  done INTEGER NOT NULL DEFAULT 0,
  exr_sha TEXT NOT NULL DEFAULT '',
  png_sha TEXT NOT NULL DEFAULT '',
  seconds REAL NOT NULL DEFAULT 0,
  maps TEXT NOT NULL DEFAULT '',
  extra BLOB NOT NULL DEFAULT x'',
  first_tiles INTEGER NOT NULL DEFAULT 0,
  reach BLOB NOT NULL DEFAULT x'',
  PRIMARY KEY(job, frame_index));
CREATE TABLE tiles(
  job INTEGER NOT NULL REFERENCES jobs(seq),
  frame_index INTEGER NOT NULL,
  tile_index INTEGER NOT NULL,
  rgb BLOB,
  worker TEXT NOT NULL DEFAULT '',
  stats TEXT NOT NULL DEFAULT '',
  failures INTEGER NOT NULL DEFAULT 0,
  done INTEGER NOT NULL DEFAULT 0,
  PRIMARY KEY(job, frame_index, tile_index));
CREATE TABLE cache_batches(
  seq INTEGER PRIMARY KEY AUTOINCREMENT,
  job INTEGER NOT NULL REFERENCES jobs(seq),
  batch BLOB NOT NULL,
  count INTEGER NOT NULL);
CREATE INDEX cache_batches_by_job ON cache_batches(job, seq);
PRAGMA user_version = 4;
)sql";

/// The upgrades, each from the version before: index v - 1 takes version v to v + 1.
/// 1 -> 2: a frame's guidance maps' blobs (`name sha256` lines). 2 -> 3: an adaptive
/// frame's second-pass rays and first-pass tile count. 3 -> 4: an adaptive frame's
/// reach counts (empty in a frame planned before: its tiles reach by their rays).
constexpr const char* kUpgrades[] = {
    R"sql(
ALTER TABLE frames ADD COLUMN maps TEXT NOT NULL DEFAULT '';
PRAGMA user_version = 2;
)sql",
    R"sql(
ALTER TABLE frames ADD COLUMN extra BLOB NOT NULL DEFAULT x'';
ALTER TABLE frames ADD COLUMN first_tiles INTEGER NOT NULL DEFAULT 0;
PRAGMA user_version = 3;
)sql",
    R"sql(
ALTER TABLE frames ADD COLUMN reach BLOB NOT NULL DEFAULT x'';
PRAGMA user_version = 4;
)sql"};
static_assert(std::size(kUpgrades) == kSchemaVersion - 1);

/// A prepared statement, finalized with its owner.
class Statement {
 public:
  Statement() = default;
  explicit Statement(sqlite3_stmt* stmt) : m_stmt(stmt) {}
  ~Statement() { sqlite3_finalize(m_stmt); }
  Statement(Statement&& o) noexcept : m_stmt(std::exchange(o.m_stmt, nullptr)) {}
  Statement& operator=(Statement&& o) noexcept {
    std::swap(m_stmt, o.m_stmt);
    return *this;
  }
  sqlite3_stmt* get() const { return m_stmt; }

 private:
  sqlite3_stmt* m_stmt = nullptr;
};

/// One use of a cached statement: binds parameters (1-based, as SQLite counts), steps,
/// reads columns (0-based), and resets the statement and its bindings when it goes out of
/// scope, so that the next use starts clean and no read lock is held longer than needed.
/// Bound buffers are SQLITE_STATIC: they must outlive the last step(), which they do as
/// every use lives inside one method call.
class Use {
 public:
  explicit Use(const Statement& s) : m_stmt(s.get()) {}
  ~Use() {
    sqlite3_reset(m_stmt);
    sqlite3_clear_bindings(m_stmt);
  }
  Use(const Use&) = delete;
  Use& operator=(const Use&) = delete;

  Use& int64(int i, std::int64_t v) { return note(sqlite3_bind_int64(m_stmt, i, v)); }
  Use& real(int i, double v) { return note(sqlite3_bind_double(m_stmt, i, v)); }
  Use& text(int i, std::string_view v) {
    // A non-null pointer even for "": a null one would bind NULL, not an empty string.
    return note(sqlite3_bind_text64(m_stmt, i, v.empty() ? "" : v.data(), v.size(), SQLITE_STATIC,
                                    SQLITE_UTF8));
  }
  Use& blob(int i, std::span<const std::uint8_t> v) {
    // sqlite3_bind_blob of zero bytes at a null pointer binds NULL; a zero-length blob
    // keeps "empty" distinct from "absent" (and satisfies NOT NULL).
    if (v.empty()) return note(sqlite3_bind_zeroblob(m_stmt, i, 0));
    return note(sqlite3_bind_blob64(m_stmt, i, v.data(), v.size(), SQLITE_STATIC));
  }
  Use& null(int i) { return note(sqlite3_bind_null(m_stmt, i)); }

  /// SQLITE_ROW, SQLITE_DONE or an error code (a failed bind comes out here).
  int step() { return m_bind_rc != SQLITE_OK ? m_bind_rc : sqlite3_step(m_stmt); }

  std::int64_t column_int64(int i) const { return sqlite3_column_int64(m_stmt, i); }
  double column_real(int i) const { return sqlite3_column_double(m_stmt, i); }
  std::string column_text(int i) const {
    const auto* p = sqlite3_column_text(m_stmt, i);  // before _bytes (SQLite's rule)
    const int n = sqlite3_column_bytes(m_stmt, i);
    return p ? std::string(reinterpret_cast<const char*>(p), std::size_t(n)) : std::string{};
  }
  std::vector<std::uint8_t> column_blob(int i) const {
    const auto* p = static_cast<const std::uint8_t*>(sqlite3_column_blob(m_stmt, i));
    const int n = sqlite3_column_bytes(m_stmt, i);
    return p ? std::vector<std::uint8_t>(p, p + n) : std::vector<std::uint8_t>{};
  }

 private:
  Use& note(int rc) {
    if (m_bind_rc == SQLITE_OK) m_bind_rc = rc;
    return *this;
  }
  sqlite3_stmt* m_stmt;
  int m_bind_rc = SQLITE_OK;
};

bool is_sha256_hex(std::string_view s) {
  const auto hex = [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); };
  return s.size() == 64 && std::all_of(s.begin(), s.end(), hex);
}

/// The hash as it may appear in a message: clipped, so that a megabyte of junk is not echoed.
std::string shown(std::string_view s) {
  return s.size() <= 80 ? std::string(s) : fmt::format("{}...", s.substr(0, 80));
}

tl::unexpected<Error> bad_hash(std::string_view sha256) {
  return fail(ErrorCode::invalid_input,
              fmt::format("blob hash \"{}\": {} characters, expected 64 lower-case hex digits",
                          shown(sha256), sha256.size()));
}

tl::unexpected<Error> job_not_found(std::string_view job_id) {
  return fail(ErrorCode::not_found, fmt::format("job \"{}\" not found", shown(job_id)));
}

/// "j" + seq, strictly: seq is a positive decimal without sign or leading zero, so that
/// every seq has exactly one id ("j01" and "j1" do not both name job 1).
std::optional<std::int64_t> parse_job_id(std::string_view id) {
  if (id.size() < 2 || id[0] != 'j' || id[1] < '1' || id[1] > '9') return std::nullopt;
  std::int64_t seq = 0;
  const char* end = id.data() + id.size();
  const auto [ptr, ec] = std::from_chars(id.data() + 1, end, seq);
  if (ec != std::errc{} || ptr != end) return std::nullopt;
  return seq;
}

std::string job_id_of(std::int64_t seq) { return fmt::format("j{}", seq); }

void put_le(std::vector<std::uint8_t>& out, std::uint32_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}

std::uint32_t get_le(const std::uint8_t* p, int bytes) {
  std::uint32_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= std::uint32_t{p[i]} << (8 * i);
  return v;
}

std::vector<std::uint8_t> encode_rects(const std::vector<PixelRect>& rects) {
  std::vector<std::uint8_t> out;
  out.reserve(rects.size() * kRectBytes);
  for (const PixelRect& r : rects) {
    for (const int v : {r.x0, r.y0, r.x1, r.y1}) put_le(out, static_cast<std::uint32_t>(v), 4);
  }
  return out;
}

std::vector<PixelRect> decode_rects(const std::vector<std::uint8_t>& bytes) {
  std::vector<PixelRect> rects(bytes.size() / kRectBytes);
  for (std::size_t i = 0; i < rects.size(); ++i) {
    const std::uint8_t* p = bytes.data() + i * kRectBytes;
    rects[i] = PixelRect{static_cast<int>(get_le(p, 4)), static_cast<int>(get_le(p + 4, 4)),
                         static_cast<int>(get_le(p + 8, 4)), static_cast<int>(get_le(p + 12, 4))};
  }
  return rects;
}

std::vector<std::uint8_t> encode_rays(const std::vector<std::uint16_t>& rays) {
  std::vector<std::uint8_t> out;
  out.reserve(rays.size() * 2);
  for (const std::uint16_t v : rays) put_le(out, v, 2);
  return out;
}

std::vector<std::uint16_t> decode_rays(const std::vector<std::uint8_t>& bytes) {
  std::vector<std::uint16_t> rays(bytes.size() / 2);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    rays[i] = static_cast<std::uint16_t>(get_le(&bytes[2 * i], 2));
  }
  return rays;
}

/// A frame's guidance maps as `name sha256` lines.
std::string encode_maps(const std::vector<StoredFile>& maps) {
  std::string out;
  for (const StoredFile& m : maps) out += m.name + ' ' + m.sha256 + '\n';
  return out;
}

Expected<std::vector<StoredFile>> decode_maps(std::string_view text) {
  std::vector<StoredFile> out;
  while (!text.empty()) {
    const auto end = text.find('\n');
    if (end == std::string_view::npos) return fail(ErrorCode::invalid_input, "a line without its end");
    const std::string_view line = text.substr(0, end);
    text.remove_prefix(end + 1);
    const auto space = line.find(' ');
    const std::string_view name = line.substr(0, space == std::string_view::npos ? 0 : space);
    if (space == std::string_view::npos || space == 0 || !is_sha256_hex(line.substr(space + 1)) ||
        name.find('/') != std::string_view::npos || name.find("..") != std::string_view::npos)
      return fail(ErrorCode::invalid_input, fmt::format("\"{}\" is not `name sha256`", line.substr(0, 200)));
    out.push_back({std::string(name), std::string(line.substr(space + 1))});
  }
  return out;
}

/// A name in `folder` no other writer uses at the same time: process id and a counter.
fs::path temporary_name(const fs::path& folder) {
  static std::atomic<unsigned> counter{0};
  return folder / fmt::format(".tmp-{}-{}", ::getpid(), counter.fetch_add(1));
}

}  // namespace

struct JobStore::Impl {
  fs::path dir, db_file, blob_dir;
  sqlite3* db = nullptr;
  /// `rod.lock`, held with flock() while the store is open: one scheduler per store. The
  /// kernel drops it with the process, so a scheduler killed with kill -9 leaves no lock.
  int lock_fd = -1;
  /// Guards `db` and every statement (one connection; SQLite's locking is not relied on).
  std::mutex mutex;
  /// Makes "exists? then rename into place" one step for this process's blob writers.
  std::mutex blob_mutex;

  Statement begin, commit, rollback;
  Statement job_exists, insert_job, update_job_state, add_leases, select_job, select_jobs, select_unfinished;
  Statement upsert_frame, set_frame_done, select_frames;
  Statement upsert_tile, select_tiles, drop_pixels, add_failure;
  Statement insert_batch, select_batches;

  ~Impl() {
    // Statements first: sqlite3_close refuses a connection with live statements.
    for (Statement* s : {&begin, &commit, &rollback, &job_exists, &insert_job, &update_job_state,
                         &add_leases, &select_job, &select_jobs, &select_unfinished, &upsert_frame,
                         &set_frame_done, &select_frames, &upsert_tile, &select_tiles,
                         &drop_pixels, &add_failure, &insert_batch, &select_batches}) {
      *s = Statement{};
    }
    sqlite3_close(db);  // the last connection checkpoints the WAL and removes it
    if (lock_fd >= 0) ::close(lock_fd);
  }

  /// Takes `rod.lock`, or says which process holds it.
  Expected<void> lock() {
    const fs::path file = dir / "rod.lock";
    lock_fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock_fd < 0) return fail(ErrorCode::io, fmt::format("{}: cannot open: {}", file.string(), std::strerror(errno)));
    if (::flock(lock_fd, LOCK_EX | LOCK_NB) != 0) {
      if (errno != EWOULDBLOCK) return fail(ErrorCode::io, fmt::format("{}: cannot lock: {}", file.string(), std::strerror(errno)));
      char pid[32] = {};
      const ssize_t n = ::pread(lock_fd, pid, sizeof pid - 1, 0);
      const std::string holder = n > 0 ? std::string(pid, std::size_t(n)) : std::string("?");
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: the store is in use by another scheduler (process {}); give another --store",
                              dir.string(), holder.substr(0, holder.find('\n'))));
    }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(lock_fd, 0) != 0 || ::pwrite(lock_fd, pid.data(), pid.size(), 0) != ssize_t(pid.size()))
      return fail(ErrorCode::io, fmt::format("{}: cannot write: {}", file.string(), std::strerror(errno)));
    return {};
  }

  /// io: what failed, with SQLite's own message.
  tl::unexpected<Error> sql_error(std::string_view what) const {
    return fail(ErrorCode::io,
                fmt::format("{}: {}: {}", db_file.string(), what, sqlite3_errmsg(db)));
  }

  Expected<void> exec(const char* sql, std::string_view what) {
    char* message = nullptr;
    if (sqlite3_exec(db, sql, nullptr, nullptr, &message) != SQLITE_OK) {
      const std::string text = message ? message : sqlite3_errmsg(db);
      sqlite3_free(message);
      return fail(ErrorCode::io, fmt::format("{}: {}: {}", db_file.string(), what, text));
    }
    return {};
  }

  Expected<void> prepare(Statement& s, const char* sql) {
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v3(db, sql, -1, SQLITE_PREPARE_PERSISTENT, &stmt, nullptr) != SQLITE_OK) {
      // The schema said version 1 but a table or column is missing: not a store of ours.
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: not a RoD job store (schema version {}): {}", db_file.string(),
                              kSchemaVersion, sqlite3_errmsg(db)));
    }
    s = Statement(stmt);
    return {};
  }

  Expected<void> prepare_all() {
    struct Entry {
      Statement* stmt;
      const char* sql;
    };
    const Entry entries[] = {
        {&begin, "BEGIN IMMEDIATE"},
        {&commit, "COMMIT"},
        {&rollback, "ROLLBACK"},
        {&job_exists, "SELECT 1 FROM jobs WHERE seq = ?1"},
        {&insert_job,
         "INSERT INTO jobs(spec, state, error, created, finished) VALUES(?1, ?2, '', ?3, 0)"},
        {&update_job_state, "UPDATE jobs SET state = ?2, error = ?3, finished = ?4 WHERE seq = ?1"},
        {&add_leases, "UPDATE jobs SET leases = leases + ?2 WHERE seq = ?1"},
        {&select_job, "SELECT seq, spec, state, error, created, finished, leases FROM jobs WHERE seq = ?1"},
        {&select_jobs,
         "SELECT seq, spec, state, error, created, finished, leases FROM jobs ORDER BY seq DESC LIMIT ?1"},
        {&select_unfinished,
         "SELECT seq, spec, state, error, created, finished, leases FROM jobs WHERE state IN (?1, ?2) "
         "ORDER BY seq ASC"},
        {&upsert_frame,
         "INSERT INTO frames(job, frame_index, width, height, tiles, rays, done, exr_sha, "
         "png_sha, seconds, maps, extra, first_tiles, reach) "
         "VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14) "
         "ON CONFLICT(job, frame_index) DO UPDATE SET width = excluded.width, "
         "height = excluded.height, tiles = excluded.tiles, rays = excluded.rays, "
         "done = excluded.done, exr_sha = excluded.exr_sha, png_sha = excluded.png_sha, "
         "seconds = excluded.seconds, maps = excluded.maps, extra = excluded.extra, "
         "first_tiles = excluded.first_tiles, reach = excluded.reach"},
        {&set_frame_done,
         "UPDATE frames SET done = 1, exr_sha = ?3, png_sha = ?4, seconds = ?5 "
         "WHERE job = ?1 AND frame_index = ?2"},
        {&select_frames,
         "SELECT frame_index, width, height, tiles, rays, done, exr_sha, png_sha, seconds, maps, extra, "
         "first_tiles, reach FROM frames WHERE job = ?1 ORDER BY frame_index"},
        // A row that is done keeps its first result: the update's WHERE makes the
        // duplicate a no-op, which sqlite3_changes() then reports as 0.
        {&upsert_tile,
         "INSERT INTO tiles(job, frame_index, tile_index, rgb, worker, stats, failures, done) "
         "VALUES(?1, ?2, ?3, ?4, ?5, ?6, 0, 1) "
         "ON CONFLICT(job, frame_index, tile_index) DO UPDATE SET rgb = excluded.rgb, "
         "worker = excluded.worker, stats = excluded.stats, done = 1 WHERE tiles.done = 0"},
        {&select_tiles,
         "SELECT frame_index, tile_index, CASE WHEN ?3 THEN rgb END, worker, stats FROM tiles "
         "WHERE job = ?1 AND frame_index = ?2 AND done = 1 ORDER BY tile_index"},
        {&drop_pixels, "UPDATE tiles SET rgb = NULL WHERE job = ?1 AND frame_index = ?2"},
        {&add_failure,
         "INSERT INTO tiles(job, frame_index, tile_index, rgb, failures, done) "
         "VALUES(?1, ?2, ?3, NULL, 1, 0) "
         "ON CONFLICT(job, frame_index, tile_index) DO UPDATE SET failures = tiles.failures + 1 "
         "RETURNING failures"},
        {&insert_batch, "INSERT INTO cache_batches(job, batch, count) VALUES(?1, ?2, ?3)"},
        {&select_batches, "SELECT batch FROM cache_batches WHERE job = ?1 ORDER BY seq"},
    };
    for (const Entry& e : entries) {
      if (auto ok = prepare(*e.stmt, e.sql); !ok) return ok;
    }
    return {};
  }

  /// The seq of an existing job. Errors: not_found (malformed or unknown id), io.
  /// Called with `mutex` held.
  Expected<std::int64_t> job_seq(std::string_view job_id) {
    const auto seq = parse_job_id(job_id);
    if (!seq) return job_not_found(job_id);
    Use q(job_exists);
    const int rc = q.int64(1, *seq).step();
    if (rc == SQLITE_DONE) return job_not_found(job_id);
    if (rc != SQLITE_ROW) return sql_error(fmt::format("looking up job {}", job_id));
    return *seq;
  }

  /// The job in the current row (columns as in select_job).
  Expected<StoredJob> job_row(const Use& q) const {
    StoredJob j;
    j.seq = q.column_int64(0);
    j.id = job_id_of(j.seq);
    j.spec = q.column_blob(1);
    const std::int64_t state = q.column_int64(2);
    if (state < int(StoredJobState::queued) || state > int(StoredJobState::cancelled)) {
      return fail(ErrorCode::invalid_input, fmt::format("{}: job {}: state {}, expected 1..5",
                                                        db_file.string(), j.id, state));
    }
    j.state = static_cast<StoredJobState>(state);
    j.error = q.column_text(3);
    j.created_s = q.column_real(4);
    j.finished_s = q.column_real(5);
    j.leases = q.column_int64(6);
    return j;
  }

  /// Every job the statement's rows give.
  Expected<std::vector<StoredJob>> job_rows(Use& q, std::string_view what) const {
    std::vector<StoredJob> out;
    int rc;
    while ((rc = q.step()) == SQLITE_ROW) {
      auto j = job_row(q);
      if (!j) return tl::unexpected(j.error());
      out.push_back(std::move(*j));
    }
    if (rc != SQLITE_DONE) return sql_error(what);
    return out;
  }

  /// Moves the finished temporary `temp` to `final` unless a blob is there already (then
  /// `temp` is removed). True when `temp` became the blob.
  Expected<bool> install(const fs::path& temp, const fs::path& final) {
    std::error_code ec;
    std::lock_guard lock(blob_mutex);
    if (fs::exists(final, ec)) {
      fs::remove(temp, ec);
      return false;
    }
    fs::rename(temp, final, ec);
    if (ec) {
      std::error_code ignored;
      fs::remove(temp, ignored);
      return fail(ErrorCode::io, fmt::format("{}: cannot rename into place: {}", final.string(),
                                             ec.message()));
    }
    return true;
  }

  /// Creates blobs/<first two hex digits>/ for `final`.
  Expected<void> make_shard(const fs::path& final) {
    std::error_code ec;
    fs::create_directories(final.parent_path(), ec);
    if (ec) {
      return fail(ErrorCode::io, fmt::format("{}: cannot create: {}", final.parent_path().string(),
                                             ec.message()));
    }
    return {};
  }

  /// Rolls back unless committed (any early return inside a transaction).
  class Transaction {
   public:
    explicit Transaction(Impl& impl) : m_impl(impl) {}
    ~Transaction() {
      // An I/O error or a full disk may have rolled back already (autocommit is on again).
      if (m_active && !sqlite3_get_autocommit(m_impl.db)) {
        Use q(m_impl.rollback);
        q.step();
      }
    }
    Transaction(const Transaction&) = delete;
    Transaction& operator=(const Transaction&) = delete;

    Expected<void> begin() {
      Use q(m_impl.begin);
      if (q.step() != SQLITE_DONE) return m_impl.sql_error("BEGIN IMMEDIATE");
      m_active = true;
      return {};
    }
    Expected<void> commit() {
      Use q(m_impl.commit);
      if (q.step() != SQLITE_DONE) return m_impl.sql_error("COMMIT");
      m_active = false;
      return {};
    }

   private:
    Impl& m_impl;
    bool m_active = false;
  };
};

JobStore::JobStore(std::unique_ptr<Impl> impl) : m_impl(std::move(impl)) {}
JobStore::~JobStore() = default;

Expected<std::unique_ptr<JobStore>> JobStore::open(const fs::path& dir) {
  auto impl = std::make_unique<Impl>();
  impl->dir = dir;
  impl->db_file = dir / "rod.sqlite";
  impl->blob_dir = dir / "blobs";
  std::error_code ec;
  fs::create_directories(impl->blob_dir, ec);
  if (ec) {
    return fail(ErrorCode::io,
                fmt::format("{}: cannot create: {}", impl->blob_dir.string(), ec.message()));
  }
  if (auto locked = impl->lock(); !locked) return tl::unexpected(locked.error());

  // NOMUTEX: the connection is used under Impl::mutex only.
  const int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX;
  const int open_rc = sqlite3_open_v2(impl->db_file.c_str(), &impl->db, flags, nullptr);
  if (open_rc != SQLITE_OK) {
    // Even a failed open may give a handle (for its message); ~Impl closes it.
    const char* why = impl->db ? sqlite3_errmsg(impl->db) : sqlite3_errstr(open_rc);
    return fail(ErrorCode::io, fmt::format("{}: cannot open: {}", impl->db_file.string(), why));
  }
  sqlite3_extended_result_codes(impl->db, 1);
  // Only this process opens the file (rod.lock), so SQLite may keep its locks from the
  // first transaction on rather than take and drop them with fcntl() in every one: the
  // farm's dispatch rate rose by about 15 % (bench/README.md). In WAL mode that also means
  // no -shm file. Set before the first read, as SQLite requires.
  if (auto ok = impl->exec("PRAGMA locking_mode = EXCLUSIVE", "setting locking_mode"); !ok) {
    return tl::unexpected(ok.error());
  }
  if (auto ok = impl->exec(fmt::format("PRAGMA busy_timeout = {}", kBusyTimeoutMs).c_str(),
                           "setting busy_timeout");
      !ok) {
    return tl::unexpected(ok.error());
  }

  // The first read of the file: garbage shows here, as SQLITE_NOTADB.
  const auto read_version = [&]() -> Expected<int> {
    sqlite3_stmt* raw = nullptr;
    int rc = sqlite3_prepare_v2(impl->db, "PRAGMA user_version", -1, &raw, nullptr);
    Statement s(raw);
    if (rc == SQLITE_OK) rc = sqlite3_step(s.get());
    if (rc == SQLITE_ROW) return static_cast<int>(sqlite3_column_int64(s.get(), 0));
    if ((rc & 0xff) == SQLITE_NOTADB || (rc & 0xff) == SQLITE_CORRUPT) {
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: not a RoD job store: {}", impl->db_file.string(),
                              sqlite3_errstr(rc)));
    }
    return fail(ErrorCode::io, fmt::format("{}: cannot read the schema version: {}",
                                           impl->db_file.string(), sqlite3_errmsg(impl->db)));
  };
  auto version = read_version();
  if (!version) return tl::unexpected(version.error());
  if (*version > kSchemaVersion || *version < 0) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: schema version {}, expected at most {} (written by a newer "
                            "rod-server?)",
                            impl->db_file.string(), *version, kSchemaVersion));
  }

  {
    // journal_mode answers with the mode it got; anything but "wal" (a file system that
    // refuses it) is an error rather than a store without WAL's guarantees.
    sqlite3_stmt* raw = nullptr;
    int rc = sqlite3_prepare_v2(impl->db, "PRAGMA journal_mode = WAL", -1, &raw, nullptr);
    Statement s(raw);
    if (rc == SQLITE_OK) rc = sqlite3_step(s.get());
    if (rc != SQLITE_ROW) return impl->sql_error("setting journal_mode = WAL");
    const auto* mode = reinterpret_cast<const char*>(sqlite3_column_text(s.get(), 0));
    if (!mode || std::strcmp(mode, "wal") != 0) {
      return fail(ErrorCode::io, fmt::format("{}: journal_mode is \"{}\", expected \"wal\"",
                                             impl->db_file.string(), mode ? mode : ""));
    }
  }
  // NORMAL in WAL mode: a commit survives a killed process; only a power cut may lose the
  // last commits (never corrupts).
  if (auto ok = impl->exec("PRAGMA synchronous = NORMAL", "setting synchronous"); !ok) {
    return tl::unexpected(ok.error());
  }
  if (auto ok = impl->exec("PRAGMA foreign_keys = ON", "setting foreign_keys"); !ok) {
    return tl::unexpected(ok.error());
  }

  if (*version == 0) {
    // Create the schema under the write lock (rod.lock already keeps other processes out).
    if (auto ok = impl->exec("BEGIN IMMEDIATE", "BEGIN IMMEDIATE"); !ok) {
      return tl::unexpected(ok.error());
    }
    auto again = read_version();
    Expected<void> created;
    if (!again) {
      created = tl::unexpected(again.error());
    } else if (*again == 0) {
      // Version 0 with tables: some other program's database, not an empty file.
      sqlite3_stmt* raw = nullptr;
      int rc =
          sqlite3_prepare_v2(impl->db, "SELECT count(*) FROM sqlite_schema", -1, &raw, nullptr);
      Statement s(raw);
      if (rc == SQLITE_OK) rc = sqlite3_step(s.get());
      if (rc != SQLITE_ROW) {
        created = impl->sql_error("reading the schema");
      } else if (const auto objects = sqlite3_column_int64(s.get(), 0); objects != 0) {
        created = fail(ErrorCode::invalid_input,
                       fmt::format("{}: not a RoD job store: schema version 0 with {} tables or "
                                   "indexes, expected an empty file",
                                   impl->db_file.string(), objects));
      } else {
        created = impl->exec(kSchema, "creating the schema");
      }
    }
    if (created) created = impl->exec("COMMIT", "COMMIT");
    if (!created) {
      if (!sqlite3_get_autocommit(impl->db)) {
        sqlite3_exec(impl->db, "ROLLBACK", nullptr, nullptr, nullptr);
      }
      return tl::unexpected(created.error());
    }
  }
  if (*version >= 1 && *version < kSchemaVersion) {
    // Under the write lock, as above: another process may be upgrading the same store.
    if (auto ok = impl->exec("BEGIN IMMEDIATE", "BEGIN IMMEDIATE"); !ok) return tl::unexpected(ok.error());
    auto again = read_version();
    Expected<void> upgraded;
    if (!again) upgraded = tl::unexpected(again.error());
    for (int v = again ? *again : kSchemaVersion; upgraded && v >= 1 && v < kSchemaVersion; ++v)
      upgraded = impl->exec(kUpgrades[v - 1], fmt::format("upgrading the schema from version {}", v));
    if (upgraded) upgraded = impl->exec("COMMIT", "COMMIT");
    if (!upgraded) {
      if (!sqlite3_get_autocommit(impl->db)) sqlite3_exec(impl->db, "ROLLBACK", nullptr, nullptr, nullptr);
      return tl::unexpected(upgraded.error());
    }
  }
  if (auto ok = impl->prepare_all(); !ok) return tl::unexpected(ok.error());
  return std::unique_ptr<JobStore>(new JobStore(std::move(impl)));
}

// --- blobs ---

fs::path JobStore::blob_path(std::string_view sha256) const {
  // An invalid hash has no place: an empty path, never one outside blobs/.
  if (!is_sha256_hex(sha256)) return {};
  return m_impl->blob_dir / std::string(sha256.substr(0, 2)) / std::string(sha256);
}

bool JobStore::has_blob(std::string_view sha256) const {
  if (!is_sha256_hex(sha256)) return false;
  std::error_code ec;
  return fs::is_regular_file(blob_path(sha256), ec);
}

Expected<bool> JobStore::put_blob(std::string_view sha256, std::span<const std::uint8_t> bytes) {
  if (!is_sha256_hex(sha256)) return bad_hash(sha256);
  if (has_blob(sha256)) return false;  // spares writing a copy that would be thrown away
  const fs::path final = blob_path(sha256);
  if (auto ok = m_impl->make_shard(final); !ok) return tl::unexpected(ok.error());

  // Temporary in blobs/ (same file system as every shard, so the rename is atomic). No
  // fsync: a blob lost to a power cut is one the client uploads again.
  const fs::path temp = temporary_name(m_impl->blob_dir);
  std::FILE* f = std::fopen(temp.c_str(), "wbx");  // "x": never reuse someone's file
  if (!f) {
    return fail(ErrorCode::io,
                fmt::format("{}: cannot create: {}", temp.string(), std::strerror(errno)));
  }
  bool ok = bytes.empty() || std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  int saved = ok ? 0 : errno;
  if (std::fclose(f) != 0 && ok) {
    ok = false;
    saved = errno;
  }
  if (!ok) {
    std::error_code ec;
    fs::remove(temp, ec);
    return fail(ErrorCode::io,
                fmt::format("{}: write failed: {}", temp.string(), std::strerror(saved)));
  }
  return m_impl->install(temp, final);
}

Expected<bool> JobStore::adopt_blob(std::string_view sha256, const fs::path& file) {
  if (!is_sha256_hex(sha256)) return bad_hash(sha256);
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) {
    return fail(ErrorCode::io, fmt::format("{}: cannot adopt as blob {}: not a regular file",
                                           file.string(), sha256));
  }
  const fs::path final = blob_path(sha256);
  if (auto ok = m_impl->make_shard(final); !ok) return tl::unexpected(ok.error());
  {
    std::lock_guard lock(m_impl->blob_mutex);
    if (fs::exists(final, ec)) {
      fs::remove(file, ec);  // the same content is stored: the move is complete either way
      return false;
    }
    fs::rename(file, final, ec);
    if (!ec) return true;
    if (ec != std::errc::cross_device_link) {
      return fail(ErrorCode::io, fmt::format("{}: cannot move to {}: {}", file.string(),
                                             final.string(), ec.message()));
    }
  }
  // Another file system: copy beside the blobs (outside the lock: it may take long), then
  // install as put_blob does, and only then remove the original.
  const fs::path temp = temporary_name(m_impl->blob_dir);
  fs::copy_file(file, temp, fs::copy_options::none, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(temp, ignored);
    return fail(ErrorCode::io, fmt::format("{}: cannot copy to {}: {}", file.string(),
                                           temp.string(), ec.message()));
  }
  auto installed = m_impl->install(temp, final);
  if (installed) fs::remove(file, ec);
  return installed;
}

Expected<std::vector<std::uint8_t>> JobStore::read_blob(std::string_view sha256) const {
  if (!is_sha256_hex(sha256)) return bad_hash(sha256);
  const fs::path file = blob_path(sha256);
  std::FILE* f = std::fopen(file.c_str(), "rb");
  if (!f) {
    if (errno == ENOENT) {
      return fail(ErrorCode::not_found, fmt::format("blob {} not found", sha256));
    }
    return fail(ErrorCode::io,
                fmt::format("{}: cannot open: {}", file.string(), std::strerror(errno)));
  }
  std::vector<std::uint8_t> out;
  std::size_t used = 0;
  for (;;) {
    out.resize(used + kReadChunkBytes);
    const std::size_t n = std::fread(out.data() + used, 1, kReadChunkBytes, f);
    used += n;
    if (n < kReadChunkBytes) break;
  }
  const bool failed = std::ferror(f) != 0;
  const int saved = errno;
  std::fclose(f);
  if (failed) {
    return fail(ErrorCode::io,
                fmt::format("{}: read failed: {}", file.string(), std::strerror(saved)));
  }
  out.resize(used);
  return out;
}

// --- jobs ---

Expected<StoredJob> JobStore::create_job(std::span<const std::uint8_t> spec, double created_s,
                                         std::span<const CacheBatchRow> cache_batches) {
  std::lock_guard lock(m_impl->mutex);
  Impl::Transaction tx(*m_impl);
  if (auto ok = tx.begin(); !ok) return tl::unexpected(ok.error());
  {
    Use q(m_impl->insert_job);
    q.blob(1, spec).int64(2, int(StoredJobState::queued)).real(3, created_s);
    if (q.step() != SQLITE_DONE) return m_impl->sql_error("creating a job");
  }
  const std::int64_t seq = sqlite3_last_insert_rowid(m_impl->db);
  for (const CacheBatchRow& b : cache_batches) {
    Use q(m_impl->insert_batch);
    if (q.int64(1, seq).blob(2, b.batch).int64(3, b.count).step() != SQLITE_DONE)
      return m_impl->sql_error("storing the cache seed of a new job");
  }
  if (auto ok = tx.commit(); !ok) return tl::unexpected(ok.error());
  StoredJob j;
  j.seq = seq;
  j.id = job_id_of(j.seq);
  j.spec.assign(spec.begin(), spec.end());
  j.state = StoredJobState::queued;
  j.created_s = created_s;
  return j;
}

Expected<void> JobStore::set_job_state(std::string_view job_id, StoredJobState state,
                                       std::string_view error, double finished_s) {
  const auto seq = parse_job_id(job_id);
  if (!seq) return job_not_found(job_id);
  std::lock_guard lock(m_impl->mutex);
  Use q(m_impl->update_job_state);
  q.int64(1, *seq).int64(2, int(state)).text(3, error).real(4, finished_s);
  if (q.step() != SQLITE_DONE) {
    return m_impl->sql_error(fmt::format("setting the state of job {}", job_id));
  }
  if (sqlite3_changes(m_impl->db) == 0) return job_not_found(job_id);
  return {};
}

Expected<void> JobStore::add_job_leases(std::string_view job_id, std::int64_t count) {
  const auto seq = parse_job_id(job_id);
  if (!seq) return job_not_found(job_id);
  std::lock_guard lock(m_impl->mutex);
  Use q(m_impl->add_leases);
  q.int64(1, *seq).int64(2, count);
  if (q.step() != SQLITE_DONE) return m_impl->sql_error(fmt::format("counting the leases of job {}", job_id));
  if (sqlite3_changes(m_impl->db) == 0) return job_not_found(job_id);
  return {};
}

Expected<StoredJob> JobStore::job(std::string_view job_id) const {
  const auto seq = parse_job_id(job_id);
  if (!seq) return job_not_found(job_id);
  std::lock_guard lock(m_impl->mutex);
  Use q(m_impl->select_job);
  const int rc = q.int64(1, *seq).step();
  if (rc == SQLITE_DONE) return job_not_found(job_id);
  if (rc != SQLITE_ROW) return m_impl->sql_error(fmt::format("reading job {}", job_id));
  return m_impl->job_row(q);
}

Expected<std::vector<StoredJob>> JobStore::jobs(std::size_t limit) const {
  // LIMIT takes a signed 64-bit count (negative: no limit); clamp instead of wrapping.
  const auto max = static_cast<std::size_t>(std::numeric_limits<std::int64_t>::max());
  const auto n = static_cast<std::int64_t>(std::min(limit, max));
  std::lock_guard lock(m_impl->mutex);
  Use q(m_impl->select_jobs);
  q.int64(1, n);
  return m_impl->job_rows(q, "listing jobs");
}

Expected<std::vector<StoredJob>> JobStore::unfinished_jobs() const {
  std::lock_guard lock(m_impl->mutex);
  Use q(m_impl->select_unfinished);
  q.int64(1, int(StoredJobState::queued)).int64(2, int(StoredJobState::running));
  return m_impl->job_rows(q, "listing unfinished jobs");
}

// --- frames ---

Expected<void> JobStore::put_frame_plan(std::string_view job_id, const StoredFrame& frame) {
  if (frame.index < 0 || frame.width < 0 || frame.height < 0) {
    return fail(ErrorCode::invalid_input,
                fmt::format("job {} frame {}: index and size {}x{} must not be negative",
                            shown(job_id), frame.index, frame.width, frame.height));
  }
  const auto pixels =
      static_cast<std::size_t>(frame.width) * static_cast<std::size_t>(frame.height);
  if (!frame.rays.empty() && frame.rays.size() != pixels) {
    return fail(ErrorCode::invalid_input,
                fmt::format("job {} frame {}: {} rays-per-pixel values, expected 0 or {} ({}x{})",
                            shown(job_id), frame.index, frame.rays.size(), pixels, frame.width,
                            frame.height));
  }
  if ((!frame.extra.empty() && frame.extra.size() != pixels) || frame.first_tiles < 0 ||
      std::size_t(frame.first_tiles) > frame.tiles.size() ||
      ((frame.first_tiles > 0 || !frame.extra.empty()) && frame.rays.empty())) {
    return fail(ErrorCode::invalid_input,
                fmt::format("job {} frame {}: {} second-pass values and {} first-pass tiles of {}", shown(job_id),
                            frame.index, frame.extra.size(), frame.first_tiles, frame.tiles.size()));
  }
  if (!frame.reach.empty() && frame.reach.size() != pixels) {
    return fail(ErrorCode::invalid_input, fmt::format("job {} frame {}: {} reach counts, expected 0 or {}",
                                                      shown(job_id), frame.index, frame.reach.size(), pixels));
  }
  const std::vector<std::uint8_t> tiles = encode_rects(frame.tiles);
  const std::vector<std::uint8_t> rays = encode_rays(frame.rays);
  const std::vector<std::uint8_t> extra = encode_rays(frame.extra);
  const std::vector<std::uint8_t> reach = encode_rays(frame.reach);
  const std::string maps = encode_maps(frame.maps);  // bound SQLITE_STATIC: must outlive the step
  std::lock_guard lock(m_impl->mutex);
  const auto seq = m_impl->job_seq(job_id);
  if (!seq) return tl::unexpected(seq.error());
  Use q(m_impl->upsert_frame);
  q.int64(1, *seq).int64(2, frame.index).int64(3, frame.width).int64(4, frame.height);
  q.blob(5, tiles).blob(6, rays).int64(7, frame.done ? 1 : 0).text(8, frame.exr_sha);
  q.text(9, frame.png_sha).real(10, frame.seconds).text(11, maps);
  q.blob(12, extra).int64(13, frame.first_tiles).blob(14, reach);
  if (q.step() != SQLITE_DONE) {
    return m_impl->sql_error(
        fmt::format("storing the plan of job {} frame {}", job_id, frame.index));
  }
  return {};
}

Expected<void> JobStore::set_frame_done(std::string_view job_id, int frame_index,
                                        std::string_view exr_sha, std::string_view png_sha,
                                        double seconds) {
  std::lock_guard lock(m_impl->mutex);
  const auto seq = m_impl->job_seq(job_id);
  if (!seq) return tl::unexpected(seq.error());
  Use q(m_impl->set_frame_done);
  q.int64(1, *seq).int64(2, frame_index).text(3, exr_sha).text(4, png_sha).real(5, seconds);
  if (q.step() != SQLITE_DONE) {
    return m_impl->sql_error(fmt::format("marking job {} frame {} done", job_id, frame_index));
  }
  if (sqlite3_changes(m_impl->db) == 0) {
    return fail(ErrorCode::not_found,
                fmt::format("job {} frame {}: no plan stored", job_id, frame_index));
  }
  return {};
}

Expected<std::vector<StoredFrame>> JobStore::frames(std::string_view job_id) const {
  std::lock_guard lock(m_impl->mutex);
  const auto seq = m_impl->job_seq(job_id);
  if (!seq) return tl::unexpected(seq.error());
  Use q(m_impl->select_frames);
  q.int64(1, *seq);
  std::vector<StoredFrame> out;
  int rc;
  while ((rc = q.step()) == SQLITE_ROW) {
    StoredFrame f;
    f.index = static_cast<int>(q.column_int64(0));
    f.width = static_cast<int>(q.column_int64(1));
    f.height = static_cast<int>(q.column_int64(2));
    const std::vector<std::uint8_t> tiles = q.column_blob(3);
    const std::vector<std::uint8_t> rays = q.column_blob(4);
    const auto pixels = static_cast<std::size_t>(f.width) * static_cast<std::size_t>(f.height);
    if (tiles.size() % kRectBytes != 0 || (!rays.empty() && rays.size() != 2 * pixels)) {
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: job {} frame {}: {} tile bytes and {} ray bytes, expected a "
                              "multiple of {} and 0 or {}",
                              m_impl->db_file.string(), job_id, f.index, tiles.size(), rays.size(),
                              kRectBytes, 2 * pixels));
    }
    f.tiles = decode_rects(tiles);
    f.rays = decode_rays(rays);
    f.done = q.column_int64(5) != 0;
    f.exr_sha = q.column_text(6);
    f.png_sha = q.column_text(7);
    f.seconds = q.column_real(8);
    auto maps = decode_maps(q.column_text(9));
    if (!maps) {
      return fail(ErrorCode::invalid_input, fmt::format("{}: job {} frame {}: maps: {}", m_impl->db_file.string(),
                                                        job_id, f.index, maps.error().message));
    }
    f.maps = std::move(*maps);
    const std::vector<std::uint8_t> extra = q.column_blob(10);
    f.first_tiles = static_cast<int>(q.column_int64(11));
    if ((!extra.empty() && extra.size() != 2 * pixels) || f.first_tiles < 0 ||
        std::size_t(f.first_tiles) > f.tiles.size() || ((f.first_tiles > 0 || !extra.empty()) && rays.empty())) {
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: job {} frame {}: {} second-pass bytes and {} first-pass tiles of {}",
                              m_impl->db_file.string(), job_id, f.index, extra.size(), f.first_tiles, f.tiles.size()));
    }
    f.extra = decode_rays(extra);
    const std::vector<std::uint8_t> reach = q.column_blob(12);
    if (!reach.empty() && reach.size() != 2 * pixels) {
      return fail(ErrorCode::invalid_input, fmt::format("{}: job {} frame {}: {} reach bytes, expected 0 or {}",
                                                        m_impl->db_file.string(), job_id, f.index, reach.size(),
                                                        2 * pixels));
    }
    f.reach = decode_rays(reach);
    out.push_back(std::move(f));
  }
  if (rc != SQLITE_DONE) {
    return m_impl->sql_error(fmt::format("reading the frames of job {}", job_id));
  }
  return out;
}

// --- tiles ---

Expected<std::vector<bool>> JobStore::put_tiles(std::string_view job_id,
                                                std::span<const StoredTile> tiles) {
  for (const StoredTile& t : tiles) {
    if (t.frame_index < 0 || t.tile_index < 0) {
      return fail(ErrorCode::invalid_input,
                  fmt::format("job {}: tile {} of frame {}: negative index", shown(job_id),
                              t.tile_index, t.frame_index));
    }
  }
  std::lock_guard lock(m_impl->mutex);
  Impl::Transaction tx(*m_impl);
  if (auto ok = tx.begin(); !ok) return tl::unexpected(ok.error());
  const auto seq = m_impl->job_seq(job_id);
  if (!seq) return tl::unexpected(seq.error());
  std::vector<bool> fresh;
  fresh.reserve(tiles.size());
  for (const StoredTile& t : tiles) {
    Use q(m_impl->upsert_tile);
    q.int64(1, *seq).int64(2, t.frame_index).int64(3, t.tile_index);
    q.blob(4, t.rgb).text(5, t.worker).text(6, t.stats_json);
    if (q.step() != SQLITE_DONE) {
      return m_impl->sql_error(fmt::format("storing job {} frame {} tile {}", job_id, t.frame_index,
                                           t.tile_index));
    }
    fresh.push_back(sqlite3_changes(m_impl->db) != 0);
  }
  if (auto ok = tx.commit(); !ok) return tl::unexpected(ok.error());
  return fresh;
}

Expected<std::vector<StoredTile>> JobStore::tiles(std::string_view job_id, int frame_index,
                                                  bool with_pixels) const {
  std::lock_guard lock(m_impl->mutex);
  const auto seq = m_impl->job_seq(job_id);
  if (!seq) return tl::unexpected(seq.error());
  Use q(m_impl->select_tiles);
  q.int64(1, *seq).int64(2, frame_index).int64(3, with_pixels ? 1 : 0);
  std::vector<StoredTile> out;
  int rc;
  while ((rc = q.step()) == SQLITE_ROW) {
    StoredTile t;
    t.frame_index = static_cast<int>(q.column_int64(0));
    t.tile_index = static_cast<int>(q.column_int64(1));
    t.rgb = q.column_blob(2);
    t.worker = q.column_text(3);
    t.stats_json = q.column_text(4);
    out.push_back(std::move(t));
  }
  if (rc != SQLITE_DONE) {
    return m_impl->sql_error(
        fmt::format("reading the tiles of job {} frame {}", job_id, frame_index));
  }
  return out;
}

Expected<void> JobStore::drop_tile_pixels(std::string_view job_id, int frame_index) {
  std::lock_guard lock(m_impl->mutex);
  const auto seq = m_impl->job_seq(job_id);
  if (!seq) return tl::unexpected(seq.error());
  Use q(m_impl->drop_pixels);
  if (q.int64(1, *seq).int64(2, frame_index).step() != SQLITE_DONE) {
    return m_impl->sql_error(
        fmt::format("dropping the pixels of job {} frame {}", job_id, frame_index));
  }
  return {};
}

Expected<int> JobStore::add_tile_failure(std::string_view job_id, int frame_index, int tile_index) {
  std::lock_guard lock(m_impl->mutex);
  const auto seq = m_impl->job_seq(job_id);
  if (!seq) return tl::unexpected(seq.error());
  Use q(m_impl->add_failure);
  const int rc = q.int64(1, *seq).int64(2, frame_index).int64(3, tile_index).step();
  if (rc != SQLITE_ROW) {
    return m_impl->sql_error(fmt::format("counting a failure of job {} frame {} tile {}", job_id,
                                         frame_index, tile_index));
  }
  const auto failures = static_cast<int>(q.column_int64(0));
  // RETURNING's statement is complete only once stepped to the end.
  if (q.step() != SQLITE_DONE) {
    return m_impl->sql_error(fmt::format("counting a failure of job {} frame {} tile {}", job_id,
                                         frame_index, tile_index));
  }
  return failures;
}

// --- the job's irradiance cache ---

Expected<void> JobStore::append_cache_batch(std::string_view job_id,
                                            std::span<const std::uint8_t> batch,
                                            std::uint32_t count) {
  std::lock_guard lock(m_impl->mutex);
  const auto seq = m_impl->job_seq(job_id);
  if (!seq) return tl::unexpected(seq.error());
  Use q(m_impl->insert_batch);
  if (q.int64(1, *seq).blob(2, batch).int64(3, count).step() != SQLITE_DONE) {
    return m_impl->sql_error(fmt::format("appending a cache batch to job {}", job_id));
  }
  return {};
}

Expected<std::vector<std::vector<std::uint8_t>>> JobStore::cache_batches(
    std::string_view job_id) const {
  std::lock_guard lock(m_impl->mutex);
  const auto seq = m_impl->job_seq(job_id);
  if (!seq) return tl::unexpected(seq.error());
  Use q(m_impl->select_batches);
  q.int64(1, *seq);
  std::vector<std::vector<std::uint8_t>> out;
  int rc;
  while ((rc = q.step()) == SQLITE_ROW) out.push_back(q.column_blob(0));
  if (rc != SQLITE_DONE) {
    return m_impl->sql_error(fmt::format("reading the cache batches of job {}", job_id));
  }
  return out;
}

}  // namespace rod::server
