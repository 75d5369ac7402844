#pragma once
/// Patterns and textures: Radiance's `brightfunc`, `colorfunc`, `brightdata`, `colordata`
/// and `colorpict` (reference manual, "Patterns"), which multiply the colour of the material
/// they modify, point by point, by values that function files compute from the ray
/// (CalProgram), brightdata from a table (DataGrid: a luminaire's distribution),
/// colorpict from a picture, and `texfunc` and `texdata`
/// ("Textures"), which perturb its normal. A material modified by a chain of them is
/// multiplied by each pattern and perturbed by the sum of the textures; a light or glow's
/// radiance is multiplied too, which is how gensky's sky (`brightfunc skyfunc` with
/// skybright.cal) gets its brightness. The text patterns `brighttext` and `colortext`
/// multiply by their foreground inside a character of their text and by their background
/// elsewhere (TextBlock); `mixtext`'s coefficient is 1 and 0 there.
#include <array>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <map>
#include <utility>
#include <vector>

#include "rod/core/expected.h"
#include "rod/math/transform.h"
#include "rod/math/vec.h"
#include "rod/scene/cal_program.h"
#include "rod/scene/data_grid.h"
#include "rod/scene/material.h"
#include "rod/scene/polygon_text.h"
#include "rod/scene/scene_description.h"

namespace rod {


/// brdf: a material's functions of the light's direction (m_brdf.c), evaluated by
/// PatternSet::brdf_value() and brdf_specular(), never in a chain.
enum class PatternKind : std::uint8_t { brightfunc, colorfunc, texfunc, brightdata, colorpict, colordata, texdata, text, brdf };

struct Pattern {
  PatternKind kind = PatternKind::brightfunc;
  /// brightfunc: [0]; colorfunc: r, g, b; texfunc: dx, dy, dz; brightdata: [0] its function
  /// of the table's value
  std::array<std::int32_t, 3> functions{-1, -1, -1};
  std::int32_t grid = -1;                ///< brightdata: its table; colorpict: the red one of three
  std::array<std::int32_t, 3> grids{-1, -1, -1};  ///< colordata, texdata: a table per channel
  std::vector<std::int32_t> coordinates;  ///< brightdata, colorpict: where the table is read
  std::int32_t text = -1;                 ///< text: its TextPattern
  /// brdf: `functions` the value per channel, f(lx, ly, lz, omega) (-1: 0; the data
  /// forms: f(value, lx, ly, lz, omega) of the table `grid` read at `coordinates`, each
  /// a function of the light's direction); BRTDfunc's six specular coefficients (-1:
  /// none), variables of the point.
  std::array<std::int32_t, 6> specular{-1, -1, -1, -1, -1, -1};
  /// World to the pattern's frame (the inverse of its transform words), and back for
  /// directions.
  Transform from_world;
  bool identity = true;      ///< from_world is the identity (no transform words): not applied
  Transform to_world;        ///< the transform itself (a texture's perturbation goes back by it)
  double scale = 1;          ///< S: the inverse transform's scale (-s 2 gives 0.5)
  /// The ray variables that do not change from ray to ray (S, origin, axes), made once;
  /// its `args` are set per ray (this Pattern may move).
  CalRay frame;
  std::vector<double> args;  ///< its real arguments: arg(1)...
  std::string label;         ///< `file:line: type "name"`, for messages
};

class PatternSet {
 public:
  /// Where the search path found each file that patterns name (SceneDescription::pattern_files).
  using FileMap = std::map<std::string, std::string>;
  /// Compiles the pattern object `o` (brightfunc, colorfunc, texfunc, brightdata, colorpict,
  /// colordata, texdata, brighttext, colortext; a mixture's coefficient), loading its
  /// function, data, font and text files from `files` once per file.
  /// Returns the pattern's index. Errors: invalid_input with the object's file:line.
  [[nodiscard]] Expected<std::uint32_t> add(const RadObject& o, const FileMap& files);
  /// A chain: the patterns that modify one material, outermost first. Returns its index.
  std::int32_t add_chain(std::vector<std::uint32_t> patterns);
  /// Links the function files (call once after the last add()). Errors: a name used
  /// and not defined, with its file:line.
  [[nodiscard]] Expected<void> link();

  bool empty() const { return m_patterns.empty(); }
  /// The uniform scale of pattern `k`'s transform words (-s 2 gives 2).
  double transform_scale(std::uint32_t k) const { return 1 / m_patterns[k].scale; }
  /// The factor that chain `chain` multiplies a colour by at world point `p` with unit
  /// normal `n` (the surface's front side), for a ray with unit direction `dir` (towards
  /// the point) that travelled `t`. A value that is not finite counts as 0.
  Rgb tint(std::int32_t chain, const Vec3f& p, const Vec3f& n, const Vec3f& dir, float t) const;
  /// tint(), and the sum of the chain's texture perturbations (world frame) in `perturbation`;
  /// true when the chain has a texture.
  bool apply(std::int32_t chain, const Vec3f& p, const Vec3f& n, const Vec3f& dir, float t, Rgb& tint,
             Vec3f& perturbation) const;

  /// Compiles the functions of material `o`, one of m_brdf.c's (plasfunc, metfunc,
  /// transfunc: `func funcfile transform`; plasdata, metdata, transdata: `func datafile
  /// funcfile x1 .. xN transform`; BRTDfunc: `rrefl grefl brefl rtrns gtrns btrns rbrtd
  /// gbrtd bbrtd funcfile transform`), loading its files once per file. A function of the
  /// light's direction is called with (lx, ly, lz, omega), or as many of them as it takes;
  /// the data forms' function with the table's value first. Returns its entry for
  /// brdf_value(). Errors: invalid_input with the object's file:line.
  [[nodiscard]] Expected<std::uint32_t> add_brdf(const RadObject& o, const FileMap& files);
  /// Entry `k`'s value per steradian for light from the unit direction `wi` (the frame of
  /// `at`) of solid angle `omega` seen at `at`; black where an evaluation fails (Radiance's
  /// "compute error"). A channel whose function is "0" is 0.
  Rgb brdf_value(std::uint32_t k, const BrdfPoint& at, const Vec3f& wi, float omega) const;
  /// Whether entry `k` has a function of the light's direction (BRTDfunc's may be "0"),
  /// and whether its first (red) one is.
  bool brdf_has_function(std::uint32_t k) const {
    const auto& f = m_patterns[k].functions;
    return f[0] >= 0 || f[1] >= 0 || f[2] >= 0;
  }
  bool brdf_has_red_function(std::uint32_t k) const { return m_patterns[k].functions[0] >= 0; }
  /// BRTDfunc's specular reflection and transmission coefficients at `at`, each black
  /// where its expressions fail (Radiance's "compute error": no ray).
  void brdf_specular(std::uint32_t k, const BrdfPoint& at, Rgb& reflect, Rgb& transmit) const;

 private:
  Expected<void> load_file(const std::string& name, const std::filesystem::path& path);
  /// rayinit.cal from the search path, or RoD's stand-in, before the first function file.
  Expected<void> load_prelude(const FileMap& files);
  /// Loads the function file at string `file_at` of `o`, reads the transform words from
  /// `words_at` into `p` and its real arguments; returns the file's context.
  Expected<std::string> set_frame(Pattern& p, const RadObject& o, std::size_t file_at, std::size_t words_at,
                                  const FileMap& files);
  /// Defines `name` (with `params`, e.g. "(rod`x)") as the expression `body` in `context`.
  Expected<std::int32_t> define_in(const RadObject& o, const std::string& context, const std::string& name,
                                   const std::string& params, const std::string& body);
  /// A function `name` of (up to) the parameters in `params` (as many as it takes), called
  /// through a definition `wrapper` of all of them.
  Expected<std::int32_t> define_call(const RadObject& o, const std::string& context, const std::string& wrapper,
                                     const std::vector<std::string>& params, const std::string& name);
  /// The ray variables pattern `pat` sees at world (or placement) point p, normal n, for a
  /// ray along dir that travelled t.
  CalRay ray_for(const Pattern& pat, const Vec3f& p, const Vec3f& n, const Vec3f& dir, float t) const;
  /// Evaluates definitions ids[0..n) of pattern `k` for `r` with `args` into out; false
  /// when one fails (and the pattern is given up on when it ran out of budget).
  bool evaluate(std::uint32_t k, const CalRay& r, const std::int32_t* ids, std::size_t n,
                std::span<const double> args, double* out, bool& same_ray) const;
  Expected<std::int32_t> load_grid(const FileMap& files, const RadObject& o, const std::string& name);
  Expected<std::int32_t> load_picture(const FileMap& files, const RadObject& o, const std::string& name);
  Expected<std::uint32_t> add_text(const RadObject& o, const FileMap& files);
  Expected<std::shared_ptr<const PolygonFont>> load_font(const FileMap& files, const RadObject& o,
                                                         const std::string& name);
  /// A text pattern's words and what it multiplies by inside a character and outside.
  struct TextPattern {
    TextBlock block;
    Rgb inside, outside;
  };
  CalProgram m_program;
  bool m_prelude_loaded = false;
  std::vector<std::string> m_loaded;  ///< "path\ncontext" of the function files in m_program
  std::vector<std::pair<std::string, DataGrid>> m_grids;  ///< data files by path
  std::vector<std::pair<std::string, std::shared_ptr<const PolygonFont>>> m_fonts;  ///< by path
  std::vector<TextPattern> m_texts;
  std::vector<Pattern> m_patterns;
  std::vector<std::vector<std::uint32_t>> m_chains;
  /// Per pattern: skipped after an evaluation ran out of its step or depth budget.
  std::unique_ptr<std::atomic<bool>[]> m_disabled;
};

/// Where the search path found the file `name` that pattern (or material) `o` names as
/// its `what` ("function file", "picture", "BSDF file", ...).
Expected<std::string> found_file(const PatternSet::FileMap& files, const RadObject& o, const std::string& name,
                                 std::string_view what);

/// All of a pattern's or material's `what` file ("function", "data", "font", "BSDF") at
/// `path`.
Expected<std::string> read_whole(const std::filesystem::path& path, std::string_view what);

/// The definitions Radiance's rayinit.cal gives every function file that RoD's patterns
/// need when no rayinit.cal is on the search path (A1..A10, PI, DEGREE, and(), abs(),
/// mod(), ...). Written from the reference manual's list, not copied.
extern const char* const kCalPrelude;

}  // namespace rod
