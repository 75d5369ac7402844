// Rays traced as a packet (Scene::intersect_packet, rtcIntersect16 with the quadrics'
// callbacks taking 16 lanes) against the same rays traced one by one (rtcIntersect1),
// and the rapid estimate's objects, traced in packets, against a ray per pixel.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "rod/guidance/rapid_estimate.h"
#include "rod/render/path_integrator.h"
#include "rod/render/renderer.h"
#include "scene_builder.h"

namespace rod {
namespace {

/// A box room holding one of each quadric and a polygon, with a mirror on one wall.
std::unique_ptr<Scene> mixed_scene(test::SceneWriter& w) {
  const int grey = w.add(-1, "plastic", "grey", {0.5, 0.5, 0.5, 0, 0});
  const int mirror = w.add(-1, "mirror", "silver", {0.9, 0.9, 0.9});
  const int lamp = w.add(-1, "light", "lamp", {5, 5, 5});
  w.add(lamp, "polygon", "panel", {-1, -1, 3.99, -1, 1, 3.99, 1, 1, 3.99, 1, -1, 3.99});
  w.add(grey, "polygon", "floor", {-5, -5, 0, 5, -5, 0, 5, 5, 0, -5, 5, 0});
  w.add(grey, "polygon", "ceiling", {-5, -5, 4, -5, 5, 4, 5, 5, 4, 5, -5, 4});
  w.add(grey, "polygon", "back", {-5, 5, 0, 5, 5, 0, 5, 5, 4, -5, 5, 4});
  w.add(mirror, "polygon", "left", {-5, -5, 0, -5, 5, 0, -5, 5, 4, -5, -5, 4});
  w.add(grey, "sphere", "ball", {-2, 2, 1, 0.8});
  w.add(grey, "bubble", "bubble", {2, 3, 3, 0.5});
  w.add(grey, "cylinder", "column", {1, 1, 0, 1, 1, 3, 0.4});
  w.add(grey, "tube", "pipe", {-1, 3, 2, 1, 3, 2, 0.3});
  w.add(grey, "cone", "cone", {3, 0, 0, 3, 0, 2, 0.8, 0.1});
  w.add(grey, "cup", "cup", {-3, 0, 0, -3, 0, 1.5, 0.2, 0.7});
  w.add(grey, "ring", "disc", {0, -2, 2, 0, 1, 0, 0.2, 0.9});
  auto scene = Scene::build(w.description);
  EXPECT_TRUE(scene) << scene.error().message;
  return scene ? std::move(*scene) : nullptr;
}

/// A wide view of the room from a corner, the mirror wall in it (not through the far
/// corner, where two walls tie).
Expected<View> room_view() {
  View v;
  v.vp = {4, -4, 2};
  v.vd = {-1, 1.1, 0.05};
  v.vh = v.vv = 80;
  return setup_view(v);
}

TEST(PacketIntersect, PacketsFindWhatSingleRaysFind) {
  test::SceneWriter w;
  auto scene = mixed_scene(w);
  ASSERT_TRUE(scene);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1, 1);
  int hits_checked = 0, quadric_hits = 0;
  for (int round = 0; round < 400; ++round) {
    // Packets of every size up to 16, rays from one point (coherent, as primary rays
    // are) or from anywhere in the room (incoherent).
    const std::size_t n = std::size_t(round % 16) + 1;
    const Vec3f eye{u(rng) * 4, u(rng) * 4, 2 + u(rng) * 1.5f};
    std::vector<Ray> rays(n);
    for (std::size_t k = 0; k < n; ++k) {
      const Vec3f org = round % 2 ? eye : Vec3f{u(rng) * 4, u(rng) * 4, 2 + u(rng) * 1.5f};
      rays[k] = Ray{org, normalize(Vec3f{u(rng), u(rng), u(rng)}), 0.0f, k % 5 == 4 ? 2.0f : 1e30f};
    }
    std::vector<SurfaceHit> hits(n);
    std::unique_ptr<bool[]> found(new bool[n]);
    scene->intersect_packet(rays, hits, std::span<bool>(found.get(), n));
    for (std::size_t k = 0; k < n; ++k) {
      SurfaceHit single;
      const bool hit = scene->intersect(rays[k], single);
      ASSERT_EQ(found[k], hit) << "round " << round << " ray " << k;
      if (!hit) continue;
      ++hits_checked;
      EXPECT_EQ(hits[k].object, single.object) << "round " << round << " ray " << k;
      EXPECT_NEAR(hits[k].t, single.t, 1e-5f * std::max(1.0f, single.t));
      EXPECT_NEAR(hits[k].normal.x, single.normal.x, 1e-5f);
      EXPECT_NEAR(hits[k].normal.y, single.normal.y, 1e-5f);
      EXPECT_NEAR(hits[k].normal.z, single.normal.z, 1e-5f);
      const std::string& type = w.description.objects[single.object].type;
      quadric_hits += type != "polygon";
    }
  }
  EXPECT_GT(hits_checked, 2500);  // most of the 3,400 rays hit something: the room is closed
  EXPECT_GT(quadric_hits, 100);   // and the quadrics' 16-lane callbacks were exercised
}

/// The room and its view, for the estimate's tests.
class PacketEstimate : public ::testing::Test {
 protected:
  void SetUp() override {
    scene = mixed_scene(w);
    ASSERT_TRUE(scene);
    auto ready = room_view();
    ASSERT_TRUE(ready);
    view = *ready;
  }
  test::SceneWriter w;
  std::unique_ptr<Scene> scene;
  View view;
};

TEST_F(PacketEstimate, ObjectsAreThoseOfARayPerPixel) {
  const ImageSize size{73, 61};  // not a multiple of a packet
  EstimateSettings settings;
  settings.scale = 1;  // every pixel's own ray, traced in packets
  settings.shade = false;
  auto estimate = rapid_estimate(*scene, view, size, settings);
  ASSERT_TRUE(estimate);
  int through_mirror = 0;
  for (int j = 0; j < size.y; ++j)
    for (int i = 0; i < size.x; ++i) {
      const std::size_t p = std::size_t(j) * std::size_t(size.x) + std::size_t(i);
      // One ray at a time, the mirror followed by hand.
      const auto primary = pixel_ray(view, size, i, j, 0.5, 0.5);
      ASSERT_TRUE(primary);
      Ray r{Vec3f(primary->org), Vec3f(primary->dir), 0.0f, 1e30f};
      SurfaceHit hit;
      std::int32_t object = -1, seen = -1;
      for (int bounce = 0; bounce <= kSeenBounces && scene->intersect(r, hit); ++bounce) {
        if (bounce == 0) object = std::int32_t(hit.object);
        if (scene->materials()[hit.material].kind != MaterialKind::mirror) {
          seen = std::int32_t(hit.object);
          break;
        }
        r = spawn_ray(*scene, hit.position, hit.normal, r.dir - hit.normal * (2 * dot(r.dir, hit.normal)));
      }
      EXPECT_EQ(estimate->object[p], object) << "pixel " << i << ", " << j;
      EXPECT_EQ(estimate->seen[p], seen) << "pixel " << i << ", " << j;
      through_mirror += object != seen;
    }
  EXPECT_GT(through_mirror, 100);  // the mirror wall is in view
}

TEST_F(PacketEstimate, PictureIsRpictAb0OfItsPixels) {
  // The estimate shades its packets' hits; the renderer traces each pixel's ray itself.
  // At an even image size the estimate's rays are the renderer's pixel centres.
  EstimateSettings settings;  // scale 2
  auto estimate = rapid_estimate(*scene, view, {96, 64}, settings);
  ASSERT_TRUE(estimate);
  RenderSettings render;
  render.method = Method::ic;
  render.ic.ambient_bounces = 0;
  render.ic.direct.sampling = 0;
  render.ic.direct.threshold = 1;
  render.ic.direct.jitter = 0;
  render.pixel_jitter = 0;
  render.threads = 1;
  IrradianceCache cache(scene->bounds_min(), scene->bounds_max(), cache_settings_for(*scene, render.ic));
  render.cache = &cache;
  RenderStats stats;
  auto image = render_image(*scene, view, {48, 32}, render, stats);
  ASSERT_TRUE(image);
  ASSERT_EQ(estimate->image.rgb.size(), image->rgb.size());
  double sum = 0;
  int lit = 0;
  for (std::size_t k = 0; k < image->rgb.size(); ++k) {
    EXPECT_NEAR(estimate->image.rgb[k], image->rgb[k], 1e-4 * std::max(1.0f, image->rgb[k])) << "float " << k;
    sum += image->rgb[k];
    lit += image->rgb[k] > 0;
  }
  EXPECT_GT(lit, int(image->rgb.size()) / 3);  // a lit room (-ab 0: what faces away is black)
  // The same rays: camera rays once per estimate pixel, plus shadow and mirror rays.
  EXPECT_GE(estimate->rays.camera, 48 * 32);
  EXPECT_EQ(estimate->rays.shadow, stats.rays.shadow);
  EXPECT_GT(sum, 0);
}

}  // namespace
}  // namespace rod
