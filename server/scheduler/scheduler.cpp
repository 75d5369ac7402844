#include "scheduler/scheduler.h"

#include <algorithm>
#include <atomic>
#include <set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "farm/sha256.h"
#include "rod/cache/record_io.h"
#include "rod/core/log.h"
#include "scheduler/frame_assembly.h"
#include "scheduler/frame_planner.h"

namespace rod::server {
namespace {

namespace v1 = rod::v1;
using Clock = std::chrono::steady_clock;

double unix_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

google::protobuf::Timestamp timestamp(double unix_s) {
  google::protobuf::Timestamp t;
  t.set_seconds(std::int64_t(unix_s));
  t.set_nanos(int((unix_s - double(std::int64_t(unix_s))) * 1e9));
  return t;
}

v1::JobState to_proto(StoredJobState s) {
  switch (s) {
    case StoredJobState::queued: return v1::JOB_STATE_QUEUED;
    case StoredJobState::running: return v1::JOB_STATE_RUNNING;
    case StoredJobState::done: return v1::JOB_STATE_DONE;
    case StoredJobState::failed: return v1::JOB_STATE_FAILED;
    case StoredJobState::cancelled: return v1::JOB_STATE_CANCELLED;
  }
  return v1::JOB_STATE_UNSPECIFIED;
}

bool ended(StoredJobState s) {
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
  std::map<std::string, std::size_t> cursor;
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
};

/// Messages to send once the lock is released.
using Outgoing = std::vector<std::pair<WorkerOutbox, v1::SchedulerMessage>>;

struct Task {
  enum class Kind { plan, assemble } kind;
  std::string job;
  int frame = 0;
};

}  // namespace

struct Scheduler::Impl {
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
  v1::JobStatus status_locked(const Job& job) const {
    v1::JobStatus s;
    s.set_job_id(job.id);
    s.set_name(job.spec->name());
    s.set_state(to_proto(job.state));
    s.set_error(job.error);
    s.set_frames(std::uint32_t(job.frames.size()));
    s.set_frames_done(std::uint32_t(job.frames_done));
    std::uint64_t tiles = 0, done = 0;
    for (const Frame& f : job.frames) {
      tiles += f.tiles.size();
      done += std::uint64_t(f.done);
    }
    s.set_tiles(tiles);
    s.set_tiles_done(done);
    s.set_tiles_rendered_twice(job.rendered_twice);
    *s.mutable_created() = timestamp(job.created);
    if (job.finished > 0) *s.mutable_finished() = timestamp(job.finished);
    s.set_cache_records(job.cache_records);
    s.set_tiles_leased(job.leases_stored + job.leases_unsaved);
    return s;
  }

  void publish_locked(Job& job, const v1::JobEvent& event) {
    for (auto& w : job.watchers) {
      std::lock_guard lock(w->mutex);
      w->events.push_back(event);
      if (!w->previews && event.has_tile()) w->events.back().mutable_tile()->clear_preview_rgb8();
      w->ready.notify_all();
    }
  }

  void publish_status_locked(Job& job) {
    v1::JobEvent e;
    *e.mutable_status() = status_locked(job);
    publish_locked(job, e);
    if (ended(job.state)) {
      for (auto& w : job.watchers) {
        std::lock_guard lock(w->mutex);
        w->done = true;
        w->ready.notify_all();
      }
      job.watchers.clear();
      idle.notify_all();
    }
  }

  /// Ends a job (failed or cancelled): withdraws its leases from the workers.
  void end_job_locked(Job& job, StoredJobState state, const std::string& error, Outgoing& out) {
    job.state = state;
    job.error = error;
    job.finished = unix_now();
    if (auto ok = store.set_job_state(job.id, state, error, job.finished); !ok)
      logger()->error("job {}: cannot store its state: {}", job.id, ok.error().message);
    for (auto it = leases.begin(); it != leases.end();) {
      if (it->second.job != &job) {
        ++it;
        continue;
      }
      cancel_lease_locked(it->second, state == StoredJobState::cancelled ? "job cancelled" : "job failed", out);
      it = leases.erase(it);
    }
    job.planner.reset();
    publish_status_locked(job);
  }

  void cancel_lease_locked(const Lease& lease, const std::string& reason, Outgoing& out) {
    auto w = workers.find(lease.worker);
    if (w == workers.end()) return;
    w->second.leases.erase(lease.id);
    v1::SchedulerMessage m;
    m.mutable_cancel()->set_lease_id(lease.id);
    m.mutable_cancel()->set_reason(reason);
    out.emplace_back(w->second.outbox, std::move(m));
  }

  // ---- dispatch ----
  /// The next tile for `worker`: the oldest job's earliest pending tile; when nothing is
  /// pending anywhere, a duplicate of the longest-running tile that has only one lease
  /// (held by another worker).
  bool pick_locked(const Worker& worker, Job*& job_out, int& frame_out, int& tile_out, bool& duplicate) {
    for (auto& [seq, job] : jobs) {
      if (ended(job->state)) continue;
      for (std::size_t f = 0; f < job->frames.size(); ++f) {
        Frame& frame = job->frames[f];
        if (!frame.planned || frame.assembled) continue;
        while (!frame.pending.empty()) {
          const int t = frame.pending.front();
          frame.pending.pop_front();
          if (frame.tiles[std::size_t(t)].state != TileState::pending) continue;
          job_out = job.get();
          frame_out = int(f);
          tile_out = t;
          duplicate = false;
          return true;
        }
      }
    }
    if (!options.duplicate_slow_tiles) return false;
    Clock::time_point oldest = Clock::time_point::max();
    for (auto& [seq, job] : jobs) {
      if (ended(job->state)) continue;
      for (std::size_t f = 0; f < job->frames.size(); ++f) {
        Frame& frame = job->frames[f];
        if (!frame.planned || frame.assembled) continue;
        for (std::size_t t = 0; t < frame.tiles.size(); ++t) {
          const Tile& tile = frame.tiles[t];
          if (tile.state != TileState::leased || tile.duplicated || tile.leases.size() != 1) continue;
          if (leases.at(tile.leases.front()).worker == worker.id) continue;
          if (tile.leased_at < oldest) {
            oldest = tile.leased_at;
            job_out = job.get();
            frame_out = int(f);
            tile_out = int(t);
            duplicate = true;
          }
        }
      }
    }
    return oldest != Clock::time_point::max();
  }

  void dispatch_locked(Outgoing& out) {
    for (auto& [id, worker] : workers) {
      while (worker.wanted > 0 && !worker.set_aside) {
        Job* job = nullptr;
        int f = 0, t = 0;
        bool duplicate = false;
        if (!pick_locked(worker, job, f, t, duplicate)) break;
        grant_locked(worker, *job, f, t, duplicate, out);
        --worker.wanted;
      }
    }
  }

  void grant_locked(Worker& worker, Job& job, int f, int t, bool duplicate, Outgoing& out) {
    Frame& frame = job.frames[std::size_t(f)];
    Tile& tile = frame.tiles[std::size_t(t)];
    Lease lease{next_lease++, worker.id, &job, f, t,
                Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                   std::chrono::duration<double>(options.lease_seconds)),
                duplicate};
    tile.state = TileState::leased;
    tile.leases.push_back(lease.id);
    if (duplicate) {
      tile.duplicated = true;
      ++counters.duplicates_leased;
    } else {
      tile.leased_at = Clock::now();
    }
    if (!frame.started) {
      frame.started = true;
      frame.first_lease_unix = unix_now();
    }
    if (job.state == StoredJobState::queued) {
      job.state = StoredJobState::running;
      if (auto ok = store.set_job_state(job.id, job.state, "", 0); !ok)
        logger()->error("job {}: cannot store its state: {}", job.id, ok.error().message);
      publish_status_locked(job);
    }
    v1::SchedulerMessage m;
    v1::TileLease* l = m.mutable_lease();
    l->set_lease_id(lease.id);
    l->set_job_id(job.id);
    if (worker.jobs_seen.insert(job.id).second) introduce_locked(worker, job, *l->mutable_job(), out);
    l->set_frame_index(std::uint32_t(f));
    l->set_tile_index(std::uint32_t(t));
    const PixelRect& r = frame.plan.tiles[std::size_t(t)];
    l->mutable_rect()->set_x0(r.x0);
    l->mutable_rect()->set_y0(r.y0);
    l->mutable_rect()->set_x1(r.x1);
    l->mutable_rect()->set_y1(r.y1);
    l->set_width(std::uint32_t(frame.plan.width));
    l->set_height(std::uint32_t(frame.plan.height));
    if (!frame.plan.rays.empty()) {
      std::string rays(std::size_t(r.area()) * 2, '\0');
      std::size_t k = 0;
      for (int y = r.y0; y < r.y1; ++y)
        for (int x = r.x0; x < r.x1; ++x) {
          const std::uint16_t v = frame.plan.rays[std::size_t(y) * std::size_t(frame.plan.width) + std::size_t(x)];
          rays[k++] = char(v & 0xff);
          rays[k++] = char(v >> 8);
        }
      l->set_rays_per_pixel(std::move(rays));
    }
    l->set_deadline_seconds(options.lease_seconds);
    l->set_duplicate(duplicate);
    worker.leases.insert(lease.id);
    leases.emplace(lease.id, lease);
    ++counters.leases;
    ++job.leases;
    ++job.leases_unsaved;
    if (duplicate) ++job.duplicate_leases;
    out.emplace_back(worker.outbox, std::move(m));
  }

  /// What a worker new to a job gets: the job, its peers (distributed mode; the others
  /// hear of it), and every record the job has, so that it starts warm.
  void introduce_locked(Worker& worker, Job& job, v1::JobForWorker& j, Outgoing& out) {
    j.set_job_id(job.id);
    *j.mutable_spec() = *job.spec;
    if (job.mode == v1::CACHE_MODE_DISTRIBUTED) {
      for (const std::string& p : peers_locked(job, worker.id)) j.add_peers(p);
      announce_peers_locked(job, worker.id, out);
    }
    if (job.mode != v1::CACHE_MODE_NONE) send_batches_locked(worker, job, out);
  }

  /// Sends the two oldest unended jobs to `worker` to load while it waits, unless it has
  /// them (the scene load then is not on a frame's critical path).
  void prepare_locked(Worker& worker, Outgoing& out) {
    if (worker.set_aside) return;
    int sent = 0;
    for (auto& [seq, job] : jobs) {
      if (ended(job->state)) continue;
      if (++sent > 2) break;
      if (!worker.jobs_seen.insert(job->id).second) continue;
      v1::SchedulerMessage m;
      Outgoing records;
      introduce_locked(worker, *job, *m.mutable_prepare(), records);
      out.emplace_back(worker.outbox, std::move(m));
      for (auto& r : records) out.push_back(std::move(r));
    }
  }

  /// The peer addresses of the job's workers other than `except`.
  std::vector<std::string> peers_locked(const Job& job, const std::string& except) const {
    std::vector<std::string> out;
    for (const auto& [id, w] : workers)
      if (id != except && !w.peer_address.empty() && w.jobs_seen.count(job.id)) out.push_back(w.peer_address);
    return out;
  }

  /// Tells the job's workers (but `except`) who their peers are now.
  void announce_peers_locked(const Job& job, const std::string& except, Outgoing& out) {
    for (auto& [id, w] : workers) {
      if (id == except || !w.jobs_seen.count(job.id)) continue;
      v1::SchedulerMessage m;
      m.mutable_peers()->set_job_id(job.id);
      for (const std::string& p : peers_locked(job, id)) m.mutable_peers()->add_peers(p);
      out.emplace_back(w.outbox, std::move(m));
    }
  }

  /// Every batch of the job the worker has not been sent and did not send.
  void send_batches_locked(Worker& worker, Job& job, Outgoing& out) {
    std::size_t& cursor = job.cursor[worker.id];
    for (; cursor < job.batches.size(); ++cursor) {
      if (job.batch_from[cursor] == worker.id) continue;
      v1::SchedulerMessage m;
      m.mutable_records()->set_job_id(job.id);
      m.mutable_records()->set_records(*job.batches[cursor]);
      out.emplace_back(worker.outbox, std::move(m));
    }
  }

  /// Takes a lease back: its tile returns to the front of its frame's queue unless it is
  /// done or another lease of it still runs.
  void release_locked(const Lease& lease) {
    auto w = workers.find(lease.worker);
    if (w != workers.end()) w->second.leases.erase(lease.id);
    Frame& frame = lease.job->frames[std::size_t(lease.frame)];
    Tile& tile = frame.tiles[std::size_t(lease.tile)];
    std::erase(tile.leases, lease.id);
    if (tile.state == TileState::leased && tile.leases.empty()) {
      tile.state = TileState::pending;
      tile.duplicated = false;
      frame.pending.push_front(lease.tile);
    }
  }

  void send(Outgoing& out) {
    for (auto& [outbox, message] : out)
      if (outbox) outbox(std::move(message));
    out.clear();
  }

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

  void committer_loop() {
    std::unique_lock lock(commit_mutex);
    for (;;) {
      commit_ready.wait(lock, [&] { return commit_stopping || !commits.empty(); });
      if (commits.empty()) return;  // stopping, and everything committed
      std::deque<Commit> batch;
      batch.swap(commits);
      lock.unlock();
      commit_batch(batch);
      lock.lock();
    }
  }

  void commit_batch(std::deque<Commit>& batch) {
    // One transaction per job (results of one job arrive together).
    std::map<std::string, std::vector<std::size_t>> by_job;
    for (std::size_t k = 0; k < batch.size(); ++k) by_job[batch[k].job_id].push_back(k);
    Outgoing out;
    for (auto& [job_id, indices] : by_job) {
      save_leases(job_id);
      std::vector<StoredTile> tiles;
      tiles.reserve(indices.size());
      for (std::size_t k : indices) tiles.push_back(std::move(batch[k].tile));
      auto fresh = store.put_tiles(job_id, tiles);
      std::lock_guard lock(mutex);
      Job* job = job_or_null(job_id);
      if (!job) continue;
      for (std::size_t k = 0; k < tiles.size(); ++k)
        apply_commit_locked(*job, tiles[k], fresh ? Expected<bool>((*fresh)[k]) : unexpected(fresh.error()), out);
      dispatch_locked(out);
    }
    send(out);
  }

  /// A tile failed on worker `w`: counted against both; the job fails when the tile has
  /// failed max_tile_failures times, the worker is set aside after max_worker_failures.
  void count_failure_locked(Worker& w, Job& job, const Lease& lease, const std::string& reason, Outgoing& out) {
    ++counters.tile_failures;
    w.failures = ++failures_by_worker[w.hello_id];
    if (w.failures >= options.max_worker_failures && !w.set_aside) {
      w.set_aside = true;
      logger()->error("worker {} set aside after {} failed tiles (last: {})", w.id, w.failures, reason);
    }
    auto attempts = store.add_tile_failure(job.id, lease.frame, lease.tile);
    const int n = attempts ? *attempts : options.max_tile_failures;
    logger()->warn("job {} frame {} tile {} failed on {} (attempt {}): {}", job.id, lease.frame, lease.tile, w.id,
                   n, reason);
    if (n >= options.max_tile_failures && !ended(job.state))
      end_job_locked(job, StoredJobState::failed,
                     fmt::format("frame {} tile {} failed {} times; last on {}: {}", lease.frame, lease.tile, n, w.id,
                                 reason.substr(0, 1000)),
                     out);
  }

  /// Stores the leases counted since the last call (outside the lock: a SQLite write).
  void save_leases(const std::string& job_id) {
    std::uint64_t delta = 0;
    {
      std::lock_guard lock(mutex);  // taken at once: two threads never store the same leases
      Job* job = job_or_null(job_id);
      if (!job || job->leases_unsaved == 0) return;
      delta = job->leases_unsaved;
      job->leases_unsaved = 0;
      job->leases_stored += delta;
    }
    if (auto ok = store.add_job_leases(job_id, std::int64_t(delta)); !ok) {
      logger()->warn("job {}: lease count not stored: {}", job_id, ok.error().message);
      std::lock_guard lock(mutex);
      if (Job* job = job_or_null(job_id)) {
        job->leases_stored -= delta;
        job->leases_unsaved += delta;
      }
    }
  }

  /// A tile's result has been committed (`fresh`: it was the first), or not (error).
  void apply_commit_locked(Job& job, const StoredTile& tile, const Expected<bool>& fresh, Outgoing& out) {
    Frame& frame = job.frames[std::size_t(tile.frame_index)];
    Tile& t = frame.tiles[std::size_t(tile.tile_index)];
    if (!fresh) {
      logger()->error("job {} frame {} tile {}: cannot store the result: {}", job.id, tile.frame_index,
                      tile.tile_index, fresh.error().message);
      if (t.state == TileState::leased && t.leases.empty()) {
        t.state = TileState::pending;
        frame.pending.push_front(tile.tile_index);
      }
      return;
    }
    if (t.state == TileState::done) {
      ++job.rendered_twice;
      ++counters.results_twice;
      return;
    }
    // !*fresh with the tile not done here: the store had it (a commit reported as failed
    // that was made durable after all); its first result stands, and the tile is done.
    t.state = TileState::done;
    ++frame.done;
    for (std::uint64_t other : t.leases) {  // the slower copy of a duplicated tile
      auto it = leases.find(other);
      if (it == leases.end()) continue;
      cancel_lease_locked(it->second, "another worker finished the tile first", out);
      leases.erase(it);
    }
    t.leases.clear();
    if (ended(job.state)) return;
    v1::JobEvent e;
    v1::TileDone* done = e.mutable_tile();
    fill_tile_done(*done, frame, tile.frame_index, tile.tile_index);
    done->set_worker_id(tile.worker);
    bool previews = false;
    for (const auto& w : job.watchers) previews = previews || w->previews;
    if (previews) {
      const std::string rgb(tile.rgb.begin(), tile.rgb.end());
      done->set_preview_rgb8(preview_rgb8(rgb, preview_settings(job, tile.frame_index)));
    }
    publish_locked(job, e);
    if (frame.done == int(frame.tiles.size())) queue_assembly_locked(job, frame);
  }

  // ---- background work ----
  void push_task(Task task) {
    {
      std::lock_guard lock(task_mutex);
      tasks.push_back(std::move(task));
    }
    task_ready.notify_one();
  }

  void planner_loop() {
    for (;;) {
      Task task;
      {
        std::unique_lock lock(task_mutex);
        task_ready.wait(lock, [&] { return stopping || !tasks.empty(); });
        if (stopping) return;
        task = std::move(tasks.front());
        tasks.pop_front();
      }
      if (task.kind == Task::Kind::plan) plan_next(task.job);
      else assemble(task.job, task.frame);
    }
  }

  /// Plans the job's next frame, then queues the one after (so that assembly and other
  /// jobs' plans interleave with a long job's).
  void plan_next(const std::string& job_id) {
    std::shared_ptr<FramePlanner> planner;
    int index = 0;
    {
      std::lock_guard lock(mutex);
      auto it = by_id.find(job_id);
      if (it == by_id.end() || ended(it->second->state) || !it->second->planner) return;
      Job& job = *it->second;
      while (job.next_plan < int(job.frames.size()) && job.frames[std::size_t(job.next_plan)].planned) ++job.next_plan;
      if (job.next_plan >= int(job.frames.size())) {
        job.planner.reset();
        return;
      }
      planner = job.planner;
      index = job.next_plan;
    }
    // Only this thread plans; the copy keeps the planner alive if end_job drops the job's.
    const auto t_plan = std::chrono::steady_clock::now();
    auto plan = planner->plan(index);
    const double seconds_planning = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_plan).count();
    if (plan) {
      if (auto ok = store.put_frame_plan(job_id, *plan); !ok) plan = unexpected(ok.error());
    }
    Outgoing out;
    {
      std::lock_guard lock(mutex);
      auto it = by_id.find(job_id);
      if (it == by_id.end() || ended(it->second->state)) return;
      Job& job = *it->second;
      if (!plan) {
        logger()->error("job {} frame {}: cannot plan: {}", job_id, index, plan.error().message);
        end_job_locked(job, StoredJobState::failed,
                       fmt::format("frame {} ({}): {}", index, job.spec->frames(index).number(), plan.error().message),
                       out);
      } else {
        install_plan_locked(job, std::move(*plan), {});
        job.frames[std::size_t(index)].seconds_planning = seconds_planning;
        job.next_plan = index + 1;
        dispatch_locked(out);
      }
    }
    send(out);
    push_task({Task::Kind::plan, job_id, 0});
  }

  void install_plan_locked(Job& job, StoredFrame plan, const std::vector<StoredTile>& done_tiles) {
    Frame& frame = job.frames[std::size_t(plan.index)];
    frame.tiles.assign(plan.tiles.size(), Tile{});
    frame.planned = true;
    frame.assembled = plan.done;
    frame.plan = std::move(plan);
    for (const StoredTile& t : done_tiles) {
      if (t.tile_index < 0 || std::size_t(t.tile_index) >= frame.tiles.size()) continue;
      frame.tiles[std::size_t(t.tile_index)].state = TileState::done;
      ++frame.done;
    }
    if (frame.assembled) {
      frame.done = int(frame.tiles.size());
      for (Tile& t : frame.tiles) t.state = TileState::done;
      return;
    }
    for (std::size_t t = 0; t < frame.tiles.size(); ++t)
      if (frame.tiles[t].state == TileState::pending) frame.pending.push_back(int(t));
    if (frame.done == int(frame.tiles.size())) queue_assembly_locked(job, frame);
  }

  void queue_assembly_locked(Job& job, Frame& frame) {
    if (frame.assembling || frame.assembled) return;
    frame.assembling = true;
    push_task({Task::Kind::assemble, job.id, frame.plan.index});
  }

  void assemble(const std::string& job_id, int index) {
    StoredFrame plan;
    PreviewSettings preview;
    {
      std::lock_guard lock(mutex);
      auto it = by_id.find(job_id);
      if (it == by_id.end() || ended(it->second->state)) return;
      Job& job = *it->second;
      plan = job.frames[std::size_t(index)].plan;
      preview = preview_settings(job, index);
    }
    save_leases(job_id);
    const double started = unix_now();
    auto files = assemble_frame(store, job_id, plan, preview, work_dir);
    const double finished = unix_now();
    Outgoing out;
    std::lock_guard lock(mutex);
    auto it = by_id.find(job_id);
    if (it == by_id.end() || ended(it->second->state)) return;
    Job& job = *it->second;
    Frame& frame = job.frames[std::size_t(index)];
    const double seconds = frame.first_lease_unix > 0 ? finished - frame.first_lease_unix : 0;
    if (files) {
      if (auto ok = store.set_frame_done(job_id, index, files->exr_sha, files->png_sha, seconds); !ok)
        files = unexpected(ok.error());
    }
    if (!files) {
      logger()->error("job {} frame {}: cannot assemble: {}", job_id, index, files.error().message);
      end_job_locked(job, StoredJobState::failed, "frame assembly: " + files.error().message, out);
      send(out);
      return;
    }
    if (auto ok = store.drop_tile_pixels(job_id, index); !ok)
      logger()->warn("job {} frame {}: tile pixels kept: {}", job_id, index, ok.error().message);
    frame.plan.exr_sha = files->exr_sha;
    frame.plan.png_sha = files->png_sha;
    frame.plan.seconds = seconds;
    frame.seconds_assembly = finished - started;
    frame.plan.done = true;
    frame.assembled = true;
    frame.assembling = false;
    ++job.frames_done;
    logger()->info("job {} frame {} ({}) assembled in {:.3f} s", job_id, index, job.spec->frames(index).number(),
                   seconds);
    v1::JobEvent e;
    e.mutable_frame()->set_frame_index(std::uint32_t(index));
    e.mutable_frame()->set_frame_number(job.spec->frames(index).number());
    e.mutable_frame()->set_seconds(seconds);
    publish_locked(job, e);
    if (job.frames_done == int(job.frames.size())) {
      job.state = StoredJobState::done;
      job.finished = finished;
      if (auto ok = store.set_job_state(job_id, job.state, "", finished); !ok)
        logger()->error("job {}: cannot store its state: {}", job_id, ok.error().message);
      logger()->info("job {} done", job_id);
      publish_status_locked(job);
    }
  }

  PreviewSettings preview_settings(const Job& job, int index) const {
    PreviewSettings p;
    p.exposure = job.settings.exposure;
    p.reinhard = job.settings.reinhard;
    p.view_line = job.spec->frames(index).view();
    return p;
  }

  void reaper_loop() {
    std::unique_lock lock(task_mutex);
    while (!stopping) {
      reaper_wake.wait_for(lock, std::chrono::milliseconds(200));
      if (stopping) return;
      lock.unlock();
      expire();
      lock.lock();
    }
  }

  void expire() {
    Outgoing out;
    {
      std::lock_guard lock(mutex);
      const auto now = Clock::now();
      bool any = false;
      for (auto it = leases.begin(); it != leases.end();) {
        if (it->second.deadline > now) {
          ++it;
          continue;
        }
        logger()->warn("lease {} (job {} frame {} tile {}) of worker {} expired", it->first, it->second.job->id,
                       it->second.frame, it->second.tile, it->second.worker);
        cancel_lease_locked(it->second, "lease expired", out);
        release_locked(it->second);
        ++counters.leases_expired;
        it = leases.erase(it);
        any = true;
      }
      if (any) dispatch_locked(out);
    }
    send(out);
  }

  /// Fills `queue` with the job's state so far and subscribes it; false when the job is
  /// not in memory (ended in an earlier run).
  bool snapshot(const std::string& job_id, const std::shared_ptr<JobEventQueue>& queue) {
    std::lock_guard lock(mutex);
    Job* job = job_or_null(job_id);
    if (!job) return false;
    v1::JobEvent first;
    *first.mutable_status() = status_locked(*job);
    queue->events.push_back(first);
    for (std::size_t f = 0; f < job->frames.size(); ++f) {
      const Frame& frame = job->frames[f];
      for (std::size_t t = 0; t < frame.tiles.size(); ++t) {
        if (frame.tiles[t].state != TileState::done) continue;
        v1::JobEvent e;
        fill_tile_done(*e.mutable_tile(), frame, int(f), int(t));
        queue->events.push_back(std::move(e));
      }
      if (frame.assembled) {
        v1::JobEvent e;
        e.mutable_frame()->set_frame_index(std::uint32_t(f));
        e.mutable_frame()->set_frame_number(job->spec->frames(int(f)).number());
        e.mutable_frame()->set_seconds(frame.plan.seconds);
        queue->events.push_back(std::move(e));
      }
    }
    if (ended(job->state)) queue->done = true;
    else job->watchers.push_back(queue);
    return true;
  }

  static void fill_tile_done(v1::TileDone& done, const Frame& frame, int f, int t) {
    done.set_frame_index(std::uint32_t(f));
    done.set_tile_index(std::uint32_t(t));
    const PixelRect& r = frame.plan.tiles[std::size_t(t)];
    done.mutable_rect()->set_x0(r.x0);
    done.mutable_rect()->set_y0(r.y0);
    done.mutable_rect()->set_x1(r.x1);
    done.mutable_rect()->set_y1(r.y1);
    done.set_frame_tiles(std::uint32_t(frame.tiles.size()));
  }

  Job* job_or_null(const std::string& id) const {
    auto it = by_id.find(id);
    return it == by_id.end() ? nullptr : it->second;
  }

  /// Adds a stored or new job to memory; queues its planning.
  Job& add_job_locked(const StoredJob& stored, std::shared_ptr<const v1::JobSpec> spec, farm::JobSettings settings) {
    auto job = std::make_unique<Job>();
    job->id = stored.id;
    job->seq = stored.seq;
    job->spec = std::move(spec);
    job->settings = std::move(settings);
    job->mode = farm::effective_cache_mode(*job->spec);
    if (job->settings.render.method != Method::ic) job->mode = v1::CACHE_MODE_NONE;
    job->state = stored.state;
    job->error = stored.error;
    job->created = stored.created_s;
    job->finished = stored.finished_s;
    job->leases_stored = std::uint64_t(std::max<std::int64_t>(0, stored.leases));
    job->frames.resize(std::size_t(job->spec->frames_size()));
    Job& ref = *job;
    by_id[job->id] = job.get();
    jobs[job->seq] = std::move(job);
    return ref;
  }
};

Scheduler::Scheduler(std::unique_ptr<Impl> impl) : m_impl(std::move(impl)) {}

Scheduler::~Scheduler() {
  {
    std::lock_guard lock(m_impl->commit_mutex);  // results received are committed first
    m_impl->commit_stopping = true;
  }
  m_impl->commit_ready.notify_all();
  if (m_impl->committer_thread.joinable()) m_impl->committer_thread.join();
  {
    std::lock_guard lock(m_impl->task_mutex);
    m_impl->stopping = true;
  }
  m_impl->task_ready.notify_all();
  m_impl->reaper_wake.notify_all();
  if (m_impl->planner_thread.joinable()) m_impl->planner_thread.join();
  if (m_impl->reaper_thread.joinable()) m_impl->reaper_thread.join();
  std::lock_guard lock(m_impl->mutex);
  for (auto& [seq, job] : m_impl->jobs)
    for (auto& w : job->watchers) {
      std::lock_guard wl(w->mutex);
      w->done = true;
      w->ready.notify_all();
    }
}

Expected<std::unique_ptr<Scheduler>> Scheduler::open(JobStore& store, SchedulerOptions options,
                                                     std::filesystem::path work_dir) {
  std::error_code ec;
  std::filesystem::create_directories(work_dir / "bundles", ec);
  if (ec) return rod::fail(ErrorCode::io, work_dir.string() + ": cannot create folder: " + ec.message());
  auto impl = std::make_unique<Impl>(store, std::move(options), std::move(work_dir));
  auto unfinished = store.unfinished_jobs();
  if (!unfinished) return unexpected(unfinished.error());
  for (const StoredJob& stored : *unfinished) {
    auto spec = std::make_shared<v1::JobSpec>();
    if (!spec->ParseFromArray(stored.spec.data(), int(stored.spec.size()))) {
      logger()->error("job {}: its stored spec does not parse; marked failed", stored.id);
      (void)store.set_job_state(stored.id, StoredJobState::failed, "stored spec does not parse", unix_now());
      continue;
    }
    auto settings = farm::check_job_spec(*spec, impl->options.limits);
    if (!settings) {
      (void)store.set_job_state(stored.id, StoredJobState::failed, settings.error().message, unix_now());
      continue;
    }
    Job& job = impl->add_job_locked(stored, spec, *settings);
    job.state = StoredJobState::queued;  // running again once a tile is leased
    auto frames = store.frames(job.id);
    if (!frames) return unexpected(frames.error());
    std::size_t kept = 0;
    for (StoredFrame& f : *frames) {
      if (f.index < 0 || f.index >= int(job.frames.size())) continue;
      auto done = store.tiles(job.id, f.index, false);
      if (!done) return unexpected(done.error());
      kept += done->size();
      if (f.done) ++job.frames_done;
      impl->install_plan_locked(job, std::move(f), *done);
    }
    auto batches = store.cache_batches(job.id);
    if (!batches) return unexpected(batches.error());
    for (auto& b : *batches) {
      auto records = deserialize_batch(b);
      job.cache_records += records ? records->size() : 0;
      job.batches.push_back(std::make_shared<const std::string>(b.begin(), b.end()));
      job.batch_from.emplace_back();
    }
    if (job.frames_done == int(job.frames.size())) {
      // Killed between storing its last frame and its own state: it is done.
      job.state = StoredJobState::done;
      job.finished = unix_now();
      if (auto ok = store.set_job_state(job.id, job.state, "", job.finished); !ok) return unexpected(ok.error());
      logger()->info("job {} was done: every frame is stored", job.id);
      continue;
    }
    job.planner = std::make_shared<FramePlanner>(store, job.spec, job.settings, impl->work_dir / "bundles");
    impl->push_task({Task::Kind::plan, job.id, 0});
    logger()->info("job {} resumed: {} of {} frames done, {} tiles kept, {} cache records", job.id,
                   job.frames_done, job.frames.size(), kept, job.cache_records);
  }
  Impl* p = impl.get();
  impl->planner_thread = std::thread([p] { p->planner_loop(); });
  impl->reaper_thread = std::thread([p] { p->reaper_loop(); });
  impl->committer_thread = std::thread([p] { p->committer_loop(); });
  return std::unique_ptr<Scheduler>(new Scheduler(std::move(impl)));
}

Expected<std::string> Scheduler::submit(const v1::JobSpec& spec_in) {
  Impl& d = *m_impl;
  auto settings = farm::check_job_spec(spec_in, d.options.limits);
  if (!settings) return unexpected(settings.error());
  for (int k = 0; k < spec_in.bundle().files_size(); ++k) {
    const auto& f = spec_in.bundle().files(k);
    if (!d.store.has_blob(f.sha256()))
      return rod::fail(ErrorCode::not_found,
                  fmt::format("bundle.files[{}] \"{}\": blob {} was not uploaded", k, f.path(), f.sha256()));
  }
  auto spec = std::make_shared<v1::JobSpec>(spec_in);
  Outgoing out;
  std::string bytes;
  spec->SerializeToString(&bytes);
  auto stored = d.store.create_job({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()}, unix_now());
  if (!stored) return unexpected(stored.error());
  {
    std::lock_guard lock(d.mutex);
    Job& job = d.add_job_locked(*stored, spec, *settings);
    job.planner = std::make_shared<FramePlanner>(d.store, job.spec, job.settings, d.work_dir / "bundles");
    for (auto& [id, w] : d.workers) d.prepare_locked(w, out);
  }
  d.send(out);
  d.push_task({Task::Kind::plan, stored->id, 0});
  logger()->info("job {} submitted: {} frame(s), {}", stored->id, spec->frames_size(), spec->name());
  return stored->id;
}

Expected<v1::JobStatus> Scheduler::status(const std::string& job_id) const {
  std::lock_guard lock(m_impl->mutex);
  if (const Job* job = m_impl->job_or_null(job_id)) return m_impl->status_locked(*job);
  // An ended job of an earlier run is only in the store.
  auto stored = m_impl->store.job(job_id);
  if (!stored) return unexpected(stored.error());
  v1::JobStatus s;
  s.set_job_id(stored->id);
  s.set_state(to_proto(stored->state));
  s.set_error(stored->error);
  s.set_tiles_leased(std::uint64_t(std::max<std::int64_t>(0, stored->leases)));
  *s.mutable_created() = timestamp(stored->created_s);
  if (stored->finished_s > 0) *s.mutable_finished() = timestamp(stored->finished_s);
  v1::JobSpec spec;
  if (spec.ParseFromArray(stored->spec.data(), int(stored->spec.size()))) {
    s.set_name(spec.name());
    s.set_frames(std::uint32_t(spec.frames_size()));
  }
  if (auto frames = m_impl->store.frames(job_id)) {
    std::uint32_t done = 0;
    std::uint64_t tiles = 0;
    for (const auto& f : *frames) {
      done += f.done ? 1 : 0;
      tiles += f.tiles.size();
    }
    s.set_frames_done(done);
    s.set_tiles(tiles);
    if (stored->state == StoredJobState::done) s.set_tiles_done(tiles);
  }
  return s;
}

Expected<v1::JobSpec> Scheduler::spec(const std::string& job_id) const {
  auto stored = m_impl->store.job(job_id);
  if (!stored) return unexpected(stored.error());
  v1::JobSpec spec;
  if (!spec.ParseFromArray(stored->spec.data(), int(stored->spec.size())))
    return rod::fail(ErrorCode::internal, "job " + job_id + ": stored spec does not parse");
  return spec;
}

std::vector<v1::JobStatus> Scheduler::list(std::size_t limit) const {
  std::vector<v1::JobStatus> out;
  auto stored = m_impl->store.jobs(limit == 0 ? 100 : limit);
  if (!stored) return out;
  for (const StoredJob& j : *stored)
    if (auto s = status(j.id)) out.push_back(std::move(*s));
  return out;
}

Expected<v1::JobStatus> Scheduler::cancel(const std::string& job_id) {
  Impl& d = *m_impl;
  Outgoing out;
  v1::JobStatus status;
  {
    std::lock_guard lock(d.mutex);
    Job* job = d.job_or_null(job_id);
    if (!job) {
      auto stored = d.store.job(job_id);
      if (!stored) return unexpected(stored.error());
      return rod::fail(ErrorCode::invalid_input, "job " + job_id + " has ended");
    }
    if (ended(job->state)) return rod::fail(ErrorCode::invalid_input, "job " + job_id + " has ended");
    d.end_job_locked(*job, StoredJobState::cancelled, "", out);
    logger()->info("job {} cancelled", job_id);
    status = d.status_locked(*job);
  }
  d.send(out);
  return status;
}

Expected<std::shared_ptr<JobEventQueue>> Scheduler::watch(const std::string& job_id, bool previews) {
  Impl& d = *m_impl;
  auto queue = std::make_shared<JobEventQueue>();
  queue->previews = previews;
  if (d.snapshot(job_id, queue)) return queue;
  auto s = status(job_id);  // an ended job of an earlier run: its state only
  if (!s) return unexpected(s.error());
  v1::JobEvent first;
  *first.mutable_status() = *s;
  queue->events.push_back(first);
  queue->done = true;
  return queue;
}

void Scheduler::unwatch(const std::string& job_id, const std::shared_ptr<JobEventQueue>& queue) {
  std::lock_guard lock(m_impl->mutex);
  if (Job* job = m_impl->job_or_null(job_id)) std::erase(job->watchers, queue);
}

Expected<std::vector<ResultFile>> Scheduler::results(const std::string& job_id, std::optional<int> frame_index) const {
  auto spec = this->spec(job_id);
  if (!spec) return unexpected(spec.error());
  auto frames = m_impl->store.frames(job_id);
  if (!frames) return unexpected(frames.error());
  std::vector<ResultFile> out;
  nlohmann::json stats;
  stats["job_id"] = job_id;
  stats["name"] = spec->name();
  nlohmann::json frames_json = nlohmann::json::array();
  for (const StoredFrame& f : *frames) {
    if (frame_index && f.index != *frame_index) continue;
    if (!f.done) {
      if (frame_index) return rod::fail(ErrorCode::not_found, fmt::format("job {} frame {}: not finished yet", job_id, f.index));
      continue;
    }
    const int number = spec->frames(f.index).number();
    out.push_back({fmt::format("frame_{:04d}.exr", number), m_impl->store.blob_path(f.exr_sha), {}});
    out.push_back({fmt::format("frame_{:04d}.png", number), m_impl->store.blob_path(f.png_sha), {}});
    nlohmann::json fj = {{"frame", number}, {"index", f.index}, {"width", f.width}, {"height", f.height},
                         {"tiles", f.tiles.size()}, {"seconds", f.seconds}};
    {
      std::lock_guard lock(m_impl->mutex);
      if (const Job* job = m_impl->job_or_null(job_id)) {
        const Frame& mem = job->frames[std::size_t(f.index)];
        fj["seconds_planning"] = mem.seconds_planning;  // the scheduler's guidance pass (this run)
        fj["seconds_assembly"] = mem.seconds_assembly;  // writing the EXR and PNG
      }
    }
    if (auto tiles = m_impl->store.tiles(job_id, f.index, false)) {
      std::map<std::string, int> by_worker;
      double render_seconds = 0;
      std::uint64_t rays = 0, records = 0, lookups = 0;
      for (const StoredTile& t : *tiles) {
        ++by_worker[t.worker];
        auto s = nlohmann::json::parse(t.stats_json, nullptr, false);
        if (s.is_object()) {
          render_seconds += s.value("seconds", 0.0);
          rays += s.value("rays", std::uint64_t(0));
          records += s.value("records_made", std::uint64_t(0));
          lookups += s.value("lookups", std::uint64_t(0));
        }
      }
      fj["tiles_by_worker"] = by_worker;
      fj["seconds_rendering"] = render_seconds;
      fj["rays"] = rays;
      fj["records_made"] = records;  // by the tiles that were kept (a duplicate's are not counted)
      fj["cache_lookups"] = lookups;
    }
    frames_json.push_back(fj);
  }
  if (frame_index && out.empty()) return rod::fail(ErrorCode::not_found, fmt::format("job {} frame {}: not finished yet", job_id, *frame_index));
  stats["frames"] = frames_json;
  {
    std::lock_guard lock(m_impl->mutex);
    if (const Job* job = m_impl->job_or_null(job_id)) {
      stats["scheduler"] = {{"leases_this_run", job->leases}, {"duplicate_leases_this_run", job->duplicate_leases}};
      // From this run's first lease to the job's end (frames overlap: the next frame's
      // tiles render while the last one is assembled).
      double first = 0;
      for (const Frame& f : job->frames)
        if (f.first_lease_unix > 0 && (first == 0 || f.first_lease_unix < first)) first = f.first_lease_unix;
      if (first > 0 && job->finished > first) stats["seconds"] = job->finished - first;
    }
  }
  if (auto s = status(job_id)) {
    stats["state"] = v1::JobState_Name(s->state());
    stats["tiles_rendered_twice"] = s->tiles_rendered_twice();
    stats["tiles_leased"] = s->tiles_leased();
    stats["cache_records"] = s->cache_records();
    stats["error"] = s->error();
  }
  const std::string text = stats.dump(2) + "\n";
  out.push_back({"stats.json", {}, std::vector<std::uint8_t>(text.begin(), text.end())});
  return out;
}

v1::Welcome Scheduler::connect(const v1::Hello& hello, WorkerOutbox outbox) {
  Impl& d = *m_impl;
  std::lock_guard lock(d.mutex);
  const std::string base = hello.worker_id().empty() ? "worker" : hello.worker_id().substr(0, 200);
  std::string id = base;
  for (int k = 2; d.workers.count(id); ++k) id = base + "#" + std::to_string(k);
  Worker& w = d.workers[id];
  w.id = id;
  w.hello_id = hello.worker_id().substr(0, 200);
  w.peer_address = hello.peer_address().substr(0, 300);
  w.outbox = std::move(outbox);
  w.failures = d.failures_by_worker[w.hello_id];
  w.set_aside = w.failures >= d.options.max_worker_failures;
  if (w.set_aside) logger()->warn("worker {} is set aside ({} failed tiles): it gets no leases", id, w.failures);
  logger()->info("worker {} connected ({} cores, RoD {})", id, hello.cores(), hello.version());
  v1::Welcome welcome;
  welcome.set_worker_id(id);
  welcome.set_lease_seconds(d.options.lease_seconds);
  welcome.set_heartbeat_seconds(d.options.heartbeat_seconds);
  // Through the outbox under the lock: no other message can overtake it.
  v1::SchedulerMessage m;
  *m.mutable_welcome() = welcome;
  w.outbox(std::move(m));
  return welcome;
}

void Scheduler::worker_gone(const std::string& worker_id) {
  Impl& d = *m_impl;
  Outgoing out;
  {
    std::lock_guard lock(d.mutex);
    auto w = d.workers.find(worker_id);
    if (w == d.workers.end()) return;
    const std::set<std::uint64_t> held = w->second.leases;
    for (std::uint64_t id : held) {
      auto it = d.leases.find(id);
      if (it == d.leases.end()) continue;
      d.release_locked(it->second);
      d.leases.erase(it);
      ++d.counters.leases_released;
    }
    std::vector<Job*> distributed;
    for (auto& [seq, job] : d.jobs) {
      job->cursor.erase(worker_id);
      if (job->mode == v1::CACHE_MODE_DISTRIBUTED && !ended(job->state) && w->second.jobs_seen.count(job->id))
        distributed.push_back(job.get());
    }
    d.workers.erase(w);
    for (Job* job : distributed) d.announce_peers_locked(*job, worker_id, out);
    logger()->info("worker {} disconnected; {} lease(s) back in the queue", worker_id, held.size());
    d.dispatch_locked(out);
  }
  d.send(out);
}

void Scheduler::request_work(const std::string& worker_id, std::uint32_t slots) {
  Impl& d = *m_impl;
  Outgoing out;
  {
    std::lock_guard lock(d.mutex);
    auto w = d.workers.find(worker_id);
    if (w == d.workers.end()) return;
    w->second.wanted = std::min<std::uint32_t>(w->second.wanted + slots, 1024);
    d.prepare_locked(w->second, out);
    d.dispatch_locked(out);
  }
  d.send(out);
}

Expected<void> Scheduler::complete(const std::string& worker_id, const v1::TileResult& result) {
  Impl& d = *m_impl;
  std::string job_id;
  StoredTile tile;
  Outgoing out;
  {
    std::lock_guard lock(d.mutex);
    auto it = d.leases.find(result.lease_id());
    if (it == d.leases.end() || it->second.worker != worker_id)
      return rod::fail(ErrorCode::not_found, fmt::format("result for lease {}: not a lease of this worker (expired or cancelled)",
                                                        result.lease_id()));
    const Lease lease = it->second;
    Job& job = *lease.job;
    Frame& frame = job.frames[std::size_t(lease.frame)];
    const PixelRect& r = frame.plan.tiles[std::size_t(lease.tile)];
    const std::size_t expected = std::size_t(r.area()) * 3 * sizeof(float);
    d.leases.erase(it);
    if (auto w = d.workers.find(worker_id); w != d.workers.end()) w->second.leases.erase(lease.id);
    std::erase(frame.tiles[std::size_t(lease.tile)].leases, lease.id);
    if (result.rgb().size() != expected) {
      d.release_locked(lease);
      d.dispatch_locked(out);
      d.send(out);
      return rod::fail(ErrorCode::invalid_input, fmt::format("result for lease {}: {} bytes of pixels, expected {}",
                                                        lease.id, result.rgb().size(), expected));
    }
    ++d.counters.results;
    if (frame.tiles[std::size_t(lease.tile)].state == TileState::done) {
      ++job.rendered_twice;
      ++d.counters.results_twice;
      return {};
    }
    job_id = job.id;
    tile.frame_index = lease.frame;
    tile.tile_index = lease.tile;
    tile.worker = worker_id;
    tile.rgb.assign(result.rgb().begin(), result.rgb().end());
    tile.stats_json = nlohmann::json{{"seconds", result.seconds()}, {"rays", result.rays()},
                                     {"samples", result.samples()}, {"records_made", result.records_made()},
                                     {"lookups", result.cache_lookups()}}
                          .dump();
  }
  // Committed before it counts as done (a tile that is done survives kill -9), by the
  // committer thread, which puts every result that arrived meanwhile into one
  // transaction: the handler goes back to its stream at once.
  {
    std::lock_guard lock(d.commit_mutex);
    d.commits.push_back({std::move(job_id), std::move(tile)});
  }
  d.commit_ready.notify_one();
  return {};
}

void Scheduler::fail(const std::string& worker_id, const v1::TileFailure& failure) {
  Impl& d = *m_impl;
  Outgoing out;
  {
    std::lock_guard lock(d.mutex);
    auto it = d.leases.find(failure.lease_id());
    if (it == d.leases.end() || it->second.worker != worker_id) return;
    const Lease lease = it->second;
    d.leases.erase(it);
    Job& job = *lease.job;
    d.release_locked(lease);
    Worker& w = d.workers.at(worker_id);
    w.jobs_seen.erase(job.id);  // its next lease of the job carries the job again
    // A worker that has forgotten the job (it keeps a few) or could not load it when told
    // to prepare has not failed the tile: the next lease carries the job.
    if (!failure.job_unknown()) d.count_failure_locked(w, job, lease, failure.reason(), out);
    d.dispatch_locked(out);
  }
  d.send(out);
}

void Scheduler::renew(const std::string& worker_id, const v1::Heartbeat& heartbeat) {
  Impl& d = *m_impl;
  std::lock_guard lock(d.mutex);
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double>(d.options.lease_seconds));
  for (std::uint64_t id : heartbeat.lease_ids()) {
    auto it = d.leases.find(id);
    if (it != d.leases.end() && it->second.worker == worker_id) it->second.deadline = deadline;
  }
}

Expected<void> Scheduler::share_records(const std::string& worker_id, const v1::CacheBatch& batch) {
  Impl& d = *m_impl;
  auto records = deserialize_batch(
      {reinterpret_cast<const std::uint8_t*>(batch.records().data()), batch.records().size()});
  if (!records) return rod::fail(ErrorCode::invalid_input, "cache batch from " + worker_id + ": " + records.error().message);
  if (records->size() > 65536)
    return rod::fail(ErrorCode::limit_exceeded,
                     fmt::format("cache batch from {}: {} records, the limit is 65536", worker_id, records->size()));
  {
    std::lock_guard lock(d.mutex);
    Job* job = d.job_or_null(batch.job_id());
    auto w = d.workers.find(worker_id);
    if (!job || w == d.workers.end() || !w->second.jobs_seen.count(batch.job_id()))
      return rod::fail(ErrorCode::invalid_input, "cache batch for job \"" + batch.job_id() + "\": not a job of this worker");
    if (ended(job->state) || job->mode == v1::CACHE_MODE_NONE) return {};
  }
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(batch.records().data());
  if (auto ok = d.store.append_cache_batch(batch.job_id(), {bytes, batch.records().size()},
                                           std::uint32_t(records->size()));
      !ok)
    return unexpected(ok.error());
  Outgoing out;
  {
    std::lock_guard lock(d.mutex);
    Job* job = d.job_or_null(batch.job_id());
    auto w = d.workers.find(worker_id);
    if (!job || w == d.workers.end()) return {};
    job->batches.push_back(std::make_shared<const std::string>(batch.records()));
    job->batch_from.push_back(worker_id);
    job->cache_records += records->size();
    // Centralised: the reply is every record the worker has not seen. Distributed: the
    // peers have them already; the scheduler only keeps them for late joiners.
    if (job->mode == v1::CACHE_MODE_CENTRALISED) d.send_batches_locked(w->second, *job, out);
    else job->cursor[worker_id] = job->batches.size();
  }
  d.send(out);
  return {};
}

SchedulerCounters Scheduler::counters() const {
  std::lock_guard lock(m_impl->mutex);
  return m_impl->counters;
}

bool Scheduler::wait_idle(std::chrono::milliseconds timeout) {
  std::unique_lock lock(m_impl->mutex);
  return m_impl->idle.wait_for(lock, timeout, [&] {
    for (const auto& [seq, job] : m_impl->jobs)
      if (!ended(job->state)) return false;
    return true;
  });
}

}  // namespace rod::server
