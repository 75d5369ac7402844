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
#include "scheduler/scheduler_state.h"

namespace rod::server {
using namespace detail;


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
  std::filesystem::remove_all(work_dir / "maps", ec);  // maps a killed scheduler was writing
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
      if (!records) {
        // A batch of another record format (a store written by an older build) or damaged:
        // workers would refuse it, so it is left out; its records are made again where
        // needed. Pixels are not affected.
        logger()->warn("job {}: a stored cache batch is left out of the job's cache: {}", job.id,
                       records.error().message);
        continue;
      }
      job.add_batch(std::string(b.begin(), b.end()), "", records->size());
    }
    if (job.frames_done == int(job.frames.size())) {
      // Killed between storing its last frame and its own state: it is done.
      job.state = StoredJobState::done;
      job.finished = unix_now();
      if (auto ok = store.set_job_state(job.id, job.state, "", job.finished); !ok) return unexpected(ok.error());
      logger()->info("job {} was done: every frame is stored", job.id);
      continue;
    }
    job.planner = std::make_shared<FramePlanner>(store, job.spec, job.settings, impl->work_dir);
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
  // -af: the cache file's records start the job's cache, in batches of at most
  // kSeedBatchRecords (one message each to a worker).
  std::vector<CacheBatchRow> seed;
  if (spec_in.has_cache_seed()) {
    const v1::BundleFile& file = spec_in.cache_seed();
    auto bytes = d.store.read_blob(file.sha256());
    if (!bytes)
      return bytes.error().code == ErrorCode::not_found
                 ? rod::fail(ErrorCode::not_found, fmt::format("cache_seed \"{}\": blob {} was not uploaded",
                                                               file.path(), file.sha256()))
                 : unexpected(bytes.error());
    auto parsed = parse_cache_file_bytes(*bytes, file.path());
    if (!parsed) return rod::fail(ErrorCode::invalid_input, "cache_seed: " + parsed.error().message);
    constexpr std::size_t kSeedBatchRecords = 32768;  // 2.4 MB: within gRPC's default 4 MB message
    const std::span<const IrradianceRecord> all(parsed->records);
    for (std::size_t at = 0; at < all.size(); at += kSeedBatchRecords) {
      const auto part = all.subspan(at, std::min(kSeedBatchRecords, all.size() - at));
      seed.push_back({serialize_batch(part), std::uint32_t(part.size())});
    }
  }
  auto spec = std::make_shared<v1::JobSpec>(spec_in);
  Outgoing out;
  std::string bytes;
  spec->SerializeToString(&bytes);
  auto stored =
      d.store.create_job({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()}, unix_now(), seed);
  if (!stored) return unexpected(stored.error());
  {
    std::lock_guard lock(d.mutex);
    Job& job = d.add_job_locked(*stored, spec, *settings);
    for (const CacheBatchRow& b : seed)  // from no worker: every worker gets them
      job.add_batch(std::string(b.batch.begin(), b.batch.end()), "", b.count);
    job.planner = std::make_shared<FramePlanner>(d.store, job.spec, job.settings, d.work_dir);
    for (auto& [id, w] : d.workers) d.prepare_locked(w, out);
    d.send(out);
  }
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
    d.send(out);
  }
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

Expected<std::vector<ResultFile>> Scheduler::results(const std::string& job_id, std::optional<int> frame_index,
                                                     bool cache_records) const {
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
    for (const StoredFile& m : f.maps) {  // "estimate.exr" -> "map_estimate_0001.exr"
      const auto dot = m.name.rfind('.');
      out.push_back({fmt::format("map_{}_{:04d}{}", m.name.substr(0, dot), number,
                                 dot == std::string::npos ? "" : m.name.substr(dot)),
                     m_impl->store.blob_path(m.sha256), {}});
    }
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
      std::uint64_t rays = 0, records = 0, lookups = 0, far_hits = 0;
      for (const StoredTile& t : *tiles) {
        ++by_worker[t.worker];
        auto s = nlohmann::json::parse(t.stats_json, nullptr, false);
        if (s.is_object()) {
          render_seconds += s.value("seconds", 0.0);
          rays += s.value("rays", std::uint64_t(0));
          records += s.value("records_made", std::uint64_t(0));
          lookups += s.value("lookups", std::uint64_t(0));
          far_hits += s.value("far_hits", std::uint64_t(0));
        }
      }
      fj["tiles_by_worker"] = by_worker;
      fj["seconds_rendering"] = render_seconds;
      fj["rays"] = rays;
      fj["records_made"] = records;  // by the tiles that were kept (a duplicate's are not counted)
      fj["cache_lookups"] = lookups;
      fj["far_hits"] = far_hits;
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
  std::vector<IrradianceRecord> records;
  if (cache_records) {
    // The stored batches (each checked when it arrived) merged into one, in arrival order;
    // stats.json then counts these, read at the same moment.
    auto batches = m_impl->store.cache_batches(job_id);
    if (!batches) return unexpected(batches.error());
    for (const auto& b : *batches) {
      auto r = deserialize_batch(b);
      if (!r) {  // left out of the job's cache when it was resumed (see Scheduler::open)
        logger()->warn("job {}: a stored cache batch is left out of the results: {}", job_id, r.error().message);
        continue;
      }
      records.insert(records.end(), r->begin(), r->end());
    }
    stats["cache_records"] = records.size();
  }
  const std::string text = stats.dump(2) + "\n";
  out.push_back({"stats.json", {}, std::vector<std::uint8_t>(text.begin(), text.end())});
  if (cache_records) out.push_back({"cache.rodb", {}, serialize_batch(records)});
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
    d.send(out);
  }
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
    d.send(out);
  }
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
    if (auto w = d.workers.find(worker_id); w != d.workers.end()) {
      w->second.leases.erase(lease.id);
      // The tile may have left new records in its buffer: a FlushRecords that came while it
      // held this lease and another was for the tile it was rendering then.
      w->second.told_to_flush = false;
    }
    std::erase(frame.tiles[std::size_t(lease.tile)].leases, lease.id);
    // An adaptive frame's first pass also returns each pixel's variance and cost.
    const bool with_variance = frame.plan.first_tiles > 0 && lease.tile < frame.plan.first_tiles;
    const std::size_t expected_variance = with_variance ? std::size_t(r.area()) * sizeof(float) : 0;
    if (result.rgb().size() != expected || result.variance().size() != expected_variance ||
        result.cost().size() != expected_variance) {
      // The worker's fault: counted as a failed attempt, so that a tile no worker returns
      // whole fails its job with the reason instead of going round for ever.
      const std::string reason = fmt::format(
          "result for lease {}: {} bytes of pixels, {} of variance and {} of cost, expected {}, {} and {}", lease.id,
          result.rgb().size(), result.variance().size(), result.cost().size(), expected, expected_variance,
          expected_variance);
      d.release_locked(lease);
      if (auto w = d.workers.find(worker_id); w != d.workers.end())
        d.count_failure_locked(w->second, job, lease, reason, out);
      d.dispatch_locked(out);
      d.send(out);
      return rod::fail(ErrorCode::invalid_input, reason);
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
    tile.rgb.insert(tile.rgb.end(), result.variance().begin(), result.variance().end());
    tile.rgb.insert(tile.rgb.end(), result.cost().begin(), result.cost().end());
    tile.stats_json = nlohmann::json{{"seconds", result.seconds()}, {"rays", result.rays()},
                                     {"samples", result.samples()}, {"records_made", result.records_made()},
                                     {"lookups", result.cache_lookups()}, {"far_hits", result.cache_far_hits()}}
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
    w.told_to_flush = false;  // as in complete(): earlier tiles' records may be buffered
    w.jobs_seen.erase(job.id);  // its next lease of the job carries the job again
    // ... and all of the job's records: a worker that forgot the job forgot its cache.
    if (failure.job_unknown()) {
      job.cursor.erase(worker_id);
      job.forgot.insert(worker_id);
    }
    // A worker that has forgotten the job (it keeps a few) or could not load it when told
    // to prepare has not failed the tile: the next lease carries the job.
    if (!failure.job_unknown()) d.count_failure_locked(w, job, lease, failure.reason(), out);
    d.dispatch_locked(out);
    d.send(out);
  }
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
    // A worker the job forgot (a failed tile, a job it no longer kept) still made its
    // records for it; a batch for a job this scheduler does not know (one from before a
    // restart of a finished job) is dropped, and the stream goes on.
    if (!job || w == d.workers.end())
      return rod::fail(ErrorCode::not_found, "cache batch for job \"" + batch.job_id() + "\": no such job here");
    // A done job still takes records (the last flushes may come after its last tile):
    // its cache is kept for -af and later jobs.
    if (job->state == StoredJobState::failed || job->state == StoredJobState::cancelled ||
        job->mode == v1::CACHE_MODE_NONE)
      return {};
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
    job->add_batch(batch.records(), worker_id, records->size());
    // Centralised: the reply is every record the worker has not seen. Distributed: the
    // peers have them already; the scheduler only keeps them for late joiners.
    if (job->mode == v1::CACHE_MODE_CENTRALISED && !ended(job->state)) d.send_batches_locked(w->second, *job, out);
    else job->cursor[worker_id] = job->batches.size();
    d.send(out);
  }
  return {};
}

SchedulerCounters Scheduler::counters() const {
  std::lock_guard lock(m_impl->mutex);
  return m_impl->counters;
}

std::size_t Scheduler::workers_connected() const {
  std::lock_guard lock(m_impl->mutex);
  return m_impl->workers.size();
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
