#pragma once
/// Radiance's xform(1) without a process: its argument list read as xform.c and xf.c read
/// it (options, transforms, `-a` arrays, `-f` argument files), and its rewriting of each
/// object (src/gen/xform.c), so that `!xform ...` lines load without a shell.
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "rod/core/expected.h"
#include "rod/math/transform.h"
#include "rod/scene/scene_description.h"

namespace rod {

// ---- Radiance's number words (src/common/words.c) ----

/// True when `word` is a real as Radiance's isflt() accepts it: optional sign, digits with
/// at most one '.', at least one digit, then optionally e/E and an integer ("1e-3", ".5", "-.5", "5.").
bool is_real_word(std::string_view word);
/// True when `word` is an integer as isint() accepts it: optional sign and digits.
bool is_integer_word(std::string_view word);
/// The value of a word that is_real_word accepts, as atof() reads it; ±inf when it
/// overflows a double, 0 when it underflows.
double real_word_value(std::string_view word);
/// atoi(): the leading integer of `word` (0 when there is none), clamped to ±2^62.
std::int64_t leading_integer(std::string_view word);
/// `value` as Radiance's generators write it with "%.{digits}g" and read it back:
/// xform and genbox print 12 significant digits (6 for mist, dielectric, interface).
double print_round(double value, int digits = 12);

// ---- transforms (src/common/xf.c) ----

/// A transform as xf() builds it.
struct XfTransform {
  Transform xfm;          ///< applied in the order the words are written
  double scale = 1.0;     ///< |product of the -s factors|: radii and distances scale by it
  bool mirrored = false;  ///< odd number of mirrors (-mx/-my/-mz, negative -s): xf's sca < 0
};

/// Reads transform words as xf() does: `-t x y z`, `-rx/-ry/-rz deg`, `-s f`,
/// `-mx/-my/-mz`, and `-i N`, which repeats the transforms after it (up to the next -i)
/// N times (N <= 0: none; the words before the first -i are applied once). Stops at the
/// first word that is not a complete transform (as xf() does) and returns how many words
/// it used. A repeat count over `max_repeat` is an error.
Expected<std::size_t> parse_xf(std::span<const std::string> words, XfTransform& out,
                               std::uint64_t max_repeat = 1'000'000);

// ---- the xform command ----

/// One run of xform's main() once `-f` and `-a` are expanded: what it does to its input.
struct XformRun {
  XfTransform transform;
  /// The words xf() read (xform's argv from xfa to xac): appended, after "-i 1" unless
  /// they start with -i, to the string arguments of instances, meshes and function types.
  std::vector<std::string> transform_words;
  std::optional<std::string> id_prefix;     ///< -n (repeated -n joined with '.')
  std::optional<std::string> new_modifier;  ///< -m: the first one counts
  bool invert = false;                      ///< -I: turn surfaces inside out
  /// Scene files to transform, in order; empty: the standard input (a pipe's objects).
  std::vector<std::string> files;
};

struct XformLimits {
  std::uint64_t max_copies = 1'000'000;  ///< runs of one command (-a products, -f lines) and -i counts
  int max_depth = 32;                    ///< nesting of -f argument files and -a
};

/// Reads the argument file that `-f name` names and returns its text.
using ArgumentFileReader = std::function<Expected<std::string>(const std::string& name)>;

/// Expands xform's argument list (the words after "xform") into its runs, in the order
/// xform writes them: `-f file` runs once per argument line (prefix "-n i<k>" or
/// "<name>.<k>"), `-a N` N times with `-a N` replaced by `-i <copy>` (prefix "-n a<copy>"
/// or "<name>.<copy>"), exactly as xform.c's doargf() and doarray() do. `-e` and `-c` are
/// accepted and change nothing: inline commands are always expanded. Errors are one-line
/// messages without a location, e.g. `command line error at '-q'`.
/// `-f -` (arguments from the standard input) is refused as unsupported.
Expected<std::vector<XformRun>> plan_xform(std::span<const std::string> args,
                                           const XformLimits& limits,
                                           const ArgumentFileReader& read_argument_file);

/// Rewrites `objects` as one xform run writes them (xform.c's per-type functions): points
/// and vectors of every surface, radii scaled, polygons' vertex order reversed under a
/// mirror (xor -I), sphere/bubble, cone/cup, cylinder/tube swapped and ring normals negated
/// only under -I; glow radius, spotlight direction, dielectric/interface absorption, mist,
/// and text vectors; transform words appended to the strings of instance, mesh and every
/// function type. -n prefixes and -m replaces only surfaces' identifiers and modifiers.
/// Reals are rounded as xform prints them (`printed`: an xform command's output, which
/// Radiance reads as text), or kept exact (an instance flattened into its octree's
/// copy, which Radiance transforms in double precision). A real that the transform makes
/// non-finite is an error naming the object.
Expected<void> apply_xform(const XformRun& run, std::span<RadObject> objects, bool printed = true);

}  // namespace rod
