#pragma once
/// CalProgram: Radiance's function-file language (calcomp; the `.cal` files that patterns,
/// textures and generators read; Radiance reference manual, "Function Files", and
/// calc(1)). Definitions `name = expr;`, constants `name : expr;`, functions
/// `f(a, b) = expr;`; operators + - * / ^ (right-associative; a unary - or + binds tighter,
/// so -2^2 is 4), parentheses; `{ comments }`, nested; no relational operators (if() tests
/// > 0). Names hold letters, digits, `_`, `.` and the context mark `` ` ``. Each file has
/// a context named for it (skybright.cal: `skybright`): its definitions are local to it,
/// and a name it uses is the local one, else a global one (rayinit.cal's), else a local
/// one defined later; `name`` is global. A later definition of a name replaces the earlier.
/// Division by zero, a bad power or a domain error gives 0 and marks the evaluation bad
/// (Radiance warns and the pattern is skipped).
///
/// Written by hand: no Debian package evaluates this language, and RoD must not run
/// Radiance's code. Evaluation walks a flat array of nodes; nothing allocates per call.
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "rod/core/expected.h"

namespace rod {

/// The ray's variables a pattern sees (Radiance's func.c), in the pattern's own frame.
struct CalRay {
  double D[3] = {0, 0, 0};  ///< Dx Dy Dz: ray direction (towards the surface), unit
  double N[3] = {0, 0, 1};  ///< Nx Ny Nz: surface normal, unit
  double P[3] = {0, 0, 0};  ///< Px Py Pz: the hit point
  double T = 0;             ///< distance from the ray's origin (world units)
  double Ts = 0;            ///< as T for a single ray
  double Rdot = 1;          ///< -D . N (positive on the front side)
  double S = 1;             ///< the pattern transform's scale
  double origin[3] = {0, 0, 0};   ///< Tx Ty Tz: the world origin in the pattern's frame
  double axes[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};  ///< I J K: world axes in it
  std::span<const double> args;   ///< arg(1)... (arg(0): their count)
};

class CalProgram {
 public:
  /// Parses one file's text (`file_name` for messages) into the program. Errors:
  /// invalid_input, `file:line: what`.
  /// `context`: the file's context ("" for rayinit.cal: global).
  [[nodiscard]] Expected<void> load(std::string_view text, std::string_view file_name, std::string_view context = {});
  /// The context Radiance gives a function file named `file` as a pattern writes it: the
  /// name without a trailing ".cal", other characters than letters, digits, `_`, `.`
  /// made `_`.
  static std::string context_of(std::string_view file);
  /// Checks that every name used is defined (or a ray variable or library function) with
  /// the arity used; call after the last load and before evaluating.
  [[nodiscard]] Expected<void> link();
  /// The definition of a variable or function named `name` as written, in no context
  /// (-1: none).
  std::int32_t find(std::string_view name) const;
  /// The definition a file of context `context` means by `name` (its own, else a global
  /// one), -1 when neither is defined.
  std::int32_t find_visible(std::string_view name, std::string_view context) const;
  /// Number of parameters of definition `id` (0: a variable).
  int arity(std::int32_t id) const { return m_defs[std::size_t(id)].params; }
  /// Evaluates definition `id` (a variable, or a function with `args`) for `ray`.
  /// Domain errors give NaN or infinities, which callers treat as bad values.
  /// `bad` (when given) is set when a division by zero or a domain error occurred.
  /// `same_ray`: the previous eval() on this thread was of this program for the same `ray`,
  /// so the variables it computed are kept (Radiance computes a variable once per ray):
  /// a colorfunc's three channels share theirs.
  double eval(std::int32_t id, const CalRay& ray, std::span<const double> args = {}, bool* bad = nullptr,
              bool same_ray = false) const;
  /// True when the last eval() on this thread gave up for its step or depth budget (a
  /// definition too costly to compute, not a numeric error).
  static bool last_eval_exhausted();
  /// Whether `name` is a library function or ray variable (not definable as a function).
  static bool is_builtin(std::string_view name);

 private:
  enum class Op : std::uint8_t {
    number, variable, parameter, ray, add, sub, mul, div, pow, neg,
    call,        ///< a user function: def, args
    call_param,  ///< a parameter bound to a function, called: index, args
    builtin,     ///< a library function: index into kBuiltins, args
    function_ref,  ///< a bare name of a function passed as an argument
  };
  struct Node {
    Op op = Op::number;
    std::int32_t a = -1, b = -1;  ///< operands; call: first argument in m_args, b: count
    std::int32_t ref = -1;        ///< def / parameter / ray variable / builtin index
    double value = 0;
  };
  struct Def {
    std::string name;
    std::string where;    ///< file:line of the definition
    int params = 0;
    std::int32_t body = -1;  ///< -1: only used so far (`=` and `:` are evaluated alike)
    bool defined() const { return body >= 0; }
  };
  struct Use {
    std::int32_t def;
    int arity;  ///< -1: used as a variable
    std::string where;
  };
  struct Frame;
  double eval_def(std::int32_t id, const CalRay& ray, std::span<const double> args, bool& bad) const;
  static double error_value(bool& bad) {
    bad = true;
    return 0;
  }
  double eval_node(std::int32_t n, const CalRay& ray, const Frame* frame, int depth, bool& bad) const;
  double call_builtin(const Node& node, const CalRay& ray, const Frame* frame, int depth, bool& bad) const;
  double eval_call(const Node& node, const CalRay& ray, const Frame* frame, int depth, bool& bad) const;
  std::int32_t def_of(const std::string& qualified);

  friend class CalParser;
  std::vector<Node> m_nodes;
  std::vector<std::int32_t> m_args;
  std::vector<Def> m_defs;
  std::vector<Use> m_uses;
  std::unordered_map<std::string, std::int32_t> m_by_name;
};

/// Radiance's noise functions (noise3.c's behaviour): smooth lattice noise in [-1, 1]
/// and one component of its gradient (noise3x/y/z: `axis` 0, 1, 2, a backward difference),
/// and a fractal sum of it.
double cal_noise3(double x, double y, double z);
double cal_noise3_partial(double x, double y, double z, int axis);
double cal_fnoise3(double x, double y, double z);
/// rand(x): a pseudo-random number in [0, 1) that depends on x only.
double cal_rand(double x);

}  // namespace rod
