#include "scheduler/frame_assembly.h"

#include <cstring>

#include <gtest/gtest.h>

namespace rod::server {
namespace {

/// A stored tile of `frame` of `floats` floats a pixel: RGB of 10 * y + x for the pixel at
/// (x, y), interleaved, then planes k = 1, 2, ... of 100 * k + 10 * y + x.
StoredTile stored(const StoredFrame& frame, int tile, int floats) {
  const PixelRect& r = frame.tiles[std::size_t(tile)];
  StoredTile t;
  t.tile_index = tile;
  t.rgb.resize(std::size_t(r.area()) * std::size_t(floats) * sizeof(float));
  auto put = [&](std::size_t index, float v) { std::memcpy(t.rgb.data() + index * sizeof(float), &v, sizeof(float)); };
  const std::size_t area = std::size_t(r.area());
  std::size_t p = 0;
  for (int y = r.y0; y < r.y1; ++y)
    for (int x = r.x0; x < r.x1; ++x, ++p) {
      const float base = float(10 * y + x);
      for (int c = 0; c < 3; ++c) put(3 * p + std::size_t(c), base);
      for (int k = 3; k < floats; ++k) put(area * std::size_t(k) + p, 100.0f * float(k - 2) + base);
    }
  return t;
}

StoredFrame adaptive_frame() {
  StoredFrame f;
  f.width = 4;
  f.height = 2;
  f.tiles = {{0, 0, 2, 2}, {2, 0, 4, 2}};
  f.first_tiles = 2;
  return f;
}

// An adaptive first-pass tile holds RGB, then a plane of variance, then one of cost; each
// lands where its pixel is.
TEST(FrameAssembly, FirstPassTilesCarryVarianceThenCost) {
  const StoredFrame f = adaptive_frame();
  EXPECT_EQ(stored_tile_bytes(f, 0), std::size_t(4 * 5 * sizeof(float)));
  Image image(f.width, f.height);
  ScalarMap variance(f.width, f.height), cost(f.width, f.height);
  ASSERT_TRUE(paste_tiles("j", f, {stored(f, 0, 5), stored(f, 1, 5)}, image, nullptr, &variance, &cost));
  for (int y = 0; y < f.height; ++y)
    for (int x = 0; x < f.width; ++x) {
      EXPECT_EQ(image.at(x, y).g, float(10 * y + x));
      EXPECT_EQ(variance.at(x, y), 100.0f + float(10 * y + x)) << x << "," << y;
      EXPECT_EQ(cost.at(x, y), 200.0f + float(10 * y + x)) << x << "," << y;
    }
}

// A store of farm protocol 5 holds first-pass tiles without cost: their variance is read
// as before, and the cost map is emptied (every ray costs the same), not left half-read.
TEST(FrameAssembly, FirstPassTilesStoredWithoutCostEmptyTheCostMap) {
  const StoredFrame f = adaptive_frame();
  Image image(f.width, f.height);
  ScalarMap variance(f.width, f.height), cost(f.width, f.height);
  ASSERT_TRUE(paste_tiles("j", f, {stored(f, 0, 5), stored(f, 1, 4)}, image, nullptr, &variance, &cost));
  EXPECT_TRUE(cost.empty());
  for (int y = 0; y < f.height; ++y)
    for (int x = 0; x < f.width; ++x) EXPECT_EQ(variance.at(x, y), 100.0f + float(10 * y + x)) << x << "," << y;
  // In the other order too: a tile with its cost after one without leaves the map empty.
  cost = ScalarMap(f.width, f.height);
  ASSERT_TRUE(paste_tiles("j", f, {stored(f, 0, 4), stored(f, 1, 5)}, image, nullptr, &variance, &cost));
  EXPECT_TRUE(cost.empty());
  // Any other size is an internal error naming the tile.
  auto bad = paste_tiles("j", f, {stored(f, 0, 5), stored(f, 1, 6)}, image, nullptr, &variance, &cost);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("tile 1"), std::string::npos) << bad.error().message;
}

}  // namespace
}  // namespace rod::server
