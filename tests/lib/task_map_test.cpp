// The task map against geometry whose answer is known: a small sphere straight ahead
// subtends a known angle, so the map's full-weight radius in pixels is that angle plus
// the fovea times the pixels per degree.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "rod/guidance/rapid_estimate.h"
#include "rod/guidance/task_map.h"
#include "scene_builder.h"

namespace rod {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct SphereScene {
  test::SceneWriter w;
  std::unique_ptr<Scene> scene;
  View view;
};

/// A sphere of angular radius `alpha_deg` at 10 m straight ahead (a task object named
/// task_ball), a wall behind it, and a view of `vh` degrees.
SphereScene sphere_scene(double alpha_deg, double vh) {
  SphereScene s;
  const int grey = s.w.add(-1, "plastic", "wall_grey", {0.5, 0.5, 0.5, 0, 0});
  const int task = s.w.add(-1, "plastic", "task_red", {0.8, 0.1, 0.1, 0, 0});
  s.w.add(-1, "light", "lamp", {5, 5, 5});
  s.w.add(grey, "polygon", "wall", {-50, 30, -50, 50, 30, -50, 50, 30, 50, -50, 30, 50});
  const double radius = 10.0 * std::sin(alpha_deg * kDeg);  // tangent cone half-angle alpha
  s.w.add(task, "sphere", "ball", {0, 10, 0, radius});
  auto scene = Scene::build(s.w.description);
  EXPECT_TRUE(scene) << scene.error().message;
  s.scene = std::move(*scene);
  View v;
  v.vp = {0, 0, 0};
  v.vd = {0, 1, 0};
  v.vh = vh;
  v.vv = vh;
  auto ready = setup_view(v);
  EXPECT_TRUE(ready);
  s.view = *ready;
  return s;
}

TEST(TaskMap, PixelsPerDegreeOfAPerspectiveView) {
  // A perspective view of vh degrees over N pixels: the angle the centre pixel spans.
  View v;
  v.vh = 40;
  v.vv = 40;
  auto ready = setup_view(v);
  ASSERT_TRUE(ready);
  // Odd sizes: the centre pixel straddles the view axis in both directions, so it spans
  // 2 atan(tan(vh/2) / n) (the image plane is tan(vh/2) wide each side of the axis).
  for (int n : {101, 201, 641}) {
    auto ppd = pixels_per_degree(*ready, ImageSize{n, n});
    ASSERT_TRUE(ppd);
    const double pixel_deg = 2 * std::atan(std::tan(20 * kDeg) / n) / kDeg;
    EXPECT_NEAR(*ppd, 1.0 / pixel_deg, 1e-6 * *ppd) << n;
  }
  View parallel;
  parallel.type = 'l';
  parallel.vh = parallel.vv = 10;
  auto p = setup_view(parallel);
  ASSERT_TRUE(p);
  EXPECT_FALSE(pixels_per_degree(*p, ImageSize{64, 64}));
}

TEST(TaskMap, ObjectsMatchByNameOrModifierChain) {
  test::SceneWriter w;
  const int plain = w.add(-1, "plastic", "grey", {0.5, 0.5, 0.5, 0, 0});
  const int task = w.add(-1, "plastic", "task_sign", {0.5, 0.5, 0.5, 0, 0});
  const int via = w.add(task, "brightfunc", "pattern_on_task", {});
  const int a = w.add(plain, "sphere", "task_by_name", {0, 0, 0, 1});
  const int b = w.add(via, "sphere", "by_chain", {0, 0, 0, 1});
  const int c = w.add(plain, "sphere", "other", {0, 0, 0, 1});
  const std::vector<std::string> patterns{"task_*"};
  const auto is_task = task_objects(w.description, patterns);
  ASSERT_EQ(is_task.size(), w.description.objects.size());
  EXPECT_TRUE(is_task[std::size_t(a)]);
  EXPECT_TRUE(is_task[std::size_t(b)]);
  EXPECT_FALSE(is_task[std::size_t(c)]);
  EXPECT_FALSE(is_task[std::size_t(plain)]);
  const std::vector<std::string> exact{"other", "grey?"};
  EXPECT_TRUE(task_objects(w.description, exact)[std::size_t(c)]);
  EXPECT_FALSE(task_objects(w.description, exact)[std::size_t(a)]);
}

TEST(TaskMap, FullWeightRadiusIsObjectPlusFoveaInPixels) {
  const double alpha = 1.0, fovea = 2.0;
  for (int n : {200, 301}) {
    SphereScene s = sphere_scene(alpha, 20);
    const ImageSize size{n, n};
    EstimateSettings es;
    es.threads = 2;
    auto estimate = rapid_estimate(*s.scene, s.view, size, es);
    ASSERT_TRUE(estimate) << estimate.error().message;
    const std::vector<std::string> patterns{"task_*"};
    const auto is_task = task_objects(s.w.description, patterns);
    auto ppd = pixels_per_degree(s.view, size);
    ASSERT_TRUE(ppd);
    const ScalarMap map =
        task_map(task_pixels(estimate->object, estimate->seen, is_task), size, TaskMapSettings{fovea, *ppd});
    // Along the centre row, from the centre outwards: the last pixel of full weight.
    const double cx = n / 2.0;
    const int row = n / 2;
    int last_full = -1;
    for (int i = n / 2; i < n; ++i)
      if (map.at(i, row) >= 1.0f) last_full = i;
    const double radius_px = (last_full + 0.5) - cx;
    // Pixel centres sample twice: the disc's edge (the last task pixel's centre lies up
    // to a pixel inside it) and the fovea's (the last full-weight centre up to a pixel
    // inside that), so the sampled radius is at most the true one and less than two
    // pixels short of it.
    const double truth = (alpha + fovea) * *ppd;
    EXPECT_LE(radius_px, truth + 1e-9) << n;
    EXPECT_GT(radius_px, truth - 2.0) << n;
    // Beyond the fovea the weight follows the acuity model at the pixel's angle.
    const int i = n / 2 + int(std::lround((alpha + fovea + 3.0) * *ppd));
    const double degrees = ((i + 0.5) - cx) / *ppd - alpha;
    EXPECT_NEAR(map.at(i, row), acuity_weight(degrees, fovea), 0.02) << n;
    EXPECT_LT(map.at(0, 0), map.at(i, row));
  }
}

TEST(TaskMap, NoTaskPixelsGiveAZeroMap) {
  SphereScene s = sphere_scene(1.0, 20);
  const ImageSize size{64, 64};
  auto estimate = rapid_estimate(*s.scene, s.view, size, EstimateSettings{});
  ASSERT_TRUE(estimate);
  const std::vector<std::string> patterns{"nothing_*"};
  const auto mask = task_pixels(estimate->object, estimate->seen, task_objects(s.w.description, patterns));
  const ScalarMap map = task_map(mask, size, TaskMapSettings{2, 3});
  for (float v : map.values) ASSERT_EQ(v, 0.0f);
}

TEST(TaskMap, ATaskObjectSeenInAMirrorIsATaskPixel) {
  // The camera looks at a mirror facing it; the task sphere hangs behind the camera, so
  // the only view of it is its reflection. Through a glass pane in front of the mirror.
  test::SceneWriter w;
  const int glass = w.add(-1, "glass", "pane_glass", {0.9, 0.9, 0.9});
  const int mirror = w.add(-1, "mirror", "silver", {0.9, 0.9, 0.9});
  const int task = w.add(-1, "plastic", "task_red", {0.8, 0.1, 0.1, 0, 0});
  w.add(-1, "light", "lamp", {5, 5, 5});
  w.add(glass, "polygon", "pane", {-5, 5, -5, -5, 5, 5, 5, 5, 5, 5, 5, -5});
  w.add(mirror, "polygon", "glass_wall", {-5, 10, -5, -5, 10, 5, 5, 10, 5, 5, 10, -5});
  const int ball = w.add(task, "sphere", "ball", {0, -10, 0, 0.5});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  View v;
  v.vd = {0, 1, 0};
  v.vh = v.vv = 20;
  auto view = setup_view(v);
  ASSERT_TRUE(view);
  const ImageSize size{65, 65};
  auto estimate = rapid_estimate(**scene, *view, size, EstimateSettings{});
  ASSERT_TRUE(estimate);
  // The centre pixel's primary ray hits the pane; what it shows is the ball.
  const std::size_t centre = 32 * 65 + 32;
  EXPECT_NE(estimate->object[centre], ball);
  EXPECT_EQ(estimate->seen[centre], ball);
  const std::vector<std::string> patterns{"task_*"};
  const auto mask = task_pixels(estimate->object, estimate->seen, task_objects(w.description, patterns));
  // The ball's mirror image: radius 0.5 at 30 m (10 m to the mirror, 20 m back to the
  // ball). Pixel centres inside a disc of r pixels: off its area by at most the pixels
  // its outline crosses, fewer than its perimeter 2 pi r plus one.
  auto ppd = pixels_per_degree(*view, size);
  ASSERT_TRUE(ppd);
  const double r = std::asin(0.5 / 30.0) / kDeg * *ppd;
  int count = 0;
  for (auto t : mask) count += t;
  EXPECT_NEAR(count, std::numbers::pi * r * r, 2 * std::numbers::pi * r + 1);
  EXPECT_EQ(mask[centre], 1);
}

TEST(TaskMap, AcuityHalvesAtE2BeyondTheFovea) {
  EXPECT_EQ(acuity_weight(1.0, 2.0), 1.0);
  EXPECT_NEAR(acuity_weight(2.0 + kAcuityHalfAngleDeg, 2.0), 0.5, 1e-12);
  EXPECT_GT(acuity_weight(5, 2), acuity_weight(10, 2));
}

}  // namespace
}  // namespace rod
