#pragma once
/// The scheduler's durable store: jobs, frames, finished tiles and each job's irradiance
/// records in SQLite (WAL, synchronous=NORMAL: a process killed with kill -9 loses nothing
/// that was committed), beside a content-addressed blob directory (scene files, result
/// images). Knows nothing of protobuf or gRPC: a job's spec is opaque bytes.
///
/// Layout of `dir`: `rod.sqlite` (+ -wal), `rod.lock` and `blobs/ab/abcdef...` (first two
/// hex digits of the SHA-256 as a folder). One process at a time opens a store: open()
/// holds `rod.lock` (flock) and SQLite's locks until the store is closed, and refuses a
/// store that another process holds, naming it. A blob is written to a temporary file in `blobs/`
/// and renamed into place, so a blob that exists is complete.
///
/// Thread-safe: every method may be called from any thread (one connection behind a
/// mutex; SQLite's own locking is not relied on).
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "rod/core/expected.h"
#include "rod/image/pixel_rect.h"

namespace rod::server {

/// Stored as integers; the values are part of the file format.
enum class StoredJobState : int { queued = 1, running = 2, done = 3, failed = 4, cancelled = 5 };

struct StoredJob {
  std::string id;                 ///< "j" + seq
  std::int64_t seq = 0;           ///< 1, 2, 3, ... in creation order
  std::vector<std::uint8_t> spec; ///< the serialised rod.v1.JobSpec
  StoredJobState state = StoredJobState::queued;
  std::string error;              ///< why it failed ("" otherwise)
  double created_s = 0;           ///< Unix time, seconds
  double finished_s = 0;          ///< 0 while not ended
  /// Tile leases handed out for the job over every scheduler run (as far as counted
  /// before a crash: the scheduler adds them with each commit of results).
  std::int64_t leases = 0;
};

/// A serialised record batch and its record count, as cache_batches stores them.
struct CacheBatchRow {
  std::vector<std::uint8_t> batch;
  std::uint32_t count = 0;
};

/// A file kept as a blob: its name among a frame's results and its content's hash.
struct StoredFile {
  std::string name, sha256;
};

/// A frame's plan (tiles and rays) once the guidance pass has made it, and its result.
struct StoredFrame {
  int index = 0;                        ///< 0-based index into the job's frames
  int width = 0, height = 0;            ///< pixels
  std::vector<PixelRect> tiles;         ///< in dispatch order
  std::vector<std::uint16_t> rays;      ///< width * height rays per pixel; empty: uniform
  bool done = false;                    ///< assembled: exr_sha and png_sha are set
  std::string exr_sha, png_sha;         ///< result blobs
  double seconds = 0;                   ///< first lease to last tile
  /// The guidance maps (--maps), written when the frame was planned: "estimate.exr", ...
  std::vector<StoredFile> maps;
  /// --importance adaptive: tiles[0, first_tiles) are the first pass (`rays`; their
  /// results carry each pixel's variance and cost), the rest the second (`extra`, planned
  /// once the first pass is done: empty until then). 0: not adaptive.
  int first_tiles = 0;
  std::vector<std::uint16_t> extra;
  /// --importance adaptive: width * height ray counts by which both passes' cache reach
  /// goes (RenderSettings::reach_counts: the importance map's rays); empty: by their rays.
  std::vector<std::uint16_t> reach;
};

/// A finished tile (its pixels are kept until the frame is assembled).
struct StoredTile {
  int frame_index = 0;
  int tile_index = 0;
  std::vector<std::uint8_t> rgb;  ///< float32 RGB of the tile's rect, row-major (may be empty after assembly)
  std::string worker;             ///< who rendered it
  std::string stats_json;         ///< seconds, rays, ... as the worker reported them
};

class JobStore {
 public:
  /// Opens (creating if needed) the store in `dir`. Errors: io (cannot create or open),
  /// invalid_input (a file that is not a RoD store, or of a newer schema version; a store
  /// that another open JobStore holds, in this process or another).
  [[nodiscard]] static Expected<std::unique_ptr<JobStore>> open(const std::filesystem::path& dir);
  ~JobStore();
  JobStore(const JobStore&) = delete;
  JobStore& operator=(const JobStore&) = delete;

  // --- blobs (content-addressed by lower-case hex SHA-256) ---
  bool has_blob(std::string_view sha256) const;
  /// Stores `bytes` under `sha256` (the caller has checked the hash). Storing a blob that
  /// exists is a no-op that returns false; a new one returns true. Errors: io.
  [[nodiscard]] Expected<bool> put_blob(std::string_view sha256, std::span<const std::uint8_t> bytes);
  /// Moves a finished file into the store under `sha256` (rename, or copy + remove across
  /// file systems). Errors: io.
  [[nodiscard]] Expected<bool> adopt_blob(std::string_view sha256, const std::filesystem::path& file);
  /// Where the blob is (whether or not it exists).
  std::filesystem::path blob_path(std::string_view sha256) const;
  /// Errors: not_found, io.
  [[nodiscard]] Expected<std::vector<std::uint8_t>> read_blob(std::string_view sha256) const;

  // --- jobs ---
  /// A new job in state queued and, in the same transaction, the cache batches it starts
  /// with (-af). Errors: io.
  [[nodiscard]] Expected<StoredJob> create_job(std::span<const std::uint8_t> spec, double created_s,
                                               std::span<const CacheBatchRow> cache_batches = {});
  /// Errors: not_found, io.
  [[nodiscard]] Expected<void> set_job_state(std::string_view job_id, StoredJobState state,
                                             std::string_view error, double finished_s);
  /// Errors: not_found, io.
  [[nodiscard]] Expected<StoredJob> job(std::string_view job_id) const;
  /// Adds `count` to the job's lease count. Errors: not_found, io.
  [[nodiscard]] Expected<void> add_job_leases(std::string_view job_id, std::int64_t count);
  /// Newest first; at most `limit`.
  [[nodiscard]] Expected<std::vector<StoredJob>> jobs(std::size_t limit) const;
  /// Jobs in state queued or running, oldest first (what a restarted scheduler resumes).
  [[nodiscard]] Expected<std::vector<StoredJob>> unfinished_jobs() const;

  // --- frames ---
  /// Stores a frame's plan (replacing one stored before for the same frame). Errors: io.
  [[nodiscard]] Expected<void> put_frame_plan(std::string_view job_id, const StoredFrame& frame);
  /// Marks a frame assembled. Errors: not_found (no plan), io.
  [[nodiscard]] Expected<void> set_frame_done(std::string_view job_id, int frame_index,
                                              std::string_view exr_sha, std::string_view png_sha,
                                              double seconds);
  /// Every planned frame of the job, by index.
  [[nodiscard]] Expected<std::vector<StoredFrame>> frames(std::string_view job_id) const;

  // --- tiles ---
  /// Commits finished tiles in one transaction. A tile already stored keeps its first
  /// result; the result says, per input tile, whether it was new (true) or a duplicate.
  [[nodiscard]] Expected<std::vector<bool>> put_tiles(std::string_view job_id,
                                                      std::span<const StoredTile> tiles);
  /// Finished tiles of a frame, with pixels when `with_pixels`, by tile index.
  [[nodiscard]] Expected<std::vector<StoredTile>> tiles(std::string_view job_id, int frame_index,
                                                        bool with_pixels) const;
  /// Drops the pixels of a frame's tiles (after assembly; the rows stay). Errors: io.
  [[nodiscard]] Expected<void> drop_tile_pixels(std::string_view job_id, int frame_index);
  /// Counts a failed attempt at a tile; returns the attempts so far (1 after the first).
  [[nodiscard]] Expected<int> add_tile_failure(std::string_view job_id, int frame_index, int tile_index);

  // --- the job's irradiance cache (rod's serialised record batches, in arrival order) ---
  [[nodiscard]] Expected<void> append_cache_batch(std::string_view job_id,
                                                  std::span<const std::uint8_t> batch, std::uint32_t count);
  /// All batches of the job, in the order appended.
  [[nodiscard]] Expected<std::vector<std::vector<std::uint8_t>>> cache_batches(std::string_view job_id) const;

 private:
  struct Impl;
  explicit JobStore(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> m_impl;
};

}  // namespace rod::server
