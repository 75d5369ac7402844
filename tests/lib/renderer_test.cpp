// The renderer: the same image bit for bit for any thread count and any tiling.
#include <gtest/gtest.h>

#include <cstring>

#include "rod/render/renderer.h"
#include "scene_builder.h"

namespace rod {
namespace {

std::unique_ptr<Scene> small_room() {
  test::SceneWriter w;
  test::add_small_room(w);
  auto scene = Scene::build(w.description);
  EXPECT_TRUE(scene) << scene.error().message;
  return std::move(*scene);
}

View room_view() {
  View v;
  v.vp = {1, -2, 1};
  v.vd = {0, 1, 0};
  v.vh = 50;
  v.vv = 40;
  auto ready = setup_view(v);
  EXPECT_TRUE(ready);
  return *ready;
}

TEST(Renderer, SameImageForAnyThreadCountAndTiling) {
  const auto scene = small_room();
  const View view = room_view();
  const ImageSize size{37, 23};
  RenderSettings a;
  a.spp = 3;
  a.seed = 11;
  a.threads = 1;
  a.tile_size = 16;
  RenderStats sa, sb, sc;
  auto one = render_image(*scene, view, size, a, sa);
  ASSERT_TRUE(one);
  RenderSettings b = a;
  b.threads = 2;
  b.tile_size = 5;
  auto two = render_image(*scene, view, size, b, sb);
  ASSERT_TRUE(two);
  EXPECT_EQ(0, std::memcmp(one->rgb.data(), two->rgb.data(), one->rgb.size() * sizeof(float)));
  // Rendering the image as four rectangles of odd sizes gives the same pixels again.
  Image pieces(size.x, size.y);
  for (const PixelRect r : {PixelRect{0, 0, 20, 9}, PixelRect{20, 0, 37, 9}, PixelRect{0, 9, 7, 23},
                            PixelRect{7, 9, 37, 23}})
    render_rect(*scene, view, size, b, r, pieces, sc);
  EXPECT_EQ(0, std::memcmp(one->rgb.data(), pieces.rgb.data(), one->rgb.size() * sizeof(float)));
  EXPECT_EQ(sa.rays.camera, sb.rays.camera);
  EXPECT_EQ(sa.samples, std::int64_t(size.x) * size.y * 3);
  // A different seed gives a different image (the seed is really used).
  RenderSettings c = a;
  c.seed = 12;
  RenderStats sd;
  auto other = render_image(*scene, view, size, c, sd);
  ASSERT_TRUE(other);
  EXPECT_NE(0, std::memcmp(one->rgb.data(), other->rgb.data(), one->rgb.size() * sizeof(float)));
}

TEST(Renderer, RejectsBadSettings) {
  const auto scene = small_room();
  RenderSettings s;
  RenderStats st;
  s.spp = 0;
  auto r = render_image(*scene, room_view(), {4, 4}, s, st);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "--spp: 0 not in [1, 65536]");
}

// Filter importance sampling: the weights average to one for every filter, so a flat
// field stays flat, and offsets stay within the filter's radius.
TEST(Renderer, FilterSamplesAreNormalised) {
  for (const PixelFilter f : {PixelFilter::box, PixelFilter::gaussian, PixelFilter::mitchell}) {
    const FilterSampler fs(f);
    double sum = 0;
    const int n = 100000;
    for (int k = 0; k < n; ++k) {
      float w = 0;
      const float x = fs.sample((k + 0.5f) / n, w);
      EXPECT_LE(std::fabs(x), fs.radius() + 1e-6f);
      sum += w;
    }
    EXPECT_NEAR(sum / n, 1.0, 2e-3) << to_string(f);
  }
}

}  // namespace
}  // namespace rod
