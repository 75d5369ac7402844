// The scheduler's SQLite store: what is committed comes back byte for byte after a reopen,
// tiles keep their first result, ids are strict, and a file that is not a store of ours
// (garbage, another program's database, a newer schema, a store open elsewhere) is
// refused with an error.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "store/job_store.h"
#include "test_paths.h"

namespace rod::server {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

/// A fresh folder named after the running test.
fs::path fresh_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return rod::test::temp_dir((std::string(info->test_suite_name()) + "-" + info->name()).c_str());
}

std::unique_ptr<JobStore> open_store(const fs::path& dir) {
  auto store = JobStore::open(dir);
  EXPECT_TRUE(store.has_value()) << (store ? "" : store.error().message);
  return store ? std::move(*store) : nullptr;
}

Bytes bytes_of(const std::string& s) { return Bytes(s.begin(), s.end()); }

/// A fixed 64-hex-digit "hash" (the store trusts the caller's hash; none is computed here).
std::string fake_sha(char digit) { return std::string(64, digit); }

StoredTile make_tile(int frame, int tile, Bytes rgb, std::string worker, std::string stats = "{}") {
  StoredTile t;
  t.frame_index = frame;
  t.tile_index = tile;
  t.rgb = std::move(rgb);
  t.worker = std::move(worker);
  t.stats_json = std::move(stats);
  return t;
}

/// Sets PRAGMA user_version of the SQLite file `file` (not through the store).
void set_user_version(const fs::path& file, int version) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(file.c_str(), &db), SQLITE_OK);
  const std::string sql = "PRAGMA user_version = " + std::to_string(version);
  EXPECT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
}

TEST(JobStore, OpenCreatesFolderDatabaseAndBlobDir) {
  const fs::path dir = fresh_dir() / "nested" / "store";
  auto store = open_store(dir);
  ASSERT_NE(store, nullptr);
  EXPECT_TRUE(fs::is_regular_file(dir / "rod.sqlite"));
  EXPECT_TRUE(fs::is_directory(dir / "blobs"));
  // The schema version is written.
  store.reset();
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open((dir / "rod.sqlite").c_str(), &db), SQLITE_OK);
  sqlite3_stmt* s = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(db, "PRAGMA user_version", -1, &s, nullptr), SQLITE_OK);
  ASSERT_EQ(sqlite3_step(s), SQLITE_ROW);
  EXPECT_EQ(sqlite3_column_int(s, 0), 4);
  sqlite3_finalize(s);
  ASSERT_EQ(sqlite3_prepare_v2(db, "PRAGMA journal_mode", -1, &s, nullptr), SQLITE_OK);
  ASSERT_EQ(sqlite3_step(s), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(s, 0)), "wal");
  sqlite3_finalize(s);
  sqlite3_close(db);
}

TEST(JobStore, ReopenKeepsJobsFramesTilesAndBatches) {
  const fs::path dir = fresh_dir();
  const Bytes spec = {0x0a, 0x00, 0xff, 0x10, 0x00};  // embedded zero bytes survive
  const Bytes rgb = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  {
    auto store = open_store(dir);
    ASSERT_NE(store, nullptr);
    auto job = store->create_job(spec, 1700000000.25);
    ASSERT_TRUE(job) << job.error().message;
    EXPECT_EQ(job->id, "j1");
    StoredFrame f;
    f.index = 0;
    f.width = 2;
    f.height = 1;
    f.tiles = {PixelRect{0, 0, 2, 1}};
    f.rays = {7, 65535};
    ASSERT_TRUE(store->put_frame_plan("j1", f));
    ASSERT_TRUE(store->put_tiles("j1", std::vector<StoredTile>{make_tile(0, 0, rgb, "w1")}));
    ASSERT_TRUE(store->append_cache_batch("j1", bytes_of("batch"), 3));
    ASSERT_TRUE(store->set_job_state("j1", StoredJobState::running, "", 0));
  }  // closed
  auto store = open_store(dir);
  ASSERT_NE(store, nullptr);
  auto job = store->job("j1");
  ASSERT_TRUE(job) << job.error().message;
  EXPECT_EQ(job->seq, 1);
  EXPECT_EQ(job->spec, spec);
  EXPECT_EQ(job->state, StoredJobState::running);
  EXPECT_DOUBLE_EQ(job->created_s, 1700000000.25);
  auto frames = store->frames("j1");
  ASSERT_TRUE(frames);
  ASSERT_EQ(frames->size(), 1u);
  EXPECT_EQ((*frames)[0].rays, (std::vector<std::uint16_t>{7, 65535}));
  auto tiles = store->tiles("j1", 0, true);
  ASSERT_TRUE(tiles);
  ASSERT_EQ(tiles->size(), 1u);
  EXPECT_EQ((*tiles)[0].rgb, rgb);
  EXPECT_EQ((*tiles)[0].worker, "w1");
  auto batches = store->cache_batches("j1");
  ASSERT_TRUE(batches);
  ASSERT_EQ(batches->size(), 1u);
  EXPECT_EQ((*batches)[0], bytes_of("batch"));
  // Sequence numbers continue after a reopen.
  auto second = store->create_job({}, 2);
  ASSERT_TRUE(second);
  EXPECT_EQ(second->id, "j2");
}

TEST(JobStore, JobIdsCountFromOneInCreationOrder) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  for (int i = 1; i <= 3; ++i) {
    auto job = store->create_job(bytes_of("spec" + std::to_string(i)), 100.0 + i);
    ASSERT_TRUE(job) << job.error().message;
    EXPECT_EQ(job->id, "j" + std::to_string(i));
    EXPECT_EQ(job->seq, i);
    EXPECT_EQ(job->state, StoredJobState::queued);
    EXPECT_EQ(job->error, "");
    EXPECT_EQ(job->finished_s, 0.0);
  }
  auto j2 = store->job("j2");
  ASSERT_TRUE(j2);
  EXPECT_EQ(j2->spec, bytes_of("spec2"));
  EXPECT_DOUBLE_EQ(j2->created_s, 102.0);
  // An empty spec is stored as empty, not lost.
  auto empty = store->create_job({}, 5);
  ASSERT_TRUE(empty);
  auto back = store->job(empty->id);
  ASSERT_TRUE(back);
  EXPECT_TRUE(back->spec.empty());
}

TEST(JobStore, JobsListsNewestFirstUpToLimit) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(store->create_job({}, i));
  auto three = store->jobs(3);
  ASSERT_TRUE(three);
  ASSERT_EQ(three->size(), 3u);
  EXPECT_EQ((*three)[0].id, "j5");
  EXPECT_EQ((*three)[1].id, "j4");
  EXPECT_EQ((*three)[2].id, "j3");
  auto all = store->jobs(100);
  ASSERT_TRUE(all);
  ASSERT_EQ(all->size(), 5u);
  EXPECT_EQ(all->back().id, "j1");
  auto huge = store->jobs(SIZE_MAX);  // must not wrap to a negative LIMIT
  ASSERT_TRUE(huge);
  EXPECT_EQ(huge->size(), 5u);
  auto none = store->jobs(0);
  ASSERT_TRUE(none);
  EXPECT_TRUE(none->empty());
}

TEST(JobStore, UnfinishedJobsAreQueuedOrRunningOldestFirst) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  for (int i = 0; i < 6; ++i) ASSERT_TRUE(store->create_job({}, i));
  ASSERT_TRUE(store->set_job_state("j1", StoredJobState::done, "", 10));
  ASSERT_TRUE(store->set_job_state("j2", StoredJobState::running, "", 0));
  ASSERT_TRUE(store->set_job_state("j3", StoredJobState::failed, "scene: parse error", 11));
  ASSERT_TRUE(store->set_job_state("j4", StoredJobState::cancelled, "", 12));
  ASSERT_TRUE(store->set_job_state("j6", StoredJobState::running, "", 0));
  auto unfinished = store->unfinished_jobs();
  ASSERT_TRUE(unfinished);
  std::vector<std::string> ids;
  for (const StoredJob& j : *unfinished) ids.push_back(j.id);
  EXPECT_EQ(ids, (std::vector<std::string>{"j2", "j5", "j6"}));
  EXPECT_EQ((*unfinished)[0].state, StoredJobState::running);
  EXPECT_EQ((*unfinished)[1].state, StoredJobState::queued);
}

TEST(JobStore, SetJobStateStoresErrorAndFinishTime) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  ASSERT_TRUE(
      store->set_job_state("j1", StoredJobState::failed, "office.rad:118: bad polygon", 42.5));
  auto j = store->job("j1");
  ASSERT_TRUE(j);
  EXPECT_EQ(j->state, StoredJobState::failed);
  EXPECT_EQ(j->error, "office.rad:118: bad polygon");
  EXPECT_DOUBLE_EQ(j->finished_s, 42.5);
}

TEST(JobStore, UnknownOrMalformedJobIdIsNotFound) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  auto unknown = store->set_job_state("j7", StoredJobState::done, "", 1);
  ASSERT_FALSE(unknown);
  EXPECT_EQ(unknown.error().code, ErrorCode::not_found);
  EXPECT_EQ(unknown.error().message, "job \"j7\" not found");
  for (const char* id : {"jx", "", "j", "j-1", "j01", "j+1", "J1", "j1 ", "1", "j0",
                         "j99999999999999999999"}) {
    auto j = store->job(id);
    ASSERT_FALSE(j) << id;
    EXPECT_EQ(j.error().code, ErrorCode::not_found) << id;
    EXPECT_EQ(j.error().message, std::string("job \"") + id + "\" not found");
    auto f = store->frames(id);
    ASSERT_FALSE(f) << id;
    EXPECT_EQ(f.error().code, ErrorCode::not_found) << id;
    auto s = store->set_job_state(id, StoredJobState::done, "", 1);
    ASSERT_FALSE(s) << id;
    EXPECT_EQ(s.error().code, ErrorCode::not_found) << id;
  }
  // Job-scoped writes on an unknown job are not_found too, and store nothing.
  auto tiles = store->put_tiles("j2", std::vector<StoredTile>{make_tile(0, 0, {1}, "w")});
  ASSERT_FALSE(tiles);
  EXPECT_EQ(tiles.error().code, ErrorCode::not_found);
  auto failure = store->add_tile_failure("j2", 0, 0);
  ASSERT_FALSE(failure);
  EXPECT_EQ(failure.error().code, ErrorCode::not_found);
  auto batch = store->append_cache_batch("j2", bytes_of("x"), 1);
  ASSERT_FALSE(batch);
  EXPECT_EQ(batch.error().code, ErrorCode::not_found);
  auto plan = store->put_frame_plan("j2", StoredFrame{});
  ASSERT_FALSE(plan);
  EXPECT_EQ(plan.error().code, ErrorCode::not_found);
}

TEST(JobStore, FramePlanRoundTripsTilesAndRaysExactly) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  StoredFrame f;
  f.index = 1;
  f.width = 3;
  f.height = 2;
  // Negative and large coordinates check the signed little-endian encoding.
  f.tiles = {PixelRect{0, 0, 3, 1}, PixelRect{0, 1, 3, 2}, PixelRect{-5, -1, 2147483647, 65536}};
  f.rays = {1, 2, 255, 256, 65535, 0};
  f.maps = {{"estimate.exr", fake_sha('a')}, {"tiles.png", fake_sha('b')}};
  f.first_tiles = 2;
  f.extra = {0, 3, 65535, 1, 0, 7};
  f.reach = {5, 1, 1, 2, 65535, 3};
  ASSERT_TRUE(store->put_frame_plan("j1", f));
  StoredFrame uniform;
  uniform.index = 0;
  uniform.width = 4;
  uniform.height = 4;
  uniform.tiles = {PixelRect{0, 0, 4, 4}};
  ASSERT_TRUE(store->put_frame_plan("j1", uniform));

  auto frames = store->frames("j1");
  ASSERT_TRUE(frames) << frames.error().message;
  ASSERT_EQ(frames->size(), 2u);
  const StoredFrame& a = (*frames)[0];  // by index
  EXPECT_EQ(a.index, 0);
  EXPECT_EQ(a.tiles, uniform.tiles);
  EXPECT_TRUE(a.rays.empty());
  const StoredFrame& b = (*frames)[1];
  EXPECT_EQ(b.index, 1);
  EXPECT_EQ(b.width, 3);
  EXPECT_EQ(b.height, 2);
  EXPECT_EQ(b.tiles, f.tiles);
  EXPECT_EQ(b.rays, f.rays);
  ASSERT_EQ(b.maps.size(), 2u);
  EXPECT_EQ(b.maps[1].name, "tiles.png");
  EXPECT_EQ(b.maps[1].sha256, fake_sha('b'));
  EXPECT_TRUE(a.maps.empty());
  EXPECT_EQ(b.first_tiles, 2);
  EXPECT_EQ(b.extra, f.extra);
  EXPECT_TRUE(a.extra.empty());
  EXPECT_EQ(b.reach, f.reach);
  EXPECT_TRUE(a.reach.empty());
  EXPECT_FALSE(b.done);
  EXPECT_EQ(b.exr_sha, "");

  ASSERT_TRUE(store->set_frame_done("j1", 1, fake_sha('e'), fake_sha('f'), 12.5));
  frames = store->frames("j1");
  ASSERT_TRUE(frames);
  EXPECT_TRUE((*frames)[1].done);
  EXPECT_EQ((*frames)[1].exr_sha, fake_sha('e'));
  EXPECT_EQ((*frames)[1].png_sha, fake_sha('f'));
  EXPECT_DOUBLE_EQ((*frames)[1].seconds, 12.5);
  EXPECT_EQ((*frames)[1].tiles, f.tiles);  // the plan stays
}

TEST(JobStore, PutFramePlanReplacesEarlierPlan) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  StoredFrame f;
  f.width = 2;
  f.height = 2;
  f.tiles = {PixelRect{0, 0, 2, 2}};
  f.rays = {1, 1, 1, 1};
  ASSERT_TRUE(store->put_frame_plan("j1", f));
  f.tiles = {PixelRect{0, 0, 2, 1}, PixelRect{0, 1, 2, 2}};
  f.rays = {9, 8, 7, 6};
  ASSERT_TRUE(store->put_frame_plan("j1", f));
  auto frames = store->frames("j1");
  ASSERT_TRUE(frames);
  ASSERT_EQ(frames->size(), 1u);
  EXPECT_EQ((*frames)[0].tiles, f.tiles);
  EXPECT_EQ((*frames)[0].rays, (std::vector<std::uint16_t>{9, 8, 7, 6}));
}

TEST(JobStore, FramePlanWithWrongRayCountIsInvalidInput) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  StoredFrame f;
  f.width = 2;
  f.height = 2;
  f.rays = {1, 2, 3};
  auto r = store->put_frame_plan("j1", f);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::invalid_input);
  // An adaptive plan needs its first pass's rays, and a second pass of the frame's size.
  f.rays.clear();
  f.tiles = {PixelRect{0, 0, 2, 2}};
  f.first_tiles = 1;
  EXPECT_FALSE(store->put_frame_plan("j1", f));
  f.rays = {2, 2, 2, 2};
  f.extra = {1, 1};
  EXPECT_FALSE(store->put_frame_plan("j1", f));
  f.extra.clear();
  f.reach = {5, 5, 5};  // reach counts, likewise, one per pixel
  EXPECT_FALSE(store->put_frame_plan("j1", f));
  auto frames = store->frames("j1");
  ASSERT_TRUE(frames);
  EXPECT_TRUE(frames->empty());
}

TEST(JobStore, SetFrameDoneWithoutPlanIsNotFound) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  auto r = store->set_frame_done("j1", 3, fake_sha('a'), fake_sha('b'), 1);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::not_found);
}

TEST(JobStore, PutTilesFirstResultWins) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  auto first = store->put_tiles(
      "j1", std::vector<StoredTile>{make_tile(0, 0, {1, 1}, "alpha", "{\"s\":1}"),
                                    make_tile(0, 1, {2, 2}, "alpha")});
  ASSERT_TRUE(first) << first.error().message;
  EXPECT_EQ(*first, (std::vector<bool>{true, true}));
  // Tile 1 again (a lease that expired but finished anyway), a new tile 2, and tile 2
  // twice in the same span.
  auto second = store->put_tiles("j1", std::vector<StoredTile>{make_tile(0, 1, {9, 9}, "beta"),
                                                               make_tile(0, 2, {3, 3}, "beta"),
                                                               make_tile(0, 2, {8, 8}, "gamma")});
  ASSERT_TRUE(second) << second.error().message;
  EXPECT_EQ(*second, (std::vector<bool>{false, true, false}));
  auto tiles = store->tiles("j1", 0, true);
  ASSERT_TRUE(tiles);
  ASSERT_EQ(tiles->size(), 3u);
  EXPECT_EQ((*tiles)[0].stats_json, "{\"s\":1}");
  EXPECT_EQ((*tiles)[1].rgb, (Bytes{2, 2}));
  EXPECT_EQ((*tiles)[1].worker, "alpha");
  EXPECT_EQ((*tiles)[2].rgb, (Bytes{3, 3}));
  EXPECT_EQ((*tiles)[2].worker, "beta");
  auto empty = store->put_tiles("j1", std::span<const StoredTile>{});
  ASSERT_TRUE(empty);
  EXPECT_TRUE(empty->empty());
}

TEST(JobStore, TilePixelsRoundTripByteExact) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  // A 64x32 tile of float32 RGB with every byte value, zeros included.
  Bytes rgb(64 * 32 * 3 * 4);
  for (std::size_t i = 0; i < rgb.size(); ++i) {
    rgb[i] = static_cast<std::uint8_t>((i * 131 + 7) % 256);
  }
  rgb[0] = 0;
  ASSERT_TRUE(store->put_tiles("j1", std::vector<StoredTile>{make_tile(2, 5, rgb, "w")}));
  auto tiles = store->tiles("j1", 2, true);
  ASSERT_TRUE(tiles);
  ASSERT_EQ(tiles->size(), 1u);
  EXPECT_EQ((*tiles)[0].frame_index, 2);
  EXPECT_EQ((*tiles)[0].tile_index, 5);
  EXPECT_EQ((*tiles)[0].rgb, rgb);
  auto bare = store->tiles("j1", 2, false);
  ASSERT_TRUE(bare);
  ASSERT_EQ(bare->size(), 1u);
  EXPECT_TRUE((*bare)[0].rgb.empty());
  EXPECT_EQ((*bare)[0].worker, "w");
}

TEST(JobStore, TilesListsOnlyDoneTilesOfTheFrameByIndex) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  ASSERT_TRUE(store->create_job({}, 2));
  ASSERT_TRUE(store->put_tiles(
      "j1", std::vector<StoredTile>{make_tile(0, 4, {4}, "w"), make_tile(0, 1, {1}, "w"),
                                    make_tile(0, 3, {3}, "w"), make_tile(1, 0, {0}, "w")}));
  ASSERT_TRUE(store->put_tiles("j2", std::vector<StoredTile>{make_tile(0, 2, {2}, "w")}));
  ASSERT_TRUE(store->add_tile_failure("j1", 0, 2));  // a failed, not finished, tile
  auto tiles = store->tiles("j1", 0, false);
  ASSERT_TRUE(tiles);
  std::vector<int> indexes;
  for (const StoredTile& t : *tiles) indexes.push_back(t.tile_index);
  EXPECT_EQ(indexes, (std::vector<int>{1, 3, 4}));
  // The failed tile can still be finished, once.
  auto put = store->put_tiles(
      "j1", std::vector<StoredTile>{make_tile(0, 2, {5}, "w2"), make_tile(0, 2, {6}, "w3")});
  ASSERT_TRUE(put);
  EXPECT_EQ(*put, (std::vector<bool>{true, false}));
  tiles = store->tiles("j1", 0, true);
  ASSERT_TRUE(tiles);
  ASSERT_EQ(tiles->size(), 4u);
  EXPECT_EQ((*tiles)[1].tile_index, 2);
  EXPECT_EQ((*tiles)[1].rgb, Bytes{5});
}

TEST(JobStore, DropTilePixelsKeepsRows) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  ASSERT_TRUE(store->put_tiles(
      "j1", std::vector<StoredTile>{make_tile(0, 0, {1, 2}, "w", "{\"rays\":9}"),
                                    make_tile(0, 1, {3, 4}, "w"), make_tile(1, 0, {5, 6}, "w")}));
  ASSERT_TRUE(store->drop_tile_pixels("j1", 0));
  auto dropped = store->tiles("j1", 0, true);
  ASSERT_TRUE(dropped);
  ASSERT_EQ(dropped->size(), 2u);
  EXPECT_TRUE((*dropped)[0].rgb.empty());
  EXPECT_TRUE((*dropped)[1].rgb.empty());
  EXPECT_EQ((*dropped)[0].stats_json, "{\"rays\":9}");
  auto kept = store->tiles("j1", 1, true);  // another frame keeps its pixels
  ASSERT_TRUE(kept);
  ASSERT_EQ(kept->size(), 1u);
  EXPECT_EQ((*kept)[0].rgb, (Bytes{5, 6}));
  // A tile with dropped pixels is still done: a late duplicate does not replace it.
  auto late = store->put_tiles("j1", std::vector<StoredTile>{make_tile(0, 0, {7, 7}, "late")});
  ASSERT_TRUE(late);
  EXPECT_EQ(*late, std::vector<bool>{false});
}

TEST(JobStore, AddTileFailureCountsAttempts) {
  const fs::path dir = fresh_dir();
  {
    auto store = open_store(dir);
    ASSERT_NE(store, nullptr);
    ASSERT_TRUE(store->create_job({}, 1));
    for (int expected = 1; expected <= 3; ++expected) {
      auto n = store->add_tile_failure("j1", 0, 7);
      ASSERT_TRUE(n) << n.error().message;
      EXPECT_EQ(*n, expected);
    }
    auto other = store->add_tile_failure("j1", 0, 8);  // counted per tile
    ASSERT_TRUE(other);
    EXPECT_EQ(*other, 1);
  }
  auto store = open_store(dir);  // counts survive a restart
  ASSERT_NE(store, nullptr);
  auto n = store->add_tile_failure("j1", 0, 7);
  ASSERT_TRUE(n);
  EXPECT_EQ(*n, 4);
  auto tiles = store->tiles("j1", 0, false);
  ASSERT_TRUE(tiles);
  EXPECT_TRUE(tiles->empty());  // failures alone are not results
}

TEST(JobStore, CacheBatchesComeBackInAppendOrder) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  ASSERT_TRUE(store->create_job({}, 2));
  ASSERT_TRUE(store->append_cache_batch("j1", bytes_of("first"), 1));
  ASSERT_TRUE(store->append_cache_batch("j2", bytes_of("other job"), 5));
  ASSERT_TRUE(store->append_cache_batch("j1", Bytes{0, 0, 0}, 2));
  ASSERT_TRUE(store->append_cache_batch("j1", bytes_of("third"), 3));
  auto batches = store->cache_batches("j1");
  ASSERT_TRUE(batches);
  ASSERT_EQ(batches->size(), 3u);
  EXPECT_EQ((*batches)[0], bytes_of("first"));
  EXPECT_EQ((*batches)[1], (Bytes{0, 0, 0}));
  EXPECT_EQ((*batches)[2], bytes_of("third"));
  auto other = store->cache_batches("j2");
  ASSERT_TRUE(other);
  ASSERT_EQ(other->size(), 1u);
  EXPECT_EQ((*other)[0], bytes_of("other job"));
}

TEST(JobStore, BlobPutHasReadAndDuplicate) {
  const fs::path dir = fresh_dir();
  auto store = open_store(dir);
  ASSERT_NE(store, nullptr);
  const std::string sha = "ab" + std::string(62, '3');
  EXPECT_EQ(store->blob_path(sha), dir / "blobs" / "ab" / sha);
  EXPECT_FALSE(store->has_blob(sha));
  const Bytes content = {'s', 'c', 'e', 'n', 'e', 0, 1, 2};
  auto put = store->put_blob(sha, content);
  ASSERT_TRUE(put) << put.error().message;
  EXPECT_TRUE(*put);
  EXPECT_TRUE(store->has_blob(sha));
  EXPECT_TRUE(fs::is_regular_file(dir / "blobs" / "ab" / sha));
  auto again = store->put_blob(sha, Bytes{9, 9});
  ASSERT_TRUE(again);
  EXPECT_FALSE(*again);
  auto read = store->read_blob(sha);
  ASSERT_TRUE(read);
  EXPECT_EQ(*read, content);  // the first copy stays
  // An empty blob and a larger one (several read chunks).
  auto empty = store->put_blob(fake_sha('0'), Bytes{});
  ASSERT_TRUE(empty);
  EXPECT_TRUE(*empty);
  auto empty_back = store->read_blob(fake_sha('0'));
  ASSERT_TRUE(empty_back);
  EXPECT_TRUE(empty_back->empty());
  Bytes big((3u << 20) + 17);
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = static_cast<std::uint8_t>(i * 7);
  ASSERT_TRUE(store->put_blob(fake_sha('b'), big));
  auto big_back = store->read_blob(fake_sha('b'));
  ASSERT_TRUE(big_back);
  EXPECT_EQ(*big_back, big);
  // No temporaries are left beside the shards.
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir / "blobs")) files += entry.is_regular_file();
  EXPECT_EQ(files, 0);
}

TEST(JobStore, BlobInvalidHashIsRejected) {
  const fs::path dir = fresh_dir();
  auto store = open_store(dir);
  ASSERT_NE(store, nullptr);
  for (const std::string& bad :
       {std::string(""), std::string(63, 'a'), std::string(65, 'a'), std::string(64, 'A'),
        std::string(62, 'a') + "g0", "../" + std::string(61, 'a'), std::string(62, 'a') + "/.",
        std::string(32, '\0') + std::string(32, 'a')}) {
    EXPECT_FALSE(store->has_blob(bad));
    EXPECT_TRUE(store->blob_path(bad).empty());
    auto put = store->put_blob(bad, Bytes{1});
    ASSERT_FALSE(put);
    EXPECT_EQ(put.error().code, ErrorCode::invalid_input);
    auto read = store->read_blob(bad);
    ASSERT_FALSE(read);
    EXPECT_EQ(read.error().code, ErrorCode::invalid_input);
    auto adopt = store->adopt_blob(bad, dir / "nothing");
    ASSERT_FALSE(adopt);
    EXPECT_EQ(adopt.error().code, ErrorCode::invalid_input);
  }
  // Nothing was written anywhere.
  EXPECT_TRUE(fs::is_empty(dir / "blobs"));
}

TEST(JobStore, ReadMissingBlobIsNotFound) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  auto read = store->read_blob(fake_sha('c'));
  ASSERT_FALSE(read);
  EXPECT_EQ(read.error().code, ErrorCode::not_found);
}

TEST(JobStore, AdoptBlobMovesFileIntoPlace) {
  const fs::path dir = fresh_dir();
  auto store = open_store(dir);
  ASSERT_NE(store, nullptr);
  const fs::path source = dir / "result.exr";
  rod::test::write_text(source, "exr bytes");
  auto adopted = store->adopt_blob(fake_sha('d'), source);
  ASSERT_TRUE(adopted) << adopted.error().message;
  EXPECT_TRUE(*adopted);
  EXPECT_FALSE(fs::exists(source));
  auto read = store->read_blob(fake_sha('d'));
  ASSERT_TRUE(read);
  EXPECT_EQ(*read, bytes_of("exr bytes"));
  // Adopting a blob that exists is a no-op that consumes the file.
  rod::test::write_text(source, "exr bytes");
  auto again = store->adopt_blob(fake_sha('d'), source);
  ASSERT_TRUE(again);
  EXPECT_FALSE(*again);
  EXPECT_FALSE(fs::exists(source));
  // A missing source is an error.
  auto missing = store->adopt_blob(fake_sha('e'), dir / "missing");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::io);
  EXPECT_FALSE(store->has_blob(fake_sha('e')));
}

TEST(JobStore, GarbageStoreFileIsInvalidInput) {
  const fs::path dir = fresh_dir();
  std::string garbage;
  for (int i = 0; i < 4096; ++i) garbage.push_back(static_cast<char>((i * 37 + 11) % 256));
  rod::test::write_text(dir / "rod.sqlite", garbage);
  auto store = JobStore::open(dir);
  ASSERT_FALSE(store);
  EXPECT_EQ(store.error().code, ErrorCode::invalid_input);
  EXPECT_NE(store.error().message.find("rod.sqlite"), std::string::npos) << store.error().message;
  // The file is left as it was.
  std::ifstream in(dir / "rod.sqlite", std::ios::binary);
  const std::string after((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(after, garbage);
}

TEST(JobStore, NewerSchemaVersionIsInvalidInput) {
  const fs::path dir = fresh_dir();
  {
    auto store = open_store(dir);
    ASSERT_NE(store, nullptr);
    ASSERT_TRUE(store->create_job({}, 1));
  }
  set_user_version(dir / "rod.sqlite", 99);
  auto store = JobStore::open(dir);
  ASSERT_FALSE(store);
  EXPECT_EQ(store.error().code, ErrorCode::invalid_input);
  EXPECT_NE(store.error().message.find("rod.sqlite"), std::string::npos) << store.error().message;
  EXPECT_NE(store.error().message.find("99"), std::string::npos) << store.error().message;
}

// Stores written by the version-1 schema (no frames.maps), the version-2 one (no
// frames.extra, .first_tiles) and the version-3 one (no frames.reach) open: the columns
// are added, their frames keep their plans.
void check_upgrade(const std::string& downgrade) {
  const fs::path dir = fresh_dir();
  StoredFrame f;
  f.index = 0;
  f.width = 2;
  f.height = 1;
  f.tiles = {PixelRect{0, 0, 2, 1}};
  {
    auto store = open_store(dir);
    ASSERT_NE(store, nullptr);
    ASSERT_TRUE(store->create_job({}, 1));
    ASSERT_TRUE(store->put_frame_plan("j1", f));
  }
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open((dir / "rod.sqlite").c_str(), &db), SQLITE_OK);
    EXPECT_EQ(sqlite3_exec(db, downgrade.c_str(), nullptr, nullptr, nullptr),
              SQLITE_OK)
        << sqlite3_errmsg(db);
    sqlite3_close(db);
  }
  auto store = JobStore::open(dir);
  ASSERT_TRUE(store) << store.error().message;
  auto frames = (*store)->frames("j1");
  ASSERT_TRUE(frames) << frames.error().message;
  ASSERT_EQ(frames->size(), 1u);
  EXPECT_EQ((*frames)[0].tiles, f.tiles);
  EXPECT_TRUE((*frames)[0].maps.empty());
  EXPECT_TRUE((*frames)[0].reach.empty());
  f.maps = {{"rpp.exr", fake_sha('c')}};
  f.reach = {5, 1};
  ASSERT_TRUE((*store)->put_frame_plan("j1", f));
  frames = (*store)->frames("j1");
  ASSERT_TRUE(frames);
  EXPECT_EQ((*frames)[0].reach, f.reach);
  ASSERT_EQ((*frames)[0].maps.size(), 1u);
  EXPECT_EQ((*frames)[0].maps[0].sha256, fake_sha('c'));
}

TEST(JobStore, VersionOneStoreIsUpgraded) {
  check_upgrade(
      "ALTER TABLE frames DROP COLUMN maps; ALTER TABLE frames DROP COLUMN extra; "
      "ALTER TABLE frames DROP COLUMN first_tiles; ALTER TABLE frames DROP COLUMN reach; "
      "PRAGMA user_version = 1");
}

TEST(JobStore, VersionTwoStoreIsUpgraded) {
  check_upgrade("ALTER TABLE frames DROP COLUMN extra; ALTER TABLE frames DROP COLUMN first_tiles; "
                "ALTER TABLE frames DROP COLUMN reach; PRAGMA user_version = 2");
}

TEST(JobStore, VersionThreeStoreIsUpgraded) {
  check_upgrade("ALTER TABLE frames DROP COLUMN reach; PRAGMA user_version = 3");
}

TEST(JobStore, OtherProgramsDatabaseIsInvalidInput) {
  const fs::path dir = fresh_dir();
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open((dir / "rod.sqlite").c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "CREATE TABLE invoices(id INTEGER)", nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  auto store = JobStore::open(dir);
  ASSERT_FALSE(store);
  EXPECT_EQ(store.error().code, ErrorCode::invalid_input);
  EXPECT_NE(store.error().message.find("rod.sqlite"), std::string::npos) << store.error().message;
}

TEST(JobStore, AStoreOpenElsewhereIsRefusedUntilItIsClosed) {
  const fs::path dir = fresh_dir();
  auto first = open_store(dir);
  ASSERT_NE(first, nullptr);
  ASSERT_TRUE(first->create_job(bytes_of("spec"), 1));
  auto second = JobStore::open(dir);
  ASSERT_FALSE(second);
  EXPECT_EQ(second.error().code, ErrorCode::invalid_input);
  EXPECT_NE(second.error().message.find(dir.string()), std::string::npos) << second.error().message;
  EXPECT_NE(second.error().message.find("(process " + std::to_string(::getpid()) + ")"), std::string::npos)
      << second.error().message;
  // The refused open changed nothing: the first still reads and writes.
  ASSERT_TRUE(first->create_job(bytes_of("spec 2"), 2));
  first.reset();
  auto third = open_store(dir);
  ASSERT_NE(third, nullptr);
  auto jobs = third->jobs(10);
  ASSERT_TRUE(jobs) << jobs.error().message;
  EXPECT_EQ(jobs->size(), 2u);
}

TEST(JobStore, UnwritableFolderIsIoError) {
  const fs::path dir = fresh_dir();
  rod::test::write_text(dir / "file", "not a folder");
  auto store = JobStore::open(dir / "file" / "store");
  ASSERT_FALSE(store);
  EXPECT_EQ(store.error().code, ErrorCode::io);
}

TEST(JobStore, ConcurrentPutTilesStoreEachTileOnce) {
  auto store = open_store(fresh_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->create_job({}, 1));
  constexpr int kThreads = 4, kTiles = 50;
  std::vector<int> fresh(kThreads, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kTiles; ++i) {
        const std::vector<StoredTile> one = {
            make_tile(0, i, Bytes{std::uint8_t(t)}, "w" + std::to_string(t))};
        const auto r = store->put_tiles("j1", one);
        if (r && (*r)[0]) ++fresh[t];
        (void)store->add_tile_failure("j1", 1, 0);
      }
    });
  }
  for (auto& th : threads) th.join();
  int total = 0;
  for (const int n : fresh) total += n;
  EXPECT_EQ(total, kTiles);
  auto tiles = store->tiles("j1", 0, true);
  ASSERT_TRUE(tiles);
  ASSERT_EQ(tiles->size(), std::size_t(kTiles));
  for (const StoredTile& t : *tiles) EXPECT_EQ(t.worker, "w" + std::to_string(t.rgb.at(0)));
  auto failures = store->add_tile_failure("j1", 1, 0);
  ASSERT_TRUE(failures);
  EXPECT_EQ(*failures, kThreads * kTiles + 1);
}

}  // namespace
}  // namespace rod::server
