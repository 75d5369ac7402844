#pragma once
/// rpict's own options on `rod render`: the view (-vt -vp ... -vf), the picture size
/// (-x -y -pa) and the rendering parameters with rpict's names and meanings.
#include <optional>
#include <string>
#include <vector>

#include "rod/core/expected.h"
#include "rod/view/view.h"

namespace rod::cli {

struct RpictOptions {
  View view;
  int x_max = 512;             ///< rpict -x (default 512)
  int y_max = 512;             ///< rpict -y (default 512)
  double pixel_aspect = 1.0;   ///< rpict -pa (default 1; 0 = exact -x/-y)
  int lr = 7;                  ///< rpict -lr (Radiance 5 default 7)
  double lw = 1e-4;            ///< rpict -lw (Radiance 5 default 1e-4)
  /// rpict options that are accepted but do not change a `path` render (ambient cache,
  /// source subdivision, ...), as written, for a warning.
  std::vector<std::string> not_used_by_path;
};

/// Takes rpict's options out of `args` (in order, as rpict applies them) and returns the
/// remaining words for the CLI parser. A malformed value is an error naming the option.
[[nodiscard]] Expected<std::vector<std::string>> take_rpict_options(
    const std::vector<std::string>& args, RpictOptions& out);

/// One line per rpict option, for `rod render --help`.
std::string rpict_options_help();

}  // namespace rod::cli
