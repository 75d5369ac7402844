#pragma once
/// The importance map: where rays are spent, from the saliency map (bottom-up), the
/// task map (top-down), or both (Debattista et al. 2005's "selective guidance").
#include <cstdint>
#include <string_view>

#include "rod/core/expected.h"
#include "rod/image/scalar_map.h"

namespace rod {

enum class ImportanceMode : std::uint8_t {
  none,      ///< uniform: every pixel gets the maximum rays
  saliency,  ///< the saliency map (the paper's SM)
  task,      ///< the task map (TM)
  combined,  ///< task_weight * task + saliency_weight * saliency (the paper's IM)
  adaptive,  ///< combined (or saliency without task objects), then rays by variance
};

[[nodiscard]] Expected<ImportanceMode> parse_importance_mode(std::string_view text);
std::string_view to_string(ImportanceMode mode);
/// True when the mode needs the saliency map; the task map (when `has_task`: the user
/// named task patterns).
bool uses_saliency(ImportanceMode mode);
bool uses_task(ImportanceMode mode, bool has_task);

struct ImportanceSettings {
  ImportanceMode mode = ImportanceMode::none;
  float task_weight = 0.5f;
  float saliency_weight = 0.5f;
};

/// The importance map, normalised so that its maximum is 1 (all 1 for `none`; all 0
/// stays 0). `saliency` / `task` may be empty when the mode does not use them; a
/// map the mode uses must have the image's size (ROD_CHECK).
ScalarMap importance_map(int width, int height, const ScalarMap& saliency, const ScalarMap& task,
                         const ImportanceSettings& settings);

}  // namespace rod
