// Scheduler::Impl: dispatch, leases, planning, group commit, the cache hub, assembly.
#include <algorithm>
#include <cstring>

#include <fmt/format.h>

#include "farm/lease_maps.h"
#include "rod/core/log.h"
#include "scheduler/frame_assembly.h"
#include "scheduler/scheduler_state.h"

namespace rod::server {

using namespace detail;

v1::JobStatus Scheduler::Impl::status_locked(const Job& job) const {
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

void Scheduler::Impl::publish_locked(Job& job, const v1::JobEvent& event) {
  for (auto& w : job.watchers) {
    std::lock_guard lock(w->mutex);
    w->events.push_back(event);
    if (!w->previews && event.has_tile()) w->events.back().mutable_tile()->clear_preview_rgb8();
    w->ready.notify_all();
  }
}

void Scheduler::Impl::publish_status_locked(Job& job) {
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

void Scheduler::Impl::end_job_locked(Job& job, StoredJobState state, const std::string& error, Outgoing& out) {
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

void Scheduler::Impl::cancel_lease_locked(const Lease& lease, const std::string& reason, Outgoing& out) {
  auto w = workers.find(lease.worker);
  if (w == workers.end()) return;
  w->second.leases.erase(lease.id);
  v1::SchedulerMessage m;
  m.mutable_cancel()->set_lease_id(lease.id);
  m.mutable_cancel()->set_reason(reason);
  out.emplace_back(w->second.outbox, std::move(m));
}

bool Scheduler::Impl::pick_locked(const Worker& worker, Job*& job_out, int& frame_out, int& tile_out, bool& duplicate,
                                  Outgoing& out) {
  const auto take_pending = [&] {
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
    return false;
  };
  if (take_pending()) return true;
  // Nothing pending. A worker still rendering (it asked for its next lease ahead) waits;
  // an idle one first takes a lease that another worker holds ready and has not begun,
  // then a duplicate of the slowest tile.
  if (!worker.leases.empty()) return false;
  if (take_back_locked(worker, out) && take_pending()) return true;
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

bool Scheduler::Impl::take_back_locked(const Worker& thief, Outgoing& out) {
  // A worker renders its leases in the order they came, so of two or more the newest has
  // not begun (or has only just, or two grants' messages crossed: then the holder's
  // result is refused, its lease being gone, and the idle worker's stands).
  for (auto& [id, holder] : workers) {
    if (id == thief.id || holder.leases.size() < 2) continue;
    auto it = leases.find(*holder.leases.rbegin());
    if (it == leases.end() || ended(it->second.job->state)) continue;
    const Lease lease = it->second;
    const Frame& frame = lease.job->frames[std::size_t(lease.frame)];
    const Tile& tile = frame.tiles[std::size_t(lease.tile)];
    if (!frame.planned || frame.assembled || tile.state != TileState::leased || tile.leases.size() != 1) continue;
    cancel_lease_locked(lease, "taken back for an idle worker", out);
    release_locked(lease);
    leases.erase(it);
    ++counters.leases_taken_back;
    return true;
  }
  return false;
}

void Scheduler::Impl::dispatch_locked(Outgoing& out) {
  for (auto& [id, worker] : workers) {
    while (worker.wanted > 0 && !worker.set_aside) {
      Job* job = nullptr;
      int f = 0, t = 0;
      bool duplicate = false;
      if (!pick_locked(worker, job, f, t, duplicate, out)) break;
      grant_locked(worker, *job, f, t, duplicate, out);
      --worker.wanted;
    }
    // Idle with nothing to lease: its buffered records must not wait for a next tile
    // that may never come (the job's last tiles are elsewhere).
    if (worker.wanted > 0 && worker.leases.empty() && !worker.set_aside) tell_to_flush_locked(worker, out);
  }
}

void Scheduler::Impl::grant_locked(Worker& worker, Job& job, int f, int t, bool duplicate, Outgoing& out) {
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
  // A job introduced by this lease: its records follow the lease (the worker has the job
  // by then), and the lease says how many, so that the worker waits for them all before
  // it renders instead of merging only those that happen to have arrived.
  Outgoing introduction;
  if (worker.jobs_seen.insert(job.id).second)
    l->set_records_follow(introduce_locked(worker, job, *l->mutable_job(), introduction));
  l->set_frame_index(std::uint32_t(f));
  l->set_tile_index(std::uint32_t(t));
  const PixelRect& r = frame.plan.tiles[std::size_t(t)];
  l->mutable_rect()->set_x0(r.x0);
  l->mutable_rect()->set_y0(r.y0);
  l->mutable_rect()->set_x1(r.x1);
  l->mutable_rect()->set_y1(r.y1);
  l->set_width(std::uint32_t(frame.plan.width));
  l->set_height(std::uint32_t(frame.plan.height));
  const bool last = std::none_of(frame.pending.begin(), frame.pending.end(), [&](int k) {
    return frame.tiles[std::size_t(k)].state == TileState::pending;
  });
  l->set_flush_records(last);
  worker.told_to_flush = false;
  if (last) {
    // The frame's other tiles are out: their workers send their buffers with their results
    // (any of those results may be the job's last).
    for (const Tile& other : frame.tiles)
      for (std::uint64_t id : other.leases) {
        auto held = leases.find(id);
        if (held == leases.end()) continue;
        auto w = workers.find(held->second.worker);
        if (w != workers.end() && w->first != worker.id) tell_to_flush_locked(w->second, out);
      }
  }
  const auto in_rect = [&](const std::vector<std::uint16_t>& map) { return farm::pack_rect(map, frame.plan.width, r); };
  const bool second_pass = frame.plan.first_tiles > 0 && t >= frame.plan.first_tiles;
  if (second_pass) {  // adaptive: the extra rays, continuing each pixel's sequence
    l->set_rays_per_pixel(in_rect(frame.plan.extra));
    l->set_first_sample(in_rect(frame.plan.rays));
  } else if (!frame.plan.rays.empty()) {
    l->set_rays_per_pixel(in_rect(frame.plan.rays));
  }
  if (!frame.plan.reach.empty()) l->set_reach_counts(in_rect(frame.plan.reach));
  l->set_variance(frame.plan.first_tiles > 0 && !second_pass);
  l->set_deadline_seconds(options.lease_seconds);
  l->set_duplicate(duplicate);
  worker.leases.insert(lease.id);
  leases.emplace(lease.id, lease);
  ++counters.leases;
  ++job.leases;
  ++job.leases_unsaved;
  if (duplicate) ++job.duplicate_leases;
  out.emplace_back(worker.outbox, std::move(m));
  for (auto& x : introduction) out.push_back(std::move(x));
}

void Scheduler::Impl::tell_to_flush_locked(Worker& worker, Outgoing& out) {
  if (worker.told_to_flush) return;  // once until its next lease
  worker.told_to_flush = true;
  v1::SchedulerMessage m;
  m.mutable_flush();
  out.emplace_back(worker.outbox, std::move(m));
}

std::uint32_t Scheduler::Impl::introduce_locked(Worker& worker, Job& job, v1::JobForWorker& j, Outgoing& out) {
  j.set_job_id(job.id);
  *j.mutable_spec() = *job.spec;
  if (job.mode == v1::CACHE_MODE_DISTRIBUTED) {
    for (const std::string& p : peers_locked(job, worker.id)) j.add_peers(p);
    announce_peers_locked(job, worker.id, out);
  }
  // Also without sharing: a job's stored batches are then its -af records only.
  return send_batches_locked(worker, job, out);
}

void Scheduler::Impl::prepare_locked(Worker& worker, Outgoing& out) {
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

std::vector<std::string> Scheduler::Impl::peers_locked(const Job& job, const std::string& except) const {
  std::vector<std::string> out;
  for (const auto& [id, w] : workers)
    if (id != except && !w.peer_address.empty() && w.jobs_seen.count(job.id)) out.push_back(w.peer_address);
  return out;
}

void Scheduler::Impl::announce_peers_locked(const Job& job, const std::string& except, Outgoing& out) {
  for (auto& [id, w] : workers) {
    if (id == except || !w.jobs_seen.count(job.id)) continue;
    v1::SchedulerMessage m;
    m.mutable_peers()->set_job_id(job.id);
    for (const std::string& p : peers_locked(job, id)) m.mutable_peers()->add_peers(p);
    out.emplace_back(w.outbox, std::move(m));
  }
}

std::uint32_t Scheduler::Impl::send_batches_locked(Worker& worker, Job& job, Outgoing& out) {
  std::uint32_t sent = 0;
  std::size_t& cursor = job.cursor[worker.id];
  const bool own_too = job.forgot.erase(worker.id) > 0;
  for (; cursor < job.batches.size(); ++cursor) {
    if (job.batch_from[cursor] == worker.id && !own_too) continue;
    v1::SchedulerMessage m;
    m.mutable_records()->set_job_id(job.id);
    m.mutable_records()->set_records(*job.batches[cursor]);
    out.emplace_back(worker.outbox, std::move(m));
    ++sent;
  }
  return sent;
}

void Scheduler::Impl::release_locked(const Lease& lease) {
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

void Scheduler::Impl::send(Outgoing& out) {
  for (auto& [outbox, message] : out)
    if (outbox) outbox(std::move(message));
  out.clear();
}

void Scheduler::Impl::committer_loop() {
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

void Scheduler::Impl::commit_batch(std::deque<Commit>& batch) {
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
    send(out);
  }
}

void Scheduler::Impl::count_failure_locked(Worker& w, Job& job, const Lease& lease, const std::string& reason, Outgoing& out) {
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

void Scheduler::Impl::save_leases(const std::string& job_id) {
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

void Scheduler::Impl::apply_commit_locked(Job& job, const StoredTile& tile, const Expected<bool>& fresh, Outgoing& out) {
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
    // The pixels only (an adaptive first-pass tile's variance and cost follow them).
    const std::size_t bytes = std::size_t(frame.plan.tiles[std::size_t(tile.tile_index)].area()) * 3 * sizeof(float);
    const std::string rgb(tile.rgb.begin(), tile.rgb.begin() + std::ptrdiff_t(std::min(bytes, tile.rgb.size())));
    done->set_preview_rgb8(preview_rgb8(rgb, preview_settings(job, tile.frame_index)));
  }
  publish_locked(job, e);
  if (frame.done == int(frame.tiles.size())) queue_assembly_locked(job, frame);
}

void Scheduler::Impl::push_task(Task task) {
  {
    std::lock_guard lock(task_mutex);
    tasks.push_back(std::move(task));
  }
  task_ready.notify_one();
}

void Scheduler::Impl::planner_loop() {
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
    else if (task.kind == Task::Kind::second_pass) plan_second_pass(task.job, task.frame);
    else assemble(task.job, task.frame);
  }
}

void Scheduler::Impl::plan_next(const std::string& job_id) {
  std::shared_ptr<FramePlanner> planner;
  int index = 0;
  {
    std::lock_guard lock(mutex);
    auto it = by_id.find(job_id);
    if (it == by_id.end() || ended(it->second->state) || !it->second->planner) return;
    Job& job = *it->second;
    while (job.next_plan < int(job.frames.size()) && job.frames[std::size_t(job.next_plan)].planned) ++job.next_plan;
    if (job.next_plan >= int(job.frames.size())) {
      // An adaptive job's planner plans its frames' second passes yet.
      if (job.settings.guidance.importance.mode != ImportanceMode::adaptive) job.planner.reset();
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
    send(out);
  }
  push_task({Task::Kind::plan, job_id, 0});
}

void Scheduler::Impl::install_plan_locked(Job& job, StoredFrame plan, const std::vector<StoredTile>& done_tiles) {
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

void Scheduler::Impl::queue_assembly_locked(Job& job, Frame& frame) {
  if (frame.assembling || frame.assembled) return;
  frame.assembling = true;  // (or planning its second pass)
  const bool first_pass_done = frame.plan.first_tiles > 0 && frame.plan.extra.empty();
  push_task({first_pass_done ? Task::Kind::second_pass : Task::Kind::assemble, job.id, frame.plan.index});
}

void Scheduler::Impl::plan_second_pass(const std::string& job_id, int index) {
  StoredFrame plan;
  std::shared_ptr<FramePlanner> planner;
  {
    std::lock_guard lock(mutex);
    Job* job = job_or_null(job_id);
    if (!job || ended(job->state)) return;
    if (!job->planner)  // (kept for adaptive jobs; made again rather than leave the frame waiting)
      job->planner = std::make_shared<FramePlanner>(store, job->spec, job->settings, work_dir);
    plan = job->frames[std::size_t(index)].plan;
    planner = job->planner;
  }
  const auto t_plan = std::chrono::steady_clock::now();
  // The first pass's image, variance and cost, from its tiles (the only ones so far).
  Expected<void> planned;
  auto tiles = store.tiles(job_id, index, true);
  Image first(plan.width, plan.height);
  ScalarMap variance(plan.width, plan.height), cost(plan.width, plan.height);
  if (!tiles)
    planned = unexpected(tiles.error());
  else if (tiles->size() != std::size_t(plan.first_tiles))
    planned = rod::fail(ErrorCode::internal, fmt::format("job {} frame {}: {} of {} first-pass tiles stored", job_id,
                                                         index, tiles->size(), plan.first_tiles));
  else
    planned = paste_tiles(job_id, plan, *tiles, first, nullptr, &variance, &cost);
  if (planned) planned = planner->plan_second_pass(plan, first, variance, cost);
  if (planned) planned = store.put_frame_plan(job_id, plan);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_plan).count();
  Outgoing out;
  {
    std::lock_guard lock(mutex);
    Job* live = job_or_null(job_id);
    if (!live || ended(live->state)) return;
    Job& job = *live;
    Frame& frame = job.frames[std::size_t(index)];
    if (!planned) {
      logger()->error("job {} frame {}: cannot plan the second pass: {}", job_id, index, planned.error().message);
      end_job_locked(job, StoredJobState::failed,
                     fmt::format("frame {} ({}): second pass: {}", index, job.spec->frames(index).number(),
                                 planned.error().message),
                     out);
    } else {
      const std::size_t before = frame.tiles.size();
      frame.plan = std::move(plan);
      frame.tiles.resize(frame.plan.tiles.size());
      for (std::size_t t = before; t < frame.tiles.size(); ++t) frame.pending.push_back(int(t));
      frame.seconds_planning += seconds;
      frame.assembling = false;
      if (frame.done == int(frame.tiles.size())) queue_assembly_locked(job, frame);  // no ray left to spend
      dispatch_locked(out);
    }
    send(out);
  }
}

void Scheduler::Impl::assemble(const std::string& job_id, int index) {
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
    job.planner.reset();  // an adaptive job kept it (and its scene) for the second passes
    if (auto ok = store.set_job_state(job_id, job.state, "", finished); !ok)
      logger()->error("job {}: cannot store its state: {}", job_id, ok.error().message);
    logger()->info("job {} done", job_id);
    publish_status_locked(job);
  }
}

PreviewSettings Scheduler::Impl::preview_settings(const Job& job, int index) const {
  PreviewSettings p;
  p.exposure = job.settings.exposure;
  p.reinhard = job.settings.reinhard;
  p.view_line = job.spec->frames(index).view();
  return p;
}

void Scheduler::Impl::reaper_loop() {
  std::unique_lock lock(task_mutex);
  while (!stopping) {
    reaper_wake.wait_for(lock, std::chrono::milliseconds(200));
    if (stopping) return;
    lock.unlock();
    expire();
    lock.lock();
  }
}

void Scheduler::Impl::expire() {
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
    send(out);
  }
}

bool Scheduler::Impl::snapshot(const std::string& job_id, const std::shared_ptr<JobEventQueue>& queue) {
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

void Scheduler::Impl::fill_tile_done(v1::TileDone& done, const Frame& frame, int f, int t) {
  done.set_frame_index(std::uint32_t(f));
  done.set_tile_index(std::uint32_t(t));
  const PixelRect& r = frame.plan.tiles[std::size_t(t)];
  done.mutable_rect()->set_x0(r.x0);
  done.mutable_rect()->set_y0(r.y0);
  done.mutable_rect()->set_x1(r.x1);
  done.mutable_rect()->set_y1(r.y1);
  done.set_frame_tiles(std::uint32_t(frame.tiles.size()));
}

Job* Scheduler::Impl::job_or_null(const std::string& id) const {
  auto it = by_id.find(id);
  return it == by_id.end() ? nullptr : it->second;
}

Job& Scheduler::Impl::add_job_locked(const StoredJob& stored, std::shared_ptr<const v1::JobSpec> spec, farm::JobSettings settings) {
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

}  // namespace rod::server
