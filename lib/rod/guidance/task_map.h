#pragma once
/// The task map (Sundstedt et al. 2004; Debattista et al. 2005): the pixels where a
/// viewer doing a task will look — those that show a task object — with a falloff of
/// visual acuity around them in degrees of visual angle.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "rod/core/expected.h"
#include "rod/image/scalar_map.h"
#include "rod/scene/scene_description.h"
#include "rod/view/view.h"

namespace rod {

/// Per object of `description`: true when the object's name or the name of any
/// modifier along its modifier chain matches one of the glob `patterns` (fnmatch(3):
/// `*`, `?`, `[...]`; e.g. `task_*`).
std::vector<bool> task_objects(const SceneDescription& description,
                               std::span<const std::string> patterns);

/// Pixels per degree of visual angle at the image's centre: the inverse of the angle
/// between the rays through the left and right edges of the centre pixel. Errors: a parallel view
/// (-vtl has no visual angle; give --ppd).
[[nodiscard]] Expected<double> pixels_per_degree(const View& view, ImageSize size);

struct TaskMapSettings {
  double fovea_deg = 2;  ///< full weight within this visual angle of a task pixel
  double ppd = 0;        ///< pixels per degree (> 0)
};

/// The acuity falloff outside the fovea: weight E2 / (E2 + e) at e degrees beyond
/// it, after the linear growth of the minimum angle of resolution with eccentricity
/// (Levi, Klein & Aitsebaomo 1985: E2 = 2.3 degrees halves acuity).
inline constexpr double kAcuityHalfAngleDeg = 2.3;
double acuity_weight(double degrees_from_task, double fovea_deg);

/// Per pixel (1 or 0): whether it shows a task object — the object its primary ray hits
/// (`object`) or the one it shows through mirrors and panes (`seen`; RapidEstimate).
std::vector<std::uint8_t> task_pixels(std::span<const std::int32_t> object,
                                      std::span<const std::int32_t> seen, const std::vector<bool>& is_task);

/// The task map of an image of `size` whose task pixels are `task` (task_pixels): 1 on
/// and within the fovea of task pixels, acuity_weight of the angular distance to the
/// nearest task pixel elsewhere; all 0 when there is no task pixel.
ScalarMap task_map(std::span<const std::uint8_t> task, ImageSize size, const TaskMapSettings& settings);

}  // namespace rod
