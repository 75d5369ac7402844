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
#include "rod/scene/polygon_text.h"
#include "rod/scene/scene_description.h"

namespace rod {


enum class PatternKind : std::uint8_t { brightfunc, colorfunc, texfunc, brightdata, colorpict, colordata, texdata, text };

struct Pattern {
  PatternKind kind = PatternKind::brightfunc;
  /// brightfunc: [0]; colorfunc: r, g, b; texfunc: dx, dy, dz; brightdata: [0] its function
  /// of the table's value
  std::array<std::int32_t, 3> functions{-1, -1, -1};
  std::int32_t grid = -1;                ///< brightdata: its table; colorpict: the red one of three
  std::array<std::int32_t, 3> grids{-1, -1, -1};  ///< colordata, texdata: a table per channel
  std::vector<std::int32_t> coordinates;  ///< brightdata, colorpict: where the table is read
  std::int32_t text = -1;                 ///< text: its TextPattern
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

 private:
  Expected<void> load_file(const std::string& name, const std::filesystem::path& path);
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
