#pragma once
/// Radiance's view model, as rpict and vwrays define it (Radiance src/common/image.c:
/// setview, viewray, getviewopt, sscanview, viewfile, fprintview; src/rt/rpict.c and
/// normaspect for the image size). The same options give the same rays as `vwrays`.
///
/// Image coordinates follow Radiance's viewray: x in [0,1] runs left to right and
/// y in [0,1] runs BOTTOM to top (Radiance's y = 0 is the bottom row of the picture).
/// Output images store row 0 at the top; pixel_ray() converts between the two.
#include <cstddef>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "rod/core/expected.h"
#include "rod/math/vec.h"

namespace rod {

/// One view: the user's parameters (rpict's -vt -vp -vd -vu -vh -vv -vo -va -vs -vl) and
/// the frame that setup_view() derives from them.
struct View {
  /// View type: 'v' perspective, 'l' parallel, 'c' cylindrical panorama, 'h' hemispherical
  /// fisheye, 'a' angular fisheye, 's' planisphere (stereographic) fisheye.
  char type = 'v';
  Vec3d vp{0, 0, 0};  ///< view point (-vp), world units
  Vec3d vd{0, 1, 0};  ///< view direction as given (-vd); its length is the focus distance
  Vec3d vu{0, 0, 1};  ///< view up (-vu); setup_view() normalises it, as Radiance does
  double vh = 45;     ///< horizontal size (-vh): degrees, or world units for type 'l'
  double vv = 45;     ///< vertical size (-vv): degrees, or world units for type 'l'
  double vo = 0;      ///< fore clipping distance (-vo), world units along the view direction
  double va = 0;      ///< aft clipping distance (-va), world units; 0 = none
  double vs = 0;      ///< view shift (-vs), in image widths
  double vl = 0;      ///< view lift (-vl), in image heights

  // Derived by setup_view() (Radiance's setview); meaningless before it.
  Vec3d dir{0, 1, 0};    ///< unit view direction
  double vdist = 1;      ///< length of vd (Radiance's vdist, the focus distance)
  Vec3d hvec{1, 0, 0};   ///< horizontal image vector, scaled as Radiance's hvec
  Vec3d vvec{0, 0, 1};   ///< vertical image vector, scaled as Radiance's vvec
  double hn2 = 0;        ///< Radiance's hn2: squared horizontal image-plane size
  double vn2 = 0;        ///< Radiance's vn2: squared vertical image-plane size
  bool ready = false;    ///< true once setup_view() accepted the view
};

/// Radiance's FTINY, the tolerance of every view check.
inline constexpr double kViewTiny = 1e-6;

/// Validates a view and derives its frame, as Radiance's setview. Errors carry Radiance's
/// own messages: "illegal fore/aft clipping plane", "zero view direction", "zero view up
/// vector", "view up parallel to view direction", "illegal horizontal view size",
/// "illegal vertical view size", "unknown view type".
[[nodiscard]] Expected<View> setup_view(View view);

/// Consumes the rpict view option at args[i] and applies it to `view`: `-vt<c>`,
/// `-vp x y z`, `-vd x y z`, `-vu x y z`, `-vh a`, `-vv a`, `-vo d`, `-va d`, `-vs s`,
/// `-vl l`, `-vf file` (the file's view lines apply on top of `view`, as in rpict).
/// Returns the number of words used, the option itself included (1 for -vtv, 4 for -vp,
/// 2 for -vh and -vf), or 0 when args[i] is not a view option. A bad value is an error:
/// `-vp: expected 3 numbers, found "x"`.
[[nodiscard]] Expected<int> parse_view_option(std::span<const std::string> args, std::size_t i,
                                              View& view);

/// True for a line that Radiance reads as a view: its first word, without any leading
/// path, begins with `VIEW=`, `rpict`, `rview`, `rvu`, `rpiece`, `rxpiece` or `pinterp`
/// (Radiance's isview).
[[nodiscard]] bool is_view_line(std::string_view line);

/// Applies the view options found in one line, as Radiance's sscanview: words that are not
/// view options (and their arguments) are skipped; -vf is not followed. Returns the number
/// of options applied. Unlike Radiance, which skips them silently, a view option with a bad
/// value is an error.
[[nodiscard]] Expected<int> apply_view_line(std::string_view line, View& view);

/// Applies a view file on top of `view`, as Radiance's viewfile: every view line (see
/// is_view_line) of the file's header, i.e. up to the first empty line, applies in turn,
/// so the last one wins where they disagree; other lines are ignored. Reads .vf files and
/// the headers of Radiance pictures alike. Errors: missing file (not_found), no view line,
/// a bad option value (`file:line: -vp: ...`).
[[nodiscard]] Expected<void> apply_view_file(const std::filesystem::path& file, View& view);

/// The default view with a view file applied (see apply_view_file); not set up.
[[nodiscard]] Expected<View> read_view_file(const std::filesystem::path& file);

/// A primary ray. `dir` is a unit vector; `org` already moved to the fore clipping plane
/// (-vo); `tmax` is the distance along `dir` to the aft clipping plane (-va), or +infinity.
struct Ray3d {
  Vec3d org;
  Vec3d dir;
  double tmax;
};

/// The ray through image point (x, y), as Radiance's viewray: x, y in [0,1] with x to the
/// right and y UP (y = 0 is the bottom of the picture). Empty when the point lies outside
/// the view (beyond a fisheye's circle). The view must be set up (ROD_CHECK).
[[nodiscard]] std::optional<Ray3d> view_ray(const View& view, double x, double y);

/// The view as Radiance 6.0a's fprintview writes it, without the leading space:
/// `-vtv -vp 0 0 0 -vd 0 1 0 -vu 0 0 1 -vh 45 -vv 45 -vo 0 -va 0 -vs 0 -vl 0`, with
/// Radiance's precision: %.7g for -vp and -vd, %.5g for the rest (so -vh 39.3077 prints
/// as 39.308, as in rpict's headers). An HDR header line is `"VIEW= " + view_string(view)`.
[[nodiscard]] std::string view_string(const View& view);

/// Output resolution in pixels.
struct ImageSize {
  int x = 0;
  int y = 0;
};

/// The view's aspect ratio (height over width of the image plane), Radiance's viewaspect.
[[nodiscard]] double view_aspect(const View& view);

/// rpict's image size (normaspect): with pixel_aspect > 0 (rpict -pa, default 1) one of
/// xmax/ymax shrinks so that pixels have that aspect (height/width); with pixel_aspect 0
/// the sizes are used as given. Each side is at least 1. Needs a set-up view and
/// xmax, ymax >= 1 (ROD_CHECK).
[[nodiscard]] ImageSize image_size(const View& view, int xmax, int ymax,
                                   double pixel_aspect = 1.0);

/// The ray for pixel (i, j) of an output image of `size`, row j = 0 at the TOP, with
/// (dx, dy) the position inside the pixel measured right and DOWN from its top-left corner
/// (0.5, 0.5 = centre, as rpict without -pj). Radiance image point:
/// x = (i + dx) / size.x, y = (size.y - j - dy) / size.y.
[[nodiscard]] std::optional<Ray3d> pixel_ray(const View& view, ImageSize size, int i, int j,
                                             double dx = 0.5, double dy = 0.5);

/// How wide pixel (i, j) is across its rays at distance t along them: width + t angle
/// (world units; radians), the larger of the two separations of the rays through its
/// opposite edges' midpoints. Zeros where those rays do not exist (beyond a fisheye's
/// circle).
struct PixelFootprint {
  double width = 0;
  double angle = 0;
};
[[nodiscard]] PixelFootprint pixel_footprint(const View& view, ImageSize size, int i, int j);

}  // namespace rod
