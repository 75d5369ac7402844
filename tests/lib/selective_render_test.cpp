// Selective rendering: a pixel's k rays are the first k samples of its uniform sequence,
// a second pass continues it, tiles do not change pixels, and the guidance maps give the
// rays the importance asks for.
#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "rod/guidance/selective_render.h"
#include "scene_builder.h"

namespace rod {
namespace {

struct Room {
  test::SceneWriter w;
  std::unique_ptr<Scene> scene;
  View view;
};

Room room() {
  Room r;
  test::add_small_room(r.w, "task_red");
  auto scene = Scene::build(r.w.description);
  EXPECT_TRUE(scene) << scene.error().message;
  r.scene = std::move(*scene);
  View v;
  v.vp = {1, -2, 1};
  v.vd = {0, 1, 0};
  v.vh = 50;
  v.vv = 40;
  auto ready = setup_view(v);
  EXPECT_TRUE(ready);
  r.view = *ready;
  return r;
}

Image render(const Room& r, ImageSize size, const RenderSettings& s, RenderStats* out = nullptr) {
  RenderStats stats;
  auto image = render_image(*r.scene, r.view, size, s, stats);
  EXPECT_TRUE(image) << image.error().message;
  if (out) *out = stats;
  return *image;
}

/// A cheap ic render: one bounce, 64 divisions, 16 super-samples. With one thread the
/// records go in in one order, so record counts compare exactly.
RenderSettings small_ic(std::uint64_t seed, int threads) {
  RenderSettings s;
  s.seed = seed;
  s.threads = threads;
  s.method = Method::ic;
  s.ic.ambient_bounces = 1;
  s.ic.divisions = 64;
  s.ic.super_samples = 16;
  return s;
}

/// An empty cache over the room for these ic settings.
std::unique_ptr<IrradianceCache> new_cache(const Room& r, const IcSettings& ic) {
  return std::make_unique<IrradianceCache>(r.scene->bounds_min(), r.scene->bounds_max(),
                                           cache_settings_for(*r.scene, ic));
}

bool same_pixel(const Image& a, const Image& b, int i, int j) {
  const Rgb x = a.at(i, j), y = b.at(i, j);
  return std::memcmp(&x, &y, sizeof(Rgb)) == 0;
}

TEST(SelectiveRender, EachPixelsRaysAreTheStartOfItsUniformSequence) {
  const Room r = room();
  const ImageSize size{29, 17};
  RenderSettings base;
  base.seed = 5;
  base.threads = 2;
  base.spp = 2;
  const Image two = render(r, size, base);
  base.spp = 5;
  const Image five = render(r, size, base);
  std::vector<std::uint16_t> rays(std::size_t(size.x) * size.y);
  for (std::size_t p = 0; p < rays.size(); ++p) rays[p] = (p % 3 == 0) ? 5 : 2;
  RenderSettings sel = base;
  sel.rays_per_pixel = rays;
  RenderStats stats;
  const Image mixed = render(r, size, sel, &stats);
  for (int j = 0; j < size.y; ++j)
    for (int i = 0; i < size.x; ++i) {
      const std::size_t p = std::size_t(j) * size.x + i;
      ASSERT_TRUE(same_pixel(mixed, rays[p] == 5 ? five : two, i, j)) << i << "," << j;
    }
  std::int64_t total = 0;
  for (auto n : rays) total += n;
  EXPECT_EQ(stats.samples, total);
}

TEST(SelectiveRender, ASecondPassContinuesTheSequence) {
  const Room r = room();
  const ImageSize size{21, 13};
  RenderSettings s;
  s.seed = 3;
  s.threads = 2;
  s.spp = 5;
  const Image five = render(r, size, s);
  std::vector<std::uint16_t> first(std::size_t(size.x) * size.y, 2), second(first.size(), 3);
  RenderSettings a = s;
  a.rays_per_pixel = first;
  const Image pa = render(r, size, a);
  RenderSettings b = s;
  b.rays_per_pixel = second;
  b.first_sample = first;
  const Image pb = render(r, size, b);
  for (std::size_t k = 0; k < five.rgb.size(); ++k) {
    const float combined = (2 * pa.rgb[k] + 3 * pb.rgb[k]) / 5;
    ASSERT_NEAR(combined, five.rgb[k], 1e-5f * std::max(1.0f, five.rgb[k]));
  }
}

TEST(SelectiveRender, VarianceIsTheSampleVarianceOverTheCount) {
  const Room r = room();
  const ImageSize size{9, 7};
  RenderSettings s;
  s.seed = 8;
  s.threads = 1;
  s.spp = 4;
  ScalarMap variance(size.x, size.y);
  s.variance = &variance;
  render(r, size, s);
  // The same four samples, one image each.
  std::vector<Image> singles;
  for (std::uint16_t k = 0; k < 4; ++k) {
    RenderSettings one = s;
    one.variance = nullptr;
    one.spp = 1;
    std::vector<std::uint16_t> start(std::size_t(size.x) * size.y, k);
    one.first_sample = start;
    singles.push_back(render(r, size, one));
  }
  for (int j = 0; j < size.y; ++j)
    for (int i = 0; i < size.x; ++i) {
      double m = 0, m2 = 0;
      for (const Image& im : singles) {
        const double y = brightness(im.at(i, j));
        m += y;
        m2 += y * y;
      }
      m /= 4;
      const double expected = std::max(0.0, (m2 - 4 * m * m) / 3) / 4;
      ASSERT_NEAR(variance.at(i, j), expected, 1e-4 * std::max(1e-3, expected)) << i << "," << j;
    }
}

// A pixel's cost is the rays its samples traced, per sample: each pixel rendered on its
// own (a rect of one pixel) traces cost x rays of them by its stats. With ic the rays
// that made new records are left out of it, and they are all that is left of the stats'.
TEST(SelectiveRender, CostIsTheRaysAPixelsSamplesTracedPerSample) {
  const Room r = room();
  const ImageSize size{9, 7};
  std::vector<std::uint16_t> rays(std::size_t(size.x) * size.y);
  for (std::size_t p = 0; p < rays.size(); ++p) rays[p] = std::uint16_t(p % 4);  // 0 to 3, some none
  RenderSettings s;
  s.seed = 4;
  s.threads = 1;
  s.rays_per_pixel = rays;
  ScalarMap cost(size.x, size.y, -1.0f);
  s.cost = &cost;
  render(r, size, s);
  RenderSettings alone = s;
  alone.cost = nullptr;
  for (int j = 0; j < size.y; ++j)
    for (int i = 0; i < size.x; ++i) {
      const std::size_t p = std::size_t(j) * size.x + i;
      Image image(size.x, size.y);
      RenderStats stats;
      render_rect(*r.scene, r.view, size, alone, PixelRect{i, j, i + 1, j + 1}, image, stats);
      // The cost is a float: the product is the count to float precision.
      ASSERT_NEAR(double(cost.at(i, j)) * rays[p], double(stats.rays.total()), 1e-6 * double(stats.rays.total()))
          << i << "," << j;
      if (rays[p] > 0) {
        ASSERT_GE(cost.at(i, j), 1.0f) << "a sample traces its camera ray at least";
      }
    }
  // The same costs from four threads: each pixel's are its own thread's counters.
  ScalarMap threaded(size.x, size.y, -1.0f);
  RenderSettings four = s;
  four.threads = 4;
  four.cost = &threaded;
  render(r, size, four);
  EXPECT_EQ(threaded.values, cost.values);

  // ic with two bounces (records made inside records, counted once): what the records
  // kept took is left out, the rest is the pixels'; every pixel with rays costs at least
  // its camera rays.
  RenderSettings ic = small_ic(4, 1);
  ic.ic.ambient_bounces = 2;
  ic.rays_per_pixel = rays;
  auto cache = new_cache(r, ic.ic);
  ic.cache = cache.get();
  ic.cost = &cost;
  RenderStats stats;
  render(r, size, ic, &stats);
  ASSERT_GT(stats.ic.records_made, 0);
  ASSERT_GT(stats.ic.record_rays, 0);
  double traced = 0;
  for (std::size_t p = 0; p < rays.size(); ++p) {
    traced += double(cost.values[p]) * rays[p];
    if (rays[p] > 0) {
      ASSERT_GE(cost.values[p], 1.0f) << p;
    }
  }
  EXPECT_NEAR(traced + double(stats.ic.record_rays), double(stats.rays.total()), 1e-6 * double(stats.rays.total()));
  EXPECT_LT(traced, 0.5 * double(stats.rays.total())) << "a cold cache's records are most of its rays";
  // -aa 0 keeps no record: every value is computed afresh, for every ray, and so is part
  // of the pixel's cost.
  RenderSettings fresh = ic;
  fresh.ic.accuracy = 0;
  auto fresh_cache = new_cache(r, fresh.ic);
  fresh.cache = fresh_cache.get();
  stats = RenderStats{};
  render(r, size, fresh, &stats);
  ASSERT_GT(stats.ic.records_made, 0);
  EXPECT_EQ(stats.ic.record_rays, 0);
  traced = 0;
  for (std::size_t p = 0; p < rays.size(); ++p) traced += double(cost.values[p]) * rays[p];
  EXPECT_NEAR(traced, double(stats.rays.total()), 1e-6 * double(stats.rays.total()));
}

TEST(SelectiveRender, TilesOfEqualCostChangeNoPixel) {
  const Room r = room();
  const ImageSize size{40, 30};
  RenderSettings s;
  s.seed = 1;
  s.threads = 2;
  s.spp = 3;
  const Image grid = render(r, size, s);
  ScalarMap cost(size.x, size.y, 3.0f);
  for (auto scheme : {TileScheme::strips, TileScheme::kd}) {
    auto tiles = split_tiles(cost, 7, scheme);
    ASSERT_TRUE(tiles);
    RenderSettings t = s;
    t.tiles = *tiles;
    RenderStats stats;
    const Image tiled = render(r, size, t, &stats);
    EXPECT_EQ(0, std::memcmp(grid.rgb.data(), tiled.rgb.data(), grid.rgb.size() * sizeof(float)));
    EXPECT_EQ(stats.tile_seconds.size(), tiles->size());
  }
}

TEST(SelectiveRender, TaskImportanceGivesTheTaskObjectTheMostRays) {
  Room r = room();
  const ImageSize size{48, 36};
  RenderSettings s;
  s.seed = 2;
  s.threads = 2;
  GuidanceSettings g;
  g.importance.mode = ImportanceMode::task;
  g.task_patterns = {"task_*"};
  g.task.fovea_deg = 0;  // the object's own pixels only at full weight
  g.min_rays = 1;
  g.max_rays = 5;
  g.tiles = 8;
  auto maps = plan_guidance(*r.scene, r.w.description, r.view, size, s, g);
  ASSERT_TRUE(maps) << maps.error().message;
  ASSERT_GT(maps->task_pixels, 20);
  int on_task = 0;
  for (std::size_t p = 0; p < maps->rays.counts.size(); ++p) {
    const std::int32_t o = maps->estimate.object[p];
    if (o >= 0 && r.w.description.objects[std::size_t(o)].name == "ball") {
      ASSERT_EQ(maps->rays.counts[p], 5);
      ++on_task;
    }
    ASSERT_GE(maps->rays.counts[p], 1);
  }
  EXPECT_EQ(on_task, maps->task_pixels);
  EXPECT_LT(maps->rays.total(), std::int64_t(5) * size.x * size.y);
  EXPECT_EQ(int(maps->tiles.size()), 8);
  SelectiveStats stats;
  auto image = render_selective(*r.scene, r.view, size, s, *maps, g, stats);
  ASSERT_TRUE(image);
  EXPECT_EQ(stats.render.samples, maps->rays.total());
  // Bad settings are refused before any work.
  g.task_patterns.clear();
  EXPECT_FALSE(plan_guidance(*r.scene, r.w.description, r.view, size, s, g));
  g.importance.mode = ImportanceMode::combined;
  g.min_rays = 6;
  EXPECT_FALSE(plan_guidance(*r.scene, r.w.description, r.view, size, s, g));
}

TEST(SelectiveRender, AdaptiveMeetsItsBudget) {
  Room r = room();
  const ImageSize size{32, 24};
  RenderSettings s;
  s.seed = 4;
  s.threads = 2;
  GuidanceSettings g;
  g.importance.mode = ImportanceMode::adaptive;
  g.adaptive_budget = 4;
  auto maps = plan_guidance(*r.scene, r.w.description, r.view, size, s, g);
  ASSERT_TRUE(maps) << maps.error().message;
  SelectiveStats stats;
  auto image = render_selective(*r.scene, r.view, size, s, *maps, g, stats);
  ASSERT_TRUE(image);
  EXPECT_NEAR(double(stats.render.samples), 4.0 * size.x * size.y, 1.0);
  EXPECT_EQ(stats.render.samples, maps->rays.total() + maps->extra.total());
}

// Adaptive makes its saliency from its first pass, not from the rapid estimate: before the
// first pass the estimate is not shaded (black: no direct-light rays spent on it), the
// saliency is empty and the importance is the task map's; after it (plan_adaptive_pass
// on a made-up first pass: noisy grey with one bright square) the saliency peaks on the square,
// the importance is task and saliency combined, the reach follows it and, with no
// --budget-rpp, the budget is its rays.
TEST(SelectiveRender, AdaptiveTakesItsSaliencyFromItsFirstPass) {
  Room r = room();
  const ImageSize size{256, 192};  // the saliency's nine levels need an estimate of 128 x 96
  RenderSettings s;
  s.threads = 1;
  GuidanceSettings g;
  g.importance.mode = ImportanceMode::adaptive;
  g.task_patterns = {"task_*"};
  auto maps = plan_guidance(*r.scene, r.w.description, r.view, size, s, g);
  ASSERT_TRUE(maps) << maps.error().message;
  EXPECT_TRUE(maps->saliency.empty());
  ASSERT_FALSE(maps->task.empty());
  for (float v : maps->estimate.image.rgb) ASSERT_EQ(v, 0.0f) << "the estimate was shaded";
  EXPECT_EQ(maps->estimate.rays.shadow, 0);
  const ScalarMap task_only = importance_map(size.x, size.y, {}, maps->task, {ImportanceMode::task});
  EXPECT_EQ(maps->importance.values, task_only.values);
  EXPECT_EQ(maps->reach.counts, rays_per_pixel(task_only, g.min_rays, g.max_rays).counts);
  EXPECT_EQ(maps->budget, 0);

  Image first(size.x, size.y);
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> noise(-0.05f, 0.05f);
  for (int j = 0; j < size.y; ++j)
    for (int i = 0; i < size.x; ++i)
      first.set(i, j, Rgb((i >= 176 && i < 208 && j >= 120 && j < 152 ? 5.0f : 0.2f) + noise(rng)));
  ASSERT_TRUE(plan_adaptive_pass(*maps, first, ScalarMap(size.x, size.y, 0.01f), ScalarMap{}, g));
  ASSERT_EQ(maps->saliency.width, size.x);
  std::size_t peak = 0;
  for (std::size_t p = 0; p < maps->saliency.values.size(); ++p)
    if (maps->saliency.values[p] > maps->saliency.values[peak]) peak = p;
  const int px = int(peak % std::size_t(size.x)), py = int(peak / std::size_t(size.x));
  EXPECT_TRUE(px >= 160 && px < 224 && py >= 104 && py < 168) << "saliency peaks at " << px << "," << py;
  ImportanceSettings both;
  both.mode = ImportanceMode::combined;
  const ScalarMap combined = importance_map(size.x, size.y, maps->saliency, maps->task, both);
  EXPECT_EQ(maps->importance.values, combined.values);
  EXPECT_EQ(maps->reach.counts, rays_per_pixel(combined, g.min_rays, g.max_rays).counts);
  EXPECT_EQ(maps->budget, maps->reach.total());
  EXPECT_LE(std::abs(double(maps->rays.total() + maps->extra.total()) - double(maps->budget)), 1.0);
}

// With ic, the records both passes made are counted from the first pass's start (a
// second pass once reset the count to its own records).
TEST(SelectiveRender, AdaptiveCountsTheRecordsOfBothPasses) {
  Room r = room();
  const ImageSize size{24, 16};
  RenderSettings s = small_ic(5, 2);
  IrradianceCache cache(r.scene->bounds_min(), r.scene->bounds_max(), cache_settings_for(*r.scene, s.ic));
  s.cache = &cache;
  GuidanceSettings g;
  g.importance.mode = ImportanceMode::adaptive;
  g.adaptive_budget = 4;
  auto maps = plan_guidance(*r.scene, r.w.description, r.view, size, s, g);
  ASSERT_TRUE(maps) << maps.error().message;
  const std::int64_t before = std::int64_t(cache.size());  // the estimate adds none (-ab 0)
  SelectiveStats stats;
  ASSERT_TRUE(render_selective(*r.scene, r.view, size, s, *maps, g, stats));
  ASSERT_GT(maps->extra.total(), 0);
  EXPECT_EQ(stats.render.records_before, before);
  EXPECT_EQ(stats.render.records_after, std::int64_t(cache.size()));
  EXPECT_EQ(stats.render.records_after - stats.render.records_before, stats.render.ic.records_made);
}

// RenderSettings::reach_rays: a pixel with all of reach_rays' rays looks up as without
// it, bit for bit; pixels with fewer accept records farther and so make fewer of them,
// the more so for ward records (the square root of the ray ratio, not its fourth root),
// up to a scale of 2.
TEST(SelectiveRender, PixelsWithFewerRaysThanReachRaysReuseRecordsFarther) {
  Room r = room();
  const ImageSize size{32, 24};
  const std::size_t pixels = std::size_t(size.x) * size.y;
  struct Run {
    Image image;
    std::int64_t records;
  };
  // reach_count >= 0: RenderSettings::reach_counts, that count in every pixel.
  auto run = [&](RecordModel model, std::uint16_t rays, int reach_rays, int reach_count = -1) {
    RenderSettings s = small_ic(3, 1);
    s.ic.records = model;
    IrradianceCache cache(r.scene->bounds_min(), r.scene->bounds_max(), cache_settings_for(*r.scene, s.ic));
    s.cache = &cache;
    const std::vector<std::uint16_t> counts(pixels, rays),
        reach(reach_count >= 0 ? pixels : 0, std::uint16_t(std::max(0, reach_count)));
    s.rays_per_pixel = counts;
    s.reach_rays = reach_rays;
    s.reach_counts = reach;
    RenderStats stats;
    Image image = render(r, size, s, &stats);
    return Run{std::move(image), stats.ic.records_made};
  };
  const Run full = run(RecordModel::hessian, 4, 0), full_reach = run(RecordModel::hessian, 4, 4);
  EXPECT_EQ(full.records, full_reach.records);
  EXPECT_EQ(std::memcmp(full.image.rgb.data(), full_reach.image.rgb.data(), full.image.rgb.size() * sizeof(float)), 0);
  // 4 rays to 1: a reach 4^(1/4) = 1.41 times farther with hessian records, 2 with ward.
  const Run hessian_plain = run(RecordModel::hessian, 1, 0), hessian = run(RecordModel::hessian, 1, 4);
  const Run ward_plain = run(RecordModel::ward, 1, 0), ward = run(RecordModel::ward, 1, 4);
  ASSERT_GT(hessian_plain.records, 20);
  EXPECT_LT(hessian.records, hessian_plain.records);
  EXPECT_LT(ward.records, ward_plain.records);
  // The ward scale saves a larger share of the records than the hessian one.
  EXPECT_LT(double(ward.records) / ward_plain.records, double(hessian.records) / hessian_plain.records);
  // The scale stops at 2: 256 rays to 1 (a hessian scale of 4) makes what 16 to 1 (2) makes.
  EXPECT_EQ(run(RecordModel::hessian, 1, 256).records, run(RecordModel::hessian, 1, 16).records);
  EXPECT_LT(run(RecordModel::hessian, 1, 16).records, hessian.records);
  // Reach counts, when given, stand for the rays (adaptive's importance map): 1 ray that
  // counts as 4 looks up with -aa, bit for bit; 4 rays that count as 1 reach as 1 ray does.
  const Run counted_full = run(RecordModel::hessian, 1, 4, 4);
  EXPECT_EQ(counted_full.records, hessian_plain.records);
  EXPECT_EQ(std::memcmp(counted_full.image.rgb.data(), hessian_plain.image.rgb.data(),
                        hessian_plain.image.rgb.size() * sizeof(float)), 0);
  EXPECT_LT(run(RecordModel::hessian, 4, 4, 1).records, full.records);
  // A count of 0 (importance 0 with --min-rpp 0) reaches as 1 does, the farthest.
  EXPECT_EQ(run(RecordModel::hessian, 1, 4, 0).records, hessian.records);
}

// Adaptive takes --selective-aa fallback too, in both passes: its pixels, given fewer
// than max_rays rays so far, reach farther where no record serves, and so make fewer
// records than with off; the second pass's lookups reach farther as well (more far hits
// than its first pass alone, which is rendered here as render_selective renders it).
TEST(SelectiveRender, AdaptiveWithFallbackMakesFewerRecordsInBothPasses) {
  Room r = room();
  const ImageSize size{32, 24};
  RenderSettings s = small_ic(5, 1);
  GuidanceSettings g;
  g.importance.mode = ImportanceMode::adaptive;
  g.adaptive_budget = 3;
  struct Run {
    IcCounters both, first;
  };
  auto run = [&](SelectiveAccuracy aa) {
    g.selective_aa = aa;
    Run out;
    auto cache = new_cache(r, s.ic);
    RenderSettings both = s;
    both.cache = cache.get();
    auto maps = plan_guidance(*r.scene, r.w.description, r.view, size, both, g);
    if (!maps) {
      ADD_FAILURE() << maps.error().message;
      return out;
    }
    SelectiveStats stats;
    EXPECT_TRUE(render_selective(*r.scene, r.view, size, both, *maps, g, stats));
    EXPECT_GT(maps->extra.total(), 0);
    out.both = stats.render.ic;
    auto first_cache = new_cache(r, s.ic);
    RenderSettings first = s;
    first.cache = first_cache.get();
    first.rays_per_pixel = maps->rays.counts;
    first.tiles = maps->tiles;
    set_selective_reach(first, g);
    first.reach_counts = maps->reach.counts;
    RenderStats first_stats;
    render(r, size, first, &first_stats);
    out.first = first_stats.ic;
    return out;
  };
  const Run off = run(SelectiveAccuracy::off), fallback = run(SelectiveAccuracy::fallback);
  ASSERT_GT(off.both.records_made, 20);
  EXPECT_GT(fallback.first.far_hits, 0);
  EXPECT_GT(fallback.both.far_hits, fallback.first.far_hits);
  EXPECT_LT(fallback.both.records_made, off.both.records_made);
}

// RenderSettings::reach_on_miss (--selective-aa fallback): the farther reach only where
// no record serves at -aa. Whether a lookup makes a record is then what it is with the
// reach always on (a record within -aa's reach is within the farther one), so from empty
// caches both make the same records, fewer than -aa alone; and a pixel that a record
// serves at -aa keeps -aa's value: over a cache that serves every lookup at -aa, fallback
// renders what -aa alone renders, bit for bit, and the reach always on does not.
TEST(SelectiveRender, FallbackReachServesOnlyLookupsThatFindNoRecordAtAa) {
  Room r = room();
  const ImageSize size{32, 24};
  // One ray a pixel: its camera ray is drawn before any record's rays, so a second render
  // with the same seed looks up at the same points.
  const std::vector<std::uint16_t> counts(std::size_t(size.x) * size.y, 1);
  struct Run {
    Image image;
    std::int64_t records, far_hits;
  };
  const RenderSettings base = small_ic(3, 1);
  auto run = [&](IrradianceCache& cache, int reach_rays, bool on_miss) {
    RenderSettings s = base;
    s.cache = &cache;
    s.rays_per_pixel = counts;
    s.reach_rays = reach_rays;  // 4 rays to 1: 4^(1/4) = 1.41 times farther
    s.reach_on_miss = on_miss;
    RenderStats stats;
    Image image = render(r, size, s, &stats);
    return Run{std::move(image), stats.ic.records_made, stats.ic.far_hits};
  };
  auto same = [](const Image& a, const Image& b) {
    return std::memcmp(a.rgb.data(), b.rgb.data(), a.rgb.size() * sizeof(float)) == 0;
  };
  auto plain_cache = new_cache(r, base.ic), on_cache = new_cache(r, base.ic),
       fallback_cache = new_cache(r, base.ic);
  const Run plain = run(*plain_cache, 0, false), on = run(*on_cache, 4, false),
            fallback = run(*fallback_cache, 4, true);
  ASSERT_GT(plain.records, 20);
  EXPECT_LT(fallback.records, plain.records);
  EXPECT_EQ(fallback.records, on.records);
  EXPECT_GT(fallback.far_hits, 0);
  // plain_cache now has a record at every point looked up: -aa serves them all.
  const Run plain_again = run(*plain_cache, 0, false);
  ASSERT_EQ(plain_again.records, 0);
  const Run fallback_again = run(*plain_cache, 4, true), on_again = run(*plain_cache, 4, false);
  EXPECT_EQ(fallback_again.records, 0);
  EXPECT_EQ(fallback_again.far_hits, 0);
  EXPECT_TRUE(same(fallback_again.image, plain_again.image));
  EXPECT_FALSE(same(on_again.image, plain_again.image));
}

}  // namespace
}  // namespace rod
