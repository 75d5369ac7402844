#include "tile_renderer.h"

#include <fmt/format.h>

#include "farm/lease_maps.h"
#include "rod/render/ic_integrator.h"

namespace rod::worker {

TileRenderer::TileRenderer(std::filesystem::path cache_dir, int threads, farm::BlobFile blob_file)
    : m_cache_dir(std::move(cache_dir)), m_threads(threads), m_blob_file(std::move(blob_file)) {}

Expected<void> TileRenderer::add_job(const rod::v1::JobForWorker& message) {
  auto settings = farm::check_job_spec(message.spec());
  if (!settings) return unexpected(settings.error());
  auto dir = farm::unpack_bundle(message.spec().bundle(), m_cache_dir / "bundles", m_blob_file);
  if (!dir) return unexpected(dir.error());
  auto scene = farm::load_bundle_scene(message.spec().bundle(), *dir);
  if (!scene) return unexpected(scene.error());
  Job job;
  job.spec = std::make_shared<rod::v1::JobSpec>(message.spec());
  job.settings = std::move(*settings);
  job.scene = std::move(*scene);
  if (job.settings.render.method == Method::ic) {
    const Scene& s = *job.scene.scene;
    job.cache = std::make_unique<IrradianceCache>(s.bounds_min(), s.bounds_max(),
                                                  cache_settings_for(s, job.settings.render.ic));
    job.virtual_sources = VirtualSources::make(s, job.settings.render.ic.relays, job.settings.render.ic.pretest);
  }
  std::lock_guard lock(m_mutex);
  job.last_used = ++m_clock;
  auto early = m_early.find(message.job_id());
  if (early != m_early.end()) {
    if (job.cache) job.cache->insert_batch(early->second);
    m_early.erase(early);
  }
  m_jobs.insert_or_assign(message.job_id(), std::make_shared<Job>(std::move(job)));
  return {};
}

bool TileRenderer::has_job(const std::string& job_id) const { return find(job_id) != nullptr; }

std::shared_ptr<TileRenderer::Job> TileRenderer::find(const std::string& job_id) const {
  std::lock_guard lock(m_mutex);
  auto it = m_jobs.find(job_id);
  return it == m_jobs.end() ? nullptr : it->second;
}

Expected<TileOutput> TileRenderer::render(const rod::v1::TileLease& lease) {
  const std::shared_ptr<Job> found = find(lease.job_id());
  if (!found) return fail(ErrorCode::invalid_input, "lease for unknown job " + lease.job_id());
  Job& job = *found;
  {
    std::lock_guard lock(m_mutex);
    job.last_used = ++m_clock;
  }
  const int f = int(lease.frame_index());
  auto view = farm::frame_view(*job.spec, f);
  if (!view) return unexpected(view.error());
  const ImageSize size = farm::frame_size(job.settings, *view);
  const PixelRect rect{lease.rect().x0(), lease.rect().y0(), lease.rect().x1(), lease.rect().y1()};
  if (int(lease.width()) != size.x || int(lease.height()) != size.y || rect.empty() || rect.x0 < 0 ||
      rect.y0 < 0 || rect.x1 > size.x || rect.y1 > size.y)
    return fail(ErrorCode::invalid_input, fmt::format("lease {}: tile {}..{} x {}..{} does not fit a {}x{} frame",
                                                      lease.lease_id(), rect.x0, rect.x1, rect.y0, rect.y1, size.x,
                                                      size.y));
  if (job.frame.width != size.x || job.frame.height != size.y) job.frame = Image(size.x, size.y);

  RenderSettings settings = job.settings.render;
  settings.threads = m_threads;
  settings.frame = std::uint32_t(std::max(0, job.spec->frames(f).number()));
  settings.cache = job.cache.get();
  if (job.cache) settings.virtual_sources = &job.virtual_sources;
  // A lease's per-pixel map into the frame-sized `map`; an error names the lease.
  const auto unpack = [&](const std::string& packed, std::vector<std::uint16_t>& map,
                          const char* what) -> Expected<void> {
    auto ok = farm::unpack_rect(packed, rect, size.x, size.y, map, what);
    if (!ok) return fail(ok.error().code, fmt::format("lease {}: {}", lease.lease_id(), ok.error().message));
    return {};
  };
  if (!lease.rays_per_pixel().empty()) {
    if (auto ok = unpack(lease.rays_per_pixel(), job.rays, "rays"); !ok) return unexpected(ok.error());
    settings.rays_per_pixel = job.rays;
    set_selective_reach(settings, job.settings.guidance);  // as render_selective sets it
  }
  if (!lease.first_sample().empty()) {  // an adaptive second pass
    if (auto ok = unpack(lease.first_sample(), job.first_sample, "first samples"); !ok) return unexpected(ok.error());
    settings.first_sample = job.first_sample;
  }
  if (!lease.reach_counts().empty()) {  // an adaptive pass: reach by importance
    if (auto ok = unpack(lease.reach_counts(), job.reach, "reach counts"); !ok) return unexpected(ok.error());
    settings.reach_counts = job.reach;
  }
  if (lease.variance()) {  // an adaptive first pass
    if (job.variance.width != size.x || job.variance.height != size.y) job.variance = ScalarMap(size.x, size.y);
    if (job.cost.width != size.x || job.cost.height != size.y) job.cost = ScalarMap(size.x, size.y);
    settings.variance = &job.variance;
    settings.cost = &job.cost;
  }
  TileOutput out;
  const std::size_t cursor = job.cache ? job.cache->local_size() : 0;
  render_rect(*job.scene.scene, *view, size, settings, rect, job.frame, out.stats);
  if (lease.variance()) {
    out.variance = farm::pack_rect_floats(job.variance.values, size.x, 1, rect);
    out.cost = farm::pack_rect_floats(job.cost.values, size.x, 1, rect);
  }
  if (job.cache) out.records = job.cache->local_records_since(cursor);
  out.rgb = farm::pack_rect_floats(job.frame.rgb, size.x, 3, rect);
  return out;
}

std::size_t TileRenderer::merge(const std::string& job_id, std::span<const IrradianceRecord> records) {
  std::shared_ptr<Job> job;
  {
    std::lock_guard lock(m_mutex);
    auto it = m_jobs.find(job_id);
    if (it == m_jobs.end()) {
      // At most 4 jobs' worth of early records, 1M records each (a worker that never
      // gets the job must not grow without bound).
      if (m_early.size() < 4 || m_early.count(job_id)) {
        auto& early = m_early[job_id];
        if (early.size() + records.size() <= 1'000'000) early.insert(early.end(), records.begin(), records.end());
      }
      return 0;
    }
    job = it->second;
  }
  return job->cache ? job->cache->insert_batch(records) : 0;
}

void TileRenderer::trim(std::size_t keep) {
  std::lock_guard lock(m_mutex);
  while (m_jobs.size() > keep) {
    auto oldest = m_jobs.begin();
    for (auto it = m_jobs.begin(); it != m_jobs.end(); ++it)
      if (it->second->last_used < oldest->second->last_used) oldest = it;
    m_jobs.erase(oldest);
  }
}

}  // namespace rod::worker
