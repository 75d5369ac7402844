#include "rod/guidance/importance.h"

#include <algorithm>
#include <string>

namespace rod {

Expected<ImportanceMode> parse_importance_mode(std::string_view text) {
  for (ImportanceMode m : {ImportanceMode::none, ImportanceMode::saliency, ImportanceMode::task,
                           ImportanceMode::combined, ImportanceMode::adaptive})
    if (text == to_string(m)) return m;
  return fail(ErrorCode::invalid_input, "--importance: \"" + std::string(text) +
                                            "\": expected none, saliency, task, combined or adaptive");
}

std::string_view to_string(ImportanceMode mode) {
  switch (mode) {
    case ImportanceMode::none: return "none";
    case ImportanceMode::saliency: return "saliency";
    case ImportanceMode::task: return "task";
    case ImportanceMode::combined: return "combined";
    case ImportanceMode::adaptive: return "adaptive";
  }
  return "none";
}

bool uses_saliency(ImportanceMode mode) {
  return mode == ImportanceMode::saliency || mode == ImportanceMode::combined ||
         mode == ImportanceMode::adaptive;
}

bool uses_task(ImportanceMode mode, bool has_task) {
  return mode == ImportanceMode::task ||
         ((mode == ImportanceMode::combined || mode == ImportanceMode::adaptive) && has_task);
}

ScalarMap importance_map(int width, int height, const ScalarMap& saliency, const ScalarMap& task,
                         const ImportanceSettings& settings) {
  ScalarMap map(width, height, settings.mode == ImportanceMode::none ? 1.0f : 0.0f);
  if (settings.mode == ImportanceMode::none) return map;
  const bool with_saliency = !saliency.empty() && settings.mode != ImportanceMode::task;
  const bool with_task = !task.empty() && settings.mode != ImportanceMode::saliency;
  if (with_saliency) ROD_CHECK(saliency.width == width && saliency.height == height);
  if (with_task) ROD_CHECK(task.width == width && task.height == height);
  const bool both = with_saliency && with_task;
  const float ws = both ? settings.saliency_weight : 1.0f;
  const float wt = both ? settings.task_weight : 1.0f;
  float peak = 0;
  for (std::size_t i = 0; i < map.values.size(); ++i) {
    float v = 0;
    if (with_saliency) v += ws * saliency.values[i];
    if (with_task) v += wt * task.values[i];
    map.values[i] = std::max(0.0f, v);
    peak = std::max(peak, map.values[i]);
  }
  if (peak > 0)
    for (float& v : map.values) v /= peak;
  return map;
}

}  // namespace rod
