#pragma once
/// The scheduler's state (internal to server/scheduler/): jobs, frames, tiles, leases and
/// workers, and Scheduler::Impl, which scheduler_impl.cpp implements (dispatch, planning,
/// group commit, the cache hub, assembly) and scheduler.cpp uses for the public API.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include "scheduler/frame_assembly.h"
#include "scheduler/frame_planner.h"
#include "scheduler/scheduler.h"

namespace rod::server {
namespace detail {

namespace v1 = rod::v1;

using Clock = std::chrono::steady_clock;

inline double unix_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

inline google::protobuf::Timestamp timestamp(double unix_s) {
  google::protobuf::Timestamp t;
  t.set_seconds(std::int64_t(unix_s));
  t.set_nanos(int((unix_s - double(std::int64_t(unix_s))) * 1e9));
  return t;
}

inline v1::JobState to_proto(StoredJobState s) {
  switch (s) {
    case StoredJobState::queued: return v1::JOB_STATE_QUEUED;
    case StoredJobState::running: return v1::JOB_STATE_RUNNING;
    case StoredJobState::done: return v1::JOB_STATE_DONE;
    case StoredJobState::failed: return v1::JOB_STATE_FAILED;
    case StoredJobState::cancelled: return v1::JOB_STATE_CANCELLED;
  }
  return v1::JOB_STATE_UNSPECIFIED;
}

inline bool ended(StoredJobState s) {
  return s == StoredJobState::done || s == StoredJobState::failed || s == StoredJobState::cancelled;
}

enum class TileState : std::uint8_t { pending, leased, done };

struct Tile {
  TileState state = TileState::pending;
  std::vector<std::uint64_t> leases;  ///< active leases (two while a duplicate runs)
  Clock::time_point leased_at;
  bool duplicated = false;            ///< a duplicate was handed out once
};

struct Frame {
  bool planned = false, assembled = false, assembling = false;
  StoredFrame plan;                   ///< tiles and rays (pixels are in the store)
  std::vector<Tile> tiles;
  std::deque<int> pending;
  int done = 0;
  bool started = false;
  double first_lease_unix = 0;
  double seconds_planning = 0, seconds_assembly = 0;  ///< the scheduler's own work (this run)
};

struct Job {
  std::string id;
  std::int64_t seq = 0;
  std::shared_ptr<const v1::JobSpec> spec;
  farm::JobSettings settings;
  v1::CacheMode mode = v1::CACHE_MODE_NONE;
  StoredJobState state = StoredJobState::queued;
  std::string error;
  double created = 0, finished = 0;
  std::vector<Frame> frames;
  int frames_done = 0;
  std::uint64_t rendered_twice = 0;
  /// Leases of this job granted since this scheduler started (a restarted one counts
  /// only what it had to hand out again), and of those, duplicates.
  std::uint64_t leases = 0, duplicate_leases = 0;
  /// Leases over every run: those stored before this run, and this run's not stored yet.
  std::uint64_t leases_stored = 0, leases_unsaved = 0;
  std::vector<std::shared_ptr<JobEventQueue>> watchers;
  /// The job's cache: batches in arrival order, who sent each, and per worker the number
  /// of batches it has been sent or has sent (its cursor).
  std::vector<std::shared_ptr<const std::string>> batches;
  std::vector<std::string> batch_from;
  std::uint64_t cache_records = 0;
  /// Appends a serialised batch of `count` records that `from` sent ("": no worker, a
  /// stored or -af batch, which every worker is sent).
  void add_batch(std::string bytes, std::string from, std::uint64_t count) {
    batches.push_back(std::make_shared<const std::string>(std::move(bytes)));
    batch_from.push_back(std::move(from));
    cache_records += count;
  }
  std::map<std::string, std::size_t> cursor;
  /// Workers that forgot the job (and its cache): their next records include their own.
  std::set<std::string> forgot;
  /// Shared: the planner thread keeps it alive while it plans without the lock, even if
  /// the job ends meanwhile.
  std::shared_ptr<FramePlanner> planner;
  int next_plan = 0;                  ///< first frame not planned yet
};

struct Lease {
  std::uint64_t id = 0;
  std::string worker;
  Job* job = nullptr;
  int frame = 0, tile = 0;
  Clock::time_point deadline;
  bool duplicate = false;
};

struct Worker {
  std::string id;
  std::string hello_id;      ///< as the worker named itself (id may carry a #N suffix)
  std::string peer_address;  ///< its CachePeerService (distributed mode), or ""
  WorkerOutbox outbox;
  std::uint32_t wanted = 0;
  std::set<std::uint64_t> leases;
  std::set<std::string> jobs_seen;
  int failures = 0;
  bool set_aside = false;
  bool told_to_flush = false;  ///< sent FlushRecords since its last lease
};

/// Messages to send once the lock is released.
using Outgoing = std::vector<std::pair<WorkerOutbox, v1::SchedulerMessage>>;

struct Task {
  enum class Kind { plan, second_pass, assemble } kind;
  std::string job;
  int frame = 0;
};

}  // namespace detail

struct Scheduler::Impl {
  using Job = detail::Job;
  using Frame = detail::Frame;
  using Tile = detail::Tile;
  using Lease = detail::Lease;
  using Worker = detail::Worker;
  using Task = detail::Task;
  using Outgoing = detail::Outgoing;
  using Clock = detail::Clock;
  JobStore& store;
  SchedulerOptions options;
  std::filesystem::path work_dir;

  mutable std::mutex mutex;
  std::condition_variable idle;
  std::map<std::int64_t, std::unique_ptr<Job>> jobs;  ///< by seq: dispatch is first come, first served
  std::unordered_map<std::string, Job*> by_id;
  std::unordered_map<std::uint64_t, Lease> leases;
  std::map<std::string, Worker> workers;
  /// Failed tiles per worker id, kept across reconnects: a worker set aside stays aside.
  std::map<std::string, int> failures_by_worker;
  std::uint64_t next_lease = 1;
  SchedulerCounters counters;

  std::mutex task_mutex;
  std::condition_variable task_ready;   ///< the planner's (one waiter: notify_one is enough)
  std::condition_variable reaper_wake;  ///< the reaper's, only for stopping
  std::deque<Task> tasks;
  bool stopping = false;
  std::thread planner_thread, reaper_thread;

  Impl(JobStore& s, SchedulerOptions o, std::filesystem::path w)
      : store(s), options(std::move(o)), work_dir(std::move(w)) {}

  // ---- events ----
  v1::JobStatus status_locked(const Job& job) const;

  void publish_locked(Job& job, const v1::JobEvent& event);

  void publish_status_locked(Job& job);

  /// Ends a job (failed or cancelled): withdraws its leases from the workers.
  void end_job_locked(Job& job, StoredJobState state, const std::string& error, Outgoing& out);

  void cancel_lease_locked(const Lease& lease, const std::string& reason, Outgoing& out);

  // ---- dispatch ----
  /// The next tile for `worker`: the oldest job's earliest pending tile. When nothing is
  /// pending anywhere: none for a worker that holds leases (it asked ahead); for an idle
  /// one, a lease taken back from a worker that holds it ready (take_back_locked), else a
  /// duplicate of the longest-running tile that has only one lease (held by another worker).
  bool pick_locked(const Worker& worker, Job*& job_out, int& frame_out, int& tile_out, bool& duplicate,
                   Outgoing& out);
  /// Takes back, for `thief` (idle), a lease that another worker holds ready and has not
  /// begun; its tile is pending again. False when there is none.
  bool take_back_locked(const Worker& thief, Outgoing& out);

  void dispatch_locked(Outgoing& out);

  void grant_locked(Worker& worker, Job& job, int f, int t, bool duplicate, Outgoing& out);

  /// What a worker new to a job gets: the job, its peers (distributed mode; the others
  /// hear of it), and every record the job has, so that it starts warm.
  /// Returns how many cache batches it queued for the worker (after the introduction).
  std::uint32_t introduce_locked(Worker& worker, Job& job, v1::JobForWorker& j, Outgoing& out);

  /// Sends the two oldest unended jobs to `worker` to load while it waits, unless it has
  /// them (the scene load then is not on a frame's critical path).
  void prepare_locked(Worker& worker, Outgoing& out);

  /// The peer addresses of the job's workers other than `except`.
  std::vector<std::string> peers_locked(const Job& job, const std::string& except) const;

  /// Tells the job's workers (but `except`) who their peers are now.
  void announce_peers_locked(const Job& job, const std::string& except, Outgoing& out);

  /// Every batch of the job the worker has not been sent and did not send; how many.
  std::uint32_t send_batches_locked(Worker& worker, Job& job, Outgoing& out);

  /// Takes a lease back: its tile returns to the front of its frame's queue unless it is
  /// done or another lease of it still runs.
  void release_locked(const Lease& lease);

  /// Delivers `out` to the workers' outboxes; with the lock held (see WorkerOutbox).
  void send(Outgoing& out);

  // ---- group commit of results ----
  struct Commit {
    std::string job_id;
    StoredTile tile;
  };
  std::mutex commit_mutex;
  std::condition_variable commit_ready;
  std::deque<Commit> commits;
  bool commit_stopping = false;
  std::thread committer_thread;

  void committer_loop();

  void commit_batch(std::deque<Commit>& batch);

  /// A tile failed on worker `w`: counted against both; the job fails when the tile has
  /// failed max_tile_failures times, the worker is set aside after max_worker_failures.
  void count_failure_locked(Worker& w, Job& job, const Lease& lease, const std::string& reason, Outgoing& out);

  /// Stores the leases counted since the last call (outside the lock: a SQLite write).
  void save_leases(const std::string& job_id);

  /// A tile's result has been committed (`fresh`: it was the first), or not (error).
  void apply_commit_locked(Job& job, const StoredTile& tile, const Expected<bool>& fresh, Outgoing& out);

  // ---- background work ----
  void push_task(Task task);

  void planner_loop();

  /// Plans the job's next frame, then queues the one after (so that assembly and other
  /// jobs' plans interleave with a long job's).
  void plan_next(const std::string& job_id);

  void install_plan_locked(Job& job, StoredFrame plan, const std::vector<StoredTile>& done_tiles);

  /// Sends the worker FlushRecords (its buffered records, however few), once until its
  /// next lease.
  void tell_to_flush_locked(Worker& worker, Outgoing& out);

  /// A frame whose tiles are all done: assembled, or (adaptive, first pass) its second
  /// pass planned.
  void queue_assembly_locked(Job& job, Frame& frame);

  /// Plans an adaptive frame's second pass from its first pass's tiles (planner thread).
  void plan_second_pass(const std::string& job_id, int index);

  void assemble(const std::string& job_id, int index);

  PreviewSettings preview_settings(const Job& job, int index) const;

  void reaper_loop();

  void expire();

  /// Fills `queue` with the job's state so far and subscribes it; false when the job is
  /// not in memory (ended in an earlier run).
  bool snapshot(const std::string& job_id, const std::shared_ptr<JobEventQueue>& queue);

  static void fill_tile_done(v1::TileDone& done, const Frame& frame, int f, int t);

  Job* job_or_null(const std::string& id) const;

  /// Adds a stored or new job to memory; queues its planning.
  Job& add_job_locked(const StoredJob& stored, std::shared_ptr<const v1::JobSpec> spec, farm::JobSettings settings);
};

}  // namespace rod::server
