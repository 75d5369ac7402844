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
/// Radiance's code. link() compiles the definitions to flat code (see Code below); nothing
/// allocates per evaluation once a thread's register stack has grown.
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
  /// NxP NyP NzP, RdotP: the perturbed normal, turned to the ray's side, and -D . it
  /// (m_brdf.c's materials; a pattern sees N and Rdot there); CrP CgP CbP: the material's
  /// colour times its patterns'.
  double NP[3] = {0, 0, 1};
  double RdotP = 1;
  double CP[3] = {1, 1, 1};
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
  // The compiled form, made by link(): each definition's body is a block of instructions
  // over registers, with the code of the arguments of its calls after its own (calcomp
  // calls by need: an argument runs when the callee first uses it, on the caller's
  // registers and parameters); if() and select() jump over the choices not taken.
  // Written by hand (no Debian package compiles calcomp): one dispatch per instruction,
  // where walking the tree cost a call and a hard-to-predict jump per node.
  enum class Code : std::uint8_t {
    ray, konst, add, sub, mul, div, pow, add_k, sub_k, k_sub, mul_k, div_k, k_div, pow_k, k_pow, neg, mov,
    var, param, call, bad, jump, jump_unless, select, arg, arg_k, source, builtin, ret,
  };
  struct Insn {
    Code op = Code::bad;
    std::int32_t dst = 0, a = 0, b = 0;  ///< registers (a, b: operands; builtin: a list, b its size)
    std::int32_t ref = 0;                ///< ray slot, def, parameter, call site, jump target, builtin
    double k = 0;                        ///< the constant operand of the _k forms
  };
  struct Block {
    std::int32_t first = 0, size = 0;  ///< its instructions in m_code (its arguments' included)
    std::int32_t registers = 0;
  };
  /// A call of a user's function: its arguments in m_site_args[first, first + count).
  struct CallSite {
    std::int32_t target = -1;  ///< the def, or the caller's parameter that holds it
    bool through_parameter = false;
    std::int32_t first = 0, count = 0;
  };
  struct SiteArg {
    std::int32_t pc = -1;        ///< the argument's code in its caller's block (-1: none)
    std::int32_t size = 0;       ///< its instructions
    bool known = false;          ///< a constant or a ray variable: `value` / `slot` given at the call
    double value = 0;
    std::int32_t slot = -1;      ///< a ray variable's place in CalRay
    std::int32_t function = -1;  ///< a function's name given as the argument
    std::int32_t parameter = -1; ///< the argument is the caller's parameter: its function, if any, passes on
  };
  struct Frame;
  class Compiler;
  friend class Compiler;
  void compile();
  double run(std::int32_t def, const CalRay& ray, const Frame* frame, int depth, bool& bad) const;
  double exec(const Insn* in, double* r, const CalRay& ray, const Frame* frame, int depth, bool& bad) const;
  static double error_value(bool& bad) {
    bad = true;
    return 0;
  }
  std::int32_t def_of(const std::string& qualified);

  friend class CalParser;
  std::vector<Node> m_nodes;
  std::vector<std::int32_t> m_args;
  std::vector<Def> m_defs;
  std::vector<Use> m_uses;
  std::unordered_map<std::string, std::int32_t> m_by_name;
  // Compiled by link().
  std::vector<Insn> m_code;
  std::vector<Block> m_blocks;  ///< by def: its body's block (empty for an undefined def)
  std::vector<CallSite> m_sites;
  std::vector<SiteArg> m_site_args;
  std::vector<std::int32_t> m_lists;  ///< builtin arguments' registers; select's jump targets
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
