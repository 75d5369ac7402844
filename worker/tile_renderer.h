#pragma once
/// What a worker keeps per job and how it renders one leased tile with librod: the
/// job's scene (loaded once from its bundle), its irradiance cache (kept across the
/// job's tiles and frames, extended by records from other workers), and a frame-sized
/// buffer that render_rect writes the tile into. A tile's pixels depend only on (job,
/// frame, tile) for `path`: any worker gives the same ones.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "farm/bundle.h"
#include "farm/job_settings.h"
#include "rod/cache/irradiance_cache.h"
#include "rod/render/virtual_sources.h"
#include "rod/v1/worker_service.pb.h"

namespace rod::worker {

struct TileOutput {
  std::string rgb;                       ///< float32 LE RGB of the rect, rows top to bottom
  RenderStats stats;
  std::vector<IrradianceRecord> records; ///< records this tile made (not those merged meanwhile)
  std::string variance;                  ///< lease.variance(): float32 LE per pixel of the rect
  std::string cost;                      ///< lease.variance(): likewise, RenderSettings::cost
};

class TileRenderer {
 public:
  /// `threads`: render threads (0: all cores). `blob_file` fetches a blob it lacks.
  TileRenderer(std::filesystem::path cache_dir, int threads, farm::BlobFile blob_file);

  bool has_job(const std::string& job_id) const;
  /// Unpacks the job's bundle and loads its scene. Errors: the bundle, the scene.
  [[nodiscard]] Expected<void> add_job(const rod::v1::JobForWorker& job);
  /// Renders a leased tile. Errors: an unknown job, a lease that does not fit its frame.
  [[nodiscard]] Expected<TileOutput> render(const rod::v1::TileLease& lease);
  /// Records from elsewhere into the job's cache (duplicates skipped); how many were new.
  /// Thread-safe, also while a tile renders (distributed mode's receiving thread); records
  /// of a job not added yet wait for add_job().
  std::size_t merge(const std::string& job_id, std::span<const IrradianceRecord> records);
  /// Forgets jobs other than the `keep` most recently used.
  void trim(std::size_t keep);

 private:
  struct Job {
    std::shared_ptr<const rod::v1::JobSpec> spec;
    farm::JobSettings settings;
    farm::LoadedScene scene;
    std::unique_ptr<IrradianceCache> cache;
    VirtualSources virtual_sources;    ///< ic: made once for the job, not per tile (their -dp pretest)
    Image frame;                       ///< render_rect's target, sized per frame
    std::vector<std::uint16_t> rays;   ///< rays per pixel of the frame; only the lease's rect is set
    std::vector<std::uint16_t> first_sample;  ///< likewise, an adaptive second pass's first samples
    std::vector<std::uint16_t> reach;         ///< likewise, an adaptive pass's reach counts
    ScalarMap variance;                ///< likewise, an adaptive first pass's variance
    ScalarMap cost;                    ///< and its cost
    std::uint64_t last_used = 0;
  };
  std::shared_ptr<Job> find(const std::string& job_id) const;

  std::filesystem::path m_cache_dir;
  int m_threads = 0;
  farm::BlobFile m_blob_file;
  mutable std::mutex m_mutex;  ///< guards the maps (not the jobs: one tile at a time)
  std::map<std::string, std::shared_ptr<Job>> m_jobs;
  std::map<std::string, std::vector<IrradianceRecord>> m_early;  ///< records before their job
  std::uint64_t m_clock = 0;
};

}  // namespace rod::worker
