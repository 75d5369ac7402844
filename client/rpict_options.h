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
  // The ambient (irradiance cache) and direct-light settings, used by --method ic;
  // defaults as `rpict -defaults` prints them (Radiance 5.4).
  int ab = 0;                  ///< -ab ambient bounces
  double aa = 0.2;             ///< -aa ambient accuracy
  int ar = 64;                 ///< -ar ambient resolution
  int ad = 512;                ///< -ad ambient divisions
  int as = 128;                ///< -as ambient super-samples
  double av[3] = {0, 0, 0};    ///< -av ambient value
  int aw = 0;                  ///< -aw ambient value weight
  std::string af;              ///< -af ambient file
  double dt = 0.05;            ///< -dt direct threshold
  double dc = 0.5;             ///< -dc direct certainty
  double dj = 0;               ///< -dj direct jitter
  double ds = 0.25;            ///< -ds direct sampling
  int dr = 1;                  ///< -dr direct relays (virtual sources through mirrors)
  int dp = 512;                ///< -dp virtual sources' pretest density
  double st = 0.15;            ///< -st specular threshold
  double me[3] = {0, 0, 0};    ///< -me mist extinction (the scene's medium, per unit length)
  double ma[3] = {0, 0, 0};    ///< -ma mist scattering albedo
  double mg = 0;               ///< -mg mist scattering eccentricity
  double ms = 0;               ///< -ms mist sampling distance
  double pj = 1.0;             ///< -pj pixel jitter (RoD's default 1: the whole pixel)
  bool irradiance = false;     ///< -i irradiance (W/m^2) instead of radiance
  bool sources_visible = true; ///< -dv light source visibility
  bool back_faces_visible = true;  ///< -bv back face visibility
  /// The ambient/direct options given, as written (a `path` render warns about them).
  std::vector<std::string> ambient_given;
  /// rpict options that are accepted but change no RoD render, as written, for a warning.
  std::vector<std::string> not_used;
};

/// `given` with every "@FILE" and "$VAR" word before a "--" replaced by the words of that
/// file or environment variable, themselves expanded again (rpict's expandarg()).
[[nodiscard]] Expected<std::vector<std::string>> expand_options(const std::vector<std::string>& given);

/// Takes rpict's options out of `given` (expanded by expand_options(); in order, as rpict
/// applies them) and returns the remaining words for the CLI parser. A malformed value is
/// an error naming the option.
[[nodiscard]] Expected<std::vector<std::string>> take_rpict_options(
    const std::vector<std::string>& given, RpictOptions& out);

/// One line per rpict option, for `rod render --help`.
std::string rpict_options_help();

}  // namespace rod::cli
