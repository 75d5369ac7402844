#include "rod/guidance/task_map.h"

#include <fnmatch.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

namespace rod {

std::vector<bool> task_objects(const SceneDescription& description,
                               std::span<const std::string> patterns) {
  auto matches = [&](const std::string& name) {
    return std::any_of(patterns.begin(), patterns.end(), [&](const std::string& p) {
      return fnmatch(p.c_str(), name.c_str(), 0) == 0;
    });
  };
  std::vector<bool> task(description.objects.size(), false);
  for (std::size_t i = 0; i < description.objects.size(); ++i) {
    // The chain is resolved already (each modifier index points backwards), so a walk
    // from the object ends; the step bound only guards against a malformed description.
    std::int32_t k = std::int32_t(i);
    for (int steps = 0; k >= 0 && steps < 1024 && !task[i]; ++steps) {
      const RadObject& o = description.objects[std::size_t(k)];
      task[i] = matches(o.name);
      k = o.modifier;
    }
  }
  return task;
}

Expected<double> pixels_per_degree(const View& view, ImageSize size) {
  // The left and right edges of the pixel at the centre.
  const int i = size.x / 2, j = size.y / 2;
  const auto a = pixel_ray(view, size, i, j, 0.0, 0.5);
  const auto b = pixel_ray(view, size, i, j, 1.0, 0.5);
  if (!a || !b)
    return fail(ErrorCode::invalid_input, "--ppd: the view has no ray at the image centre; give --ppd");
  const double c = std::clamp(dot(a->dir, b->dir), -1.0, 1.0);
  const double degrees = std::acos(c) * 180.0 / std::numbers::pi;
  if (!(degrees > 1e-9))
    return fail(ErrorCode::invalid_input,
                "--ppd: a parallel view (-vtl) has no visual angle; give --ppd");
  return 1.0 / degrees;
}

double acuity_weight(double degrees_from_task, double fovea_deg) {
  const double beyond = degrees_from_task - fovea_deg;
  if (beyond <= 0) return 1.0;
  return kAcuityHalfAngleDeg / (kAcuityHalfAngleDeg + beyond);
}

std::vector<std::uint8_t> task_pixels(std::span<const std::int32_t> object,
                                      std::span<const std::int32_t> seen, const std::vector<bool>& is_task) {
  ROD_CHECK(seen.empty() || seen.size() == object.size());
  auto task = [&](std::int32_t o) { return o >= 0 && std::size_t(o) < is_task.size() && is_task[std::size_t(o)]; };
  std::vector<std::uint8_t> mask(object.size(), 0);
  for (std::size_t p = 0; p < object.size(); ++p)
    mask[p] = (task(object[p]) || (!seen.empty() && task(seen[p]))) ? 1 : 0;
  return mask;
}

ScalarMap task_map(std::span<const std::uint8_t> task, ImageSize size, const TaskMapSettings& settings) {
  ROD_CHECK(task.size() == std::size_t(size.x) * std::size_t(size.y));
  ROD_CHECK(settings.ppd > 0);
  ScalarMap map(size.x, size.y, 0.0f);
  // Pixels that are not task pixels are non-zero: distanceTransform measures, for each
  // non-zero pixel, the Euclidean distance to the nearest zero one (the exact
  // Felzenszwalb-Huttenlocher transform with DIST_MASK_PRECISE).
  cv::Mat not_task(size.y, size.x, CV_8U);
  bool any = false;
  for (int j = 0; j < size.y; ++j) {
    for (int i = 0; i < size.x; ++i) {
      const bool t = task[std::size_t(j) * std::size_t(size.x) + std::size_t(i)] != 0;
      not_task.at<std::uint8_t>(j, i) = t ? 0 : 1;
      any = any || t;
    }
  }
  if (!any) return map;
  cv::Mat distance;
  cv::distanceTransform(not_task, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  for (int j = 0; j < size.y; ++j)
    for (int i = 0; i < size.x; ++i)
      map.at(i, j) = float(acuity_weight(distance.at<float>(j, i) / settings.ppd, settings.fovea_deg));
  return map;
}

}  // namespace rod
