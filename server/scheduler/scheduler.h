#pragma once
/// The scheduler's logic, apart from gRPC: jobs, frames, tiles and leases; demand-driven
/// dispatch; lease expiry; duplicates of slow tiles at the end of a frame; the job's
/// irradiance cache (centralised mode's hub); frame assembly; job events. Durable through
/// JobStore: a scheduler opened on the store of one that was killed resumes its jobs and
/// keeps every tile that was committed.
///
/// Threads: any method may be called from any thread (gRPC handler threads). One mutex
/// guards the in-memory state; the store is written outside it. Two threads of its own:
/// the planner (guidance pass and tiles of each frame, then frame assembly) and the
/// reaper (expired leases).
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include "farm/job_settings.h"
#include "rod/core/expected.h"
#include "rod/v1/render_service.pb.h"
#include "rod/v1/worker_service.pb.h"
#include "store/job_store.h"

namespace rod::server {

struct SchedulerOptions {
  double lease_seconds = 30;       ///< a lease not renewed within this goes back to the queue
  double heartbeat_seconds = 5;    ///< what workers are told to renew at
  int max_tile_failures = 3;       ///< a tile that fails this often fails its job
  int max_worker_failures = 3;     ///< a worker whose tiles fail this often gets no more leases
  bool duplicate_slow_tiles = true;
  farm::JobLimits limits;
};

/// Where a connected worker's messages go: the rpc layer queues them for its stream.
/// Called with the scheduler's lock held, so that a worker's messages leave in the order
/// the scheduler decided them (a lease from one thread once overtook the cache records
/// that another had sent before it); must not block, nor call the scheduler.
using WorkerOutbox = std::function<void(rod::v1::SchedulerMessage&&)>;

/// What a watcher receives; `done` after the job's last event.
struct JobEventQueue {
  std::mutex mutex;
  std::condition_variable ready;
  std::deque<rod::v1::JobEvent> events;
  bool done = false;
  bool previews = false;
};

/// A result file of a job.
struct ResultFile {
  std::string name;                 ///< "frame_0001.exr"
  std::filesystem::path path;       ///< in the blob store
  std::vector<std::uint8_t> bytes;  ///< when not a blob (stats.json)
};

/// Scheduler counters (for the bench and the logs).
struct SchedulerCounters {
  std::uint64_t leases = 0, results = 0, duplicates_leased = 0, results_twice = 0;
  std::uint64_t leases_expired = 0, leases_released = 0, tile_failures = 0;
  std::uint64_t leases_taken_back = 0;  ///< held ready by a busy worker, given to an idle one
};

class Scheduler {
 public:
  /// Opens the scheduler on `store`, resuming its unfinished jobs. `work_dir` holds the
  /// bundles the planner unpacks. Errors: the store cannot be read.
  [[nodiscard]] static Expected<std::unique_ptr<Scheduler>> open(JobStore& store, SchedulerOptions options,
                                                                 std::filesystem::path work_dir);
  ~Scheduler();
  Scheduler(const Scheduler&) = delete;
  Scheduler& operator=(const Scheduler&) = delete;

  // --- clients ---
  /// Checks, stores and queues a job. Errors: invalid_input / limit_exceeded naming the
  /// field; not_found for a bundle file that was not uploaded.
  [[nodiscard]] Expected<std::string> submit(const rod::v1::JobSpec& spec);
  [[nodiscard]] Expected<rod::v1::JobStatus> status(const std::string& job_id) const;
  [[nodiscard]] Expected<rod::v1::JobSpec> spec(const std::string& job_id) const;
  std::vector<rod::v1::JobStatus> list(std::size_t limit) const;
  /// Errors: not_found; invalid_input (as FAILED_PRECONDITION) when the job has ended.
  [[nodiscard]] Expected<rod::v1::JobStatus> cancel(const std::string& job_id);
  /// A queue that first holds the job's state so far, then its live events.
  [[nodiscard]] Expected<std::shared_ptr<JobEventQueue>> watch(const std::string& job_id, bool previews);
  void unwatch(const std::string& job_id, const std::shared_ptr<JobEventQueue>& queue);
  /// The result files of finished frames (all, or one) with their guidance maps, then
  /// stats.json, then with `cache_records` the job's records as one batch (cache.rodb).
  /// Errors: not_found (job, or that frame not finished).
  [[nodiscard]] Expected<std::vector<ResultFile>> results(const std::string& job_id, std::optional<int> frame_index,
                                                          bool cache_records = false) const;

  // --- workers ---
  /// A worker said hello; its messages go to `outbox` until worker_gone(), the Welcome
  /// first (also returned). A worker id already connected is given a suffix.
  rod::v1::Welcome connect(const rod::v1::Hello& hello, WorkerOutbox outbox);
  /// The stream ended: its leases go back to the queue at once.
  void worker_gone(const std::string& worker_id);
  /// The worker can take `slots` more tiles; leases go to its outbox as work exists.
  void request_work(const std::string& worker_id, std::uint32_t slots);
  /// Errors: not_found (a lease taken back or never given), invalid_input (wrong pixel count); a duplicate of a
  /// finished tile is not an error (counted in tiles_rendered_twice).
  [[nodiscard]] Expected<void> complete(const std::string& worker_id, const rod::v1::TileResult& result);
  void fail(const std::string& worker_id, const rod::v1::TileFailure& failure);
  void renew(const std::string& worker_id, const rod::v1::Heartbeat& heartbeat);
  /// Stores the worker's records with the job (so that new workers and later frames
  /// start warm); centralised mode also sends it every record it has not seen
  /// (distributed mode: its peers sent those). Errors: invalid_input (a batch that does
  /// not parse, a job the worker has no lease for).
  [[nodiscard]] Expected<void> share_records(const std::string& worker_id, const rod::v1::CacheBatch& batch);

  SchedulerCounters counters() const;
  /// Workers connected now (rod farm waits for its own before it submits).
  std::size_t workers_connected() const;
  /// Blocks until every job has ended or `timeout` passes; true when all ended.
  bool wait_idle(std::chrono::milliseconds timeout);

  struct Impl;

 private:
  explicit Scheduler(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> m_impl;
};

}  // namespace rod::server
